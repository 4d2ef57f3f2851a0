"""Errors and TOML configuration loading shared by every layer."""

from dexskill.core.config import as_enum, as_float, as_vector, load_toml, reject_unknown, require
from dexskill.core.errors import (
    CalibrationError,
    ConfigError,
    DeviceError,
    DexskillError,
    GraspError,
    InfeasibleGrasp,
    SafetyStop,
    StoreError,
    UnreachableTarget,
)

__all__ = [
    "CalibrationError",
    "ConfigError",
    "DeviceError",
    "DexskillError",
    "GraspError",
    "InfeasibleGrasp",
    "SafetyStop",
    "StoreError",
    "UnreachableTarget",
    "as_enum",
    "as_float",
    "as_vector",
    "load_toml",
    "reject_unknown",
    "require",
]
