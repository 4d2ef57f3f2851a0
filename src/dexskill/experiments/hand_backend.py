"""What a run drives instead of the world: a backend that builds the world and connects a hand to it.

The rotation run (:func:`dexskill.experiments.inhand_rotation.run_rotation`)
reads its metrics from the world's truth and hands the controller a
:class:`CommandedHand`: the world itself, or a driver that reaches the world
through bytes (the emulated CAN bus and WTS-FT ports, docs/hardware.md).
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from typing import Protocol

import numpy as np

from dexskill.devices.hand_interface import HandInterface
from dexskill.planning.setup import GraspSetup
from dexskill.sim.objects import ObjectSpec
from dexskill.sim.world import World


class CommandedHand(HandInterface, Protocol):
    """A hand that also says what it was last commanded (the run's samples log it)."""

    @property
    def q_target(self) -> np.ndarray:
        """The last joint targets sent [rad], shape (16,)."""
        ...


class HandBackend(Protocol):
    """Builds the run's world and connects the hand the controller drives to it."""

    def world(self, setup: GraspSetup, spec: ObjectSpec, *, seed: int) -> World:
        """The run's world, the object held where ``setup`` puts it.

        Args:
            setup: the object's place and the open hand.
            spec: the object.
            seed: the tactile noise's seed.

        Returns:
            The world at time 0.
        """
        ...

    def connect(self, world: World) -> AbstractContextManager[CommandedHand]:
        """The hand on ``world``, open for the run and closed after it.

        Args:
            world: the world :meth:`world` built.

        Returns:
            A context manager that yields the hand.
        """
        ...
