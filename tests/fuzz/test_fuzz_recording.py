"""Fuzz the HDF5 recording reader with corrupt files (in a worker process: HDF5 is C and may crash)."""

from __future__ import annotations

import functools
import tempfile
from pathlib import Path

import numpy as np
import pytest

from dexskill.sim import Recorder, StepRecord, list_episodes, load_episode
from tests.fuzz.harness import IsolatedCall, fuzz
from tests.fuzz.mutations import damaged_binary

pytestmark = pytest.mark.fuzz


def _step(t_s: float) -> StepRecord:
    z16 = np.full(16, t_s)
    return StepRecord(
        t_s=t_s,
        q_cmd=z16,
        q=z16,
        qd=z16,
        tau=z16,
        tactile_counts=np.full((4, 8, 4), 7, dtype=np.uint16),
        contact_point_palm=np.full((4, 3), np.nan),
        contact_force_n=np.zeros(4),
        truth_point_world=np.full((4, 3), np.nan),
        truth_normal_world=np.full((4, 3), np.nan),
        truth_force_n=np.zeros(4),
        object_pos=np.zeros(3),
        object_quat=np.array([1.0, 0.0, 0.0, 0.0]),
        object_vel=np.zeros(6),
    )


@functools.cache
def recording() -> bytes:
    """The bytes of a valid recording: one complete episode of 5 steps and one cut short of 3."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "run.h5"
        with Recorder(path, chunk_steps=2) as rec:
            rec.begin_episode("rotate-0", attrs={"seed": 0, "object": "bottle"})
            for k in range(5):
                rec.append(_step(0.003 * k))
            rec.end_episode(attrs={"ended_by": "goal"})
            rec.begin_episode("rotate-1")
            for k in range(3):
                rec.append(_step(0.003 * k))
        return path.read_bytes()


def read_recording(case: tuple[str, bytes]) -> None:
    """What a user's tools do with a recording: list it, load every episode, reopen it to append."""
    folder, data = case
    path = Path(folder) / "run.h5"
    path.write_bytes(data)
    for name in list_episodes(path):
        load_episode(path, name)
    load_episode(path)
    with Recorder(path, mode="a") as rec:
        rec.begin_episode("rerun")
        rec.append(_step(0.0))


def test_recording_reader_ends_in_episodes_or_one_error_line(tmp_path: Path) -> None:
    call = IsolatedCall(f"{__name__}:read_recording")
    # Half the edits land in the first 4 KiB: the superblock, the root group and its attributes.
    cases = damaged_binary(recording(), 4096).map(lambda data: (str(tmp_path), data))
    fuzz("hdf5 recording", cases, call, describe=lambda case: f"{len(case[1])} bytes, {case[1][:64]!r}...")
