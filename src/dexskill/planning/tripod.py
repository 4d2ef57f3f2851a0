"""A candidate tripod round an object: where its axis runs, where each pad meets it, and the preshape.

`TripodParams` are the planner's free variables; `design_tripod` turns them into
a `Tripod` from the object's own surface (ray casts on its geometry) and the
hand's in-plane inverse kinematics, or into the reason it cannot be built.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from dexskill.control import TRIPOD_PRESHAPE
from dexskill.hands import Finger, IKStatus, forward_kinematics
from dexskill.hands.allegro import (
    LOWER_LIMITS,
    PAD_LENGTH_M,
    PAD_RADIUS_M,
    PAD_WIDTH_M,
    TIP_CENTRE_DISTAL,
    UPPER_LIMITS,
)
from dexskill.hands.working_plane import solve_in_plane, to_plane
from dexskill.planning.pitch_reach import reach_status, solve_nearest_pitch
from dexskill.sim.object_geometry import ObjectGeometry

PADS = (Finger.INDEX, Finger.MIDDLE, Finger.THUMB)
"""The tripod's fingers, in the order of every per-finger array here."""

THUMB_ROTATION_RAD = 1.396
"""Thumb joint 12 at its upper limit: the thumb's plane faces index and middle."""

MIDDLE_ABDUCTION_OFFSET_RAD = -0.1
"""Middle joint 4 relative to index joint 0 [rad]: their planes splay a little apart."""

GAP_M = 0.004
"""How far each pad starts off the object's surface [m]: the hand closes onto it."""

CLOSE_M = 0.006
"""How far past its start each fingertip must be able to close [m]: the gap and a press."""

TURN_RAD = np.radians(15.0)
"""How far the closed tripod must be able to turn the object either way [rad]."""

TURN_STEP_RAD = np.radians(5.0)
MAX_TURN_RAD = np.radians(25.0)
"""The turning room is searched in steps of `TURN_STEP_RAD` up to this much either way [rad]."""

PRESS_TOWARDS_THUMB_M = 0.003
"""How far past the closed pose, towards the thumb, `_held_pitch_margin` presses index's and
middle's tips in both 15° turns [m]: the rotation controller moves each point by Δd towards the
thumb (at most 2 mm an iteration) and its in-plane IK holds the pitch."""

MIN_RAY_FACING = 0.6
"""Smallest cosine between a pad's approach in its plane and the surface normal it meets."""

_PITCH_STEPS = tuple(
    float(x) for x in np.concatenate([[0.0], np.outer(np.arange(1, 25) * 0.04, [1.0, -1.0]).ravel()])
)
"""Pitch offsets [rad] tried, nearest first, when a pad cannot face the surface square on."""

_THUMB_FIRST = (2, 0, 1)
"""`PADS` indices in the order `_solve_tips` solves them."""

_RAY_START_M = 0.3
_DPSI_RAD = 0.02
_DZ_M = 0.001


@dataclass(frozen=True)
class TripodParams:
    """The planner's variables: a placement of the object's axis and the pads round it.

    Attributes:
        axis_x_m: palm x of the point the axis passes through [m] (out of the palm).
        axis_z_m: palm z of that point [m] (along the fingers).
        thumb_plane_rad: thumb joint 13, which tilts the thumb's working plane [rad].
        abduction_rad: index joint 0 (middle's is `MIDDLE_ABDUCTION_OFFSET_RAD` lower) [rad].
        thumb_angle_rad: where the thumb's pad meets the cross-section, about the axis [rad].
        offset_rad: index's and middle's mean angle from opposite the thumb [rad].
        half_stagger_rad: half the angle between index and middle about the axis [rad].
        axial_m: where along the object's axis (its local z) the tripod's middle lies [m].
        roll_rad: the object's turn about its own axis [rad].
        tilt_across_rad: the object's own axis tilted off the turning axis, about the
            palm-plane direction across it [rad]: a flat or slanted face can then meet a
            pad square across it. 0 but in the planner's wide rounds.
        tilt_out_rad: the same about the direction out of the palm [rad].
        thumb_rotation_rad: thumb joint 12 [rad]; `THUMB_ROTATION_RAD`, its upper limit,
            but in the planner's wide rounds.
    """

    axis_x_m: float
    axis_z_m: float
    thumb_plane_rad: float
    abduction_rad: float
    thumb_angle_rad: float
    offset_rad: float
    half_stagger_rad: float
    axial_m: float
    roll_rad: float
    tilt_across_rad: float = 0.0
    tilt_out_rad: float = 0.0
    thumb_rotation_rad: float = THUMB_ROTATION_RAD

    @classmethod
    def from_vector(cls, x: np.ndarray) -> TripodParams:
        """The parameters from a vector in field order.

        Args:
            x: the values in the order of the fields: 9, or all 12.

        Returns:
            The parameters.
        """
        return cls(*(float(v) for v in x))

    def vector(self) -> np.ndarray:
        """The fields in order, (12,)."""
        return np.array(
            [
                self.axis_x_m,
                self.axis_z_m,
                self.thumb_plane_rad,
                self.abduction_rad,
                self.thumb_angle_rad,
                self.offset_rad,
                self.half_stagger_rad,
                self.axial_m,
                self.roll_rad,
                self.tilt_across_rad,
                self.tilt_out_rad,
                self.thumb_rotation_rad,
            ]
        )


@dataclass(frozen=True)
class PadPlacement:
    """Where one pad meets the object in a tripod.

    Attributes:
        finger: which finger.
        point_palm: the contact point on the object's surface, palm frame [m]. (3,)
        normal_palm: the surface's outward unit normal there, palm frame. (3,)
        pad_offset_m: the contact on the sensing area from its centre, across and
            along the finger, in metres of arc [m]. (2,)
        gap_m: how far the pad starts off the surface, along its normal [m].
    """

    finger: Finger
    point_palm: np.ndarray
    normal_palm: np.ndarray
    pad_offset_m: np.ndarray
    gap_m: float


@dataclass(frozen=True)
class Tripod:
    """A designed tripod: the preshape, the object's pose in the palm frame and the three contacts.

    Attributes:
        params: the variables it was designed from.
        q: the open preshape [rad], every pad `GAP_M` off the object. (16,)
        object_pos: the object frame's origin, palm frame [m]. (3,)
        object_quat: the object's orientation (w, x, y, z).
        contacts: the pads' contacts, in `PADS` order.
        q_reach: the joints with every tip `CLOSE_M` further in, and those closed tips
            turned `TURN_RAD` about the axis either way [rad]. (3, 16); only the
            preshape (1, 16) for a placement `design_tripod` did not finish.
        turn_room_rad: how far the closed tips can turn about the axis, counter-clockwise
            and clockwise, in steps of `TURN_STEP_RAD` up to `MAX_TURN_RAD` [rad]. (2,)
        held_pitch_margin_rad: how far index's and middle's in-plane joints keep from their
            limits, turned as the rotation controller turns them (`_held_pitch_margin`) [rad];
            -inf where such a pose is out of reach, inf where it was not solved.
    """

    params: TripodParams
    q: np.ndarray
    object_pos: np.ndarray
    object_quat: np.ndarray
    contacts: tuple[PadPlacement, ...]
    q_reach: np.ndarray
    turn_room_rad: np.ndarray
    held_pitch_margin_rad: float = float("inf")

    @property
    def R_palm_object(self) -> np.ndarray:
        """The object's rotation in the palm frame, (3, 3)."""
        return Rotation.from_quat(np.roll(self.object_quat, -1)).as_matrix()


def pad_travel_m(pad_offset_m: np.ndarray) -> np.ndarray:
    """What is left of the sensing area on each side of a contact, across and along [m].

    Args:
        pad_offset_m: the contact's offset from the centre, (2,) [m].

    Returns:
        (2,): half the area's width minus the offset across, half its length minus it along.
    """
    half = 0.5 * np.array([PAD_WIDTH_M, PAD_LENGTH_M])
    return half - np.abs(pad_offset_m)


def _plane_frames(params: TripodParams) -> tuple[np.ndarray, dict[Finger, np.ndarray]]:
    q = np.array(TRIPOD_PRESHAPE, dtype=float)  # the ring finger stays as the preshape folds it
    q[12], q[13] = params.thumb_rotation_rad, params.thumb_plane_rad
    q[0], q[4] = params.abduction_rad, params.abduction_rad + MIDDLE_ABDUCTION_OFFSET_RAD
    kin = forward_kinematics(q)
    return q, {f: kin.T_palm_plane(f) for f in PADS}


def _surface(
    geometry: ObjectGeometry, centres: np.ndarray, basis: np.ndarray, angle: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Surface points and outward normals [object frame] on rays from outside towards ``centres``.

    Ray k runs in the plane spanned by ``basis[k]`` (2, 3) towards ``centres[k]`` at
    ``angle[k]`` from the first basis vector; the normal comes from two neighbouring rays,
    one turned by a small angle, one moved along the object's z. Everything is (n, 3).
    """
    n = len(angle)
    dirs = []
    for a in (angle, angle + _DPSI_RAD):
        dirs.append(np.cos(a)[:, None] * basis[:, 0] + np.sin(a)[:, None] * basis[:, 1])
    radial = np.vstack([dirs[0], dirs[1], dirs[0]])
    shift = np.zeros((3 * n, 3))
    shift[2 * n :, 2] = _DZ_M
    origins = np.vstack([centres, centres, centres]) + shift + radial * _RAY_START_M
    t = geometry.ray_distance(origins, -radial)
    if not np.all(np.isfinite(t)) or np.any(t <= 0.0):
        return None
    points = origins - t[:, None] * radial
    p0, p1, p2 = points[:n], points[n : 2 * n], points[2 * n :]
    normal = np.cross(p1 - p0, p2 - p0)
    length = np.linalg.norm(normal, axis=1)
    if np.any(length < 1e-12):
        return None
    normal /= length[:, None]
    normal *= np.sign(np.einsum("ij,ij->i", normal, radial[:n]))[:, None]
    return p0, normal, radial[:n]


def _in_plane(vector: np.ndarray, normal: np.ndarray, *others: np.ndarray) -> np.ndarray:
    """``vector`` with its components along ``normal`` and ``others`` removed, unit length."""
    out = vector - (vector @ normal) * normal
    for other in others:
        out = out - (out @ other) * other
    return out / np.linalg.norm(out)


def design_tripod(
    geometry: ObjectGeometry,
    params: TripodParams,
    *,
    keep_placement: Callable[[Tripod], bool] | None = None,
) -> Tripod | str:
    """The tripod that ``params`` describe on this object, or why there is none.

    The object's axis (its local z) runs along the mean of the three working
    planes' normals through (``axis_x_m``, 0, ``axis_z_m``); each pad's contact
    is where a ray towards the axis at its angle enters the object, in its
    finger's plane; each fingertip's centre lies `GAP_M` plus the pad's radius
    off the surface along its normal, and index and middle turn their pads to
    face the surface as nearly as their joint limits allow.

    Args:
        geometry: the object's geometry (its ray casts).
        params: the placement.
        keep_placement: asked of the tripod as placed (the open preshape, its pose and
            contacts), before its room to close and turn is solved, which takes most of
            the time; a placement it rejects is returned as it is, with ``q_reach``
            holding only the preshape (1, 16) and ``turn_room_rad`` zeros.

    Returns:
        The tripod, or a short reason: which finger cannot reach, or that a ray
        misses the object.
    """
    q, planes = _plane_frames(params)
    axis = np.mean([T[:3, 1] * np.sign(T[1, 1]) for T in planes.values()], axis=0)
    axis /= np.linalg.norm(axis)
    e1 = np.array([1.0, 0.0, 0.0]) - axis[0] * axis
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    through = np.array([params.axis_x_m, 0.0, params.axis_z_m])
    along = np.array([(T[:3, 3] - through) @ T[:3, 1] / (axis @ T[:3, 1]) for T in planes.values()])
    mid = 0.5 * (along.min() + along.max())
    object_pos = through + (mid - params.axial_m) * axis
    c, s = np.cos(params.roll_rad), np.sin(params.roll_rad)
    x_obj = c * e1 + s * e2
    R = np.column_stack([x_obj, np.cross(axis, x_obj), axis])
    if params.tilt_across_rad != 0.0 or params.tilt_out_rad != 0.0:
        R = Rotation.from_rotvec(params.tilt_out_rad * e1 + params.tilt_across_rad * e2).as_matrix() @ R
    psi_thumb = params.thumb_angle_rad
    psi = np.array(
        [
            psi_thumb + np.pi + params.offset_rad - params.half_stagger_rad,
            psi_thumb + np.pi + params.offset_rad + params.half_stagger_rad,
            psi_thumb,
        ]
    )
    crossings = through + along[:, None] * axis[None, :]  # where the axis crosses each plane, palm frame
    centres = (crossings - object_pos) @ R
    basis = np.empty((3, 2, 3))
    for k, finger in enumerate(PADS):
        plane_normal = planes[finger][:3, 1]
        first = _in_plane(e1, plane_normal)
        basis[k] = np.array([first, _in_plane(e2, plane_normal, first)]) @ R
    surface = _surface(geometry, centres, basis, psi)
    if surface is None:
        return "a pad's ray misses the object"
    hits_obj, normals_obj, rays_obj = surface
    # Each fingertip's centre lies on its ray, GAP_M plus the pad's radius off the surface's tangent
    # plane there; the contact is the surface point under it, found by one more ray.
    facing = np.einsum("ij,ij->i", normals_obj, rays_obj)
    if np.any(facing < MIN_RAY_FACING):
        return "a pad would meet the surface too obliquely"
    centres_obj = hits_obj + ((PAD_RADIUS_M + GAP_M) / facing)[:, None] * rays_obj
    depth = geometry.ray_distance(centres_obj, -normals_obj)
    if not np.all(np.isfinite(depth)):
        return "a pad's ray misses the object"
    points = object_pos + (centres_obj - depth[:, None] * normals_obj) @ R.T
    normals = normals_obj @ R.T
    tip_centres = object_pos + centres_obj @ R.T
    solved = _solve_tips(planes, q, tip_centres, normals, exact_facing=True)
    if isinstance(solved, str):
        return solved
    q = solved
    kin = forward_kinematics(q)
    placed = []
    for k, finger in enumerate(PADS):
        towards = kin.T_palm_pad(finger)[:3, :3].T @ -normals[k]  # the contact's direction, pad frame
        across = PAD_RADIUS_M * float(np.arctan2(towards[0], towards[2]))
        lengthwise = PAD_RADIUS_M * float(np.arcsin(np.clip(towards[1], -1.0, 1.0)))
        placed.append(
            PadPlacement(
                finger, points[k], normals[k], np.array([across, lengthwise]), float(depth[k] - PAD_RADIUS_M)
            )
        )
    contacts = tuple(placed)
    quat = np.roll(Rotation.from_matrix(R).as_quat(), 1)
    if keep_placement is not None:
        as_placed = Tripod(params, q, object_pos, quat, contacts, q[None, :].copy(), np.zeros(2))
        if not keep_placement(as_placed):
            return as_placed
    # Room to close: each tip CLOSE_M further in along its normal.
    closed = _solve_tips(planes, q, tip_centres - CLOSE_M * normals, normals, exact_facing=True)
    if isinstance(closed, str):
        return f"cannot close: {closed}"
    # Room to turn: the closed tips turned about the axis either way. Whether a pose is reachable
    # does not depend on the pose it is reached from (every joint's range is under pi), so only the
    # turn of TURN_RAD, which the judge's joint margins read, is solved; the other steps are tested.
    turned = []
    room = np.zeros(2)
    pressed = tip_centres - CLOSE_M * normals
    for side, sign in enumerate((1.0, -1.0)):
        angle = 0.0
        while angle < MAX_TURN_RAD - 1e-9:
            spin = Rotation.from_rotvec(sign * (angle + TURN_STEP_RAD) * axis)
            moved, facing_normals = crossings + spin.apply(pressed - crossings), spin.apply(normals)
            if abs(angle + TURN_STEP_RAD - TURN_RAD) < 1e-9:
                result = _solve_tips(planes, closed, moved, facing_normals, exact_facing=True)
                if isinstance(result, str):
                    break
                turned.append(result)
            elif not _reaches(planes, closed, moved, facing_normals):
                break
            angle += TURN_STEP_RAD
        if angle < TURN_RAD - 1e-9:
            return f"no room to turn {'counter-' if sign > 0 else ''}clockwise"
        room[side] = angle
    held = _held_pitch_margin(planes, closed, crossings, pressed, axis)
    return Tripod(params, q, object_pos, quat, contacts, np.array([closed, *turned]), room, held)


def _held_pitch_margin(
    planes: dict[Finger, np.ndarray],
    closed: np.ndarray,
    crossings: np.ndarray,
    pressed: np.ndarray,
    axis: np.ndarray,
) -> float:
    """Index's and middle's joint margin [rad] as the rotation controller would turn them.

    Their closed tips turned `TURN_RAD` about the axis either way and moved
    `PRESS_TOWARDS_THUMB_M` towards the thumb's, solved as the controller solves them: the
    in-plane IK holding the closed pose's pitch, or where it cannot, running along a joint stop.
    Per finger and pose the second-smallest distance of its three in-plane joints to a limit:
    one joint may rest on its stop, the other two still place the tip; with two on their stops
    the finger can neither press nor turn. -inf if a pose is out of reach.
    """
    margin = float("inf")
    for sign in (1.0, -1.0):
        moved = crossings + Rotation.from_rotvec(sign * TURN_RAD * axis).apply(pressed - crossings)
        for k in (0, 1):
            finger = PADS[k]
            towards = moved[2] - moved[k]
            target = moved[k] + PRESS_TOWARDS_THUMB_M * towards / np.linalg.norm(towards)
            uv, _ = to_plane(planes[finger], target)
            result = solve_in_plane(
                finger, uv, closed[finger.joints], tool_distal=TIP_CENTRE_DISTAL[finger.value]
            )
            if result.q is None:
                return float("-inf")
            q, low, high = result.q[1:], LOWER_LIMITS[finger.joints][1:], UPPER_LIMITS[finger.joints][1:]
            margin = min(margin, float(np.sort(np.minimum(q - low, high - q))[1]))
    return margin


def _reaches(planes: dict[Finger, np.ndarray], q: np.ndarray, tips: np.ndarray, normals: np.ndarray) -> bool:
    """Whether `_solve_tips` (exact facing) finds joints for these tips; index and middle are not solved."""
    for k in _THUMB_FIRST:
        finger = PADS[k]
        T = planes[finger]
        uv, _ = to_plane(T, tips[k])
        tool = TIP_CENTRE_DISTAL[finger.value]
        if finger is Finger.THUMB:
            if solve_in_plane(finger, uv, q[finger.joints], tool_distal=tool).q is None:
                return False
            continue
        crest = T[:3, :3].T @ -normals[k]
        pitch = float(np.arctan2(-crest[2], crest[0]))
        if solve_in_plane(finger, uv, q[finger.joints], tool_distal=tool, pitch_rad=pitch).q is not None:
            continue  # square on: no need to look at other pitches
        if reach_status(finger, uv, q[finger.joints], tool, pitch) is not IKStatus.REACHABLE:
            return False
    return True


def _solve_tips(
    planes: dict[Finger, np.ndarray],
    q: np.ndarray,
    tips: np.ndarray,
    normals: np.ndarray,
    *,
    exact_facing: bool,
) -> np.ndarray | str:
    """Joints that put each fingertip's centre at ``tips[k]`` (palm), pads facing ``-normals[k]``.

    Where a pad cannot face square on, ``exact_facing`` finds the nearest facing the
    limits allow (about 1 ms a finger); otherwise the nearest on
    a ladder of `_PITCH_STEPS` (well under 1 ms), enough to tell whether a pose is reachable.
    The thumb, whose IK is closed-form, goes first: where it cannot reach, the other two
    need no search. The nearest facing comes from `solve_nearest_pitch`, the IK's own
    answer without its step-by-step scan (which took up to 2,500 solutions).
    """
    q = q.copy()
    for k in _THUMB_FIRST:
        finger = PADS[k]
        T = planes[finger]
        uv, _ = to_plane(T, tips[k])
        tool = TIP_CENTRE_DISTAL[finger.value]
        if finger is Finger.THUMB:
            result = solve_in_plane(finger, uv, q[finger.joints], tool_distal=tool)
        else:
            crest = T[:3, :3].T @ -normals[k]
            pitch = float(np.arctan2(-crest[2], crest[0]))
            if exact_facing:
                result = solve_nearest_pitch(finger, uv, q[finger.joints], tool, pitch)
            for step in () if exact_facing else _PITCH_STEPS:
                result = solve_in_plane(
                    finger, uv, q[finger.joints], tool_distal=tool, pitch_rad=pitch + step
                )
                if result.q is not None:
                    break
        if result.q is None:
            return f"the {finger.label} finger cannot reach its contact ({result.status.value})"
        q[finger.joints] = result.q
    return q
