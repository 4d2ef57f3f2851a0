"""The command's error boundary, as a user meets it: one line on stderr and the documented exit code.

A usage error, Ctrl-C and a killed writer cross the process boundary; the other
refusals run the same entry point in-process (`tests.cli.runner`).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from importlib import import_module
from pathlib import Path

import pytest

from dexskill.cli.output import one_line
from dexskill.core.errors import ConfigError
from dexskill.sim import inspect_recording
from tests.cli.runner import Result, run, run_process

cli_app = import_module("dexskill.cli.app")  # the module; the package's ``app`` is the Typer object


def one_error_line(proc: subprocess.CompletedProcess[str] | Result) -> str:
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert "Traceback" not in proc.stderr
    assert len(lines) == 1, proc.stderr
    return lines[0]


def test_one_line_folds_every_kind_of_whitespace() -> None:
    assert one_line("a\nb\r\n  c\td") == "a b c d"


def test_a_usage_error_is_one_line_naming_the_option() -> None:
    proc = run_process("rotate", "--object", "bottle", "--mass-scale", "heavy")
    assert proc.returncode == 2
    line = one_error_line(proc)
    assert "--mass-scale" in line and "--help" in line


def test_markup_in_a_user_name_prints_as_typed(tmp_path: Path) -> None:
    # Rich would read "[/x]" as a closing tag and raise MarkupError; the console prints it verbatim.
    name = "odd[/x][bold]"
    proc = run("rotate", "--object", name)
    assert proc.returncode == 2
    line = one_error_line(proc)
    assert name in line and "bottle" in line  # the message lists the shipped names


def test_video_without_out_is_refused_instead_of_filming_nothing() -> None:
    proc = run("rotate", "--object", "bottle", "--video")
    assert proc.returncode == 2
    assert "--out" in one_error_line(proc)


def test_out_that_is_a_file_or_under_a_file_is_one_line(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for out in (blocker, blocker / "below"):
        proc = run("rotate", "--object", "bottle", "--out", str(out), "--no-video")
        assert proc.returncode == 2, proc.stderr
        assert str(blocker) in one_error_line(proc)
    assert blocker.read_text() == "x"


def test_unwritable_out_is_one_line(tmp_path: Path) -> None:
    # Root ignores permission bits, but not sysfs, which refuses new directories to everyone.
    if os.geteuid() == 0:
        unwritable = Path("/sys/dexskill-run")
    else:
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        unwritable = locked / "run"
    proc = run("rotate", "--object", "bottle", "--out", str(unwritable), "--no-video")
    assert proc.returncode == 2
    line = one_error_line(proc)
    assert str(unwritable) in line
    assert "not permitted" in line or "permission denied" in line.lower()


def test_out_holding_a_run_is_refused_and_kept(tmp_path: Path) -> None:
    (tmp_path / "metrics.json").write_text('{"previous": true}\n')
    proc = run("rotate", "--object", "bottle", "--out", str(tmp_path), "--no-video")
    assert proc.returncode == 2
    line = one_error_line(proc)
    assert "--overwrite" in line and "metrics.json" in line
    assert (tmp_path / "metrics.json").read_text() == '{"previous": true}\n'


def test_a_bug_is_exit_3_with_the_traceback_in_the_log(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def planted(**_kwargs: object) -> None:
        raise ZeroDivisionError("planted\nacross lines")

    log = tmp_path / "internal.log"
    monkeypatch.setenv("DEXSKILL_LOG", str(log))
    monkeypatch.setattr(cli_app, "app", planted)
    with pytest.raises(SystemExit) as exit_info:
        cli_app.main()
    assert exit_info.value.code == 3
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert lines == [f"internal error: ZeroDivisionError: planted across lines; traceback in {log}"]
    assert "Traceback" in log.read_text() and "planted" in log.read_text()
    assert captured.out == ""


def test_a_project_error_is_exit_2_in_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def bad(**_kwargs: object) -> None:
        raise ConfigError("thing.toml: [object] mass_kg: must be <= 10 kg,\ngot 1e+20")

    monkeypatch.setattr(cli_app, "app", bad)
    with pytest.raises(SystemExit) as exit_info:
        cli_app.main()
    assert exit_info.value.code == 2
    assert capsys.readouterr().err.splitlines() == [
        "error: thing.toml: [object] mass_kg: must be <= 10 kg, got 1e+20"
    ]


def test_ctrl_c_exits_130_and_names_what_was_kept(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "dexskill", "rotate", "--object", "bottle", "--out", str(out), "--no-video"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60.0
    while not (out / "recording.h5").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert "Traceback" not in stderr
    assert lines[-1].startswith("interrupted; kept: ") and str(out / "recording.h5") in lines[-1]


def test_a_recording_left_by_a_killed_writer_is_refused_by_name_then_replaced_with_overwrite(
    tmp_path: Path,
) -> None:
    leftover = tmp_path / "run.h5"
    with subprocess.Popen(
        [sys.executable, "-c", KILLED_WRITER, str(leftover)],
        stdout=subprocess.PIPE,
        text=True,
        cwd=Path(__file__).resolve().parents[2],  # the writer imports tests.sim
    ) as writer:
        assert writer.stdout is not None and writer.stdout.readline().strip() == "written"
        writer.kill()
    assert not inspect_recording(leftover).closed
    grasp = ("sim", "grasp", "--object", "bottle", "--hold", "0.1", "--record", str(leftover))
    proc = run(*grasp)
    assert proc.returncode == 2
    line = one_error_line(proc)
    assert str(leftover) in line and "--overwrite" in line
    assert not inspect_recording(leftover).closed  # refused, kept as it was
    proc = run(*grasp, "--overwrite")
    assert proc.returncode in (0, 1), proc.stderr
    info = inspect_recording(leftover)
    assert info.closed and info.complete and len(info.episodes) == 1


KILLED_WRITER = """
import sys
import numpy as np
from dexskill.sim.recorder import Recorder
from tests.sim.test_recorder import random_step
recorder = Recorder(sys.argv[1], flush_interval_s=0.0)
recorder.begin_episode("killed")
rng = np.random.default_rng(0)
for k in range(5):
    recorder.append(random_step(rng, 0.003 * k))
print("written", flush=True)
import time
time.sleep(60)
"""
