"""The WTS-FT serial protocol: packets, their CRC, and a parser that resynchronises after garbage.

A packet is ``AA AA AA``, a command byte, a uint16 LE payload size, the payload
and a CRC-16 (LE) over everything before it (reference §4.1). A frame (command
0x00) holds a uint32 LE timestamp [ms], a flags byte and 32 uint16 LE cells,
row by row from the proximal row, x (the 4 columns) fastest. Both the driver
(:mod:`dexskill.devices.wts_ft`) and the emulator read and write through here.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

import numpy as np

from dexskill.core.errors import DeviceError
from dexskill.devices.tactile import COLUMNS, FULL_SCALE_COUNTS, ROWS, TEXEL_PITCH_M

PREAMBLE = b"\xaa\xaa\xaa"
CMD_FRAME = 0x00
CMD_LOOP = 0x06
CMD_READ_FRAME = 0x20
CMD_START = 0x21
CMD_STOP = 0x22
CMD_MATRIX_INFO = 0x30
CMD_SYSTEM_INFO = 0x50
CMD_GET_TAG = 0x52
MAX_PAYLOAD = 1024
"""Longest payload the parser accepts; a longer size field is garbage."""
CELL_UNITS_M = 1e-5
"""The matrix-info reply gives cell sizes in units of 10 µm."""
EXPECTED_MATRIX = (COLUMNS, ROWS, round(TEXEL_PITCH_M / CELL_UNITS_M), round(TEXEL_PITCH_M / CELL_UNITS_M))


def _table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
        table.append(crc & 0xFFFF)
    return tuple(table)


_TABLE = _table()


def crc16(data: bytes | bytearray) -> int:
    """The WTS CRC-16: the 0x1021 table, applied as ``T[(crc ^ b) & 0xFF] ^ (crc >> 8)`` from 0xFFFF.

    Args:
        data: the bytes from the preamble to the payload's end.

    Returns:
        The CRC, 0 … 0xFFFF.
    """
    crc = 0xFFFF
    for b in data:
        crc = _TABLE[(crc ^ b) & 0xFF] ^ (crc >> 8)
    return crc


def encode_packet(command: int, payload: bytes = b"") -> bytes:
    """A whole packet.

    Args:
        command: the command byte.
        payload: its payload, at most :data:`MAX_PAYLOAD` bytes.

    Returns:
        Preamble, command, size, payload and CRC.
    """
    head = PREAMBLE + struct.pack("<BH", command, len(payload)) + payload
    return head + struct.pack("<H", crc16(head))


def encode_frame(counts: np.ndarray, timestamp_ms: int, flags: int = 0) -> bytes:
    """A frame packet (command 0x00) of one pad.

    Args:
        counts: (ROWS, COLUMNS) counts, 0 … 4095.
        timestamp_ms: the sensor's clock [ms], wrapped to uint32.
        flags: the flags byte.

    Returns:
        The 77-byte packet.
    """
    cells = np.asarray(counts, dtype="<u2").reshape(ROWS * COLUMNS)
    payload = struct.pack("<IB", timestamp_ms & 0xFFFFFFFF, flags) + cells.tobytes()
    return encode_packet(CMD_FRAME, payload)


@dataclass(frozen=True)
class Packet:
    """One packet that passed its CRC."""

    command: int
    payload: bytes


@dataclass(frozen=True)
class FramePayload:
    """A decoded frame: the sensor's timestamp [ms] and the counts (ROWS, COLUMNS)."""

    timestamp_ms: int
    counts: np.ndarray


def decode_frame(payload: bytes) -> FramePayload:
    """The timestamp and counts of a frame payload.

    Args:
        payload: a command-0x00 payload, 5 + 64 bytes.

    Returns:
        The frame.

    Raises:
        DeviceError: a payload of the wrong length or counts above 4095.
    """
    if len(payload) != 5 + 2 * ROWS * COLUMNS:
        raise DeviceError(f"WTS-FT frame payload must be {5 + 2 * ROWS * COLUMNS} bytes, got {len(payload)}")
    (stamp,) = struct.unpack_from("<I", payload)
    counts = np.frombuffer(payload, dtype="<u2", offset=5).reshape(ROWS, COLUMNS)
    if counts.max() > FULL_SCALE_COUNTS:
        raise DeviceError(f"WTS-FT frame holds a count of {counts.max()}, above {FULL_SCALE_COUNTS}")
    return FramePayload(stamp, counts.astype(np.uint16))


@dataclass
class PacketParser:
    """Bytes in, packets out: a bad CRC or size drops one byte and searches for the next preamble."""

    buffer: bytearray = field(default_factory=bytearray)
    corrupt: int = 0
    """Packets whose CRC or size failed."""
    garbage_bytes: int = 0
    """Bytes skipped while searching for a preamble."""

    def feed(self, data: bytes) -> list[Packet]:
        """Add bytes; return the packets now complete.

        Args:
            data: bytes read from the port.

        Returns:
            The complete, CRC-checked packets, in order.
        """
        self.buffer += data
        out: list[Packet] = []
        buf = self.buffer
        while True:
            start = buf.find(PREAMBLE)
            if start < 0:
                keep = 2 if buf.endswith(b"\xaa\xaa") else 1 if buf.endswith(b"\xaa") else 0
                self.garbage_bytes += len(buf) - keep
                del buf[: len(buf) - keep]
                return out
            if start:
                self.garbage_bytes += start
                del buf[:start]
            if len(buf) < 6:
                return out
            command, size = struct.unpack_from("<BH", buf, 3)
            if size > MAX_PAYLOAD:
                self.corrupt += 1
                del buf[:1]
                continue
            end = 6 + size + 2
            if len(buf) < end:
                later = _complete_packet_after(buf)
                if later < 0:
                    return out
                # A header that claims more than has come, before a whole packet: it was garbage.
                self.corrupt += 1
                self.garbage_bytes += later
                del buf[:later]
                continue
            if not _crc_holds(buf, size):
                self.corrupt += 1
                del buf[:1]
                continue
            out.append(Packet(command, bytes(buf[6 : 6 + size])))
            del buf[:end]


def _crc_holds(buf: bytearray, size: int, start: int = 0) -> bool:
    (crc,) = struct.unpack_from("<H", buf, start + 6 + size)
    return bool(crc == crc16(buf[start : start + 6 + size]))


def _complete_packet_after(buf: bytearray) -> int:
    """Where the first whole, CRC-checked packet after the buffer's start begins; −1 if none has come."""
    start = buf.find(PREAMBLE, 1)
    while start >= 0 and len(buf) - start >= 8:
        (size,) = struct.unpack_from("<H", buf, start + 4)
        if size <= MAX_PAYLOAD and len(buf) - start >= 8 + size and _crc_holds(buf, size, start):
            return start
        start = buf.find(PREAMBLE, start + 1)
    return -1
