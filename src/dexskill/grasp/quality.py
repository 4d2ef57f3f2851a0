"""Force closure and the Ferrari–Canny ε metric over linearised cones.

Each contact's friction cone is replaced by the convex hull of K edges of unit
normal force (the inscribed K-facet pyramid, like ``--facets K`` of the LP).
The grasp wrench space under an L1 budget (total normal force 1) is the
convex hull of these primitive wrenches; ε is the radius of the largest ball
about the origin inside it (Ferrari & Canny 1992), computed with Qhull.
Moments are divided by a length so that ε does not depend on the unit of
length: by default the largest distance of a contact from the reference
point (GraspIt!'s choice), which makes a moment "a force at the grasp radius".
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import highspy
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.spatial import ConvexHull, QhullError

from dexskill.core.config import as_float
from dexskill.core.errors import ConfigError
from dexskill.grasp.backends import highs_check, new_highs
from dexskill.grasp.contact import Contact, ContactModel
from dexskill.grasp.grip_transform import wrench_rank
from dexskill.grasp.wrench import column_slices, wrench_matrix

DEFAULT_EDGES = 8
MAX_EDGES = 256


@dataclass(frozen=True)
class GraspQuality:
    """Force closure and ε of a grasp; tests as true when in force closure.

    Attributes:
        force_closure: the contacts can resist any external wrench.
        epsilon: Ferrari–Canny L1 ε [N per N of total normal force]; 0 when
            not in force closure.
        torque_scale_m: the length moments were divided by [m].
        edges: cone edges per contact used.
    """

    force_closure: bool
    epsilon: float
    torque_scale_m: float
    edges: int

    def __bool__(self) -> bool:
        return self.force_closure


def _check(contacts: Sequence[Contact], edges: int) -> None:
    if len(contacts) == 0:
        raise ConfigError("contacts: need at least one contact")
    for i, contact in enumerate(contacts):
        if not isinstance(contact, Contact):
            raise ConfigError(f"contacts[{i}]: expected a Contact, got {type(contact).__name__}")
    if isinstance(edges, bool) or not isinstance(edges, int) or not 3 <= edges <= MAX_EDGES:
        raise ConfigError(f"edges: must be an integer in [3, {MAX_EDGES}], got {edges!r}")


def _torque_scale(contacts: Sequence[Contact], torque_scale_m: float | None) -> float:
    if torque_scale_m is None:
        return default_torque_scale(contacts)
    scale = as_float(torque_scale_m, "torque_scale_m", minimum=0.0, unit="m")
    if scale <= 0:
        raise ConfigError(f"torque_scale_m: must be a positive length [m], got {scale:g}")
    return scale


def default_torque_scale(contacts: Sequence[Contact]) -> float:
    """The largest distance of a contact from the reference point [m] (1 m if all at it).

    Args:
        contacts: the contacts, object frame.

    Returns:
        The length moments are divided by [m].
    """
    radius = max(float(np.linalg.norm(c.position)) for c in contacts)
    return radius if radius > 1e-12 else 1.0


def primitive_wrenches(
    contacts: Sequence[Contact],
    *,
    edges: int = DEFAULT_EDGES,
    torque_scale_m: float | None = None,
) -> NDArray[np.float64]:
    r"""Wrenches of unit normal force along the edges of each linearised cone, shape (6, p).

    Point contact: K edges; soft finger: those and the two pure-torsion edges;
    frictionless: the normal. Moments are divided by ``torque_scale_m``.

    .. math::

        n + \mu (\cos\theta_k \, t_1 + \sin\theta_k \, t_2), \qquad \theta_k = 2\pi k / K

    Args:
        contacts: the contacts, object frame.
        edges: K, cone edges per contact.
        torque_scale_m: length the moments are divided by [m]; default
            `default_torque_scale`.

    Returns:
        The primitive wrenches as columns, shape (6, p).

    Raises:
        ConfigError: no contacts, an entry that is not a `Contact`, edges out
            of range, or a non-positive torque scale.
    """
    _check(contacts, edges)
    scale = _torque_scale(contacts, torque_scale_m)
    W = wrench_matrix(contacts)
    theta = 2.0 * np.pi * np.arange(edges) / edges
    columns = []
    for contact, sl in zip(contacts, column_slices([c.model for c in contacts]), strict=True):
        Wj = W[:, sl]
        if contact.model is ContactModel.FRICTIONLESS:
            columns.append(Wj[:, :1])
            continue
        k = contact.model.n_wrenches
        coeffs = np.zeros((k, edges))
        coeffs[0] = 1.0
        coeffs[1] = contact.mu * np.cos(theta)
        coeffs[2] = contact.mu * np.sin(theta)
        if contact.model is ContactModel.SOFT_FINGER:
            torsion = np.zeros((k, 2))
            torsion[0] = 1.0
            torsion[3] = (contact.torsion_mu, -contact.torsion_mu)
            coeffs = np.hstack([coeffs, torsion])
        columns.append(Wj @ coeffs)
    P = np.hstack(columns)
    P[3:] /= scale
    return P


def ferrari_canny_l1(
    contacts: Sequence[Contact],
    *,
    edges: int = DEFAULT_EDGES,
    torque_scale_m: float | None = None,
) -> GraspQuality:
    """Force closure and ε from the convex hull of the primitive wrenches (Qhull).

    Args:
        contacts: the contacts, object frame.
        edges: cone edges per contact.
        torque_scale_m: length the moments are divided by [m]; default
            `default_torque_scale`.

    Returns:
        Force closure and ε (0 without closure), with the scale and edges used.

    Raises:
        ConfigError: no contacts, an entry that is not a `Contact`, edges out
            of range, or a non-positive torque scale.
    """
    _check(contacts, edges)
    scale = _torque_scale(contacts, torque_scale_m)
    P = primitive_wrenches(contacts, edges=edges, torque_scale_m=scale)
    if wrench_rank(P) < 6:
        return GraspQuality(False, 0.0, scale, edges)
    try:
        hull = ConvexHull(P.T)
    except QhullError:
        return GraspQuality(False, 0.0, scale, edges)
    # Facet equations are [unit normal, offset] with normal·x + offset <= 0 inside,
    # so -offset is the distance of the origin from each facet.
    distance = -hull.equations[:, -1]
    epsilon = float(distance.min())
    closure = epsilon > 1e-12
    return GraspQuality(closure, epsilon if closure else 0.0, scale, edges)


def is_force_closure(contacts: Sequence[Contact], *, edges: int = DEFAULT_EDGES) -> bool:
    r"""Force closure by linear programming, independent of the hull.

    The primitive wrenches P positively span R^6 exactly when P has rank 6
    and some strictly positive combination of them is zero (HiGHS):

    .. math::

        \exists \lambda \ge 1 : \; P \lambda = 0

    Args:
        contacts: the contacts, object frame.
        edges: cone edges per contact.

    Returns:
        True when the contacts can resist any wrench.

    Raises:
        ConfigError: no contacts, an entry that is not a `Contact`, or edges out of range.
        GraspError: HiGHS rejects the problem data.
    """
    P = primitive_wrenches(contacts, edges=edges)
    if wrench_rank(P) < 6:
        return False
    h = new_highs()
    lp = highspy.HighsLp()
    n_rows, n_cols = P.shape
    lp.num_col_, lp.num_row_ = n_cols, n_rows
    lp.col_cost_ = np.zeros(n_cols)
    lp.col_lower_, lp.col_upper_ = np.ones(n_cols), np.full(n_cols, highspy.kHighsInf)
    lp.row_lower_ = lp.row_upper_ = np.zeros(n_rows)
    csc = sp.csc_matrix(P)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_, lp.a_matrix_.index_, lp.a_matrix_.value_ = csc.indptr, csc.indices, csc.data
    highs_check(h.passModel(lp), "passModel")
    highs_check(h.setOptionValue("presolve", "on"), "setOptionValue('presolve')")
    h.run()
    return bool(h.getModelStatus() == highspy.HighsModelStatus.kOptimal)
