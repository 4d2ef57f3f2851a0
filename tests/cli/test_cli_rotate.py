"""``dexskill rotate`` as a user runs it: bad input ends with a message, never a traceback.

The keyboard test drives a real terminal; the rest run the entry point in-process
(`tests.cli.runner`; test_cli_errors and test_rotate_kill cross the process boundary).
"""

from __future__ import annotations

import json
import pathlib

import pytest

from tests.cli.runner import run


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((), "either --object"),
        (("--object", "bottle", "--all"), "either --object"),
        (("--object", "teapot"), "bottle"),
        (("--object", "bottle", "--mass-scale", "0"), "--mass-scale"),
        (("--object", "bottle", "--protocol", "missing.toml"), "missing.toml"),
    ],
)
def test_bad_arguments_are_named(args: tuple[str, ...], message: str) -> None:
    result = run("rotate", *args, "--json")
    assert result.returncode == 2, result.stderr
    assert message in result.stderr and "Traceback" not in result.stderr
    assert result.stdout == ""


def test_an_object_too_large_for_the_hand_is_refused(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "drum.toml"
    path.write_text('name = "drum"\nshape = "cylinder"\nradius = 0.06\nheight = 0.1\nmass = 0.2\n')
    result = run("rotate", "--object", str(path), "--json")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "too large: 120 mm across" in lines[0] and "drum.toml" in lines[0]


def test_an_object_too_small_to_touch_exits_2_naming_why(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "pea.toml"
    path.write_text('name = "pea"\nshape = "sphere"\nradius = 0.006\nmass = 0.01\n')
    result = run("rotate", "--object", str(path), "--json", "--no-video")
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "too small: 12 mm across" in lines[0]


def test_an_object_too_heavy_to_hold_exits_2_naming_why(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "anvil.toml"
    path.write_text(
        'name = "anvil"\nshape = "cylinder"\nradius = 0.03\nheight = 0.13\nmass = 5.0\nfriction = 1.0\n'
    )
    result = run("rotate", "--object", str(path), "--json", "--no-video")
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "too heavy: 49.1 N of weight" in lines[0]


@pytest.mark.slow
def test_keyboard_turns_then_quits_through_a_real_terminal(tmp_path: pathlib.Path) -> None:
    import os
    import subprocess
    import sys
    import threading
    import time

    master, slave = os.openpty()
    proc = subprocess.Popen(
        [sys.executable, "-m", "dexskill", "rotate", "--object", "flat-jar", "--keyboard", "--no-video"],
        stdin=slave,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    os.close(slave)
    lines: list[str] = []
    live = threading.Event()

    def read_stderr() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            lines.append(line)
            if "keys are live" in line:
                live.set()

    reader = threading.Thread(target=read_stderr, daemon=True)
    reader.start()
    try:
        # A fresh install compiles the world's kernels first: wait for the grasp, not a fixed time,
        # and give up at once if the command ends before it gets there.
        deadline = time.monotonic() + 180
        while not live.wait(timeout=1.0) and reader.is_alive() and time.monotonic() < deadline:
            pass
        assert live.is_set(), "".join(lines)
        os.write(master, b"c")
        time.sleep(1.5)
        os.write(master, b"q")
        proc.wait(timeout=60)
    finally:
        os.close(master)
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        reader.join(timeout=10)
        assert proc.stderr is not None
        if not reader.is_alive():  # closing under a reader still blocked in it would block too
            proc.stderr.close()
    err = "".join(lines)
    assert proc.returncode == 0, err
    assert "cw" in err and "user quit" in err  # a clockwise phase ran, and the user ended it
    assert "Traceback" not in err


@pytest.mark.slow
def test_out_holds_recording_plots_log_and_metrics(tmp_path: pathlib.Path) -> None:
    import csv

    from dexskill.sim import load_episode

    result = run("rotate", "--object", "flat-jar", "--out", str(tmp_path), "--no-video", "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert set(summary) >= {"object", "dropped", "phases", "force_error_rms_n", "max_estimate_error_deg"}
    assert [p["direction"] for p in summary["phases"]] == ["cw", "ccw"]
    for name in ("joints.png", "forces.png", "rotation.png", "metrics.json", "iterations.csv"):
        assert (tmp_path / name).stat().st_size > 0, name
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["phases"][0]["rotation_deg"] == pytest.approx(summary["phases"][0]["rotation_deg"])
    with (tmp_path / "iterations.csv").open() as f:
        rows = list(csv.DictReader(f))
    stages = [r["stage"] for r in rows]
    assert stages[0] == "initial" and stages[-1] == "release" and "cw" in stages and "ccw" in stages
    turning = [r for r in rows if r["status"] == "moved"]
    floors = [float(r["force_floor_n"]) for r in turning]
    assert all(f > 0 for f in floors)  # side by side against the thumb: never all three at F_d
    assert float(turning[0]["true_force_thumb_n"]) > float(turning[0]["force_thumb_n"]) - 0.5
    episode = load_episode(tmp_path / "recording.h5")
    assert episode.attrs["object"] == "flat-jar" and episode.n_steps > 1000


@pytest.mark.parametrize(
    ("force", "message"),
    [
        ("0.2", "--force: must be >= 0.5 N, got 0.2"),
        ("11", "--force: must be <= 10 N, got 11"),
        ("inf", "--force: expected a finite number, got inf"),
    ],
)
def test_a_bad_force_is_one_line_naming_the_option_and_its_range(force: str, message: str) -> None:
    result = run("rotate", "--object", "flat-jar", "--force", force, "--json")
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert lines == [f"error: {message}"], result.stderr
    assert result.stdout == ""


def test_force_sets_f_d_of_the_closing_and_the_turn(tmp_path: pathlib.Path) -> None:
    """``--force 3``: the metrics' targets say 3 N, and the fingers regulated to 3 N, not 5 N."""
    args = ("--object", "flat-jar", "--force", "3", "--out", str(tmp_path), "--no-video", "--json")
    result = run("rotate", *args)
    assert result.returncode == 0, result.stderr
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["force_targets_n"] == {"index": 3.0, "middle": 3.0, "thumb": 3.0}
    assert metrics["phases"] and metrics["phases"][0]["iterations"] > 0
    # The errors are measured from 3 N: had the fingers kept 5 N, index's and middle's mean error
    # would be near +2 N. They share the load with the thumb (the default): they aim at
    # 2 F_d / (1 + c), between 2 and 3 N for the thumb's share c ≤ 2, and sit below 3 N by about
    # as much as the thumb sits above it, still far below 5 N.
    errors = metrics["force_error_mean_n"]
    assert -1.0 < errors["index"] < 0.0 and -1.0 < errors["middle"] < 0.0, errors
    assert 0.0 < errors["thumb"] < 2.0, errors
    aims = metrics["force_target_n"]
    assert 2.0 <= aims["index"] <= 3.0 and 2.0 <= aims["middle"] <= 3.0, aims


def test_sim_grasp_bounds_force_like_rotate() -> None:
    result = run("sim", "grasp", "--object", "bottle", "--force", "0.2", "--json")
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert lines == ["error: --force: must be >= 0.5 N, got 0.2"], result.stderr


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (("--force", "20"), "--force"),
        (("--thumb-force", "0.1"), "--thumb-force"),
        (("--thumb-force", "x"), "--thumb-force"),
    ],
)
def test_an_out_of_range_force_exits_2_in_one_line_naming_the_option(
    args: tuple[str, ...], option: str
) -> None:
    result = run("rotate", "--object", "bottle", "--json", *args)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {option}:")
