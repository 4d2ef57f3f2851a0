"""Internal-force optimisation (eqs. 17–22), on every registered back end unless a test is about one form."""

import numpy as np
import pytest
from hypothesis import given, settings
from scipy.optimize import linprog

from dexskill.core import ConfigError
from dexskill.grasp import (
    Contact,
    ContactLimits,
    ContactModel,
    ForceOptimizer,
    Method,
    Objective,
    SolveStatus,
    optimize_forces,
    wrench_matrix,
)
from tests.grasp.registered import EVERY_BACKEND
from tests.helpers import random_contacts, seeds, soft_pinch

GRAVITY_1N = np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0])


def _sphere(mu: float = 0.5, f0: float = 0.1, r: float = 0.04) -> list[Contact]:
    points = np.array([[r, 0, 0], [-r, 0, 0], [0, r, 0], [0, -r, 0]])
    return [Contact(position=p, normal=-p / r, mu=mu, min_normal=f0) for p in points]


def _check_feasible(sol, *, tol: float = 1e-9) -> None:  # type: ignore[no-untyped-def]
    assert sol.status is SolveStatus.OPTIMAL
    assert sol.residual <= tol
    normals = sol.c[sol.limits.normal_index()]
    assert np.all(normals >= sol.limits.min_normal - tol)


@pytest.mark.parametrize("method", EVERY_BACKEND)
def test_sphere_holds_its_weight_at_the_friction_limit(method: Method) -> None:
    """Horizontal normals: only friction lifts, so Σ c_n = mg / μ exactly."""
    sol = optimize_forces(_sphere(), GRAVITY_1N, method=method)
    _check_feasible(sol)
    assert sol.total_normal == pytest.approx(2.0, abs=1e-7)
    assert np.allclose(sol.friction_margin, 0.0, atol=1e-7)  # every contact on its cone
    assert sol.f_int is not None and sol.f_int.shape == (6,)
    assert bool(sol)


def _lp_reference(contacts: list[Contact], f: np.ndarray) -> float:
    """Min total normal with the paper's per-axis bounds, written independently for scipy."""
    W = wrench_matrix(contacts)
    n = W.shape[1]
    rows, cost, bounds = [], np.zeros(n), [(None, None)] * n
    col = 0
    for c in contacts:
        cost[col] = 1.0
        bounds[col] = (c.min_normal, c.max_normal)
        for k in range(1, c.n_wrenches):
            coef = c.mu if k < 3 else c.torsion_mu
            for sign in (1.0, -1.0):
                row = np.zeros(n)
                row[col + k], row[col] = sign, -coef
                rows.append(row)
        col += c.n_wrenches
    res = linprog(cost, A_ub=np.array(rows), b_ub=np.zeros(len(rows)), A_eq=W, b_eq=-f, bounds=bounds)
    return float(res.fun) if res.status == 0 else float("nan")


@settings(max_examples=40, deadline=None)
@given(seeds)
def test_lp_optimum_matches_an_independent_solver(seed: int) -> None:
    rng = np.random.default_rng(seed)
    contacts = random_contacts(rng, int(rng.integers(3, 7)), min_normal=0.1)
    f = np.concatenate([rng.normal(size=3), 0.02 * rng.normal(size=3)])
    sol = optimize_forces(contacts, f)
    reference = _lp_reference(contacts, f)
    if np.isnan(reference):
        assert sol.status is SolveStatus.INFEASIBLE
        assert sol.c is None
        return
    _check_feasible(sol)
    assert sol.total_normal == pytest.approx(reference, rel=1e-7, abs=1e-9)


@settings(max_examples=30, deadline=None)
@given(seeds)
def test_many_facets_lp_and_socp_agree_within_the_inscribed_factor(seed: int) -> None:
    """socp(μ) <= lp_K(μ) <= socp(μ cos(π/K)): the K-pyramid lies between the two cones."""
    rng = np.random.default_rng(seed)
    count = int(rng.integers(3, 7))
    contacts = random_contacts(rng, count, models=(ContactModel.POINT_FRICTION,), min_normal=0.05)
    f = np.concatenate([rng.normal(size=3), 0.02 * rng.normal(size=3)])
    K = 32
    shrink = np.cos(np.pi / K)
    inner = [
        Contact(position=c.position, normal=c.normal, mu=c.mu * shrink, min_normal=c.min_normal)
        for c in contacts
    ]
    exact = optimize_forces(contacts, f, method=Method.SOCP)
    pyramid = optimize_forces(contacts, f, facets=K)
    exact_inner = optimize_forces(inner, f, method=Method.SOCP)
    if not exact_inner:
        return  # too close to infeasible for the sandwich to say anything
    assert exact and pyramid
    tol = 1e-6 * max(1.0, exact.total_normal)
    assert exact.total_normal <= pyramid.total_normal + tol
    assert pyramid.total_normal <= exact_inner.total_normal + tol
    assert np.all(exact.friction_margin >= -1e-6)
    assert np.all(pyramid.friction_margin >= -1e-9)  # inscribed: inside the exact cone


@pytest.mark.parametrize("method", EVERY_BACKEND)
def test_parallel_normals_cannot_hold_the_load(method: Method) -> None:
    """All fingers push along +x: nothing balances their net push, so infeasible."""
    contacts = [
        Contact(position=[-0.03, y, z], normal=[1, 0, 0], mu=0.5, min_normal=0.1)
        for y, z in ((0.01, 0.0), (-0.01, 0.01), (0.0, -0.01))
    ]
    sol = optimize_forces(contacts, GRAVITY_1N, method=method)
    assert sol.status is SolveStatus.INFEASIBLE
    assert sol.c is None and sol.f_int is None
    assert not sol
    assert np.isnan(sol.total_normal)


@pytest.mark.parametrize("method", EVERY_BACKEND)
def test_max_margin_without_a_ceiling_is_unbounded(method: Method) -> None:
    sol = optimize_forces(_sphere(), GRAVITY_1N, method=method, objective=Objective.MAX_MARGIN)
    assert sol.status is SolveStatus.UNBOUNDED
    assert sol.c is None


def test_max_margin_lp_matches_an_independent_formulation() -> None:
    """Kerr & Roth: maximise t with μ c_n - |c_t| >= t, c_n - f0 >= t, f_max - c_n >= t."""
    contacts = [
        Contact(position=c.position, normal=c.normal, mu=0.5, min_normal=0.1, max_normal=10.0)
        for c in _sphere()
    ]
    sol = optimize_forces(contacts, GRAVITY_1N, objective=Objective.MAX_MARGIN)
    _check_feasible(sol)
    t = sol.objective_value
    W = wrench_matrix(contacts)
    n = W.shape[1]
    rows = []
    for j in range(4):
        for k in (1, 2):
            for sign in (1.0, -1.0):
                row = np.zeros(n + 1)
                row[3 * j + k], row[3 * j], row[n] = sign, -0.5, 1.0
                rows.append(row)
        low = np.zeros(n + 1)
        low[3 * j], low[n] = -1.0, 1.0
        high = np.zeros(n + 1)
        high[3 * j], high[n] = 1.0, 1.0
        rows += [low, high]
    b = [0.0 if i % 6 < 4 else (-0.1 if i % 6 == 4 else 10.0) for i in range(24)]
    cost = np.zeros(n + 1)
    cost[n] = -1.0
    res = linprog(
        cost,
        A_ub=np.array(rows),
        b_ub=b,
        A_eq=np.hstack([W, np.zeros((6, 1))]),
        b_eq=-GRAVITY_1N,
        bounds=[(None, None)] * n + [(0, None)],
    )
    assert res.status == 0
    assert t == pytest.approx(-res.fun, rel=1e-8)
    c = sol.c
    for j in range(4):
        assert 0.5 * c[3 * j] - np.abs(c[3 * j + 1 : 3 * j + 3]).max() >= t - 1e-9
        assert c[3 * j] - 0.1 >= t - 1e-9 and 10.0 - c[3 * j] >= t - 1e-9
    socp = optimize_forces(contacts, GRAVITY_1N, method=Method.SOCP, objective=Objective.MAX_MARGIN)
    _check_feasible(socp, tol=1e-8)
    assert socp.objective_value <= t + 1e-7  # the exact cone is inside the paper's box


@pytest.mark.parametrize("method", EVERY_BACKEND)
def test_a_sliding_contact_sits_on_its_cone_opposite_the_slip(method: Method) -> None:
    slip = np.array([0.0, 0.6, 0.8])
    contacts = _sphere()
    first = contacts[0]
    contacts[0] = Contact(position=first.position, normal=first.normal, mu=0.5, min_normal=0.1, slip=slip)
    sol = optimize_forces(contacts, GRAVITY_1N, method=method)
    _check_feasible(sol, tol=1e-8)
    c_n = sol.c[0]
    force_t = sol.c[1] * contacts[0].t1 + sol.c[2] * contacts[0].t2
    assert np.allclose(force_t, -0.5 * c_n * contacts[0].slip, atol=1e-9)
    assert sol.friction_margin[0] == pytest.approx(0.0, abs=1e-8)


@pytest.mark.parametrize("method", EVERY_BACKEND)
def test_soft_fingers_resist_a_twist_through_torsion(method: Method) -> None:
    """A two-finger pinch twisted about its axis can only answer with torsion."""
    twist = 0.004  # N·m about x
    contacts = soft_pinch(min_normal=0.1)
    f = np.array([0.0, 0.0, -1.0, twist, 0.0, 0.0])
    sol = optimize_forces(contacts, f, method=method)
    _check_feasible(sol, tol=1e-8)
    tau = sol.c[[3, 7]]
    normal = sol.c[[0, 4]]
    assert np.all(np.abs(tau) <= 0.004 * normal + 1e-9)
    point = [Contact(position=c.position, normal=c.normal, mu=0.8, min_normal=0.1) for c in contacts]
    assert optimize_forces(point, f, method=method).status is SolveStatus.INFEASIBLE


@pytest.mark.parametrize("method", EVERY_BACKEND)
def test_reused_optimizer_equals_fresh_solves(method: Method) -> None:
    rng = np.random.default_rng(5)
    contacts = random_contacts(rng, 4, models=(ContactModel.POINT_FRICTION,), min_normal=0.1)
    limits = ContactLimits.from_contacts(contacts)
    optimizer = ForceOptimizer(method)
    for _ in range(25):
        moved = [
            Contact(
                position=c.position + 0.002 * rng.normal(size=3), normal=c.normal, mu=c.mu, min_normal=0.1
            )
            for c in contacts
        ]
        W = wrench_matrix(moved)
        f = GRAVITY_1N + np.concatenate([0.2 * rng.normal(size=3), np.zeros(3)])
        hot = optimizer.solve_matrix(W, f, limits)
        cold = ForceOptimizer(method).solve_matrix(W, f, limits)
        assert hot.status is cold.status
        if hot:
            assert hot.residual <= 1e-8
            assert hot.total_normal == pytest.approx(cold.total_normal, rel=1e-7)
    assert optimizer.n_builds == 1


def test_bad_optimizer_options() -> None:
    with pytest.raises(ConfigError, match="facets: applies to method 'lp' only"):
        ForceOptimizer(Method.SOCP, facets=8)
    with pytest.raises(ConfigError, match=r"facets: must be an integer in \[3, 64\], got 2"):
        ForceOptimizer(facets=2)
    with pytest.raises(ConfigError, match="wrench: expected 6 finite numbers"):
        optimize_forces(_sphere(), [0.0, np.nan, 0, 0, 0, 0])
