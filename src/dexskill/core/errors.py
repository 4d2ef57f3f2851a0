"""The exception hierarchy: one root, one subclass per area.

Expected failures inside a computation (an infeasible grasp, an unreachable
target) are returned as values; these exceptions are for input that breaks a
precondition and for errors the caller cannot continue from.
"""

from __future__ import annotations


class DexskillError(Exception):
    """Root of every error dexskill raises on purpose."""


class ConfigError(DexskillError, ValueError):
    """User input (a TOML file, a CLI option, a constructor argument) is invalid.

    The message names the field and what is allowed.
    """


class GraspError(DexskillError):
    """A grasp does not meet a mathematical precondition (e.g. W is rank deficient)."""


class UnreachableTarget(DexskillError):
    """A kinematic target lies outside the reachable workspace."""


class CalibrationError(DexskillError):
    """A calibration could not be fitted or loaded."""


class StoreError(DexskillError):
    """The skill store is unreadable, corrupt or of an unknown schema version."""


class DeviceError(DexskillError):
    """A device (glove, tactile sensor, hand) misbehaved or sent a bad frame."""


class SafetyStop(DexskillError):
    """A controller stopped because a safety limit was crossed."""


class SimulationError(DexskillError):
    """The physics diverged or stalled: non-finite state, time running backwards, or a wall-clock limit."""
