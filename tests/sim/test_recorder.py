"""The HDF5 episode recorder: exact round trips, chunked streaming, flat memory, corrupt files."""

from __future__ import annotations

import dataclasses
import re
import tempfile
from pathlib import Path

import h5py
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dexskill.core.errors import ConfigError, StoreError
from dexskill.sim import Episode, Recorder, StepRecord, list_episodes, load_episode
from dexskill.sim.recording_file import SCHEMA_ATTR, SCHEMA_VERSION
from dexskill.sim.step_schema import (
    PACK_DTYPES,
    PACK_WIDTHS,
    PACKED_FIELDS,
    STEP_FIELDS,
    FieldSpec,
    check_step_fields,
)

DOCS = Path(__file__).resolve().parents[2] / "docs" / "recording.md"
ARRAY_FIELDS = [spec for spec in STEP_FIELDS if spec.shape]


def random_step(rng: np.random.Generator, t_s: float) -> StepRecord:
    """A step of random data; pads without contact have NaN contact points, as the sim writes them."""
    no_contact = rng.random(4) < 0.4
    point = rng.normal(0.0, 0.05, size=(4, 3))
    point[no_contact] = np.nan
    force = rng.uniform(0.0, 5.0, size=4)
    force[no_contact] = 0.0
    truth_point = point + rng.normal(0.0, 0.001, size=(4, 3))
    truth_normal = rng.normal(size=(4, 3))
    truth_normal /= np.linalg.norm(truth_normal, axis=1, keepdims=True)
    truth_normal[no_contact] = np.nan
    quat = rng.normal(size=4)
    return StepRecord(
        t_s=t_s,
        q_cmd=rng.uniform(-1.5, 1.5, 16),
        q=rng.uniform(-1.5, 1.5, 16),
        qd=rng.normal(0.0, 2.0, 16),
        tau=rng.normal(0.0, 0.5, 16),
        tactile_counts=rng.integers(0, 4096, size=(4, 8, 4)).astype(np.uint16),
        contact_point_palm=point,
        contact_force_n=force,
        truth_point_world=truth_point,
        truth_normal_world=truth_normal,
        truth_force_n=force * 1.1,
        object_pos=rng.normal(0.0, 0.05, 3),
        object_quat=quat / np.linalg.norm(quat),
        object_vel=rng.normal(0.0, 0.1, 6),
    )


def step_kwargs(**changes: object) -> dict[str, object]:
    """Keyword arguments of a valid StepRecord, with some replaced."""
    step = random_step(np.random.default_rng(0), 0.0)
    kwargs: dict[str, object] = {spec.name: getattr(step, spec.name) for spec in STEP_FIELDS}
    kwargs.update(changes)
    return kwargs


def record(path: Path, name: str, steps: list[StepRecord], *, chunk_steps: int, **attrs: object) -> None:
    with Recorder(path, chunk_steps=chunk_steps) as recorder:
        recorder.begin_episode(name, attrs=attrs or None)
        for step in steps:
            recorder.append(step)
        recorder.end_episode(attrs={"ended_by": "test"})


def assert_episode_equals(episode: Episode, steps: list[StepRecord]) -> None:
    assert episode.n_steps == len(steps) == len(episode)
    for spec in STEP_FIELDS:
        loaded = getattr(episode, spec.name)
        expected = np.array([getattr(step, spec.name) for step in steps], dtype=spec.dtype).reshape(
            len(steps), *spec.shape
        )
        assert loaded.dtype == spec.dtype, spec.name
        assert loaded.shape == (len(steps), *spec.shape), spec.name
        assert np.array_equal(loaded, expected, equal_nan=spec.dtype.kind == "f"), spec.name


# --------------------------------------------------------------------- round trips


def test_a_recorded_episode_reloads_exactly(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    chunk_steps = 64
    steps = [random_step(rng, 0.003 * i) for i in range(2 * chunk_steps + 37)]
    path = tmp_path / "run.h5"
    record(path, "ep0", steps, chunk_steps=chunk_steps, seed=1, object="cube", mu=0.5, gravity=True)

    episode = load_episode(path, "ep0")
    assert episode.name == "ep0"
    assert_episode_equals(episode, steps)
    assert episode.tactile_counts.dtype == np.uint16
    assert episode.attrs == {
        "seed": 1,
        "object": "cube",
        "mu": 0.5,
        "gravity": True,
        "ended_by": "test",
        "n_steps": len(steps),
        "complete": True,
    }
    assert all(isinstance(v, str | int | float | bool) for v in episode.attrs.values())


def test_rows_written_in_place_reload_as_the_steps(tmp_path: Path) -> None:
    """The simulator's path: each field placed by PACKED_FIELDS into the buffers, across chunk ends."""
    rng = np.random.default_rng(4)
    steps = [random_step(rng, 0.003 * i) for i in range(23)]
    assert sorted(PACKED_FIELDS) == sorted(spec.name for spec in STEP_FIELDS)
    with Recorder(tmp_path / "run.h5", chunk_steps=8) as recorder:
        recorder.begin_episode("packed")
        for step in steps:
            buffers, i = recorder.packed_row()
            assert [b.shape[1] for b in buffers] == list(PACK_WIDTHS)
            assert [b.dtype for b in buffers] == list(PACK_DTYPES)
            for name, place in PACKED_FIELDS.items():
                buffers[place.pack][i, place.start : place.stop] = np.ravel(getattr(step, name))
            recorder.commit_row()
        assert recorder.n_steps == len(steps) and recorder.buffered_steps == len(steps) % 8
        recorder.end_episode()
    assert_episode_equals(load_episode(tmp_path / "run.h5", "packed"), steps)


def test_in_place_rows_need_an_open_episode(tmp_path: Path) -> None:
    with Recorder(tmp_path / "run.h5") as recorder:
        with pytest.raises(ConfigError, match="begin_episode"):
            recorder.packed_row()
        with pytest.raises(ConfigError, match="begin_episode"):
            recorder.commit_row()


def test_nan_contact_points_round_trip_as_nan(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    steps = [random_step(rng, float(i)) for i in range(50)]
    record(tmp_path / "run.h5", "ep", steps, chunk_steps=16)
    loaded = load_episode(tmp_path / "run.h5").contact_point_palm
    expected = np.stack([s.contact_point_palm for s in steps])
    assert np.isnan(expected).any() and not np.isnan(expected).all()
    np.testing.assert_array_equal(np.isnan(loaded), np.isnan(expected))
    np.testing.assert_array_equal(loaded[~np.isnan(loaded)], expected[~np.isnan(expected)])


@settings(max_examples=25, deadline=None)
@given(n_steps=st.integers(0, 200), chunk_steps=st.integers(1, 50), seed=st.integers(0, 2**32 - 1))
def test_any_length_and_chunk_size_round_trips(n_steps: int, chunk_steps: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    steps = [random_step(rng, 0.003 * i) for i in range(n_steps)]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "run.h5"
        record(path, "ep", steps, chunk_steps=chunk_steps)
        episode = load_episode(path)
        assert_episode_equals(episode, steps)
        assert episode.attrs["n_steps"] == n_steps


def test_two_episodes_in_one_file_are_independent(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    first = [random_step(rng, 0.01 * i) for i in range(130)]
    second = [random_step(rng, 5.0 + 0.01 * i) for i in range(7)]
    path = tmp_path / "run.h5"
    with Recorder(path, chunk_steps=50) as recorder:
        recorder.begin_episode("grasp", attrs={"trial": 1})
        for step in first:
            recorder.append(step)
        recorder.end_episode()
        recorder.begin_episode("rotate", attrs={"trial": 2})
        for step in second:
            recorder.append(step)
    assert list_episodes(path) == ["grasp", "rotate"]
    grasp, rotate = load_episode(path, "grasp"), load_episode(path, "rotate")
    assert_episode_equals(grasp, first)
    assert_episode_equals(rotate, second)
    assert (grasp.attrs["trial"], rotate.attrs["trial"]) == (1, 2)
    assert load_episode(path).name == "grasp"


def test_episodes_are_listed_in_recording_order_across_sessions(tmp_path: Path) -> None:
    rng = np.random.default_rng(4)
    path = tmp_path / "run.h5"
    for name in ["zeta", "alpha", "mid"]:
        record(path, name, [random_step(rng, 0.0)], chunk_steps=4)
    assert list_episodes(path) == ["zeta", "alpha", "mid"]


def test_an_empty_episode_loads_with_zero_rows(tmp_path: Path) -> None:
    record(tmp_path / "run.h5", "nothing", [], chunk_steps=8)
    episode = load_episode(tmp_path / "run.h5")
    assert episode.n_steps == 0
    assert episode.q.shape == (0, 16)
    assert episode.tactile_counts.shape == (0, 4, 8, 4)


def test_a_loaded_step_is_the_recorded_step(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    steps = [random_step(rng, 0.003 * i) for i in range(20)]
    record(tmp_path / "run.h5", "ep", steps, chunk_steps=8)
    episode = load_episode(tmp_path / "run.h5")
    replayed = episode.step(13)
    for spec in STEP_FIELDS:
        assert np.array_equal(getattr(replayed, spec.name), getattr(steps[13], spec.name), equal_nan=True)
    with pytest.raises(ConfigError, match="step index"):
        episode.step(20)


def test_loaded_arrays_are_read_only(tmp_path: Path) -> None:
    record(tmp_path / "run.h5", "ep", [random_step(np.random.default_rng(0), 0.0)], chunk_steps=4)
    episode = load_episode(tmp_path / "run.h5")
    with pytest.raises(ValueError, match="read-only"):
        episode.q[0, 0] = 1.0


# --------------------------------------------------------------------- never overwrite


def test_beginning_an_existing_episode_is_refused_and_leaves_it_intact(tmp_path: Path) -> None:
    rng = np.random.default_rng(6)
    steps = [random_step(rng, 0.01 * i) for i in range(40)]
    path = tmp_path / "run.h5"
    record(path, "ep", steps, chunk_steps=16, seed=6)

    with Recorder(path) as recorder:  # a later session, mode "a"
        with pytest.raises(ConfigError, match=r"'ep' already exists.*never overwritten"):
            recorder.begin_episode("ep", attrs={"seed": 99})
        assert recorder.episode is None
    with Recorder(path) as recorder:  # and within one session
        recorder.begin_episode("other")
        recorder.end_episode()
        with pytest.raises(ConfigError, match="already exists"):
            recorder.begin_episode("other")

    episode = load_episode(path, "ep")
    assert_episode_equals(episode, steps)
    assert episode.attrs["seed"] == 6
    assert list_episodes(path) == ["ep", "other"]


@pytest.mark.parametrize("name", ["", "a/b", "/root", ".", "..", "nul\x00byte"])
def test_episode_names_must_be_valid_group_names(tmp_path: Path, name: str) -> None:
    with Recorder(tmp_path / "run.h5") as recorder, pytest.raises(ConfigError, match="episode name"):
        recorder.begin_episode(name)
    assert list_episodes(tmp_path / "run.h5") == []


@pytest.mark.parametrize(
    ("attrs", "message"),
    [
        ({"gains": [1.0, 2.0]}, "str, int, float or bool"),
        ({"nothing": None}, "str, int, float or bool"),
        ({"n_steps": 3}, "reserved"),
        ({"complete": True}, "reserved"),
        ({"": 1}, "non-empty"),
    ],
)
def test_bad_attributes_are_refused_before_anything_is_written(
    tmp_path: Path, attrs: dict[str, object], message: str
) -> None:
    with Recorder(tmp_path / "run.h5") as recorder:
        with pytest.raises(ConfigError, match=message):
            recorder.begin_episode("ep", attrs=attrs)
        recorder.begin_episode("ep2")
        with pytest.raises(ConfigError, match=message):
            recorder.end_episode(attrs=attrs)
        assert recorder.episode == "ep2"  # still open: a bad end leaves the episode recordable
    assert list_episodes(tmp_path / "run.h5") == ["ep2"]


def test_numpy_scalar_attributes_are_stored_as_python_scalars(tmp_path: Path) -> None:
    with Recorder(tmp_path / "run.h5") as recorder:
        recorder.begin_episode("ep", attrs={"seed": np.int64(3), "mu": np.float32(0.5), "ok": np.bool_(True)})
    attrs = load_episode(tmp_path / "run.h5").attrs
    assert attrs["seed"] == 3 and type(attrs["seed"]) is int
    assert attrs["mu"] == 0.5 and type(attrs["mu"]) is float
    assert attrs["ok"] is True


# --------------------------------------------------------------------- lifecycle


def test_lifecycle_misuse_is_a_config_error(tmp_path: Path) -> None:
    step = random_step(np.random.default_rng(0), 0.0)
    recorder = Recorder(tmp_path / "run.h5")
    with pytest.raises(ConfigError, match="begin_episode"):
        recorder.append(step)
    with pytest.raises(ConfigError, match="begin_episode"):
        recorder.end_episode()
    recorder.begin_episode("a")
    with pytest.raises(ConfigError, match="still open"):
        recorder.begin_episode("b")
    with pytest.raises(ConfigError, match="StepRecord"):
        recorder.append({"t_s": 0.0})
    recorder.close()
    recorder.close()  # harmless
    with pytest.raises(ConfigError, match="closed"):
        recorder.begin_episode("c")
    assert load_episode(tmp_path / "run.h5", "a").attrs["complete"] is True


def test_an_exception_in_the_with_block_keeps_the_steps_and_marks_the_episode_incomplete(
    tmp_path: Path,
) -> None:
    rng = np.random.default_rng(7)
    steps = [random_step(rng, 0.01 * i) for i in range(25)]
    with pytest.raises(RuntimeError, match="diverged"), Recorder(tmp_path / "run.h5", chunk_steps=10) as rec:
        rec.begin_episode("crash")
        for step in steps:
            rec.append(step)
        raise RuntimeError("simulation diverged")
    episode = load_episode(tmp_path / "run.h5")
    assert_episode_equals(episode, steps)
    assert episode.attrs["complete"] is False
    assert episode.attrs["n_steps"] == 25


def test_close_ends_an_open_episode(tmp_path: Path) -> None:
    rng = np.random.default_rng(8)
    steps = [random_step(rng, 0.01 * i) for i in range(3)]
    recorder = Recorder(tmp_path / "run.h5")
    recorder.begin_episode("ep")
    for step in steps:
        recorder.append(step)
    recorder.close()
    episode = load_episode(tmp_path / "run.h5")
    assert_episode_equals(episode, steps)
    assert episode.attrs["complete"] is True


def test_write_modes(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    record(path, "old", [random_step(np.random.default_rng(0), 0.0)], chunk_steps=4)
    with pytest.raises(ConfigError, match="already exists"):
        Recorder(path, mode="x")
    with Recorder(path, mode="a") as recorder:
        recorder.begin_episode("new")
    assert list_episodes(path) == ["old", "new"]
    with Recorder(path, mode="w") as recorder:
        recorder.begin_episode("fresh")
    assert list_episodes(path) == ["fresh"]
    with Recorder(tmp_path / "new.h5", mode="x"):
        pass
    assert list_episodes(tmp_path / "new.h5") == []


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"mode": "r"}, "mode must be one of"),
        ({"mode": "r+"}, "mode must be one of"),
        ({"chunk_steps": 0}, "chunk_steps"),
        ({"chunk_steps": 100_001}, "chunk_steps"),
        ({"chunk_steps": True}, "chunk_steps"),
        ({"chunk_steps": 10.0}, "chunk_steps"),
        ({"flush_interval_s": -0.1}, r"flush_interval_s: must be >= 0 s"),
        ({"flush_interval_s": 61.0}, r"flush_interval_s: must be <= 60 s"),
        ({"flush_interval_s": float("nan")}, "flush_interval_s: expected a finite number"),
        ({"flush_interval_s": "1"}, "flush_interval_s: expected a number"),
        ({"overwrite": "yes"}, "overwrite must be True or False"),
    ],
)
def test_bad_recorder_arguments_are_config_errors(
    tmp_path: Path, kwargs: dict[str, object], message: str
) -> None:
    with pytest.raises(ConfigError, match=message):
        Recorder(tmp_path / "run.h5", **kwargs)
    assert not (tmp_path / "run.h5").exists()


# --------------------------------------------------------------------- layout on disk


def test_datasets_are_chunked_along_the_step_axis(tmp_path: Path) -> None:
    rng = np.random.default_rng(9)
    record(tmp_path / "run.h5", "ep", [random_step(rng, float(i)) for i in range(300)], chunk_steps=128)
    with h5py.File(tmp_path / "run.h5", "r") as f:
        assert f.attrs[SCHEMA_ATTR] == SCHEMA_VERSION
        group = f["ep"]
        assert sorted(group.keys()) == sorted(spec.name for spec in STEP_FIELDS)
        for spec in STEP_FIELDS:
            dataset = group[spec.name]
            assert dataset.shape == (300, *spec.shape)
            assert dataset.dtype == spec.dtype
            assert dataset.chunks == (128, *spec.shape), spec.name
            assert dataset.maxshape == (None, *spec.shape), spec.name
            assert dataset.compression == ("gzip" if spec.compressed else None), spec.name
            assert dataset.attrs["unit"] == spec.unit
            assert dataset.attrs["frame"] == spec.frame
    assert [spec.name for spec in STEP_FIELDS if spec.compressed] == ["tactile_counts"]


def test_memory_stays_flat_over_a_long_recording(tmp_path: Path) -> None:
    rng = np.random.default_rng(10)
    pool = [random_step(rng, 0.0) for _ in range(97)]
    chunk_steps = 1000
    n_steps = 200_000
    path = tmp_path / "long.h5"
    # No timed writes: this counts what the chunk writes alone keep in memory.
    with Recorder(path, chunk_steps=chunk_steps, flush_interval_s=60.0) as recorder:
        nbytes = recorder.buffer_nbytes
        # One buffer of chunk_steps rows: 94 + 28 truth float64 and 128 uint16 numbers per step.
        assert nbytes == chunk_steps * ((94 + 28) * 8 + 128 * 2)
        recorder.begin_episode("long")
        high_water = 0
        for i in range(n_steps):
            recorder.append(pool[i % len(pool)])
            high_water = max(high_water, recorder.buffered_steps)
            if i % 10_007 == 0:
                assert recorder.buffer_nbytes == nbytes
                # Everything but the buffered tail is already in the file.
                assert recorder.n_steps - recorder.buffered_steps == (i + 1) // chunk_steps * chunk_steps
        assert high_water == chunk_steps - 1  # a full buffer is written at once
        assert recorder.n_steps == n_steps
        assert recorder.buffer_nbytes == nbytes
    with h5py.File(path, "r") as f:
        assert f["long"].attrs["n_steps"] == n_steps
        q = f["long/q"]
        assert q.shape == (n_steps, 16)
        for i in (0, 96, 97, 123_456, n_steps - 1):
            np.testing.assert_array_equal(q[i], pool[i % len(pool)].q)
            np.testing.assert_array_equal(f["long/tactile_counts"][i], pool[i % len(pool)].tactile_counts)


def test_without_a_timed_write_nothing_is_written_until_a_chunk_is_full(tmp_path: Path) -> None:
    step = random_step(np.random.default_rng(11), 0.0)
    with Recorder(tmp_path / "run.h5", chunk_steps=10, flush_interval_s=60.0) as recorder:
        recorder.begin_episode("ep")
        for i in range(9):
            recorder.append(step)
            assert recorder.buffered_steps == i + 1
        recorder.append(step)
        assert recorder.buffered_steps == 0
        assert recorder.n_steps == 10


# --------------------------------------------------------------------- unreadable files


def test_unknown_episode_name_lists_the_stored_ones(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    rng = np.random.default_rng(12)
    record(path, "grasp", [random_step(rng, 0.0)], chunk_steps=4)
    record(path, "rotate", [random_step(rng, 0.0)], chunk_steps=4)
    with pytest.raises(StoreError, match=r"no episode 'spin'.*grasp, rotate"):
        load_episode(path, "spin")


def test_a_file_without_episodes_has_nothing_to_load(tmp_path: Path) -> None:
    with Recorder(tmp_path / "run.h5"):
        pass
    with pytest.raises(StoreError, match="no episodes"):
        load_episode(tmp_path / "run.h5")


def test_a_missing_file_is_a_store_error(tmp_path: Path) -> None:
    with pytest.raises(StoreError, match=re.escape(str(tmp_path / "absent.h5"))):
        load_episode(tmp_path / "absent.h5")


def test_random_bytes_are_a_store_error_naming_the_path(tmp_path: Path) -> None:
    path = tmp_path / "noise.h5"
    path.write_bytes(np.random.default_rng(13).bytes(4096))
    for read in (load_episode, list_episodes):
        with pytest.raises(StoreError, match=re.escape(str(path))):
            read(path)
    with pytest.raises(StoreError, match=re.escape(str(path))):
        Recorder(path)
    assert path.stat().st_size == 4096  # mode "a" did not touch it


@pytest.mark.parametrize("keep", [0.1, 0.5, 0.9])
def test_a_truncated_recording_is_a_store_error(tmp_path: Path, keep: float) -> None:
    rng = np.random.default_rng(14)
    path = tmp_path / "run.h5"
    record(path, "ep", [random_step(rng, float(i)) for i in range(500)], chunk_steps=100)
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(StoreError, match=re.escape(str(path))):
        load_episode(path)


def test_a_corrupt_compressed_chunk_is_a_store_error(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    record(path, "ep", [random_step(np.random.default_rng(18), float(i)) for i in range(64)], chunk_steps=32)
    with h5py.File(path, "r") as f:
        info = f["ep/tactile_counts"].id.get_chunk_info(1)
    data = bytearray(path.read_bytes())
    data[info.byte_offset : info.byte_offset + info.size] = b"\xff" * info.size
    path.write_bytes(bytes(data))
    with pytest.raises(StoreError, match=r"cannot read episode 'ep'"):
        load_episode(path)


@pytest.mark.parametrize("version", ["recording/0", "recording/3", None])
def test_another_schema_version_is_a_store_error(tmp_path: Path, version: str | None) -> None:
    path = tmp_path / "run.h5"
    record(path, "ep", [random_step(np.random.default_rng(15), 0.0)], chunk_steps=4)
    with h5py.File(path, "a") as f:
        if version is None:
            del f.attrs[SCHEMA_ATTR]
        else:
            f.attrs[SCHEMA_ATTR] = version
    expected = "no 'dexskill_schema'" if version is None else re.escape(f"schema '{version}'")
    for read in (load_episode, list_episodes):
        with pytest.raises(StoreError, match=expected):
            read(path)
    with pytest.raises(StoreError, match=expected):
        Recorder(path)


def test_a_foreign_hdf5_file_is_not_appended_to(tmp_path: Path) -> None:
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f["data"] = np.arange(3)
    with pytest.raises(StoreError, match="not a dexskill recording"):
        Recorder(path)


@pytest.mark.parametrize("damage", ["missing", "shape", "dtype", "length"])
def test_a_damaged_episode_is_a_store_error(tmp_path: Path, damage: str) -> None:
    path = tmp_path / "run.h5"
    record(path, "ep", [random_step(np.random.default_rng(16), float(i)) for i in range(5)], chunk_steps=4)
    with h5py.File(path, "a") as f:
        del f["ep/q"]
        if damage == "shape":
            f["ep/q"] = np.zeros((5, 15))
        elif damage == "dtype":
            f["ep/q"] = np.zeros((5, 16), dtype=np.float32)
        elif damage == "length":
            f["ep/q"] = np.zeros((4, 16))
    with pytest.raises(StoreError, match="ep"):
        load_episode(path)


# --------------------------------------------------------------------- StepRecord


@pytest.mark.parametrize("spec", ARRAY_FIELDS, ids=lambda spec: spec.name)
def test_step_record_rejects_a_wrong_shape(spec: FieldSpec) -> None:
    wrong = np.zeros((*spec.shape[:-1], spec.shape[-1] + 1), dtype=spec.dtype)
    with pytest.raises(ConfigError, match=rf"StepRecord\.{spec.name} must have shape"):
        StepRecord(**step_kwargs(**{spec.name: wrong}))
    with pytest.raises(ConfigError, match=rf"StepRecord\.{spec.name}"):
        StepRecord(**step_kwargs(**{spec.name: np.zeros(spec.shape, dtype=spec.dtype)[None]}))


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"t_s": float("nan")}, "t_s must be finite"),
        ({"t_s": float("inf")}, "t_s must be finite"),
        ({"t_s": "soon"}, "t_s must be a number"),
        ({"tactile_counts": np.full((4, 8, 4), 4096, dtype=np.uint16)}, "0…4095"),
        ({"tactile_counts": np.full((4, 8, 4), -1, dtype=np.int64)}, "0…4095"),
        ({"tactile_counts": np.full((4, 8, 4), 70000, dtype=np.int64)}, "0…4095"),
        ({"tactile_counts": np.full((4, 8, 4), 2.5)}, "whole counts"),
        ({"q": np.full(16, "x")}, "real numbers"),
        ({"q": np.full(16, 1 + 2j)}, "real numbers"),
    ],
)
def test_step_record_rejects_bad_values(changes: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        StepRecord(**step_kwargs(**changes))


def test_step_record_converts_lists_and_integer_counts() -> None:
    step = StepRecord(
        **step_kwargs(
            q=list(range(16)), tactile_counts=np.full((4, 8, 4), 4095, dtype=np.int64), t_s=np.int32(2)
        )
    )
    assert step.q.dtype == np.float64 and step.q[5] == 5.0
    assert step.tactile_counts.dtype == np.uint16 and step.tactile_counts.max() == 4095
    assert step.t_s == 2.0 and type(step.t_s) is float


def test_step_record_keeps_nan_in_states() -> None:
    step = StepRecord(**step_kwargs(qd=np.full(16, np.nan)))
    assert np.isnan(step.qd).all()


def test_step_record_owns_read_only_copies() -> None:
    q = np.zeros(16)
    counts = np.zeros((4, 8, 4), dtype=np.uint16)
    step = StepRecord(**step_kwargs(q=q, tactile_counts=counts))
    q[0] = 1.0
    counts[0, 0, 0] = 7
    assert step.q[0] == 0.0 and step.tactile_counts[0, 0, 0] == 0
    for spec in ARRAY_FIELDS:
        array = getattr(step, spec.name)
        assert array.shape == spec.shape and array.dtype == spec.dtype
        with pytest.raises(ValueError, match="read-only"):
            array[(0,) * len(spec.shape)] = 1


def test_step_record_replace_revalidates() -> None:
    step = random_step(np.random.default_rng(17), 0.0)
    moved = dataclasses.replace(step, t_s=1.0)
    assert moved.t_s == 1.0
    assert np.array_equal(moved.q, step.q)
    with pytest.raises(ConfigError):
        dataclasses.replace(step, q=np.zeros(3))


# --------------------------------------------------------------------- one schema


def test_step_record_episode_and_schema_name_the_same_fields() -> None:
    names = [spec.name for spec in STEP_FIELDS]
    assert [f.name for f in dataclasses.fields(StepRecord) if f.init] == names
    assert [f.name for f in dataclasses.fields(Episode)] == ["name", "attrs", *names]
    assert len(set(names)) == len(names)


def test_the_documentation_describes_every_field() -> None:
    text = DOCS.read_text()
    assert SCHEMA_VERSION in text
    for spec in STEP_FIELDS:
        shape = ", ".join(["n", *map(str, spec.shape)])
        row = re.search(rf"^\| `{spec.name}` \| \({shape}\) \| {spec.dtype.name} \|", text, re.MULTILINE)
        assert row, (
            f"docs/recording.md has no table row for {spec.name} with shape ({shape}) {spec.dtype.name}"
        )


def test_step_record_and_episode_are_the_schemas_fields_and_a_drift_fails_at_import() -> None:
    """StepRecord and Episode spell their fields out for the type checker; check_step_fields holds them."""
    names = tuple(spec.name for spec in STEP_FIELDS)
    assert tuple(f.name for f in dataclasses.fields(StepRecord) if f.init) == names
    assert tuple(f.name for f in dataclasses.fields(Episode) if f.init) == ("name", "attrs", *names)

    @dataclasses.dataclass
    class Drifted:
        t_s: float
        q: np.ndarray  # q_cmd missing

    with pytest.raises(TypeError, match="differ from STEP_FIELDS"):
        check_step_fields(Drifted)
