"""Glove samples, the CSV source and the serial line protocol on a real pty and pyserial's loop://."""

import os
import time
from pathlib import Path

import numpy as np
import pytest
import serial

from dexskill.core.errors import ConfigError, DeviceError
from dexskill.devices.glove import (
    FEEDBACK_JOINTS,
    CsvGloveSource,
    GloveFeedback,
    GloveSample,
    GloveStalled,
    SerialGloveSource,
    checksum,
    csv_header,
    format_sample_line,
    parse_feedback_line,
    parse_sample_line,
    write_samples_csv,
)
from dexskill.hands.human import GloveFinger


def _samples(n: int) -> list[GloveSample]:
    rng = np.random.default_rng(0)
    return [GloveSample(0.01 * k, rng.uniform(-0.5, 1.5, 10)) for k in range(n)]


def test_sample_validation_and_flex_channels() -> None:
    s = GloveSample(0.5, np.arange(10) * 0.1)
    assert np.allclose(s.flex(GloveFinger.INDEX), [0.3, 0.4])
    assert np.allclose(s.flex(GloveFinger.THUMB), [0.6, 0.7])
    assert np.allclose(s.flex(GloveFinger.OTHERS), [0.8, 0.9])
    with pytest.raises(DeviceError, match="10 sensor angles"):
        GloveSample(0.0, np.zeros(9))
    with pytest.raises(DeviceError, match="non-finite sensor angles others_psi2"):
        GloveSample(0.0, np.r_[np.zeros(9), np.nan])
    with pytest.raises(DeviceError, match="= 720 deg is outside the sensor range -180…180 deg"):
        GloveSample(0.0, np.r_[np.zeros(3), np.deg2rad(720.0), np.zeros(6)])


def test_csv_round_trip(tmp_path: Path) -> None:
    samples = _samples(5)
    path = tmp_path / "glove.csv"
    write_samples_csv(path, samples)
    back = list(CsvGloveSource(path))
    assert len(back) == 5
    for a, b in zip(samples, back, strict=True):
        assert b.t_s == pytest.approx(a.t_s)
        assert np.allclose(a.psi_rad, b.psi_rad, atol=np.deg2rad(1e-4))


def test_csv_errors(tmp_path: Path) -> None:
    path = tmp_path / "bad.csv"
    path.write_text("t_s,wrist_flexion_deg\n0,1\n")
    with pytest.raises(ConfigError, match="missing columns"):
        CsvGloveSource(path)
    path.write_text(",".join(csv_header()) + "\n0," + ",".join(["1"] * 9) + ",nan\n")
    with pytest.raises(ConfigError, match="row 1 holds NaN"):
        CsvGloveSource(path)
    path.write_text(",".join(csv_header()) + "\n" + "\n".join(f"{t}," + ",".join(["1"] * 10) for t in (0, 0)))
    with pytest.raises(ConfigError, match="t_s must increase"):
        CsvGloveSource(path)
    path.write_text(",".join(csv_header()) + "\n0," + ",".join(["1"] * 9) + ",-400\n")
    with pytest.raises(ConfigError, match=r"row 1, .*_deg = -400 is outside the sensor range"):
        CsvGloveSource(path)
    path.write_bytes(",".join(csv_header()).encode() + b"\n0," + b",".join([b"1"] * 10) + b"  # caf\xe9\n")
    with pytest.raises(ConfigError, match="not UTF-8"):
        CsvGloveSource(path)


def test_line_protocol_round_trip_and_checksum() -> None:
    sample = _samples(1)[0]
    line = format_sample_line(7, sample)
    assert line.endswith("\r\n")
    body, _, given = line.strip().partition("*")
    assert given == checksum(body)
    parsed = parse_sample_line(line)
    assert np.allclose(parsed.psi_rad, sample.psi_rad, atol=np.deg2rad(1e-3))
    corrupted = line.replace("G,7", "G,8", 1)
    with pytest.raises(DeviceError, match="checksum"):
        parse_sample_line(corrupted)
    # Without a checksum the line is still accepted.
    assert parse_sample_line(body).t_s == pytest.approx(sample.t_s)
    with pytest.raises(DeviceError, match="expected 10"):
        parse_sample_line("G,1,0.0,1,2,3")


@pytest.fixture
def pty_glove():
    """A pseudo-terminal: the test writes the glove's side on ``master``, the source opens the slave."""
    master, slave = os.openpty()
    port = serial.Serial(os.ttyname(slave), baudrate=115200, timeout=0.01)
    yield master, port
    port.close()
    os.close(master)
    os.close(slave)


def test_serial_source_on_a_pty_reads_samples_and_sends_feedback(pty_glove) -> None:
    master, port = pty_glove
    samples = _samples(3)
    text = "".join(format_sample_line(k, s) for k, s in enumerate(samples))
    # A garbled line (line noise at start-up) is skipped, not fatal.
    os.write(master, (b"G,0,garbage\r\n" + text.encode()))
    source = SerialGloveSource(port, timeout_s=0.5)
    got = [source.read() for _ in samples]
    assert source.bad_lines == 1
    for a, b in zip(samples, got, strict=True):
        assert b is not None
        assert b.t_s == pytest.approx(a.t_s, abs=1e-4)
        assert np.allclose(a.psi_rad, b.psi_rad, atol=np.deg2rad(1e-3))
    tau = np.linspace(-0.1, 0.1, len(FEEDBACK_JOINTS))
    source.send_feedback(GloveFeedback(0.03, tau))
    deadline = time.monotonic() + 1.0
    received = b""
    while b"\n" not in received and time.monotonic() < deadline:
        received += os.read(master, 4096)
    assert np.allclose(parse_feedback_line(received.decode()).torque_nm, tau, atol=1e-5)


def test_a_quiet_serial_glove_stalls_with_a_clear_error(pty_glove) -> None:
    master, port = pty_glove
    os.write(master, format_sample_line(0, _samples(1)[0]).encode())
    source = SerialGloveSource(port, timeout_s=0.1)
    assert source.read() is not None
    start = time.monotonic()
    with pytest.raises(GloveStalled, match=r"sent no complete line for 0\.1 s"):
        source.read()
    assert time.monotonic() - start < 1.0


def test_serial_url_loop_and_a_stream_of_garbage() -> None:
    assert SerialGloveSource("loop://").description == "serial:loop://"
    port = serial.serial_for_url("loop://", timeout=0.01)
    source = SerialGloveSource(port, timeout_s=0.2, max_bad_lines=3)
    port.write(format_sample_line(1, _samples(1)[0]).encode())
    assert source.read() is not None
    port.write(b"x\n" * 5)
    with pytest.raises(GloveStalled, match="3 malformed lines in a row"):
        source.read()
    source.close()
    with pytest.raises(DeviceError, match="cannot open glove port"):
        SerialGloveSource("/dev/nonexistent-glove")


def test_a_non_ascii_line_is_a_bad_line_not_a_crash() -> None:
    with pytest.raises(DeviceError, match="holds non-ASCII characters; the protocol is ASCII"):
        parse_sample_line("é,0,0.0000,0,0,0,0,0,0,0,0,0,0*69\n")
    with pytest.raises(DeviceError, match="holds non-ASCII characters"):
        parse_feedback_line("F,1,0,0,0,0,0,0,0,0,τ*00\n")
