"""Starter script: pinch-and-place of a light puck between the thumb and the index.

The index and the thumb close on the puck (the middle and ring stay open), its support
goes and the pinch holds it; then the support takes it again and the two fingers open,
so that the contacts end. The puck rests in the palm, as the bottle of grasp-and-lift; the
support takes it back just after the pads have left (:data:`PLACE_AT_S` says why).
"""

from __future__ import annotations

import numpy as np

from dexskill.devices.glove_emulator import Motion
from dexskill.experiments.acquisition import Task
from dexskill.experiments.allegro_mapping import HUMAN_OPEN_DEG
from dexskill.hands import HandModel
from dexskill.hands.human_mjcf import PALM_GAP_M, TRIPOD_OBJECT_RADIUS_M
from dexskill.sim.objects import ObjectSpec, Shape
from dexskill.skills.phases import ContactState
from dexskill.skills.scripts.grasp import CLOSED_AT_S, closing
from dexskill.skills.starter import ExpectedPhase, StarterScript, starter_script

PUCK_RADIUS_M = TRIPOD_OBJECT_RADIUS_M + PALM_GAP_M
"""The puck's radius [m]: the tripod's object, so that the fitted posture reaches it, resting in the palm."""

PUCK_HEIGHT_M = 0.025
"""The puck's length across the fingers [m]."""

PUCK_MASS_KG = 0.03
"""The puck's mass [kg]."""

INDEX_GRIP = 0.97
"""How far from the open hand to the tripod the index closes [-]: a lighter push than the tripod's."""

RELEASE_AT_S = 1.6
"""When the support goes [s] (its weld softens for 0.3 s)."""

PLACE_AT_S = 2.75
"""When the support takes the puck again [s]: once the pads have left it (about 2.69 s).

The support's weld takes the puck back at once to where it started; while the pads still
touch, that 0.1–0.5-mm jerk makes them slide for ~0.08 s. The puck rests in the palm meanwhile.
"""

OPEN_FROM_S, OPEN_BY_S = 2.6, 3.0
"""When the fingers open [s], from and by."""

END_S = 3.3
"""The demonstration's end [s]."""

TOUCH_AT_S = 1.14
"""When the pads touch the puck [s] (measured)."""

LEAVE_AT_S = 2.69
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
    """Pinch the puck with thumb and index, hold it when its support goes, place it, let go."""

    def task(hand: HandModel) -> Task:
        assert hand.grasp_theta_rad is not None
        open_ = np.deg2rad(HUMAN_OPEN_DEG)
        w = np.array([INDEX_GRIP, 0.0, 1.0])[:, None]  # middle and ring stay out of it
        pinch = open_ + w * (hand.grasp_theta_rad - open_)
        # With the object kept over the palm (hands.human_mjcf.tripod) thumb and index arrive together.
        closed = closing(pinch, (CLOSED_AT_S, CLOSED_AT_S, CLOSED_AT_S), OPEN_FROM_S)
        return Task(
            "pinch-and-place",
            "puck",
            RELEASE_AT_S,
            Motion(
                np.append(closed.times_s, [OPEN_BY_S, END_S]),
                np.concatenate([closed.postures_rad, [open_, open_]]),
            ),
            "thumb and index pinch the puck by 1.3 s; its support goes at 1.6 s; the fingers open "
            "from 2.6 s by 3.0 s and the support takes it again at 2.75 s",
            hold_again_at_s=PLACE_AT_S,
        )

    def expected(hand: HandModel) -> tuple[ExpectedPhase, ...]:
        del hand
        pinch = {f: ContactState.FIXED for f in ("index", "thumb")}
        return (ExpectedPhase(0.0, {}), ExpectedPhase(TOUCH_AT_S, pinch), ExpectedPhase(LEAVE_AT_S, {}))

    return StarterScript("pinch-and-place", task, expected, {"task": "pinch-and-place"}, puck)
