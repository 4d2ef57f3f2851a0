"""Which hardware a command means, and the bring-up check: find each device, read a frame, report.

:func:`parse_can` reads ``CHANNEL`` (socketcan), ``pcan:CHANNEL`` or
``virtual:NAME``; :func:`parse_ports` a comma-separated list of four serial
ports, index, middle, ring, thumb. :func:`check_hardware` opens the hand and
the pads, reads one frame from each and moves nothing unless asked; the
result is a :class:`HardwareCheck` with ``to_json()`` (``dexskill hand check``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from dexskill.core.errors import ConfigError
from dexskill.devices.allegro_can import INTERFACES, AllegroCan, AllegroCanConfig, ClockMode, open_bus
from dexskill.devices.wts_ft import FINGER_ORDER, WtsFtSet
from dexskill.hands.allegro import LOWER_LIMITS, UPPER_LIMITS


@dataclass(frozen=True)
class CanChannel:
    """A CAN channel and the python-can interface that opens it."""

    interface: str
    channel: str

    def __str__(self) -> str:
        return self.channel if self.interface == "socketcan" else f"{self.interface}:{self.channel}"


def parse_can(text: str, *, option: str = "--can") -> CanChannel:
    """A channel from ``CHANNEL``, ``pcan:CHANNEL`` or ``virtual:NAME``.

    Args:
        text: what the user typed.
        option: the option's name, for the message.

    Returns:
        The channel.

    Raises:
        ConfigError: an empty channel or an unknown interface.
    """
    interface, sep, channel = text.partition(":")
    if not sep:
        interface, channel = "socketcan", text
    if interface not in INTERFACES:
        raise ConfigError(
            f"{option} {text!r}: interface {interface!r} is unknown; allowed: {', '.join(INTERFACES)}"
        )
    if not channel.strip():
        raise ConfigError(f"{option} {text!r}: give a channel (can0, pcan:PCAN_USBBUS1, virtual:NAME)")
    return CanChannel(interface, channel)


def parse_ports(text: str, *, option: str = "--tactile") -> tuple[str, ...]:
    """Four serial ports, comma-separated, in the order index, middle, ring, thumb.

    Args:
        text: what the user typed.
        option: the option's name, for the message.

    Returns:
        The ports.

    Raises:
        ConfigError: not four non-empty names.
    """
    ports = tuple(p.strip() for p in text.split(","))
    if len(ports) != len(FINGER_ORDER) or not all(ports):
        raise ConfigError(
            f"{option} {text!r}: give {len(FINGER_ORDER)} ports, comma-separated, in the order "
            f"{', '.join(FINGER_ORDER)} (e.g. /dev/ttyACM0,/dev/ttyACM1,/dev/ttyACM2,/dev/ttyACM3)"
        )
    return ports


@dataclass(frozen=True)
class DeviceCheck:
    """One device found: what it is, where, what it said and one reading."""

    device: str
    port: str
    identity: str
    reading: str


@dataclass(frozen=True)
class HardwareCheck:
    """What the bring-up found; ``moved_error_rad``: the worst tracking error of ``--move`` (NaN without)."""

    devices: tuple[DeviceCheck, ...]
    moved_error_rad: float = float("nan")

    def to_json(self) -> dict[str, Any]:
        """The check as JSON.

        Returns:
            ``{"devices": [...], "moved_error_rad": ...}``.
        """
        return {
            "devices": [dataclasses.asdict(d) for d in self.devices],
            "moved_error_rad": None if np.isnan(self.moved_error_rad) else self.moved_error_rad,
        }


CHECK_DRIVER = AllegroCanConfig(clock=ClockMode.REALTIME)
"""The driver's config for the check: its cycle in a thread (a few hundred periods need no process)."""
MOVE_RAD = 0.05
"""How far ``--move`` bends each finger's proximal joint and back [rad]."""


def check_hardware(
    can: CanChannel | None,
    ports: Sequence[str] = (),
    *,
    move: bool = False,
    config: AllegroCanConfig | None = None,
) -> HardwareCheck:
    """Open the hand and the pads, read a frame from each; with ``move``, bend each finger a little and back.

    Args:
        can: the hand's channel, or None to check only the pads.
        ports: the pads' ports, index, middle, ring, thumb (empty: no pads).
        move: bend each finger's proximal joint by :data:`MOVE_RAD` and back (0.6 s).
        config: the driver's config; :data:`CHECK_DRIVER` by default.

    Returns:
        One row per device.

    Raises:
        ConfigError: no such channel, a port that is not a WTS-FT, the pads out of order.
        DeviceError: a device that does not answer.
    """
    rows: list[DeviceCheck] = []
    moved = float("nan")
    tactile = WtsFtSet.open(ports) if ports else None
    try:
        if tactile is not None:
            tactile.start()
            for sensor in tactile.sensors:
                frame = sensor.latest
                rows.append(
                    DeviceCheck(
                        f"WTS-FT {sensor.finger.label if sensor.finger else '?'}",
                        sensor.name,
                        f"tag {FINGER_ORDER[sensor.finger.value] if sensor.finger else '?'}, 4 × 8 cells",
                        f"max {int(frame.counts.max())} counts, sum {frame.forces_n.sum():.3f} N",
                    )
                )
        if can is not None:
            cfg = config or CHECK_DRIVER
            with AllegroCan(open_bus(can.interface, can.channel), cfg) as hand:
                q = hand.joint_positions()
                if move:
                    moved = _wiggle(hand)
                info = hand.hand_info
                identity = (
                    f"v4, hw {info.hardware_version}, fw {info.firmware_version:#06x}, "
                    f"{'left' if info.left else 'right'}, {info.temperature_c} °C"
                    if info is not None
                    else "v4"
                )
                rows.append(
                    DeviceCheck(
                        "Allegro hand",
                        str(can),
                        identity,
                        f"q {np.degrees(q.min()):+.1f}…{np.degrees(q.max()):+.1f} deg",
                    )
                )
    finally:
        if tactile is not None:
            tactile.close()
    return HardwareCheck(tuple(rows), moved)


def _wiggle(hand: AllegroCan) -> float:
    """Bend each finger's proximal joint by MOVE_RAD and back; the worst tracking error at the end [rad]."""
    q0 = hand.joint_positions()
    target = q0.copy()
    target[1::4] += MOVE_RAD
    target = np.clip(target, LOWER_LIMITS, UPPER_LIMITS)
    steps = round(0.3 / hand.control_period_s)
    hand.command_joints(target)
    hand.step(steps)
    error = float(np.max(np.abs(hand.joint_positions() - target)))
    hand.command_joints(np.clip(q0, LOWER_LIMITS, UPPER_LIMITS))
    hand.step(steps)
    return error
