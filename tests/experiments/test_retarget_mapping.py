"""The retargeted glove → Allegro mapping: its force display does the virtual work of the joints it moves."""

from pathlib import Path

import h5py
import numpy as np

from dexskill.devices.glove_emulator import EmulatedUser, GloveEmulator, calibrate
from dexskill.experiments.acquisition import acquisition_world, get_task, record_acquisition
from dexskill.experiments.allegro_mapping import HUMAN_GRASP_DEG, TRIPOD_CLOSED_BOTTLE
from dexskill.experiments.retarget_mapping import RetargetMapping
from dexskill.hands.human import UserProfile
from dexskill.hands.retarget import allegro_tips, human_pose
from dexskill.sim import load_object


def test_force_display_is_the_transpose_of_the_retargeted_map() -> None:
    """τ_θ · δθ = τ_q · δq for δq the retargeter's own answer to δθ (re-solved, not linearised)."""
    mapping = RetargetMapping(UserProfile("u", hand_length_m=0.18))
    theta = np.deg2rad([[25.0, 30.0, 20.0], [25.0, 30.0, 20.0], [20.0, 20.0, 14.0]])
    q = mapping.to_allegro(theta, 0.05)
    tau_q = np.random.default_rng(0).normal(0.0, 0.1, 16)
    tau_theta = mapping.to_human_torques(tau_q)
    eps = 1e-4
    rt = mapping.retargeter
    for k in range(9):
        d = np.zeros((3, 3))
        d.flat[k] = eps
        plus = rt.step(human_pose(theta + d, 0.05), q).q_rad
        minus = rt.step(human_pose(theta - d, 0.05), q).q_rad
        work_q = tau_q @ (plus - minus) / (2 * eps)
        # The re-solves converge to 1e-6 rad, so the central difference carries ~1e-5 N m.
        assert abs(tau_theta.flat[k] - work_q) <= 5e-5
    assert np.abs(tau_theta).max() > 1e-3  # the display is not trivially zero


def test_following_the_last_frame_the_force_display_is_still_the_transpose() -> None:
    """With the posture term on the last frame's joints, δq is re-solved from that same pull."""
    mapping = RetargetMapping.tripod(UserProfile("u", hand_length_m=0.18))
    theta = np.deg2rad(HUMAN_GRASP_DEG)
    q_before = mapping.to_allegro(theta * 0.98, 0.0)
    q = mapping.to_allegro(theta, 0.0)
    tau_q = np.random.default_rng(1).normal(0.0, 0.1, 16)
    tau_theta = mapping.to_human_torques(tau_q)
    rt, eps = mapping.retargeter, 1e-4
    for k in range(9):
        d = np.zeros((3, 3))
        d.flat[k] = eps
        plus = rt.match(rt.targets(human_pose(theta + d, 0.0)[None]), q_before, q).q_rad[0]
        minus = rt.match(rt.targets(human_pose(theta - d, 0.0)[None]), q_before, q).q_rad[0]
        assert abs(tau_theta.flat[k] - tau_q @ (plus - minus) / (2 * eps)) <= 5e-5
    assert np.abs(tau_theta).max() > 1e-3


def test_the_tripod_pin_takes_the_grasp_posture_onto_the_closed_tripod() -> None:
    user = UserProfile("u", hand_length_m=0.18)
    mapping = RetargetMapping.tripod(user)
    for _ in range(40):  # held: the pull to the last frame lets the tips settle onto their targets
        q = mapping.to_allegro(np.deg2rad(HUMAN_GRASP_DEG), 0.0)
    miss = np.linalg.norm(
        allegro_tips(q[None])[0][0] - allegro_tips(TRIPOD_CLOSED_BOTTLE[None])[0][0], axis=1
    )
    assert miss.max() < 1e-3
    # Unpinned, the same posture lands far off the tripod: the human thumb's base sits far behind.
    q_palm = RetargetMapping(user).to_allegro(np.deg2rad(HUMAN_GRASP_DEG), 0.0)
    far = np.linalg.norm(
        allegro_tips(q_palm[None])[0][0] - allegro_tips(TRIPOD_CLOSED_BOTTLE[None])[0][0], axis=1
    )
    assert far.max() > 0.05


def test_the_retargeted_glove_grasps_and_lifts_the_bottle(tmp_path: Path) -> None:
    """Flow 1 through the retargeter: the tripod closes on the bottle and holds it once its support goes."""
    rng = np.random.default_rng(11)
    user = EmulatedUser.random(rng, hand_length_m=0.18, name="tester")
    cal = calibrate(user, rng, n_patterns=20)
    task = get_task("grasp-and-lift")
    world = acquisition_world(load_object(task.object_name), np.random.default_rng(0))
    glove = GloveEmulator(user, task.motion, np.random.default_rng(1))
    path = tmp_path / "run.h5"
    mapping = RetargetMapping.tripod(user.profile)
    result = record_acquisition(glove, cal, world, task=task, path=path, episode="e", mapping=mapping)
    assert result and not result.object_dropped
    assert result.object_moved_m < 0.015
    with h5py.File(path) as f:
        t, forces = f["e/glove/t_s"][()], f["e/glove/finger_force_n"][()]
    held = t - t[0] > 2.0  # the support went at 1.8 s
    pressing = np.linalg.norm(forces[held][:, [0, 1, 3]], axis=2)  # index, middle, thumb
    assert (pressing > 0.5).mean(axis=0).min() > 0.95
    assert pressing.mean(axis=0).min() > 1.0
