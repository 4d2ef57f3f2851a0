"""Controllers that see a hand only through :class:`dexskill.devices.HandInterface`: grasp and rotation."""

from dexskill.control.direction import Direction
from dexskill.control.force_regulation import FORCE_RANGE_N, REGULATED_FINGERS, ForceRegulation
from dexskill.control.grasp_monitor import GraspHealth, GraspMonitor
from dexskill.control.initial_grasp import (
    TRIPOD_PRESHAPE,
    Closing,
    ForceGrasp,
    GraspConfig,
    GraspOutcome,
    GraspStatus,
)
from dexskill.control.protocol import PAPER_PROTOCOL, Phase, load_protocol
from dexskill.control.rotation_estimate import RotationEstimator, rigid_increment
from dexskill.control.support import SupportMode, balance_force
from dexskill.control.touch import SensedContact, sense_contacts
from dexskill.control.virtual_contact import (
    DeltaLaw,
    IterationReport,
    StepStatus,
    VirtualContactConfig,
    VirtualContactController,
    delta_d,
)

__all__ = [
    "FORCE_RANGE_N",
    "PAPER_PROTOCOL",
    "REGULATED_FINGERS",
    "TRIPOD_PRESHAPE",
    "Closing",
    "DeltaLaw",
    "Direction",
    "ForceGrasp",
    "ForceRegulation",
    "GraspConfig",
    "GraspHealth",
    "GraspMonitor",
    "GraspOutcome",
    "GraspStatus",
    "IterationReport",
    "Phase",
    "RotationEstimator",
    "SensedContact",
    "StepStatus",
    "SupportMode",
    "VirtualContactConfig",
    "VirtualContactController",
    "balance_force",
    "delta_d",
    "load_protocol",
    "rigid_increment",
    "sense_contacts",
]
