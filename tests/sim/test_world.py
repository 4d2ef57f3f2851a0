"""The virtual world: the interface, the servo, synthetic tactile frames against MuJoCo's contacts."""

import mujoco
import numpy as np
import pytest

from dexskill.core.errors import ConfigError, SafetyStop
from dexskill.devices.tactile import TEXEL_PITCH_M
from dexskill.hands import HOME_POSE, LOWER_LIMITS, UPPER_LIMITS, Finger, forward_kinematics
from dexskill.hands.allegro import TIP_CENTRE_DISTAL, pad_surface
from dexskill.sim import Recorder, load_episode
from dexskill.sim.objects import object_from_dict
from dexskill.sim.scene import SceneOptions
from dexskill.sim.world import World, WorldConfig

NO_GRAVITY = WorldConfig(scene=SceneOptions(gravity=(0.0, 0.0, 0.0)))


def _sphere(radius: float = 0.02, mass: float = 0.05) -> object:
    return object_from_dict({"name": "ball", "shape": "sphere", "radius": radius, "mass": mass})


def _cylinder(radius: float = 0.03) -> object:
    """A short can, so that pressed on one fingertip it touches no other."""
    return object_from_dict(
        {"name": "can", "shape": "cylinder", "radius": radius, "height": 0.03, "mass": 0.1}
    )


def test_world_runs_at_the_allegro_s_control_period() -> None:
    """The rest of HandInterface's behaviour is tests/devices/test_hand_interface.py, for every hand."""
    world = World()
    assert world.control_period_s == pytest.approx(0.003)
    t0 = world.time_s
    world.step(10)
    assert world.time_s == pytest.approx(t0 + 0.03)


@pytest.mark.parametrize(
    ("index", "value", "message"),
    [
        (3, np.nan, "NaN"),
        (0, UPPER_LIMITS[0] + 0.05, "outside its limits"),
        (13, LOWER_LIMITS[13] - 0.1, "limits"),
    ],
)
def test_bad_joint_commands_stop_at_the_interface(index: int, value: float, message: str) -> None:
    world = World()
    before = world.q_target
    ctrl_before = world.data.ctrl.copy()
    q = HOME_POSE.copy()
    q[index] = value
    with pytest.raises(SafetyStop, match=message):
        world.command_joints(q)
    np.testing.assert_array_equal(world.q_target, before)
    np.testing.assert_array_equal(world.data.ctrl, ctrl_before)


def test_control_period_must_be_a_multiple_of_the_timestep() -> None:
    with pytest.raises(ConfigError, match="multiple"):
        WorldConfig(control_period_s=0.0025)


def test_gravity_compensation_holds_the_hand_on_target() -> None:
    """With gravity compensation the PD settles on its targets; without it the joints sag."""
    target = np.deg2rad([0, 40, 40, 30] * 3 + [70, 20, 30, 30])
    errors = {}
    for comp in (True, False):
        from dexskill.hands.servo import ServoConfig

        world = World(
            config=WorldConfig(servo=ServoConfig(ki=0.0, gravity_compensation=comp)), q_initial=target
        )
        world.command_joints(target)
        world.step(400)
        errors[comp] = float(np.abs(world.joint_positions() - target).max())
        assert np.abs(world.joint_velocities()).max() < 1e-3
    assert errors[True] < 1e-4
    assert errors[False] > 10 * errors[True]


def test_integral_action_removes_the_sag() -> None:
    """Without gravity compensation a PD sags; the (clamped) integral takes most of it away."""
    from dexskill.hands.servo import ServoConfig

    target = np.deg2rad([0, 40, 40, 30] * 3 + [70, 20, 30, 30])
    errors = []
    for ki in (0.0, 2.0):
        servo = ServoConfig(ki=ki, integral_limit_nm=0.1, gravity_compensation=False)
        world = World(config=WorldConfig(servo=servo), q_initial=target)
        world.command_joints(target)
        world.step(2000)
        errors.append(float(np.abs(world.joint_positions() - target).max()))
    assert errors[0] > 1e-3
    assert errors[1] < 0.05 * errors[0]


POSE = np.deg2rad([0, 30, 30, 20] * 3 + [70, 20, 30, 30])


def _pressed(
    obj: object, finger: Finger, point_pad_xy: np.ndarray, force_n: float, *, radius: float
) -> World:
    """A world whose object is held (welded) just off ``finger``'s pad at matrix coordinates, and the
    finger pressed onto it by the initial-grasp routine until its tactile force reads ``force_n``."""
    from dexskill.control import ForceGrasp, ForceRegulation, GraspConfig

    T = forward_kinematics(POSE).T_palm_pad(finger)
    p_pad, n_pad = pad_surface(np.asarray(point_pad_xy))
    n = T[:3, :3] @ n_pad
    centre = T[:3, :3] @ p_pad + T[:3, 3] + (radius + 0.0003) * n
    # The object's axis (local z) lies across the finger, along the pad's x.
    x = T[:3, 0]
    half = np.cross([0.0, 0.0, 1.0], x)
    quat = np.array([1.0 + x[2], *half])
    quat /= np.linalg.norm(quat)
    world = World(
        obj,
        config=NO_GRAVITY,
        q_initial=POSE,
        object_pos=centre,
        object_quat=quat,
        rng=np.random.default_rng(1),
    )
    world.command_joints(POSE)
    config = GraspConfig(
        fingers=(finger,), regulation=ForceRegulation(force_n), tolerance_n=0.2, timeout_s=2.0
    )
    outcome = ForceGrasp(world, config).close()
    assert outcome, f"the finger did not reach {force_n:.2f} N: {outcome}"
    world.step(30)
    return world


@pytest.mark.parametrize("finger", [Finger.INDEX, Finger.THUMB])
def test_tactile_barycentre_and_force_track_mujoco_contacts(finger: Finger) -> None:
    """Over contacts sampled across the pad: barycentre within one texel, force within 5 %."""
    rng = np.random.default_rng(finger.value)
    worst_point, worst_force = 0.0, 0.0
    for _ in range(6):
        # Towards the knuckle (y < 0) the distal link's neck would meet a probe before the pad does.
        xy = rng.uniform([-0.005, -0.004], [0.005, 0.012])
        world = _pressed(_sphere(0.012), finger, xy, rng.uniform(1.0, 2.0), radius=0.012)
        truth = world.pad_contacts()[finger.value]
        contact = world.tactile_contacts_palm()[finger.value]
        assert truth.point_world is not None and contact is not None
        tactile, point_palm = contact
        assert not tactile.saturated  # the claim holds below saturation
        worst_point = max(worst_point, float(np.linalg.norm(point_palm - truth.point_world)))
        worst_force = max(worst_force, abs(tactile.force_n - truth.normal_force_n) / truth.normal_force_n)
    assert worst_point <= TEXEL_PITCH_M
    assert worst_force <= 0.05


def test_a_30mm_cylinder_at_5n_lights_at_least_four_texels() -> None:
    world = _pressed(_cylinder(0.03), Finger.MIDDLE, np.zeros(2), 5.0, radius=0.03)
    contact = world.tactile_frames()[Finger.MIDDLE.value].contact()
    assert contact is not None
    assert contact.n_texels >= 4
    assert contact.force_n == pytest.approx(
        world.pad_contacts()[Finger.MIDDLE.value].normal_force_n, rel=0.05
    )


def test_feedback_torques_balance_the_servo_at_rest() -> None:
    """J^T f from the contacts equals what the actuators add beyond gravity when the finger is still."""
    world = _pressed(_sphere(), Finger.INDEX, np.zeros(2), 3.0, radius=0.02)
    world.step(200)
    tau_contact = world.feedback_torques()
    tau_actuator = np.array(world.data.actuator_force[:16])
    index = Finger.INDEX.joints
    assert np.abs(tau_contact[index]).max() > 0.05
    # At rest, the actuator torque balances the contact load (no gravity in this world).
    np.testing.assert_allclose(-tau_actuator[index], tau_contact[index], atol=5e-3)
    # The force the index applies lies in the friction cone (μ = 1) around its normal force.
    applied = float(np.linalg.norm(world.finger_contact_forces()[Finger.INDEX.value]))
    normal = world.pad_contacts()[Finger.INDEX.value].normal_force_n
    assert normal * (1 - 1e-6) <= applied <= normal * np.sqrt(2.0) * (1 + 1e-6)


def test_object_contact_wrench_balances_the_weld() -> None:
    """The hand's net wrench on a held object is what the weld has to resist (two independent paths)."""
    world = _pressed(_sphere(), Finger.INDEX, np.zeros(2), 3.0, radius=0.02)
    wrench = world.object_contact_wrench()
    body = world.model.body("object").id
    mujoco.mj_rnePostConstraint(world.model, world.data)
    # cfrc_ext: every constraint force on the body (contacts and weld), torque then force; at rest 0.
    normal = world.pad_contacts()[Finger.INDEX.value].normal_force_n
    assert normal * (1 - 1e-6) <= np.linalg.norm(wrench[:3]) <= normal * np.sqrt(2.0)
    np.testing.assert_allclose(wrench[:3], world.finger_contact_forces().sum(axis=0))
    total = world.data.cfrc_ext[body]
    assert np.abs(total[3:]).max() < 0.05


def test_tactile_noise_is_seeded() -> None:
    frames = []
    for seed in (4, 4, 5):
        world = World(_sphere(), rng=np.random.default_rng(seed))
        world.step(5)
        frames.append(np.stack([f.counts for f in world.tactile_frames()]))
    np.testing.assert_array_equal(frames[0], frames[1])
    assert not np.array_equal(frames[0], frames[2])


def test_recording_a_world_reloads_the_same_arrays(tmp_path: object) -> None:
    import pathlib

    path = pathlib.Path(str(tmp_path)) / "run.h5"
    world = World(_sphere(), rng=np.random.default_rng(0))
    with Recorder(path, chunk_steps=64) as rec:
        rec.begin_episode("hold")
        world.attach_recorder(rec)
        world.step(150)
        world.attach_recorder(None)
        rec.end_episode()
    episode = load_episode(path, "hold")
    assert episode.n_steps == 150
    np.testing.assert_allclose(episode.q[-1], world.joint_positions())
    np.testing.assert_allclose(episode.t_s[-1], world.time_s)
    assert episode.tactile_counts.dtype == np.uint16


def test_tip_centres_in_the_world_match_the_kinematics() -> None:
    world = World()
    kin = forward_kinematics(world.joint_positions())
    for finger in Finger:
        site = world.model.site(f"{finger.label}_tip").id
        np.testing.assert_allclose(
            world.data.site_xpos[site], kin.point(finger, TIP_CENTRE_DISTAL[finger.value])
        )


@pytest.mark.parametrize("name", ["bottle", "curvy-bottle", "flat-jar"])
def test_every_shipped_object_starts_clear_of_the_open_hand(name: str) -> None:
    """Each shipped object fits the world: placed at the grasp site, the open tripod does not touch it."""
    from dexskill.control import TRIPOD_PRESHAPE
    from dexskill.sim import load_object

    world = World(load_object(name), q_initial=TRIPOD_PRESHAPE)
    world.command_joints(TRIPOD_PRESHAPE)
    world.step(20)
    assert world.data.ncon == 0
    assert not world.object_dropped()
    assert all(p.normal_force_n == 0.0 for p in world.pad_contacts())


@pytest.mark.parametrize("friction", [0.5, 1.5])
def test_the_object_s_friction_is_the_contact_s(friction: float) -> None:
    """MuJoCo would take the larger of the pair; the object's own coefficient must count."""
    import dataclasses

    from dexskill.control import ForceGrasp, GraspConfig
    from dexskill.experiments.grasp_setups import SHIPPED_SETUPS
    from dexskill.sim import World, load_object

    setup = SHIPPED_SETUPS["flat-jar"]
    spec = dataclasses.replace(load_object("flat-jar"), friction=friction)
    world = World(
        spec, q_initial=setup.q_preshape, object_pos=setup.object_pos, object_quat=setup.object_quat
    )
    world.command_joints(setup.q_preshape)
    ForceGrasp(world, GraspConfig(timeout_s=1.0)).close()
    contacts = [world.data.contact[k] for k in range(world.data.ncon)]
    assert contacts
    for c in contacts:
        assert c.friction[0] == pytest.approx(friction)


def test_object_contacts_agree_with_the_pad_sums_and_push_into_the_object() -> None:
    """Per pad, the contact list's normal forces add up to what the pad sensors measure (another path)."""
    world = _pressed(_cylinder(0.03), Finger.MIDDLE, np.zeros(2), 5.0, radius=0.03)
    contacts = world.object_contacts()
    on_pad = [c for c in contacts if c.pad == Finger.MIDDLE.value]
    assert on_pad
    total = sum(c.normal_force_n for c in on_pad)
    assert total == pytest.approx(world.pad_contacts()[Finger.MIDDLE.value].normal_force_n, rel=1e-6)
    centre, weight = world.object_weight()
    assert np.allclose(weight, [0.0, 0.0, 0.0])  # this world has no gravity
    for c in on_pad:
        assert np.linalg.norm(c.normal) == pytest.approx(1.0)
        # The can's axis lies across the pad: the normal points from the pad towards the axis.
        radial = centre - c.point
        assert c.normal @ radial > 0.5 * np.linalg.norm(radial)
        assert c.mu == pytest.approx(1.0) and c.torsion_mu == pytest.approx(0.005)
    weighted = World(_sphere(mass=0.05))
    down = weighted.model.opt.gravity / np.linalg.norm(weighted.model.opt.gravity)
    assert weighted.object_weight()[1] == pytest.approx(0.05 * 9.81 * down)


def test_object_contacts_add_up_to_the_net_contact_wrench() -> None:
    """Their forces and moments about the centre of mass are object_contact_wrench's (another walk)."""
    world = _pressed(_sphere(), Finger.INDEX, np.zeros(2), 3.0, radius=0.02)
    com, _ = world.object_weight()
    contacts = world.object_contacts()
    force = sum((c.force for c in contacts), start=np.zeros(3))
    moment = sum((np.cross(c.point - com, c.force) for c in contacts), start=np.zeros(3))
    np.testing.assert_allclose(np.concatenate([force, moment]), world.object_contact_wrench(), atol=1e-12)
    for c in contacts:  # the normal part of the force is the normal force
        assert c.force @ c.normal == pytest.approx(c.normal_force_n, rel=1e-9)
