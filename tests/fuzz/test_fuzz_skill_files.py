"""Fuzz the skill layer's two files: a ``.skill.h5`` export and the SQLite store itself.

Both are C underneath (HDF5, SQLite), so each input runs in a worker process.
"""

from __future__ import annotations

import functools
import tempfile
from pathlib import Path

import pytest

from dexskill.skills import SkillStore, read_skill_file
from tests.fuzz.harness import IsolatedCall, fuzz
from tests.fuzz.mutations import damaged_binary
from tests.skills.sample import sample_arrays, sample_meta, sample_tags

pytestmark = pytest.mark.fuzz


@functools.cache
def valid_files() -> tuple[bytes, bytes]:
    """The bytes of a store holding two versions of ``pen``, and of ``pen@1`` exported."""
    with tempfile.TemporaryDirectory() as folder:
        db, file = Path(folder) / "skills.sqlite", Path(folder) / "pen.skill.h5"
        with SkillStore(db) as store:
            store.put("pen", sample_meta(), sample_arrays(), sample_tags())
            store.put("pen", sample_meta(1), sample_arrays(1), sample_tags(1))
            store.export("pen@1", file)
        # Closing the last connection checkpoints the log into the file: the bytes are the store.
        return db.read_bytes(), file.read_bytes()


def use_store(case: tuple[str, bytes]) -> None:
    """What the skill commands do with a store: list, get every version, put, rename, delete."""
    folder, data = case
    path = Path(folder) / "skills.sqlite"
    for side in ("-wal", "-shm"):
        Path(f"{path}{side}").unlink(missing_ok=True)
    path.write_bytes(data)
    with SkillStore(path) as store:
        for stored in store.find():
            store.get(stored.ref)
        store.put("lift", sample_meta(2), sample_arrays(2), {"task": "lift"})
        store.rename("lift", "lift-b")
        store.delete("lift-b")


def use_skill_file(case: tuple[str, bytes]) -> None:
    """``skill import``: read the file, store it, get it back."""
    folder, data = case
    file, db = Path(folder) / "pen.skill.h5", Path(folder) / "import.sqlite"
    file.write_bytes(data)
    read_skill_file(file)
    with SkillStore(db) as store:
        store.get(store.import_file(file, as_name="imported").ref)


def _describe(case: tuple[str, bytes]) -> str:
    return f"{len(case[1])} bytes, {case[1][:64]!r}..."


def test_the_skill_store_ends_in_its_skills_or_one_error_line(tmp_path: Path) -> None:
    call = IsolatedCall(f"{__name__}:use_store")
    # SQLite's header is its first 100 bytes; the schema lives in page 1 (16 KiB pages).
    cases = damaged_binary(valid_files()[0], 16384).map(lambda data: (str(tmp_path), data))
    fuzz("skill store sqlite", cases, call, describe=_describe)


def test_a_skill_file_ends_in_an_import_or_one_error_line(tmp_path: Path) -> None:
    call = IsolatedCall(f"{__name__}:use_skill_file")
    cases = damaged_binary(valid_files()[1], 4096).map(lambda data: (str(tmp_path), data))
    fuzz("skill file h5", cases, call, describe=_describe)
