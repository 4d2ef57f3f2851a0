"""Time-varying grasps: W(t), G(t) and the optimal c(t) over a time grid.

G(t) for all samples is computed in one batched pass of numpy; c(t) comes from
one `ForceOptimizer` updated from sample to sample (seed 000, Proposition 1:
the time behaviour of G is the skill).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexskill.core.errors import ConfigError
from dexskill.grasp.backends import SolveStatus
from dexskill.grasp.forces import ForceOptimizer
from dexskill.grasp.grip_transform import RANK_TOL
from dexskill.grasp.limits import ContactLimits, friction_margin
from dexskill.grasp.problem import Method, Objective


def grip_transforms(W: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Batched G and N for a stack of wrench matrices.

    Args:
        W: shape (T, 6, n), n >= 6.

    Returns:
        ``(G, N)`` of shapes (T, n, n) and (T, n, n - 6); NaN at samples where
        W is rank deficient (G is then undefined).

    Raises:
        ConfigError: W is not of shape (T, 6, n) with n >= 6.
    """
    W = np.asarray(W, dtype=float)
    if W.ndim != 3 or W.shape[1] != 6 or W.shape[2] < 6:
        raise ConfigError(f"W: expected shape (T, 6, n) with n >= 6, got {W.shape}")
    _, s, vt = np.linalg.svd(W, full_matrices=True)
    full_rank = s[:, 5] > RANK_TOL * np.maximum(1.0, s[:, 0])
    N = np.ascontiguousarray(vt[:, 6:, :].transpose(0, 2, 1))
    WWt = W @ W.transpose(0, 2, 1)
    WWt[~full_rank] = np.eye(6)
    X = np.linalg.solve(WWt, W)  # (W⁺)ᵀ = (W Wᵀ)⁻¹ W
    G = np.concatenate([X, N.transpose(0, 2, 1)], axis=1)
    G[~full_rank] = np.nan
    N[~full_rank] = np.nan
    return G, N


@dataclass(frozen=True, eq=False)
class GraspTrajectory:
    """The grip transform and optimal intensities over time.

    Attributes:
        t_s: sample times [s], shape (T,).
        W: (T, 6, n). G: (T, n, n). N: (T, n, n - 6).
        c: optimal intensities, shape (T, n); NaN rows where not optimal.
        f_int: internal-force magnitudes ``Nᵀ c``, shape (T, n - 6).
        status: solver verdict per sample.
        total_normal: [N], (T,). residual: ``max |W c + f|``, (T,).
        friction_margin: [N], (T, m); see `dexskill.grasp.friction_margin`.
        n_builds: solver instances built (the other samples were updates).
    """

    t_s: NDArray[np.float64]
    W: NDArray[np.float64]
    G: NDArray[np.float64]
    N: NDArray[np.float64]
    c: NDArray[np.float64]
    f_int: NDArray[np.float64]
    status: tuple[SolveStatus, ...]
    total_normal: NDArray[np.float64]
    residual: NDArray[np.float64]
    friction_margin: NDArray[np.float64]
    n_builds: int

    @property
    def all_optimal(self) -> bool:
        """Whether every sample was solved to optimality."""
        return all(s is SolveStatus.OPTIMAL for s in self.status)


def solve_trajectory(
    t_s: ArrayLike,
    W: ArrayLike,
    wrench: ArrayLike,
    limits: ContactLimits | Sequence[ContactLimits] | Callable[[float], ContactLimits],
    *,
    method: Method = Method.LP,
    objective: Objective = Objective.MIN_NORMAL,
    facets: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> GraspTrajectory:
    """G(t) and the optimal c(t) for a time-varying grasp.

    Args:
        t_s: sample times [s], shape (T,).
        W: wrench matrices, shape (T, 6, n).
        wrench: external wrench f [N, N·m], shape (6,) or (T, 6).
        limits: one `ContactLimits` for all samples, one per sample, or a
            function of time (which contact slides changes them).
        method: LP (HiGHS) or SOCP (Clarabel).
        objective: minimum total normal force, or maximum margin.
        facets: None for the paper's friction box, or K for an inscribed polytope (LP).
        progress: called as ``progress(done, total)`` after each sample.

    Returns:
        G(t), N(t), c(t) (NaN rows where not optimal), the statuses and margins.

    Raises:
        ConfigError: W and the times disagree in length, or W has the wrong shape.
    """
    t = np.asarray(t_s, dtype=float)
    W = np.asarray(W, dtype=float)
    n_t = t.shape[0]
    if W.shape[0] != n_t:
        raise ConfigError(f"W: expected {n_t} samples, got {W.shape[0]}")
    f = np.broadcast_to(np.asarray(wrench, dtype=float), (n_t, 6))
    G, N = grip_transforms(W)
    optimizer = ForceOptimizer(method, objective, facets=facets)
    n = W.shape[2]
    c = np.full((n_t, n), np.nan)
    statuses: list[SolveStatus] = []
    margins: list[NDArray[np.float64]] = []
    for k in range(n_t):
        if isinstance(limits, ContactLimits):
            lim = limits
        elif callable(limits):
            lim = limits(float(t[k]))
        else:
            lim = limits[k]
        solution = optimizer.solve_matrix(W[k], f[k], lim)
        statuses.append(solution.status)
        if solution.c is not None:
            c[k] = solution.c
            margins.append(friction_margin(solution.c, lim))
        else:
            margins.append(np.full(lim.n_contacts, np.nan))
        if progress is not None:
            progress(k + 1, n_t)
    normal = np.array([s.start for s in _first_limits(limits, t).slices()], dtype=np.intp)
    residual = np.max(np.abs(np.einsum("tij,tj->ti", W, c) + f), axis=1)
    return GraspTrajectory(
        t_s=t,
        W=W,
        G=G,
        N=N,
        c=c,
        f_int=np.einsum("tji,tj->ti", N, c),
        status=tuple(statuses),
        total_normal=c[:, normal].sum(axis=1),
        residual=residual,
        friction_margin=np.array(margins),
        n_builds=optimizer.n_builds,
    )


def _first_limits(
    limits: ContactLimits | Sequence[ContactLimits] | Callable[[float], ContactLimits],
    t: NDArray[np.float64],
) -> ContactLimits:
    if isinstance(limits, ContactLimits):
        return limits
    if callable(limits):
        return limits(float(t[0]))
    return limits[0]
