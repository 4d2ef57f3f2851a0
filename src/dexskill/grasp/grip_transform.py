"""The grip transform G: W, its right inverse, the null-space basis N and the maps between c, F and twists.

`GripTransform.from_wrench_matrix` (or `grip_transform`) builds them for one
instant; `wrench_rank` and `null_space_basis` are the linear algebra under it.
The formulas, and the paper's misprinted inverse, are in docs/grasp.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexskill.core.errors import GraspError

RANK_TOL = 1e-9


def wrench_rank(W: NDArray[np.float64], *, tol: float = RANK_TOL) -> int:
    """Numerical rank of W, singular values below ``tol * max(1, s_max)`` dropped.

    Args:
        W: the wrench matrix, shape (6, n).
        tol: relative tolerance on the singular values.

    Returns:
        The rank, 0 for an empty W.
    """
    if W.size == 0:
        return 0
    s = np.linalg.svd(W, compute_uv=False)
    return int(np.sum(s > tol * max(1.0, float(s[0]))))


def null_space_basis(W: NDArray[np.float64], *, tol: float = RANK_TOL) -> NDArray[np.float64]:
    r"""An orthonormal basis of the null space of W.

    Args:
        W: the wrench matrix, shape (6, n).
        tol: relative tolerance on the singular values.

    Returns:
        N, orthonormal columns with W N = 0, shape (n, n - rank(W)).
    """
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
        r"""Build G from W.

        .. math::

            W^+ = W^\top (W W^\top)^{-1}, \qquad (G^\top)^{-1} = [W; N^\top], \qquad G = [W^+ \; N]^\top

        Args:
            W: the contact wrench matrix, shape (6, n).

        Returns:
            The grip transform and its parts.

        Raises:
            GraspError: W is not (6, n), or its rank is below 6.
        """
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
        """The least-norm intensities balancing f (eq. 4).

        .. math::

            c_p = -W^+ f

        Args:
            f: external wrench on the object [N, N·m], shape (6,).

        Returns:
            c_p, shape (n,).
        """
        return -self.W_pinv @ np.asarray(f, dtype=float)

    def intensities(self, f: ArrayLike, f_int: ArrayLike) -> NDArray[np.float64]:
        r"""Intensities from the load and the internal forces (eqs. 3–6, 10).

        .. math::

            c = c_p + N f_{int} = G^\top [-f; f_{int}]

        Args:
            f: external wrench on the object [N, N·m], shape (6,).
            f_int: internal-force magnitudes, shape (n - 6,).

        Returns:
            c, shape (n,).
        """
        return self.particular(f) + self.N @ np.asarray(f_int, dtype=float)

    def internal_forces(self, c: ArrayLike) -> NDArray[np.float64]:
        r"""The internal-force magnitudes of intensities c.

        .. math::

            f_{int} = N^\top c

        Args:
            c: contact intensities, shape (n,).

        Returns:
            f_int, shape (n - 6,).
        """
        return self.N.T @ np.asarray(c, dtype=float)

    def generalized_forces(self, c: ArrayLike) -> NDArray[np.float64]:
        r"""The generalised forces of intensities c (eq. 9).

        .. math::

            F = (G^\top)^{-1} c = [W c; f_{int}]

        Args:
            c: contact intensities, shape (n,).

        Returns:
            F, shape (n,).
        """
        return self.G_inv_T @ np.asarray(c, dtype=float)

    def contact_intensities(self, F: ArrayLike) -> NDArray[np.float64]:
        r"""The intensities of generalised forces F (eq. 10).

        .. math::

            c = G^\top F

        Args:
            F: generalised forces ``[W c; f_int]``, shape (n,).

        Returns:
            c, shape (n,).
        """
        return self.G.T @ np.asarray(F, dtype=float)

    def twist_intensities(self, V: ArrayLike) -> NDArray[np.float64]:
        r"""The contact velocities of a generalised twist (eq. 11).

        .. math::

            d = G^{-1} V = W^\top v + N v_{int}

        Args:
            V: the body twist v = [linear [m/s]; angular [rad/s]] (about the
                reference point) stacked on the (n - 6) deformation velocities
                v_int, shape (n,).

        Returns:
            d, shape (n,).
        """
        return self.G_inv_T.T @ np.asarray(V, dtype=float)

    def body_twist(self, d: ArrayLike) -> NDArray[np.float64]:
        """The generalised twist of contact velocities d (eq. 12).

        .. math::

            V = G d

        Args:
            d: contact velocities, shape (n,).

        Returns:
            V = [v; v_int], shape (n,).
        """
        return self.G @ np.asarray(d, dtype=float)


def grip_transform(W: ArrayLike) -> GripTransform:
    """Shorthand for `GripTransform.from_wrench_matrix`.

    Args:
        W: the contact wrench matrix, shape (6, n).

    Returns:
        The grip transform.

    Raises:
        GraspError: W is not (6, n), or its rank is below 6.
    """
    return GripTransform.from_wrench_matrix(W)
