"""Pose retargeting: kinematics against MuJoCo and finite differences, recovery, limits, warm start, batch."""

import mujoco
import numpy as np
import pytest
from scipy.optimize import least_squares, minimize

from dexskill.core.errors import ConfigError
from dexskill.hands import FINGERS, HOME_POSE, LOWER_LIMITS, UPPER_LIMITS, Finger, forward_kinematics
from dexskill.hands import retarget_kernels as kernels
from dexskill.hands.human import UserProfile
from dexskill.hands.human_mjcf import human_mjcf
from dexskill.hands.retarget import (
    _GEOMETRY,
    HUMAN_POSE_COLUMNS,
    HumanHandKinematics,
    Retargeter,
    RetargetWeights,
    allegro_tips,
    fingertip_vectors,
    human_pose,
    scale_for,
    vector_error_m,
)

USER = UserProfile("u", hand_length_m=0.18)
THETA_HIGH_RAD = np.deg2rad(np.tile([80.0, 90.0, 70.0], 3))


def _poses(rng: np.random.Generator, n: int) -> np.ndarray:
    theta = rng.uniform(0.0, THETA_HIGH_RAD, (n, 9))
    return np.concatenate([theta, rng.uniform(-0.3, 0.3, (n, 1))], axis=1)


def _smooth(n: int) -> np.ndarray:
    """A gentle grasp-like motion: all fingers closing together, the index spreading a little."""
    s = 0.5 - 0.5 * np.cos(np.linspace(0.0, np.pi, n))
    open_, closed = np.deg2rad([10.0, 15.0, 10.0]), np.deg2rad([50.0, 60.0, 40.0])
    theta = open_ + s[:, None] * (closed - open_)
    return np.concatenate([np.tile(theta, 3), 0.1 * s[:, None]], axis=1)


def test_batched_allegro_tips_agree_with_forward_kinematics_and_finite_differences() -> None:
    rng = np.random.default_rng(0)
    q = rng.uniform(LOWER_LIMITS, UPPER_LIMITS, (6, 16))
    tips, jac = allegro_tips(q)
    for i in range(6):
        fk = forward_kinematics(q[i])
        np.testing.assert_allclose(tips[i], [fk.tip_centre(f) for f in FINGERS], atol=1e-12)
        for f in FINGERS:
            np.testing.assert_allclose(jac[i, f.value], fk.point_jacobian(f, fk.tip_centre(f)), atol=1e-12)
    eps = 1e-6
    for j in range(16):
        step = np.zeros(16)
        step[j] = eps
        numeric = (allegro_tips(q + step)[0] - allegro_tips(q - step)[0]) / (2 * eps)
        np.testing.assert_allclose(numeric[:, j // 4], jac[:, j // 4, :, j % 4], atol=1e-8)
        others = [f for f in range(4) if f != j // 4]
        assert np.abs(numeric[:, others]).max() < 1e-12


def test_human_tips_agree_with_the_human_hands_mujoco_model() -> None:
    m = mujoco.MjModel.from_xml_string(human_mjcf(USER))
    d = mujoco.MjData(m)
    poses = _poses(np.random.default_rng(1), 10)
    tips = HumanHandKinematics(USER).tips(poses)
    for pose, expected in zip(poses, tips, strict=True):
        d.qpos[:] = 0.0
        d.qpos[0] = pose[9]
        for f, chain in ((0, 0), (1, 1), (2, 1), (3, 2)):
            d.qpos[4 * f + 1 : 4 * f + 4] = pose[3 * chain : 3 * chain + 3]
        mujoco.mj_kinematics(m, d)
        got = [d.site_xpos[m.site(f"{f.label}_tip").id] for f in Finger]
        np.testing.assert_allclose(got, expected, atol=1e-9)


LEAST_SQUARES = RetargetWeights(huber_m=0.0, posture=0.01)
"""The objective before the Huber loss: plain least squares, its posture weight."""


def test_residual_jacobian_and_exact_hessian_match_finite_differences() -> None:
    rng = np.random.default_rng(2)
    rt = Retargeter(USER, weights=LEAST_SQUARES)
    poses = _poses(rng, 3)
    targets, q_pref = rt.targets(poses), rt.preferred(poses)
    q = rng.uniform(LOWER_LIMITS, UPPER_LIMITS, (3, 16))
    r, J = rt.residuals(q, targets, q_pref)
    cost, g, H = rt.model(q, targets, q_pref)
    np.testing.assert_allclose(cost, 0.5 * (r**2).sum(axis=1), rtol=1e-12)
    np.testing.assert_allclose(g, np.einsum("nij,ni->nj", J, r), atol=1e-14)
    eps = 1e-6
    for j in range(16):
        step = np.zeros(16)
        step[j] = eps
        dr = (rt.residuals(q + step, targets, q_pref)[0] - rt.residuals(q - step, targets, q_pref)[0]) / (
            2 * eps
        )
        np.testing.assert_allclose(dr, J[:, :, j], atol=1e-8)
        dg = (rt.model(q + step, targets, q_pref)[1] - rt.model(q - step, targets, q_pref)[1]) / (2 * eps)
        np.testing.assert_allclose(dg, H[:, :, j], atol=1e-8)


def test_the_huber_cost_gradient_and_hessian_match_finite_differences() -> None:
    """Each vector's Huber loss from the residuals, against the model's C, ∇C and ∇²C."""
    rng = np.random.default_rng(12)
    rt = Retargeter(USER, weights=RetargetWeights(huber_m=0.02, posture=0.01))
    poses = _poses(rng, 3)
    targets, q_pref = rt.targets(poses), rt.preferred(poses)
    q = rng.uniform(LOWER_LIMITS, UPPER_LIMITS, (3, 16))

    def huber_cost(q_: np.ndarray) -> np.ndarray:
        r = rt.residuals(q_, targets, q_pref)[0]
        d = np.linalg.norm(r[:, :21].reshape(-1, 7, 3), axis=-1)
        rho = np.where(d > 0.02, 0.02 * (d - 0.01), 0.5 * d**2)
        return rho.sum(axis=1) + 0.5 * (r[:, 21:] ** 2).sum(axis=1)

    cost, g, H = rt.model(q, targets, q_pref)
    d = np.linalg.norm(rt.residuals(q, targets, q_pref)[0][:, :21].reshape(-1, 7, 3), axis=-1)
    assert (d > 0.02).any() and (d < 0.02).any()  # both sides of the kink are exercised
    np.testing.assert_allclose(cost, huber_cost(q), rtol=1e-12)
    eps = 1e-6
    for j in range(16):
        step = np.zeros(16)
        step[j] = eps
        dc = (huber_cost(q + step) - huber_cost(q - step)) / (2 * eps)
        np.testing.assert_allclose(dc, g[:, j], atol=1e-9)
        dg = (rt.model(q + step, targets, q_pref)[1] - rt.model(q - step, targets, q_pref)[1]) / (2 * eps)
        np.testing.assert_allclose(dg, H[:, :, j], atol=1e-7)


@pytest.mark.parametrize("huber_m", [0.0, 0.01])
def test_the_compiled_model_and_targets_equal_the_numpy_reference(huber_m: float) -> None:
    rng = np.random.default_rng(3)
    rt = Retargeter(USER, weights=RetargetWeights(huber_m=huber_m))
    poses = _poses(rng, 4)
    targets, q_pref = rt.targets(poses), rt.preferred(poses)
    q = rng.uniform(LOWER_LIMITS, UPPER_LIMITS, (4, 16))
    cost, g, H = rt.model(q, targets, q_pref)
    human = rt._human_geometry  # type: ignore[attr-defined]
    for i in range(4):
        offset = rt._tip_offset  # type: ignore[attr-defined]
        np.testing.assert_allclose(
            kernels.human_targets(poses[i], *human, rt.s, offset), targets[i], atol=1e-15
        )
        c, gi, Hi = kernels.model_one(q[i], targets[i], q_pref[i], rt._weights, _GEOMETRY)  # type: ignore[attr-defined]
        np.testing.assert_allclose([c, *gi], [cost[i], *g[i]], rtol=1e-12, atol=1e-16)
        np.testing.assert_allclose(Hi, H[i], atol=1e-14)


def test_an_allegro_pose_is_recovered_at_scale_one() -> None:
    """Targets built from the Allegro's own FK: the solve puts every tip back within 1 mm."""
    rng = np.random.default_rng(4)
    q_true = rng.uniform(LOWER_LIMITS + 0.1, UPPER_LIMITS - 0.1, (50, 16))
    targets = fingertip_vectors(allegro_tips(q_true)[0])
    # Least squares: the Huber loss pulls a far miss with a constant force, and from the
    # middle of the range a few of these poses then settle in another basin (24 mm off).
    rt = Retargeter(USER, scale=1.0, weights=RetargetWeights(posture=1e-3, huber_m=0.0))
    # From the midpoint of the range, not from the answer.
    result = rt.match(targets, (LOWER_LIMITS + UPPER_LIMITS) / 2)
    assert result.converged.mean() >= 0.95  # the rest stop at the iteration cap, still on target
    assert result.tip_error_m.max() < 1e-3
    np.testing.assert_allclose(vector_error_m(result.q_rad, targets), result.vector_error_m, atol=1e-15)


def test_joint_limits_always_hold() -> None:
    rng = np.random.default_rng(5)
    wild = rng.uniform(-1.5, 2.5, (200, 10))  # far outside a human's range too
    result = Retargeter(USER).solve(wild)
    assert np.all(result.q_rad >= LOWER_LIMITS) and np.all(result.q_rad <= UPPER_LIMITS)


def test_warm_start_gives_the_cold_answer_on_a_smooth_sequence() -> None:
    """While the optimum stays in one basin; later in this closing the thumb, jammed on its
    bounds, has two local optima and a warm start keeps to the one it is in."""
    rt = Retargeter(USER)
    poses = _smooth(60)[:30]
    warm, cold = rt.sequence(poses), rt.solve(poses)
    assert warm.converged.all() and cold.converged.all()
    np.testing.assert_allclose(warm.q_rad, cold.q_rad, atol=1e-4)
    assert warm.iterations.mean() < cold.iterations.mean()


def test_batched_equals_single_frame() -> None:
    rt = Retargeter(USER)
    poses = _poses(np.random.default_rng(6), 30)
    batch = rt.solve(poses)
    # step() builds its targets in the kernel, solve() in numpy: they agree to 1e-15 m.
    for pose, q in zip(poses, batch.q_rad, strict=True):
        np.testing.assert_allclose(rt.step(pose).q_rad, q, atol=1e-7)
    stream = rt.sequence(poses[:5])
    q_last = None
    for pose, q in zip(poses[:5], stream.q_rad, strict=True):
        q_last = rt.step(pose, q_last).q_rad
        np.testing.assert_allclose(q_last, q, atol=1e-12)


def test_streams_are_solved_in_order_each_frame_from_its_last() -> None:
    """Two streams in one batch, against each solved alone by the single-frame loop."""
    rt = Retargeter(USER)
    a, b = _smooth(6), _poses(np.random.default_rng(8), 4)
    both = rt.match(
        np.concatenate([rt.targets(a), rt.targets(b)]),
        np.concatenate([rt.preferred(a), rt.preferred(b)]),
        stream_lengths=[6, 4],
    )
    q_last, alone = None, []
    for poses in (a, b):
        q_last = None
        for pose in poses:
            q_last = rt.step(pose, q_last).q_rad
            alone.append(q_last)
    np.testing.assert_allclose(both.q_rad, alone, atol=1e-12)
    np.testing.assert_array_equal(both.q_rad[6:], rt.sequence(b).q_rad)
    with pytest.raises(ConfigError, match="stream_lengths must sum to the 10 rows"):
        rt.match(rt.targets(a[:5]).repeat(2, axis=0), HOME_POSE, stream_lengths=[6, 3])
    with pytest.raises(ConfigError, match="stream_lengths: must be >= 1"):
        rt.match(rt.targets(a), HOME_POSE, stream_lengths=[6, 0])


@pytest.mark.parametrize("exact", [True, False])
def test_the_arrow_cholesky_equals_a_dense_solve(exact: bool) -> None:
    """The step's solve reads the arrow of H (+ S, + mu, held joints as the identity's rows)."""
    rt = Retargeter(USER)
    rng = np.random.default_rng(9)
    poses = _poses(rng, 3)
    targets, q_pref = rt.targets(poses), rt.preferred(poses)
    for i, q in enumerate(rng.uniform(LOWER_LIMITS, UPPER_LIMITS, (3, 16))):
        g, H, S = np.empty(16), np.empty((16, 16)), np.empty((4, 4, 4))
        kernels._model(q, targets[i], q_pref[i], rt._weights, _GEOMETRY, g, H, S)  # type: ignore[attr-defined]
        held = rng.random(16) < 0.2
        A = H.copy()
        if exact:
            for f in range(4):
                A[4 * f : 4 * f + 4, 4 * f : 4 * f + 4] += S[f]
        mu = 1e-3 - min(np.linalg.eigvalsh(A).min(), 0.0)
        A += mu * np.eye(16)
        A[held], A[:, held] = 0.0, 0.0
        A[held, held] = 1.0
        rhs = np.where(held, 0.0, g)
        L, y, x = np.empty((16, 16)), np.empty(16), np.empty(16)
        assert kernels._arrow_solve(H, S, held, mu, exact, rhs, L, y, x)
        np.testing.assert_allclose(x, np.linalg.solve(A, rhs), rtol=1e-8, atol=1e-12)
        # Not positive definite: refused, not solved.
        assert not kernels._arrow_solve(H, S, held, -1.0, exact, rhs, L, y, x)


def test_scipy_least_squares_finds_the_same_optimum() -> None:
    """An independent bounded solver (trust region, finite-difference Jacobian) from the same start."""
    rt = Retargeter(USER, weights=LEAST_SQUARES)
    poses = _smooth(5)
    ours = rt.solve(poses)
    targets, q_pref = rt.targets(poses), rt.preferred(poses)
    for i in range(5):
        fit = least_squares(
            lambda q: rt.residuals(q[None], targets[i : i + 1], q_pref[i : i + 1])[0][0],  # noqa: B023
            q_pref[i],
            bounds=(LOWER_LIMITS, UPPER_LIMITS),
            xtol=1e-12,
            ftol=1e-12,
        )
        cost = rt.model(ours.q_rad[i : i + 1], targets[i : i + 1], q_pref[i : i + 1])[0][0]
        assert cost <= fit.cost * (1 + 1e-6)
        np.testing.assert_allclose(ours.q_rad[i], fit.x, atol=1e-3)


def test_scipy_finds_the_same_huber_optimum() -> None:
    """An independent bounded minimiser (L-BFGS-B on the model's cost and gradient, which the
    test above checks against the residuals) from a nudged start: ours is as low, at the same joints."""
    rt = Retargeter(USER)
    poses = _poses(np.random.default_rng(13), 4)
    ours = rt.solve(poses)
    targets, q_pref = rt.targets(poses), rt.preferred(poses)
    for i in range(4):

        def cost(q: np.ndarray, i: int = i) -> tuple[float, np.ndarray]:
            c, g, _ = rt.model(q[None], targets[i : i + 1], q_pref[i : i + 1])
            return float(c[0]), g[0]

        fit = minimize(
            cost,
            np.clip(ours.q_rad[i] + 0.02, LOWER_LIMITS, UPPER_LIMITS),
            jac=True,
            method="L-BFGS-B",
            bounds=list(zip(LOWER_LIMITS, UPPER_LIMITS, strict=True)),
            options={"ftol": 1e-15, "gtol": 1e-12, "maxiter": 5000},
        )
        assert cost(ours.q_rad[i])[0] <= fit.fun * (1 + 1e-6)
        np.testing.assert_allclose(ours.q_rad[i], fit.x, atol=1e-2)


def test_scale_follows_the_hand_length() -> None:
    assert scale_for(UserProfile("u", hand_length_m=0.19)) == pytest.approx(1.47, abs=0.01)
    small, large = UserProfile("s", hand_length_m=0.15), UserProfile("l", hand_length_m=0.22)
    assert scale_for(small) / scale_for(large) == pytest.approx(0.22 / 0.15)


def test_the_joint_jacobian_predicts_the_solutions_change() -> None:
    """S from the implicit function theorem against re-solving a nudged pose (the force display's map)."""
    rt = Retargeter(USER)
    pose = _smooth(9)[4]
    q = rt.step(pose, HOME_POSE).q_rad
    S = rt.joint_jacobian(q, pose)
    eps = 1e-4
    for k in range(10):
        step = np.zeros(10)
        step[k] = eps
        dq = (rt.step(pose + step, q).q_rad - rt.step(pose - step, q).q_rad) / (2 * eps)
        np.testing.assert_allclose(S[:, k], dq, atol=0.05 * max(1.0, np.abs(dq).max()))


def test_bad_poses_name_the_problem() -> None:
    rt = Retargeter(USER)
    with pytest.raises(ConfigError, match="shape"):
        rt.solve(np.zeros((3, 9)))
    with pytest.raises(ConfigError, match="pose 1"):
        rt.solve(np.array([np.zeros(10), [np.nan] * 10]))
    with pytest.raises(ConfigError, match="10 finite"):
        rt.step(np.full(10, np.inf))
    assert len(HUMAN_POSE_COLUMNS) == 10
    np.testing.assert_allclose(human_pose(np.ones((3, 3)), 0.2), [1.0] * 9 + [0.2])
