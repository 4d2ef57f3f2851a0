"""How close statics lets every normal force come to its target.

`nearest_to_targets` finds, as a linear program (HiGHS), the balanced contact
forces inside the friction box whose normals come nearest to the targets
F_d,i; `TargetForces` holds them and the spread. Why a controller cannot beat
this bound is in docs/grasp.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexskill.core.errors import ConfigError
from dexskill.grasp.backends import HighsBackend, SolveStatus
from dexskill.grasp.contact import Contact, ContactModel
from dexskill.grasp.problem import LinearForm, friction_rows
from dexskill.grasp.wrench import column_slices, wrench_matrix


@dataclass(frozen=True, eq=False)
class TargetForces:
    """The balanced contact forces nearest to the targets, or None fields when nothing balances.

    Attributes:
        spread_n: the smallest achievable max_i |c_n,i - F_d,i| [N]; inf when no
            contact forces inside the friction limits balance the load.
        c: the contact intensities reaching it (W c = -f), shape (n,), or None.
        normal_n: their normal force per group [N], shape (g,), or None.
    """

    spread_n: float
    c: NDArray[np.float64] | None
    normal_n: NDArray[np.float64] | None

    def __bool__(self) -> bool:
        return self.c is not None


def nearest_to_targets(
    contacts: Sequence[Contact],
    wrench: ArrayLike,
    targets_n: ArrayLike | float,
    *,
    groups: Sequence[Sequence[int]] | None = None,
) -> TargetForces:
    r"""Balanced contact forces whose normals come closest to ``targets_n`` (the L-infinity distance).

    .. math::

        \min_c \; \max_i |c_{n,i} - F_{d,i}| \quad \text{s.t.} \quad W c = -f, \;
        |c_{t1}|, |c_{t2}| \le \mu c_n

    Args:
        contacts: the contacts, positions about the point the wrench is taken about.
        wrench: external wrench f on the object besides the contacts [N, N·m], (6,).
        targets_n: one target normal force per group [N], or one for all.
        groups: which contacts' normal forces add up to each target (a pad that
            touches in several points feels their sum); default one group per
            contact. Contacts in no group balance the load with any normal force.

    Returns:
        The spread and the forces reaching it; spread inf and None fields when
        nothing balances the load.

    Raises:
        ConfigError: no contacts, a wrench that is not 6 finite numbers, groups
            that are empty or name a missing contact, or a negative or non-finite
            target.
    """
    if not contacts:
        raise ConfigError("nearest_to_targets needs at least one contact")
    f = np.asarray(wrench, dtype=float)
    if f.shape != (6,) or not np.all(np.isfinite(f)):
        raise ConfigError(f"wrench: expected 6 finite numbers, got shape {f.shape}")
    m = len(contacts)
    members = [list(g) for g in groups] if groups is not None else [[i] for i in range(m)]
    if not members or any(not g for g in members) or any(not 0 <= i < m for g in members for i in g):
        raise ConfigError(f"groups must be non-empty lists of contact indices below {m}")
    targets = np.broadcast_to(np.asarray(targets_n, dtype=float), (len(members),)).copy()
    if not np.all(np.isfinite(targets)) or np.any(targets < 0):
        raise ConfigError(f"targets_n must be finite and >= 0, got {targets.tolist()}")
    W = wrench_matrix(contacts)
    n = W.shape[1]
    slices = column_slices([c.model for c in contacts])
    normal_cols = np.array([s.start for s in slices])
    # Unknowns x = [c (n), t]: six equalities W c = -f, then rows a·x <= 0 for friction
    # and ±(sum of a group's normals) - t <= ±target for the distance to the targets.
    rows: list[NDArray[np.float64]] = []
    hi: list[float] = []
    for contact, cols in zip(contacts, slices, strict=True):
        if contact.model is ContactModel.FRICTIONLESS:
            continue
        for a in friction_rows(contact.model, contact.mu, contact.torsion_mu, None):
            row = np.zeros(n + 1)
            row[cols] = a
            rows.append(row)
            hi.append(0.0)
    for members_i, target in zip(members, targets, strict=True):
        for sign in (1.0, -1.0):
            row = np.zeros(n + 1)
            row[normal_cols[members_i]], row[n] = sign, -1.0
            rows.append(row)
            hi.append(sign * target)
    A = np.vstack([np.hstack([W, np.zeros((6, 1))]), *rows])
    col_lo = np.full(n + 1, -np.inf)
    col_lo[normal_cols] = 0.0
    col_lo[n] = 0.0
    cost = np.zeros(n + 1)
    cost[n] = 1.0
    form = LinearForm(
        A=A,
        pattern=A != 0,
        row_lo=np.concatenate([-f, np.full(len(rows), -np.inf)]),
        row_hi=np.concatenate([-f, hi]),
        col_lo=col_lo,
        col_hi=np.full(n + 1, np.inf),
        cost=cost,
        n_eq=6,
        soc_blocks=[],
    )
    solution = HighsBackend(form).solve()
    if solution.status is not SolveStatus.OPTIMAL or solution.x is None:
        return TargetForces(float("inf"), None, None)
    x = solution.x
    c = x[:n]
    normal = np.array([c[normal_cols[g]].sum() for g in members])
    return TargetForces(float(x[n]), c, normal)
