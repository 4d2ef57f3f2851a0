"""Starter script: pinch-and-place of a light puck between the thumb and the index.

The index and the thumb close into the user's tripod (the middle and ring stay open),
the puck's support goes and the pinch carries it; then the support takes it again and
the two fingers open, so that the contacts end.
"""

from __future__ import annotations

import numpy as np

from dexskill.devices.glove_emulator import Motion
from dexskill.experiments.acquisition import Task
from dexskill.experiments.allegro_mapping import HUMAN_OPEN_DEG
from dexskill.hands import HandModel
from dexskill.sim.objects import ObjectSpec, Shape
from dexskill.skills.model import ContactState
from dexskill.skills.scripts.grasp import CLOSED_AT_S, closing, thumb_closed_at_s
from dexskill.skills.starter import ExpectedPhase, StarterScript, starter_script

PUCK_RADIUS_M = 0.030
"""The puck's radius [m]: the tripod's object, so that the user's fitted posture reaches it."""

PUCK_HEIGHT_M = 0.025
"""The puck's length across the fingers [m]."""

PUCK_MASS_KG = 0.03
"""The puck's mass [kg]."""

RELEASE_AT_S = 1.6
"""When the support goes [s] (its weld softens for 0.3 s)."""

PLACE_AT_S = 2.5
"""When the support takes the puck again [s]."""

OPEN_FROM_S, OPEN_BY_S = 2.6, 3.0
"""When the fingers open [s], from and by."""

END_S = 3.3
"""The demonstration's end [s]."""

TOUCH_AT_S = 1.14
"""When the pads touch the puck [s] (measured)."""

LEAVE_AT_S = 2.72
"""When the pads leave it [s] (measured)."""


def puck() -> ObjectSpec:
    """The light puck the script pinches.

    Returns:
        Its spec.
    """
    return ObjectSpec(
        "puck", Shape.CYLINDER, PUCK_MASS_KG, friction=1.0, radius=PUCK_RADIUS_M, height=PUCK_HEIGHT_M
    )


@starter_script
def pinch_and_place() -> StarterScript:
    """Pinch the puck with thumb and index, carry it when its support goes, place it, let go."""

    def task(hand: HandModel) -> Task:
        assert hand.grasp_theta_rad is not None
        open_ = np.deg2rad(HUMAN_OPEN_DEG)
        pinch = hand.grasp_theta_rad.copy()
        pinch[1] = open_[1]  # middle and ring stay out of it
        ends = (CLOSED_AT_S, CLOSED_AT_S, thumb_closed_at_s(hand))
        closed = closing(hand, pinch, ends, OPEN_FROM_S)
        times = np.append(closed.times_s, [OPEN_BY_S, END_S])
        postures = np.concatenate([closed.postures_rad, [open_, open_]])
        return Task(
            "pinch-and-place",
            "puck",
            RELEASE_AT_S,
            Motion(times, postures),
            "thumb and index pinch the puck by 1.3 s; its support goes at 1.6 s and the pinch carries "
            "it; the support takes it again at 2.5 s and the fingers open by 3.0 s",
            hold_again_at_s=PLACE_AT_S,
        )

    def expected(hand: HandModel) -> tuple[ExpectedPhase, ...]:
        del hand
        pinch = {f: ContactState.FIXED for f in ("index", "thumb")}
        return (ExpectedPhase(0.0, {}), ExpectedPhase(TOUCH_AT_S, pinch), ExpectedPhase(LEAVE_AT_S, {}))

    return StarterScript("pinch-and-place", task, expected, {"task": "pinch-and-place"}, puck)
