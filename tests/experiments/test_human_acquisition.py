"""Flow 1 on the operator's own hand: glove θ straight into the human hand, its own Jᵀf back to the glove."""

import json
import sys
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import h5py
import numpy as np
import pytest

from dexskill.cli.app import main
from dexskill.core.errors import ConfigError
from dexskill.devices.glove_emulator import EmulatedUser, GloveEmulator, calibrate
from dexskill.experiments.acquisition import acquisition_world, get_task, record_acquisition
from dexskill.experiments.human_mapping import HumanMapping
from dexskill.hands import ALLEGRO, human_hand
from dexskill.hands.human import GLOVE_FINGERS, UserProfile
from dexskill.sim import load_episode, load_object


def test_theta_goes_into_its_slots_and_the_display_is_the_transpose() -> None:
    mapping = HumanMapping(human_hand(UserProfile("u", hand_length_m=0.18)))
    rng = np.random.default_rng(5)
    theta = np.deg2rad(rng.uniform(5.0, 60.0, (3, 3)))
    q = mapping.to_joints(theta, 0.1)
    np.testing.assert_array_equal(q[[1, 2, 3]], theta[0])
    np.testing.assert_array_equal(q[[5, 6, 7]], theta[1])
    np.testing.assert_array_equal(q[[9, 10, 11]], theta[1])  # the ring follows "others" too
    np.testing.assert_array_equal(q[[13, 14, 15]], theta[2])
    assert q[0] == 0.1 and q[4] == q[8] == q[12] == 0.0
    assert mapping.to_joints(theta, 2.0)[0] == pytest.approx(
        np.deg2rad(20.0)
    )  # clipped to the spread's range
    # Virtual work: τ_q · dq = τ_θ · dθ (the spread, driven by the abduction sensor, held).
    for _ in range(10):
        d_theta = rng.normal(0, 1e-3, (3, 3))
        dq = mapping.to_joints(theta + d_theta, 0.1) - q
        tau_q = rng.normal(0, 0.1, 16)
        assert np.dot(tau_q, dq) == pytest.approx(
            np.sum(mapping.to_human_torques(tau_q) * d_theta), abs=1e-12
        )
    with pytest.raises(ConfigError, match="drives a human hand, got the allegro hand"):
        HumanMapping(ALLEGRO)


def test_an_emulated_user_grasps_and_lifts_the_bottle_with_their_own_hand(tmp_path: Path) -> None:
    profile = UserProfile("carol", hand_length_m=0.16)
    rng = np.random.default_rng(4)
    user = replace(EmulatedUser.random(rng, hand_length_m=profile.hand_length_m), profile=profile)
    cal = calibrate(user, rng, n_patterns=15)
    task = get_task("grasp-and-lift")
    hand = human_hand(profile)
    world = acquisition_world(load_object(task.object_name), np.random.default_rng(0), hand=hand)
    glove = GloveEmulator(user, task.motion_for(hand), np.random.default_rng(1))
    path = tmp_path / "run.h5"
    result = record_acquisition(glove, cal, world, task=task, path=path, episode="e")
    assert result and not result.object_dropped
    assert result.object_moved_m < 0.01  # the grasp and the palm carry it once the weld lets go
    assert (
        np.linalg.norm(world.finger_contact_forces(), axis=1)[[0, 3]].min() > 0.1
    )  # index and thumb hold it
    attrs = load_episode(path, "e").attrs
    assert attrs["hand"] == "human"
    described = json.loads(attrs["hand_json"])
    assert described["user"] == "carol" and described["hand_length_m"] == 0.16
    for finger in GLOVE_FINGERS:
        assert described["phalanges_m"][finger.value] == profile.chain(finger).lengths_m.tolist()
    with h5py.File(path) as f:
        g = f["e/glove"]
        mapping = HumanMapping(hand)
        # The display is the hand's own Jᵀf per chain: no Allegro in between.
        for k in range(0, g["t_s"].shape[0], 37):
            np.testing.assert_allclose(
                g["feedback_glove_nm"][k], mapping.to_human_torques(g["feedback_allegro_nm"][k]).ravel()
            )
            np.testing.assert_allclose(
                g["q_cmd"][k], mapping.to_joints(g["theta_rad"][k], g["psi_rad"][k][5])
            )


@dataclass
class Result:
    returncode: int
    stdout: str
    stderr: str


@pytest.fixture
def run(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> Callable[..., Result]:
    """The ``dexskill`` entry point in-process."""

    def invoke(*args: str) -> Result:
        capsys.readouterr()
        monkeypatch.setattr(sys, "argv", ["dexskill", *args])
        with pytest.raises(SystemExit) as exit_info:
            main()
        captured = capsys.readouterr()
        return Result(int(exit_info.value.code or 0), captured.out, captured.err)

    return invoke


def test_acquire_names_the_hand_and_refuses_an_unknown_one(
    tmp_path: Path, run: Callable[..., Result]
) -> None:
    user = tmp_path / "dan.toml"
    user.write_text('name = "dan"\nhand_length_m = 0.21\n')
    record = tmp_path / "run.h5"
    common = ("acquire", "--user", str(user), "--source", "emulator", "--record", str(record))
    proc = run(*common, "--task", "free-motion", "--hand", "allegro", "--json")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert load_episode(record, doc["episode"]).attrs["hand"] == "allegro"
    proc = run(*common, "--task", "free-motion", "--hand", "shadow")
    assert proc.returncode == 2 and "--hand 'shadow': use one of allegro, human" in proc.stderr
    assert "Traceback" not in proc.stderr
