"""The WTS-FT driver on a pty the test writes by hand: frames, garbage, silence, a mute port."""

from __future__ import annotations

import contextlib
import os
import tty

import numpy as np
import pytest
import serial

from dexskill.core.errors import ConfigError
from dexskill.devices import wts_protocol as wts
from dexskill.devices.wts_ft import SensorUnplugged, WtsFt


@pytest.fixture
def pty():
    master, slave = os.openpty()
    tty.setraw(slave)
    name = os.ttyname(slave)
    yield master, name
    for fd in (master, slave):
        with contextlib.suppress(OSError):
            os.close(fd)


def _sensor(name: str, timeout_s: float = 0.1) -> WtsFt:
    return WtsFt(serial.Serial(name, 115200, timeout=timeout_s), name, timeout_s=timeout_s)


def test_frames_arrive_through_garbage_and_corruption(pty):
    master, name = pty
    counts = np.arange(32, dtype=np.uint16).reshape(8, 4) * 100
    broken = bytearray(wts.encode_frame(counts, 7))
    broken[30] ^= 0xFF
    with _sensor(name) as sensor:  # opening flushes the port: write after it
        os.write(master, b"\x01\x02garbage" + wts.encode_frame(counts, 5) + bytes(broken) + b"\xaa\xaa")
        os.write(master, wts.encode_frame(counts + 1, 9))
        frame = sensor.poll(wait_for_ms=9, wait_s=1.0)
        assert frame.timestamp_s == pytest.approx(0.009)
        assert np.array_equal(frame.counts, counts + 1)
        assert sensor.stats.frames == 2
        assert sensor.stats.corrupt >= 1  # the broken frame: rejected and counted
        assert sensor.stats.garbage_bytes >= 9


def test_a_silent_stream_is_an_unplugged_sensor_named_by_its_port(pty):
    _, name = pty
    with _sensor(name, timeout_s=0.05) as sensor:
        sensor.start()
        with pytest.raises(SensorUnplugged, match=rf"{name}: no frame for 50 ms"):
            sensor.poll(wait_for_ms=1, wait_s=0.2)


def test_a_port_that_answers_nothing_is_not_a_wts_ft(pty):
    _, name = pty
    with pytest.raises(ConfigError, match=rf"tactile port '{name}' is not a WTS-FT: no reply"):
        WtsFt.open(name, timeout_s=0.05)


def test_a_port_that_does_not_exist_is_named():
    with pytest.raises(ConfigError, match="tactile port '/dev/no-such-tty' cannot be opened"):
        WtsFt.open("/dev/no-such-tty")
