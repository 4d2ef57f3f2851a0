"""``dexskill skill run``: a demonstrated skill run on its demonstrator's hand, refused where it cannot."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dexskill.skills import SkillStore, extract
from dexskill.skills.starter import demonstrate, emulated_user, starter_scripts
from tests.cli.test_skill_cli import invoke, one_line

pytestmark = pytest.mark.slow

KEYS = (
    "skill", "hand", "object", "completed", "reason", "position_rms_mm", "rotation_rms_deg",
    "final_position_error_mm", "final_rotation_error_deg", "force_error_rms_n", "force_error_max_n",
    "dropped",
)  # fmt: skip


@pytest.fixture(scope="module")
def stored(tmp_path_factory: pytest.TempPathFactory, shared_calibrations: None) -> Path:
    folder = tmp_path_factory.mktemp("skill-run")
    demo = demonstrate(starter_scripts()["grasp-and-lift"], emulated_user(1, users=2), folder / "demo.h5")
    skill = extract(folder / "demo.h5", demo.episode, name="grasp-and-lift")
    meta, arrays = skill.to_parts()
    db = folder / "skills.sqlite"
    with SkillStore(db) as store:
        store.put("grasp-and-lift", meta, arrays, {"task": "lift"})
    return db


def test_the_demonstrators_own_hand_repeats_the_skill(
    stored: Path, tmp_path: Path, capsys, monkeypatch
) -> None:
    out = tmp_path / "run"
    code, stdout, _ = invoke(
        capsys, monkeypatch, "skill", "run", "grasp-and-lift", "--hand", "human", "--db", str(stored),
        "--out", str(out), "--json",
    )  # fmt: skip
    doc = json.loads(stdout)
    assert code == 0, doc
    assert all(key in doc for key in KEYS)
    assert doc["completed"] and not doc["dropped"] and doc["hand"] == "human"
    assert doc["position_rms_mm"] <= 2.0 and doc["rotation_rms_deg"] <= 2.0
    assert json.loads((out / "metrics.json").read_text()) == doc
    for name in ("run_trajectory.png", "run_forces.png", "run_schedule.png"):
        assert (out / name).stat().st_size > 10_000


def test_a_hand_that_cannot_exits_1_with_the_reason(
    stored: Path, tmp_path: Path, capsys, monkeypatch
) -> None:
    ball = tmp_path / "marble.toml"
    ball.write_text('name = "marble"\nshape = "sphere"\nradius = 0.006\nmass = 0.01\n')
    code, stdout, _ = invoke(
        capsys, monkeypatch, "skill", "run", "grasp-and-lift", "--hand", "allegro", "--object", str(ball),
        "--db", str(stored), "--json",
    )  # fmt: skip
    doc = json.loads(stdout)
    assert code == 1
    assert doc["completed"] is False and doc["reason"].startswith("cannot: ")
    assert doc["position_rms_mm"] is None


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("--hand", "barrett"), "--hand: unknown hand 'barrett'"),
        (("--video",), "--video writes --out/video.mp4"),
        (("--seed", "-1"), "--seed must be >= 0"),
        # A robot hand ran as if --user were not there (exit 0, the operator's hand unused).
        (("--user", "default-user"), "--user applies to --hand human only; the allegro hand has one size"),
        (("--hand", "leap", "--user", "default-user"), "--user applies to --hand human only"),
    ],
)
def test_bad_options_exit_2_on_one_line(
    stored: Path, capsys, monkeypatch, args: tuple[str, ...], needle: str
) -> None:
    code, _, err = invoke(capsys, monkeypatch, "skill", "run", "grasp-and-lift", "--db", str(stored), *args)
    assert code == 2
    assert needle in one_line(err)


def test_an_unknown_skill_exits_2_naming_it(stored: Path, capsys, monkeypatch) -> None:
    code, _, err = invoke(capsys, monkeypatch, "skill", "run", "no-such-skill", "--db", str(stored))
    assert code == 2
    assert "no-such-skill" in one_line(err)
