"""Where the user puts an object in the hand, and how the hand is opened around it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class GraspSetup:
    """The open tripod and the object's pose while the user holds it, before the hand closes.

    Attributes:
        q_preshape: the hand's open posture [rad]. (16,)
        object_pos: the object frame's origin in the palm frame [m]. (3,)
        object_quat: the object's orientation in the palm frame (w, x, y, z). (4,)
    """

    q_preshape: np.ndarray
    object_pos: np.ndarray
    object_quat: np.ndarray
