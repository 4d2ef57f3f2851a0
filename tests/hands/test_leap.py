"""The LEAP Hand: its MJCF against its numpy kinematics and the published table, in the world, on a bottle."""

import dataclasses
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from dexskill.cli.app import main
from dexskill.core.errors import ConfigError
from dexskill.hands import (
    LEAP,
    Finger,
    HandKind,
    ServoGains,
    default_user,
    forward_kinematics,
    hand_mjcf,
    leap,
)
from dexskill.hands.allegro import PAD_RADIUS_M
from dexskill.hands.leap_mjcf import LEAP_GAINS, leap_mjcf
from dexskill.sim import World, WorldConfig, load_object

# The reference's table (second-hand.md §2, from the URDF [L1]), in URDF joint order 0-15.
URDF_LOWER = [-1.047, -0.314, -0.506, -0.366] * 3 + [-0.349, -0.47, -1.20, -1.34]
URDF_UPPER = [1.047, 2.23, 1.885, 2.042] * 3 + [2.094, 2.443, 1.90, 1.88]
MASSES_KG = {"palm": 0.237, "finger": (0.044, 0.032, 0.037, 0.016), "thumb": (0.032, 0.003, 0.038, 0.049)}


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(leap_mjcf())


def _names(m: mujoco.MjModel, kind: mujoco.mjtObj, n: int) -> set[str]:
    return {mujoco.mj_id2name(m, kind, i) for i in range(n)} - {None}


def test_it_has_the_allegros_names_and_slots(model: mujoco.MjModel) -> None:
    allegro = mujoco.MjModel.from_xml_string(hand_mjcf())
    assert model.nq == model.nu == 16
    for kind, count in (
        (mujoco.mjtObj.mjOBJ_BODY, "nbody"),
        (mujoco.mjtObj.mjOBJ_JOINT, "njnt"),
        (mujoco.mjtObj.mjOBJ_SITE, "nsite"),
        (mujoco.mjtObj.mjOBJ_ACTUATOR, "nu"),
    ):
        assert _names(model, kind, getattr(model, count)) == _names(allegro, kind, getattr(allegro, count))
    assert {f"{f.label}_pad" for f in Finger} <= _names(model, mujoco.mjtObj.mjOBJ_GEOM, model.ngeom)
    for f in Finger:
        for j in range(4):
            assert model.jnt_qposadr[model.joint(f"{f.label}_j{j}").id] == 4 * f.value + j
        assert model.geom(f"{f.label}_pad").size[0] == PAD_RADIUS_M


def test_fingertip_and_pad_sites_agree_with_the_numpy_kinematics(model: mujoco.MjModel) -> None:
    d = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    for _ in range(25):
        q = rng.uniform(leap.LOWER_LIMITS, leap.UPPER_LIMITS)
        d.qpos[:] = q
        mujoco.mj_kinematics(model, d)
        mujoco.mj_comPos(model, d)
        kin = leap.forward_kinematics(q)
        for f in Finger:
            np.testing.assert_allclose(d.site(f"{f.label}_tip").xpos, kin.tip_centre(f), atol=1e-6)
            T = kin.T_palm_pad(f)
            np.testing.assert_allclose(d.site(f"{f.label}_pad").xpos, T[:3, 3], atol=1e-6)
            np.testing.assert_allclose(d.site(f"{f.label}_pad").xmat.reshape(3, 3), T[:3, :3], atol=1e-9)
            for j in range(4):
                jid = model.joint(f"{f.label}_j{j}").id
                np.testing.assert_allclose(d.xaxis[jid], kin.axis_palm[f.value, j], atol=1e-9)
                np.testing.assert_allclose(d.xanchor[jid], kin.p_palm_link[f.value, j], atol=1e-9)


def test_the_point_jacobian_agrees_with_finite_differences() -> None:
    q = np.random.default_rng(2).uniform(leap.LOWER_LIMITS, leap.UPPER_LIMITS)
    for f in Finger:
        J = leap.forward_kinematics(q).point_jacobian(f, leap.forward_kinematics(q).tip_centre(f))
        for j in range(4):
            dq = np.zeros(16)
            dq[4 * f.value + j] = 1e-6
            plus = leap.forward_kinematics(q + dq).tip_centre(f)
            minus = leap.forward_kinematics(q - dq).tip_centre(f)
            np.testing.assert_allclose((plus - minus) / 2e-6, J[:, j], atol=1e-8)


def test_joint_limits_and_axes_are_the_reference_tables(model: mujoco.MjModel) -> None:
    lower, upper = np.array(URDF_LOWER), np.array(URDF_UPPER)
    assert sorted(leap.URDF_JOINT_OF_SLOT) == list(range(16))
    np.testing.assert_array_equal(leap.LOWER_LIMITS, lower[leap.URDF_JOINT_OF_SLOT])
    np.testing.assert_array_equal(leap.UPPER_LIMITS, upper[leap.URDF_JOINT_OF_SLOT])
    np.testing.assert_allclose(model.jnt_range, np.stack([leap.LOWER_LIMITS, leap.UPPER_LIMITS], axis=1))
    np.testing.assert_array_equal(model.jnt_axis, np.tile([0.0, 0.0, -1.0], (16, 1)))
    # Slot 1 of a finger is the LEAP API's MCP side (URDF joints 0, 4, 8).
    assert [int(leap.URDF_JOINT_OF_SLOT[4 * i + 1]) for i in range(3)] == [0, 4, 8]
    assert LEAP.lower_limits is leap.LOWER_LIMITS and LEAP.upper_limits is leap.UPPER_LIMITS


def test_its_side_joint_rides_on_flexion_unlike_the_allegros() -> None:
    """The structure differs: the LEAP's abduction axis turns with the MCP flexion, the Allegro's does not."""
    flexed = np.zeros(16)
    flexed[Finger.INDEX.joints.start + 0] = 1.0  # LEAP slot 0: MCP forward
    side_axis = [leap.forward_kinematics(q).axis_palm[0, 1] for q in (np.zeros(16), flexed)]
    assert np.degrees(np.arccos(side_axis[0] @ side_axis[1])) == pytest.approx(np.degrees(1.0), abs=1e-6)
    flexed_allegro = np.zeros(16)
    flexed_allegro[1] = 1.0  # Allegro slot 1: MCP flexion, after the abduction
    spread_axis = [forward_kinematics(q).axis_palm[0, 0] for q in (np.zeros(16), flexed_allegro)]
    np.testing.assert_allclose(spread_axis[0], spread_axis[1], atol=1e-12)


def test_link_masses_are_the_urdfs_and_sum_to_the_hand(model: mujoco.MjModel) -> None:
    assert model.body("palm").mass[0] == pytest.approx(MASSES_KG["palm"])
    for f in Finger:
        expected = MASSES_KG["thumb"] if f is Finger.THUMB else MASSES_KG["finger"]
        got = [model.body(f"{f.label}_link{j}").mass[0] for j in range(4)]
        np.testing.assert_allclose(got, expected)
    assert model.body_mass.sum() == pytest.approx(0.746, abs=1e-9)


def test_the_leap_hand_model() -> None:
    assert LEAP.kind is HandKind("leap") and LEAP.name == "leap"
    assert LEAP.episode_attrs() == {"hand": "leap"}
    assert LEAP.servo_gains == LEAP_GAINS and LEAP_GAINS.max_torque_nm == 0.95
    # The LEAP's own servo, whatever the scene's gains say.
    assert f'kv="{LEAP_GAINS.kv:.9g}"' in LEAP.defaults_xml(ServoGains(kv=0.5))
    with pytest.raises(ConfigError, match="robot hands take none"):
        dataclasses.replace(LEAP, user=default_user())


def test_the_world_holds_the_leap_and_its_servos_track() -> None:
    world = World(config=WorldConfig(hand=LEAP))
    np.testing.assert_array_equal(world.joint_positions(), leap.HOME_POSE)
    target = leap.TRIPOD_PRESHAPE
    world.command_joints(target)
    world.step(150)  # 0.45 s
    assert np.abs(world.joint_positions() - target).max() < 0.03
    assert world.episode_attrs()["hand"] == "leap"


def _distance_to_axis(p_palm: np.ndarray, site_palm: np.ndarray) -> float:
    d = p_palm - site_palm
    return float(np.hypot(d[0], d[2]))  # the object's axis runs along the palm's y


def test_the_tripod_reaches_a_60_mm_object_at_the_grasp_site(model: mujoco.MjModel) -> None:
    """Checked in MuJoCo's frames, not the fit's: each pad sphere at its reach, facing the axis."""
    d = mujoco.MjData(model)
    site = LEAP.grasp_site_palm
    for q, gap_m, at_angle in (
        (leap.TRIPOD_GRASP, -leap.TRIPOD_SQUEEZE_M, True),
        (leap.TRIPOD_PRESHAPE, leap.PRESHAPE_GAP_M, False),
    ):
        fit = leap.tripod(gap_m=gap_m, at_contact_angle=at_angle)
        assert fit.residual_m < 5e-4
        np.testing.assert_allclose(q, fit.q_rad, atol=1e-3)
        assert np.all(leap.within_limits(q))
        d.qpos[:] = q
        mujoco.mj_kinematics(model, d)
        for f in leap.TRIPOD_FINGERS:
            centre = d.site(f"{f.label}_tip").xpos
            reach = leap.TRIPOD_OBJECT_RADIUS_M + gap_m + PAD_RADIUS_M
            assert _distance_to_axis(centre, site) == pytest.approx(reach, abs=5e-4), f.label
            to_axis = site - centre
            to_axis[1] = 0.0
            normal = d.site(f"{f.label}_pad").xmat.reshape(3, 3)[:, 2]
            assert normal @ to_axis / np.linalg.norm(to_axis) > 0.999, f.label
    assert site[0] - leap.TRIPOD_OBJECT_RADIUS_M > leap.PALM_SURFACE_X_M  # the object clears the palm


def test_the_pads_close_on_the_bottle_feel_it_and_hold_it() -> None:
    world = World(load_object("bottle"), config=WorldConfig(hand=LEAP), q_initial=leap.TRIPOD_PRESHAPE)
    assert all(pad.normal_force_n == 0.0 for pad in world.pad_contacts())  # open: no touch yet
    world.command_joints(leap.TRIPOD_GRASP)
    world.step(100)  # 0.3 s, the object still held where the user put it
    frames, truth = world.tactile_frames(), world.pad_contacts()
    for f in leap.TRIPOD_FINGERS:
        assert frames[f.value].total_force_n > 1.0, f.label
        # Two paths: the synthesised WTS-FT frame against the simulator's own normal force.
        assert frames[f.value].total_force_n == pytest.approx(
            truth[f.value].normal_force_n, rel=0.25, abs=0.3
        )
    assert truth[Finger.RING.value].normal_force_n == 0.0
    start, _ = world.object_pose()
    world.release_object()
    world.step(300)  # the weld lets go, then 0.6 s on the fingers and the palm
    end, _ = world.object_pose()
    assert not world.object_dropped()
    assert np.linalg.norm(end - start) < 0.01
    assert all(world.pad_contacts()[f.value].normal_force_n > 0.5 for f in leap.TRIPOD_FINGERS)


def test_acquire_refuses_the_leap_which_has_no_glove_mapping(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    user = tmp_path / "dan.toml"
    user.write_text('name = "dan"\n')
    args = ["acquire", "--user", str(user), "--source", "emulator", "--record", str(tmp_path / "run.h5")]
    monkeypatch.setattr(sys, "argv", ["dexskill", *args, "--task", "free-motion", "--hand", "leap"])
    with pytest.raises(SystemExit) as exit_info:
        main()
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and "--hand 'leap': use one of allegro, human" in err
    assert not (tmp_path / "run.h5").exists()
