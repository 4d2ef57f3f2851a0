"""The three forms of a friction cone bound the same set: μ = 0 soft fingers, and LP against SOCP.

A soft finger with μ = 0 has the segment ``c_t = 0``, ``|tau| <= torsion_mu c_n``
for a cone. Written as the elliptic SOCP cone scaled by μ it used to lose its
torsion bound (1 N total where the LP said 25 N); these tests hold both
methods to it, and to the order the forms must keep: the paper's box
contains the exact cone, which contains the inscribed polytope.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings

from dexskill.grasp import (
    Contact,
    ContactModel,
    ForceOptimizer,
    ForceSolution,
    Method,
    Objective,
    SolveStatus,
    optimize_forces,
)
from dexskill.grasp.problem import sphere_directions
from tests.grasp.registered import EVERY_BACKEND
from tests.helpers import seeds

TORSION_MU_M = 0.004
TWIST_NM = 0.1
FACETS = 16
EVERY_FORM = [pytest.param(*p.values, None, id=p.id) for p in EVERY_BACKEND] + [
    pytest.param(Method.LP, FACETS, id=f"lp-{FACETS}-facets")
]
"""(method, facets): every registered back end on its own cone form, and the LP's inscribed polytope."""


def _is_box(method: Method, facets: int | None) -> bool:
    """The paper's per-axis box: the LP without facets."""
    return method is Method.LP and facets is None


def _pinch(*, mu: float, max_normal: float | None = None) -> list[Contact]:
    """Two antipodal soft fingers along x, 3 cm out, each pressing at least 0.5 N."""
    return [
        Contact(
            position=[s * 0.03, 0.0, 0.0],
            normal=[-s, 0.0, 0.0],
            model=ContactModel.SOFT_FINGER,
            mu=mu,
            torsion_mu=TORSION_MU_M,
            min_normal=0.5,
            max_normal=max_normal,
        )
        for s in (1.0, -1.0)
    ]


def _check_limits(sol: ForceSolution, *, tol: float, box: bool = False) -> None:
    """Equilibrium W c = -f, every normal >= f0, friction inside the cone's form, |tau| <= torsion_mu c_n.

    The paper's box (LP without facets) bounds each tangential axis by mu c_n;
    the polytope and the SOCP keep the whole tangential force in the round cone.
    """
    assert sol.c is not None
    assert sol.residual <= 1e-8
    limits = sol.limits
    for j, (model, sl) in enumerate(zip(limits.models, limits.slices(), strict=True)):
        cj = sol.c[sl]
        tol_j = tol * max(1.0, cj[0])  # the solvers' tolerances are relative to the forces
        assert cj[0] >= limits.min_normal[j] - tol
        if model is ContactModel.SOFT_FINGER:
            assert abs(cj[3]) <= limits.torsion_mu[j] * cj[0] + tol_j
        if model.has_friction:
            tangential = np.max(np.abs(cj[1:3])) if box else np.linalg.norm(cj[1:3])
            assert tangential <= limits.mu[j] * cj[0] + tol_j


@pytest.mark.parametrize(("method", "facets"), EVERY_FORM)
def test_mu_zero_soft_fingers_answer_a_twist_by_torsion_in_every_form(
    method: Method, facets: int | None
) -> None:
    """Only torsion resists the twist: each finger needs c_n = twist / (2 torsion_mu) = 12.5 N."""
    f = np.array([0.0, 0.0, 0.0, TWIST_NM, 0.0, 0.0])
    expected = TWIST_NM / TORSION_MU_M  # 25 N in total
    sol = optimize_forces(_pinch(mu=0.0), f, method=method, facets=facets)
    assert sol.status is SolveStatus.OPTIMAL
    assert sol.total_normal == pytest.approx(expected, rel=1e-6)
    _check_limits(sol, tol=1e-6, box=_is_box(method, facets))
    assert sol.c is not None
    assert np.allclose(sol.c[[1, 2, 5, 6]], 0.0, atol=1e-9)  # no friction, no tangential force
    assert np.allclose(np.abs(sol.c[[3, 7]]), TORSION_MU_M * sol.c[[0, 4]], rtol=1e-6)
    assert np.allclose(sol.friction_margin, 0.0, atol=1e-6)  # every force on its segment


@pytest.mark.parametrize(("method", "facets"), EVERY_FORM)
def test_mu_zero_soft_fingers_too_weak_for_the_twist_are_infeasible_in_every_form(
    method: Method, facets: int | None
) -> None:
    f = np.array([0.0, 0.0, 0.0, TWIST_NM, 0.0, 0.0])
    sol = optimize_forces(_pinch(mu=0.0, max_normal=10.0), f, method=method, facets=facets)  # 12.5 N needed
    assert sol.status is SolveStatus.INFEASIBLE
    assert sol.c is None


@pytest.mark.parametrize("method", EVERY_BACKEND)
def test_mu_zero_soft_fingers_max_margin_is_zero_and_keeps_the_torsion_bound(method: Method) -> None:
    """With μ = 0 every force is on the cone's boundary: the best margin is 0 on every back end."""
    f = np.array([0.0, 0.0, 0.0, TWIST_NM, 0.0, 0.0])
    sol = optimize_forces(_pinch(mu=0.0, max_normal=30.0), f, method=method, objective=Objective.MAX_MARGIN)
    assert sol.status is SolveStatus.OPTIMAL
    assert sol.objective_value == pytest.approx(0.0, abs=1e-6)
    _check_limits(sol, tol=1e-6)


def _random_grasp(
    rng: np.random.Generator, *, mus: tuple[float, ...] | None = None, count: tuple[int, int] = (3, 7)
) -> tuple[list[Contact], np.ndarray]:
    """Contacts on a 5 cm sphere, point or soft, μ drawn from ``mus`` (default {0, 0.01, [0.3, 1]})."""
    contacts = []
    for _ in range(int(rng.integers(*count))):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        model = (ContactModel.POINT_FRICTION, ContactModel.SOFT_FINGER)[int(rng.integers(2))]
        choices = (0.0, 0.01, float(rng.uniform(0.3, 1.0))) if mus is None else mus
        contacts.append(
            Contact(
                position=0.05 * direction,
                normal=-direction,
                model=model,
                mu=choices[int(rng.integers(len(choices)))],
                torsion_mu=0.005 if model is ContactModel.SOFT_FINGER else 0.0,
                min_normal=0.05,
            )
        )
    f = np.concatenate([rng.normal(size=3), 0.02 * rng.normal(size=3)])
    return contacts, f


def _shrunk(contact: Contact) -> Contact:
    """The exact cone scaled to fit inside the `FACETS` polytope (unchanged where the forms coincide)."""
    if contact.mu == 0.0:
        return contact  # the box, the polytope and the cone are one segment (or ray)
    if contact.model is ContactModel.POINT_FRICTION:
        return Contact(
            contact.position,
            contact.normal,
            mu=contact.mu * np.cos(np.pi / FACETS),
            min_normal=contact.min_normal,
        )
    _, ratio = sphere_directions(FACETS)
    return Contact(
        contact.position,
        contact.normal,
        model=ContactModel.SOFT_FINGER,
        mu=contact.mu * ratio,
        torsion_mu=contact.torsion_mu * ratio,
        min_normal=contact.min_normal,
    )


@settings(max_examples=40, deadline=None)
@given(seeds)
def test_box_contains_cone_contains_polytope_for_any_mu(seed: int) -> None:
    """Box ⊇ exact cone ⊇ inscribed polytope ⊇ shrunk cone: verdicts and optima must nest alike."""
    rng = np.random.default_rng(seed)
    contacts, f = _random_grasp(rng)
    box = optimize_forces(contacts, f, method=Method.LP)
    polytope = optimize_forces(contacts, f, method=Method.LP, facets=FACETS)
    exact = optimize_forces(contacts, f, method=Method.SOCP)
    inner = optimize_forces([_shrunk(c) for c in contacts], f, method=Method.SOCP)
    for sol in (box, polytope, exact, inner):
        assert sol.status in (SolveStatus.OPTIMAL, SolveStatus.INFEASIBLE)
        if sol:
            _check_limits(sol, tol=1e-6 if sol.method is Method.SOCP else 1e-7, box=sol is box)
    if polytope:
        assert exact and box
    if inner:
        assert polytope
    if not box:
        assert not exact and not polytope
    tol = 1e-6 * max(1.0, box.total_normal if box else 1.0)
    if exact:
        assert box.total_normal <= exact.total_normal + tol
        assert np.all(exact.friction_margin >= -1e-6)
    if polytope:
        assert exact.total_normal <= polytope.total_normal + tol
        assert np.all(polytope.friction_margin >= -1e-9)  # inscribed: inside the exact cone
    if inner:
        assert polytope.total_normal <= inner.total_normal + tol


@settings(max_examples=30, deadline=None)
@given(seeds)
def test_without_friction_every_form_is_the_same_problem(seed: int) -> None:
    """μ = 0 everywhere: box, polytope and SOCP are one feasible set, so verdicts and optima agree."""
    rng = np.random.default_rng(seed)
    contacts, f = _random_grasp(rng, mus=(0.0,), count=(6, 11))
    box = optimize_forces(contacts, f, method=Method.LP)
    polytope = optimize_forces(contacts, f, method=Method.LP, facets=FACETS)
    exact = optimize_forces(contacts, f, method=Method.SOCP)
    assert box.status is polytope.status is exact.status
    assert box.status in (SolveStatus.OPTIMAL, SolveStatus.INFEASIBLE)
    if box:
        for sol in (box, polytope, exact):
            _check_limits(sol, tol=1e-6 if sol.method is Method.SOCP else 1e-7)
        assert polytope.total_normal == pytest.approx(box.total_normal, rel=1e-7, abs=1e-9)
        assert exact.total_normal == pytest.approx(box.total_normal, rel=1e-6, abs=1e-8)


@pytest.mark.parametrize(("method", "facets"), EVERY_FORM)
def test_a_reused_optimizer_follows_mu_to_zero_and_back(method: Method, facets: int | None) -> None:
    """μ = 0 changes a soft finger's rows (segment, not cone): the optimizer must rebuild, not patch."""
    f = np.array([0.0, 0.0, -1.0, TWIST_NM, 0.0, 0.0])
    optimizer = ForceOptimizer(method, facets=facets)
    for mu in (0.8, 0.0, 0.8, 0.0):
        contacts = _pinch(mu=mu)
        hot = optimizer.solve(contacts, f)
        cold = optimize_forces(contacts, f, method=method, facets=facets)
        assert hot.status is cold.status
        if cold:
            assert hot.total_normal == pytest.approx(cold.total_normal, rel=1e-7)
            _check_limits(hot, tol=1e-6, box=_is_box(method, facets))
    assert optimizer.n_builds == 4
