"""The glove's human hand in MuJoCo: against the glove's chains, the Allegro's names, the world's limits."""

import mujoco
import numpy as np
import pytest

from dexskill.core.errors import ConfigError, SafetyStop
from dexskill.hands import ALLEGRO, Finger, HandKind, hand_mjcf, human_hand
from dexskill.hands.human import HAND_LENGTH_RANGE_M, LOWER_LIMITS_RAD, UPPER_LIMITS_RAD, UserProfile
from dexskill.hands.human_mjcf import GLOVE_CHAIN, TRIPOD_OBJECT_RADIUS_M, human_mjcf, tripod
from dexskill.sim import World, WorldConfig, load_object

LENGTHS_M = (HAND_LENGTH_RANGE_M[0], 0.19, HAND_LENGTH_RANGE_M[1])


def _names(m: mujoco.MjModel, kind: mujoco.mjtObj, n: int) -> set[str]:
    return {mujoco.mj_id2name(m, kind, i) for i in range(n)} - {None}


@pytest.mark.parametrize("hand_length_m", LENGTHS_M)
def test_it_compiles_with_the_allegros_names_for_every_hand_size(hand_length_m: float) -> None:
    human = mujoco.MjModel.from_xml_string(human_mjcf(UserProfile("u", hand_length_m=hand_length_m)))
    allegro = mujoco.MjModel.from_xml_string(hand_mjcf())
    assert human.nq == human.nu == 16
    for kind, count in (
        (mujoco.mjtObj.mjOBJ_BODY, "nbody"),
        (mujoco.mjtObj.mjOBJ_JOINT, "njnt"),
        (mujoco.mjtObj.mjOBJ_SITE, "nsite"),
        (mujoco.mjtObj.mjOBJ_ACTUATOR, "nu"),
    ):
        assert _names(human, kind, getattr(human, count)) == _names(allegro, kind, getattr(allegro, count))
    pads = {f"{f.label}_pad" for f in Finger}
    assert pads <= _names(human, mujoco.mjtObj.mjOBJ_GEOM, human.ngeom)
    # Joint slots in the Allegro's order: index 0-3, middle 4-7, ring 8-11, thumb 12-15.
    for f in Finger:
        for j in range(4):
            assert human.jnt_qposadr[human.joint(f"{f.label}_j{j}").id] == 4 * f.value + j


@pytest.mark.parametrize("hand_length_m", LENGTHS_M)
def test_fingertip_sites_agree_with_the_glove_chains(hand_length_m: float) -> None:
    """MuJoCo's tip sites against FingerChain.fk, in each finger's plane, at random postures."""
    user = UserProfile("u", hand_length_m=hand_length_m)
    m = mujoco.MjModel.from_xml_string(human_mjcf(user))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    for _ in range(20):
        theta = rng.uniform(LOWER_LIMITS_RAD, UPPER_LIMITS_RAD, (4, 3))
        d.qpos[:] = 0.0
        d.qpos[0] = rng.uniform(-0.3, 0.3)  # the index's spread turns its plane, not the chain
        for f in Finger:
            d.qpos[4 * f.value + 1 : 4 * f.value + 4] = theta[f.value]
        mujoco.mj_kinematics(m, d)
        for f in Finger:
            base = m.body(f"{f.label}_link0").id
            R, p = d.xmat[base].reshape(3, 3), d.xpos[base]
            tip_base = R.T @ (d.site_xpos[m.site(f"{f.label}_tip").id] - p)
            # The finger plane: x along the extended finger (the link's z), y palmar (its x).
            expected = user.chain(GLOVE_CHAIN[f]).fk(theta[f.value])
            np.testing.assert_allclose([tip_base[2], tip_base[0], tip_base[1]], [*expected, 0.0], atol=1e-6)


def test_the_hand_model_carries_the_limits_and_a_human_hand_needs_its_user() -> None:
    hand = human_hand(UserProfile("u", hand_length_m=0.17))
    assert hand.kind is HandKind.HUMAN and ALLEGRO.kind is HandKind.ALLEGRO
    fixed = [4, 8, 12]  # middle, ring, thumb slot 0: the glove has no sensor for them
    assert np.all(hand.lower_limits[fixed] == 0.0) and np.all(hand.upper_limits[fixed] == 0.0)
    np.testing.assert_array_equal(hand.upper_limits[13:16], UPPER_LIMITS_RAD)
    with pytest.raises(ConfigError, match="needs its user"):
        type(hand)(HandKind.HUMAN, hand.lower_limits, hand.upper_limits, hand.home_pose, hand.grasp_site_palm)


@pytest.mark.parametrize("hand_length_m", LENGTHS_M)
def test_the_tripod_aims_each_pad_inside_the_object(hand_length_m: float) -> None:
    grip = tripod(UserProfile("u", hand_length_m=hand_length_m))
    assert grip.residual_m < 1e-3
    assert np.all(grip.theta_rad >= LOWER_LIMITS_RAD) and np.all(grip.theta_rad <= UPPER_LIMITS_RAD)
    assert grip.site_palm[0] > TRIPOD_OBJECT_RADIUS_M  # the object clears the palm (x = 0 at the knuckles)


@pytest.fixture(scope="module")
def held_world() -> World:
    """A 17-cm hand closed on the bottle by its servo, the object still welded."""
    hand = human_hand(UserProfile("u", hand_length_m=0.17))
    world = World(load_object("bottle"), config=WorldConfig(control_period_s=0.01, hand=hand))
    world.hold_object(True)
    q = np.zeros(16)
    for f in Finger:
        q[4 * f.value + 1 : 4 * f.value + 4] = hand.grasp_theta_rad[
            ["index", "others", "thumb"].index(GLOVE_CHAIN[f].value)
        ]
    world.command_joints(q)
    world.step(60)
    return world


def test_limits_follow_the_hand(held_world: World) -> None:
    q = held_world.q_target
    q[4] = 0.05  # the middle's spread: fixed on the human hand, free on the Allegro
    with pytest.raises(
        SafetyStop, match=r"joint 4 command 0.0500 rad is outside its limits \[0.000, 0.000\]"
    ):
        held_world.command_joints(q)
    q = held_world.q_target
    q[14] = UPPER_LIMITS_RAD[1] + 0.01
    with pytest.raises(SafetyStop, match="joint 14"):
        held_world.command_joints(q)


def test_feedback_torques_are_jt_f_by_finite_differences(held_world: World) -> None:
    """World.feedback_torques (mj_jac) against the contact points moved by each joint, numerically."""
    m, d = held_world.model, held_world.data
    # After mj_step the positions are one physics step ahead of the contacts: make them agree.
    mujoco.mj_forward(m, d)
    obj = m.body("object").id
    contacts = []
    for i in range(d.ncon):
        c = d.contact[i]
        b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
        if obj not in (b1, b2) or 0 in (b1, b2):
            continue
        f6 = np.zeros(6)
        mujoco.mj_contactForce(m, d, i, f6)
        f_on_geom2 = c.frame.reshape(3, 3).T @ f6[:3]  # MuJoCo: the force on geom2, by geom1
        hand_body, f_on_hand = (b1, -f_on_geom2) if b2 == obj else (b2, f_on_geom2)
        R, p = d.xmat[hand_body].reshape(3, 3).copy(), d.xpos[hand_body].copy()
        contacts.append((hand_body, R.T @ (c.pos - p), f_on_hand))
    assert len(contacts) >= 3 and sum(np.linalg.norm(f) for *_, f in contacts) > 1.0
    probe = mujoco.MjData(m)
    probe.qpos[:] = d.qpos
    eps = 1e-6
    tau = np.zeros(16)
    for j in range(16):
        moved = []
        for sign in (1.0, -1.0):
            probe.qpos[:] = d.qpos
            probe.qpos[j] += sign * eps
            mujoco.mj_kinematics(m, probe)
            moved.append([probe.xpos[b] + probe.xmat[b].reshape(3, 3) @ local for b, local, _ in contacts])
        jac = (np.array(moved[0]) - np.array(moved[1])) / (2 * eps)  # (contacts, 3)
        tau[j] = sum(jac[k] @ f for k, (*_, f) in enumerate(contacts))
    np.testing.assert_allclose(held_world.feedback_torques(), tau, atol=1e-6)
    assert np.abs(tau).max() > 0.01
