"""The internal-force optimisation problem, written once for both solvers.

`assemble` writes it as one `LinearForm` over ``x = [c, t]`` (intensities and,
for the max-margin objective, the margin t [N]); `friction_rows` and
`sphere_directions` give the linearised cones. `Method` picks the solver,
`Objective` what is optimised. The constraints are listed in docs/grasp.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np
from numpy.typing import NDArray

from dexskill.grasp.contact import ContactModel
from dexskill.grasp.limits import ContactLimits, torsion_only


class Method(Enum):
    """How friction is modelled and which solver runs."""

    LP = "lp"
    """Linearised cones, HiGHS dual simplex."""
    SOCP = "socp"
    """Exact Coulomb (and elliptic soft-finger) cones, Clarabel."""


class Objective(Enum):
    """What the internal forces optimise."""

    MIN_NORMAL = "min-normal"
    """Minimise the total normal (grip) force, every normal >= f0."""
    MAX_MARGIN = "max-margin"
    """Kerr & Roth: maximise the smallest margin to the friction and force limits."""


MAX_FACETS = 64
"""The most facets a linearised cone may have (a soft finger's grows as facets²/2 rows)."""


def sphere_directions(facets: int) -> tuple[NDArray[np.float64], float]:
    r"""Unit directions covering the sphere, and how much of the unit ball their polytope holds.

    Longitudes ``2π(k + ½)/K`` (k < K) on ``B = max(2, ceil(K/2))``
    latitude steps from pole to pole (the poles once each). Some direction a lies
    close to every unit vector x, so the polytope ``{x : a·x <= r}``
    lies inside the unit ball and holds the ball of radius

    .. math::

        r = \cos\frac{\pi}{2B} + \cos\frac{\pi}{K} - 1 \approx 1 - (\pi/K)^2

    Args:
        facets: K, the number of longitudes, 3 to `MAX_FACETS`.

    Returns:
        The directions, shape (K (B - 1) + 2, 3), and the ratio r.
    """
    bands = max(2, -(-facets // 2))
    theta = 2.0 * np.pi * (np.arange(facets) + 0.5) / facets
    phi = -0.5 * np.pi + np.pi * np.arange(1, bands) / bands
    cos_phi, sin_phi = np.cos(phi)[:, None], np.sin(phi)[:, None]
    ring = np.stack(
        [cos_phi * np.cos(theta), cos_phi * np.sin(theta), np.broadcast_to(sin_phi, (bands - 1, facets))],
        axis=-1,
    ).reshape(-1, 3)
    directions = np.vstack([ring, [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]])
    ratio = float(np.cos(0.5 * np.pi / bands) + np.cos(np.pi / facets) - 1.0)
    return directions, ratio


def friction_rows(
    model: ContactModel, mu: float, torsion_mu: float, facets: int | None
) -> NDArray[np.float64]:
    r"""Linear friction rows of one sticking contact, shape (r, k).

    Each row a satisfies ``a · c <= 0`` inside the (linearised) cone,
    with the normal coefficient in column 0; ``-a · c`` is the slack.
    Every form approximates the same cone, Coulomb's and, for a soft finger, the
    elliptic one:

    .. math::

        \|c_t\| \le \mu c_n, \qquad \|(c_t/\mu, \tau/\mu_\tau)\| \le c_n

    ``facets=None`` gives the paper's box (eqs. 19–22), ``facets=K`` an inscribed
    polytope, and a soft finger with ``mu = 0`` (`torsion_only`) the segment
    ``c_t = 0``, ``|tau| <= torsion_mu c_n`` in both forms; docs/grasp.md
    says how the rows are scaled.

    Args:
        model: the contact model.
        mu: Coulomb coefficient [-].
        torsion_mu: torsional coefficient (μ_τ below) [m] (soft finger only).
        facets: None for the box, or the polytope's K.

    Returns:
        The rows over the contact's k intensities, shape (r, k); (0, 1) when frictionless.
    """
    if model is ContactModel.FRICTIONLESS:
        return np.zeros((0, 1))
    k = model.n_wrenches
    rows: list[NDArray[np.float64]] = []
    if facets is None or torsion_only(model, mu):
        for col in (1, 2):
            for sign in (1.0, -1.0):
                row = np.zeros(k)
                row[col], row[0] = sign, -mu
                rows.append(row)
        if model is ContactModel.SOFT_FINGER:
            scale = mu if mu > 0 else 1.0
            for sign in (1.0, -1.0):
                row = np.zeros(k)
                row[3], row[0] = sign * scale / torsion_mu, -scale
                rows.append(row)
        return np.array(rows)
    if model is ContactModel.POINT_FRICTION:
        angles = 2.0 * np.pi * (np.arange(facets) + 0.5) / facets
        out = np.zeros((facets, k))
        out[:, 0] = -mu * np.cos(np.pi / facets)
        out[:, 1], out[:, 2] = np.cos(angles), np.sin(angles)
        return out
    directions, ratio = sphere_directions(facets)
    out = np.zeros((directions.shape[0], k))
    out[:, 0] = -mu * ratio
    out[:, 1:3] = directions[:, :2]
    out[:, 3] = directions[:, 2] * mu / torsion_mu
    return out


@dataclass
class LinearForm:
    """The problem as ``row_lo <= A x <= row_hi``, ``col_lo <= x <= col_hi``, min ``cost·x``.

    ``pattern`` marks the entries of A that are structurally present (they may
    be zero now and not later, as a moment arm passing through zero).
    ``soc_blocks`` lists, for the SOCP only, row ranges whose values
    ``s = -A x`` (head first) must lie in a second-order cone.
    """

    A: NDArray[np.float64]
    pattern: NDArray[np.bool_]
    row_lo: NDArray[np.float64]
    row_hi: NDArray[np.float64]
    col_lo: NDArray[np.float64]
    col_hi: NDArray[np.float64]
    cost: NDArray[np.float64]
    n_eq: int
    soc_blocks: list[tuple[int, int]]


class _Builder:
    def __init__(self, n_cols: int, max_rows: int) -> None:
        self.A = np.zeros((max_rows, n_cols))
        self.pattern = np.zeros((max_rows, n_cols), dtype=bool)
        self.lo = np.zeros(max_rows)
        self.hi = np.zeros(max_rows)
        self.n = 0

    def row(self, cols: list[int], values: list[float], lo: float, hi: float) -> int:
        r = self.n
        self.A[r, cols] = values
        self.pattern[r, cols] = True
        self.lo[r], self.hi[r] = lo, hi
        self.n += 1
        return r


def assemble(
    W: NDArray[np.float64],
    wrench: NDArray[np.float64],
    limits: ContactLimits,
    *,
    method: Method,
    objective: Objective,
    facets: int | None,
) -> LinearForm:
    """Write the problem for the current W, external wrench f and limits.

    Args:
        W: contact wrench matrix, shape (6, n).
        wrench: external wrench f on the object [N, N·m], shape (6,).
        limits: friction, normal bounds and slip of every contact.
        method: LP (linear rows) or SOCP (second-order cones).
        objective: minimum normal force or maximum margin.
        facets: None for the paper's box, or K for an inscribed polytope (LP).

    Returns:
        The problem, with the equality rows first.
    """
    n = W.shape[1]
    margin = objective is Objective.MAX_MARGIN
    n_cols = n + (1 if margin else 0)
    t_col = n
    slices = limits.slices()
    cone_rows = [
        friction_rows(m, float(limits.mu[j]), float(limits.torsion_mu[j]), facets)
        for j, m in enumerate(limits.models)
    ]
    max_rows = 6 + 4 * limits.n_contacts + 1
    # The SOCP writes a cone per contact (head and up to 3 entries), except that a
    # torsion-only soft finger keeps its linear rows: its cone is a segment.
    max_rows += sum(
        r.shape[0] if method is Method.LP or torsion_only(m, float(mu)) else 4
        for r, m, mu in zip(cone_rows, limits.models, limits.mu, strict=True)
    )
    b = _Builder(n_cols, max_rows)
    t_cols, t_vals = ([t_col], [1.0]) if margin else ([], [])
    inf = np.inf

    cols = list(range(n))
    for i in range(6):
        b.row(cols, list(W[i]), -wrench[i], -wrench[i])
    for j, model in enumerate(limits.models):
        if not (model.has_friction and limits.sliding[j]):
            continue
        i0 = slices[j].start
        for axis in (0, 1):
            b.row([i0 + 1 + axis, i0], [1.0, limits.mu[j] * limits.slip[j, axis]], 0.0, 0.0)
        if model is ContactModel.SOFT_FINGER:
            b.row([i0 + 3], [1.0], 0.0, 0.0)
    n_eq = b.n

    if margin:
        for j in range(limits.n_contacts):
            i0 = slices[j].start
            b.row([i0, t_col], [1.0, -1.0], limits.min_normal[j], inf)
            if np.isfinite(limits.max_normal[j]):
                b.row([i0, t_col], [1.0, 1.0], -inf, limits.max_normal[j])

    soc_blocks: list[tuple[int, int]] = []
    for j, model in enumerate(limits.models):
        if not model.has_friction or limits.sliding[j]:
            continue
        sl = slices[j]
        c_cols = list(range(sl.start, sl.stop))
        if method is Method.LP or torsion_only(model, float(limits.mu[j])):
            for row in cone_rows[j]:
                b.row(c_cols + t_cols, list(row) + t_vals, -inf, 0.0)
        else:
            # s = -A x = (mu c_n - t, c_t1, c_t2[, mu/torsion_mu tau]) in the cone.
            start = b.n
            b.row([sl.start, *t_cols], [-limits.mu[j], *t_vals], -inf, inf)
            b.row([sl.start + 1], [-1.0], -inf, inf)
            b.row([sl.start + 2], [-1.0], -inf, inf)
            if model is ContactModel.SOFT_FINGER:
                b.row([sl.start + 3], [-limits.mu[j] / limits.torsion_mu[j]], -inf, inf)
            soc_blocks.append((start, b.n))

    col_lo = np.full(n_cols, -inf)
    col_hi = np.full(n_cols, inf)
    normal = limits.normal_index()
    col_lo[normal] = limits.min_normal
    col_hi[normal] = limits.max_normal
    for j, model in enumerate(limits.models):
        if model is ContactModel.SOFT_FINGER and limits.sliding[j]:
            col_lo[slices[j].start + 3] = col_hi[slices[j].start + 3] = 0.0
    cost = np.zeros(n_cols)
    if margin:
        col_lo[t_col], col_hi[t_col] = 0.0, inf
        cost[t_col] = -1.0
    else:
        cost[normal] = 1.0
    m = b.n
    return LinearForm(
        A=b.A[:m],
        pattern=b.pattern[:m],
        row_lo=b.lo[:m],
        row_hi=b.hi[:m],
        col_lo=col_lo,
        col_hi=col_hi,
        cost=cost,
        n_eq=n_eq,
        soc_blocks=soc_blocks,
    )
