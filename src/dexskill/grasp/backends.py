"""Solver back ends, one per `Method`: HiGHS (LP) and Clarabel (SOCP), each kept alive between solves.

`BACKENDS` maps a method to its back end; `register_backend` fills it and
`backend_for` reads it. A back end is built once per problem structure and
updated in place (docs/grasp.md, reuse between solves). A solver without a
verdict is `SolveStatus.FAILED`; one that refuses its data raises `GraspError`.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import Enum
from types import MappingProxyType
from typing import Any, Protocol, TypeVar

import clarabel
import highspy
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from dexskill.core.errors import ConfigError, GraspError
from dexskill.grasp.problem import LinearForm, Method


class SolveStatus(Enum):
    """Outcome of an internal-force optimisation."""

    OPTIMAL = "optimal"
    INFEASIBLE = "infeasible"
    """No intensities balance the load inside the limits."""
    UNBOUNDED = "unbounded"
    """The objective can improve without end (max-margin with no force ceiling)."""
    FAILED = "failed"
    """The solver stopped without a verdict (numerical trouble, iteration limit)."""


@dataclass(frozen=True)
class RawSolution:
    """What a back end returns: its verdict, the unknowns ``x`` of the `LinearForm` (None unless
    optimal) and the objective ``cost · x`` (NaN unless optimal)."""

    status: SolveStatus
    x: NDArray[np.float64] | None
    objective: float


class Backend(Protocol):
    """A solver instance built from one `LinearForm` (``Backend(form)``) and updated in place.

    An update keeps the form's structure (`ContactLimits.structure_key`) and
    changes only its values, so a back end may start from its last solution.
    """

    def update(self, form: LinearForm) -> None:
        """Take the values of ``form``, which has the structure the back end was built for.

        Args:
            form: the problem with new values and the same `ContactLimits.structure_key`.

        Raises:
            GraspError: the solver rejects the new data.
        """
        ...

    def solve(self) -> RawSolution:
        """Solve the current form; an outcome without a solution is a status, not an error.

        Returns:
            The verdict, the unknowns x (None unless optimal) and the objective.

        Raises:
            GraspError: the solver rejects the problem data.
        """
        ...


BackendFactory = Callable[[LinearForm], Backend]
"""What builds a back end for a form: a `Backend` class."""

_F = TypeVar("_F", bound=BackendFactory)
_BACKENDS: dict[Method, BackendFactory] = {}
BACKENDS: Mapping[Method, BackendFactory] = MappingProxyType(_BACKENDS)
"""The back end of each `Method`, filled by `register_backend` (read-only)."""


def register_backend(method: Method) -> Callable[[_F], _F]:
    """Class decorator: the back end that solves ``method``'s forms.

    Args:
        method: the method whose `LinearForm` the back end solves; each method has one back end.

    Returns:
        The decorator, which records the class and returns it unchanged.

    Raises:
        ConfigError: ``method`` is not a `Method`, or already has a back end.
    """
    if not isinstance(method, Method):
        raise ConfigError(f"register_backend: expected a Method, got {method!r}")

    def register(factory: _F) -> _F:
        if method in _BACKENDS:
            raise ConfigError(
                f"register_backend: method {method.value!r} already has the back end "
                f"{getattr(_BACKENDS[method], '__name__', _BACKENDS[method])}"
            )
        _BACKENDS[method] = factory
        return factory

    return register


def backend_for(method: Method) -> BackendFactory:
    """The registered back end of ``method``.

    Args:
        method: the solver method.

    Returns:
        The back-end class, called as ``factory(form)``.

    Raises:
        ConfigError: no back end is registered for ``method``; the message lists those that are.
    """
    try:
        return _BACKENDS[method]
    except (KeyError, TypeError):
        allowed = ", ".join(m.value for m in _BACKENDS)
        raise ConfigError(f"method: no back end for {method!r}; allowed: {allowed}") from None


_highs_banner_shown = False


def new_highs() -> highspy.Highs:
    """A silent HiGHS instance.

    HiGHS prints its banner on stdout when the first instance of a process is
    created, before any option can be set; that would corrupt ``--json``
    output, so the first construction runs with file descriptor 1 sent to
    /dev/null.
    """
    global _highs_banner_shown
    if _highs_banner_shown:
        h = highspy.Highs()
    else:
        sys.stdout.flush()
        saved = os.dup(1)
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, 1)
            h = highspy.Highs()
        finally:
            os.dup2(saved, 1)
            os.close(saved)
            os.close(devnull)
        _highs_banner_shown = True
    for option, value in (("output_flag", False), ("presolve", "off"), ("solver", "simplex")):
        highs_check(h.setOptionValue(option, value), f"setOptionValue({option!r})")
    return h


def highs_check(status: Any, what: str) -> None:
    """Check the status of a HiGHS call (a warning passes).

    Args:
        status: what the call returned (a ``HighsStatus``).
        what: the call, named in the message (``"passModel"``).

    Raises:
        GraspError: the call reported an error.
    """
    if status == highspy.HighsStatus.kError:
        raise GraspError(
            f"HiGHS {what} failed: the solver rejected the problem data "
            "(a coefficient or bound out of its range, or inconsistent sizes)"
        )


@register_backend(Method.LP)
class HighsBackend:
    """The linearised problem on HiGHS's dual simplex."""

    def __init__(self, form: LinearForm) -> None:
        self._h = new_highs()
        lp = highspy.HighsLp()
        n_rows, n_cols = form.A.shape
        lp.num_col_, lp.num_row_ = n_cols, n_rows
        lp.col_cost_ = form.cost
        lp.col_lower_, lp.col_upper_ = form.col_lo, form.col_hi
        lp.row_lower_, lp.row_upper_ = form.row_lo, form.row_hi
        csc = sp.csc_matrix(form.A)
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.start_ = csc.indptr
        lp.a_matrix_.index_ = csc.indices
        lp.a_matrix_.value_ = csc.data
        lp.a_matrix_.num_col_, lp.a_matrix_.num_row_ = n_cols, n_rows
        highs_check(self._h.passModel(lp), "passModel")
        # Our own copy of what HiGHS holds, to send only what changed.
        self._A = form.A.copy()
        self._row_lo, self._row_hi = form.row_lo.copy(), form.row_hi.copy()
        self._col_lo, self._col_hi = form.col_lo.copy(), form.col_hi.copy()
        self._cost = form.cost.copy()

    def update(self, form: LinearForm) -> None:
        """Send HiGHS only the coefficients and bounds that changed; its basis is kept.

        Args:
            form: the problem with new values and the same structure.

        Raises:
            GraspError: HiGHS rejects a coefficient or bound.
        """
        h = self._h
        rows, cols = np.nonzero(form.A != self._A)
        if rows.size:
            values = form.A[rows, cols]
            # One call per coefficient (highspy has no batch call); checked together afterwards.
            statuses = list(map(h.changeCoeff, rows.tolist(), cols.tolist(), values.tolist()))
            if highspy.HighsStatus.kError in statuses:
                highs_check(highspy.HighsStatus.kError, "changeCoeff")
            self._A[rows, cols] = values
        changed = np.nonzero((form.row_lo != self._row_lo) | (form.row_hi != self._row_hi))[0]
        if changed.size:
            lo, hi = form.row_lo[changed], form.row_hi[changed]
            # present in highspy at run time but missing from its type stub
            status = h.changeRowsBounds(changed.size, changed.astype(np.int32), lo, hi)  # type: ignore[attr-defined]
            highs_check(status, "changeRowsBounds")
            self._row_lo[changed], self._row_hi[changed] = lo, hi
        changed = np.nonzero((form.col_lo != self._col_lo) | (form.col_hi != self._col_hi))[0]
        if changed.size:
            lo, hi = form.col_lo[changed], form.col_hi[changed]
            highs_check(
                h.changeColsBounds(changed.size, changed.astype(np.int32), lo, hi), "changeColsBounds"
            )
            self._col_lo[changed], self._col_hi[changed] = lo, hi

    def solve(self) -> RawSolution:
        """Solve from the last basis; a run without a verdict is repeated cold with presolve.

        Returns:
            The verdict, x (None unless optimal) and ``cost · x``.

        Raises:
            GraspError: HiGHS rejects an option or the objective change of the feasibility check.
        """
        h = self._h
        h.run()  # a failed solve shows in the model status (FAILED), not as an error
        status = h.getModelStatus()
        ms = highspy.HighsModelStatus
        if status == ms.kUnknown:
            # Dual simplex without presolve can stop with no verdict on a degenerate problem
            # (pairs of rows that pin an intensity to 0, as for mu = 0); a cold start with
            # presolve, which removes them, decides it. The next solve starts cold too.
            h.clearSolver()
            highs_check(h.setOptionValue("presolve", "on"), "setOptionValue('presolve')")
            h.run()
            status = h.getModelStatus()
            highs_check(h.setOptionValue("presolve", "off"), "setOptionValue('presolve')")
        if status == ms.kOptimal:
            x = np.array(h.getSolution().col_value)
            return RawSolution(SolveStatus.OPTIMAL, x, float(self._cost @ x))
        if status == ms.kInfeasible:
            return RawSolution(SolveStatus.INFEASIBLE, None, np.nan)
        if status == ms.kUnbounded:
            return RawSolution(SolveStatus.UNBOUNDED, None, np.nan)
        if status == ms.kUnboundedOrInfeasible:
            return RawSolution(self._feasibility(), None, np.nan)
        return RawSolution(SolveStatus.FAILED, None, np.nan)

    def _feasibility(self) -> SolveStatus:
        """Tell infeasible from unbounded by solving with a zero objective."""
        h = self._h
        n = self._cost.size
        idx = np.arange(n, dtype=np.int32)
        highs_check(h.changeColsCost(n, idx, np.zeros(n)), "changeColsCost")
        h.run()
        status = h.getModelStatus()
        highs_check(h.changeColsCost(n, idx, self._cost), "changeColsCost")
        if status == highspy.HighsModelStatus.kOptimal:
            return SolveStatus.UNBOUNDED
        if status == highspy.HighsModelStatus.kInfeasible:
            return SolveStatus.INFEASIBLE
        return SolveStatus.FAILED


_CLARABEL_STATUS = {
    "Solved": SolveStatus.OPTIMAL,
    "PrimalInfeasible": SolveStatus.INFEASIBLE,
    "AlmostPrimalInfeasible": SolveStatus.INFEASIBLE,
    "DualInfeasible": SolveStatus.UNBOUNDED,
    "AlmostDualInfeasible": SolveStatus.UNBOUNDED,
}


@register_backend(Method.SOCP)
class ClarabelBackend:
    """The exact-cone problem on Clarabel's interior-point method.

    Clarabel's standard form is ``A x + s = b`` with s in a product of cones:
    zero (equalities), non-negative (bounds) and second-order (friction). The
    map from a `LinearForm` to it is worked out once per structure, as index
    arrays, so an update is a few vectorised gathers.
    """

    def __init__(self, form: LinearForm) -> None:
        n_rows, n_cols = form.A.shape
        in_soc = np.zeros(n_rows, dtype=bool)
        for start, stop in form.soc_blocks:
            in_soc[start:stop] = True
        # Sources index the stacked matrix [A; I] and the stacked bounds
        # [row_lo, row_hi, col_lo, col_hi, 0].
        zero_slot = 2 * n_rows + 2 * n_cols
        src: list[int] = []
        sign: list[float] = []
        bsrc: list[int] = []

        def add(row: int, sgn: float, bound: int) -> None:
            src.append(row)
            sign.append(sgn)
            bsrc.append(bound)

        for r in range(form.n_eq):
            add(r, 1.0, r)
        for r in range(form.n_eq, n_rows):
            if in_soc[r]:
                continue
            if np.isfinite(form.row_lo[r]):
                add(r, -1.0, r)
            if np.isfinite(form.row_hi[r]):
                add(r, 1.0, n_rows + r)
        for i in range(n_cols):
            if np.isfinite(form.col_lo[i]):
                add(n_rows + i, -1.0, 2 * n_rows + i)
            if np.isfinite(form.col_hi[i]):
                add(n_rows + i, 1.0, 2 * n_rows + n_cols + i)
        n_nonneg = len(src) - form.n_eq
        cones: list[Any] = [clarabel.ZeroConeT(form.n_eq)]
        if n_nonneg:
            cones.append(clarabel.NonnegativeConeT(n_nonneg))
        for start, stop in form.soc_blocks:
            for r in range(start, stop):
                add(r, 1.0, zero_slot)
            cones.append(clarabel.SecondOrderConeT(stop - start))
        src_rows = np.array(src, dtype=np.intp)
        signs = np.array(sign)
        pattern = np.vstack([form.pattern, np.eye(n_cols, dtype=bool)])[src_rows]
        # CSC order (column by column, rows ascending) of Clarabel's A, and
        # where each entry comes from in the flattened [A; I] of a LinearForm.
        cols, rows = np.nonzero(pattern.T)
        self._data_src = src_rows[rows] * n_cols + cols
        self._data_sign = signs[rows]
        self._eye_flat = np.eye(n_cols).ravel()
        self._b_src = np.array(bsrc, dtype=np.intp)
        self._b_sign = signs
        data, b = self._standard_form(form)
        self._data = data
        a_csc = sp.csc_matrix((data, (rows, cols)), shape=pattern.shape)
        a_csc.sort_indices()
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.presolve_enable = False
        settings.input_sparse_dropzeros = False
        P = sp.csc_matrix((n_cols, n_cols))
        try:
            self._solver = clarabel.DefaultSolver(P, form.cost.copy(), a_csc, b, cones, settings)
        except (ValueError, TypeError, RuntimeError) as exc:
            raise GraspError(f"Clarabel set-up failed: {exc}") from None

    def _standard_form(self, form: LinearForm) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The non-zeros of Clarabel's A (CSC order) and its b, for this form."""
        stacked = np.concatenate([form.A.ravel(), self._eye_flat])
        bounds = np.concatenate([form.row_lo, form.row_hi, form.col_lo, form.col_hi, [0.0]])
        return self._data_sign * stacked[self._data_src], self._b_sign * bounds[self._b_src]

    def update(self, form: LinearForm) -> None:
        """Give Clarabel the new values in the same sparsity pattern (A only when it changed).

        Args:
            form: the problem with new values and the same structure.

        Raises:
            GraspError: Clarabel rejects the new data.
        """
        data, b = self._standard_form(form)
        try:
            if np.array_equal(data, self._data):
                self._solver.update(b=b)  # a new load on the same grasp: skip re-scaling A
            else:
                self._solver.update(A=data, b=b)
                self._data = data
        except (ValueError, TypeError, RuntimeError) as exc:
            raise GraspError(f"Clarabel update failed: {exc}") from None

    def solve(self) -> RawSolution:
        """Solve by Clarabel's interior-point method (a cold start of the iterates).

        Returns:
            The verdict, x (None unless optimal) and the objective.

        Raises:
            GraspError: Clarabel fails with an error instead of a status.
        """
        try:
            result = self._solver.solve()
        except (ValueError, TypeError, RuntimeError) as exc:
            raise GraspError(f"Clarabel solve failed: {exc}") from None
        status = _CLARABEL_STATUS.get(str(result.status), SolveStatus.FAILED)
        if status is not SolveStatus.OPTIMAL:
            return RawSolution(status, None, np.nan)
        return RawSolution(status, np.array(result.x), float(result.obj_val))
