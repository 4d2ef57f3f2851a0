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
# facing the direction it will close in. The curvy bottle's was searched with the rotation
# itself in the loop, so that its contacts start nearer the pads' centres (docs/rotation.md).
SHIPPED_SETUPS: dict[str, GraspSetup] = {
    "bottle": GraspSetup(
        q_preshape=_joints(
            index=[-0.06284, -0.08517, 1.70900, 0.00844],
            middle=[-0.06056, 0.02060, 1.70900, 0.02484],
            ring=[0.00000, -0.19000, -0.17000, -0.22000],
            thumb=[1.39600, 0.47441, 0.58241, 0.32349],
        ),
        object_pos=np.array([0.08770, 0.02845, 0.02488]),
        object_quat=np.array([0.53842, -0.42000, 0.47655, 0.55371]),
    ),
    "curvy-bottle": GraspSetup(
        q_preshape=_joints(
            index=[0.13617, -0.00168, 1.61445, -0.07739],
            middle=[0.01405, -0.19600, 1.53014, 0.59148],
            ring=[0.00000, -0.19000, -0.17000, -0.22000],
            thumb=[1.38004, 0.32922, 0.55687, 0.63374],
        ),
        object_pos=np.array([0.07727, 0.03284, 0.02350]),
        object_quat=np.array([0.41526, -0.52236, -0.47581, -0.57298]),
    ),
    "flat-jar": GraspSetup(
        q_preshape=_joints(
            index=[-0.06178, -0.05809, 1.70900, -0.13321],
            middle=[-0.03148, 0.07771, 1.66853, -0.16157],
            ring=[0.00000, -0.19000, -0.17000, -0.22000],
            thumb=[1.39600, 0.50023, 0.41305, 0.59187],
        ),
        object_pos=np.array([0.08465, 0.00018, 0.01814]),
        object_quat=np.array([0.70260, -0.62843, -0.21451, -0.25577]),
    ),
}

DEFAULT_SETUP = SHIPPED_SETUPS["bottle"]
"""For an object of the user's own: where the regular bottle goes (60 mm across, lying across the fingers)."""


def grasp_setup(spec: ObjectSpec) -> GraspSetup:
    """The shipped setup for a shipped object's name, else the bottle's."""
    return SHIPPED_SETUPS.get(spec.name, DEFAULT_SETUP)
