"""Where the user puts each object in the hand, and how the hand is opened around it.

Seed 001 leaves the initial grasp to the operator ("using the graphical
application to control individually each hand joint", §IV). A
:class:`GraspSetup` stands for that: the open posture of the tripod and the
object's pose in the palm frame while the user holds it. The closing routine
then finds the contacts itself, from touch alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dexskill.control import TRIPOD_PRESHAPE
from dexskill.sim.objects import ObjectSpec
from dexskill.sim.world import AXIS_ACROSS_FINGERS, GRASP_SITE_PALM


@dataclass(frozen=True, eq=False)
class GraspSetup:
    q_preshape: np.ndarray
    object_pos: np.ndarray
    object_quat: np.ndarray


def _joints(*, index: list[float], middle: list[float], ring: list[float], thumb: list[float]) -> np.ndarray:
    return np.array(index + middle + ring + thumb)


OPEN_TRIPOD = GraspSetup(TRIPOD_PRESHAPE, GRASP_SITE_PALM, AXIS_ACROSS_FINGERS)
"""The generic open tripod around a 32-mm-radius object lying across the fingers (docs/world.md)."""

# Found by simulation in the loop (docs/world.md, "Holding the shipped objects"): the object lies
# across the fingers, tilted as the user would hand it over, and every pad sits 3-5 mm off it,
# facing the direction it will close in. Then searched again with the whole rotation experiment in
# the loop, over nominal and ×0.7 / ×1.5 friction and ×0.5 / ×2 mass, so that the contacts start
# near the pads' centres and every variation turns 15° each way (docs/rotation.md).
SHIPPED_SETUPS: dict[str, GraspSetup] = {
    "bottle": GraspSetup(
        q_preshape=_joints(
            index=[0.01907, -0.04438, 1.64205, -0.02428],
            middle=[-0.09795, -0.08127, 1.59084, -0.10731],
            ring=[0.00000, -0.19000, -0.17000, -0.22000],
            thumb=[1.39600, 0.45145, 0.57064, 0.77996],
        ),
        object_pos=np.array([0.07692, 0.00886, 0.02496]),
        object_quat=np.array([0.33875, -0.34298, -0.64559, -0.59231]),
    ),
    "curvy-bottle": GraspSetup(
        q_preshape=_joints(
            index=[0.11381, 0.01264, 1.61468, -0.14615],
            middle=[-0.02278, -0.14315, 1.52980, 0.40319],
            ring=[0.00000, -0.19000, -0.17000, -0.22000],
            thumb=[1.38037, 0.38589, 0.57443, 0.68474],
        ),
        object_pos=np.array([0.07812, 0.03032, 0.02224]),
        object_quat=np.array([0.42787, -0.54080, -0.48641, -0.53653]),
    ),
    "flat-jar": GraspSetup(
        q_preshape=_joints(
            index=[-0.07155, -0.16705, 1.44864, 0.52720],
            middle=[-0.04525, 0.07422, 1.50116, -0.13391],
            ring=[0.00000, -0.19000, -0.17000, -0.22000],
            thumb=[1.39219, 0.42616, 0.51719, 0.60883],
        ),
        object_pos=np.array([0.07704, 0.00588, 0.02696]),
        object_quat=np.array([0.68658, -0.65008, -0.21121, -0.24776]),
    ),
}

DEFAULT_SETUP = SHIPPED_SETUPS["bottle"]
"""For an object of the user's own: where the regular bottle goes (60 mm across, lying across the fingers)."""


def grasp_setup(spec: ObjectSpec) -> GraspSetup:
    """The shipped setup for a shipped object's name, else the bottle's."""
    return SHIPPED_SETUPS.get(spec.name, DEFAULT_SETUP)
