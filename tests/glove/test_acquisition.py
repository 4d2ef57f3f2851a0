"""Flow 1: glove → calibration → Allegro in the world → forces back → everything recorded."""

import os
from pathlib import Path

import h5py
import numpy as np
import pytest
import serial

from dexskill.control import TRIPOD_PRESHAPE
from dexskill.core.errors import CalibrationError, DeviceError
from dexskill.devices.glove import GloveSample, GloveSource, SerialGloveSource, format_sample_line
from dexskill.devices.glove_calibration import GloveCalibration
from dexskill.devices.glove_emulator import EmulatedUser, GloveEmulator, calibrate
from dexskill.experiments.acquisition import (
    ACQUISITION_CONTROL_PERIOD_S,
    EndedBy,
    acquisition_world,
    get_task,
    record_acquisition,
)
from dexskill.experiments.allegro_mapping import (
    HUMAN_GRASP_DEG,
    HUMAN_OPEN_DEG,
    TRIPOD_CLOSED_BOTTLE,
    TRIPOD_OPEN,
    AllegroMapping,
)
from dexskill.hands.allegro import LOWER_LIMITS, UPPER_LIMITS
from dexskill.hands.human import GloveFinger
from dexskill.sim import World, load_episode, load_object


@pytest.fixture(scope="module")
def session() -> tuple[EmulatedUser, GloveCalibration]:
    rng = np.random.default_rng(11)
    user = EmulatedUser.random(rng, hand_length_m=0.18, name="tester")
    return user, calibrate(user, rng, n_patterns=20)


def _world(task_object: str | None) -> World:
    return acquisition_world(load_object(task_object) if task_object else None, np.random.default_rng(0))


def test_mapping_is_pinned_by_the_two_postures_and_its_transpose_is_the_feedback() -> None:
    mapping = AllegroMapping.tripod()
    assert np.array_equal(TRIPOD_OPEN, TRIPOD_PRESHAPE)
    assert np.allclose(mapping.to_allegro(np.deg2rad(HUMAN_OPEN_DEG)), TRIPOD_OPEN)
    assert np.allclose(mapping.to_allegro(np.deg2rad(HUMAN_GRASP_DEG)), TRIPOD_CLOSED_BOTTLE)
    # Virtual work: τ_q · dq = τ_θ · dθ for a small motion away from the joint limits.
    rng = np.random.default_rng(0)
    theta = np.deg2rad(0.5 * (HUMAN_OPEN_DEG + HUMAN_GRASP_DEG))
    for _ in range(10):
        d_theta = rng.normal(0, 1e-3, (3, 3))
        dq = mapping.to_allegro(theta + d_theta) - mapping.to_allegro(theta)
        tau_q = rng.normal(0, 0.1, 16)
        tau_q[0] = 0.0  # joint 0 is driven by the abduction sensor, not by θ
        assert np.dot(tau_q, dq) == pytest.approx(
            np.sum(mapping.to_human_torques(tau_q) * d_theta), abs=1e-12
        )
    # Beyond the grasp posture the command is clipped, never outside the limits.
    q = mapping.to_allegro(np.deg2rad(np.full((3, 3), 120.0)))
    assert np.all(q >= LOWER_LIMITS) and np.all(q <= UPPER_LIMITS)


def test_grasp_and_lift_is_recorded_consistently(tmp_path: Path, session) -> None:  # type: ignore[no-untyped-def]
    user, cal = session
    task = get_task("grasp-and-lift")
    world = _world(task.object_name)
    glove = GloveEmulator(user, task.motion, np.random.default_rng(1))
    path = tmp_path / "run.h5"
    result = record_acquisition(glove, cal, world, task=task, path=path, episode="e")
    assert result and result.ended_by is EndedBy.SOURCE_END
    assert not result.object_dropped
    assert result.n_samples == 331  # 3.3 s at 100 Hz
    episode = load_episode(path, "e")
    assert episode.attrs["ended_by"] == "source-end" and episode.attrs["complete"]
    with h5py.File(path) as f:
        g = f["e/glove"]
        psi, theta, step = g["psi_rad"][()], g["theta_rad"][()], g["world_step"][()]
        t, world_t, q_cmd = g["t_s"][()], g["world_t_s"][()], g["q_cmd"][()]
        forces, tau, tau_glove = (
            g["finger_force_n"][()],
            g["feedback_allegro_nm"][()],
            g["feedback_glove_nm"][()],
        )
        assert GloveCalibration.from_json(g.attrs["calibration_json"]).user == "tester"
    assert psi.shape == (331, 10) and theta.shape == (331, 3, 3) and forces.shape == (331, 4, 3)
    dt = ACQUISITION_CONTROL_PERIOD_S
    # Consistent in time: each sample is commanded at its own time, and the world's next steps carry it.
    assert np.allclose(world_t, t - t[0], atol=dt + 1e-9)
    assert np.all(np.diff(step) == 1)  # one 10-ms world step per 10-ms sample
    assert np.allclose(episode.t_s[step], world_t + dt)
    assert np.allclose(episode.q_cmd[step], q_cmd)
    # The calibrated angles are those of the stored calibration for the stored readings.
    assert np.allclose(theta[100, 0], cal.finger(GloveFinger.INDEX).apply(psi[100, 3:5]))
    # Holding after the release at 1.8 s: the three grasping fingers press, and the glove feels it.
    # A pad may chatter off for a sample (the index at 2.11 s, once, where NumPy's AVX-512 kernels
    # end the calibration's fit elsewhere), but two always press and each one nearly always.
    held = t - t[0] > 2.0
    pressing = np.linalg.norm(forces[held][:, [0, 1, 3]], axis=2) > 0.5
    assert np.all(pressing.sum(axis=1) >= 2)
    assert np.all(pressing.mean(axis=0) >= 0.95)
    assert np.all(np.abs(tau[held]).max(axis=1) > 1e-3)
    assert np.all(np.abs(tau_glove[held]).max(axis=1) > 1e-4)
    assert np.allclose(glove.feedback[-1].torque_nm, tau_glove[-1])
    # The object stayed in the hand: it moved less than a centimetre after its support went.
    assert np.linalg.norm(episode.object_pos[-1] - episode.object_pos[0]) < 0.01


def test_a_stalled_emulator_stops_the_world_and_keeps_the_recording(tmp_path: Path, session) -> None:  # type: ignore[no-untyped-def]
    user, cal = session
    task = get_task("grasp-and-lift")
    world = _world(task.object_name)
    glove = GloveEmulator(user, task.motion, np.random.default_rng(1), stall_after_s=1.0)
    path = tmp_path / "stall.h5"
    result = record_acquisition(glove, cal, world, task=task, path=path, episode="e")
    assert not result and result.ended_by is EndedBy.STALLED
    assert "went quiet" in result.error
    assert world.time_s == pytest.approx(1.0, abs=0.011)  # no steps after the stall
    episode = load_episode(path, "e")
    assert episode.n_steps == result.n_world_steps == 100
    assert episode.attrs["ended_by"] == "glove-stalled"
    with h5py.File(path) as f:
        assert f["e/glove/t_s"].shape == (100,)


def test_a_serial_glove_that_stops_sending_stops_the_world(tmp_path: Path, session) -> None:  # type: ignore[no-untyped-def]
    user, cal = session
    task = get_task("free-motion")
    master, slave = os.openpty()
    try:
        rng = np.random.default_rng(2)
        lines = [
            format_sample_line(k, user.sample(0.01 * k, task.motion.at(0.01 * k), rng)) for k in range(30)
        ]
        port = serial.Serial(os.ttyname(slave), timeout=0.01)  # opening flushes: write after it
        os.write(master, "".join(lines).encode())
        source = SerialGloveSource(port, timeout_s=0.2)
        world = _world(None)
        result = record_acquisition(source, cal, world, task=task, path=tmp_path / "s.h5", episode="s")
        port.close()
    finally:
        os.close(master)
        os.close(slave)
    assert result.ended_by is EndedBy.STALLED and result.n_samples == 30
    assert "sent no complete line" in result.error
    assert load_episode(tmp_path / "s.h5", "s").n_steps == 30


class _Breaks(GloveSource):
    """Four good samples, then a device error that is not a stall (a driver bug, say)."""

    def __init__(self, user: EmulatedUser) -> None:
        self.user, self.k = user, 0

    def read(self) -> GloveSample | None:
        if self.k == 4:
            raise DeviceError("driver crashed")
        self.k += 1
        return self.user.sample(0.01 * self.k, np.zeros((3, 3)), None)


def test_an_error_inside_the_loop_propagates_and_keeps_what_was_recorded(tmp_path: Path, session) -> None:  # type: ignore[no-untyped-def]
    user, cal = session
    path = tmp_path / "crash.h5"
    with pytest.raises(DeviceError, match="driver crashed"):
        record_acquisition(
            _Breaks(user), cal, _world(None), task=get_task("free-motion"), path=path, episode="c"
        )
    episode = load_episode(path, "c")
    assert not episode.attrs["complete"] and episode.n_steps == 4
    with h5py.File(path) as f:
        assert f["c/glove/t_s"].shape == (4,) and f["c/glove/theta_rad"].shape == (4, 3, 3)


def test_a_calibration_without_every_finger_is_refused_before_recording(tmp_path: Path, session) -> None:  # type: ignore[no-untyped-def]
    user, cal = session
    partial = GloveCalibration(cal.user, {GloveFinger.INDEX: cal.finger(GloveFinger.INDEX)})
    path = tmp_path / "none.h5"
    glove = GloveEmulator(user, get_task("free-motion").motion, np.random.default_rng(0))
    with pytest.raises(CalibrationError, match="has no others calibration; it holds: index"):
        record_acquisition(glove, partial, _world(None), task=get_task("free-motion"), path=path, episode="x")
    assert not path.exists()
