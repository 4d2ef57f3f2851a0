"""The compiled fit of :mod:`dexskill.control.pad_force`: its active set in numba.

The same mathematics as the numpy reference (``pad_force._fit``), in loops over
the 32 texels and a 5 × 5 elimination: numpy's per-call cost would dominate
arrays this small, and the controller reads a saturated pad every iteration.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@numba.njit(cache=True, nogil=True)
def _solve5(M: FloatArray, r: FloatArray, out: FloatArray) -> None:
    """out with M out = r, by Gaussian elimination with partial pivoting; M (5, 5) and r (5,) are
    overwritten. M is symmetric positive definite (a ridge on every unknown), so a pivot never vanishes."""
    n = 5
    for col in range(n):
        pivot = col
        for row in range(col + 1, n):
            if abs(M[row, col]) > abs(M[pivot, col]):
                pivot = row
        if pivot != col:
            for k in range(n):
                M[col, k], M[pivot, k] = M[pivot, k], M[col, k]
            r[col], r[pivot] = r[pivot], r[col]
        for row in range(col + 1, n):
            factor = M[row, col] / M[col, col]
            for k in range(col, n):
                M[row, k] -= factor * M[col, k]
            r[row] -= factor * r[col]
    for row in range(n - 1, -1, -1):
        total = r[row]
        for k in range(row + 1, n):
            total -= M[row, k] * out[k]
        out[row] = total / M[row, row]


@numba.njit(cache=True, nogil=True)
def fit(
    f: FloatArray,
    free: BoolArray,
    clipped: BoolArray,
    dark: BoolArray,
    basis: FloatArray,
    threshold_n: float,
    full_scale_n: float,
    curvature_flat_n: float,
    prior_weight: float,
    ridge: float,
    rounds: int,
    coef: FloatArray,
) -> None:
    """The paraboloid's coefficients, written into ``coef`` (5,): ``pad_force._fit`` compiled.

    Args:
        f: texel forces [N] (S,).
        free: the unclipped texels above the threshold, fitted (S,).
        clipped: the texels at full scale, bounded from below (S,).
        dark: the texels at or below the threshold, bounded from above (S,).
        basis: the paraboloid's basis at each texel (S, 5).
        threshold_n: the dark texels' bound [N].
        full_scale_n: the clipped texels' bound [N].
        curvature_flat_n: the least curvature −c₃, −c₄, and the prior's aim [N per pitch²].
        prior_weight: the prior's weight against one texel's residual.
        ridge: the small diagonal on c₀…c₂ that keeps the system invertible.
        rounds: the most rounds of the active set.
        coef: out, the coefficients (5,).
    """
    S = f.shape[0]
    w2 = prior_weight * prior_weight
    at_full = np.zeros(S, dtype=np.bool_)
    at_dark = np.zeros(S, dtype=np.bool_)
    flat = np.zeros(2, dtype=np.bool_)
    M = np.empty((5, 5))
    r = np.empty(5)
    for _ in range(rounds):
        M[:, :] = 0.0
        r[:] = 0.0
        for s in range(S):
            if at_full[s]:
                target = full_scale_n
            elif at_dark[s]:
                target = threshold_n
            elif free[s]:
                target = f[s]
            else:
                continue
            for i in range(5):
                r[i] += basis[s, i] * target
                for j in range(5):
                    M[i, j] += basis[s, i] * basis[s, j]
        for i in range(3):
            M[i, i] += ridge
        for i in range(3, 5):
            M[i, i] += w2
            r[i] -= w2 * curvature_flat_n
        for k in range(2):
            if flat[k]:  # c_(3+k) pinned at −curvature_flat_n: its column moves to the right-hand side
                for i in range(5):
                    r[i] += M[i, 3 + k] * curvature_flat_n
                    M[i, 3 + k] = 0.0
                    M[3 + k, i] = 0.0
                M[3 + k, 3 + k] = 1.0
                r[3 + k] = -curvature_flat_n
        _solve5(M, r, coef)
        changed = False
        for s in range(S):
            if at_full[s] or at_dark[s] or not (clipped[s] or dark[s]):
                continue
            pred = 0.0
            for i in range(5):
                pred += basis[s, i] * coef[i]
            if clipped[s] and pred < full_scale_n:
                at_full[s] = True
                changed = True
            elif dark[s] and pred > threshold_n:
                at_dark[s] = True
                changed = True
        for k in range(2):
            if not flat[k] and coef[3 + k] > -curvature_flat_n:
                flat[k] = True
                changed = True
        if not changed:
            break
