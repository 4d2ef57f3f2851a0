"""The protocol between a controller and a hand: simulated or real (docs/architecture.md).

A controller reads joint positions and tactile frames, commands joint
targets and advances time — nothing else. :class:`dexskill.sim.World`
implements it; a hardware driver (Allegro over CAN, WTS-FT over USB) will
implement the same methods, so a controller runs unchanged on either.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from dexskill.devices.tactile import TactileFrame


@runtime_checkable
class HandInterface(Protocol):
    """What a controller may use of a hand. Joint order index, middle, ring, thumb (0–15)."""

    @property
    def control_period_s(self) -> float:
        """Time advanced by one :meth:`step` [s] (3 ms on the Allegro)."""
        ...

    @property
    def time_s(self) -> float:
        """The hand's clock [s]."""
        ...

    def joint_positions(self) -> np.ndarray:
        """Measured joint positions [rad], shape (16,)."""
        ...

    def tactile_frames(self) -> Sequence[TactileFrame]:
        """The latest frame of each pad: index, middle, ring, thumb."""
        ...

    def command_joints(self, q_target: np.ndarray) -> None:
        """Set joint position targets; nothing is sent to the hand when a target is refused.

        Args:
            q_target: joint position targets [rad], shape (16,).

        Raises:
            SafetyStop: a target that is not finite or beyond a joint limit.
        """
        ...

    def step(self, n_steps: int = 1) -> None:
        """Advance ``n_steps`` control periods.

        Args:
            n_steps: number of control periods, at least 1.
        """
        ...
