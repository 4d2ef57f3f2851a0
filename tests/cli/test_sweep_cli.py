"""``dexskill sweep``: its JSON and exit codes, ``sweep report``, a sweep killed with SIGKILL and resumed."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from dexskill.experiments.sweep_spec import load_sweep_spec
from tests.cli.runner import run, run_process
from tests.experiments.sweep_helpers import write_spec


def test_a_spec_as_first_word_runs_it_and_help_lists_run_and_report(tmp_path: Path) -> None:
    shown = run("sweep", "--help")
    assert shown.returncode == 0 and "run" in shown.stdout and "report" in shown.stdout
    missing = run("sweep", str(tmp_path / "nothing.toml"), "--out", str(tmp_path / "out"))
    assert missing.returncode == 2 and "nothing.toml" in missing.stderr  # read as run's SPEC.toml


def test_limit_runs_the_first_episodes_and_report_remakes_the_summary(tmp_path: Path) -> None:
    spec = write_spec(tmp_path, 'object = ["flat-jar", "bottle"]\nseed = [0, 1]\nprotocol = "short"')
    result = run(
        "sweep", str(spec), "--out", str(tmp_path / "out"), "--limit", "2", "--workers", "2", "--json"
    )
    assert result.returncode == 0, result.stderr
    doc = json.loads(result.stdout)
    assert (doc["episodes"], doc["ran"], doc["counts"]["ok"], doc["backend"]) == (2, 2, 2, "local")
    table = pq.read_table(tmp_path / "out" / "results.parquet")
    expected = [e.key for e in load_sweep_spec(spec).episodes()[:2]]
    assert table.column("key").to_pylist() == expected
    assert table.column("object").to_pylist() == ["flat-jar", "flat-jar"]
    assert (tmp_path / "out" / "plots" / "distributions.png").is_file()
    # sweep report makes the summary again from the table alone.
    before = (tmp_path / "out" / "summary.md").read_text()
    (tmp_path / "out" / "summary.md").unlink()
    report = run("sweep", "report", str(tmp_path / "out"), "--json")
    assert report.returncode == 0, report.stderr
    assert json.loads(report.stdout)["rows"] == 2 and json.loads(report.stdout)["counts"] == {"ok": 2}
    assert (tmp_path / "out" / "summary.md").read_text() == before and before.startswith("# Sweep spec")


def test_a_failed_episode_exits_0_and_1_under_strict(tmp_path: Path) -> None:
    spec = write_spec(tmp_path, 'object = "bottle"\nfriction_scale = 5.0\nprotocol = "short"')
    plain = run("sweep", "run", str(spec), "--out", str(tmp_path / "a"), "--json")
    assert plain.returncode == 0, plain.stderr
    assert json.loads(plain.stdout)["counts"]["error"] == 1
    strict = run("sweep", str(spec), "--out", str(tmp_path / "b"), "--strict")
    assert strict.returncode == 1
    assert "episode 0 (bottle): error: ConfigError" in strict.stderr and "friction" in strict.stderr


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--workers", "0"], "--workers"),
        (["--workers", "1000000"], "--workers"),
        (["--ray", "127.0.0.1:9"], "--ray 127.0.0.1:9: nothing listens there"),
    ],
)
def test_bad_options_exit_2_with_one_line(tmp_path: Path, args: list[str], needle: str) -> None:
    spec = write_spec(tmp_path, 'object = "bottle"\nprotocol = "short"')
    result = run("sweep", str(spec), "--out", str(tmp_path / "out"), *args)
    assert result.returncode == 2
    assert needle in result.stderr and "Traceback" not in result.stderr


def test_a_bad_spec_and_a_folder_without_results_exit_2_naming_them(tmp_path: Path) -> None:
    spec = write_spec(tmp_path, 'object = "bottle"\nfriction_scale = 20')
    bad = run("sweep", str(spec), "--out", str(tmp_path / "out"))
    assert bad.returncode == 2
    assert bad.stderr.count("\n") == 1 and f"{spec}: axes.friction_scale[0]: must be <= 10" in bad.stderr
    empty = run("sweep", "report", str(tmp_path))
    assert empty.returncode == 2 and "holds no results.parquet" in empty.stderr


def _children(pid: int) -> list[int]:
    """The processes ``pid`` started that are still running (the spawned pool, its resource tracker)."""
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(p) for p in path.read_text().split()] if path.exists() else []


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie that nobody reaps has ended)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def _episode_files(out: Path) -> list[Path]:
    folder = out / "episodes"
    return [p for p in folder.glob("*.parquet") if not p.name.startswith(".")] if folder.is_dir() else []


@pytest.mark.slow
def test_a_sweep_killed_halfway_resumes_to_exactly_one_row_per_episode(tmp_path: Path) -> None:
    spec = write_spec(tmp_path, 'object = ["flat-jar", "bottle"]\nseed = [0, 1, 2, 3, 4]\nprotocol = "short"')
    keys = [e.key for e in load_sweep_spec(spec).episodes()]
    out = tmp_path / "out"
    child = subprocess.Popen(
        [sys.executable, "-m", "dexskill", "sweep", str(spec), "--out", str(out), "--workers", "1"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 90.0
        while len(_episode_files(out)) < 4 and time.monotonic() < deadline and child.poll() is None:
            time.sleep(0.05)
        workers = _children(child.pid)
        child.send_signal(signal.SIGKILL)  # the driver only, as `kill -9 PID` does
        child.wait(timeout=10)
        # Its pool worker notices and exits by itself, without a result to hand anyone.
        deadline = time.monotonic() + 15.0
        while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert workers and not any(_alive(pid) for pid in workers)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(child.pid, signal.SIGKILL)
    written = _episode_files(out)
    assert 4 <= len(written) < len(keys), "the sweep was not killed halfway"
    for path in written:  # every file there is whole: each appeared by rename
        assert pq.read_table(path).num_rows == 1
    resumed = run_process("sweep", str(spec), "--out", str(out), "--resume", "--workers", "2", "--json")
    assert resumed.returncode == 0, resumed.stderr
    doc = json.loads(resumed.stdout)
    assert doc["episodes"] == len(keys) and doc["ran"] == len(keys) - len(written)
    table = pq.read_table(out / "results.parquet")
    assert table.column("key").to_pylist() == keys  # one row per episode, in the spec's order, none twice
    assert table.column("status").to_pylist() == ["ok"] * len(keys)
