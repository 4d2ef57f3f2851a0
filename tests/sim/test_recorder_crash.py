"""What a crash leaves of a recording: a file that opens, every step but the last second, a clear note.

Two ways to crash a writer. A byte copy of the file taken while its recorder
is open is exactly what a SIGKILL at that moment would leave (the kernel keeps
every byte written; HDF5's unflushed state dies with the process), so it tests
each moment in-process. Real processes killed with SIGKILL test the same at
moments the test does not choose, with rows that each carry their own index
so that every stored value can be checked.
"""

from __future__ import annotations

import itertools
import math
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from dexskill.core.errors import ConfigError, StoreError
from dexskill.sim import Recorder, inspect_recording, list_episodes, load_episode
from dexskill.sim import recorder as recorder_module
from dexskill.sim import recording_file as recording_file_module
from dexskill.sim.recording_file import SCHEMA_ATTR, SCHEMA_VERSION, probe_metadata
from dexskill.sim.step_schema import STEP_FIELDS
from tests.sim.test_recorder import assert_episode_equals, random_step

_SNAPSHOTS = itertools.count()


def snapshot(path: Path) -> Path:
    """The file as a writer killed now would leave it, under a new name."""
    copy = path.with_name(f"killed{next(_SNAPSHOTS)}-{path.name}")
    shutil.copyfile(path, copy)
    return copy


def rows(i: np.ndarray) -> list[np.ndarray]:
    """Steps ``i`` (n,) as their field values in STEP_FIELDS order, each value a function of the index."""
    values = []
    for k, spec in enumerate(STEP_FIELDS):
        size = math.prod(spec.shape)
        grid = i[:, None] * size + np.arange(size)[None, :] + k
        if spec.dtype.kind == "u":
            grid = grid % 4096
        values.append(grid.astype(spec.dtype).reshape(len(i), *spec.shape))
    values[0] = 0.003 * i  # t_s
    return values


# --------------------------------------------------------------------- in-process snapshots


def test_the_header_is_on_disk_before_the_first_step(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    with Recorder(path) as recorder:
        created = snapshot(path)
        recorder.begin_episode("ep", attrs={"seed": 3})
        begun = snapshot(path)
    info = inspect_recording(created)
    assert not info.closed and info.episodes == () and not info.complete
    with h5py.File(created, "r", swmr=True) as f:
        assert f.attrs[SCHEMA_ATTR] == SCHEMA_VERSION
    episode = load_episode(begun)
    assert episode.n_steps == 0 and episode.attrs["seed"] == 3 and not episode.complete
    assert episode.note is not None and "holds 0 steps" in episode.note
    assert inspect_recording(path).complete  # the writer closed the original


def test_a_crash_loses_only_the_steps_since_the_last_timed_write(tmp_path: Path) -> None:
    rng = np.random.default_rng(20)
    steps = [random_step(rng, 0.003 * i) for i in range(12)]
    path = tmp_path / "run.h5"
    # A chunk far larger than the run: only the clock writes anything before the end.
    with Recorder(path, chunk_steps=100_000, flush_interval_s=0.2) as recorder:
        recorder.begin_episode("ep")
        for step in steps[:5]:
            recorder.append(step)
        assert inspect_recording(snapshot(path)).episodes[0].n_steps == 0
        assert recorder.buffered_steps == 5
        time.sleep(0.25)
        recorder.append(steps[5])  # the first step after the interval writes all six
        assert recorder.buffered_steps == 0
        assert_episode_equals(load_episode(snapshot(path)), steps[:6])
        for step in steps[6:]:
            recorder.append(step)
    assert_episode_equals(load_episode(path), steps)


@pytest.mark.parametrize("chunk_steps", [1, 5, 8])
def test_timed_writes_within_a_chunk_reload_exactly(tmp_path: Path, chunk_steps: int) -> None:
    """flush_interval_s = 0 writes every step: a chunk is written again and again as it fills."""
    rng = np.random.default_rng(21)
    steps = [random_step(rng, 0.003 * i) for i in range(3 * 8 + 3)]
    path = tmp_path / "run.h5"
    with Recorder(path, chunk_steps=chunk_steps, flush_interval_s=0.0) as recorder:
        recorder.begin_episode("ep")
        for i, step in enumerate(steps):
            recorder.append(step)
            assert recorder.buffered_steps == 0
            if i % 7 == 3:
                assert_episode_equals(load_episode(snapshot(path)), steps[: i + 1])
    assert_episode_equals(load_episode(path), steps)


def test_timed_writes_across_compressed_chunks_reload_exactly(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A 2500-step buffer written every ~50 steps: the tactile chunks (1000 rows) are filled in parts."""
    clock = itertools.count(step=0.01)  # a loop of 100 steps/s, without waiting for it
    monkeypatch.setattr(recorder_module, "_now", lambda: next(clock))
    rng = np.random.default_rng(24)
    steps = [random_step(rng, 0.003 * i) for i in range(2600)]
    path = tmp_path / "run.h5"
    with Recorder(path, chunk_steps=2500, flush_interval_s=0.5) as recorder:
        recorder.begin_episode("ep")
        for i, step in enumerate(steps):
            recorder.append(step)
            assert recorder.buffered_steps <= 50
            if i == 1234:
                assert_episode_equals(load_episode(snapshot(path)), steps[: i + 1 - recorder.buffered_steps])
    assert_episode_equals(load_episode(path), steps)
    with h5py.File(path, "r") as f:
        assert f["ep/q"].chunks == (2500, 16)
        assert f["ep/tactile_counts"].chunks == (1000, 4, 8, 4)


def test_a_leftover_is_refused_by_name_unless_overwrite(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    with Recorder(path, chunk_steps=4, flush_interval_s=0.0) as recorder:
        recorder.begin_episode("ep")
        for i in range(6):
            recorder.append(random_step(np.random.default_rng(i), 0.003 * i))
        killed = snapshot(path)
    info = inspect_recording(killed)
    assert info.describe() == (
        f"{killed}: incomplete recording, its writer did not close it (killed or crashed?); "
        "it holds 'ep' 6 steps (incomplete)"
    )
    second = tmp_path / "second.h5"
    shutil.copyfile(killed, second)
    for mode, says in (("a", ": incomplete recording"), ("x", " already exists")):
        with pytest.raises(ConfigError, match=rf"^{re.escape(str(killed) + says)}.*--overwrite"):
            Recorder(killed, mode=mode)
    assert inspect_recording(killed).episodes[0].n_steps == 6  # refusing did not touch it
    with Recorder(killed, overwrite=True) as recorder:
        recorder.begin_episode("again")
    assert list_episodes(killed) == ["again"] and inspect_recording(killed).complete
    with Recorder(second, mode="w"):  # mode "w" replaces whatever is there, as before
        pass
    assert list_episodes(second) == [] and inspect_recording(second).complete


def test_an_episode_ended_by_an_exception_is_incomplete_but_its_file_takes_more(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    with pytest.raises(RuntimeError), Recorder(path) as recorder:
        recorder.begin_episode("failed")
        recorder.append(random_step(np.random.default_rng(0), 0.0))
        raise RuntimeError("diverged")
    info = inspect_recording(path)
    assert info.closed and not info.complete
    assert (
        "an episode was not ended" in info.describe() and "'failed' 1 steps (incomplete)" in info.describe()
    )
    with Recorder(path) as recorder:  # a closed file is appended to
        recorder.begin_episode("next")
    assert list_episodes(path) == ["failed", "next"]


def test_a_killed_episode_loads_up_to_its_shortest_dataset(tmp_path: Path) -> None:
    """A writer killed inside a write may have grown some datasets and not yet the others."""
    rng = np.random.default_rng(22)
    steps = [random_step(rng, 0.003 * i) for i in range(10)]
    path = tmp_path / "run.h5"
    with Recorder(path, chunk_steps=4, flush_interval_s=60.0) as recorder:
        recorder.begin_episode("ep")
        for step in steps:
            recorder.append(step)
        recorder.close()
    with h5py.File(path, "a") as f:
        f["ep"].attrs["complete"] = False
        f["ep/q"].resize(7, axis=0)
    episode = load_episode(path)
    assert_episode_equals(episode, steps[:7])
    assert episode.attrs["n_steps"] == 7
    assert episode.note == (
        "episode 'ep' is incomplete: its recorder never ended it (killed, crashed or raised); "
        "it holds 7 steps, t_s up to 0.018 s"
    )


def test_a_writer_outside_swmr_is_named_with_the_fix(tmp_path: Path) -> None:
    path = tmp_path / "foreign.h5"
    with h5py.File(path, "w", libver="latest") as f:
        f.attrs[SCHEMA_ATTR] = SCHEMA_VERSION
        f.flush()
        killed = snapshot(path)
    with pytest.raises(StoreError, match=rf"{re.escape(str(killed))} is held by a writer.*h5clear -s"):
        load_episode(killed)
    with pytest.raises(StoreError, match="--overwrite"):
        Recorder(killed)


def test_a_recording_from_before_swmr_still_takes_episodes(tmp_path: Path) -> None:
    path = tmp_path / "old.h5"
    with h5py.File(path, "w") as f:  # HDF5's oldest format, as recordings were written before
        f.attrs[SCHEMA_ATTR] = SCHEMA_VERSION
    steps = [random_step(np.random.default_rng(23), 0.003 * i) for i in range(9)]
    with Recorder(path, chunk_steps=4, flush_interval_s=0.0) as recorder:
        recorder.begin_episode("ep")
        for step in steps:
            recorder.append(step)
        assert_episode_equals(load_episode(snapshot(path)), steps)  # flushed all the same
    assert_episode_equals(load_episode(path), steps)


# --------------------------------------------------------------------- real processes, SIGKILL

WRITER = """
import sys, time
import numpy as np
from tests.sim.test_recorder_crash import rows
from dexskill.sim.recorder import Recorder

path, chunk_steps, steps_per_s = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
with Recorder(path, chunk_steps=chunk_steps) as recorder:
    recorder.begin_episode("ep")
    start = mark = time.monotonic()
    i = 0
    while True:
        for values in zip(*rows(np.arange(i, i + 10))):
            recorder.append_values(values)
        i += 10
        if time.monotonic() >= mark:  # every 20 ms: the steps appended by now
            print(i, time.monotonic(), flush=True)
            mark += 0.02
        if steps_per_s:
            time.sleep(max(0.0, start + i / steps_per_s - time.monotonic()))
"""

KILLS = [
    # (chunk_steps, steps per second of wall time or 0 for as fast as it goes, kill after [s])
    (1000, 3000.0, 0.4),
    (1000, 3000.0, 1.3),
    (100_000, 3000.0, 2.2),
    (16, 0.0, 0.7),
]


def _read_markers(proc: subprocess.Popen[str], markers: list[tuple[int, float]]) -> None:
    """Collect the writer's "<steps> <time>" lines; the SIGKILL can cut the last one, which is no marker."""
    assert proc.stdout is not None
    for line in proc.stdout:
        fields = line.split()
        if line.endswith("\n") and len(fields) == 2 and fields[0].isdigit():
            try:
                markers.append((int(fields[0]), float(fields[1])))
            except ValueError:
                continue


def _run_and_kill(
    tmp_path: Path, repo: Path, wave: list[tuple[int, float, float]], first: int
) -> list[tuple[Path, list[tuple[int, float]], float]]:
    """Start one writer per entry, SIGKILL each its time after its first step: (path, markers, kill time)."""
    children = []
    for n, (chunk_steps, rate, after_s) in enumerate(wave, start=first):
        path = tmp_path / f"run{n}.h5"
        proc = subprocess.Popen(
            [sys.executable, "-c", WRITER, str(path), str(chunk_steps), str(rate)],
            stdout=subprocess.PIPE,
            text=True,
            cwd=repo,
        )
        markers: list[tuple[int, float]] = []
        reader = threading.Thread(target=_read_markers, args=(proc, markers), daemon=True)
        reader.start()
        children.append((path, proc, markers, reader, after_s))
    killed_at: dict[Path, float] = {}
    try:
        deadline = time.monotonic() + 60.0
        while len(killed_at) < len(children):
            assert time.monotonic() < deadline, "the writers never started"
            for path, proc, markers, _, after_s in children:
                assert proc.poll() is None or path in killed_at, f"{path.name} ended by itself"
                if path not in killed_at and markers and time.monotonic() >= markers[0][1] + after_s:
                    killed_at[path] = time.monotonic()
                    proc.send_signal(signal.SIGKILL)
            time.sleep(0.005)
    finally:
        for _, proc, _, reader, _ in children:
            proc.kill()
            proc.wait(timeout=30)
            reader.join(timeout=30)
            assert proc.stdout is not None
            proc.stdout.close()
    return [(path, markers, killed_at[path]) for path, _, markers, _, _ in children]


@pytest.mark.slow
def test_writers_killed_with_sigkill_keep_every_step_up_to_one_second_before(tmp_path: Path) -> None:
    repo = Path(__file__).resolve().parents[2]
    # One writer at a time: the suite runs a test on each of a 2-core runner's cores, and two
    # writers beside the other worker's test starved one writer's flush for 1.7 s under load.
    killed = [k for n, kill in enumerate(KILLS) for k in _run_and_kill(tmp_path, repo, [kill], n)]
    losses = {}
    for path, markers, kill in killed:
        info = inspect_recording(path)
        assert not info.closed and len(info.episodes) == 1, path.name
        held = info.episodes[0].n_steps
        assert max((s for s, at in markers if at <= kill - 1.0), default=0) <= held, path.name
        losses[path.name] = kill - max((at for s, at in markers if s <= held), default=markers[0][1])
        episode = load_episode(path)
        assert episode.n_steps == held and not episode.complete
        for spec, expected in zip(STEP_FIELDS, rows(np.arange(held)), strict=True):
            assert np.array_equal(getattr(episode, spec.name), expected), (path.name, spec.name)
        with pytest.raises(ConfigError, match=rf"{re.escape(str(path))}.*--overwrite"):
            Recorder(path)
    assert max(losses.values()) <= 1.0, losses
    print("lost span before the kill [s]:", {k: round(v, 3) for k, v in losses.items()})


def test_a_file_whose_metadata_read_does_not_end_is_refused_and_never_opened_here(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """libhdf5 can loop forever on a corrupt file; the forked probe bounds that wait.

    The fuzz tests found such files, but their bytes depend on HDF5's timestamps, so here
    the probe's read spins, as libhdf5's loop does, past the probe's CPU limit.
    """
    path = tmp_path / "run.h5"
    with Recorder(path) as recorder:
        recorder.begin_episode("ep")
        recorder.append(random_step(np.random.default_rng(0), 0.0))
        recorder.end_episode()
    assert load_episode(path).n_steps == 1  # the probe passes a sound file
    opened: list[Path] = []
    real_file = h5py.File

    def recording_file(p: Path, *args: object, **kwargs: object) -> h5py.File:
        opened.append(p)
        return real_file(p, *args, **kwargs)

    def spin(_file: h5py.File) -> None:
        end = time.process_time() + 30.0
        while time.process_time() < end:
            pass

    monkeypatch.setattr(recording_file_module, "_touch", spin)
    monkeypatch.setattr(h5py, "File", recording_file)
    monkeypatch.setattr(probe_metadata, "__kwdefaults__", {"timeout_s": 0.2})
    start = time.monotonic()
    with pytest.raises(
        StoreError, match=r"did not finish reading its metadata in 0\.2 s; the file is corrupt"
    ):
        load_episode(path)
    assert time.monotonic() - start < 10.0
    assert opened == []  # this process never handed the file to HDF5


def test_a_probe_that_waits_for_a_core_is_not_taken_for_a_corrupt_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The limit is the child's CPU time: on a loaded machine a sound file's probe waits, not loops."""
    path = tmp_path / "run.h5"
    with Recorder(path) as recorder:
        recorder.begin_episode("ep")
        recorder.append(random_step(np.random.default_rng(0), 0.0))
        recorder.end_episode()
    real_touch = recording_file_module._touch

    def waiting(file: h5py.File) -> None:
        time.sleep(0.6)  # off the CPU, as a process waiting for a core is
        real_touch(file)

    monkeypatch.setattr(recording_file_module, "_touch", waiting)
    monkeypatch.setattr(probe_metadata, "__kwdefaults__", {"timeout_s": 0.2})
    assert load_episode(path).n_steps == 1


def test_a_superblock_h5py_cannot_decode_is_a_store_error(tmp_path: Path) -> None:
    """h5py raises RuntimeError (not OSError) for a bad superblock version; the fuzz run found it."""
    path = tmp_path / "run.h5"
    with Recorder(path) as recorder:
        recorder.begin_episode("ep")
        recorder.end_episode()
    data = bytearray(path.read_bytes())
    data[8:15] = b"\xff" * 7  # the superblock's version bytes
    path.write_bytes(bytes(data))
    with pytest.raises(StoreError, match="not a readable HDF5 recording"):
        load_episode(path)
