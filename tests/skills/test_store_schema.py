"""Opening a store: created on first use, migrated forward, and every wrong file refused in one line."""

from __future__ import annotations

import os
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from dexskill.core.errors import StoreError
from dexskill.skills import SkillStore, store_schema
from tests.skills.sample import sample_arrays, sample_meta


def pragma(path: Path, name: str) -> object:
    with sqlite3.connect(path) as raw:
        return raw.execute(f"PRAGMA {name}").fetchone()[0]


def test_a_new_store_is_created_in_wal_mode_with_the_current_schema(tmp_path: Path) -> None:
    path = tmp_path / "deep" / "folder" / "skills.sqlite"
    with SkillStore(path) as store:
        assert len(store) == 0
        assert store._conn.execute("PRAGMA foreign_keys").fetchone()[0] == 1
    assert pragma(path, "journal_mode") == "wal"
    assert pragma(path, "user_version") == store_schema.schema_version()
    assert pragma(path, "application_id") == store_schema.APPLICATION_ID


def test_an_empty_file_becomes_a_store(tmp_path: Path) -> None:
    path = tmp_path / "empty.sqlite"
    path.touch()
    with SkillStore(path) as store:
        store.put("pen", sample_meta(), sample_arrays())
    with SkillStore(path) as store:
        assert [s.ref for s in store.find()] == ["pen@1"]


def test_an_older_store_is_migrated_keeping_its_skills(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "skills.sqlite"
    with SkillStore(path) as store:
        stored = store.put("pen", sample_meta(), sample_arrays())
    step = (
        "ALTER TABLE skills ADD COLUMN note TEXT NOT NULL DEFAULT ''",
        "CREATE INDEX skills_by_hash ON skills (hash)",
    )
    monkeypatch.setattr(store_schema, "MIGRATIONS", [*store_schema.MIGRATIONS, step])
    with SkillStore(path) as store:
        data = store.get("pen")
        columns = [row[1] for row in store._conn.execute("PRAGMA table_info(skills)")]
    assert pragma(path, "user_version") == len(store_schema.MIGRATIONS) and "note" in columns
    assert data.stored == stored
    np.testing.assert_array_equal(data.arrays["p_object"], sample_arrays()["p_object"])


def one_line_error(path: Path) -> str:
    with pytest.raises(StoreError) as info:
        SkillStore(path)
    message = str(info.value)
    assert "\n" not in message and message.startswith(str(path))
    return message


def test_a_newer_schema_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "skills.sqlite"
    SkillStore(path).close()
    with sqlite3.connect(path) as raw:
        raw.execute("PRAGMA user_version = 99")
    current = store_schema.schema_version()
    assert f"schema version 99 is newer than this dexskill's ({current})" in one_line_error(path)


def test_a_foreign_sqlite_file_is_refused_and_left_alone(tmp_path: Path) -> None:
    path = tmp_path / "other.sqlite"
    with sqlite3.connect(path) as raw:
        raw.execute("CREATE TABLE invoices (n INTEGER)")
    before = path.read_bytes()
    assert "not a dexskill skill store (tables invoices)" in one_line_error(path)
    assert path.read_bytes() == before
    marked = tmp_path / "marked.sqlite"
    with sqlite3.connect(marked) as raw:
        raw.execute("PRAGMA application_id = 7")
        raw.execute("CREATE TABLE t (n INTEGER)")
    assert "not a dexskill skill store" in one_line_error(marked)


@pytest.mark.parametrize("content", [b"hello, not a database\n" * 10, b"\x00" * 4096, b"SQLite"])
def test_a_file_that_is_not_sqlite_is_refused(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "skills.sqlite"
    path.write_bytes(content)
    assert "not a SQLite file" in one_line_error(path)


def test_a_folder_is_refused(tmp_path: Path) -> None:
    assert "is a folder" in one_line_error(tmp_path)


def test_a_truncated_store_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "skills.sqlite"
    with SkillStore(path) as store:
        for seed in range(20):
            store.put(f"s{seed}", sample_meta(seed), sample_arrays(seed, n_samples=400))
    # Closing the last connection checkpoints the log into the file and removes it.
    assert not path.with_name(path.name + "-wal").exists()
    whole = path.read_bytes()
    path.write_bytes(whole[: len(whole) // 2])
    assert "truncated" in one_line_error(path)


def test_a_schema_1_store_gains_the_motions_table_and_keeps_its_skills(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "skills.sqlite"
    with monkeypatch.context() as patch:
        patch.setattr(store_schema, "MIGRATIONS", store_schema.MIGRATIONS[:1])
        with SkillStore(path) as store:
            stored = store.put("pen", sample_meta(), sample_arrays())
    assert pragma(path, "user_version") == 1
    with SkillStore(path) as store:
        assert store.motions() == {} and store.motion("pen") is None
        store.set_motion("pen", {"demos": np.zeros((1, 50, 10))})
        data = store.get("pen")
        motion = store.motion("pen@1")
    assert pragma(path, "user_version") == store_schema.schema_version() == 2
    assert data.stored == stored
    assert motion is not None and motion["demos"].shape == (1, 50, 10)


def test_a_motion_goes_with_its_version_on_delete_and_follows_a_rename(tmp_path: Path) -> None:
    with SkillStore(tmp_path / "skills.sqlite") as store:
        store.put("pen", sample_meta(), sample_arrays(), motion={"demos": np.ones((1, 50, 10))})
        store.put("pen", sample_meta(1), sample_arrays(1), motion={"demos": np.full((2, 50, 10), 2.0)})
        assert store.motions()["pen"][0].version == 2
        store.delete("pen@2")
        assert store.motions()["pen"][0].version == 1  # the latest version that still has one
        store.rename("pen", "stylus")
        assert list(store.motions()) == ["stylus"] and store.motion("stylus")["demos"].max() == 1.0
        left = store._conn.execute("SELECT count(*) FROM motions").fetchone()[0]
    assert left == 1


def test_a_new_store_has_16_kb_pages_and_a_4_kb_one_keeps_its_own(tmp_path: Path) -> None:
    new = tmp_path / "new.sqlite"
    with SkillStore(new) as store:
        store.put("pen", sample_meta(), sample_arrays())
    assert pragma(new, "page_size") == store_schema.PAGE_SIZE == 16384
    old = tmp_path / "old.sqlite"
    with sqlite3.connect(old) as raw:  # a store as the first code made it: SQLite's default pages
        raw.execute("PRAGMA page_size = 4096")
        raw.execute("CREATE TABLE t (x)")
        raw.execute("DROP TABLE t")
    with SkillStore(old) as store:
        store.put("pen", sample_meta(), sample_arrays())
        # The writer's own checkpoint is the same 64 MB of log whatever the page size.
        pages = store._conn.execute("PRAGMA wal_autocheckpoint").fetchone()[0]
        assert pages * 4096 == store_schema.WAL_FALLBACK_BYTES
    assert pragma(old, "page_size") == 4096
    with SkillStore(old) as store:
        np.testing.assert_array_equal(store.get("pen").arrays["t_s"], sample_arrays()["t_s"])


class _Folder:
    """`os.statvfs` of a folder on a read-only or a full disk (as a tmpfs gives; tests cannot mount)."""

    def __init__(self, *, read_only: bool, free_blocks: int) -> None:
        self.f_flag = os.ST_RDONLY if read_only else 0
        self.f_bavail = free_blocks
        self.f_frsize = 4096


@pytest.mark.parametrize(
    ("folder", "hint"),
    [
        (None, None),
        (_Folder(read_only=True, free_blocks=10**6), "its folder is read-only"),
        (_Folder(read_only=False, free_blocks=0), "the disk holding it is full: 0 bytes free"),
    ],
)
def test_a_store_that_cannot_open_says_what_its_folder_lacks(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, folder: _Folder | None, hint: str | None
) -> None:
    # On a full tmpfs SQLite said only "cannot commit - no transaction is active", and on a
    # read-only one "unable to open database file": its WAL must write -shm even to read.
    path = tmp_path / "skills.sqlite"
    with SkillStore(path) as store:
        store.put("pen", sample_meta(), sample_arrays())
    (tmp_path / "skills.sqlite-wal").mkdir()  # a real failure to open, whatever the folder
    if folder is not None:
        monkeypatch.setattr(store_schema.os, "statvfs", lambda _: folder)
    with pytest.raises(StoreError, match=r"cannot open the skill store") as info:
        SkillStore(path)
    message = str(info.value)
    assert (hint in message) if hint else "(" not in message.split(": ", 2)[-1], message
    (tmp_path / "skills.sqlite-wal").rmdir()
    with SkillStore(path) as store:
        assert [s.ref for s in store.find()] == ["pen@1"]
