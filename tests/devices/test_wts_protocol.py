"""The WTS-FT packets: the CRC against the reference's vectors, frames, and resynchronisation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dexskill.core.errors import DeviceError
from dexskill.devices import wts_protocol as wts


@pytest.mark.parametrize(
    ("packet", "crc"),
    [("AAAAAA0102001234", 0x666D), ("AAAAAA010000", 0x10E8), ("AAAAAA060000", 0x2697)],
)
def test_crc_matches_the_reference_vectors(packet, crc):
    assert wts.crc16(bytes.fromhex(packet)) == crc


def _counts(seed: int) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 4096, size=(8, 4)).astype(np.uint16)


def test_a_frame_is_77_bytes_and_decodes_to_its_counts():
    packet = wts.encode_frame(_counts(1), 123456)
    assert len(packet) == 77
    (parsed,) = wts.PacketParser().feed(packet)
    frame = wts.decode_frame(parsed.payload)
    assert frame.timestamp_ms == 123456
    assert np.array_equal(frame.counts, _counts(1))
    # Cells are little-endian: a 12-bit value's high byte is at most 0x0F (reference §4.1).
    assert all(b <= 0x0F for b in packet[6 + 5 + 1 : -2 : 2])


def test_counts_above_full_scale_are_refused():
    payload = bytes(5) + b"\xff\xff" * 32
    with pytest.raises(DeviceError, match="above 4095"):
        wts.decode_frame(payload)


def test_garbage_and_a_broken_frame_are_skipped_and_counted():
    good = [wts.encode_frame(_counts(k), k) for k in range(3)]
    broken = bytearray(good[1])
    broken[20] ^= 0x01
    stream = b"\x00\x13\xaa" + good[0] + bytes(broken) + b"\xaa\xaa\x55" + good[2]
    parser = wts.PacketParser()
    packets = []
    for k in range(0, len(stream), 7):  # as a port would deliver it, in pieces
        packets += parser.feed(stream[k : k + 7])
    assert [wts.decode_frame(p.payload).timestamp_ms for p in packets] == [0, 2]
    assert parser.corrupt >= 1
    assert parser.garbage_bytes >= 3


@settings(max_examples=60, deadline=None)
@given(st.binary(max_size=300), st.integers(0, 2**32 - 1))
def test_a_frame_after_any_garbage_is_found(garbage, stamp):
    # Garbage may look like a header with a large size; enough bytes after it settle every guess.
    parser = wts.PacketParser()
    packets = parser.feed(garbage + wts.encode_frame(_counts(2), stamp))
    packets += parser.feed(bytes(wts.MAX_PAYLOAD + 8))
    stamps = [wts.decode_frame(p.payload).timestamp_ms for p in packets if p.command == wts.CMD_FRAME]
    assert stamp in stamps
