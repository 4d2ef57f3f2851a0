"""What a replay draws: rows streamed from the file, and every body posed from the recorded joints."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dexskill.core.errors import StoreError
from dexskill.hands.allegro import FINGERS, forward_kinematics
from dexskill.sim import load_episode
from dexskill.sim.step_schema import FIELD_NAMES
from dexskill.viewer import Kinematics, RecordingStream
from dexskill.viewer.recording_stream import PLOT_POINTS
from dexskill.viewer.replay import recorded_world
from tests.viewer.conftest import N_STEPS


def test_a_streamed_step_is_the_step_the_reader_loads(recording: Path) -> None:
    episode = load_episode(recording)
    with RecordingStream(recording) as stream:
        assert stream.n_steps == episode.n_steps == N_STEPS
        for i in (0, 17, N_STEPS - 1):
            step = stream.step(i)
            for name in FIELD_NAMES:
                np.testing.assert_array_equal(getattr(step, name), getattr(episode, name)[i], err_msg=name)


def test_a_time_finds_the_nearest_step(recording: Path) -> None:
    with RecordingStream(recording) as stream:
        t = stream.t_s
        assert stream.index_at(t[10]) == 10
        assert stream.index_at(t[10] - 1e-9) == stream.index_at(t[10] + 1e-9) == 10
        assert stream.index_at(0.4 * t[10] + 0.6 * t[11]) == 11
        assert stream.index_at(t[0] - 1.0) == 0
        assert stream.index_at(t[-1] + 1.0) == N_STEPS - 1


def test_a_plot_series_is_every_step_when_short(recording: Path) -> None:
    with RecordingStream(recording) as stream:
        _t, q = stream.series("q")
        assert N_STEPS < PLOT_POINTS and q.shape == (N_STEPS, 16)
        np.testing.assert_array_equal(q, load_episode(recording).q)


def test_a_missing_episode_names_those_the_file_holds(recording: Path) -> None:
    with pytest.raises(StoreError, match=r"no episode 'other'.*close"):
        RecordingStream(recording, "other")


def test_the_posed_links_are_the_hand_s_forward_kinematics(recording: Path) -> None:
    """Two paths: MuJoCo's kinematics of the rebuilt world against the analytic kinematics of hands."""
    with RecordingStream(recording) as stream:
        world = recorded_world(stream)
        kinematics = Kinematics(world.model, has_object=True)
        step = stream.step(N_STEPS - 1)
        snap = kinematics.snapshot(step)
    fk = forward_kinematics(step.q)
    for finger in FINGERS:
        for j in range(4):
            body = world.model.body(f"{finger.label}_link{j}").id
            np.testing.assert_allclose(snap.xpos_world[body], fk.p_palm_link[finger.value, j], atol=1e-12)
    body = world.model.body("object").id
    np.testing.assert_allclose(snap.xpos_world[body], step.object_pos, atol=1e-12)
