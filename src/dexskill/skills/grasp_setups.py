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


DEFAULT_SETUP = GraspSetup(TRIPOD_PRESHAPE, GRASP_SITE_PALM, AXIS_ACROSS_FINGERS)

_SHIPPED: dict[str, GraspSetup] = {}


def grasp_setup(spec: ObjectSpec) -> GraspSetup:
    """The shipped setup for a shipped object's name, else the default tripod."""
    return _SHIPPED.get(spec.name, DEFAULT_SETUP)
