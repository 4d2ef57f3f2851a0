"""Starter script: grasp-and-lift of the bottle on the operator's own hand.

The hand closes into the user's fitted tripod (``hand.grasp_theta_rad``) and holds the
bottle when its support goes. The thumb, whose pad has further to go on a larger hand,
closes a little ahead of the fingers, so that all four pads touch together.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dexskill.core.errors import ConfigError
from dexskill.devices.glove_emulator import Motion
from dexskill.experiments.acquisition import Task
from dexskill.experiments.allegro_mapping import HUMAN_OPEN_DEG
from dexskill.hands import HandModel
from dexskill.skills.model import ContactState
from dexskill.skills.starter import ExpectedPhase, StarterScript, starter_script

FloatArray = NDArray[np.float64]

CLOSE_FROM_S = 0.3
"""When the hand starts to close [s]."""

CLOSED_AT_S = 1.3
"""When the fingers reach the tripod [s]."""

THUMB_LEAD_S_PER_M2 = 83.0
"""How much earlier the thumb reaches the tripod, per square metre of hand length over 0.16 m [s/m²].

Measured: with all chains closing together the thumb touched 0.07 s (0.19 m) and 0.12 s
(0.22 m) after the fingers; a lead of 0.075 s brings the 0.19-m thumb in with the fingers,
and the 0.22-m one needs about 0.3 s.
"""

RELEASE_AT_S = 1.8
"""When the bottle's support goes [s]."""

END_S = 3.3
"""The demonstration's end [s]."""

TOUCH_AT_S = 1.14
"""When the pads touch the bottle [s] (measured over the users' range)."""

_GRID_S = 0.02


def closing(
    hand: HandModel, target_rad: FloatArray, ends_s: tuple[float, float, float], end_s: float
) -> Motion:
    """The open hand closing each chain into ``target_rad`` from :data:`CLOSE_FROM_S` by its own time.

    Args:
        hand: the hand (unused but for its kind: the scripts are for a human hand).
        target_rad: the closed posture [rad] (3, 3), rows index, others, thumb.
        ends_s: when each chain arrives [s]: index, others, thumb.
        end_s: the motion's last keyframe [s].

    Returns:
        The motion: keyframes every 20 ms while the chains move, each on its own cosine.

    Raises:
        ConfigError: a hand without a fitted tripod.
    """
    if hand.grasp_theta_rad is None:
        raise ConfigError("the starter scripts are for a human hand (human_hand(user))")
    open_ = np.deg2rad(HUMAN_OPEN_DEG)
    last = max(ends_s)
    times = np.concatenate([[0.0], np.arange(CLOSE_FROM_S, last, _GRID_S), [last, end_s]])
    postures = []
    for t in times:
        s = np.clip((t - CLOSE_FROM_S) / (np.array(ends_s) - CLOSE_FROM_S), 0.0, 1.0)
        w = (0.5 - 0.5 * np.cos(np.pi * s))[:, None]
        postures.append(open_ + w * (target_rad - open_))
    return Motion(times, np.stack(postures))


def thumb_closed_at_s(hand: HandModel) -> float:
    """When the thumb reaches the tripod on this hand [s]: ahead of the fingers on a larger hand.

    Args:
        hand: a human hand.

    Returns:
        The time [s].
    """
    length = hand.user.hand_length_m if hand.user is not None else 0.16
    return CLOSED_AT_S - THUMB_LEAD_S_PER_M2 * max(0.0, length - 0.16) ** 2


@starter_script
def grasp_and_lift() -> StarterScript:
    """Close the tripod on the bottle, then hold it when its support goes."""

    def task(hand: HandModel) -> Task:
        assert hand.grasp_theta_rad is not None
        ends = (CLOSED_AT_S, CLOSED_AT_S, thumb_closed_at_s(hand))
        return Task(
            "grasp-and-lift",
            "bottle",
            RELEASE_AT_S,
            closing(hand, hand.grasp_theta_rad, ends, END_S),
            "open hand 0.3 s, close on the bottle by 1.3 s (the thumb a little ahead), hold; at "
            "1.8 s its support goes and the grasp carries it to 3.3 s",
        )

    def expected(hand: HandModel) -> tuple[ExpectedPhase, ...]:
        del hand
        grip = {f: ContactState.FIXED for f in ("index", "middle", "ring", "thumb")}
        return (ExpectedPhase(0.0, {}), ExpectedPhase(TOUCH_AT_S, grip))

    return StarterScript("grasp-and-lift", task, expected, {"task": "grasp-and-lift"})
