"""Where the user puts an object in the hand, and how the hand is opened around it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dexskill.sim.objects import ObjectSpec
from dexskill.sim.world import World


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

    def world(self, spec: ObjectSpec, *, seed: int = 0) -> World:
        """A world with ``spec`` held where this setup puts it and the hand open, commanded to stay.

        Args:
            spec: the object (its friction and mass as the run wants them).
            seed: the tactile noise's seed.

        Returns:
            The world, at time 0, the object held by the user's weld.
        """
        world = World(
            spec,
            q_initial=self.q_preshape,
            object_pos=self.object_pos,
            object_quat=self.object_quat,
            rng=np.random.default_rng(seed),
        )
        world.command_joints(self.q_preshape)
        return world
