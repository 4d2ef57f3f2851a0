"""HandIK: the tip Jacobians against finite differences, IK onto reachable targets, limits, pad facing."""

from __future__ import annotations

import numpy as np
import pytest

from dexskill.core.errors import ConfigError
from dexskill.hands import ALLEGRO, default_user, human_hand
from dexskill.hands.allegro import FINGERS, forward_kinematics
from dexskill.hands.allegro_mjcf import ServoGains
from dexskill.skills import HandIK


@pytest.fixture(scope="module", params=["allegro", "human"])
def ik(request: pytest.FixtureRequest) -> HandIK:
    return HandIK(ALLEGRO if request.param == "allegro" else human_hand(default_user()))


def _random_q(ik: HandIK, rng: np.random.Generator) -> np.ndarray:
    return ik.lower + rng.random(16) * (ik.upper - ik.lower)


def test_tip_jacobian_matches_finite_differences(ik: HandIK) -> None:
    rng = np.random.default_rng(1)
    q = _random_q(ik, rng)
    step = 1e-6
    for finger in range(4):
        J = ik.jacobian(q, finger)
        numeric = np.zeros((3, 4))
        for j in range(4):
            dq = np.zeros(16)
            dq[4 * finger + j] = step
            numeric[:, j] = (ik.tips(q + dq)[finger] - ik.tips(q - dq)[finger]) / (2 * step)
        np.testing.assert_allclose(J, numeric, atol=1e-8)


def test_the_allegro_tips_agree_with_the_hands_own_kinematics() -> None:
    ik = HandIK(ALLEGRO)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = _random_q(ik, rng)
        kin = forward_kinematics(q)
        expected = np.array([kin.tip_centre(f) for f in FINGERS])
        np.testing.assert_allclose(ik.tips(q), expected, atol=1e-9)


def test_ik_reaches_targets_the_hand_can_reach_and_keeps_the_limits(ik: HandIK) -> None:
    rng = np.random.default_rng(3)
    for _ in range(4):
        goal = _random_q(ik, rng)
        start = np.clip(goal + rng.normal(0.0, 0.15, 16), ik.lower, ik.upper)
        solution = ik.solve(ik.tips(goal), start, iterations=80)
        assert np.all(solution.q >= ik.lower - 1e-12) and np.all(solution.q <= ik.upper + 1e-12)
        assert solution.error_m.max() < 5e-4
        np.testing.assert_allclose(ik.tips(solution.q), ik.tips(goal), atol=5e-4)


def test_fingers_not_asked_keep_their_joints() -> None:
    ik = HandIK(ALLEGRO)
    q0 = ALLEGRO.home_pose.copy()
    targets = ik.tips(q0) + np.array([0.004, 0.0, 0.0])
    only_index = np.array([True, False, False, False])
    solution = ik.solve(targets, q0, only_index)
    np.testing.assert_array_equal(solution.q[4:], q0[4:])
    assert solution.error_m[0] < 3e-4 and np.all(solution.error_m[1:] == 0.0)


def test_facing_turns_the_pad_onto_the_asked_direction() -> None:
    # A second posture with (almost) the same tip: the first one moved along the null space
    # of its tip Jacobian. Position alone stays near the start; facing finds the pad's turn.
    ik = HandIK(ALLEGRO)
    q0 = ALLEGRO.home_pose.copy()
    null = np.linalg.svd(ik.jacobian(q0, 1))[2][-1]
    q1 = q0.copy()
    q1[4:8] += 0.3 * null
    asked = np.array([False, True, False, False])
    wanted = ik.pad_directions(q1)
    plain = ik.solve(ik.tips(q1), q0, asked)
    facing = ik.solve(ik.tips(q1), q0, asked, normals_palm=wanted, iterations=80)

    def off_deg(q: np.ndarray) -> float:
        return float(np.degrees(np.arccos(np.clip(ik.pad_directions(q)[1] @ wanted[1], -1.0, 1.0))))

    assert off_deg(facing.q) < off_deg(plain.q) / 2
    assert facing.error_m[1] < 1e-3


def test_servo_stiffness_is_read_from_the_hands_actuators() -> None:
    np.testing.assert_allclose(HandIK(ALLEGRO).kp, ServoGains().kp)


def test_bad_targets_are_refused_with_their_name() -> None:
    ik = HandIK(ALLEGRO)
    with pytest.raises(ConfigError, match="targets must be"):
        ik.solve(np.zeros((3, 3)), ALLEGRO.home_pose)
    with pytest.raises(ConfigError, match="finite"):
        ik.solve(np.full((4, 3), np.nan), ALLEGRO.home_pose)


def test_a_human_finger_keeps_its_dip_with_its_pip() -> None:
    """The glove drives θ1, θ2 and the DIP follows at ⅔ θ2: the IK keeps that, and still reaches."""
    from dexskill.hands.human import DIP_PIP_COUPLING

    ik = HandIK(human_hand(default_user()))
    goal = np.zeros(16)
    for finger, (mcp, pip) in enumerate([(0.7, 0.9), (0.8, 1.0), (0.75, 0.95), (0.9, 0.8)]):
        goal[4 * finger + 1 : 4 * finger + 4] = [mcp, pip, DIP_PIP_COUPLING * pip]
    start = goal.copy()
    start[1::4] -= 0.2  # the MCPs off, the DIPs free to break the coupling
    start[3::4] += 0.3
    solution = ik.solve(ik.tips(goal), start, iterations=80)
    assert solution.error_m.max() < 5e-4
    np.testing.assert_allclose(solution.q[3::4], DIP_PIP_COUPLING * solution.q[2::4], atol=0.01)
    np.testing.assert_allclose(solution.q, goal, atol=0.02)  # one posture does it: the demonstrator's
    assert HandIK(ALLEGRO).coupling is None


def test_the_servo_lag_is_what_a_finger_trails_a_ramp_by_in_the_world() -> None:
    """(kv + d) / kp from the model against a joint of the world's Allegro following a ramp."""
    from dexskill.sim import World

    ik = HandIK(ALLEGRO)
    world = World()
    q = np.clip(ALLEGRO.home_pose.copy(), ik.lower, ik.upper)
    rate = 0.5  # rad/s, on the index's PIP, for 0.3 s from rest
    dt = world.control_period_s
    lag = []
    for i in range(100):
        q[2] = ALLEGRO.home_pose[2] + rate * i * dt
        world.command_joints(q)
        world.step()
        if i >= 60:  # past the transient, ~5 time constants
            lag.append((q[2] - world.joint_positions()[2]) / rate)
    assert float(np.mean(lag)) == pytest.approx(ik.servo_lag_s[2], rel=0.15)
