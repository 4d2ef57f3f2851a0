"""The skill database: what goes in comes out, versions, addressing, queries and refused input."""

from __future__ import annotations

import json
import sqlite3
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
import zstandard

from dexskill.core.errors import ConfigError, StoreError
from dexskill.skills import SkillStore, db_path, default_db_path, parse_ref
from dexskill.skills.store_parts import check_parts, content_hash, pack_arrays, unpack_arrays
from tests.skills.sample import sample_arrays, sample_meta, sample_tags


@pytest.fixture
def store(tmp_path: Path) -> SkillStore:
    with SkillStore(tmp_path / "skills.sqlite") as s:
        yield s


def assert_arrays_equal(got: dict[str, np.ndarray], want: dict[str, np.ndarray]) -> None:
    assert list(got) == sorted(want)
    for name, a in want.items():
        assert got[name].shape == a.shape, name
        assert got[name].dtype == a.dtype.newbyteorder("<"), name
        np.testing.assert_array_equal(got[name], a, err_msg=name)


def test_what_is_put_is_got_back_exactly(store: SkillStore) -> None:
    arrays = sample_arrays()
    stored = store.put("pen", sample_meta(), arrays, sample_tags())
    assert (stored.ref, stored.added) == ("pen@1", True)
    data = store.get("pen@1")
    assert_arrays_equal(data.arrays, arrays)
    assert data.meta["contact_model"] == ["point", "friction"]  # as JSON reads it back
    assert data.meta["summary"] == sample_meta()["summary"]
    assert data.tags == sample_tags()
    assert data.stored == stored


def test_the_hash_covers_content_not_compression() -> None:
    parts = check_parts(sample_meta(), sample_arrays(), {})
    # A second path to the same arrays: through the blob and back.
    unpacked = unpack_arrays(pack_arrays(parts.arrays), source="test")
    assert content_hash(parts.meta, unpacked) == parts.hash
    changed = dict(parts.arrays, p_object=parts.arrays["p_object"].copy())
    changed["p_object"][3, 1] = np.nextafter(changed["p_object"][3, 1], np.inf)
    assert content_hash(parts.meta, changed) != parts.hash
    reshaped = dict(parts.arrays, c_n=parts.arrays["c_n"].reshape(-1, 2))  # same bytes, another shape
    assert content_hash(parts.meta, reshaped) != parts.hash
    assert check_parts(dict(sample_meta(), mu=0.3), sample_arrays(), {}).hash != parts.hash
    assert check_parts(sample_meta(), sample_arrays(), sample_tags()).hash == parts.hash  # tags are labels


def test_the_blob_is_deterministic_and_compresses_what_repeats() -> None:
    smooth = {"t_s": np.linspace(0.0, 10.0, 5000), "zeros": np.zeros((5000, 4))}
    blob = pack_arrays(smooth)
    assert blob == pack_arrays({k: v.copy() for k, v in smooth.items()})
    # A float64 keeps its six low byte planes as they are; its two high planes compress.
    assert 0.75 < len(blob) / sum(a.nbytes for a in smooth.values()) < 0.8
    whole = {
        "index": np.zeros(5000, np.int64),
        "flags": np.ones(5000, bool),
        "state": np.full(5000, 2, np.uint8),
    }
    assert len(pack_arrays(whole)) < 0.01 * sum(a.nbytes for a in whole.values())


def test_a_damaged_blob_is_a_store_error_naming_the_skill(store: SkillStore) -> None:
    store.put("pen", sample_meta(), sample_arrays())
    with sqlite3.connect(store.path) as raw:
        raw.execute("UPDATE blobs SET arrays = substr(arrays, 1, 40)")
    assert [s.ref for s in store.find()] == ["pen@1"]  # listing reads no blob
    with pytest.raises(StoreError, match=r"pen@1: the arrays' blob is damaged"):
        store.get("pen")


def test_a_version_whose_arrays_row_is_gone_is_a_store_error(store: SkillStore) -> None:
    # A damaged file the fuzz tests made: the skills row survived, its blobs row did not (TypeError).
    store.put("pen", sample_meta(), sample_arrays())
    with sqlite3.connect(store.path) as raw:
        raw.execute("DELETE FROM blobs")
    with pytest.raises(StoreError, match=r"pen@1 has no arrays; the store is damaged"):
        store.get("pen")


@pytest.mark.parametrize(
    ("meta", "tags", "where"),
    [
        ({"provenance": {"user": "ann\ud800"}}, {}, r"meta\['provenance'\]\['user'\]"),
        ({"provenance": {"\udca0": "ann"}}, {}, r"meta\['provenance'\]: a key"),
        ({}, {"user": "ann\udca0"}, r"tag user"),
    ],
)
def test_a_lone_surrogate_is_refused_before_sqlite_sees_it(
    store: SkillStore, meta: dict[str, object], tags: dict[str, str], where: str
) -> None:
    # JSON's "\ud800" escape and h5py's decoding of a damaged skill file make such strings;
    # SQLite stores UTF-8 and raised UnicodeEncodeError inside the insert.
    base = sample_meta()
    full = {**base, "provenance": {**base["provenance"], **meta.get("provenance", {})}}
    with pytest.raises(ConfigError, match=rf"{where} holds a lone surrogate"):
        store.put("pen", full, sample_arrays(), tags)
    assert len(store) == 0


def test_the_same_content_and_tags_add_nothing_new_content_adds_a_version(store: SkillStore) -> None:
    first = store.put("pen", sample_meta(), sample_arrays(), sample_tags())
    again = store.put("pen", sample_meta(), sample_arrays(), sample_tags())
    assert again == first and not again.added
    assert len(store) == 1
    second = store.put("pen", sample_meta(1), sample_arrays(1), sample_tags())
    retagged = store.put("pen", sample_meta(1), sample_arrays(1), {**sample_tags(), "take": "other"})
    assert (second.ref, retagged.ref) == ("pen@2", "pen@3")
    assert second.hash == retagged.hash != first.hash
    back_to_first = store.put("pen", sample_meta(), sample_arrays(), sample_tags())
    assert back_to_first.ref == "pen@4"  # only the latest version is compared
    assert store.info("pen").version == 4 and len(store) == 4


def test_versions_are_never_reused_after_a_delete(store: SkillStore) -> None:
    for seed in range(3):
        store.put("pen", sample_meta(seed), sample_arrays(seed))
    assert [s.ref for s in store.delete("pen@3")] == ["pen@3"]
    assert store.info("pen").ref == "pen@2"
    assert store.put("pen", sample_meta(5), sample_arrays(5)).ref == "pen@4"
    assert [s.ref for s in store.delete("pen")] == ["pen@1", "pen@2", "pen@4"]
    assert len(store) == 0
    assert store.put("pen", sample_meta(), sample_arrays()).ref == "pen@5"


def test_a_missing_version_names_those_the_store_holds(store: SkillStore) -> None:
    store.put("pen", sample_meta(), sample_arrays())
    store.put("pen", sample_meta(1), sample_arrays(1))
    with pytest.raises(StoreError, match=r"no skill 'pen@7' .*versions 1, 2 of pen"):
        store.get("pen@7")
    with pytest.raises(StoreError, match=r"no skill 'cup'.*skill list"):
        store.delete("cup")


@pytest.mark.parametrize(
    ("ref", "message"),
    [
        ("pen@0", "whole number >= 1"),
        ("pen@x", "whole number >= 1"),
        ("pen@", "whole number"),
        ("../pen", "skill name"),
        ("", "skill name"),
        ("pen@1@2", "whole number"),
        ("pen@٣", "whole number"),
        # Past SQLite's integers (an OverflowError in the query) and int()'s 4300 digits.
        (f"pen@{2**63}", "at most 9223372036854775807"),
        ("pen@" + "9" * 5000, "at most 9223372036854775807"),
    ],
)
def test_a_bad_reference_names_what_is_allowed(ref: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message) as info:
        parse_ref(ref)
    assert len(str(info.value)) < 200


def test_parse_ref_reads_name_and_version() -> None:
    assert parse_ref("pen") == ("pen", None)
    assert parse_ref("pen.v2_a-b@12") == ("pen.v2_a-b", 12)


def test_find_by_name_tags_object_and_task(store: SkillStore) -> None:
    for i in range(12):
        tags = {
            "object": ["pen", "bottle", "cube"][i % 3],
            "task": ["lift", "rotate"][i % 2],
            "user": f"u{i}",
        }
        store.put(f"skill{i % 4}", sample_meta(i), sample_arrays(i, n_samples=5), tags)
    pens = store.find(object="pen")
    assert [s.tags["object"] for s in pens] == ["pen"] * 4
    lifts_of_pens = store.find(object="pen", task="lift")
    assert {s.ref for s in lifts_of_pens} == {s.ref for s in pens if s.tags["task"] == "lift"}
    assert store.find(tags={"object": "pen", "task": "lift"}) == lifts_of_pens
    assert [s.ref for s in store.find(name="skill1")] == ["skill1@1", "skill1@2", "skill1@3"]
    assert [s.ref for s in store.find(latest=True)] == [f"skill{k}@3" for k in range(4)]
    assert store.find(tags={"user": "u5"})[0].ref == "skill1@2"
    assert store.find(object="spoon") == []
    assert len(store.find()) == len(store) == 12


def test_show_json_takes_the_summary_and_the_stores_fields(store: SkillStore) -> None:
    stored = store.put("pen", sample_meta(), sample_arrays(), sample_tags())
    doc = stored.to_json()
    assert list(doc) == [
        "name", "version", "duration_s", "hash", "phases",
        "object_path_length_m", "object_rotation_deg", "total_normal_n", "tags",
    ]  # fmt: skip
    assert (doc["name"], doc["version"], doc["hash"]) == ("pen", 1, stored.hash)
    assert doc["phases"][1]["contacts"][0]["state"] == "sliding"
    assert doc["total_normal_n"] == {"min": 0.4, "max": 2.25}


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (lambda m: m.pop("summary"), r"meta\['summary'\] is missing"),
        (lambda m: m.pop("provenance"), r"meta\['provenance'\]"),
        (lambda m: m["summary"].pop("duration_s"), r"\['duration_s'\] must be a number"),
        (lambda m: m["summary"].update(object_rotation_deg=True), r"object_rotation_deg"),
        (lambda m: m["summary"].update(total_normal_n={"min": 1.0}), r"total_normal_n"),
        (lambda m: m["summary"].update(phases="all"), r"phases"),
        (lambda m: m.update(mu=float("nan")), r"meta\['mu'\] is nan"),
        (lambda m: m.update(extra={1: "a"}), r"meta\['extra'\] has the key 1"),
        (lambda m: m["provenance"].update(when=object()), r"meta\['provenance'\]\['when'\] is a object"),
    ],
)
def test_bad_meta_is_refused_naming_the_field(store: SkillStore, change, field: str) -> None:
    meta = sample_meta()
    change(meta)
    with pytest.raises(ConfigError, match=field):
        store.put("pen", meta, sample_arrays())
    assert len(store) == 0


@pytest.mark.parametrize(
    ("arrays", "tags", "message"),
    [
        ({"x": np.zeros(3, np.float32)}, {}, r"array 'x' has dtype float32; allowed: float64, int64"),
        ({"x": [1.0, 2.0]}, {}, r"array 'x' is a list"),
        ({"bad/name": np.zeros(3)}, {}, r"array name 'bad/name'"),
        ({}, {"ob ject": "pen"}, r"tag key 'ob ject'"),
        ({}, {"object": ""}, r"tag object='' is not allowed"),
        ({}, {"object": "a\nb"}, r"control characters"),
    ],
)
def test_bad_arrays_and_tags_are_refused_naming_them(store: SkillStore, arrays, tags, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        store.put("pen", sample_meta(), arrays, tags)


def test_a_bad_skill_name_is_refused(store: SkillStore) -> None:
    with pytest.raises(ConfigError, match=r"skill name 'pen@2'"):
        store.put("pen@2", sample_meta(), {})


def test_the_location_is_the_option_then_the_environment_then_the_user_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("DEXSKILL_DB", raising=False)
    assert db_path() == default_db_path()
    assert default_db_path().name == "skills.sqlite" and "dexskill" in default_db_path().parts
    monkeypatch.setenv("DEXSKILL_DB", str(tmp_path / "env.sqlite"))
    assert db_path() == tmp_path / "env.sqlite"
    assert db_path(tmp_path / "opt.sqlite") == tmp_path / "opt.sqlite"


def test_a_batch_that_fails_stores_none_of_its_skills(store: SkillStore) -> None:
    store.put("kept", sample_meta(), sample_arrays())
    with pytest.raises(ConfigError), store.batch():
        store.put("a", sample_meta(1), sample_arrays(1))
        store.put("b", sample_meta(2), {"x": np.zeros(2, np.int32)})
    assert [s.name for s in store.find()] == ["kept"]


def test_the_high_planes_are_a_zstd_frame_and_a_zlib_blob_of_format_1_still_reads() -> None:
    parts = check_parts(sample_meta(), sample_arrays(), {})
    blob = pack_arrays(parts.arrays)
    (n_header,) = struct.unpack_from("<I", blob, 1)
    assert blob[0] == 2 and blob[9 + n_header : 13 + n_header] == b"\x28\xb5\x2f\xfd"  # zstd's magic
    # Format 1 by hand: the same framing with the high planes through zlib.
    header = json.loads(blob[5 : 5 + n_header])
    (n_packed,) = struct.unpack_from("<I", blob, 5 + n_header)
    start = 9 + n_header
    high = zstandard.ZstdDecompressor().decompress(blob[start : start + n_packed])
    old_stream = zlib.compress(high, 1)
    old = b"".join(
        [
            b"\x01",
            blob[1 : 5 + n_header],
            struct.pack("<I", len(old_stream)),
            old_stream,
            blob[start + n_packed :],
        ]
    )
    assert [h[0] for h in header] == sorted(parts.arrays)
    assert_arrays_equal(unpack_arrays(old, source="test"), parts.arrays)
    with pytest.raises(StoreError, match="unknown blob format"):
        unpack_arrays(b"\x03" + blob[1:], source="test")
