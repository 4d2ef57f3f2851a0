"""The grip transform G of seed 000 eqs. 3–13.

With W (6 x n, eq. 2) of full row rank and N (n x (n-6)) an orthonormal basis
of its null space:

* particular solution (eq. 4), with the *right* generalised inverse
  ``W⁺ = Wᵀ (W Wᵀ)⁻¹`` (the paper prints the left one, which does not exist
  for a wide W): ``c_p = -W⁺ f``;
* internal forces (eqs. 5–6): ``c_h = N f_int``;
* ``(Gᵀ)⁻¹ = [W; Nᵀ]`` (eq. 7), which is square and invertible; its inverse is
  ``Gᵀ = [W⁺ N]``, so ``G = [W⁺ N]ᵀ``;
* ``F = (Gᵀ)⁻¹ c`` and ``c = Gᵀ F`` (eqs. 9–10) with ``F = [W c; f_int]``.
  Under eq. 2's sign convention the top of F is ``W c = -f``: the wrench the
  contacts apply, which the paper calls "the net wrench applied to the object";
* twists (eqs. 11–12): ``d = G⁻¹ V`` and ``V = G d`` with ``V = [v; v_int]``,
  so that ``d = Wᵀ v + N v_int`` and the power ``F·V = c·d`` is conserved.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexskill.core.errors import GraspError

RANK_TOL = 1e-9


def wrench_rank(W: NDArray[np.float64], *, tol: float = RANK_TOL) -> int:
    """Numerical rank of W, singular values below ``tol * max(1, s_max)`` dropped."""
    if W.size == 0:
        return 0
    s = np.linalg.svd(W, compute_uv=False)
    return int(np.sum(s > tol * max(1.0, float(s[0]))))


def null_space_basis(W: NDArray[np.float64], *, tol: float = RANK_TOL) -> NDArray[np.float64]:
    """An orthonormal basis of the null space of W, shape (n, n - rank(W))."""
    n = W.shape[1]
    if n == 0:
        return np.zeros((0, 0))
    _, s, vt = np.linalg.svd(W, full_matrices=True)
    rank = int(np.sum(s > tol * max(1.0, float(s[0]) if s.size else 1.0)))
    return np.ascontiguousarray(vt[rank:].T)


@dataclass(frozen=True, eq=False)
class GripTransform:
    """G and the matrices it is made of, for one instant.

    Attributes:
        W: contact wrench matrix, shape (6, n).
        W_pinv: right generalised inverse ``Wᵀ (W Wᵀ)⁻¹``, shape (n, 6).
        N: orthonormal null-space basis of W, shape (n, n - 6).
        G_inv_T: ``(Gᵀ)⁻¹ = [W; Nᵀ]``, shape (n, n).
        G: the grip transform, shape (n, n).
    """

    W: NDArray[np.float64]
    W_pinv: NDArray[np.float64]
    N: NDArray[np.float64]
    G_inv_T: NDArray[np.float64]
    G: NDArray[np.float64]

    @classmethod
    def from_wrench_matrix(cls, W: ArrayLike) -> GripTransform:
        """Build G from W; raises `GraspError` unless W (6 x n) has rank 6."""
        W = np.asarray(W, dtype=float)
        if W.ndim != 2 or W.shape[0] != 6:
            raise GraspError(f"W must have shape (6, n), got {W.shape}")
        if W.shape[1] < 6 or wrench_rank(W) < 6:
            raise GraspError(
                f"W has rank {wrench_rank(W)} < 6: the contacts cannot resist every "
                "wrench, so G is not defined"
            )
        W_pinv = np.linalg.solve(W @ W.T, W).T
        N = null_space_basis(W)
        G_inv_T = np.vstack([W, N.T])
        G = np.hstack([W_pinv, N]).T
        return cls(W=W, W_pinv=W_pinv, N=N, G_inv_T=G_inv_T, G=G)

    @property
    def n(self) -> int:
        """Number of contact wrench intensities."""
        return self.W.shape[1]

    def particular(self, f: ArrayLike) -> NDArray[np.float64]:
        """``c_p = -W⁺ f`` (eq. 4): the least-norm intensities balancing f, shape (n,)."""
        return -self.W_pinv @ np.asarray(f, dtype=float)

    def intensities(self, f: ArrayLike, f_int: ArrayLike) -> NDArray[np.float64]:
        """``c = c_p + N f_int`` (eqs. 3–6), equal to ``Gᵀ [-f; f_int]`` (eq. 10)."""
        return self.particular(f) + self.N @ np.asarray(f_int, dtype=float)

    def internal_forces(self, c: ArrayLike) -> NDArray[np.float64]:
        """``f_int = Nᵀ c``: internal-force magnitudes of intensities c, shape (n - 6,)."""
        return self.N.T @ np.asarray(c, dtype=float)

    def generalized_forces(self, c: ArrayLike) -> NDArray[np.float64]:
        """``F = (Gᵀ)⁻¹ c = [W c; f_int]`` (eq. 9), shape (n,)."""
        return self.G_inv_T @ np.asarray(c, dtype=float)

    def contact_intensities(self, F: ArrayLike) -> NDArray[np.float64]:
        """``c = Gᵀ F`` (eq. 10), shape (n,)."""
        return self.G.T @ np.asarray(F, dtype=float)

    def twist_intensities(self, V: ArrayLike) -> NDArray[np.float64]:
        """``d = G⁻¹ V = Wᵀ v + N v_int`` (eq. 11), shape (n,).

        V stacks the body twist v = [linear [m/s]; angular [rad/s]] (about the
        reference point) and the (n - 6) deformation velocities v_int.
        """
        return self.G_inv_T.T @ np.asarray(V, dtype=float)

    def body_twist(self, d: ArrayLike) -> NDArray[np.float64]:
        """``V = G d`` (eq. 12), shape (n,)."""
        return self.G @ np.asarray(d, dtype=float)


def grip_transform(W: ArrayLike) -> GripTransform:
    """Shorthand for `GripTransform.from_wrench_matrix`."""
    return GripTransform.from_wrench_matrix(W)
