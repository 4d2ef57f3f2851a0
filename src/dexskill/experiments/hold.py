"""The hold experiment: close thumb, index and middle on an object until each feels F_d, let go, hold it.

The object is first held where the user would put it (a weld; each shipped
object has its place, :mod:`dexskill.experiments.grasp_setups`), the fingers
close, the weld lets go over ``RELEASE_RAMP_S``, the grasp settles for
``SETTLE_S`` and then has to carry the object against gravity while index and
middle keep regulating their force and the thumb keeps its point.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from dexskill.control import REGULATED_FINGERS, ForceGrasp, ForceRegulation, GraspConfig, GraspStatus
from dexskill.core.config import as_float
from dexskill.core.errors import ConfigError
from dexskill.experiments.grasp_setups import grasp_setup
from dexskill.experiments.statics import force_floor
from dexskill.hands import Finger
from dexskill.sim.objects import ObjectSpec
from dexskill.sim.world import RELEASE_RAMP_S, World

SETTLE_S = 0.5
"""How long the grasp settles after the weld has let go, before the hold is measured [s]."""


@dataclass(frozen=True)
class FingerHold:
    """One finger's normal force over the hold [N]: tactile mean, min and max, and the simulator's mean."""

    mean_n: float
    min_n: float
    max_n: float
    true_mean_n: float


@dataclass(frozen=True)
class HoldResult:
    """What a hold did; tests as true when the object was grasped and never lost.

    Args:
        object_name: the object's name.
        grasp: how the closing routine ended.
        dropped: the object fell, or a grasping finger no longer felt it, by the end.
        slip_m: the largest distance the object's origin moved while held [m].
        fingers: per grasping finger (index, middle, thumb), its forces over the hold.
        force_floor_n: the statics floor at the end of the hold
            (:func:`dexskill.experiments.statics.force_floor`) [N]; NaN without touch.
        regulation: F_d of each finger and the deadband the fingers regulated to.
    """

    object_name: str
    grasp: GraspStatus
    dropped: bool
    slip_m: float
    fingers: dict[Finger, FingerHold]
    force_floor_n: float
    regulation: ForceRegulation

    def __bool__(self) -> bool:
        return self.grasp is GraspStatus.GRASPED and not self.dropped

    def to_json(self) -> dict[str, Any]:
        """The document printed by ``dexskill sim grasp --json`` (forces [N], slip [mm])."""
        return {
            "object": self.object_name,
            "grasp": self.grasp.value,
            "dropped": self.dropped,
            "slip_mm": self.slip_m * 1000.0,
            "fingers": {
                f.label: {
                    "mean_n": h.mean_n,
                    "min_n": h.min_n,
                    "max_n": h.max_n,
                    "true_mean_n": h.true_mean_n,
                }
                for f, h in self.fingers.items()
            },
            "force_floor_n": self.force_floor_n,
        }


def hold_grasp(
    spec: ObjectSpec,
    *,
    regulation: ForceRegulation | None = None,
    hold_s: float = 3.0,
    seed: int = 0,
    share_load: bool = True,
    prepare: Callable[[World], None] | None = None,
    on_iteration: Callable[[World], None] | None = None,
) -> HoldResult:
    """Grasp ``spec`` from its setup at F_d, let go of it and hold it against gravity for ``hold_s``.

    The hold stops early once the grasp is lost (:attr:`HoldResult.dropped`).

    Args:
        spec: the object.
        regulation: F_d of each finger and its deadband; None: the default
            :class:`ForceRegulation` (5 N on every finger).
        hold_s: how long the grasp carries the object once settled [s], > 0.
        seed: seed of the tactile noise.
        share_load: once held, index and middle aim at 2 F_d / (1 + c), c the thumb's
            measured share of their push, so that all three miss F_d by the same amount
            (:attr:`dexskill.control.GraspConfig.share_load`); otherwise they aim at F_d
            and the thumb carries the rest.
        prepare: sees the world before anything moves (recorders, cameras).
        on_iteration: called with the world after every iteration of the closing, the
            settling and the hold.

    Returns:
        The closing's status, whether the object was lost, its slip and the forces.

    Raises:
        ConfigError: ``hold_s`` is not a positive number.
    """
    hold_s = as_float(hold_s, "hold_s", minimum=0.0, unit="s")
    if hold_s <= 0.0:
        raise ConfigError(f"hold_s: must be > 0 s, got {hold_s:g}")
    setup = grasp_setup(spec)
    world = setup.world(spec, seed=seed)
    regulation = ForceRegulation() if regulation is None else regulation
    routine = ForceGrasp(world, setup.grasp_config(GraspConfig(regulation=regulation, share_load=share_load)))
    if prepare is not None:
        prepare(world)
    each = (lambda _forces: on_iteration(world)) if on_iteration is not None else None
    outcome = routine.close(on_iteration=each)
    world.release_object()  # the user's hand lets go over RELEASE_RAMP_S
    routine.hold(RELEASE_RAMP_S + SETTLE_S, on_iteration=each)
    start, _ = world.object_pose()
    history: list[dict[Finger, float]] = []
    truth: list[list[float]] = []
    slip = 0.0
    threshold_n = routine.config.contact_threshold_n
    iterations = max(1, round(hold_s / (routine.config.steps_per_iteration * world.control_period_s)))
    for _ in range(iterations):
        history.append(routine.iterate())
        pads = world.pad_contacts()
        truth.append([pads[f.value].normal_force_n for f in REGULATED_FINGERS])
        if each is not None:
            each(history[-1])
        pos, _ = world.object_pose()
        slip = max(slip, float(np.linalg.norm(pos - start)))
        if _lost(world, history[-1], threshold_n):
            break
    forces = np.array([[h[f] for f in REGULATED_FINGERS] for h in history])
    true_forces = np.array(truth)
    return HoldResult(
        object_name=spec.name,
        grasp=outcome.status,
        dropped=_lost(world, history[-1], threshold_n),
        slip_m=slip,
        fingers={
            f: FingerHold(
                mean_n=float(forces[:, i].mean()),
                min_n=float(forces[:, i].min()),
                max_n=float(forces[:, i].max()),
                true_mean_n=float(true_forces[:, i].mean()),
            )
            for i, f in enumerate(REGULATED_FINGERS)
        },
        force_floor_n=force_floor(world, np.array([regulation.target_for(f) for f in REGULATED_FINGERS])),
        regulation=regulation,
    )


def _lost(world: World, forces: dict[Finger, float], threshold_n: float) -> bool:
    """The grasp no longer holds the object: it fell, or a grasping finger no longer feels it."""
    no_contact = any(force < threshold_n for force in forces.values())
    return bool(world.object_dropped() or no_contact)
