"""The emulated operators' repertoire: the starter scripts and four more, for the assistant.

The assistant (seed 000 §2.1, flow 3) is judged on skills it knows and on skills it
has never seen, so the operators of its evaluation perform more than the starter
library: a power grasp (the thumb first, then the fingers round the bottle), a
thumb-middle pinch (the index stays out), a tap (the middle and ring tap the bottle
twice) and a press (the index alone pushes the bottle and holds). An operator grips
the roller where the roll they mean has room, so their rotations anticipate the
direction from the grip on. They are
:class:`StarterScript` values like the starter ones, but not registered, so that
``dexskill skill seed`` keeps its five.
"""

from __future__ import annotations

import numpy as np

from dexskill.devices.glove_emulator import Motion
from dexskill.experiments.acquisition import Task
from dexskill.experiments.allegro_mapping import HUMAN_OPEN_DEG
from dexskill.hands import HandModel
from dexskill.skills.scripts.grasp import END_S as GRASP_END_S
from dexskill.skills.scripts.grasp import RELEASE_AT_S as GRASP_RELEASE_AT_S
from dexskill.skills.scripts.grasp import _bottle, closing
from dexskill.skills.scripts.pinch import INDEX_GRIP, puck
from dexskill.skills.scripts.rotate import (
    APPROACH_GAP_M,
    RELEASE_AT_S,
    T_APPROACHED_S,
    T_END_S,
    T_GRIPPED_S,
    T_OPEN_S,
    T_TURN_END_S,
    T_TURN_START_S,
    TURN_RAD,
    rolled_posture,
)
from dexskill.skills.starter import ExpectedPhase, StarterScript, starter_scripts

POWER_THUMB_AT_S, POWER_FINGERS_AT_S = 0.8, 1.4
"""Power grasp: when the thumb, then the fingers, reach the bottle [s]."""

POWER_WRAP_DEG = 25.0
"""How much further than the tripod the fingers' middle and distal joints close in a power grasp [deg]:
the hand in the world stops at the bottle, the glove reads the squeeze."""

TAP_GRIP = 0.97
"""How far towards their tripod posture the tapping middle and ring go [-]."""

PRESS_DOWN_S, PRESS_UP_S, PRESS_END_S = 1.0, 1.9, 2.6
"""Press: when the index is down on the bottle, when it starts to lift off, and the end [s]."""

PRESS_GRIP = 0.96
"""How far towards its tripod posture the pressing index goes [-]."""


def _open() -> np.ndarray:
    return np.deg2rad(HUMAN_OPEN_DEG)


def _power_grasp() -> StarterScript:
    def task(hand: HandModel) -> Task:
        assert hand.grasp_theta_rad is not None
        open_ = _open()
        target = open_ + np.array([0.97, 0.97, 1.0])[:, None] * (hand.grasp_theta_rad - open_)
        target[:2, 1:] += np.deg2rad(POWER_WRAP_DEG)  # the fingers wrap on past the pads' touch
        return Task(
            "power-grasp",
            "bottle",
            GRASP_RELEASE_AT_S,
            closing(target, (POWER_FINGERS_AT_S, POWER_FINGERS_AT_S, POWER_THUMB_AT_S), GRASP_END_S),
            "the thumb on the bottle by 0.8 s, the fingers round it by 1.4 s; its support goes "
            "at 1.8 s and the grasp carries it",
        )

    def expected(hand: HandModel) -> tuple[ExpectedPhase, ...]:
        del hand
        return (ExpectedPhase(0.0, {}),)

    return StarterScript("power-grasp", task, expected, {"task": "power-grasp"}, _bottle)


def _middle_pinch() -> StarterScript:
    def task(hand: HandModel) -> Task:
        assert hand.grasp_theta_rad is not None
        open_ = _open()
        w = np.array([0.0, INDEX_GRIP, 1.0])[:, None]  # the index stays open
        pinch = open_ + w * (hand.grasp_theta_rad - open_)
        closed = closing(pinch, (1.3, 1.3, 1.3), 2.6)
        return Task(
            "thumb-middle-pinch",
            "puck",
            1.6,
            Motion(
                np.append(closed.times_s, [3.0, 3.3]),
                np.concatenate([closed.postures_rad, [open_, open_]]),
            ),
            "thumb, middle and ring pinch the puck, the index open; its support goes at 1.6 s, "
            "takes it again at 2.75 s, and the fingers open by 3.0 s",
            hold_again_at_s=2.75,
        )

    def expected(hand: HandModel) -> tuple[ExpectedPhase, ...]:
        del hand
        return (ExpectedPhase(0.0, {}),)

    return StarterScript("thumb-middle-pinch", task, expected, {"task": "pinch"}, puck)


def _anticipating_rotation(name: str, turn_rad: float) -> StarterScript:
    """A rotation whose grip anticipates its direction: it starts half a turn back and rolls through.

    An operator who means to roll the cylinder one way grips it where the roll has room,
    so the grip itself tells the direction; the starter scripts grip both ways alike.
    """
    starter = starter_scripts()[name]

    def task(hand: HandModel) -> Task:
        open_ = _open()
        start = -0.5 * turn_rad
        postures = np.stack(
            [
                open_,
                open_,
                rolled_posture(hand, turn_rad=start, gap_m=APPROACH_GAP_M),
                rolled_posture(hand, turn_rad=start),
                rolled_posture(hand, turn_rad=start),
                rolled_posture(hand, turn_rad=start + turn_rad),
                rolled_posture(hand, turn_rad=start + turn_rad),
            ]
        )
        times = np.array([0.0, T_OPEN_S, T_APPROACHED_S, T_GRIPPED_S, T_TURN_START_S, T_TURN_END_S, T_END_S])
        return Task(
            name,
            "roller",
            RELEASE_AT_S,
            Motion(times, postures, natural_dip=False),
            f"grip the roller {np.degrees(start):+.0f}° back, roll it {np.degrees(turn_rad):+.0f}° from "
            f"{T_TURN_START_S} s to {T_TURN_END_S} s",
        )

    return StarterScript(name, task, starter.expected, starter.tags, starter.object_spec)


def _tap() -> StarterScript:
    def task(hand: HandModel) -> Task:
        assert hand.grasp_theta_rad is not None
        open_ = _open()
        down = open_.copy()
        down[1] = open_[1] + TAP_GRIP * (hand.grasp_theta_rad[1] - open_[1])
        times = np.array([0.0, 0.3, 0.65, 0.95, 1.3, 1.6, 2.0])
        postures = np.stack([open_, open_, down, open_, down, open_, open_])
        return Task(
            "tap",
            "bottle",
            None,
            Motion(times, postures),
            "the middle and ring tap the bottle twice, at 0.65 s and 1.3 s",
        )

    def expected(hand: HandModel) -> tuple[ExpectedPhase, ...]:
        del hand
        return (ExpectedPhase(0.0, {}),)

    return StarterScript("tap", task, expected, {"task": "tap"}, _bottle)


def _press() -> StarterScript:
    def task(hand: HandModel) -> Task:
        assert hand.grasp_theta_rad is not None
        open_ = _open()
        down = open_.copy()
        down[0] = open_[0] + PRESS_GRIP * (hand.grasp_theta_rad[0] - open_[0])
        times = np.array([0.0, 0.3, PRESS_DOWN_S, PRESS_UP_S, 2.3, PRESS_END_S])
        postures = np.stack([open_, open_, down, down, open_, open_])
        return Task(
            "press",
            "bottle",
            None,
            Motion(times, postures),
            "the index alone presses the bottle by 1.0 s, holds, and lifts off from 1.9 s by 2.3 s",
        )

    def expected(hand: HandModel) -> tuple[ExpectedPhase, ...]:
        del hand
        return (ExpectedPhase(0.0, {}),)

    return StarterScript("press", task, expected, {"task": "press"}, _bottle)


EXTRA_SCRIPTS: tuple[StarterScript, ...] = (_power_grasp(), _middle_pinch(), _tap(), _press())
"""The four scripts beyond the starter library."""


def repertoire() -> dict[str, StarterScript]:
    """Every script an emulated operator performs: the starter library's and :data:`EXTRA_SCRIPTS`.

    The two rotations are performed with a grip that anticipates the direction
    (:func:`_anticipating_rotation`).

    Returns:
        The scripts by name, the starter ones first.
    """
    rotations = {
        n: _anticipating_rotation(n, t) for n, t in (("rotate-cw", TURN_RAD), ("rotate-ccw", -TURN_RAD))
    }
    return {**starter_scripts(), **rotations, **{s.name: s for s in EXTRA_SCRIPTS}}
