"""A grasp setup tried in the simulated world: close, let go, hold.

The planner's last check (`hold_trial`): the same closing routine and weld release
as the hold experiment, on the object with its friction and mass scaled.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from dexskill.control import Closing, ForceGrasp, ForceRegulation, GraspConfig, GraspStatus
from dexskill.core.errors import ConfigError
from dexskill.hands import Finger
from dexskill.planning.setup import GraspSetup
from dexskill.sim.objects import ObjectSpec
from dexskill.sim.world import RELEASE_RAMP_S

SETTLE_S = 0.5
"""How long the grasp settles after the weld has let go, before the fingers' touch is checked [s];
slip is counted over it too, from the release's start."""


@dataclass(frozen=True)
class TrialResult:
    """How a trial hold went; tests as true when the object was held with little slip.

    Attributes:
        held: the closing settled, no finger lost the object, it slipped at most ``max_slip_m``
            once settled and moved at most ``max_slide_m`` from where it was let go.
        slip_m: the object's largest displacement from where it was when the weld began to let
            go, over the release, the settling and the hold [m].
        reason: why it was not held; None when it was.
        hold_slip_m: its largest displacement over the hold alone, from where it had settled [m].
    """

    held: bool
    slip_m: float
    reason: str | None
    hold_slip_m: float = 0.0

    def __bool__(self) -> bool:
        return self.held


def hold_trial(
    spec: ObjectSpec,
    setup: GraspSetup,
    *,
    force_n: float = 5.0,
    hold_s: float = 1.0,
    friction_scale: float = 1.0,
    mass_scale: float = 1.0,
    max_slip_m: float = 0.001,
    max_slide_m: float = math.inf,
    seed: int = 0,
    closing: Closing | None = None,
) -> TrialResult:
    """Close on ``spec`` from ``setup`` at F_d, let go, and hold it for ``hold_s``.

    Args:
        spec: the object.
        setup: the preshape and the object's pose in the palm frame.
        force_n: F_d of every finger [N].
        hold_s: how long the grasp must carry the object once settled [s].
        friction_scale: multiplies the object's friction.
        mass_scale: multiplies its mass.
        max_slip_m: the largest slip the hold may have once settled [m].
        max_slide_m: the largest displacement from the release's start [m]; unbounded by
            default: the closing leaves the object's weight and 5–6 N of the fingers' push on
            the weld, so even the shipped setups, which turn the shipped objects, move
            7.7–10.7 mm as it lets go (docs/planning.md, "Slip from the release").
        seed: the tactile noise's seed.
        closing: how the fingers close; None: as ``setup`` says (``GraspSetup.closing``), which
            is how the planner judges a setup by the closing a run from it will use.
            ``Closing.SENSED_NORMAL`` pushes along each sensed normal with the forces balanced,
            so the weld carries little more than the weight when it lets go (docs/planning.md,
            "The closing that balances the object").

    Returns:
        Whether it held, its slip and otherwise why not.

    Raises:
        ConfigError: the scaled friction or mass leaves the object's bounds.
    """
    try:
        scaled = dataclasses.replace(
            spec, friction=spec.friction * friction_scale, mass_kg=spec.mass_kg * mass_scale
        )
    except ConfigError as exc:
        raise ConfigError(f"{exc} (after friction ×{friction_scale:g}, mass ×{mass_scale:g})") from None
    if closing is not None and closing is not setup.closing:
        setup = dataclasses.replace(setup, closing=closing)  # named by the caller: it wins
    world = setup.world(scaled, seed=seed)
    config = GraspConfig(regulation=ForceRegulation(target_n=force_n), share_load=True, closing=setup.closing)
    routine = ForceGrasp(world, setup.grasp_config(config))
    outcome = routine.close()
    if outcome.status is not GraspStatus.GRASPED:
        return TrialResult(False, 0.0, f"the closing ended {outcome.status.value}")
    # Slip counts from the release itself: an object that slides while the weld lets go and then
    # stops (random object 21 of seed 0 slid 12 mm in the first 0.3 s) is not held where planned.
    start, _ = world.object_pose()
    slip = 0.0

    def track(_forces: dict[Finger, float]) -> None:
        nonlocal slip
        slip = max(slip, float(np.linalg.norm(world.object_pose()[0] - start)))

    world.release_object()
    routine.hold(RELEASE_RAMP_S + SETTLE_S, on_iteration=track)
    settled, _ = world.object_pose()
    hold_slip = 0.0
    threshold = routine.config.contact_threshold_n
    period = routine.config.steps_per_iteration * world.control_period_s
    for _ in range(max(1, round(hold_s / period))):
        forces = routine.iterate()
        track(forces)
        hold_slip = max(hold_slip, float(np.linalg.norm(world.object_pose()[0] - settled)))
        if world.object_dropped() or min(forces.values()) < threshold:
            return TrialResult(False, slip, "the object slipped out while held", hold_slip)
    if hold_slip > max_slip_m:
        return TrialResult(False, slip, f"the object slipped {hold_slip * 1000:.1f} mm while held", hold_slip)
    if slip > max_slide_m:
        why = f"the object moved {slip * 1000:.1f} mm from where it was let go"
        return TrialResult(False, slip, why, hold_slip)
    return TrialResult(True, slip, None, hold_slip)
