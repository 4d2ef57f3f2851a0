"""The MCAP export read back by the mcap reader: each channel's count, first and last values against HDF5."""

from __future__ import annotations

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from dexskill.experiments.grasp_setups import OPEN_TRIPOD
from dexskill.hands.allegro import FINGERS, LOWER_LIMITS, UPPER_LIMITS
from dexskill.sim import Recorder, load_object
from dexskill.sim.mcap_export import JOINT_NAMES, contact_force_palm, export_mcap
from dexskill.sim.recording_reader import load_episode
from tests.cli.runner import run


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    path = tmp_path_factory.mktemp("mcap") / "run.h5"
    world = OPEN_TRIPOD.world(load_object("bottle"))
    with Recorder(path, mode="w") as recorder:
        recorder.begin_episode("closing", attrs=world.episode_attrs())
        world.attach_recorder(recorder)
        closing = OPEN_TRIPOD.q_preshape + np.array([0, 0.3, 0.3, 0.2] * 3 + [0, 0.2, 0.2, 0.2])
        world.command_joints(np.clip(closing, LOWER_LIMITS, UPPER_LIMITS))
        world.step(60)
        recorder.end_episode()
    return path


def _read(path):
    by_topic: dict[str, list] = {}
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, message, decoded in reader.iter_decoded_messages():
            by_topic.setdefault(channel.topic, []).append((message.log_time, decoded))
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    return by_topic, metadata


def test_every_channel_round_trips_against_the_hdf5(recording, tmp_path):
    out = tmp_path / "run.mcap"
    result = export_mcap(recording, out)
    ep = load_episode(recording)
    topics, metadata = _read(out)
    expected = {"/joint_states", "/joint_commands", "/tf"} | {
        f"/{kind}/{f.label}" for f in FINGERS for kind in ("tactile", "contact_wrench")
    }
    assert set(topics) == expected
    assert result.messages == {t: ep.n_steps for t in expected}
    for topic, messages in topics.items():
        assert len(messages) == ep.n_steps, topic
        assert [t for t, _ in messages] == [round(t * 1e9) for t in ep.t_s]
    for i in (0, -1):  # first and last
        js = topics["/joint_states"][i][1]
        assert list(js.name) == list(JOINT_NAMES)
        assert np.array_equal(js.position, ep.q[i]) and np.array_equal(js.velocity, ep.qd[i])
        assert np.array_equal(js.effort, ep.tau[i])
        assert np.array_equal(topics["/joint_commands"][i][1].position, ep.q_cmd[i])
        for f in FINGERS:
            frame = topics[f"/tactile/{f.label}"][i][1]
            assert (frame.rows, frame.cols) == (8, 4)
            assert np.array_equal(np.reshape(frame.data, (8, 4)), ep.tactile_counts[i, f.value])
            w = topics[f"/contact_wrench/{f.label}"][i][1].wrench
            force = contact_force_palm(ep.truth_normal_world[i, f.value], ep.truth_force_n[i, f.value])
            assert [w.force.x, w.force.y, w.force.z] == pytest.approx(force.tolist(), abs=1e-12)
        (tf,) = topics["/tf"][i][1].transforms
        assert (tf.header.frame_id, tf.child_frame_id) == ("palm", "object")
        r = tf.transform.rotation
        assert [r.w, r.x, r.y, r.z] == ep.object_quat[i].tolist()
        t = tf.transform.translation
        assert [t.x, t.y, t.z] == ep.object_pos[i].tolist()
    # The bottle was touched by the end: the export carries forces, not only zeros.
    assert ep.tactile_counts[-1].max() > 0
    assert metadata["dexskill"]["episode"] == "closing"
    assert metadata["dexskill"]["object"] == "bottle"


def test_the_command_writes_the_file_and_refuses_to_overwrite(recording, tmp_path):
    out = tmp_path / "cli.mcap"
    first = run("export", str(recording), "--mcap", str(out), "--json")
    assert first.returncode == 0, first.stderr
    again = run("export", str(recording), "--mcap", str(out))
    assert again.returncode == 2 and "--overwrite" in again.stderr
    missing = run("export", str(tmp_path / "none.h5"), "--mcap", str(tmp_path / "x.mcap"))
    assert missing.returncode == 2 and "none.h5" in missing.stderr
    assert len(missing.stderr.strip().splitlines()) == 1
