"""The back-end registry: every method has one back end, and every back end keeps the same contract.

The contract is checked on the `LinearForm` itself, not through `ForceOptimizer`,
so a new back end registered for a new method is held to it by this file alone.
"""

from __future__ import annotations

import numpy as np
import pytest

from dexskill.core import ConfigError
from dexskill.grasp import (
    BACKENDS,
    Contact,
    ContactLimits,
    ForceOptimizer,
    Method,
    Objective,
    RawSolution,
    SolveStatus,
    backend_for,
    register_backend,
    wrench_matrix,
)
from dexskill.grasp import backends as backends_module
from dexskill.grasp.problem import LinearForm, assemble
from tests.grasp.registered import EVERY_BACKEND

GRAVITY_1N = np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0])


def _sphere(mu: float = 0.5, max_normal: float | None = None) -> list[Contact]:
    r = 0.04
    points = np.array([[r, 0, 0], [-r, 0, 0], [0, r, 0], [0, -r, 0]])
    return [Contact(position=p, normal=-p / r, mu=mu, min_normal=0.1, max_normal=max_normal) for p in points]


def _form(
    method: Method,
    contacts: list[Contact],
    wrench: np.ndarray = GRAVITY_1N,
    objective: Objective = Objective.MIN_NORMAL,
) -> LinearForm:
    return assemble(
        wrench_matrix(contacts),
        wrench,
        ContactLimits.from_contacts(contacts),
        method=method,
        objective=objective,
        facets=None,
    )


def _check_inside(form: LinearForm, x: np.ndarray, tol: float) -> None:
    """x satisfies every row, bound and cone of the form it solved."""
    ax = form.A @ x
    assert np.all(ax >= form.row_lo - tol) and np.all(ax <= form.row_hi + tol)
    assert np.all(x >= form.col_lo - tol) and np.all(x <= form.col_hi + tol)
    for start, stop in form.soc_blocks:
        s = -ax[start:stop]
        assert np.linalg.norm(s[1:]) <= s[0] + tol


def test_every_method_has_exactly_one_back_end() -> None:
    assert set(BACKENDS) == set(Method)
    assert len(set(BACKENDS.values())) == len(Method)
    for method in Method:
        assert backend_for(method) is BACKENDS[method]


@pytest.mark.parametrize("method", EVERY_BACKEND)
def test_every_back_end_keeps_the_contract(method: Method) -> None:
    factory = BACKENDS[method]
    tol = 1e-6 if method is Method.SOCP else 1e-9

    # Optimal: a solution inside the form, its objective cost · x.
    form = _form(method, _sphere())
    backend = factory(form)
    raw = backend.solve()
    assert isinstance(raw, RawSolution) and raw.status is SolveStatus.OPTIMAL
    assert raw.x is not None and raw.x.shape == (form.A.shape[1],)
    _check_inside(form, raw.x, tol)
    assert raw.objective == pytest.approx(float(form.cost @ raw.x), abs=tol)

    # An update with new values (twice the load) answers as a new instance built from them.
    heavier = _form(method, _sphere(), 2.0 * GRAVITY_1N)
    backend.update(heavier)
    hot, cold = backend.solve(), factory(heavier).solve()
    assert hot.status is cold.status is SolveStatus.OPTIMAL
    assert hot.x is not None and cold.x is not None
    _check_inside(heavier, hot.x, tol)
    assert hot.objective == pytest.approx(cold.objective, abs=10 * tol)
    assert hot.objective == pytest.approx(2.0 * raw.objective, abs=10 * tol)

    # No friction cannot lift a sphere held by horizontal normals: a status, no vector.
    infeasible = factory(_form(method, _sphere(mu=0.0))).solve()
    assert infeasible.status is SolveStatus.INFEASIBLE
    assert infeasible.x is None and np.isnan(infeasible.objective)

    # Max-margin with no force ceiling improves without end.
    unbounded = factory(_form(method, _sphere(), objective=Objective.MAX_MARGIN)).solve()
    assert unbounded.status is SolveStatus.UNBOUNDED and unbounded.x is None


def test_the_optimizer_builds_the_registered_back_end(monkeypatch: pytest.MonkeyPatch) -> None:
    built: list[LinearForm] = []
    real = BACKENDS[Method.LP]

    def spy(form: LinearForm) -> object:
        built.append(form)
        return real(form)

    monkeypatch.setitem(backends_module._BACKENDS, Method.LP, spy)
    optimizer = ForceOptimizer(Method.LP)
    assert optimizer.solve(_sphere(), GRAVITY_1N)
    assert optimizer.solve(_sphere(), 2.0 * GRAVITY_1N)
    assert len(built) == 1  # built once, then updated in place


def test_a_method_has_one_back_end() -> None:
    with pytest.raises(ConfigError, match="'lp' already has the back end HighsBackend"):
        register_backend(Method.LP)(BACKENDS[Method.SOCP])
    assert BACKENDS[Method.LP].__name__ == "HighsBackend"


def test_the_registry_refuses_what_is_not_a_method() -> None:
    with pytest.raises(ConfigError, match="expected a Method"):
        register_backend("lp")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="allowed: lp, socp"):
        backend_for("qp")  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        BACKENDS[Method.LP] = BACKENDS[Method.SOCP]  # type: ignore[index]


def test_a_method_without_a_back_end_is_refused_by_the_optimizer(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delitem(backends_module._BACKENDS, Method.SOCP)
    with pytest.raises(ConfigError, match=r"unknown <Method.SOCP: 'socp'>; allowed: lp$"):
        ForceOptimizer(Method.SOCP)
