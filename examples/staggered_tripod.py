"""Stagger index and middle round the regular bottle: how low the statics floor goes, and how it turns.

    python examples/staggered_tripod.py

Side by side on the bottle, index and middle press with parallel normals and
the thumb must carry both: the statics floor (the smallest max |F_i − F_d|
any friction-feasible set of forces on those contacts allows) is 1.4 N. Turned
apart round the bottle's axis their normals spread, and the floor falls. For
each stagger this closes the grasp, holds it for 1.5 s, reports each pad's
tactile and true force and the floor, then runs seed 001's experiment from the
same setup (docs/rotation.md, "A staggered tripod").
"""

from __future__ import annotations

import numpy as np

from dexskill.control import ForceGrasp, GraspConfig
from dexskill.experiments import RotationOptions, run_rotation
from dexskill.experiments.grasp_setups import SHIPPED_SETUPS, staggered
from dexskill.experiments.inhand_rotation import force_floor
from dexskill.hands import Finger
from dexskill.sim import World, load_object

PADS = (Finger.INDEX, Finger.MIDDLE, Finger.THUMB)
spec = load_object("bottle")
print("turn I / M [deg] | tactile I / M / T [N] | true I / M / T [N] | floor [N] | cw / ccw [deg] | ...")
for turn_index, turn_middle in ((0, 0), (20, 0), (40, 0), (40, -15), (20, -15), (0, -15)):
    turns = {Finger.INDEX: np.radians(turn_index), Finger.MIDDLE: np.radians(turn_middle)}
    setup = staggered(SHIPPED_SETUPS["bottle"], turns)
    world = World(
        spec, q_initial=setup.q_preshape, object_pos=setup.object_pos, object_quat=setup.object_quat
    )
    grasp = ForceGrasp(world, GraspConfig())
    grasp.close()
    world.release_object()
    grasp.hold(1.5)
    tactile = list(grasp.forces().values())
    true = [world.pad_contacts()[f.value].normal_force_n for f in PADS]
    floor = force_floor(world, np.array(grasp.config.regulation.targets_n))
    run = run_rotation(spec, RotationOptions(), setup=setup)
    phases = {p["direction"]: p for p in run.metrics()["phases"]}
    turned = " / ".join(f"{phases[d]['rotation_deg']:+.1f}" if d in phases else "-" for d in ("cw", "ccw"))
    ended = "; ".join(p["ended_by"].split(" (")[0] for p in phases.values())
    print(
        f"{turn_index:+3d} / {turn_middle:+3d} | "
        + " / ".join(f"{v:.2f}" for v in tactile)
        + " | "
        + " / ".join(f"{v:.2f}" for v in true)
        + f" | {floor:.2f} | {turned}, {'dropped' if run.dropped else 'held'}, {ended}"
    )
