"""How far the object has turned, from touch and joints alone (beyond seed 001, which could not say).

While a contact sticks, the object's material point at the contact moves with
the fingertip's material point there, whatever the object's shape. Between two
iterations the sensed contacts give those fingertip points (tactile
barycentre, placed on the fingertip by the measured joints); the joint angles
at the other end of the increment say where each has gone. A rigid motion of
the object — a translation δt and a rotation g — must explain those
displacements δ_i:

    δt + g × (c_i − c̄) = δ_i      for each contact i, all three components

The normal components count as much as the tangential ones: the fingertip
stays on the object, so where it goes along the normal the object's surface
goes too, and the simulated contacts are stiff (along the normal the
fingertip's and the object's points part by 0.01–0.1 mm per iteration in the
experiment's runs, against 0.2–1 mm of motion). Three contacts' tangent
planes alone — six equations, six unknowns, the first version of this
estimate — were nearly singular: index and middle press side by side with
almost parallel normals and the thumb opposes them, so a turn about the palm's
y axis, about the point where the contacts' tangent lines cross, moves every
contact nearly along its normal. The turn about y, the one the experiment
wants, lay along a singular value up to a hundred times smaller than the
others, and came out of measurement error amplified as much. With the normal
rows the nine equations fit a rigid displacement to three points, solved in
closed form (:func:`fit_rigid_displacement`).

Rolling: the barycentre moves over the pad as the fingertip rolls on the
object. After a roll s the fingertip's material point that touched at the
start has lifted off the object's by s² (κ_tip + κ_object) / 2 along the
normal, a one-sided error of a few % of the normal motion here. The point that
touches at the end of the increment had not yet come down by as much, the
opposite error. :func:`contact_displacements` follows the fingertip's point
midway between the two (in the fingertip's frame), whose displacement is the
mean of theirs: the second-order terms cancel, and no curvature need be
known. Placed halfway along their paths, the displacements give the
increment's finite rotation exactly (its Gibbs vector g) rather than to first
order.

The increments are composed into the object's rotation, and its turn about the
palm's y axis is read from that as the swing–twist angle, the same measure the
experiment takes of the simulator's truth. Solving for the full rotation
matters: a turn about y alone would have to absorb the object's small tilts
about x and z, and overshoots by half again (measured). An increment during
which a finger lost or found its contact is skipped (and counted). Slip breaks
the assumption, and with three contacts it cannot be told from a turn: the
nine equations leave three residuals, but a sliding contact's error lies
mostly in the span of the six unknowns (down-weighting the contact with the
largest tangential residual did not help, measured). The error that results
is what the experiment reports.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from dexskill.control.touch import SensedContact, sense_contact
from dexskill.devices.tactile import TactileFrame
from dexskill.grasp.contact import default_tangent
from dexskill.hands.allegro import (
    PAD_CENTRE_DISTAL,
    R_DISTAL_PAD,
    Finger,
    HandKinematics,
    forward_kinematics,
    pad_surface,
)

_EYE3 = np.eye(3)
_EYE3.setflags(write=False)


def rigid_increment(
    before: Sequence[SensedContact], after_points: Sequence[np.ndarray], *, normal_weight: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares (δt [m] (3,), δω [rad] (3,)) from contacts and where their fingertip points went.

    Each contact gives two equations in its tangent plane and, weighted by
    ``normal_weight``, one along its normal. 0 (the default) reads the normal
    components as pad compression and ignores them; 1 weighs every component
    alike and is the fit :func:`fit_rigid_displacement` solves in closed form,
    the one :class:`RotationEstimator` uses.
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
    """The rigid motion (δt [m] (3,), g (3,)) closest to point displacements.

    ``points_palm`` (n, 3) [m] and ``displacements`` (n, 3) [m], n ≥ 3 points
    not on one line. Minimises Σ |δt + g × r_i − δ_i|² with r_i measured from
    the points' centroid: δt is the mean displacement, and g solves
    J g = Σ r_i × δ_i with J = Σ (|r_i|² I − r_i r_iᵀ), the points' inertia
    tensor about their centroid (unit masses), which is singular only for
    collinear points.

    Placed at their starting points, the displacements give the rotation
    vector to first order. Placed halfway along their paths they give the
    rotation's Gibbs vector g = 2 tan(θ/2) n exactly, because a rigid motion
    x ↦ R x + t moves every point by g × (x + R x + t)/2 plus a constant
    (Cayley: R − I = [g]× (I + R)/2); :func:`rotation_from_gibbs` turns it
    into the rotation.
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
    """Where (n, 3) [m] — halfway — and by how much (n, 3) [m] the fingertips' touching material points moved.

    ``p_distal_start`` and ``p_distal_end`` (n, 3) [m] are each contact's point
    in its fingertip's (distal link's) frame at the two ends of the increment;
    ``R_palm_distal_*`` (n, 3, 3) and ``p_palm_distal_*`` (n, 3) [m] the distal
    links' poses in the palm frame then.

    Two material points of each fingertip are followed: a, under the contact
    at the start, and b, under it at the end. After a roll s, a has lifted off
    the object's point it touched by s² (κ_tip + κ_object) / 2 along the
    normal, and b had not yet come down onto its own by as much: the two
    errors are equal and opposite, and the mean of the two displacements is
    free of them to second order. A link's motion is affine in the point it
    carries, so that mean is the displacement of one material point, the
    fingertip's point midway between a and b. Its position is returned halfway
    along its path, where :func:`fit_rigid_displacement` reads a finite
    rotation exactly.
    """
    p_mid = 0.5 * (np.asarray(p_distal_start, dtype=float) + np.asarray(p_distal_end, dtype=float))
    start = p_palm_distal_start + np.einsum("nij,nj->ni", R_palm_distal_start, p_mid)
    end = p_palm_distal_end + np.einsum("nij,nj->ni", R_palm_distal_end, p_mid)
    return 0.5 * (start + end), end - start


def rotation_from_gibbs(g: np.ndarray) -> np.ndarray:
    """The rotation (3, 3) whose Gibbs vector is g = 2 tan(θ/2) n (3,).

    Cayley's formula: R = I + (2 / (1 + |g|²/4)) ([h]× + [h]×²) with h = g/2,
    the rotation of the unnormalised quaternion (1, h).
    """
    x, y, z = (0.5 * float(v) for v in g)
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return _EYE3 + (2.0 / (1.0 + x * x + y * y + z * z)) * (K + K @ K)


def twist_about_y(R: np.ndarray) -> float:
    """The swing–twist angle [rad] of a rotation matrix about the palm's y axis, in (−π, π].

    The twist is 2 atan2(q_y, q_w) of the rotation's quaternion taken with
    q_w ≥ 0. As 4 q_w² = 1 + tr R and 4 q_w q_y = R₀₂ − R₂₀, that is
    2 atan2(R₀₂ − R₂₀, 1 + tr R), with no quaternion to build.
    """
    return float(2.0 * np.arctan2(R[0, 2] - R[2, 0], 1.0 + R[0, 0] + R[1, 1] + R[2, 2]))


@dataclass
class RotationEstimator:
    """Accumulates the object's turn about the palm's y axis [rad] from successive (q, frames)."""

    fingers: tuple[Finger, ...] = (Finger.INDEX, Finger.MIDDLE, Finger.THUMB)
    angle_rad: float = field(init=False, default=0.0)
    max_increment_rad: float = 0.1
    """An increment larger than this (≈ 6°) is a contact sliding away, not a turn.

    One iteration turns the object by 1–3° about y, and near the end of a phase
    it can also tilt by up to 3° about x: a 3° bound dropped real increments.
    """
    R_turned: np.ndarray = field(init=False, default_factory=lambda: np.eye(3))
    updates: int = field(init=False, default=0)
    skipped: int = field(init=False, default=0)
    _touching: tuple[Finger, ...] = field(init=False, default=())
    _p_distal: np.ndarray = field(init=False, default_factory=lambda: np.zeros((0, 3)))
    """The touching fingers' contact points in their distal frames [m], (len(_touching), 3)."""
    _R_palm_distal: np.ndarray = field(init=False, default_factory=lambda: np.zeros((0, 3, 3)))
    _p_palm_distal: np.ndarray = field(init=False, default_factory=lambda: np.zeros((0, 3)))
    """The touching fingers' distal-link poses in the palm frame, (len(_touching), 3, 3) and (…, 3) [m]."""
    _kin: HandKinematics | None = field(init=False, default=None)
    _frames: Sequence[TactileFrame] = field(init=False, default=())
    _contacts: list[SensedContact] | None = field(init=False, default=None)

    def reset(self, q: np.ndarray, frames: Sequence[TactileFrame]) -> None:
        """Start from zero at this configuration."""
        self.angle_rad = 0.0
        self.R_turned = np.eye(3)
        self.updates = 0
        self.skipped = 0
        self._remember(forward_kinematics(q), frames)

    @property
    def contacts(self) -> list[SensedContact]:
        """The contacts sensed at the last reset or update (placed on first use: update needs less)."""
        if self._contacts is None:
            self._contacts = []
            if self._kin is not None:
                for finger in self._touching:
                    contact = self._frames[finger.value].contact()
                    if contact is not None:
                        self._contacts.append(sense_contact(finger, contact, self._kin))
        return list(self._contacts)

    def _remember(self, kin: HandKinematics, frames: Sequence[TactileFrame]) -> None:
        """Keep the touching fingers and their contacts' material points for the next increment."""
        touching, points_pad = [], []
        for finger in self.fingers:
            contact = frames[finger.value].contact()
            if contact is not None:
                touching.append(finger)
                points_pad.append(contact.point_pad[:2])
        self._touching = tuple(touching)
        index = [f.value for f in touching]
        on_pad, _normals = pad_surface(np.array(points_pad).reshape(-1, 2))
        self._p_distal = on_pad @ R_DISTAL_PAD.T + PAD_CENTRE_DISTAL[index]
        self._R_palm_distal = kin.R_palm_link[index, 3]
        self._p_palm_distal = kin.p_palm_link[index, 3]
        self._kin = kin
        self._frames = frames
        self._contacts = None

    def update(self, q: np.ndarray, frames: Sequence[TactileFrame]) -> float:
        """Move on to the new measurement; returns the accumulated angle [rad].

        An increment counts only when every finger touched at both ends of it: a
        contact that was lost (or has just been made) was not sticking, and two
        contacts alone let a roll about the line between them pass for a turn.
        """
        touching_start, p_distal_start = self._touching, self._p_distal
        R_start, p_start = self._R_palm_distal, self._p_palm_distal
        self._remember(forward_kinematics(q), frames)
        if len(touching_start) == len(self.fingers) == len(self._touching):
            points, deltas = contact_displacements(
                p_distal_start, self._p_distal, R_start, p_start, self._R_palm_distal, self._p_palm_distal
            )
            _dt, gibbs = fit_rigid_displacement(points, deltas)
            # |g| = 2 tan(θ/2) ≥ θ, and within 0.1 % of it below 6°.
            if math.sqrt(float(gibbs @ gibbs)) <= self.max_increment_rad:
                self.R_turned = rotation_from_gibbs(gibbs) @ self.R_turned
                self.angle_rad = twist_about_y(self.R_turned)
                self.updates += 1
                return self.angle_rad
        self.skipped += 1
        return self.angle_rad
