"""Where a hand's fingers meet an object: contacts moved onto the surface and into each finger's reach.

:func:`surface_along` moves points onto the surface along their normals (ray casts, with
the surface's own normal from three of them); :func:`reachable_shift` walks each contact
to where its finger's tip reaches it, or finds the nearest surface point a sampled
posture touches with its pad; :func:`palm_gap_m` says how far an object starts above the
palm. :mod:`dexskill.skills.transfer` uses them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from dexskill.sim.contact_kernels import SIN_HALF_ALONG, TAN_HALF_ACROSS
from dexskill.sim.object_geometry import ObjectGeometry
from dexskill.skills.clearance import LinkClearance
from dexskill.skills.hand_ik import HandIK
from dexskill.skills.phases import tangent_frames

FloatArray = NDArray[np.float64]

REACH_TOLERANCE_M = 0.003
"""A contact whose tip stays farther than this from its target is out of reach [m]."""

LINK_OVERLAP_M = 0.002
"""A finger whose links sink deeper than this into the object does not reach it there [m]."""

_RAY_BACK_M = 0.03
_PLACEMENT_STEPS = 8
_REACH_SAMPLES = 1500
_TOUCH_BAND_M = 0.004
_PAD_FACING_COS = 0.5
_NORMAL_PROBE_M = 0.001


def surface_along(
    geometry: ObjectGeometry, points: FloatArray, normals: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Each point moved onto the surface along its inward normal, with the surface's normal there.

    Args:
        geometry: the object.
        points: points near the surface, object frame [m] (n, 3).
        normals: their inward unit normals (n, 3).

    Returns:
        Surface points [m] (n, 3) and inward unit normals (n, 3); NaN rows where a ray misses.
    """
    n_pts = points.shape[0]
    tangents = tangent_frames(normals)  # (n, 2, 3)
    offsets = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]) * _NORMAL_PROBE_M
    origins = (
        points[:, None, :] - normals[:, None, :] * _RAY_BACK_M + np.einsum("pj,njk->npk", offsets, tangents)
    ).reshape(-1, 3)
    dirs = np.repeat(normals, 3, axis=0)
    t = geometry.ray_distance(origins, dirs).reshape(n_pts, 3)
    t = np.where(np.isfinite(t), t, np.nan)
    hits = origins.reshape(n_pts, 3, 3) + t[..., None] * normals[:, None, :]
    surface = hits[:, 0]
    cross = np.cross(hits[:, 1] - hits[:, 0], hits[:, 2] - hits[:, 0])
    length = np.linalg.norm(cross, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        inward = cross / length
    flip = np.einsum("ij,ij->i", inward, normals) < 0
    inward[flip] *= -1
    bad = ~np.isfinite(t).all(axis=1) | (length[:, 0] < 1e-12)
    surface[bad] = np.nan
    inward[bad] = np.nan
    return surface, inward


def reachable_shift(
    ik: HandIK,
    geometry: ObjectGeometry,
    fingers: tuple[int, ...],
    firsts: list[int],
    points: FloatArray,
    normals: FloatArray,
    object_pos: FloatArray,
    R_t: Rotation,
    preset: dict[int, tuple[FloatArray, FloatArray]],
    q_start: FloatArray,
    clearance: LinkClearance | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """How far to move each contact for its finger to reach it where it first touches.

    A finger that falls short stops at its nearest posture; the surface point under that
    tip becomes the contact, and the search repeats from there. Where that fails, the
    surface point nearest the contact that a sampled posture touches with its pad.

    Args:
        ik: the hand's kinematics.
        geometry: the object.
        fingers: the finger of each contact column.
        firsts: each column's first touching sample.
        points: the contacts, object frame [m] (m, c, 3).
        normals: their inward unit normals (m, c, 3).
        object_pos: the object's path, palm frame [m] (m, 3).
        R_t: its orientation per sample.
        preset: columns that start from a given point and normal (a planned contact) and
            are only refined, not searched.
        q_start: the posture every search starts from [rad] (16,).
        clearance: when given, a posture whose finger's links sink into the object counts
            as out of reach, and the search keeps to postures clear of it.

    Returns:
        The shift of each contact, object frame [m] (c, 3); the surface's inward normal at
        each moved contact (c, 3); how far each tip stays from it [m] (c,); the posture
        that reaches them [rad] (16,), a warm start for the path.
    """
    rng = np.random.default_rng(0)
    cols = len(fingers)
    shift = np.zeros((cols, 3))
    short = np.zeros(cols)
    moved_normals = np.zeros((cols, 3))
    seed = np.asarray(q_start, dtype=float).copy()
    for col in range(cols):
        q = np.asarray(q_start, dtype=float).copy()
        row = firsts[col]
        R = R_t[row].as_matrix()
        p, n = preset.get(col, (points[row, col].copy(), normals[row, col].copy()))
        p, n, q, error = _refine(ik, geometry, fingers[col], p, n, q, object_pos[row], R)
        quat = R_t[row].as_quat(scalar_first=True)
        blocked = clearance is not None and (
            clearance.deepest_m(q, object_pos[row], quat, fingers[col]) > LINK_OVERLAP_M
        )
        if (error > REACH_TOLERANCE_M or blocked) and col not in preset:
            found = _nearest_reachable(
                ik, geometry, fingers[col], p, object_pos[row], R, rng, clearance=clearance
            )
            if found is not None:
                p, n, q, error = _refine(ik, geometry, fingers[col], *found, object_pos[row], R)
        shift[col] = p - points[row, col]
        moved_normals[col] = n
        short[col] = error
        seed[4 * fingers[col] : 4 * fingers[col] + 4] = q[4 * fingers[col] : 4 * fingers[col] + 4]
    return shift, moved_normals, short, seed


def _refine(
    ik: HandIK,
    geometry: ObjectGeometry,
    finger: int,
    p: FloatArray,
    n: FloatArray,
    q: FloatArray,
    pos: FloatArray,
    R: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, float]:
    """Walk a contact to where the finger's tip reaches: solve, put the contact under the tip, repeat."""
    radius = ik.pad_radius_m[finger]
    mask = np.zeros(4, dtype=bool)
    mask[finger] = True
    target = np.zeros((4, 3))
    facing = np.zeros((4, 3))
    error = np.inf
    for _ in range(_PLACEMENT_STEPS):
        target[finger] = pos + R @ (p - n * radius)
        facing[finger] = R @ n
        solution = ik.solve(target, q, mask, normals_palm=facing, iterations=60)
        q, error = solution.q, float(solution.error_m[finger])
        if error < REACH_TOLERANCE_M / 3:
            break
        reached = R.T @ (ik.tips(q)[finger] - pos)
        sp, sn = surface_along(geometry, (reached + n * radius)[None], n[None])
        if not np.all(np.isfinite(sp)):
            break
        p, n = sp[0], sn[0]
    return p, n, q, error


def _nearest_reachable(
    ik: HandIK,
    geometry: ObjectGeometry,
    finger: int,
    preferred: FloatArray,
    pos: FloatArray,
    R: FloatArray,
    rng: np.random.Generator,
    *,
    clearance: LinkClearance | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    """The surface point nearest ``preferred`` that the finger touches with its pad, from sampled postures.

    Returns the point and inward normal (object frame) and the posture, or None when no
    sampled posture brings the pad to the surface.
    """
    cols = slice(4 * finger, 4 * finger + 4)
    lower, upper = ik.lower[cols], ik.upper[cols]
    q = np.tile(np.asarray(ik.hand.home_pose, dtype=float), (_REACH_SAMPLES, 1))
    q[:, cols] = lower + rng.random((_REACH_SAMPLES, 4)) * (upper - lower)
    tips = np.empty((_REACH_SAMPLES, 3))
    pads = np.empty((_REACH_SAMPLES, 3))
    for i in range(_REACH_SAMPLES):
        tips[i] = ik.tips(q[i])[finger]
        pads[i] = ik.pad_directions(q[i])[finger]
    tips_obj = (tips - pos) @ R
    pads_obj = pads @ R
    axis_point = np.column_stack(
        [
            np.full(_REACH_SAMPLES, geometry.centroid_m[0]),
            np.full(_REACH_SAMPLES, geometry.centroid_m[1]),
            tips_obj[:, 2],
        ]
    )
    towards = axis_point - tips_obj
    length = np.linalg.norm(towards, axis=1)
    ok = length > 1e-6
    towards[ok] /= length[ok, None]
    t = geometry.ray_distance(tips_obj, towards)
    radius = ik.pad_radius_m[finger]
    touching = ok & np.isfinite(t) & (np.abs(t - radius) < _TOUCH_BAND_M)
    touching &= np.einsum("ij,ij->i", pads_obj, towards) > _PAD_FACING_COS
    if not touching.any():
        return None
    contacts = tips_obj + towards * np.where(np.isfinite(t), t, 0.0)[:, None]
    score = np.where(touching, np.linalg.norm(contacts - preferred, axis=1), np.inf)
    quat = Rotation.from_matrix(R).as_quat(scalar_first=True)
    best = int(np.argmin(score))
    while clearance is not None and np.isfinite(score[best]):
        if clearance.deepest_m(q[best], pos, quat, finger) <= LINK_OVERLAP_M:
            break
        score[best] = np.inf
        best = int(np.argmin(score))
    if not np.isfinite(score[best]):
        return None
    sp, sn = surface_along(geometry, contacts[best][None], towards[best][None])
    if not np.all(np.isfinite(sp)):
        return None
    return sp[0], sn[0], q[best]


def palm_gap_m(ik: HandIK, geometry: ObjectGeometry, pos: FloatArray, quat: FloatArray) -> float:
    """How far the object's lowest point starts above the palm's top, along −x (the palm's normal).

    Args:
        ik: the hand's kinematics (its palm's top).
        geometry: the object (its bounding box: a round object counts as nearer).
        pos: the object's position, palm frame [m] (3,).
        quat: its orientation, w x y z (4,).

    Returns:
        The gap [m]; negative where the box reaches into the palm.
    """
    R = Rotation.from_quat(quat, scalar_first=True).as_matrix()
    boxes = geometry.piece_boxes if geometry.pieces else None
    if boxes is not None and boxes.size:
        low, high = boxes[0].min(axis=0), boxes[1].max(axis=0)
    else:
        low, high = geometry.centroid_m - geometry.extents_m / 2, geometry.centroid_m + geometry.extents_m / 2
    corners = np.array(
        [[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])]
    )
    lowest = float(np.min(pos[0] + corners @ R[0]))
    return lowest - ik.palm_top_m


FACING_LIMIT_DEG = 30.0
"""A contact counts as faced when the pad's direction is within this of its inward normal [deg]."""


def facing_contacts(
    ik: HandIK,
    geometry: ObjectGeometry,
    finger: int,
    object_pos: FloatArray,
    R_obj: FloatArray,
    q_start: FloatArray,
    *,
    samples: int = 400,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The surface points ``finger`` reaches with its pad facing them, the object where it starts.

    Surface points from rays at the object's origin over a Fibonacci sphere of directions;
    each kept where the tip reaches it within :data:`REACH_TOLERANCE_M` / 3 with the pad
    within :data:`FACING_LIMIT_DEG` of the contact's normal (the touch on the sensing area).

    Args:
        ik: the hand's kinematics.
        geometry: the object.
        finger: the finger (0 index … 3 thumb).
        object_pos: the object's position, palm frame [m] (3,).
        R_obj: its orientation, palm from object (3, 3).
        q_start: the posture each search starts from [rad] (16,).
        samples: how many directions are tried.

    Returns:
        The faced points, object frame [m] (k, 3), their inward normals (k, 3), and the
        tip centres that reach them, palm frame [m] (k, 3); k may be 0.
    """
    i = np.arange(samples) + 0.5
    polar = np.arccos(1.0 - 2.0 * i / samples)
    azimuth = np.pi * (1.0 + 5.0**0.5) * i
    dirs = np.column_stack([np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar), np.cos(polar)])
    hit = geometry.ray_distance(dirs, -dirs)
    ok = np.isfinite(hit)
    points, normals = surface_along(geometry, dirs[ok] * (1.0 - hit[ok, None]), -dirs[ok])
    found = np.isfinite(points).all(axis=1) & np.isfinite(normals).all(axis=1)
    points, normals = points[found], normals[found]
    radius = ik.pad_radius_m[finger]
    mask = np.zeros(4, dtype=bool)
    mask[finger] = True
    limit = np.cos(np.radians(FACING_LIMIT_DEG))
    target = np.zeros((4, 3))
    facing = np.zeros((4, 3))
    kept = []
    tips = []
    for k in range(points.shape[0]):
        n_palm = R_obj @ normals[k]
        target[finger] = object_pos + R_obj @ points[k] - n_palm * radius
        facing[finger] = n_palm
        solution = ik.solve(target, q_start, mask, normals_palm=facing, iterations=60)
        if solution.error_m[finger] > REACH_TOLERANCE_M / 3:
            continue
        if float(ik.pad_directions(solution.q)[finger] @ n_palm) < limit:
            continue
        kept.append(k)
        tips.append(target[finger].copy())
    rows = np.array(kept, dtype=int)
    return points[rows], normals[rows], np.array(tips).reshape(-1, 3)


SENSING_HALF_ACROSS_RAD = float(np.arctan(TAN_HALF_ACROSS))
"""How far across its pad, from the crest, a contact on the tip sphere still loads the WTS-FT's
texels [rad] (45.4°: the four columns and half a pitch, over the 12-mm radius)."""

SENSING_HALF_ALONG_RAD = float(np.arcsin(SIN_HALF_ALONG))
"""The same along the pad, towards the tip or the base [rad] (81.6°)."""


def outside_sensing_rad(pad_frames: FloatArray, normals_palm: FloatArray) -> FloatArray:
    """How far each contact lies outside its pad's sensing area, on the tip sphere [rad].

    A contact whose inward normal n meets the tip sphere at ``r n`` from its centre; in
    the pad's axes that point is ``(across, along)`` off the crest. Outside the sensing
    area the pad carries the force and reads nothing, so a finger closed on touch never
    sees its contact.

    Args:
        pad_frames: each pad's axes, palm from pad (..., 3, 3) (:meth:`HandIK.pad_frames`).
        normals_palm: each contact's inward unit normal, palm frame (..., 3).

    Returns:
        The larger of the across and along excesses over :data:`SENSING_HALF_ACROSS_RAD`
        and :data:`SENSING_HALF_ALONG_RAD` (...,): negative inside the area, by the margin left.
    """
    v = np.einsum("...ji,...j->...i", pad_frames, normals_palm)
    across = np.arctan2(np.abs(v[..., 0]), v[..., 2])
    along = np.arcsin(np.clip(np.abs(v[..., 1]), 0.0, 1.0))
    return np.asarray(np.maximum(across - SENSING_HALF_ACROSS_RAD, along - SENSING_HALF_ALONG_RAD))
