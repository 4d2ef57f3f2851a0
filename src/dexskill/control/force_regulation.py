"""The force each grasping finger regulates to: F_d, and the deadband around it.

The closing routine (:class:`dexskill.control.ForceGrasp`) and the rotation
controller (:class:`dexskill.control.VirtualContactController`) both move a
finger's virtual contact point until its tactile force reads F_d; this
configuration is the one place the targets are set: F_d, one number for every
finger or one per finger, and whether the thumb's target is its own number or
what statics asks of it (:class:`ThumbTarget`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from dexskill.core.config import as_float
from dexskill.core.errors import ConfigError
from dexskill.hands.allegro import Finger

REGULATED_FINGERS = (Finger.INDEX, Finger.MIDDLE, Finger.THUMB)
"""The tripod's fingers, index, middle and thumb: those that carry a target (in the order of
:attr:`ForceRegulation.targets_n`), that the rotation controller moves and the estimator reads."""

FORCE_RANGE_N = (0.5, 10.0)
"""The F_d [N] a finger may be given: well above the contact threshold, well below the force ceiling."""


class ThumbTarget(Enum):
    """Where the supporting thumb's force target comes from."""

    FIXED = "fixed"  # its own number, the thumb's entry of ForceRegulation.targets_n
    STATICS = "statics"  # what the sensed contacts need to balance index and middle at their F_d


@dataclass(frozen=True)
class ForceRegulation:
    """F_d per grasping finger, and the band around it in which a finger's point stays.

    Args:
        target_n: F_d [N]: one number for every finger, or three, for index, middle
            and thumb; each within :data:`FORCE_RANGE_N`.
        deadband_n: within this much [N] of its target a finger's virtual point does not
            move; at least 0 and below the smallest target.
        thumb: the thumb's target: its own number, or under ``STATICS`` the normal force
            that balances index and middle at their F_d on the sensed contacts
            (:func:`dexskill.control.support.statics_support_n`), estimated online; the
            thumb's number then stands in while that estimate cannot be read.

    Raises:
        ConfigError: a value that is not a number or lies out of range; the message
            names the field.
    """

    target_n: float | Sequence[float] | np.ndarray = field(default=5.0, compare=False, repr=False)
    deadband_n: float = 0.1
    thumb: ThumbTarget = ThumbTarget.FIXED
    targets_n: tuple[float, float, float] = field(init=False)
    """F_d of index, middle and thumb [N] (:data:`REGULATED_FINGERS`), from ``target_n``;
    two regulations with the same targets compare equal however ``target_n`` was written."""

    def __post_init__(self) -> None:
        low, high = FORCE_RANGE_N
        given = self.target_n
        if isinstance(given, np.ndarray) and given.ndim == 0:
            given = given.item()
        if isinstance(given, Sequence | np.ndarray) and not isinstance(given, str):
            if len(given) != len(REGULATED_FINGERS):
                raise ConfigError(
                    f"target_n: expected one number or {len(REGULATED_FINGERS)} (index, middle, thumb), "
                    f"got {len(given)}"
                )
            values = [
                as_float(value, f"target_n[{finger.label}]", minimum=low, maximum=high, unit="N")
                for finger, value in zip(REGULATED_FINGERS, given, strict=True)
            ]
            targets = (values[0], values[1], values[2])
        else:
            value = as_float(given, "target_n", minimum=low, maximum=high, unit="N")
            targets = (value, value, value)
        object.__setattr__(self, "targets_n", targets)
        if not isinstance(self.thumb, ThumbTarget):
            allowed = ", ".join(t.value for t in ThumbTarget)
            raise ConfigError(f"thumb: expected a ThumbTarget ({allowed}), got {self.thumb!r}")
        deadband = as_float(self.deadband_n, "deadband_n", minimum=0.0, unit="N")
        if deadband >= min(targets):
            raise ConfigError(
                f"deadband_n: must be below the smallest target {min(targets):g} N, got {deadband:g}"
            )

    @property
    def thumb_from_statics(self) -> bool:
        """Whether the thumb's target is estimated online from statics (:attr:`ThumbTarget.STATICS`)."""
        return self.thumb is ThumbTarget.STATICS

    def target_for(self, finger: Finger) -> float:
        """F_d of ``finger`` (for the thumb under ``STATICS``: the number that stands in).

        Args:
            finger: index, middle or thumb.

        Returns:
            Its target force [N].

        Raises:
            ConfigError: ``finger`` is not one of :data:`REGULATED_FINGERS`.
        """
        if finger not in REGULATED_FINGERS:
            allowed = ", ".join(f.label for f in REGULATED_FINGERS)
            raise ConfigError(
                f"force regulation: no target for the {finger.label} finger (allowed: {allowed})"
            )
        return self.targets_n[REGULATED_FINGERS.index(finger)]

    @property
    def smallest_n(self) -> float:
        """The smallest target [N]: the bound that floors and weak-grip limits stay below."""
        return min(self.targets_n)

    @property
    def largest_n(self) -> float:
        """The largest target [N]: the bound that the force ceiling stays above."""
        return max(self.targets_n)
