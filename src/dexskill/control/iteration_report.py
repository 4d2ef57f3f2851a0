"""What one iteration of Algorithm 1 did: :class:`StepStatus` and :class:`IterationReport`."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from dexskill.control.direction import Direction
from dexskill.hands.allegro import Finger


class StepStatus(Enum):
    """What an iteration did."""

    MOVED = "moved"
    HELD = "held"  # a stop command: only the force adjustment ran
    WORKSPACE_LIMIT = "workspace-limit"
    SENSOR_EDGE = "sensor-edge"  # a contact reached the edge of its pad: turning on would lose it
    WEAK_GRIP = (
        "weak-grip"  # a finger's force fell below weak_grip_n: the turn waits, force regulation goes on
    )
    FORCE_CEILING = "force-ceiling"
    TOUCH_LOST = "touch-lost"  # one finger feels nothing: the turn waits, the other two hold the grip
    CONTACT_LOST = "contact-lost"  # the controller stopped: too few fingers feel the object


@dataclass(frozen=True, eq=False)
class IterationReport:
    """One iteration of Algorithm 1: what was read, decided and commanded.

    Attributes:
        iteration: the controller's iteration count after this one.
        time_s: the hand's time [s] when the report was made.
        direction: the direction commanded.
        status: what the iteration did.
        forces_n: the tactile force of each regulated finger read at its start [N].
        q_command: the joint targets in force after it [rad] (16,).
        virtual_points_palm: each finger's virtual contact point in the palm frame [m] (3,).
        blocked: the fingers that caused the status (out of workspace, at the edge, weak, overloaded, lost).
        reason: one line saying why, empty for a plain move.
        targets_n: each regulated finger's force target this iteration [N] (the thumb's
            online statics estimate where the regulation asks for one); empty when the
            iteration ended before targets were set (a lost contact, a stopped controller).
    """

    iteration: int
    time_s: float
    direction: Direction
    status: StepStatus
    forces_n: dict[Finger, float]
    q_command: np.ndarray
    virtual_points_palm: dict[Finger, np.ndarray]
    blocked: tuple[Finger, ...] = ()
    reason: str = ""
    targets_n: dict[Finger, float] = field(default_factory=dict)

    @property
    def moved(self) -> bool:
        """Whether joint targets were sent: a move, a hold or a back-off."""
        return self.status in (
            StepStatus.MOVED,
            StepStatus.HELD,
            StepStatus.FORCE_CEILING,
            StepStatus.TOUCH_LOST,
        )
