"""Byte-level emulators of the hardware, backed by the MuJoCo world (docs/hardware.md).

An Allegro v4 on a python-can virtual bus, WTS-FT fingertips on ptys, fault
injection, and :class:`EmulatedRig`, which connects the real drivers to them;
:class:`HardwareRig` runs the drivers on the real hand with a twin world for the metrics.
"""

from dexskill.sim.emulators.can_emulator import TORQUE_WORLD, AllegroEmulator, EmulatorStats
from dexskill.sim.emulators.faults import NO_FAULTS, BusFaults
from dexskill.sim.emulators.hardware_rig import HardwareRig, TwinHand
from dexskill.sim.emulators.rig import EmulatedRig, RigParts, ServedHand
from dexskill.sim.emulators.wts_emulator import WtsEmulator

__all__ = [
    "NO_FAULTS",
    "TORQUE_WORLD",
    "AllegroEmulator",
    "BusFaults",
    "EmulatedRig",
    "EmulatorStats",
    "HardwareRig",
    "RigParts",
    "ServedHand",
    "TwinHand",
    "WtsEmulator",
]
