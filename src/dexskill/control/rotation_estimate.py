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
about x and z, and overshoots by half again (measured).

Two contacts: when the thumb lets go (the heavy objects, at the end of a
turn) index and middle alone still hold the object, and it goes on turning —
3–4° in that one iteration, then back by as much while the hand holds. Their
displacements give every rotation but the one about the line between them,
and that line lies along the palm's y axis: the very turn wanted. Skipped,
those increments were the whole of the mass-2 runs' error. The turn about the
line is read from the contacts' normals instead (:func:`turn_about_contact_line`,
with ``two_contact_turns``): the fingertip's normal at the contact, placed by
the tactile barycentre and the joints, is the object's surface normal there,
and it turns with the object. On a flat face it turns exactly as much; on a
convex one the contact also rolls over the object, whose curvature is not
known, and of the object's turn relative to the fingertip the normal follows
only 1/(1 + κ_object/κ_tip): without slip the reading errs low, not high. It
is noisier than the displacements (the barycentre's path over the pad is
short), so it is used only where they cannot see. An increment with fewer
than two contacts, or with two when ``two_contact_turns`` is off, is skipped
(and counted). Slip breaks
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

from dexskill.control.force_regulation import REGULATED_FINGERS
from dexskill.control.touch import SensedContact, sense_contact
from dexskill.core.errors import ConfigError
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


@dataclass(frozen=True, eq=False)
class ContactLineTurn:
    """An increment read from two contacts: its Gibbs vector, across their line and along it.

    ``line_u`` (3,) is the unit vector from the first contact's point to the second's;
    ``across`` (3,) the part g⊥ square to it, from the displacements; ``along`` = 2 tan(θ/2)
    the part along it, from the normals' turn θ [rad].
    """

    across: np.ndarray
    along: float
    line_u: np.ndarray

    @property
    def gibbs(self) -> np.ndarray:
        """The whole increment's Gibbs vector g = g⊥ + 2 tan(θ/2) u (3,)."""
        return self.across + self.along * self.line_u


def turn_about_contact_line(
    points_palm: np.ndarray,
    displacements: np.ndarray,
    normals_start_palm: np.ndarray,
    normals_end_palm: np.ndarray,
) -> ContactLineTurn:
    """The increment from two contacts (their points and normals), split about their line.

    ``points_palm`` (2, 3) [m] and ``displacements`` (2, 3) [m] are as
    :func:`fit_rigid_displacement` takes them (placed halfway); the normals
    (2, 3) are the contacts' unit normals at the start and the end. With u the
    unit vector along the line between the points (length L), the rotation
    across the line is exact from the displacements, g⊥ = u × (δ₁ − δ₀) / L
    (δ₁ − δ₀ = g × (p₁ − p₀) for a rigid motion). Along the line they say
    nothing; there the turn θ is the mean turn of the two normals about u
    once g⊥'s rotation is taken out of them, and g = g⊥ + 2 tan(θ/2) u
    (exact for a turn about the line alone, second order otherwise). The
    normals turn with the object where it is flat under the contact and less
    where it curves (the module docstring).
    """
    points = np.asarray(points_palm, dtype=float)
    deltas = np.asarray(displacements, dtype=float)
    if points.shape != (2, 3) or deltas.shape != (2, 3):
        raise ValueError(
            f"need two points and displacements of shape (2, 3), got {points.shape} and {deltas.shape}"
        )
    line = points[1] - points[0]
    length = math.sqrt(float(line @ line))
    if length < 1e-6:
        raise ValueError("the two contacts coincide: no line between them")
    u = line / length
    g_across = np.cross(u, deltas[1] - deltas[0]) / length
    # A normal not square to the line turns about it under g⊥ too: take that turn out first.
    across = rotation_from_gibbs(g_across)
    turns = []
    for a, b in zip(
        np.asarray(normals_start_palm, dtype=float), np.asarray(normals_end_palm, dtype=float), strict=True
    ):
        a = across @ a
        a = a - (a @ u) * u
        b = b - (b @ u) * u
        turns.append(math.atan2(float(u @ np.cross(a, b)), float(a @ b)))
    theta = 0.5 * (turns[0] + turns[1])
    return ContactLineTurn(g_across, 2.0 * math.tan(0.5 * theta), u)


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

    fingers: tuple[Finger, ...] = REGULATED_FINGERS
    angle_rad: float = field(init=False, default=0.0)
    max_increment_rad: float = 0.1
    """An increment larger than this (≈ 6°) is a contact sliding away, not a turn.

    One iteration turns the object by 1–3° about y, and near the end of a phase
    it can also tilt by up to 3° about x: a 3° bound dropped real increments.
    """
    two_contact_turns: bool = False
    """Count an increment over which only two fingers touched, the turn about their line read
    from their normals (:func:`turn_about_contact_line`); off, such increments are skipped."""
    max_normal_turn_rad: float = 0.3
    """With two contacts, the largest increment (≈ 17°) that counts: its turn about their line is read
    from the normals, which a sliding contact does not inflate as it does displacements.

    When the thumb slides over an edge of the flat-faced jar, the object spins 14° in one
    iteration under index and middle, and their normals turn by as much (docs/rotation.md).
    """
    R_turned: np.ndarray = field(init=False, default_factory=lambda: np.eye(3))
    updates: int = field(init=False, default=0)
    skipped: int = field(init=False, default=0)
    _touching: tuple[Finger, ...] = field(init=False, default=())
    _p_distal: np.ndarray = field(init=False, default_factory=lambda: np.zeros((0, 3)))
    """The touching fingers' contact points in their distal frames [m], (len(_touching), 3)."""
    _n_distal: np.ndarray = field(init=False, default_factory=lambda: np.zeros((0, 3)))
    """Their contact normals in the distal frames, (len(_touching), 3)."""
    _R_palm_distal: np.ndarray = field(init=False, default_factory=lambda: np.zeros((0, 3, 3)))
    _p_palm_distal: np.ndarray = field(init=False, default_factory=lambda: np.zeros((0, 3)))
    """The touching fingers' distal-link poses in the palm frame, (len(_touching), 3, 3) and (…, 3) [m]."""
    _kin: HandKinematics | None = field(init=False, default=None)
    _frames: Sequence[TactileFrame] = field(init=False, default=())
    _contacts: list[SensedContact] | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        for name in ("max_increment_rad", "max_normal_turn_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 < value < math.pi):
                raise ConfigError(f"{name} must lie in (0, π) rad, got {value}")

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
        on_pad, normals = pad_surface(np.array(points_pad).reshape(-1, 2))
        self._p_distal = on_pad @ R_DISTAL_PAD.T + PAD_CENTRE_DISTAL[index]
        self._n_distal = normals @ R_DISTAL_PAD.T
        self._R_palm_distal = kin.R_palm_link[index, 3]
        self._p_palm_distal = kin.p_palm_link[index, 3]
        self._kin = kin
        self._frames = frames
        self._contacts = None

    def update(self, q: np.ndarray, frames: Sequence[TactileFrame]) -> float:
        """Move on to the new measurement; returns the accumulated angle [rad].

        An increment counts when every finger touched at both ends of it. With
        ``two_contact_turns`` one over which two fingers touched at both ends
        counts too (the third lost, found, or missing throughout), its turn
        about their line read from their normals; otherwise it is skipped: a
        contact that was lost (or has just been made) was not sticking, and
        two contacts' displacements alone leave the turn about the line
        between them unseen.
        """
        touching_start, p_distal_start, n_distal_start = self._touching, self._p_distal, self._n_distal
        R_start, p_start = self._R_palm_distal, self._p_palm_distal
        self._remember(forward_kinematics(q), frames)
        increment: np.ndarray | ContactLineTurn | None = None
        if len(touching_start) == len(self.fingers) == len(self._touching) >= 3:
            points, deltas = contact_displacements(
                p_distal_start, self._p_distal, R_start, p_start, self._R_palm_distal, self._p_palm_distal
            )
            _dt, increment = fit_rigid_displacement(points, deltas)
        elif self.two_contact_turns:
            both = [f for f in touching_start if f in self._touching]
            if len(both) == 2:
                a = [touching_start.index(f) for f in both]
                b = [self._touching.index(f) for f in both]
                R_end = self._R_palm_distal[b]
                points, deltas = contact_displacements(
                    p_distal_start[a],
                    self._p_distal[b],
                    R_start[a],
                    p_start[a],
                    R_end,
                    self._p_palm_distal[b],
                )
                increment = turn_about_contact_line(
                    points,
                    deltas,
                    np.einsum("nij,nj->ni", R_start[a], n_distal_start[a]),
                    np.einsum("nij,nj->ni", R_end, self._n_distal[b]),
                )
        if increment is not None and self.plausible(increment):
            gibbs = increment.gibbs if isinstance(increment, ContactLineTurn) else increment
            self.R_turned = rotation_from_gibbs(gibbs) @ self.R_turned
            self.angle_rad = twist_about_y(self.R_turned)
            self.updates += 1
            return self.angle_rad
        self.skipped += 1
        return self.angle_rad

    def plausible(self, increment: np.ndarray | ContactLineTurn) -> bool:
        """Whether an increment is a turn rather than a contact sliding away.

        |g| = 2 tan(θ/2) ≥ θ, within 0.1 % of it below 6°. With three contacts (a Gibbs
        vector (3,)) the whole increment is bounded by ``max_increment_rad``; with two
        (a :class:`ContactLineTurn`), only the part across their line (from
        displacements) is, and the turn about the line (from the normals) by
        ``max_normal_turn_rad``.
        """
        if not isinstance(increment, ContactLineTurn):
            return math.sqrt(float(increment @ increment)) <= self.max_increment_rad
        across = increment.across
        return math.sqrt(float(across @ across)) <= self.max_increment_rad and abs(
            increment.along
        ) <= 2.0 * math.tan(0.5 * self.max_normal_turn_rad)
