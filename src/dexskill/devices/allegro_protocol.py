"""The Allegro v4 CAN protocol: message ids, scales and the bytes of each frame (docs/hardware.md).

CAN 2.0A at 1 Mbit/s, 11-bit ids: arbitration id = (message id << 2) | device id.
Positions and torques are four int16 little-endian per finger (index, middle,
ring, thumb), 333.3/65536 degrees and 1/1200 of full PWM per count. Both the
driver (:mod:`dexskill.devices.allegro_can`) and the emulator
(:mod:`dexskill.sim.emulators`) read and write the bytes through this module.
The v2/v3 legacy protocol is refused (:func:`check_protocol`).
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass

import numpy as np

from dexskill.core.errors import ConfigError, DeviceError

BITRATE = 1_000_000
MSG_SERVO_ON = 0x40
MSG_SERVO_OFF = 0x41
MSG_TORQUE = 0x60
"""Set torque of finger f is 0x60 + f."""
MSG_POSITION = 0x20
"""Position of finger f is 0x20 + f."""
MSG_SET_PERIOD = 0x81
MSG_HAND_INFO = 0x80
MSG_SERIAL = 0x88

RAD_PER_COUNT = 333.3 / 65536 * np.pi / 180
"""Joint angle of one encoder count [rad] (≈ 0.005086°)."""
PWM_PER_NM = 1200.0
"""Torque counts per N·m: full PWM duty is 1200 counts, taken as 1 N·m (a convention, not a calibration)."""
V4_PWM_LIMITS = np.array([375, 675, 450, 285] * 3 + [525, 405, 270, 270], dtype=float)
"""The stock v4 driver's per-joint PWM clamps [counts], joint order index … thumb."""
N_FINGERS = 4
_INT16 = struct.Struct("<4h")


class Protocol(enum.Enum):
    """The Allegro's CAN protocols."""

    V4 = "v4"
    LEGACY = "v3"


def check_protocol(name: str) -> Protocol:
    """The protocol a user asked for; only v4 is driven.

    Args:
        name: "v4", or "v2"/"v3" (the SimLab legacy protocol).

    Returns:
        :attr:`Protocol.V4`.

    Raises:
        ConfigError: for v2/v3 (other ids, big-endian torques, per-hand zero offsets) or an unknown name.
    """
    if name == Protocol.V4.value:
        return Protocol.V4
    if name in ("v2", "v3"):
        raise ConfigError(
            f"protocol {name!r}: the v2/v3 (SimLab) CAN protocol is not supported — it uses other ids "
            "((cmd << 6) | (to << 3) | from), big-endian torques and per-hand zero.yaml offsets; "
            "allowed: 'v4' (hands with serial SAH040…)"
        )
    raise ConfigError(f"protocol {name!r} is unknown; allowed: 'v4'")


def arbitration_id(message: int, device: int = 0) -> int:
    """The 11-bit CAN id of a message.

    Args:
        message: the message id (``MSG_*``, plus the finger for torques and positions).
        device: the hand's device id, 0 … 3.

    Returns:
        (message << 2) | device.
    """
    return ((message << 2) | device) & 0x7FF


def message_of(can_id: int) -> tuple[int, int]:
    """The message id and device id of a received CAN id.

    Args:
        can_id: the arbitration id.

    Returns:
        (message id, device id).
    """
    return can_id >> 2, can_id & 0x3


def encode_counts(counts: np.ndarray) -> bytes:
    """Four int16 counts as the 8 payload bytes (little-endian).

    Args:
        counts: four whole numbers in −32768 … 32767, shape (4,).

    Returns:
        The payload.
    """
    return _INT16.pack(*(int(c) for c in counts))


def decode_counts(data: bytes | bytearray) -> np.ndarray:
    """The four int16 counts of an 8-byte payload.

    Args:
        data: the payload.

    Returns:
        The counts (int), shape (4,).

    Raises:
        DeviceError: a payload that is not 8 bytes.
    """
    if len(data) != 8:
        raise DeviceError(f"Allegro frame payload must be 8 bytes, got {len(data)}")
    return np.array(_INT16.unpack(bytes(data)), dtype=int)


def positions_to_counts(q_rad: np.ndarray) -> np.ndarray:
    """Joint angles as encoder counts, rounded and saturated to int16.

    Args:
        q_rad: joint angles [rad], any shape.

    Returns:
        Counts (int), the shape of ``q_rad``.
    """
    return np.clip(np.rint(np.asarray(q_rad) / RAD_PER_COUNT), -32768, 32767).astype(int)


def torques_to_counts(tau_nm: np.ndarray, limits_counts: np.ndarray) -> np.ndarray:
    """Joint torques as PWM counts, clamped per joint.

    Args:
        tau_nm: joint torques [N·m], shape (16,).
        limits_counts: each joint's clamp [counts], shape (16,).

    Returns:
        Counts (int), shape (16,).
    """
    counts = np.rint(np.asarray(tau_nm) * PWM_PER_NM)
    return np.clip(counts, -limits_counts, limits_counts).astype(int)


@dataclass(frozen=True)
class HandInfo:
    """The hand-info reply: versions, side, temperature and status bits."""

    hardware_version: int
    firmware_version: int
    left: bool
    temperature_c: int
    servo_on: bool
    over_temperature: bool
    internal_fault: bool

    def to_bytes(self) -> bytes:
        """The 8-byte payload the hand sends.

        Returns:
            The payload.
        """
        status = int(self.servo_on) | int(self.over_temperature) << 1 | int(self.internal_fault) << 2
        return struct.pack(
            "<HHBbBx",
            self.hardware_version,
            self.firmware_version,
            int(self.left),
            self.temperature_c,
            status,
        )

    @classmethod
    def from_bytes(cls, data: bytes | bytearray) -> HandInfo:
        """Parse the hand-info payload.

        Args:
            data: the payload, at least 7 bytes.

        Returns:
            The hand info.

        Raises:
            DeviceError: a payload shorter than 7 bytes.
        """
        if len(data) < 7:
            raise DeviceError(f"Allegro hand-info reply must be at least 7 bytes, got {len(data)}")
        hw, fw, side, temp, status = struct.unpack("<HHBbB", bytes(data[:7]))
        return cls(hw, fw, bool(side), temp, bool(status & 1), bool(status & 2), bool(status & 4))


def period_payload(position_ms: int) -> bytes:
    """The set-period payload: positions every ``position_ms``, IMU and temperature off.

    Args:
        position_ms: the position stream's period [ms]; 0 stops it.

    Returns:
        Three uint16 little-endian, 6 bytes.
    """
    return struct.pack("<HHH", position_ms, 0, 0)
