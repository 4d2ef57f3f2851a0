"""The ray casts of the compiled tactile path: each pad's rays into the object's solid.

:func:`cast_pad` gives the ray parameter at which each ray of one pad enters the
object's collision solid: a polytope made of convex pieces (planes per piece,
with bounding boxes to skip the pieces out of reach) or a MuJoCo primitive, named
by a ``KIND_*`` code. The numpy twin is :meth:`dexskill.sim.ObjectGeometry.cast_bundle`.
"""

from __future__ import annotations

import math

import numpy as np

from dexskill.sim.jit import compiled

KIND_POLYTOPE = 0
KIND_SPHERE = 1
KIND_BOX = 2
KIND_CYLINDER = 3
KIND_ELLIPSOID = 4
"""Codes of the object's collision solid for :func:`cast_pad`."""


@compiled
def _polytope_entry(
    ox: float,
    oy: float,
    oz: float,
    ux: float,
    uy: float,
    uz: float,
    planes: np.ndarray,
    n_faces: int,
    best: float,
    max_distance: float,
) -> float:
    """Entry parameter of the ray o + t u into the piece ``planes[:n_faces]`` (rows n, −d), inf on a miss.

    Face n · x ≤ d: an entering face (n · u < 0) bounds t from below by s / (−n · u) with
    s = n · o − d, an exiting one from above; a face parallel to the ray is missed when the
    origin lies outside it. The hit is the entry where the interval is not empty and reaches
    t > 0 (an origin inside the piece gives a negative entry). The lower bound only grows and
    the upper one only shrinks, so the ray is given up (inf) as soon as the interval is
    empty, ends before 0, or starts at or beyond ``best`` (a nearer piece's entry) or beyond
    ``max_distance``: none of those can lower the smallest entry the caller keeps.
    """
    t_in = -np.inf
    t_out = np.inf
    for f in range(n_faces):
        s = planes[f, 0] * ox + planes[f, 1] * oy + planes[f, 2] * oz + planes[f, 3]
        den = -(planes[f, 0] * ux + planes[f, 1] * uy + planes[f, 2] * uz)
        if den > 0.0:
            q = s / den
            if q > t_in:
                t_in = q
                if t_in > t_out or t_in >= best or t_in > max_distance:
                    return np.inf
        elif den < 0.0:
            q = s / den
            if q < t_out:
                t_out = q
                if t_out < t_in or t_out <= 0.0:
                    return np.inf
        elif s > 0.0:
            return np.inf
    if t_in <= t_out and t_out > 0.0:
        return t_in
    return np.inf


@compiled
def _interval(t_in: float, t_out: float) -> float:
    if t_in <= t_out and t_out > 0.0:
        return t_in
    return np.inf


@compiled
def _primitive_entry(
    kind: int, size: np.ndarray, ox: float, oy: float, oz: float, ux: float, uy: float, uz: float
) -> float:
    """Entry parameter into a sphere, box, cylinder or ellipsoid (MJCF ``size``), inf on a miss."""
    if kind == KIND_ELLIPSOID:
        ox, oy, oz = ox / size[0], oy / size[1], oz / size[2]
        ux, uy, uz = ux / size[0], uy / size[1], uz / size[2]
    if kind in (KIND_SPHERE, KIND_ELLIPSOID):
        radius = size[0] if kind == KIND_SPHERE else 1.0
        a = ux * ux + uy * uy + uz * uz
        b = ox * ux + oy * uy + oz * uz
        root = math.sqrt(b * b - a * (ox * ox + oy * oy + oz * oz - radius * radius))  # NaN: a miss
        if (root - b) / a > 0.0:
            return (-b - root) / a
        return np.inf
    if kind == KIND_BOX:
        lo = -np.inf
        hi = np.inf
        for axis in range(3):
            o = (ox, oy, oz)[axis]
            inv = 1.0 / (ux, uy, uz)[axis]
            t1 = (-size[axis] - o) * inv
            t2 = (size[axis] - o) * inv
            lo = max(lo, min(t1, t2))
            hi = min(hi, max(t1, t2))
        return _interval(lo, hi)
    # Cylinder along z: the side's quadratic and the caps' slab (a tiny a keeps an axial ray finite).
    a = ux * ux + uy * uy + 1e-300
    b = ox * ux + oy * uy
    root = math.sqrt(b * b - a * (ox * ox + oy * oy - size[0] * size[0]))
    inv = 1.0 / uz
    z1 = (-size[1] - oz) * inv
    z2 = (size[1] - oz) * inv
    return _interval(max((-b - root) / a, min(z1, z2)), min((root - b) / a, max(z1, z2)))


@compiled
def cast_pad(
    o_obj: np.ndarray,
    u_obj: np.ndarray,
    kind: int,
    size: np.ndarray,
    planes: np.ndarray,
    n_faces: np.ndarray,
    box_lo: np.ndarray,
    box_hi: np.ndarray,
    max_distance_m: float,
    gaps_m: np.ndarray,
) -> None:
    """Ray parameters of one pad's S rays into the object's solid, written into ``gaps_m``.

    With ``max_distance_m`` finite, a piece whose bounding box no ray segment of that length
    reaches is skipped: gaps up to ``max_distance_m`` are exact, larger ones may read inf.

    Args:
        o_obj: the rays' origins, object frame, (S, 3) [m].
        u_obj: the rays' unit directions, object frame, (S, 3).
        kind: the solid's ``KIND_*`` code.
        size: a primitive's MJCF size [m] (unused for a polytope).
        planes: a polytope's face planes (pieces, faces, 4), rows (n, −d).
        n_faces: how many rows of ``planes`` each piece uses, (pieces,).
        box_lo: the pieces' bounding boxes' low corners, object frame, (pieces, 3) [m].
        box_hi: their high corners, (pieces, 3) [m].
        max_distance_m: how far the answers must be exact [m]; inf casts in full.
        gaps_m: out, each ray's entry parameter [m] (S,); inf on a miss.
    """
    S = o_obj.shape[0]
    for s in range(S):
        gaps_m[s] = np.inf
    if kind != KIND_POLYTOPE:
        for s in range(S):
            gaps_m[s] = _primitive_entry(
                kind, size, o_obj[s, 0], o_obj[s, 1], o_obj[s, 2], u_obj[s, 0], u_obj[s, 1], u_obj[s, 2]
            )
        return
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    if np.isfinite(max_distance_m):
        for s in range(S):
            for a in range(3):
                start = o_obj[s, a]
                end = start + u_obj[s, a] * max_distance_m
                lo[a] = min(lo[a], start, end)
                hi[a] = max(hi[a], start, end)
    culling = np.isfinite(max_distance_m)
    for k in range(planes.shape[0]):
        if culling and (
            lo[0] > box_hi[k, 0]
            or lo[1] > box_hi[k, 1]
            or lo[2] > box_hi[k, 2]
            or hi[0] < box_lo[k, 0]
            or hi[1] < box_lo[k, 1]
            or hi[2] < box_lo[k, 2]
        ):
            continue
        for s in range(S):
            t = _polytope_entry(
                o_obj[s, 0],
                o_obj[s, 1],
                o_obj[s, 2],
                u_obj[s, 0],
                u_obj[s, 1],
                u_obj[s, 2],
                planes[k],
                n_faces[k],
                gaps_m[s],
                max_distance_m,
            )
            if t < gaps_m[s]:
                gaps_m[s] = t
