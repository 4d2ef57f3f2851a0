"""A WTS-FT fingertip on a pseudo-terminal: it answers the driver's commands and streams a world's pad.

:class:`WtsEmulator` opens a pty (``os.openpty``); the driver opens its
:attr:`~WtsEmulator.port` as it would ``/dev/ttyACM0``. It answers matrix info
(4 × 8 cells of 3.8 mm, full scale 4095), the device tag (the finger's name),
loop, start and stop; :meth:`~WtsEmulator.publish` writes one frame of the
world's counts while streaming. Faults: a flipped payload byte (the CRC fails),
and the port vanishing (the master closed).
"""

from __future__ import annotations

import contextlib
import os
import select
import struct
import threading
import tty

import numpy as np

from dexskill.devices import wts_protocol as wts
from dexskill.devices.tactile import FULL_SCALE_COUNTS


class WtsEmulator:
    """One emulated fingertip.

    Args:
        tag: the device tag it reports (``index``, ``middle``, ``ring``, ``thumb``, or anything for a test).
        matrix: the matrix info it reports: columns, rows, cell width and height [10 µm].
        corrupt_probability: each frame has one payload byte flipped with this probability.
        rng: draws the corruption.
    """

    def __init__(
        self,
        tag: str,
        *,
        matrix: tuple[int, int, int, int] = wts.EXPECTED_MATRIX,
        corrupt_probability: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.tag = tag
        self.matrix = matrix
        self.corrupt_probability = corrupt_probability
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self.port = os.ttyname(self._slave)
        """The pty's slave: the name the driver opens."""
        self.streaming = False
        self.frames_sent = 0
        self.frames_corrupted = 0
        self.frames_lost = 0
        self.unplugged = False
        self._last: tuple[np.ndarray, int] | None = None
        self._lock = threading.Lock()
        self._parser = wts.PacketParser()
        self._running = True
        self._thread = threading.Thread(target=self._serve, name=f"wts-{tag}", daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Stop answering and close both ends."""
        self._running = False
        self._thread.join(timeout=1.0)
        self.unplug()
        with contextlib.suppress(OSError):
            os.close(self._slave)

    def unplug(self) -> None:
        """The port vanishes: the master closes, nothing more is sent or answered."""
        with self._lock:
            if not self.unplugged:
                self.unplugged = True
                with contextlib.suppress(OSError):
                    os.close(self._master)

    def publish(self, counts: np.ndarray, timestamp_ms: int) -> None:
        """Write one frame if streaming (dropped, and counted, when the port's buffer is full).

        The last frame is kept: a stream that starts begins with it.

        Args:
            counts: the pad's counts (ROWS, COLUMNS).
            timestamp_ms: the sensor's clock [ms].
        """
        self._last = (np.array(counts), timestamp_ms)
        if not self.streaming or self.unplugged:
            return
        self._write(self._maybe_corrupt(wts.encode_frame(counts, timestamp_ms)))
        self.frames_sent += 1

    def _maybe_corrupt(self, packet: bytes) -> bytes:
        """The packet, one of its last 64 payload bytes flipped with ``corrupt_probability``."""
        if not (self.corrupt_probability and self._rng.random() < self.corrupt_probability):
            return packet
        flipped = bytearray(packet)
        flipped[-2 - 1 - int(self._rng.integers(64))] ^= 0x5A  # a cell byte: the CRC no longer holds
        self.frames_corrupted += 1
        return bytes(flipped)

    def _write(self, data: bytes) -> None:
        with self._lock:
            if self.unplugged:
                return
            try:
                os.write(self._master, data)
            except BlockingIOError:
                self.frames_lost += 1
            except OSError:
                self.unplugged = True

    def _serve(self) -> None:
        while self._running and not self.unplugged:
            try:
                ready, _, _ = select.select([self._master], [], [], 0.02)
                if not ready:
                    continue
                data = os.read(self._master, 4096)
            except (OSError, ValueError):
                return
            for packet in self._parser.feed(data):
                self._answer(packet)

    def _answer(self, packet: wts.Packet) -> None:
        ok = struct.pack("<H", 0)
        if packet.command == wts.CMD_MATRIX_INFO:
            self._write(
                wts.encode_packet(packet.command, ok + struct.pack("<5H", *self.matrix, FULL_SCALE_COUNTS))
            )
        elif packet.command == wts.CMD_GET_TAG:
            self._write(wts.encode_packet(packet.command, ok + self.tag.encode("ascii") + b"\0"))
        elif packet.command == wts.CMD_LOOP:
            self._write(wts.encode_packet(packet.command, ok + packet.payload))
        elif packet.command == wts.CMD_START:
            self._write(wts.encode_packet(packet.command, ok))
            self.streaming = True
            if self._last is not None:
                self.publish(*self._last)
        elif packet.command == wts.CMD_READ_FRAME and self._last is not None:
            counts, stamp_ms = self._last
            frame = bytearray(wts.encode_frame(counts, stamp_ms))
            self._write(self._maybe_corrupt(wts.encode_packet(packet.command, ok + bytes(frame[6:-2]))))
        elif packet.command == wts.CMD_STOP:
            self.streaming = False
            self._write(wts.encode_packet(packet.command, ok))
        else:
            self._write(wts.encode_packet(packet.command, struct.pack("<H", 0x0E)))  # E_CMD_UNKNOWN
