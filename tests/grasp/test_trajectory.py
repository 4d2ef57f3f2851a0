"""Time-varying grasps: one solver reused over the samples, same answers as fresh solves."""

import numpy as np

from dexskill.grasp import (
    Contact,
    ContactLimits,
    ForceOptimizer,
    GripTransform,
    Method,
    SolveStatus,
    solve_trajectory,
    wrench_matrix,
)


def _rolling_grasp(t: np.ndarray) -> tuple[np.ndarray, list[list[Contact]]]:
    """Four fingers on a sphere whose contacts drift around the equator."""
    r = 0.04
    grasps = []
    for tk in t:
        angles = np.array([0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi]) + 0.3 * np.sin(tk)
        points = np.stack([r * np.cos(angles), r * np.sin(angles), np.full(4, 0.005 * tk)], axis=1)
        grasps.append(
            [Contact(position=p, normal=-p / np.linalg.norm(p), mu=0.6, min_normal=0.1) for p in points]
        )
    return np.stack([wrench_matrix(g) for g in grasps]), grasps


def test_trajectory_matches_sample_by_sample_solves() -> None:
    t = np.linspace(0.0, 3.0, 40)
    W, grasps = _rolling_grasp(t)
    f = np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0])
    limits = ContactLimits.from_contacts(grasps[0])
    for method in Method:
        tr = solve_trajectory(t, W, f, limits, method=method)
        assert tr.all_optimal and tr.n_builds == 1
        assert tr.residual.max() <= 1e-9
        for k in (0, 17, 39):
            fresh = ForceOptimizer(method).solve(grasps[k], f)
            assert abs(fresh.total_normal - tr.total_normal[k]) <= 1e-7
            g = GripTransform.from_wrench_matrix(W[k])
            assert np.allclose(tr.G[k], g.G, atol=1e-9)
            # f_int is N(t)ᵀ c(t): it reproduces c with the particular solution
            assert np.allclose(g.particular(f) + tr.N[k] @ tr.f_int[k], tr.c[k], atol=1e-8)


def test_infeasible_samples_are_flagged_not_filled() -> None:
    t = np.array([0.0, 1.0, 2.0])
    W, grasps = _rolling_grasp(t)
    f = np.array([[0.0, 0.0, -1.0, 0, 0, 0], [0.0, 0.0, -50.0, 0, 0, 0], [0.0, 0.0, -1.0, 0, 0, 0]])
    capped = [
        Contact(position=c.position, normal=c.normal, mu=0.6, min_normal=0.1, max_normal=5.0)
        for c in grasps[0]
    ]
    tr = solve_trajectory(t, W, f, ContactLimits.from_contacts(capped))
    assert tr.status == (SolveStatus.OPTIMAL, SolveStatus.INFEASIBLE, SolveStatus.OPTIMAL)
    assert np.all(np.isnan(tr.c[1])) and np.isnan(tr.total_normal[1])
    assert np.isfinite(tr.total_normal[[0, 2]]).all()
