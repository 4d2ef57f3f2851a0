"""What a replay draws: rows streamed from the file, and every body posed from the recorded joints."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import h5py
import numpy as np
import pytest

from dexskill.core.errors import ConfigError, StoreError
from dexskill.hands.allegro import FINGERS, Finger, forward_kinematics
from dexskill.sim import Recorder, load_episode
from dexskill.sim.recording_series import read_series
from dexskill.sim.step_schema import FIELD_NAMES
from dexskill.viewer import Kinematics, RecordingStream
from dexskill.viewer.recording_stream import PLOT_POINTS
from dexskill.viewer.replay import recorded_world
from dexskill.viewer.rotation_series import rotation_series
from tests.viewer.conftest import N_STEPS, SERIES_EVERY, recorded_turn_rad, recorded_virtual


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


def test_the_recorded_virtual_contacts_are_read_back_for_the_steps_they_cover(recording: Path) -> None:
    """The optional series: the row at or before each step, none before the first or long after."""
    with RecordingStream(recording) as stream:
        assert stream.has_virtual_contacts
        assert stream.virtual_contacts(SERIES_EVERY - 1) is None  # before the first row
        for i in (SERIES_EVERY, 25, N_STEPS - 1):
            row = (i // SERIES_EVERY) * SERIES_EVERY
            virtual = stream.virtual_contacts(i)
            assert virtual is not None, i
            expected = recorded_virtual(row, stream.step(row).q_cmd)
            np.testing.assert_array_equal(virtual.points_palm, expected.points_palm)
            np.testing.assert_array_equal(virtual.planes_palm, expected.planes_palm)


def test_a_recording_without_the_series_still_opens_and_replays_the_commanded_points(
    old_recording: Path,
) -> None:
    with RecordingStream(old_recording) as stream:
        assert not stream.has_virtual_contacts and stream.n_steps == 5
        assert stream.virtual_contacts(4) is None
        world = recorded_world(stream)
        snap = Kinematics(world.model, has_object=True).snapshot(stream.step(4), virtual=None)
        # Two paths: the pads' centres of the commanded joints against MuJoCo's pad sites when the
        # commanded joints are the measured ones.
        commanded = snap.virtual_contacts
        pose = Kinematics(world.model, has_object=True).snapshot(
            dataclasses.replace(stream.step(4), q=stream.step(4).q_cmd)
        )
    for k, finger in enumerate((Finger.INDEX, Finger.MIDDLE, Finger.THUMB)):
        np.testing.assert_allclose(commanded.points_palm[k], pose.pad_pos_world[finger.value], atol=1e-9)


def test_a_series_sample_of_another_shape_is_refused_naming_the_series(tmp_path: Path) -> None:
    with Recorder(tmp_path / "r.h5", mode="w") as recorder:
        recorder.begin_episode("e")
        recorder.append_series("p", 0.0, np.arange(3.0), unit="m", frame="palm", description="-")
        with pytest.raises(ConfigError, match=r"series 'p'.*\(4,\)"):
            recorder.append_series("p", 0.1, np.zeros(4), unit="m", frame="palm", description="-")
        recorder.append_series("p", 0.2, np.ones(3), unit="m", frame="palm", description="-")
    with h5py.File(tmp_path / "r.h5", "r") as f:
        found = read_series(f["e"], "p")
        assert read_series(f["e"], "q") is None
        assert f["e/series/p/value"].attrs["unit"] == "m"
    assert found is not None
    np.testing.assert_array_equal(found[0], [0.0, 0.2])  # the refused sample left no row
    np.testing.assert_array_equal(found[1], [np.arange(3.0), np.ones(3)])


def test_the_recorded_turn_is_read_back_in_degrees_and_strided_to_the_plot(recording: Path) -> None:
    """Truth and touch estimate as written in radians, NaN kept; fewer rows when a plot holds fewer."""
    steps = range(SERIES_EVERY, N_STEPS, SERIES_EVERY)
    expected = np.degrees([recorded_turn_rad(i) for i in steps])
    with RecordingStream(recording) as stream:
        assert stream.rotation is not None
        _, values = stream.rotation
        np.testing.assert_allclose(values, expected, atol=1e-12)  # NaN where NaN was written
        with h5py.File(recording, "r") as f:
            strided = rotation_series(f[stream.episode], 2)
    assert strided is not None
    np.testing.assert_allclose(strided[1], expected[::2], atol=1e-12)
    np.testing.assert_array_equal(strided[0], stream.rotation[0][::2])


def test_a_recording_without_the_turn_has_none(old_recording: Path) -> None:
    with RecordingStream(old_recording) as stream:
        assert stream.rotation is None
