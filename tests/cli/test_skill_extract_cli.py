"""``dexskill acquire --extract``, ``skill extract``, ``skill show --plot`` and ``skill seed``."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

from dexskill.skills import SkillStore
from tests.cli.test_skill_cli import invoke, one_line


@pytest.fixture(scope="module")
def acquired(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict]:
    """An emulated user's grasp-and-lift on their own hand, extracted as it is recorded."""
    folder = tmp_path_factory.mktemp("acquire")
    user = folder / "ann.toml"
    user.write_text('name = "ann"\nhand_length_m = 0.18\n')
    record, db = folder / "run.h5", folder / "skills.sqlite"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "dexskill",
            "acquire",
            "--user",
            str(user),
            "--source",
            "emulator",
            "--task",
            "grasp-and-lift",
            "--record",
            str(record),
            "--extract",
            "lift",
            "--db",
            str(db),
            "--json",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return record, db, json.loads(proc.stdout)


def test_acquire_extracts_into_the_database(acquired: tuple[Path, Path, dict]) -> None:
    _, db, document = acquired
    skill = document["skill"]
    assert skill["name"] == "lift" and skill["version"] == 1 and skill["added"] is True
    assert skill["tags"] == {"hand": "human", "object": "bottle", "task": "grasp-and-lift", "user": "ann"}
    # The grasp: first nothing touches, later thumb and index hold the bottle.
    first, last = skill["phases"][0], skill["phases"][-1]
    assert first["contacts"] == []
    assert {c["finger"] for c in last["contacts"]} >= {"index", "thumb"}
    with SkillStore(db) as store:
        assert len(store) == 1
        assert store.info("lift").hash == skill["hash"]


def test_extract_stores_once_and_plots(
    acquired: tuple[Path, Path, dict], tmp_path: Path, capsys, monkeypatch
) -> None:
    record, _, document = acquired
    db = tmp_path / "mine.sqlite"
    args = (
        "skill",
        "extract",
        str(record),
        "--name",
        "grip",
        "--tag",
        "note=first",
        "--db",
        str(db),
        "--json",
    )
    code, out, err = invoke(capsys, monkeypatch, *args)
    assert code == 0, err
    stored = json.loads(out)
    assert stored["added"] is True and stored["tags"]["note"] == "first"
    # The same recording extracts to the same content as acquire stored.
    assert stored["hash"] == document["skill"]["hash"]
    code, out, _ = invoke(capsys, monkeypatch, *args)
    assert code == 0 and json.loads(out)["added"] is False and json.loads(out)["version"] == 1
    plots = tmp_path / "plots"
    code, out, err = invoke(
        capsys, monkeypatch, "skill", "show", "grip", "--plot", str(plots), "--db", str(db)
    )
    assert code == 0, err
    for name in ("intensities.png", "schedule.png", "trajectory.png"):
        with Image.open(plots / name) as image:
            assert image.width > 600 and image.height > 200


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("skill", "extract", "missing.h5", "--name", "x"), "does not exist"),
        (("skill", "extract", "{record}", "--name", "no/slash"), "--name"),
        (("skill", "extract", "{record}", "--name", "x", "--episode", "nope"), "nope"),
        (("skill", "extract", "{record}", "--name", "x", "--tag", "novalue"), "--tag"),
        (("skill", "seed", "--users", "0"), "--users"),
        (("skill", "seed", "--script", "juggling"), "juggling"),
        (("skill", "seed", "--seed", "-1"), "--seed"),
    ],
)
def test_bad_input_is_one_line_exit_2(
    acquired: tuple[Path, Path, dict], tmp_path: Path, capsys, monkeypatch, args, message
) -> None:
    record, _, _ = acquired
    filled = [a.replace("{record}", str(record)) for a in args]
    code, _, err = invoke(capsys, monkeypatch, *filled, "--db", str(tmp_path / "s.sqlite"))
    assert code == 2
    assert message in one_line(err)


def test_seed_is_idempotent(tmp_path: Path, capsys, monkeypatch, shared_calibrations: None) -> None:
    db = tmp_path / "starter.sqlite"
    args = ("skill", "seed", "--users", "1", "--script", "grasp-and-lift", "--db", str(db), "--json")
    code, out, err = invoke(capsys, monkeypatch, *args)
    first = json.loads(out)
    assert code == 0, err
    assert first["added"] == ["grasp-and-lift@1"] and first["failed"] == []
    code, out, _ = invoke(capsys, monkeypatch, *args)
    again = json.loads(out)
    assert code == 0 and again["added"] == [] and again["existing"] == ["grasp-and-lift@1"]
    with SkillStore(db) as store:
        assert len(store) == 1
