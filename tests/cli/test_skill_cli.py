"""``dexskill skill``: the database commands' output, and every bad store or input as one line, exit 2.

Most commands run in-process through `cli.app.main` (the same error boundary
as the installed command); the damaged-store cases also run as real
subprocesses, as a user meets them.
"""

from __future__ import annotations

import json
import sqlite3
import subprocess
import sys
from importlib import import_module
from pathlib import Path

import h5py
import pytest

from dexskill.skills import SkillStore
from tests.skills.sample import sample_arrays, sample_meta, sample_tags

cli_app = import_module("dexskill.cli.app")


def invoke(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, *args: str
) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of ``dexskill ARGS`` run in this process."""
    monkeypatch.setattr(sys, "argv", ["dexskill", *args])
    with pytest.raises(SystemExit) as info:
        cli_app.main()
    out, err = capsys.readouterr()
    return int(info.value.code or 0), out, err


def one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert "Traceback" not in err and len(lines) == 1, err
    return lines[0]


@pytest.fixture
def db(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.delenv("DEXSKILL_DB", raising=False)
    path = tmp_path / "skills.sqlite"
    with SkillStore(path) as store:
        store.put("pen", sample_meta(), sample_arrays(), sample_tags())
        store.put("pen", sample_meta(1), sample_arrays(1), sample_tags(1))
        store.put("lift", sample_meta(2), sample_arrays(2), {"task": "lift", "object": "bottle"})
    return path


def test_show_json_is_the_issues_document(db: Path, capsys, monkeypatch) -> None:
    code, out, _ = invoke(capsys, monkeypatch, "skill", "show", "pen@1", "--db", str(db), "--json")
    assert code == 0
    doc = json.loads(out)
    with SkillStore(db) as store:
        assert doc == store.info("pen@1").to_json()
    assert set(doc) == {
        "name", "version", "duration_s", "hash", "phases",
        "object_path_length_m", "object_rotation_deg", "total_normal_n", "tags",
    }  # fmt: skip
    assert (doc["name"], doc["version"], doc["duration_s"]) == ("pen", 1, 10.0)
    assert doc["phases"][0]["contacts"][0] == {"role": "thumb", "finger": "thumb", "state": "fixed"}
    code, out, _ = invoke(capsys, monkeypatch, "skill", "show", "pen", "--db", str(db), "--json")
    assert json.loads(out)["version"] == 2  # a bare name is the latest


def test_list_filters_by_tag_object_task_and_name(db: Path, capsys, monkeypatch) -> None:
    def refs(*args: str) -> list[str]:
        code, out, _ = invoke(capsys, monkeypatch, "skill", "list", "--db", str(db), "--json", *args)
        assert code == 0
        return [f"{s['name']}@{s['version']}" for s in json.loads(out)["skills"]]

    assert refs() == ["lift@1", "pen@1", "pen@2"]
    assert refs("--object", "pen") == ["pen@1", "pen@2"]
    assert refs("--task", "lift") == ["lift@1"]
    assert refs("--tag", "user=user1", "--tag", "hand=human") == ["pen@2"]
    assert refs("--name", "pen", "--latest") == ["pen@2"]
    assert refs("--object", "cup") == []


def test_list_prints_a_table_naming_every_version(db: Path, capsys, monkeypatch) -> None:
    code, out, err = invoke(capsys, monkeypatch, "skill", "list", "--db", str(db))
    assert code == 0 and out == ""
    assert "3 skill versions" in err and "pen@2" in err and "lift@1" in err


def test_the_environment_names_the_store(db: Path, capsys, monkeypatch) -> None:
    monkeypatch.setenv("DEXSKILL_DB", str(db))
    code, out, _ = invoke(capsys, monkeypatch, "skill", "list", "--json")
    assert code == 0 and json.loads(out)["db"] == str(db) and len(json.loads(out)["skills"]) == 3


def test_export_import_delete(db: Path, tmp_path: Path, capsys, monkeypatch) -> None:
    file = tmp_path / "out" / "pen.skill.h5"
    code, out, _ = invoke(
        capsys, monkeypatch, "skill", "export", "pen@1", "--out", str(file), "--db", str(db), "--json"
    )
    assert code == 0 and json.loads(out)["file"] == str(file)
    other = tmp_path / "other.sqlite"
    code, out, _ = invoke(
        capsys, monkeypatch, "skill", "import", str(file), "--as", "pen-b", "--db", str(other), "--json"
    )
    assert code == 0
    doc = json.loads(out)
    assert (doc["name"], doc["version"], doc["added"]) == ("pen-b", 1, True)
    code, _, err = invoke(
        capsys, monkeypatch, "skill", "import", str(file), "--as", "pen-b", "--db", str(other)
    )
    assert code == 0 and "already stored as pen-b@1" in err
    code, _, err = invoke(capsys, monkeypatch, "skill", "delete", "pen", "--db", str(db))
    assert code == 0 and "deleted pen@1, pen@2" in err
    with SkillStore(db) as store:
        assert [s.ref for s in store.find()] == ["lift@1"]


@pytest.mark.parametrize(
    ("args", "names"),
    [
        (("show", "pen@9"), "versions 1, 2 of pen"),
        (("show", "pen@x"), "whole number >= 1"),
        (("show", "pen@9223372036854775807"), "versions 1, 2 of pen"),
        (("show", f"pen@{2**63}"), "at most 9223372036854775807"),  # was exit 3, an OverflowError
        (("delete", "cup"), "no skill 'cup'"),
        (("list", "--tag", "object"), "--tag 'object': write key=value"),
        (("list", "--tag", "ob ject=pen"), "tag key 'ob ject'"),
        (("import", "missing.skill.h5"), "skill file not found"),
        (("import", "{db}", "--as", "x"), "not a readable HDF5 file"),
        (("export", "pen", "--out", "{tmp}"), "is a directory"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    db: Path, tmp_path: Path, capsys, monkeypatch, args, names: str
) -> None:
    filled = [a.format(db=db, tmp=tmp_path) for a in args]
    code, out, err = invoke(capsys, monkeypatch, "skill", *filled, "--db", str(db))
    assert code == 2 and out == ""
    assert names in one_line(err)


def break_store(kind: str, db: Path) -> None:
    if kind == "truncated":
        whole = db.read_bytes()
        db.write_bytes(whole[: len(whole) // 2])
    elif kind == "newer schema":
        with sqlite3.connect(db) as raw:
            raw.execute("PRAGMA user_version = 5")
    elif kind == "foreign sqlite":
        db.unlink()
        with sqlite3.connect(db) as raw:
            raw.execute("CREATE TABLE photos (n INTEGER)")
    elif kind == "hdf5 file":
        db.unlink()
        with h5py.File(db, "w") as f:
            f.attrs["x"] = 1


EXPECTED = {
    "truncated": "truncated",
    "newer schema": "schema version 5 is newer",
    "foreign sqlite": "not a dexskill skill store",
    "hdf5 file": "not a SQLite file",
}


@pytest.mark.parametrize("kind", list(EXPECTED))
def test_a_damaged_or_foreign_store_exits_2_in_one_line(db: Path, capsys, monkeypatch, kind: str) -> None:
    break_store(kind, db)
    code, out, err = invoke(capsys, monkeypatch, "skill", "show", "pen", "--db", str(db))
    assert code == 2 and out == ""
    line = one_line(err)
    assert line.startswith(f"error: {db}") and EXPECTED[kind] in line


def test_a_truncated_store_exits_2_in_one_line_from_the_installed_command(db: Path) -> None:
    break_store("truncated", db)
    proc = subprocess.run(
        [sys.executable, "-m", "dexskill", "skill", "list", "--db", str(db)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 2 and proc.stdout == ""
    line = one_line(proc.stderr)
    assert line.startswith(f"error: {db}") and "truncated" in line
