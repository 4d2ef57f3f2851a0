"""How a skill run on another object is judged: a roll by its turn, a grasp-and-lift by its height.

Issue 17 judges a skill moved to an object of another size by "rotation angle and lift
height, within 10 %". A roll's turn is its angle about the object's axis; the plan's is
the skill's own, so 10 % of it is the bound. The grasp-and-lift's world keeps the hand where
it is and takes the support away, so its planned rise in the palm is the skill's, a fraction
of a millimetre: 10 % of that is below what the grip's settling alone moves. Its judge is
instead where the object ends up against the plan, within 10 % of the object's size across
its axis (docs/transfer.md, "Another object").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from dexskill.core.errors import ConfigError
from dexskill.sim.objects import ObjectSpec
from dexskill.sim.scene import SceneOptions
from dexskill.skills.execute import ExecutionResult
from dexskill.skills.transfer import TransferPlan

FloatArray = NDArray[np.float64]

TURN_TOLERANCE = 0.10
"""A roll's turn is met within this share of the plan's [-]."""

HEIGHT_TOLERANCE = 0.10
"""A lift's end height is met within this share of the object's size across its axis [-]."""


def _judged_span(result: ExecutionResult) -> tuple[int, int]:
    """The first and last period the run's motion is judged over (from the take to the last carried)."""
    judged = np.flatnonzero(result.judged)
    if judged.size < 2:
        raise ConfigError(f"{result.skill} on {result.object}: the run carried the object for no judged span")
    return int(judged[0]), int(judged[-1])


@dataclass(frozen=True)
class TurnFigures:
    """A roll's turn about the object's axis, from where the grasp took it to the last carried period.

    Attributes:
        turned_deg: the object's turn [deg], signed about the axis.
        planned_deg: the plan's over the same span [deg].
        ratio: ``turned_deg / planned_deg`` [-].
        within: the turn is within :data:`TURN_TOLERANCE` of the plan's.
    """

    turned_deg: float
    planned_deg: float
    ratio: float
    within: bool

    def to_json(self) -> dict[str, Any]:
        return {
            "turned_deg": round(self.turned_deg, 3),
            "planned_deg": round(self.planned_deg, 3),
            "turn_ratio": round(self.ratio, 4),
            "within": self.within,
        }


def turn_figures(plan: TransferPlan, result: ExecutionResult) -> TurnFigures:
    """The run's turn about the object's axis (its z) against the plan's.

    Args:
        plan: the plan run.
        result: its run.

    Returns:
        The turn figures.

    Raises:
        ConfigError: the run carried the object for no span to judge, or the plan turns it
            by less than 1° (no turn to take a share of).
    """
    a, b = _judged_span(result)
    axis_palm = Rotation.from_quat(result.planned_quat_palm[a], scalar_first=True).apply([0.0, 0.0, 1.0])

    def about_axis(quats: FloatArray) -> float:
        first = Rotation.from_quat(quats[a], scalar_first=True)
        last = Rotation.from_quat(quats[b], scalar_first=True)
        return float(np.degrees((last * first.inv()).as_rotvec() @ axis_palm))

    turned, planned = about_axis(result.object_quat_palm), about_axis(result.planned_quat_palm)
    if abs(planned) < 1.0:
        raise ConfigError(
            f"{plan.skill} on {plan.spec.name}: the plan turns {planned:.2f}°, no roll to judge"
        )
    ratio = turned / planned
    return TurnFigures(turned, planned, ratio, bool(abs(ratio - 1.0) <= TURN_TOLERANCE))


def size_across_m(spec: ObjectSpec) -> float:
    """The object's width across its axis (its z) [m]: the narrower of its bounding box's x and y extents.

    Args:
        spec: the object.

    Returns:
        The width [m].
    """
    half = np.asarray(spec.half_extents_m, dtype=float)
    return float(2.0 * min(half[0], half[1]))


@dataclass(frozen=True)
class LiftFigures:
    """A grasp-and-lift's height in the palm against the plan's (up: against gravity).

    Attributes:
        end_error_mm: the object's height above the plan's at the last carried period,
            counted from the plan's start (the grip's settling when the support went included) [mm].
        rise_mm: how far the object rose from where the grasp took it to the last carried period [mm].
        planned_rise_mm: the plan's over the same span [mm].
        bound_mm: :data:`HEIGHT_TOLERANCE` of the object's width across its axis [mm].
        within: ``|end_error_mm| <= bound_mm``.
    """

    end_error_mm: float
    rise_mm: float
    planned_rise_mm: float
    bound_mm: float
    within: bool

    def to_json(self) -> dict[str, Any]:
        return {
            "end_error_mm": round(self.end_error_mm, 3),
            "rise_mm": round(self.rise_mm, 3),
            "planned_rise_mm": round(self.planned_rise_mm, 3),
            "rise_error_mm": round(self.rise_mm - self.planned_rise_mm, 3),
            "bound_mm": round(self.bound_mm, 3),
            "within": self.within,
        }


def lift_figures(plan: TransferPlan, result: ExecutionResult) -> LiftFigures:
    """The run's height in the palm against the plan's.

    Args:
        plan: the plan run.
        result: its run.

    Returns:
        The lift figures.

    Raises:
        ConfigError: the run carried the object for no span to judge.
    """
    a, b = _judged_span(result)
    gravity = np.asarray(SceneOptions().gravity, dtype=float)
    up = -gravity / float(np.linalg.norm(gravity))
    height = result.object_pos_palm @ up
    planned = result.planned_pos_palm @ up
    bound = HEIGHT_TOLERANCE * size_across_m(plan.spec) * 1000
    end_error = float(height[b] - planned[b]) * 1000
    return LiftFigures(
        end_error,
        float(height[b] - height[a]) * 1000,
        float(planned[b] - planned[a]) * 1000,
        bound,
        bool(abs(end_error) <= bound),
    )
