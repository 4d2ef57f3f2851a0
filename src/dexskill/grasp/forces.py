"""Internal-force optimisation: choose c = c_p + N f_int inside the friction limits.

After Kerr & Roth, as seed 000 §3.2 uses it (eqs. 17–22). `ForceOptimizer`
keeps one solver instance alive and updates it from sample to sample, which
is what a time-varying grasp G(t) needs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexskill.core.config import MAX_MAGNITUDE
from dexskill.core.errors import ConfigError
from dexskill.grasp.backends import BACKENDS, Backend, SolveStatus, backend_for
from dexskill.grasp.contact import Contact
from dexskill.grasp.grip_transform import null_space_basis
from dexskill.grasp.limits import ContactLimits, friction_margin
from dexskill.grasp.problem import MAX_FACETS, LinearForm, Method, Objective, assemble
from dexskill.grasp.wrench import wrench_matrix

MAX_W_ENTRY = 10 * MAX_MAGNITUDE
"""Largest |W| entry accepted: unit directions, and moment arms of contacts within 1e6 m."""


@dataclass(frozen=True, eq=False)
class ForceSolution:
    """The optimal contact intensities for one grasp, or why there are none.

    It tests as true only when optimal. ``c`` is ``None`` unless optimal:
    a grasp that cannot hold its load never yields a vector.

    Attributes:
        status: the solver's verdict.
        method, objective: what was solved.
        W: contact wrench matrix, shape (6, n).
        wrench: external wrench f on the object [N, N·m], shape (6,).
        limits: the friction and force limits that applied.
        c: contact intensities [N, N·m for torsion], shape (n,), or None.
        objective_value: total normal force [N] (min-normal) or the margin t [N]
            (max-margin); NaN unless optimal.
    """

    status: SolveStatus
    method: Method
    objective: Objective
    W: NDArray[np.float64]
    wrench: NDArray[np.float64]
    limits: ContactLimits
    c: NDArray[np.float64] | None
    objective_value: float

    def __bool__(self) -> bool:
        return self.status is SolveStatus.OPTIMAL

    @cached_property
    def total_normal(self) -> float:
        """Sum of the normal intensities [N]; NaN unless optimal."""
        if self.c is None:
            return float("nan")
        return float(self.c[self.limits.normal_index()].sum())

    @cached_property
    def residual(self) -> float:
        """Equilibrium residual ``max |W c + f|`` [N or N·m]; NaN unless optimal."""
        if self.c is None:
            return float("nan")
        return float(np.max(np.abs(self.W @ self.c + self.wrench)))

    @cached_property
    def friction_margin(self) -> NDArray[np.float64]:
        """Per-contact distance to the exact friction cone [N], shape (m,); see `friction_margin`."""
        if self.c is None:
            return np.full(self.limits.n_contacts, np.nan)
        return friction_margin(self.c, self.limits)

    @cached_property
    def f_int(self) -> NDArray[np.float64] | None:
        """Internal-force magnitudes ``Nᵀ c`` (eq. 6), shape (n - rank W,); None unless optimal."""
        if self.c is None:
            return None
        return null_space_basis(self.W).T @ self.c


class ForceOptimizer:
    """A reusable internal-force solver.

    The first `solve` builds the solver; later ones with the same structure
    (contact models, which contacts slide, which have a force ceiling) update
    the existing instance: HiGHS re-solves from its last basis, Clarabel
    reuses its factorisation pattern. A structural change rebuilds it.

    Args:
        method: `Method.LP` (HiGHS, linearised cones) or `Method.SOCP`
            (Clarabel, exact cones); the solver is the method's entry in `BACKENDS`.
        objective: `Objective.MIN_NORMAL` or `Objective.MAX_MARGIN`.
        facets: LP only: ``None`` for the paper's per-axis bounds
            ``|c_t| <= mu c_n`` (eqs. 19–22), or K in [3, `MAX_FACETS`] for a
            polytope inscribed in each cone (conservative; see `friction_rows`).
    """

    def __init__(
        self,
        method: Method = Method.LP,
        objective: Objective = Objective.MIN_NORMAL,
        *,
        facets: int | None = None,
    ) -> None:
        if not isinstance(method, Method) or method not in BACKENDS:
            allowed = ", ".join(m.value for m in BACKENDS)
            raise ConfigError(f"method: unknown {method!r}; allowed: {allowed}")
        if not isinstance(objective, Objective):
            raise ConfigError(f"objective: unknown {objective!r}; allowed: min-normal, max-margin")
        if facets is not None:
            if method is not Method.LP:
                raise ConfigError("facets: applies to method 'lp' only (socp uses exact cones)")
            if isinstance(facets, bool) or not isinstance(facets, int) or not 3 <= facets <= MAX_FACETS:
                raise ConfigError(f"facets: must be an integer in [3, {MAX_FACETS}], got {facets!r}")
        self.method = method
        self.objective = objective
        self.facets = facets
        self._backend: Backend | None = None
        self._key: tuple[object, ...] | None = None
        self._template: LinearForm | None = None
        self._values_key: tuple[object, ...] | None = None
        self._limits: ContactLimits | None = None
        self.n_builds = 0
        """How many times a solver instance was built (the rest were updates)."""

    def _form(self, W: NDArray[np.float64], f: NDArray[np.float64], limits: ContactLimits) -> LinearForm:
        """The problem for this sample: the cached one with new W and f when the limits are unchanged."""
        values_key = (
            None
            if limits is self._limits
            else (
                limits.structure_key(),
                limits.mu.tobytes(),
                limits.torsion_mu.tobytes(),
                limits.min_normal.tobytes(),
                limits.max_normal.tobytes(),
                limits.slip.tobytes(),
            )
        )
        if self._template is None or (limits is not self._limits and values_key != self._values_key):
            self._template = assemble(
                W, f, limits, method=self.method, objective=self.objective, facets=self.facets
            )
            self._values_key = values_key
            self._limits = limits
        else:
            # Equilibrium is always the first six rows over the first n columns.
            form = self._template
            form.A[:6, : W.shape[1]] = W
            form.row_lo[:6] = form.row_hi[:6] = -f
        return self._template

    def solve(self, contacts: Sequence[Contact], wrench: ArrayLike) -> ForceSolution:
        """Optimal intensities for contacts holding an object under external wrench f.

        Args:
            contacts: the contacts, object frame.
            wrench: external wrench f on the object [N, N·m], shape (6,).

        Returns:
            The solution; its ``c`` is None unless the status is optimal.

        Raises:
            ConfigError: no contacts, an entry that is not a `Contact`, or a bad wrench.
        """
        if len(contacts) == 0:
            raise ConfigError("contacts: need at least one contact")
        for i, contact in enumerate(contacts):
            if not isinstance(contact, Contact):
                raise ConfigError(f"contacts[{i}]: expected a Contact, got {type(contact).__name__}")
        return self.solve_matrix(wrench_matrix(contacts), wrench, ContactLimits.from_contacts(contacts))

    def solve_matrix(self, W: ArrayLike, wrench: ArrayLike, limits: ContactLimits) -> ForceSolution:
        """As `solve`, with W (6 x n) already built and the limits given separately.

        Args:
            W: contact wrench matrix, shape (6, n), entries within ±`MAX_W_ENTRY`.
            wrench: external wrench f on the object [N, N·m], shape (6,).
            limits: friction, normal bounds and slip of the contacts.

        Returns:
            The solution; its ``c`` is None unless the status is optimal.

        Raises:
            ConfigError: limits that are not `ContactLimits`, or W or the wrench of
                the wrong shape or out of range.
            GraspError: the solver rejects the problem data.
        """
        if not isinstance(limits, ContactLimits):
            raise ConfigError(f"limits: expected ContactLimits, got {type(limits).__name__}")
        W = _array(W, "W")
        f = _array(wrench, "wrench")
        # Negated so that NaN fails too; HiGHS would read |x| >= 1e20 as infinite and refuse it.
        if f.shape != (6,) or not np.all(np.abs(f) <= MAX_MAGNITUDE):
            raise ConfigError(
                f"wrench: expected 6 finite numbers within ±{MAX_MAGNITUDE:g} [N, N·m], got {f.tolist()}"
            )
        if W.shape != (6, limits.n_wrenches) or not np.all(np.abs(W) <= MAX_W_ENTRY):
            raise ConfigError(
                f"W: expected a (6, {limits.n_wrenches}) matrix of finite entries within ±{MAX_W_ENTRY:g}, "
                f"got shape {W.shape}"
            )
        form = self._form(W, f, limits)
        key = limits.structure_key()
        if self._backend is None or key != self._key:
            self._backend = backend_for(self.method)(form)
            self._key = key
            self.n_builds += 1
        else:
            self._backend.update(form)
        raw = self._backend.solve()
        n = W.shape[1]
        c = None if raw.x is None else raw.x[:n]
        # The solvers minimise cost·x: Σ c_n for min-normal, −t for max-margin.
        value = -raw.objective if self.objective is Objective.MAX_MARGIN else raw.objective
        return ForceSolution(
            status=raw.status,
            method=self.method,
            objective=self.objective,
            W=W,
            wrench=f,
            limits=limits,
            c=c,
            objective_value=value,
        )


def _array(value: ArrayLike, name: str) -> NDArray[np.float64]:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}: expected an array of numbers, got {value!r:.60}") from None


def optimize_forces(
    contacts: Sequence[Contact],
    wrench: ArrayLike,
    *,
    method: Method = Method.LP,
    objective: Objective = Objective.MIN_NORMAL,
    facets: int | None = None,
) -> ForceSolution:
    """One-off internal-force optimisation; use `ForceOptimizer` in a loop.

    Args:
        contacts: the contacts, object frame.
        wrench: external wrench f on the object [N, N·m], shape (6,).
        method: LP (HiGHS) or SOCP (Clarabel).
        objective: minimum total normal force, or maximum margin.
        facets: None for the paper's friction box, or K for an inscribed polytope (LP).

    Returns:
        The solution; its ``c`` is None unless the status is optimal.

    Raises:
        ConfigError: a bad contact list, wrench or option.
    """
    return ForceOptimizer(method, objective, facets=facets).solve(contacts, wrench)
