"""Controllers that talk to a hand only through :class:`dexskill.devices.HandInterface`."""

from dexskill.control.initial_grasp import (
    TRIPOD_PRESHAPE,
    ForceGrasp,
    GraspConfig,
    GraspOutcome,
    GraspStatus,
)

__all__ = ["TRIPOD_PRESHAPE", "ForceGrasp", "GraspConfig", "GraspOutcome", "GraspStatus"]
