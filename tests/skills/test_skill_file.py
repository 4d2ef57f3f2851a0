"""The ``.skill.h5`` file: a faithful, deterministic round trip, and damaged or foreign files refused."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from dexskill.core.errors import StoreError
from dexskill.skills import SkillStore, read_skill_file
from dexskill.skills.store_parts import canonical_json, content_hash
from tests.skills.sample import sample_arrays, sample_meta, sample_tags


@pytest.fixture
def exported(tmp_path: Path) -> Path:
    with SkillStore(tmp_path / "a.sqlite") as store:
        store.put("pen", sample_meta(), sample_arrays(), sample_tags())
        return store.export("pen", tmp_path / "pen.skill.h5")


def file_content(path: Path) -> tuple[dict[str, object], dict[str, tuple[str, tuple[int, ...], bytes]]]:
    """Every attribute and every dataset (dtype, shape, bytes) of a skill file, read with h5py alone."""
    with h5py.File(path, "r") as f:
        attrs = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in f.attrs.items()}
        arrays = {k: (d.dtype.str, d.shape, d[()].tobytes()) for k, d in f["arrays"].items()}
    return attrs, arrays


def test_export_import_export_is_byte_identical(tmp_path: Path, exported: Path) -> None:
    with SkillStore(tmp_path / "b.sqlite") as store:
        imported = store.import_file(exported)
        again = store.export(imported.ref, tmp_path / "again.skill.h5")
    assert file_content(again) == file_content(exported)
    assert again.read_bytes() == exported.read_bytes()  # nothing in the file records when it was written


def test_the_file_describes_itself(exported: Path) -> None:
    attrs, arrays = file_content(exported)
    assert attrs["format"] == "dexskill.skill" and attrs["format_version"] == 1
    assert (attrs["name"], attrs["version"]) == ("pen", 1)
    assert json.loads(attrs["tags"]) == sample_tags()
    meta = json.loads(attrs["meta"])
    assert meta["summary"] == sample_meta()["summary"]
    # The hash, recomputed from what h5py alone reads, matches the one the store wrote.
    with h5py.File(exported, "r") as f:
        read_back = {k: np.asarray(d[()]) for k, d in f["arrays"].items()}
    assert content_hash(meta, read_back) == attrs["hash"]
    assert {k: v[:2] for k, v in arrays.items()} == {
        k: (a.dtype.newbyteorder("<").str, a.shape) for k, a in sample_arrays().items()
    }


def test_import_as_another_name_keeps_the_hash(tmp_path: Path, exported: Path) -> None:
    with SkillStore(tmp_path / "b.sqlite") as store:
        first = store.import_file(exported, as_name="pen-copy")
        again = store.import_file(exported, as_name="pen-copy")
        assert first.ref == "pen-copy@1" and not again.added
        assert first.hash == read_skill_file(exported).parts.hash


def damage(path: Path, edit) -> Path:
    copy = path.with_name("damaged.skill.h5")
    shutil.copyfile(path, copy)
    with h5py.File(copy, "r+") as f:
        edit(f)
    return copy


def _edit_value(f: h5py.File) -> None:
    f["arrays/p_object"][0, 0] += 1e-12


def _edit_meta(f: h5py.File) -> None:
    meta = json.loads(f.attrs["meta"])
    meta["mu"] = 0.3
    f.attrs["meta"] = canonical_json(meta)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (_edit_value, "does not match its hash"),
        (_edit_meta, "does not match its hash"),
        (lambda f: f.attrs.__setitem__("format", "other"), "not a dexskill skill file"),
        (lambda f: f.attrs.__delitem__("hash"), "no attribute 'hash'"),
        (lambda f: f.attrs.__setitem__("format_version", 9), "format version 9 is newer"),
        (lambda f: f.attrs.__setitem__("meta", "{not json"), "not JSON"),
        (lambda f: f.__delitem__("arrays"), "no group 'arrays'"),
        (lambda f: f["arrays"].create_dataset("f32", data=np.zeros(2, np.float32)), "dtype float32"),
    ],
)
def test_a_damaged_or_edited_file_is_refused(tmp_path: Path, exported: Path, edit, message: str) -> None:
    bad = damage(exported, edit)
    with SkillStore(tmp_path / "b.sqlite") as store:
        with pytest.raises(StoreError, match=message) as info:
            store.import_file(bad)
        assert str(bad) in str(info.value) and "\n" not in str(info.value)
        assert len(store) == 0


def test_a_file_that_is_not_hdf5_or_missing_is_refused(tmp_path: Path) -> None:
    text = tmp_path / "notes.skill.h5"
    text.write_text("hello")
    with pytest.raises(StoreError, match="not a readable HDF5 file"):
        read_skill_file(text)
    with pytest.raises(StoreError, match="skill file not found"):
        read_skill_file(tmp_path / "missing.skill.h5")
    with pytest.raises(StoreError, match="not a readable HDF5 file"):
        cut = tmp_path / "cut.skill.h5"
        with SkillStore(tmp_path / "a.sqlite") as store:
            store.put("pen", sample_meta(), sample_arrays())
            whole = store.export("pen", tmp_path / "whole.skill.h5").read_bytes()
        cut.write_bytes(whole[: len(whole) // 2])
        read_skill_file(cut)
