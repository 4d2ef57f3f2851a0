"""Slide from the weld's release under each closing, on the same setups.

For the shipped objects (their setups) and random objects (seed ``--seed``, ``--ids``; their
cached or fresh plans), run the planner's 3-s hold trial (`hold_trial`) once per closing
and print one JSON line per object and closing: held, the slide from the release's start
(`slip_m`), the settled hold's slip and the reason; and the load the weld carries when the
closing ends (the contacts' net force plus the weight, from the simulator's truth).

    python bench/release_slide.py --shipped --seed 0 --ids 0-19 --out out/slide.jsonl
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
from pathlib import Path

import numpy as np

from campaign_random_objects import _ids
from dexskill.control import Closing, ForceGrasp, ForceRegulation, GraspConfig
from dexskill.experiments.grasp_setups import grasp_setup
from dexskill.planning import hold_trial, plan_grasp
from dexskill.planning.planner import HOLD_TRIAL_S
from dexskill.planning.setup import GraspSetup
from dexskill.sim.objects import ObjectSpec, load_object, shipped_objects
from dexskill.sim.random_objects import random_objects


def weld_load(spec: ObjectSpec, setup: GraspSetup, closing: Closing) -> tuple[float, float]:
    """The weld's force [N] and moment [N m] when the trial's closing ends (truth)."""
    setup = dataclasses.replace(setup, closing=closing)  # a plan's own closing would win over the default
    world = setup.world(spec)
    config = GraspConfig(regulation=ForceRegulation(target_n=5.0), share_load=True, closing=closing)
    ForceGrasp(world, setup.grasp_config(config)).close()
    wrench = world.object_contact_wrench()
    _, gravity = world.object_weight()
    return float(np.linalg.norm(wrench[:3] + gravity)), float(np.linalg.norm(wrench[3:]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shipped", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--ids", default="")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument(
        "--closing",
        choices=[c.value for c in (Closing.TOWARDS_THUMB, Closing.SENSED_NORMAL)],
        action="append",
        help="run only this closing (repeatable); default: both",
    )
    args = ap.parse_args()
    cases: list[tuple[ObjectSpec, GraspSetup | None]] = []
    if args.shipped:
        for name in shipped_objects():
            spec = load_object(name)
            cases.append((spec, grasp_setup(spec)))
    if args.ids:
        family = random_objects(max(_ids(args.ids)) + 1, args.seed)
        for i in _ids(args.ids):
            cases.append((family[i], plan_grasp(family[i]).setup))
    closings = (
        [Closing(c) for c in args.closing] if args.closing else [Closing.TOWARDS_THUMB, Closing.SENSED_NORMAL]
    )
    for spec, setup in cases:
        for closing in closings:
            row: dict[str, object] = {
                "object": spec.name,
                "closing": closing.value,
                "load": os.getloadavg()[0],
            }
            if setup is None:
                row["reason"] = "no plan"
            else:
                trial = hold_trial(spec, setup, hold_s=HOLD_TRIAL_S, closing=closing)
                force_n, moment_nm = weld_load(spec, setup, closing)
                row.update(
                    held=trial.held,
                    slide_mm=round(trial.slip_m * 1000, 2),
                    hold_slip_mm=round(trial.hold_slip_m * 1000, 2),
                    reason=trial.reason,
                    weld_n=round(force_n, 2),
                    weld_nmm=round(moment_nm * 1000, 1),
                )
            with args.out.open("a") as fh:
                fh.write(json.dumps(row) + "\n")
            print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
