"""The sensor glove of seed 000 §2.3: samples, a feedback channel and three sources.

A :class:`GloveSample` is the 10 sensor angles ψ of one instant and its
timestamp; :data:`CHANNELS` fixes their order. A :class:`GloveSource` yields
samples and takes :class:`GloveFeedback` (the force display's joint torques)
back: :class:`CsvGloveSource` plays a CSV file (:func:`csv_header`),
:class:`SerialGloveSource` reads a serial device, and
:class:`dexskill.devices.glove_emulator.GloveEmulator` is a synthetic user.
docs/glove.md gives the serial line protocol and its checksums.
"""

from __future__ import annotations

import csv
import math
import time
from abc import ABC, abstractmethod
from collections.abc import Iterator
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dexskill.core.errors import ConfigError, DeviceError
from dexskill.core.io import csv_rows, read_text
from dexskill.hands.human import GLOVE_FINGERS, GloveFinger

FloatArray = NDArray[np.float64]


class Channel(Enum):
    """The glove's 10 sensors, in sample order (3 wrist, 3 index, 2 thumb, 2 for the other fingers)."""

    WRIST_FLEXION = "wrist_flexion"
    WRIST_DEVIATION = "wrist_deviation"
    WRIST_ROTATION = "wrist_rotation"
    INDEX_PSI1 = "index_psi1"
    INDEX_PSI2 = "index_psi2"
    INDEX_ABDUCTION = "index_abduction"
    THUMB_PSI1 = "thumb_psi1"
    THUMB_PSI2 = "thumb_psi2"
    OTHERS_PSI1 = "others_psi1"
    OTHERS_PSI2 = "others_psi2"


CHANNELS = tuple(Channel)
N_CHANNELS = 10
FLEX_CHANNELS: dict[GloveFinger, tuple[int, int]] = {
    GloveFinger.INDEX: (3, 4),
    GloveFinger.OTHERS: (8, 9),
    GloveFinger.THUMB: (6, 7),
}
"""Sample indices of (ψ1, ψ2) per glove finger."""

SENSOR_RANGE_DEG = (-180.0, 180.0)
"""Readings [deg] a flex sensor can give: a bend over one joint stays within half a turn either way.

A value outside (720°, or a reading in radians × 57 twice) is a unit or
wrap-around error in the file, not a posture.
"""

FEEDBACK_JOINTS = tuple(f"{finger.label}_theta{j}" for finger in GLOVE_FINGERS for j in (1, 2, 3))
"""Order of the 9 force-display torques: θ1, θ2, θ3 of index, others, thumb."""


class GloveStalled(DeviceError):
    """The glove stopped sending samples (or sends only garbage)."""


@dataclass(frozen=True, eq=False)
class GloveSample:
    """One glove reading: time [s] and the 10 sensor angles ψ [rad] in :data:`CHANNELS` order."""

    t_s: float
    psi_rad: FloatArray

    def __post_init__(self) -> None:
        psi = np.array(self.psi_rad, dtype=float)
        if psi.shape != (N_CHANNELS,):
            raise DeviceError(f"a glove sample has {N_CHANNELS} sensor angles, got shape {psi.shape}")
        if not (math.isfinite(self.t_s) and np.all(np.isfinite(psi))):
            bad = [c.value for c, v in zip(CHANNELS, psi, strict=True) if not math.isfinite(v)]
            raise DeviceError(
                f"glove sample at t = {self.t_s:g} s: non-finite "
                + (f"sensor angles {', '.join(bad)}" if bad else "time")
            )
        lo, hi = np.deg2rad(SENSOR_RANGE_DEG)
        outside = [(c.value, v) for c, v in zip(CHANNELS, psi, strict=True) if not lo <= v <= hi]
        if outside:
            name, value = outside[0]
            raise DeviceError(
                f"glove sample at t = {self.t_s:g} s: {name} = {np.rad2deg(value):.6g} deg is outside the "
                f"sensor range {SENSOR_RANGE_DEG[0]:g}…{SENSOR_RANGE_DEG[1]:g} deg"
            )
        psi.flags.writeable = False
        object.__setattr__(self, "t_s", float(self.t_s))
        object.__setattr__(self, "psi_rad", psi)

    def flex(self, finger: GloveFinger) -> FloatArray:
        """The two flexion angles of one glove finger.

        Args:
            finger: index, others or thumb.

        Returns:
            (ψ1, ψ2) [rad], shape (2,).
        """
        i, j = FLEX_CHANNELS[finger]
        return self.psi_rad[[i, j]]


@dataclass(frozen=True, eq=False)
class GloveFeedback:
    """Force-display torques [N m] (9,) for :data:`FEEDBACK_JOINTS`, at simulation time ``t_s``."""

    t_s: float
    torque_nm: FloatArray

    def __post_init__(self) -> None:
        tau = np.array(self.torque_nm, dtype=float)
        if tau.shape != (len(FEEDBACK_JOINTS),) or not np.all(np.isfinite(tau)):
            shown = ", ".join(f"{v:g}" for v in tau.ravel()[:12]) if tau.size else "nothing"
            raise DeviceError(
                f"glove feedback needs {len(FEEDBACK_JOINTS)} finite torques [N m], got shape "
                f"{tau.shape}: {shown}"
            )
        object.__setattr__(self, "torque_nm", tau)


class GloveSource(ABC):
    """A stream of glove samples with a feedback channel. Use as a context manager or iterate."""

    @abstractmethod
    def read(self) -> GloveSample | None:
        """The next sample; None at the end of a finite stream; GloveStalled when the device went quiet."""

    def send_feedback(self, feedback: GloveFeedback) -> None:  # noqa: B027 - a source may have no actuators
        """Hand the force display's torques to the glove; sources without actuators ignore them.

        Args:
            feedback: the torques for the feedback joints.
        """

    def close(self) -> None:  # noqa: B027 - nothing to release by default
        """Release the device."""

    @property
    def description(self) -> str:
        """Where the samples come from, for logs and recordings."""
        return type(self).__name__

    def __iter__(self) -> Iterator[GloveSample]:
        while (sample := self.read()) is not None:
            yield sample

    def __enter__(self) -> GloveSource:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


# ---------------------------------------------------------------- CSV


def csv_header() -> list[str]:
    """Columns of a glove CSV: ``t_s`` and ``<channel>_deg`` for the 10 channels."""
    return ["t_s", *(f"{c.value}_deg" for c in CHANNELS)]


def write_samples_csv(path: str | Path, samples: list[GloveSample]) -> None:
    """Write samples as a glove CSV (angles in degrees).

    Args:
        path: the CSV file.
        samples: the samples, in time order.
    """
    with Path(path).open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(csv_header())
        for s in samples:
            writer.writerow([f"{s.t_s:.6f}", *(f"{v:.4f}" for v in np.rad2deg(s.psi_rad))])


class CsvGloveSource(GloveSource):
    """Plays back a glove CSV (see :func:`csv_header`); times must increase."""

    def __init__(self, path: str | Path) -> None:
        self._path = Path(path)
        text = read_text(self._path, what="glove CSV")
        rows = csv_rows(text, source=str(self._path))
        if not rows:
            raise ConfigError(f"{self._path} is empty; expected the header {','.join(csv_header())}")
        header, body = [h.strip() for h in rows[0]], rows[1:]
        missing = [c for c in csv_header() if c not in header]
        if missing:
            raise ConfigError(f"{self._path}: missing columns {missing}; a glove CSV has {csv_header()}")
        cols = [header.index(c) for c in csv_header()]
        try:
            data = np.array([[float(r[i]) for i in cols] for r in body], dtype=float).reshape(-1, 11)
        except (ValueError, IndexError) as exc:
            raise ConfigError(f"{self._path}: every row needs 11 numbers ({exc})") from None
        if data.size and not np.all(np.isfinite(data)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(data), axis=1))[0])
            raise ConfigError(f"{self._path}: row {bad + 1} holds NaN or infinite values")
        outside = np.argwhere(np.abs(data[:, 1:]) > SENSOR_RANGE_DEG[1])
        if outside.size:
            row, col = (int(k) for k in outside[0])
            raise ConfigError(
                f"{self._path}: row {row + 1}, {csv_header()[col + 1]} = {data[row, col + 1]:.6g} is outside "
                f"the sensor range {SENSOR_RANGE_DEG[0]:g}…{SENSOR_RANGE_DEG[1]:g} deg"
            )
        if data.shape[0] > 1 and np.any(np.diff(data[:, 0]) <= 0):
            raise ConfigError(f"{self._path}: t_s must increase from row to row")
        self._data = data.reshape(-1, 11)
        self._i = 0

    @property
    def description(self) -> str:
        """Where the samples come from (``csv:<path>``)."""
        return f"csv:{self._path}"

    def read(self) -> GloveSample | None:
        """The next row of the file as a sample.

        Returns:
            The sample, or None after the last row.
        """
        if self._i >= self._data.shape[0]:
            return None
        row = self._data[self._i]
        self._i += 1
        return GloveSample(float(row[0]), np.deg2rad(row[1:]))


# ---------------------------------------------------------------- serial line protocol


def checksum(body: str) -> str:
    """NMEA checksum of ``body`` (the text between the message type's first character and ``*``).

    Args:
        body: the line's text before ``*``.

    Returns:
        The XOR of its bytes as two upper-case hex digits.
    """
    value = 0
    for byte in body.encode("ascii"):
        value ^= byte
    return f"{value:02X}"


def format_sample_line(seq: int, sample: GloveSample) -> str:
    r"""The line a glove sends for ``sample`` (with checksum, ending in ``\r\n``).

    Args:
        seq: the sample's sequence number.
        sample: the sample.

    Returns:
        ``G,seq,t_s,ψ1…ψ10*CS`` with the angles in degrees.
    """
    values = ",".join(f"{v:.3f}" for v in np.rad2deg(sample.psi_rad))
    body = f"G,{seq},{sample.t_s:.4f},{values}"
    return f"{body}*{checksum(body)}\r\n"


def format_feedback_line(seq: int, feedback: GloveFeedback) -> str:
    r"""The line that sends force-display torques to the glove (with checksum, ending in ``\r\n``).

    Args:
        seq: the message's sequence number.
        feedback: the torques.

    Returns:
        ``F,seq,τ1…τ9*CS`` with the torques in N·m.
    """
    values = ",".join(f"{v:.5f}" for v in feedback.torque_nm)
    body = f"F,{seq},{values}"
    return f"{body}*{checksum(body)}\r\n"


def parse_sample_line(line: str) -> GloveSample:
    """A ``G,…`` line as a sample.

    Args:
        line: one line from the glove (the checksum is optional).

    Returns:
        The sample, angles in radians.

    Raises:
        DeviceError: non-ASCII text, a wrong checksum, not a sample line, the
            wrong number of angles, or a value that is not a number.
    """
    text = line.strip()
    if not text.isascii():
        raise DeviceError(f"glove line {text!r} holds non-ASCII characters; the protocol is ASCII")
    if "*" in text:
        text, _, given = text.partition("*")
        if given.upper() != checksum(text):
            raise DeviceError(f"glove line {line.strip()!r}: checksum {given} should be {checksum(text)}")
    fields = text.split(",")
    if fields[0] != "G":
        raise DeviceError(f"glove line {line.strip()!r} is not a sample (expected 'G,seq,t_s,ψ1…ψ10')")
    if len(fields) != 3 + N_CHANNELS:
        raise DeviceError(f"glove line {line.strip()!r} has {len(fields) - 3} angles, expected {N_CHANNELS}")
    try:
        t_s = float(fields[2])
        psi = np.deg2rad(np.array([float(v) for v in fields[3:]]))
    except ValueError as exc:
        raise DeviceError(f"glove line {line.strip()!r}: {exc}") from None
    return GloveSample(t_s, psi)


def parse_feedback_line(line: str) -> GloveFeedback:
    """An ``F,…`` line as force-display torques (as a glove would read it).

    Args:
        line: one feedback line, with its checksum.

    Returns:
        The torques, at time 0.

    Raises:
        DeviceError: non-ASCII text, a bad or missing checksum, not a feedback
            line, or a value that is not a number.
    """
    if not line.strip().isascii():
        raise DeviceError(f"feedback line {line.strip()!r} holds non-ASCII characters; the protocol is ASCII")
    text, _, given = line.strip().partition("*")
    if given.upper() != checksum(text):
        raise DeviceError(f"feedback line {line.strip()!r} has a bad or missing checksum")
    fields = text.split(",")
    if fields[0] != "F" or len(fields) != 2 + len(FEEDBACK_JOINTS):
        raise DeviceError(f"feedback line {line.strip()!r} is not 'F,seq,τ1…τ9'")
    try:
        torques = np.array([float(v) for v in fields[2:]])
    except ValueError as exc:
        raise DeviceError(f"feedback line {line.strip()!r}: {exc}") from None
    return GloveFeedback(0.0, torques)


class SerialGloveSource(GloveSource):
    """A glove on a serial port, read with pyserial.

    ``port`` is a device path or a pyserial URL (``/dev/ttyUSB0``,
    ``loop://``, ``socket://host:port``), or an already open
    ``serial.Serial``. ``timeout_s`` is how long a quiet line is tolerated
    before :class:`GloveStalled`.
    """

    def __init__(
        self,
        port: Any,
        *,
        baudrate: int = 115200,
        timeout_s: float = 0.5,
        max_bad_lines: int = 5,
    ) -> None:
        import serial

        if not (timeout_s > 0):
            raise ConfigError(f"timeout_s must be > 0, got {timeout_s}")
        self._timeout_s = float(timeout_s)
        self._max_bad = int(max_bad_lines)
        if isinstance(port, str):
            try:
                self._port: Any = serial.serial_for_url(port, baudrate=baudrate, timeout=0.01)
            except (serial.SerialException, ValueError) as exc:
                raise DeviceError(f"cannot open glove port {port}: {exc}") from None
            self._name = port
        else:
            self._port = port
            self._name = str(getattr(port, "port", port))
        self._buffer = b""
        self._seq = 0
        self.bad_lines = 0

    @property
    def description(self) -> str:
        """Where the samples come from (``serial:<port>``)."""
        return f"serial:{self._name}"

    def _readline(self, deadline: float) -> bytes:
        import serial

        while b"\n" not in self._buffer:
            if time.monotonic() > deadline:
                raise GloveStalled(
                    f"glove on {self._name} sent no complete line for {self._timeout_s:g} s; "
                    "check the cable and that the glove is streaming"
                )
            try:
                waiting = self._port.in_waiting
                chunk = self._port.read(waiting if waiting else 1)
            except (serial.SerialException, OSError) as exc:
                raise GloveStalled(f"glove on {self._name} failed: {exc}") from None
            self._buffer += chunk
        line, _, self._buffer = self._buffer.partition(b"\n")
        return line

    def read(self) -> GloveSample | None:
        """The next well-formed sample line; a few malformed lines are skipped.

        Returns:
            The sample.

        Raises:
            GloveStalled: no complete line within ``timeout_s``, the port failed, or
                ``max_bad_lines`` malformed lines in a row.
        """
        deadline = time.monotonic() + self._timeout_s
        bad = 0
        while True:
            raw = self._readline(deadline)
            try:
                return parse_sample_line(raw.decode("ascii"))
            except (DeviceError, UnicodeDecodeError) as exc:
                bad += 1
                self.bad_lines += 1
                if bad >= self._max_bad:
                    raise GloveStalled(
                        f"glove on {self._name}: {bad} malformed lines in a row, last: {exc}"
                    ) from None

    def send_feedback(self, feedback: GloveFeedback) -> None:
        """Write the torques to the glove as one feedback line.

        Args:
            feedback: the torques for the feedback joints.

        Raises:
            DeviceError: the port refuses the write.
        """
        self._seq += 1
        try:
            self._port.write(format_feedback_line(self._seq, feedback).encode("ascii"))
        except OSError as exc:
            raise DeviceError(f"cannot send feedback to the glove on {self._name}: {exc}") from None

    def close(self) -> None:
        """Close the serial port."""
        self._port.close()
