"""Starter script: grasp-and-lift of a bottle resting in the operator's own palm.

The hand closes into the user's fitted tripod (``hand.grasp_theta_rad``) and holds the
bottle when its support goes. The tripod keeps the bottle over the palm at every hand
size (:func:`dexskill.hands.human_mjcf.tripod`), so all four pads, closing together,
touch together; the fingers stop a little short of the tripod, so that they do not
shove the bottle onto the thumb.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from dexskill.devices.glove_emulator import Motion
from dexskill.experiments.acquisition import Task
from dexskill.experiments.allegro_mapping import HUMAN_OPEN_DEG
from dexskill.hands import HandModel
from dexskill.hands.human_mjcf import PALM_GAP_M
from dexskill.sim import load_object
from dexskill.sim.objects import ObjectSpec
from dexskill.skills.phases import ContactState
from dexskill.skills.starter import ExpectedPhase, StarterScript, starter_script

FloatArray = NDArray[np.float64]

CLOSE_FROM_S = 0.3
"""When the hand starts to close [s]."""

CLOSED_AT_S = 1.3
"""When the fingers reach their grip [s]."""

FINGER_GRIP = 0.96
"""How far from the open hand to the tripod the index, middle and ring close [-] (1: the tripod).

The tripod aims every pad 8 mm inside the bottle; the three fingers then push it with
about three times the thumb's force and, once the support goes, shove it onto the thumb,
which slides. At 0.96 they aim about half as deep.
"""

RELEASE_AT_S = 1.8
"""When the bottle's support goes [s]."""

END_S = 3.3
"""The demonstration's end [s]."""

TOUCH_AT_S = 1.14
"""When the pads touch the bottle [s] (measured over the users' range)."""

_GRID_S = 0.02


def closing(target_rad: FloatArray, ends_s: tuple[float, float, float], end_s: float) -> Motion:
    """The open hand closing each chain into ``target_rad`` from :data:`CLOSE_FROM_S` by its own time.

    Args:
        target_rad: the closed posture [rad] (3, 3), rows index, others, thumb.
        ends_s: when each chain arrives [s]: index, others, thumb.
        end_s: the motion's last keyframe [s], after every chain has arrived.

    Returns:
        The motion: keyframes every 20 ms while the chains move, each on its own cosine.
    """
    open_ = np.deg2rad(HUMAN_OPEN_DEG)
    last = max(ends_s)
    times = np.concatenate([[0.0], np.arange(CLOSE_FROM_S, last, _GRID_S), [last, end_s]])
    postures = []
    for t in times:
        s = np.clip((t - CLOSE_FROM_S) / (np.array(ends_s) - CLOSE_FROM_S), 0.0, 1.0)
        w = (0.5 - 0.5 * np.cos(np.pi * s))[:, None]
        postures.append(open_ + w * (target_rad - open_))
    return Motion(times, np.stack(postures))


def _bottle() -> ObjectSpec:
    """The shipped bottle, its body wider by the tripod's palm gap: it rests in the palm.

    In the tripod the bottle hangs :data:`PALM_GAP_M` above the palm, so that when its
    support goes it drops onto it, and the drop makes the pads slide for ~0.1 s.
    """
    bottle = load_object("bottle")
    assert bottle.profile is not None
    profile = bottle.profile.copy()
    profile[:, 1] += PALM_GAP_M
    return dataclasses.replace(bottle, profile=profile)


@starter_script
def grasp_and_lift() -> StarterScript:
    """Close the tripod on the bottle, then hold it when its support goes."""

    def task(hand: HandModel) -> Task:
        assert hand.grasp_theta_rad is not None
        open_ = np.deg2rad(HUMAN_OPEN_DEG)
        w = np.array([FINGER_GRIP, FINGER_GRIP, 1.0])[:, None]
        target = open_ + w * (hand.grasp_theta_rad - open_)
        return Task(
            "grasp-and-lift",
            "bottle",
            RELEASE_AT_S,
            closing(target, (CLOSED_AT_S, CLOSED_AT_S, CLOSED_AT_S), END_S),
            "open hand 0.3 s, close on the bottle by 1.3 s, hold; at 1.8 s its "
            "support goes and the grasp carries it to 3.3 s",
        )

    def expected(hand: HandModel) -> tuple[ExpectedPhase, ...]:
        del hand
        grip = {f: ContactState.FIXED for f in ("index", "middle", "ring", "thumb")}
        return (ExpectedPhase(0.0, {}), ExpectedPhase(TOUCH_AT_S, grip))

    return StarterScript("grasp-and-lift", task, expected, {"task": "grasp-and-lift"}, _bottle)
