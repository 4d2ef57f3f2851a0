"""Working planes Π_i and in-plane IK of the Allegro fingers (seed 001 §III-B)."""

import numpy as np
import pytest

from dexskill.core.errors import ConfigError
from dexskill.hands import (
    FINGERS,
    LOWER_LIMITS,
    UPPER_LIMITS,
    Finger,
    IKStatus,
    default_tool_point,
    forward_kinematics,
    from_plane,
    in_plane_point,
    in_workspace,
    plane_pose,
    solve_in_plane,
    solve_point,
    to_plane,
)


def _random_pose(rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(LOWER_LIMITS, UPPER_LIMITS)


@pytest.mark.parametrize("finger", FINGERS)
def test_plane_passes_through_the_last_three_link_frames(finger: Finger) -> None:
    rng = np.random.default_rng(finger.value)
    for _ in range(50):
        q = _random_pose(rng)
        kin = forward_kinematics(q)
        T = kin.T_palm_plane(finger)
        for link in (1, 2, 3):
            _uv, off = to_plane(T, kin.p_palm_link[finger.value, link])
            assert abs(off) < 1e-12
        # The plane depends only on the plane-fixing joint(s), not on the in-plane ones.
        q2 = q.copy()
        in_plane = [1, 2, 3] if finger is not Finger.THUMB else [2, 3]
        for j in in_plane:
            q2[4 * finger.value + j] = rng.uniform(
                LOWER_LIMITS[4 * finger.value + j], UPPER_LIMITS[4 * finger.value + j]
            )
        np.testing.assert_allclose(forward_kinematics(q2).T_palm_plane(finger), T, atol=1e-14)


@pytest.mark.parametrize("finger", FINGERS)
def test_planar_chain_agrees_with_3d_kinematics(finger: Finger) -> None:
    rng = np.random.default_rng(10 + finger.value)
    for _ in range(200):
        q = _random_pose(rng)
        tool = default_tool_point(finger) + rng.normal(0, 0.004, 3)
        kin = forward_kinematics(q)
        uv, off = to_plane(kin.T_palm_plane(finger), kin.point(finger, tool))
        np.testing.assert_allclose(in_plane_point(finger, q[finger.joints], tool), uv, atol=1e-13)
        assert off == pytest.approx(tool[1], abs=1e-13)  # the distal y axis is the plane normal
        np.testing.assert_allclose(
            from_plane(kin.T_palm_plane(finger), uv, normal_offset_m=off), kin.point(finger, tool)
        )


@pytest.mark.parametrize("finger", FINGERS)
def test_ik_round_trips_reachable_targets(finger: Finger) -> None:
    """Targets made by FK of random poses are reached within 1e-6 m, with joints inside the limits."""
    rng = np.random.default_rng(20 + finger.value)
    worst = 0.0
    for _ in range(300):
        q = _random_pose(rng)
        tool = default_tool_point(finger)
        target = in_plane_point(finger, q[finger.joints], tool)
        start = q[finger.joints].copy()
        start[2:] = rng.uniform(LOWER_LIMITS[finger.joints][2:], UPPER_LIMITS[finger.joints][2:])
        result = solve_in_plane(finger, target, start, tool_distal=tool)
        assert result, (finger, result.status)
        assert result.q is not None
        lo, hi = LOWER_LIMITS[finger.joints], UPPER_LIMITS[finger.joints]
        assert np.all(result.q >= lo - 1e-12) and np.all(result.q <= hi + 1e-12)
        # The plane-fixing joints are untouched.
        fixed = [0] if finger is not Finger.THUMB else [0, 1]
        np.testing.assert_array_equal(result.q[fixed], start[fixed])
        worst = max(worst, float(np.abs(in_plane_point(finger, result.q, tool) - target).max()))
    assert worst < 1e-6


def test_ik_holds_the_current_pitch_when_it_can() -> None:
    q = forward_kinematics(np.deg2rad([0, 20, 40, 30] * 3 + [60, 30, 20, 20])).q
    finger = Finger.INDEX
    start = q[finger.joints]
    target = in_plane_point(finger, start, default_tool_point(finger)) + np.array([0.003, -0.002])
    result = solve_in_plane(finger, target, start)
    assert result and result.q is not None
    assert result.q[1] + result.q[2] + result.q[3] == pytest.approx(start[1:].sum(), abs=1e-12)


def test_ik_reports_out_of_reach() -> None:
    for finger in FINGERS:
        q = np.zeros(4) if finger is not Finger.THUMB else np.array([0.5, 0.2, 0.2, 0.2])
        result = solve_in_plane(finger, np.array([0.5, 0.5]), q)
        assert result.status is IKStatus.OUT_OF_REACH
        assert not result and result.q is None
        assert not in_workspace(finger, np.array([0.5, 0.5]), q)


def test_ik_reports_outside_limits_rather_than_clipping() -> None:
    """A point behind the straight finger needs backward flexion beyond the −0.2 rad limits."""
    finger = Finger.MIDDLE
    q = np.zeros(4)
    # Straight finger pointing along +z; a point well to −x at mid height needs q1 ≈ −1 rad.
    target = np.array([-0.07, 0.06])
    result = solve_in_plane(finger, target, q)
    assert result.status is IKStatus.OUTSIDE_LIMITS
    assert result.q is None
    thumb = solve_in_plane(Finger.THUMB, np.array([0.0, 0.09]), np.array([0.5, 0.2, 0.2, 0.2]))
    assert thumb.status in (IKStatus.OUTSIDE_LIMITS, IKStatus.REACHABLE)


def test_solve_point_projects_onto_the_plane_and_reports_the_offset() -> None:
    finger = Finger.INDEX
    q = np.deg2rad([5, 30, 40, 30])
    T = plane_pose(finger, q)
    target_uv = in_plane_point(finger, q, default_tool_point(finger)) + np.array([0.002, 0.002])
    p = from_plane(T, target_uv, normal_offset_m=0.004)
    result = solve_point(finger, p, q)
    assert result and result.off_plane_m == pytest.approx(0.004)
    np.testing.assert_allclose(result.p_plane_target, target_uv, atol=1e-12)


def test_bad_ik_input_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="p_plane_target"):
        solve_in_plane(Finger.INDEX, np.array([np.nan, 0.0]), np.zeros(4))
    with pytest.raises(ConfigError, match="4 finite"):
        solve_in_plane(Finger.INDEX, np.array([0.0, 0.1]), np.zeros(3))
    with pytest.raises(ConfigError, match="shape"):
        forward_kinematics(np.zeros(15))


def test_a_finger_along_a_joint_stop_gets_the_pitch_the_scan_would_find() -> None:
    """Two paths to the nearest feasible pitch agree: the secant on the limit and the scan with bisection."""
    from dexskill.hands.working_plane import _scan_pitch

    rng = np.random.default_rng(7)
    compared = 0
    for _ in range(200):
        q = np.array([0.0, rng.uniform(-0.1, 0.8), UPPER_LIMITS[2], rng.uniform(-0.1, 1.0)])  # on the j2 stop
        tool = default_tool_point(Finger.INDEX)
        here = in_plane_point(Finger.INDEX, q, tool)
        target = here + rng.normal(0, 0.001, 2)
        result = solve_in_plane(Finger.INDEX, target, q)
        scanned = _scan_pitch(Finger.INDEX, target, q, tool[[0, 2]], float(q[1:].sum()), True)
        assert bool(result) == bool(scanned)
        if not result:
            continue
        assert result.q is not None and scanned.q is not None
        np.testing.assert_allclose(in_plane_point(Finger.INDEX, result.q, tool), target, atol=1e-9)
        pitch_now = float(q[1:].sum())
        # Both stop on the limit; the scan's bisection within the 1e-9 rad limit tolerance of it.
        assert abs(result.q[1:].sum() - pitch_now) <= abs(scanned.q[1:].sum() - pitch_now) + 1e-8
        assert np.all(result.q >= LOWER_LIMITS[:4]) and np.all(result.q <= UPPER_LIMITS[:4])
        compared += 1
    assert compared > 100


def test_nearest_pitch_keeps_the_pitch_asked_or_the_feasible_one_nearest_it() -> None:
    """Against a grid of exact-pitch solves: no feasible pitch on it lies nearer the one asked.

    Pitch is an angle: distances are taken modulo 2π.
    """

    def apart(a: float, b: float) -> float:
        return abs((a - b + np.pi) % (2 * np.pi) - np.pi)

    rng = np.random.default_rng(11)
    finger = Finger.INDEX
    tool = default_tool_point(finger)
    grid = np.arange(-0.6, 4.95, np.deg2rad(0.5))
    exact = fallbacks = 0
    for _ in range(60):
        q = _random_pose(rng)[finger.joints]
        target = in_plane_point(finger, _random_pose(rng)[finger.joints], tool)
        asked = float(rng.uniform(-0.5, 3.0))
        result = solve_in_plane(finger, target, q, pitch_rad=asked, nearest_pitch=True)
        feasible = [p for p in grid if solve_in_plane(finger, target, q, pitch_rad=float(p))]
        if not feasible:
            continue
        assert result and result.q is not None
        np.testing.assert_allclose(in_plane_point(finger, result.q, tool), target, atol=1e-9)
        assert np.all(result.q >= LOWER_LIMITS[:4] - 1e-12) and np.all(result.q <= UPPER_LIMITS[:4] + 1e-12)
        got = float(result.q[1:].sum())
        if solve_in_plane(finger, target, q, pitch_rad=asked):
            assert apart(got, asked) < 1e-12
            exact += 1
        else:
            assert apart(got, asked) <= min(apart(float(p), asked) for p in feasible) + 1e-6
            fallbacks += 1
    assert exact > 5 and fallbacks > 5
