"""``dexskill assist`` and ``assist evaluate``: learning into an empty store, the JSON, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import pytest

from dexskill.skills.skill_motions import load_motions
from dexskill.skills.store import SkillStore
from tests.cli.runner import run


@pytest.fixture
def db(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.delenv("DEXSKILL_DB", raising=False)
    return tmp_path / "skills.sqlite"


def one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert "Traceback" not in err and len(lines) == 1, err
    return lines[0]


def test_an_empty_database_learns_the_first_skill_and_recognises_it_the_second_time(db: Path, tmp_path: Path):
    log = tmp_path / "session.h5"
    result = run("assist", "--skills", "press,press", "--db", str(db), "--record", str(log), "--json")
    assert result.returncode == 0, result.stderr
    doc = json.loads(result.stdout)
    first, second = doc["demonstrations"]
    assert first["learned"]["name"] == "learned-1"
    assert any(e["kind"] == "announced" and e["skill"] == "learned-1" for e in second["events"])
    assert "learned" not in second and doc["db_skills_after"] == 1
    with SkillStore(db) as store:
        assert list(load_motions(store)) == ["learned-1"]
    with h5py.File(log, "r") as f:
        assert sorted(f) == ["demo-000-press", "demo-001-press"]
        assert f["demo-001-press"]["posterior"].shape[1] == 2  # learned-1 and unknown
    renamed = run("skill", "rename", "learned-1", "index-press", "--db", str(db))
    assert renamed.returncode == 0, renamed.stderr
    with SkillStore(db) as store:
        assert list(load_motions(store)) == ["index-press"]
    taken = run("skill", "rename", "index-press", "index-press", "--db", str(db))
    assert taken.returncode == 2 and "is taken" in one_line(taken.stderr)


def test_evaluate_reports_the_protocol_with_its_baseline(db: Path, tmp_path: Path):
    # One trainer and one user: each emulated user's calibration is most of the run (about 11 s of CPU).
    result = run(
        "assist",
        "evaluate",
        "--db",
        str(db),
        "--users",
        "1",
        "--train-users",
        "1",
        "--completion-users",
        "1",
        "--scripts",
        "press,tap,pinch-and-place",
        "--out",
        str(tmp_path / "evaluation"),
        "--json",
    )
    assert result.returncode == 0, result.stderr
    doc = json.loads(result.stdout)
    assert json.loads((tmp_path / "evaluation" / "metrics.json").read_text()) == doc
    assert doc["skills"] == 3 and doc["users"] == 1 and doc["db_skills"] == 3
    # The keys the issue names for the JSON document.
    assert set(doc["top1_at"]) == set(doc["dtw_top1_at"]) == {"0.2", "0.4", "0.6", "1.0"}
    assert doc["top1_at"]["1.0"] == 1.0  # three skills with different fingers
    assert 0.0 <= doc["known_flagged_unknown"] <= 1.0 and 0.0 <= doc["unknown_detected"] <= 1.0
    assert doc["completions"] == 3 and doc["completion_within_5mm_5deg"] == 1.0
    assert doc["veto_stop_ms"] <= 50.0
    assert doc["update_us"]["median"] > 0


@pytest.mark.parametrize(
    "args, message",
    [
        (["assist", "--skills", "juggle"], "unknown script 'juggle'; known: grasp-and-lift"),
        (["assist", "--source", "file:glove.csv"], "--calibration is required for a file source"),
        (["assist", "--source", "usb"], "--source 'usb': use emulator, serial:PORT or file:GLOVE.csv"),
        (["assist", "--hand", "leap"], "--hand 'leap': use one of human, allegro"),
        (["assist", "evaluate", "--users", "0"], "--users"),
        (["assist", "evaluate", "--scripts", "press"], "at least 2 scripts"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(db: Path, args: list[str], message: str):
    result = (
        run(*args, "--db", str(db)) if args[1] == "evaluate" else run(*args[:1], "--db", str(db), *args[1:])
    )
    assert result.returncode == 2
    assert message in one_line(result.stderr)


def test_evaluate_refuses_an_out_that_is_a_file_before_evaluating(db: Path, tmp_path: Path):
    # It evaluated for minutes first, then ended in exit 3 (mkdir on the file).
    blocker = tmp_path / "results"
    blocker.write_text("x")
    result = run("assist", "evaluate", "--users", "1", "--out", str(blocker), "--db", str(db))
    assert result.returncode == 2 and str(blocker) in one_line(result.stderr)
    assert blocker.read_text() == "x" and "evaluating" not in result.stderr


def test_a_damaged_database_is_named_and_left_alone(tmp_path: Path):
    bad = tmp_path / "skills.sqlite"
    bad.write_bytes(b"not a database at all" * 10)
    result = run("assist", "--db", str(bad), "--skills", "press")
    assert result.returncode == 2 and "not a SQLite file" in one_line(result.stderr)
    assert bad.read_bytes() == b"not a database at all" * 10


def test_a_garbage_glove_file_is_the_only_line_even_with_an_empty_database(db: Path, tmp_path: Path):
    glove = tmp_path / "glove.csv"
    glove.write_bytes(b"\xff\xfe\x00garbage\n1,2,3\n")
    calibration = tmp_path / "calibration.json"
    calibration.write_text('{"not": "a calibration"')
    result = run("assist", "--source", f"file:{glove}", "--calibration", str(calibration), "--db", str(db))
    assert result.returncode == 2 and "is not JSON" in one_line(result.stderr)
