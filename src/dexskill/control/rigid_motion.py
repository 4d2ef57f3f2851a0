"""The rigid motion of the object that explains where the touching fingertip points went.

:func:`contact_displacements` follows each fingertip's material point at its
contact over one increment; :func:`fit_rigid_displacement` fits the rigid
motion to those displacements in closed form; :func:`rigid_increment` is the
weighted least-squares fit it replaced, kept for comparison. docs/rotation.md
derives both.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dexskill.control.touch import SensedContact
from dexskill.grasp.contact import default_tangent

_EYE3 = np.eye(3)
_EYE3.setflags(write=False)


def rigid_increment(
    before: Sequence[SensedContact], after_points: Sequence[np.ndarray], *, normal_weight: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    r"""The least-squares rigid increment from contacts and where their fingertip points went.

    Each contact i at c_i, with tangents t₁, t₂ and normal n, gives the rows

    .. math::

        w\, t \cdot (\delta t + \delta\omega \times r_i) = w\, t \cdot \delta_i,
        \qquad r_i = c_i - \bar c

    for t = t₁, t₂ (w = 1) and t = n (w = ``normal_weight``). 0 reads the normal
    components as pad compression and ignores them; 1 weighs every component
    alike and is the fit :func:`fit_rigid_displacement` solves in closed form,
    the one :class:`dexskill.control.RotationEstimator` uses.

    Args:
        before: the contacts at the start of the increment, at least three.
        after_points: where each contact's fingertip point went, palm frame [m] (3,) each.
        normal_weight: the weight of the normal rows, finite and ≥ 0.

    Returns:
        (δt [m] (3,), δω [rad] (3,)): the translation and the rotation vector.

    Raises:
        ValueError: fewer than three contacts, or a negative or non-finite ``normal_weight``.
    """
    if len(before) < 3:
        raise ValueError("a rigid increment needs at least three contacts")
    if not (np.isfinite(normal_weight) and normal_weight >= 0):
        raise ValueError(f"normal_weight must be a finite number ≥ 0, got {normal_weight}")
    centre = np.mean([c.p_palm for c in before], axis=0)
    rows, rhs = [], []
    for contact, moved in zip(before, after_points, strict=True):
        delta = np.asarray(moved) - contact.p_palm
        t1 = default_tangent(contact.normal_palm)
        t2 = np.cross(contact.normal_palm, t1)
        r = contact.p_palm - centre
        for t, weight in ((t1, 1.0), (t2, 1.0), (contact.normal_palm, normal_weight)):
            if weight > 0:
                rows.append(weight * np.concatenate([t, np.cross(r, t)]))  # t · (δω × r) = δω · (r × t)
                rhs.append(weight * (t @ delta))
    solution, *_ = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)
    return solution[:3], solution[3:]


def fit_rigid_displacement(
    points_palm: np.ndarray, displacements: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    r"""The rigid motion closest to point displacements, in closed form.

    With r_i measured from the points' centroid it minimises

    .. math::

        \sum_i |\delta t + g \times r_i - \delta_i|^2:
        \qquad \delta t = \operatorname{mean}_i \delta_i, \qquad
        J g = \sum_i r_i \times \delta_i, \qquad
        J = \sum_i \left(|r_i|^2 I - r_i r_i^\top\right)

    J is the points' inertia tensor about their centroid (unit masses),
    singular only for collinear points. Placed at their starting points, the
    displacements give the rotation vector to first order; placed halfway
    along their paths (:func:`contact_displacements`), the rotation's Gibbs
    vector g = 2 tan(θ/2) n exactly (docs/rotation.md), which
    :func:`dexskill.control.gibbs.rotation_from_gibbs` turns into the rotation.

    Args:
        points_palm: the points, n ≥ 3 not on one line, palm frame [m] (n, 3).
        displacements: their displacements [m] (n, 3).

    Returns:
        (δt [m] (3,), g (3,)): the translation and the Gibbs vector.

    Raises:
        ValueError: the shapes are not (n, 3) alike with n ≥ 3.
    """
    points = np.asarray(points_palm, dtype=float)
    deltas = np.asarray(displacements, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or points.shape != deltas.shape or len(points) < 3:
        raise ValueError(
            f"need n ≥ 3 points and displacements of shape (n, 3), got {points.shape} and {deltas.shape}"
        )
    n = len(points)
    r = points - points.sum(axis=0) / n
    S = r.T @ r
    J = (S[0, 0] + S[1, 1] + S[2, 2]) * _EYE3 - S
    # Σ r_i × (δ_i − δt) = Σ r_i × δ_i (as Σ r_i = 0): the axial vector of M − Mᵀ, M = Σ r_i δ_iᵀ.
    M = r.T @ deltas
    moment = np.array([M[1, 2] - M[2, 1], M[2, 0] - M[0, 2], M[0, 1] - M[1, 0]])
    return deltas.sum(axis=0) / n, np.linalg.solve(J, moment)


def contact_displacements(
    p_distal_start: np.ndarray,
    p_distal_end: np.ndarray,
    R_palm_distal_start: np.ndarray,
    p_palm_distal_start: np.ndarray,
    R_palm_distal_end: np.ndarray,
    p_palm_distal_end: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Where (halfway) and by how much the fingertips' touching material points moved.

    Each fingertip's point followed is the one midway, in the fingertip's
    frame, between where its contact was at the start and at the end of the
    increment: the rolling's second-order errors of the two cancel, and no
    curvature need be known (docs/rotation.md).

    Args:
        p_distal_start: each contact's point in its distal link's frame at the start [m] (n, 3).
        p_distal_end: the same at the end [m] (n, 3).
        R_palm_distal_start: the distal links' orientations in the palm frame at the start (n, 3, 3).
        p_palm_distal_start: their origins in the palm frame at the start [m] (n, 3).
        R_palm_distal_end: their orientations at the end (n, 3, 3).
        p_palm_distal_end: their origins at the end [m] (n, 3).

    Returns:
        (points [m] (n, 3), displacements [m] (n, 3)): the followed points
        halfway along their paths, where :func:`fit_rigid_displacement` reads a
        finite rotation exactly, and their displacements, palm frame.
    """
    p_mid = 0.5 * (np.asarray(p_distal_start, dtype=float) + np.asarray(p_distal_end, dtype=float))
    start = p_palm_distal_start + np.einsum("nij,nj->ni", R_palm_distal_start, p_mid)
    end = p_palm_distal_end + np.einsum("nij,nj->ni", R_palm_distal_end, p_mid)
    return 0.5 * (start + end), end - start
