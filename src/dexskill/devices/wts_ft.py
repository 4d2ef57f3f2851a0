"""WTS-FT fingertips over USB serial (pyserial): one :class:`WtsFt` per port, :class:`WtsFtSet` for the hand.

Opening a port asks for its matrix info (a port that does not answer 4 × 8
cells of 3.8 mm is not a WTS-FT) and its device tag, which names the finger
(``index``, ``middle``, ``ring``, ``thumb``); :class:`WtsFtSet` checks that the
ports were given in that order. Frames stream (command 0x21); :meth:`WtsFt.poll`
reads what has arrived, and the parser resynchronises after garbage. A port
silent for ``timeout_s`` is unplugged: :class:`SensorUnplugged`.
"""

from __future__ import annotations

import contextlib
import struct
import time
from collections.abc import Sequence
from dataclasses import dataclass
from types import TracebackType

import serial

from dexskill.core.errors import ConfigError, DeviceError
from dexskill.devices import wts_protocol as wts
from dexskill.devices.tactile import TactileFrame
from dexskill.hands.allegro import Finger

FINGER_ORDER = ("index", "middle", "ring", "thumb")
"""The order of the pads, and the device tags that name them."""


class SensorUnplugged(DeviceError):
    """A WTS-FT stopped sending frames or its port vanished."""


@dataclass(frozen=True)
class PortStats:
    """What one port delivered: frames, packets failing their CRC, bytes skipped while resynchronising."""

    frames: int
    corrupt: int
    garbage_bytes: int


class WtsFt:
    """One WTS-FT on a serial port.

    Args:
        port: an open pyserial port.
        name: the port's name, for messages.
        timeout_s: the reply timeout, and a streaming sensor silent this long is unplugged [s].
    """

    def __init__(self, port: serial.Serial, name: str, *, timeout_s: float = 0.1) -> None:
        self._port = port
        self.name = name
        self.timeout_s = timeout_s
        self._parser = wts.PacketParser()
        self.finger: Finger | None = None
        self.frames = 0
        self.latest: TactileFrame = TactileFrame.zeros(0.0)
        self.latest_stamp_ms = -1
        self._last_frame_at = time.monotonic()
        self._streaming = False

    @classmethod
    def open(cls, name: str, *, timeout_s: float = 0.1) -> WtsFt:
        """Open a port at 115200 8N1 and identify the sensor on it.

        Args:
            name: the port (``/dev/ttyACM0``, a pty's slave).
            timeout_s: the reply and silence timeout [s].

        Returns:
            The identified sensor, not yet streaming.

        Raises:
            ConfigError: a port that cannot be opened or holds no WTS-FT, named.
        """
        try:
            port = serial.Serial(name, 115200, timeout=timeout_s)
        except (serial.SerialException, OSError, ValueError) as exc:
            reason = " ".join(str(exc).split())
            raise ConfigError(f"tactile port {name!r} cannot be opened: {reason}") from None
        sensor = cls(port, name, timeout_s=timeout_s)
        try:
            sensor.identify()
        except BaseException:
            port.close()
            raise
        return sensor

    def close(self) -> None:
        """Stop the stream (best effort) and close the port."""
        if self._streaming:
            with contextlib.suppress(serial.SerialException, OSError):
                self._port.write(wts.encode_packet(wts.CMD_STOP))
        self._port.close()

    def __enter__(self) -> WtsFt:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def identify(self) -> Finger:
        """Ask for the matrix info and the device tag; the tag names the finger.

        Returns:
            The finger the sensor's tag names.

        Raises:
            ConfigError: no answer, a matrix other than 4 × 8 cells of 3.8 mm, or an unknown tag.
        """
        info = self._request(wts.CMD_MATRIX_INFO)
        if len(info) < 10:
            raise ConfigError(f"tactile port {self.name!r} is not a WTS-FT: matrix info of {len(info)} bytes")
        matrix = struct.unpack_from("<HHHH", info)
        if matrix != wts.EXPECTED_MATRIX:
            raise ConfigError(
                f"tactile port {self.name!r} is not a WTS-FT of the Allegro's tips: matrix "
                f"{matrix[0]} × {matrix[1]} cells of {matrix[2]}×{matrix[3]} (10 µm), expected "
                f"{wts.EXPECTED_MATRIX[0]} × {wts.EXPECTED_MATRIX[1]} of {wts.EXPECTED_MATRIX[2]}"
            )
        tag = self._request(wts.CMD_GET_TAG).split(b"\0")[0].decode("ascii", "replace").strip().lower()
        if tag not in FINGER_ORDER:
            raise ConfigError(
                f"tactile port {self.name!r}: device tag {tag!r} names no finger; "
                f"allowed: {', '.join(FINGER_ORDER)} (set it with the WTS 'set device tag' command)"
            )
        self.finger = Finger(FINGER_ORDER.index(tag))
        return self.finger

    def _request(self, command: int, payload: bytes = b"") -> bytes:
        """Send a command and return its reply's payload after the status code."""
        try:
            self._port.reset_input_buffer()
            self._port.write(wts.encode_packet(command, payload))
        except (serial.SerialException, OSError) as exc:
            raise ConfigError(f"tactile port {self.name!r}: cannot write: {exc}") from None
        deadline = time.monotonic() + self.timeout_s
        while time.monotonic() < deadline:
            data = self._port.read(max(1, self._port.in_waiting))
            for packet in self._parser.feed(data):
                if packet.command == command:
                    if len(packet.payload) < 2:
                        break
                    (status,) = struct.unpack_from("<H", packet.payload)
                    if status:
                        raise ConfigError(
                            f"tactile port {self.name!r}: command {command:#04x} failed ({status})"
                        )
                    return packet.payload[2:]
        raise ConfigError(
            f"tactile port {self.name!r} is not a WTS-FT: no reply to command {command:#04x} "
            f"within {self.timeout_s:g} s"
        )

    def start(self) -> None:
        """Start periodic frames as fast as the sensor goes (delay 0)."""
        self._port.write(wts.encode_packet(wts.CMD_START, struct.pack("<BH", 0, 0)))
        self._streaming = True
        self._last_frame_at = time.monotonic()

    def request_frame(self) -> None:
        """Ask for one frame now (command 0x20); it arrives with the next :meth:`poll`."""
        self._port.write(wts.encode_packet(wts.CMD_READ_FRAME, b"\x00"))

    def poll(self, *, wait_for_ms: int | None = None, wait_s: float = 0.0) -> TactileFrame:
        """Read what has arrived and return the latest frame.

        Args:
            wait_for_ms: keep reading (up to ``wait_s``) until a frame stamped at least this [ms] arrives.
            wait_s: the longest wait [s].

        Returns:
            The latest frame, its timestamp the sensor's [s].

        Raises:
            SensorUnplugged: the port vanished, or no frame for ``timeout_s``.
        """
        deadline = time.monotonic() + wait_s
        while True:
            try:
                waiting = self._port.in_waiting
                data = self._port.read(waiting) if waiting else b""
            except (serial.SerialException, OSError) as exc:
                raise SensorUnplugged(f"WTS-FT {self._label()}: the port failed ({exc})") from None
            self._take(data)
            if wait_for_ms is None or self.latest_stamp_ms >= wait_for_ms or time.monotonic() >= deadline:
                break
            time.sleep(5e-5)
        if self._streaming and time.monotonic() - self._last_frame_at > self.timeout_s:
            raise SensorUnplugged(
                f"WTS-FT {self._label()}: no frame for {self.timeout_s * 1000:.0f} ms (unplugged?)"
            )
        return self.latest

    def _take(self, data: bytes) -> None:
        for packet in self._parser.feed(data):
            if packet.command == wts.CMD_FRAME:
                payload = packet.payload
            elif packet.command == wts.CMD_READ_FRAME and len(packet.payload) > 2:
                payload = packet.payload[2:]  # a single frame's reply: the status first
            else:
                continue
            try:
                frame = wts.decode_frame(payload)
            except DeviceError:
                self._parser.corrupt += 1
                continue
            self.frames += 1
            self.latest_stamp_ms = frame.timestamp_ms
            self.latest = TactileFrame(frame.counts, frame.timestamp_ms / 1000.0)
            self._last_frame_at = time.monotonic()

    def _label(self) -> str:
        finger = f" ({self.finger.label})" if self.finger is not None else ""
        return f"{self.name}{finger}"

    @property
    def stats(self) -> PortStats:
        """Frames delivered, packets rejected, bytes skipped."""
        return PortStats(self.frames, self._parser.corrupt, self._parser.garbage_bytes)


class WtsFtSet:
    """The four fingertips, in the order index, middle, ring, thumb.

    Args:
        sensors: the identified sensors, in that order.

    Raises:
        ConfigError: not four sensors, or a sensor whose tag names another finger than its place.
    """

    def __init__(self, sensors: Sequence[WtsFt]) -> None:
        if len(sensors) != len(FINGER_ORDER):
            raise ConfigError(
                f"--tactile needs {len(FINGER_ORDER)} ports ({', '.join(FINGER_ORDER)}), got {len(sensors)}"
            )
        for place, sensor in enumerate(sensors):
            if sensor.finger is None or sensor.finger.value != place:
                tag = sensor.finger.label if sensor.finger is not None else "no finger"
                raise ConfigError(
                    f"--tactile: port {sensor.name!r} is the {tag} fingertip, given in the "
                    f"{FINGER_ORDER[place]}'s place; the order is {', '.join(FINGER_ORDER)}"
                )
        self.sensors = tuple(sensors)
        self._stamp0_ms = 0

    @classmethod
    def open(cls, ports: Sequence[str], *, timeout_s: float = 0.1) -> WtsFtSet:
        """Open and identify four ports.

        Args:
            ports: index, middle, ring and thumb ports.
            timeout_s: each port's reply and silence timeout [s].

        Returns:
            The set, not yet streaming.

        Raises:
            ConfigError: a port that cannot be opened, is not a WTS-FT, or is out of order.
        """
        sensors: list[WtsFt] = []
        try:
            for name in ports:
                sensors.append(WtsFt.open(name, timeout_s=timeout_s))
            return cls(sensors)
        except BaseException:
            for s in sensors:
                s.close()
            raise

    def start(self, *, wait_s: float = 0.5) -> None:
        """Start every stream and wait for each pad's first frame.

        Args:
            wait_s: the longest wait for the first frames [s].

        Raises:
            SensorUnplugged: a pad that sends nothing.
        """
        for s in self.sensors:
            s.start()
        deadline = time.monotonic() + wait_s
        for s in self.sensors:
            while s.frames == 0 and time.monotonic() < deadline:
                s.poll(wait_for_ms=0, wait_s=0.02)
                if s.frames == 0:  # the first was lost: ask for one
                    s.request_frame()
            if s.frames == 0:
                raise SensorUnplugged(f"WTS-FT {s.name}: no frame within {wait_s:g} s of the start")
        self._stamp0_ms = min(s.latest_stamp_ms for s in self.sensors)

    def poll(self, since_start_s: float | None = None, *, wait_s: float = 0.05) -> None:
        """Read every port; with ``since_start_s``, wait for the frames of that time since the start.

        Args:
            since_start_s: the time [s] since :meth:`start` whose frames are due (an emulated hand in
                lock step); None reads what is there.
            wait_s: the longest wait [s].
        """
        due = None if since_start_s is None else self._stamp0_ms + round(since_start_s * 1000)
        for s in self.sensors:
            s.poll(wait_for_ms=due, wait_s=wait_s)

    def frames(self) -> tuple[TactileFrame, ...]:
        """The latest frame of each pad."""
        return tuple(s.latest for s in self.sensors)

    @property
    def stats(self) -> tuple[PortStats, ...]:
        """Each port's counters."""
        return tuple(s.stats for s in self.sensors)

    def close(self) -> None:
        """Close every port."""
        for s in self.sensors:
            s.close()
