"""Allegro kinematics against the reference numbers and against MuJoCo's own forward kinematics."""

from importlib import resources

import mujoco
import numpy as np
import pytest

from dexskill.devices.tactile import PAD_LENGTH_M as SENSOR_LENGTH_M
from dexskill.devices.tactile import PAD_WIDTH_M as SENSOR_WIDTH_M
from dexskill.hands import (
    FINGERS,
    HOME_POSE,
    LOWER_LIMITS,
    PAD_LENGTH_M,
    PAD_WIDTH_M,
    UPPER_LIMITS,
    Finger,
    forward_kinematics,
    gravity_torques,
    hand_mjcf,
)

# The ROS URDF: tip-sphere centres at the ROS home pose [mm].
HOME_TIPS_MM = {
    Finger.INDEX: (38.9, 52.7, 103.7),
    Finger.MIDDLE: (38.9, 0.0, 106.4),
    Finger.RING: (49.0, -47.7, 95.8),
    Finger.THUMB: (106.0, 62.4, -31.4),
}
# §1.4: joint anchors at q = 0 [mm], rows j0..j3, and the tip centre.
ZERO_ANCHORS_MM = {
    Finger.INDEX: [(0, 43.5, -1.5), (0, 44.9, 14.8), (0, 49.6, 68.6), (0, 53.0, 106.8), (0, 55.3, 133.4)],
    Finger.MIDDLE: [(0, 0, 0.7), (0, 0, 17.1), (0, 0, 71.1), (0, 0, 109.5), (0, 0, 136.2)],
    Finger.THUMB: [(-18.2, 19.3, -46.0), (-13.2, 56.7, -76.4), (-13.2, 74.4, -77.9), (-13.2, 125.6, -82.4)],
}


@pytest.fixture(scope="module")
def hand_model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(hand_mjcf())


def test_home_pose_tip_centres_match_the_reference() -> None:
    kin = forward_kinematics(HOME_POSE)
    for finger, expected in HOME_TIPS_MM.items():
        np.testing.assert_allclose(kin.tip_centre(finger) * 1000, expected, atol=0.06)


def test_zero_pose_anchors_match_the_reference() -> None:
    kin = forward_kinematics(np.zeros(16))
    for finger, rows in ZERO_ANCHORS_MM.items():
        got = [kin.p_palm_link[finger.value, j] * 1000 for j in range(4)]
        if finger is not Finger.THUMB:
            got.append(kin.tip_centre(finger) * 1000)
        np.testing.assert_allclose(got, rows, atol=0.06)


def test_thumb_tip_at_its_abduction_lower_limit() -> None:
    q = np.zeros(16)
    q[12] = 0.263
    np.testing.assert_allclose(
        forward_kinematics(q).tip_centre(Finger.THUMB) * 1000, (26.0, 161.2, -85.5), atol=0.06
    )


def test_mujoco_and_numpy_forward_kinematics_agree(hand_model: mujoco.MjModel) -> None:
    m = hand_model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(7)
    worst = 0.0
    bodies = {(f, j): m.body(f"{f.label}_link{j}").id for f in FINGERS for j in range(4)}
    for _ in range(1000):
        q = rng.uniform(LOWER_LIMITS, UPPER_LIMITS)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        kin = forward_kinematics(q)
        for f in FINGERS:
            for j in range(4):
                b = bodies[f, j]
                worst = max(worst, np.abs(d.xpos[b] - kin.p_palm_link[f.value, j]).max())
                worst = max(worst, np.abs(d.xmat[b].reshape(3, 3) - kin.R_palm_link[f.value, j]).max())
            pad = m.site(f"{f.label}_pad").id
            T = kin.T_palm_pad(f)
            worst = max(worst, np.abs(d.site_xpos[pad] - T[:3, 3]).max())
            worst = max(worst, np.abs(d.site_xmat[pad].reshape(3, 3) - T[:3, :3]).max())
            tip = m.site(f"{f.label}_tip").id
            worst = max(worst, np.abs(d.site_xpos[tip] - kin.tip_centre(f)).max())
    assert worst < 1e-9


def test_model_joint_ranges_are_the_reference_limits(hand_model: mujoco.MjModel) -> None:
    np.testing.assert_allclose(hand_model.jnt_range[:, 0], LOWER_LIMITS, atol=1e-12)
    np.testing.assert_allclose(hand_model.jnt_range[:, 1], UPPER_LIMITS, atol=1e-12)


def test_point_jacobian_matches_finite_differences_and_mujoco(hand_model: mujoco.MjModel) -> None:
    m = hand_model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    eps = 1e-7
    for _ in range(20):
        q = rng.uniform(LOWER_LIMITS, UPPER_LIMITS)
        kin = forward_kinematics(q)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        for f in FINGERS:
            offset = rng.normal(0, 0.01, 3)
            p = kin.point(f, offset)
            J = kin.point_jacobian(f, p)
            J_fd = np.zeros((3, 4))
            for j in range(4):
                dq = np.zeros(16)
                dq[4 * f.value + j] = eps
                J_fd[:, j] = (
                    forward_kinematics(q + dq).point(f, offset) - forward_kinematics(q - dq).point(f, offset)
                ) / (2 * eps)
            np.testing.assert_allclose(J, J_fd, atol=1e-7)
            jacp = np.zeros((3, m.nv))
            mujoco.mj_jac(m, d, jacp, None, p, m.body(f"{f.label}_link3").id)
            np.testing.assert_allclose(J, jacp[:, f.joints], atol=1e-12)


def test_gravity_torques_equal_mujoco_bias_at_rest(hand_model: mujoco.MjModel) -> None:
    m = hand_model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(11)
    for g in ([0, 0, -9.81], [9.81, 0, 0], [0, -4.0, -8.0]):
        m.opt.gravity[:] = g
        for _ in range(20):
            q = rng.uniform(LOWER_LIMITS, UPPER_LIMITS)
            d.qpos[:] = q
            d.qvel[:] = 0
            mujoco.mj_forward(m, d)
            tau = gravity_torques(q, np.array(g))
            np.testing.assert_allclose(tau, d.qfrc_bias, atol=1e-10)
            assert np.abs(tau).max() > 1e-4  # the links' COMs are off their axes: not trivially zero


def test_the_hand_does_not_collide_with_itself(hand_model: mujoco.MjModel) -> None:
    m = hand_model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(5)
    for _ in range(200):
        d.qpos[:] = rng.uniform(LOWER_LIMITS, UPPER_LIMITS)
        mujoco.mj_forward(m, d)
        assert d.ncon == 0


def test_mjcf_model_has_what_the_issue_names(hand_model: mujoco.MjModel) -> None:
    m = hand_model
    assert m.nq == 16 and m.nu == 16
    for f in FINGERS:
        pad = m.geom(f"{f.label}_pad")
        # The fingertip is the stock 12-mm tip sphere; its palmar side carries 15.2 × 30.4 mm of arc.
        assert pad.type[0] == mujoco.mjtGeom.mjGEOM_SPHERE
        assert pad.size[0] == pytest.approx(0.012)
        assert PAD_WIDTH_M / pad.size[0] == pytest.approx(np.deg2rad(72.6), abs=0.01)
        assert PAD_LENGTH_M / pad.size[0] < np.pi  # the matrix stays on the palmar half
    assert pytest.approx((SENSOR_WIDTH_M, SENSOR_LENGTH_M)) == (PAD_WIDTH_M, PAD_LENGTH_M)
    assert np.all(m.dof_damping > 0) and np.all(m.dof_armature > 0)
    assert np.all(m.actuator_forcerange[:, 1] == pytest.approx(0.7))
    masses = m.body_mass[1:]
    assert np.all(masses > 0)
    for b in range(1, m.nbody):
        assert np.all(m.body_inertia[b] > 0)


def test_shipped_asset_is_the_generated_model() -> None:
    text = resources.files("dexskill.hands").joinpath("assets/allegro_right_wtsft.xml").read_text()
    assert text == hand_mjcf(), (
        "regenerate src/dexskill/hands/assets/allegro_right_wtsft.xml from hand_mjcf()"
    )
