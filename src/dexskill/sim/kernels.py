"""The world's per-period work compiled with numba: contacts → pads → texels → frame → record row.

At the Allegro's 333 Hz the world has, per 3-ms control period, about 60 µs
of MuJoCo physics and must add at most a third of that for the servo, four
tactile frames and the recording. In numpy each of those is dozens
of calls on arrays of 4–100 elements, and a numpy call costs 1–2 µs whatever
its size. These kernels do the same arithmetic in loops compiled once by numba
(cached on disk), so a period costs a handful of calls.

They are the fast path of :class:`dexskill.sim.World`; the numpy code they
replace stays as the reference (``WorldConfig(compiled=False)``), and the tests
hold the two equal:

- :func:`servo_ctrl` — the PID's integral and the actuators' set points
  (:class:`dexskill.hands.servo.JointServo`);
- :func:`pad_sums` — per pad, the total normal force, the force on the sensing
  area and the force-weighted contact point, from MuJoCo ``contact`` sensors
  (``World._pad_forces``);
- :func:`texel_forces` — the Winkler pad layer over ray casts against the
  object's convex pieces or primitive (:class:`TactileSynthesizer`);
- :func:`frame_row` — noise, 12-bit quantisation, each pad's tactile
  barycentre on the rounded fingertip and the recorder's row
  (``World._record_fields``).

Divisions by zero give ±inf or NaN as in numpy (``error_model="numpy"``); the
ray casts rely on that.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple, TypeVar, cast

import numba
import numpy as np

from dexskill.devices.tactile import (
    DEFAULT_THRESHOLD_N,
    FULL_SCALE_COUNTS,
    FULL_SCALE_FORCE_N,
    NEWTONS_PER_COUNT,
    PAD_LENGTH_M,
    PAD_WIDTH_M,
    TEXEL_PITCH_M,
)
from dexskill.hands.allegro import PAD_RADIUS_M

_F = TypeVar("_F", bound=Callable[..., Any])


def _compiled(function: _F) -> _F:
    """Compile with numba, cached on disk; numpy's division semantics (x / 0 is inf or NaN)."""
    return cast(_F, numba.njit(cache=True, nogil=True, error_model="numpy")(function))


KIND_POLYTOPE = 0
KIND_SPHERE = 1
KIND_BOX = 2
KIND_CYLINDER = 3
KIND_ELLIPSOID = 4
"""Codes of the object's collision solid for :func:`texel_forces`."""

CONTACT_SLOT = 7
"""Values per contact in a pad's ``contact`` sensor (data ``found force pos``): found, force (3), pos (3)."""

_HUGE_M = 1e300

# The pad's sensing area, as half-angles on the fingertip sphere: the texels plus half a pitch
# all round, across (x) and along (y) the finger.
_SENSING_HALF_ACROSS = (PAD_WIDTH_M / 2 + TEXEL_PITCH_M / 2) / PAD_RADIUS_M
_SENSING_HALF_ALONG = (PAD_LENGTH_M / 2 + TEXEL_PITCH_M / 2) / PAD_RADIUS_M
TAN_HALF_ACROSS = math.tan(_SENSING_HALF_ACROSS)
SIN_HALF_ALONG = math.sin(_SENSING_HALF_ALONG)
"""A contact is on the sensing area when, seen from the fingertip sphere's centre in pad axes,
|x| ≤ tan(half across) z and |y| ≤ sin(half along) |v| (both half-angles are below 90°)."""


# The compiled path's inputs, grouped. The kernels take them as plain tuples and name them
# again inside (``MujocoViews(*mujoco)``): numba types a plain tuple in C but a named one in
# Python, about 0.7 µs a call each.


class MujocoViews(NamedTuple):
    """MuJoCo's buffers the tactile work reads: views of one MjData, valid for its life."""

    sensordata: np.ndarray
    site_xpos: np.ndarray
    site_xmat: np.ndarray
    xpos: np.ndarray
    xmat: np.ndarray


class StateViews(NamedTuple):
    """MuJoCo's buffers a record row reads: views of one MjData, valid for its life."""

    qpos: np.ndarray
    qvel: np.ndarray
    qfrc_actuator: np.ndarray
    xmat: np.ndarray


class PadAddresses(NamedTuple):
    """Where the pads are: ``sensor_adr`` (P,) where each pad's ``contact`` sensor starts in
    ``sensordata``, of ``sensor_slots`` contacts; ``sites`` (P,) the pads' sites."""

    sensor_adr: np.ndarray
    sites: np.ndarray
    sensor_slots: int


class ObjectAddresses(NamedTuple):
    """Where the object is: its body, and its free joint's addresses in ``qpos`` and ``qvel``."""

    body: int
    qpos: int
    qvel: int


class SolidInputs(NamedTuple):
    """The object's collision solid and the pad's rays (``TactileSynthesizer.compiled_solid``).

    ``rays`` (2, S, 3) origins then directions, pad frame; ``kind`` a ``KIND_*`` code,
    ``size`` a primitive's MJCF size; for a polytope ``planes`` (pieces, faces, 4),
    ``n_faces`` (pieces,) and ``boxes`` (2, pieces, 3) low and high corners.
    """

    rays: np.ndarray
    kind: int
    size: np.ndarray
    planes: np.ndarray
    n_faces: np.ndarray
    boxes: np.ndarray


class PadLayerInputs(NamedTuple):
    """The Winkler pad layer and the texels: see :func:`texel_forces` and :func:`frame_row`.

    ``texel_centres`` (texels, 2) pad frame [m].
    """

    inv_counts: np.ndarray
    k_area_n_per_m: float
    reach_m: float
    samples_per_texel: int
    texel_centres: np.ndarray


class PeriodOutputs(NamedTuple):
    """What a period writes: ``sums`` (P, 5) each pad's total and sensed normal force [N] and
    contact point (world) [m]; ``forces`` (P, texels) texel forces [N]; ``counts`` (P, texels)
    uint16; ``contacts`` (P, 4) each tactile contact's point (world) [m] and force [N]."""

    sums: np.ndarray
    forces: np.ndarray
    counts: np.ndarray
    contacts: np.ndarray


class RecordSources(NamedTuple):
    """Where a record row's values come from besides MuJoCo: ``q_target`` (16,) the servo
    targets, ``contacts`` and ``counts`` the period's outputs (:class:`PeriodOutputs`)."""

    q_target: np.ndarray
    contacts: np.ndarray
    counts: np.ndarray


RECORD_FLOAT_FIELDS = (
    "t_s",
    "q_cmd",
    "q",
    "qd",
    "tau",
    "contact_point_palm",
    "contact_force_n",
    "object_pos",
    "object_quat",
    "object_vel",
)
"""The float fields :func:`record_row` writes, in the order of its ``offsets``."""
_T_S, _Q_CMD, _Q, _QD, _TAU, _POINTS, _FORCES, _OBJECT_POS, _OBJECT_QUAT, _OBJECT_VEL = range(10)


@_compiled
def servo_ctrl(
    q_target: np.ndarray,
    q: np.ndarray,
    integral_nm: np.ndarray,
    ki: float,
    dt_s: float,
    limit_nm: float,
    kp: float,
    ctrl: np.ndarray,
) -> None:
    """Advance the clamped integral ki ∫(q* − q) dt by ``dt_s`` and set ``ctrl = q* + τ_I / kp`` (16,)."""
    for j in range(q_target.shape[0]):
        if ki > 0.0:
            value = integral_nm[j] + ki * (q_target[j] - q[j]) * dt_s
            integral_nm[j] = min(max(value, -limit_nm), limit_nm)
        ctrl[j] = q_target[j] + integral_nm[j] / kp


@_compiled
def pad_sums(
    sensordata: np.ndarray,
    sensor_adr: np.ndarray,
    slots: int,
    site_xpos: np.ndarray,
    site_xmat: np.ndarray,
    pad_sites: np.ndarray,
    tan_half_x: float,
    sin_half_y: float,
    pad_radius_m: float,
    total_n: np.ndarray,
    sensed_n: np.ndarray,
    points_world: np.ndarray,
) -> int:
    """Per pad: normal force, normal force on the sensing area, force-weighted contact point.

    ``sensor_adr`` (P,) is where each pad's ``contact`` sensor (``slots`` contacts of
    :data:`CONTACT_SLOT` values) starts in ``sensordata``; ``site_xpos`` / ``site_xmat`` are
    MuJoCo's, ``pad_sites`` (P,) the pads' sites. A contact is on the sensing area when its
    direction from the fingertip sphere's centre lies within the pad's half-angles (given as
    tan of the one across and sin of the one along). Writes ``total_n`` (P,), ``sensed_n``
    (P,) and ``points_world`` (P, 3), NaN where a pad has no force. Returns how many contacts
    did not fit the sensors' slots (0 unless a pad touched more than ``slots`` times: then
    the caller must use MuJoCo's contact list instead).
    """
    missed = 0
    for p in range(sensor_adr.shape[0]):
        base = sensor_adr[p]
        found = int(sensordata[base])
        if found > slots:
            missed += found - slots
            found = slots
        site = pad_sites[p]
        cx, cy, cz = site_xpos[site, 0], site_xpos[site, 1], site_xpos[site, 2]
        total = 0.0
        sensed = 0.0
        px = py = pz = 0.0
        for k in range(found):
            a = base + k * CONTACT_SLOT
            force = max(sensordata[a + 1], 0.0)
            x, y, z = sensordata[a + 4], sensordata[a + 5], sensordata[a + 6]
            total += force
            px += force * x
            py += force * y
            pz += force * z
            # The contact seen from the sphere's centre, in pad axes (R_padᵀ (x − c)).
            dx, dy, dz = x - cx, y - cy, z - cz
            vx = site_xmat[site, 0] * dx + site_xmat[site, 3] * dy + site_xmat[site, 6] * dz
            vy = site_xmat[site, 1] * dx + site_xmat[site, 4] * dy + site_xmat[site, 7] * dz
            vz = site_xmat[site, 2] * dx + site_xmat[site, 5] * dy + site_xmat[site, 8] * dz + pad_radius_m
            if abs(vx) <= tan_half_x * vz and abs(vy) <= sin_half_y * math.sqrt(vx * vx + vy * vy + vz * vz):
                sensed += force
        total_n[p] = total
        sensed_n[p] = sensed
        if total > 0.0:
            points_world[p, 0] = px / total
            points_world[p, 1] = py / total
            points_world[p, 2] = pz / total
        else:
            points_world[p, 0] = points_world[p, 1] = points_world[p, 2] = np.nan
    return missed


@_compiled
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


@_compiled
def _interval(t_in: float, t_out: float) -> float:
    if t_in <= t_out and t_out > 0.0:
        return t_in
    return np.inf


@_compiled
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


@_compiled
def _cast_pad(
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
    """Ray parameters of one pad's rays (object frame, (S, 3) each) into the solid, into ``gaps_m`` (S,).

    With ``max_distance_m`` finite, a piece whose bounding box no ray segment of that length
    reaches is skipped: gaps up to ``max_distance_m`` are exact, larger ones may read inf.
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


@_compiled
def _winkler(
    gaps_m: np.ndarray, force_n: float, k_area_n_per_m: float, inv_counts: np.ndarray, loads: np.ndarray
) -> None:
    """Loads [N] (S,) of a Winkler layer carrying ``force_n`` over ``gaps_m`` (S,): kA max(0, δ − g).

    δ = min over m of (F / kA + sum of the m smallest gaps) / m (see
    :func:`dexskill.sim.tactile_synthesis._winkler`, the numpy path, which this follows
    operation for operation).
    """
    order = np.sort(gaps_m)
    offset = force_n / k_area_n_per_m
    cumulative = 0.0
    delta = np.inf
    for m in range(order.shape[0]):
        cumulative += order[m]
        level = (cumulative + offset) * inv_counts[m]
        if level < delta:
            delta = level
    delta = min(delta, _HUGE_M)
    for s in range(gaps_m.shape[0]):
        loads[s] = max(delta - gaps_m[s], 0.0) * k_area_n_per_m


@_compiled
def texel_forces(
    site_xpos: np.ndarray,
    site_xmat: np.ndarray,
    pad_sites: np.ndarray,
    xpos: np.ndarray,
    xmat: np.ndarray,
    body: int,
    force_n: np.ndarray,
    ray_origins: np.ndarray,
    ray_directions: np.ndarray,
    kind: int,
    size: np.ndarray,
    planes: np.ndarray,
    n_faces: np.ndarray,
    box_lo: np.ndarray,
    box_hi: np.ndarray,
    k_area_n_per_m: float,
    reach_m: float,
    inv_counts: np.ndarray,
    samples_per_texel: int,
    out: np.ndarray,
) -> None:
    """Texel forces [N] ``out`` (P, texels) of P pads pressed on the object, before noise.

    The pad frames are MuJoCo's ``site_xpos`` / ``site_xmat`` rows ``pad_sites`` (P,), the
    object's frame the ``xpos`` / ``xmat`` row ``body``; ``force_n`` (P,) is the normal force
    on each sensing area. The S rays
    (``ray_origins``, ``ray_directions``, pad frame, (S, 3)) start behind the pad; for a
    polytope the object is ``planes`` (pieces, faces, 4) with ``n_faces`` per piece and
    bounding boxes ``box_lo`` / ``box_hi`` (pieces, 3). Rays are cast up to ``reach_m`` plus
    F / kA (all that a load can need when the smallest gap is below ``reach_m``), and in
    full where it is not. S = texels · ``samples_per_texel``, samples stored texel by texel.
    """
    S = ray_origins.shape[0]
    o_obj = np.empty((S, 3))
    u_obj = np.empty((S, 3))
    gaps = np.empty(S)
    loads = np.empty(S)
    R = np.empty((3, 3))
    t = np.empty(3)
    object_pos = xpos[body]
    object_mat = xmat[body]
    for p in range(pad_sites.shape[0]):
        for c in range(out.shape[1]):
            out[p, c] = 0.0
        if not force_n[p] > 0.0:
            continue
        pad_pos = site_xpos[pad_sites[p]]
        pad_mat = site_xmat[pad_sites[p]]
        # The pad frame in the object frame: R = R_objᵀ R_pad, t = R_objᵀ (p_pad − p_obj).
        for i in range(3):
            for j in range(3):
                R[i, j] = (
                    object_mat[i] * pad_mat[j]
                    + object_mat[3 + i] * pad_mat[3 + j]
                    + object_mat[6 + i] * pad_mat[6 + j]
                )
            t[i] = (
                object_mat[i] * (pad_pos[0] - object_pos[0])
                + object_mat[3 + i] * (pad_pos[1] - object_pos[1])
                + object_mat[6 + i] * (pad_pos[2] - object_pos[2])
            )
        for s in range(S):
            for i in range(3):
                o_obj[s, i] = (
                    R[i, 0] * ray_origins[s, 0]
                    + R[i, 1] * ray_origins[s, 1]
                    + R[i, 2] * ray_origins[s, 2]
                    + t[i]
                )
                u_obj[s, i] = (
                    R[i, 0] * ray_directions[s, 0]
                    + R[i, 1] * ray_directions[s, 1]
                    + R[i, 2] * ray_directions[s, 2]
                )
        max_distance = reach_m + force_n[p] / k_area_n_per_m
        _cast_pad(o_obj, u_obj, kind, size, planes, n_faces, box_lo, box_hi, max_distance, gaps)
        if not gaps.min() <= reach_m:  # the pad is farther than expected (or a NaN): cast in full
            _cast_pad(o_obj, u_obj, kind, size, planes, n_faces, box_lo, box_hi, np.inf, gaps)
        _winkler(gaps, force_n[p], k_area_n_per_m, inv_counts, loads)
        for c in range(out.shape[1]):
            total = 0.0
            for k in range(samples_per_texel):
                total += loads[c * samples_per_texel + k]
            out[p, c] = total


@_compiled
def frame_row(
    forces_n: np.ndarray,
    noise: np.ndarray,
    noise_std_n: float,
    newtons_per_count: float,
    full_scale_counts: int,
    full_scale_force_n: float,
    threshold_n: float,
    texel_centres: np.ndarray,
    pad_radius_m: float,
    site_xpos: np.ndarray,
    site_xmat: np.ndarray,
    pad_sites: np.ndarray,
    counts: np.ndarray,
    contact_points: np.ndarray,
    contact_forces: np.ndarray,
) -> None:
    """Quantise texel forces plus noise into ``counts`` (P, texels) and locate each pad's contact.

    The noise is ``noise_std_n`` times ``noise`` (P, texels) of standard normal draws. Counts =
    rint(clip(F + noise, 0, 2·full scale) / N per count), capped at full scale (as
    :func:`dexskill.devices.tactile.quantise`). The contact is the force-weighted barycentre of
    the texels above ``threshold_n`` (``texel_centres`` (texels, 2), pad frame) and their summed
    force (:meth:`TactileFrame.contact`); the barycentre is placed on the rounded fingertip
    (:func:`dexskill.hands.allegro.pad_surface`) and into the world by the pad frame
    (``site_xpos`` / ``site_xmat`` rows ``pad_sites`` (P,)). ``contact_points`` (P, 3) is NaN and
    ``contact_forces`` (P,) 0 where a pad has no contact.
    """
    cap = 2.0 * full_scale_force_n
    for p in range(forces_n.shape[0]):
        pad_pos = site_xpos[pad_sites[p]]
        pad_mat = site_xmat[pad_sites[p]]
        weight = 0.0
        bx = 0.0
        by = 0.0
        for c in range(forces_n.shape[1]):
            value = min(max(forces_n[p, c] + noise_std_n * noise[p, c], 0.0), cap)
            n = min(np.rint(value / newtons_per_count), full_scale_counts)
            counts[p, c] = n
            force = n * newtons_per_count
            if force > threshold_n:
                weight += force
                bx += force * texel_centres[c, 0]
                by += force * texel_centres[c, 1]
        if weight > 0.0:
            a = bx / weight / pad_radius_m
            b = by / weight / pad_radius_m
            cb = math.cos(b)
            x = pad_radius_m * math.sin(a) * cb
            y = pad_radius_m * math.sin(b)
            z = pad_radius_m * math.cos(a) * cb - pad_radius_m
            for i in range(3):
                contact_points[p, i] = (
                    pad_mat[3 * i] * x + pad_mat[3 * i + 1] * y + pad_mat[3 * i + 2] * z + pad_pos[i]
                )
            contact_forces[p] = weight
        else:
            contact_points[p, 0] = contact_points[p, 1] = contact_points[p, 2] = np.nan
            contact_forces[p] = 0.0


@_compiled
def record_row(
    floats: np.ndarray,
    integers: np.ndarray,
    i: int,
    time_s: float,
    offsets: np.ndarray,
    counts_offset: int,
    state: tuple[Any, ...],
    obj: tuple[Any, ...],
    sources: tuple[Any, ...],
) -> None:
    """Row ``i`` of the recorder's packed buffers: ``floats`` (float64) and ``integers`` (uint16).

    ``offsets`` (10,) give where each of :data:`RECORD_FLOAT_FIELDS` starts in ``floats``, and
    ``counts_offset`` where the tactile counts start in ``integers``. ``state`` is a
    :class:`StateViews`, ``obj`` an :class:`ObjectAddresses`, ``sources`` a
    :class:`RecordSources`, as plain tuples. The joint fields are the first
    ``q_target.shape[0]`` entries of ``qpos``, ``qvel`` and ``qfrc_actuator``; the object's are
    its free joint's, its angular velocity turned from the body frame into the world.
    """
    mj = StateViews(*state)
    at = ObjectAddresses(*obj)
    src = RecordSources(*sources)
    qpos, qvel = mj.qpos, mj.qvel
    row = floats[i]
    row[offsets[_T_S]] = time_s
    for j in range(src.q_target.shape[0]):
        row[offsets[_Q_CMD] + j] = src.q_target[j]
        row[offsets[_Q] + j] = qpos[j]
        row[offsets[_QD] + j] = qvel[j]
        row[offsets[_TAU] + j] = mj.qfrc_actuator[j]
    contacts = src.contacts
    for p in range(contacts.shape[0]):
        for k in range(3):
            row[offsets[_POINTS] + 3 * p + k] = contacts[p, k]
        row[offsets[_FORCES] + p] = contacts[p, 3]
    for k in range(3):
        row[offsets[_OBJECT_POS] + k] = qpos[at.qpos + k]
        row[offsets[_OBJECT_VEL] + k] = qvel[at.qvel + k]
    for k in range(4):
        row[offsets[_OBJECT_QUAT] + k] = qpos[at.qpos + 3 + k]
    R = mj.xmat[at.body]
    w0 = at.qvel + 3
    wx, wy, wz = qvel[w0], qvel[w0 + 1], qvel[w0 + 2]
    for k in range(3):
        row[offsets[_OBJECT_VEL] + 3 + k] = R[3 * k] * wx + R[3 * k + 1] * wy + R[3 * k + 2] * wz
    flat = counts_offset
    counts = src.counts
    for p in range(counts.shape[0]):
        for c in range(counts.shape[1]):
            integers[i, flat] = counts[p, c]
            flat += 1


@_compiled
def period(
    mujoco: tuple[Any, ...],
    pads: tuple[Any, ...],
    obj: tuple[Any, ...],
    solid: tuple[Any, ...],
    layer: tuple[Any, ...],
    outputs: tuple[Any, ...],
    noise: np.ndarray,
    noise_std_n: float,
    sums_given: bool,
) -> int:
    """One control period's tactile work: :func:`pad_sums`, :func:`texel_forces`, :func:`frame_row`.

    ``mujoco`` a :class:`MujocoViews`, ``pads`` a :class:`PadAddresses`, ``obj`` an
    :class:`ObjectAddresses`, ``solid`` a
    :class:`SolidInputs`, ``layer`` a :class:`PadLayerInputs` and ``outputs`` a
    :class:`PeriodOutputs`, as plain tuples; ``noise`` (P, texels) standard normal draws
    scaled by ``noise_std_n`` [N]. With ``sums_given`` the pads' sums in ``outputs.sums`` are
    taken as they are (the caller read MuJoCo's contact list); otherwise, when a pad's sensor
    overflowed, nothing else is done and the count of missed contacts is returned.
    """
    mj = MujocoViews(*mujoco)
    at = PadAddresses(*pads)
    body = ObjectAddresses(*obj).body
    sd = SolidInputs(*solid)
    pl = PadLayerInputs(*layer)
    out = PeriodOutputs(*outputs)
    sums = out.sums
    if not sums_given:
        missed = pad_sums(
            mj.sensordata,
            at.sensor_adr,
            at.sensor_slots,
            mj.site_xpos,
            mj.site_xmat,
            at.sites,
            TAN_HALF_ACROSS,
            SIN_HALF_ALONG,
            PAD_RADIUS_M,
            sums[:, 0],
            sums[:, 1],
            sums[:, 2:5],
        )
        if missed:
            return missed
    texel_forces(
        mj.site_xpos,
        mj.site_xmat,
        at.sites,
        mj.xpos,
        mj.xmat,
        body,
        sums[:, 1],
        sd.rays[0],
        sd.rays[1],
        sd.kind,
        sd.size,
        sd.planes,
        sd.n_faces,
        sd.boxes[0],
        sd.boxes[1],
        pl.k_area_n_per_m,
        pl.reach_m,
        pl.inv_counts,
        pl.samples_per_texel,
        out.forces,
    )
    frame_row(
        out.forces,
        noise,
        noise_std_n,
        NEWTONS_PER_COUNT,
        FULL_SCALE_COUNTS,
        FULL_SCALE_FORCE_N,
        DEFAULT_THRESHOLD_N,
        pl.texel_centres,
        PAD_RADIUS_M,
        mj.site_xpos,
        mj.site_xmat,
        at.sites,
        out.counts,
        out.contacts[:, :3],
        out.contacts[:, 3],
    )
    return 0


MAX_STATE_VALUE = 1e10
"""Largest |qpos| or |qvel| MuJoCo takes for sound (its ``mjMAXVAL``); beyond it, or NaN, it resets."""

STATE_SOUND = 0
STATE_BAD_QPOS = 1
STATE_BAD_QVEL = 2
STATE_WARNING = 3
"""Codes of :func:`unsound_state`; ``STATE_WARNING + w`` is MuJoCo warning ``w`` (``mjtWarning``)."""


@_compiled
def unsound_state(qpos: np.ndarray, qvel: np.ndarray, warnings: np.ndarray, fatal: np.ndarray) -> int:
    """Whether the physics has diverged, in one pass: `STATE_SOUND` (0) when it has not.

    ``qpos`` (nq,) and ``qvel`` (nv,) are MuJoCo's state; a NaN, an infinity or a value beyond
    `MAX_STATE_VALUE` gives `STATE_BAD_QPOS` or `STATE_BAD_QVEL`. ``warnings`` (mjNWARNING,) are
    MuJoCo's warning counters (``data.warning.number``), ``fatal`` (mjNWARNING,) which of them
    mean divergence; the first fatal counter above 0 gives ``STATE_WARNING + w``. (A NaN fails
    ``abs(x) <= MAX_STATE_VALUE``.)
    """
    for i in range(qpos.shape[0]):
        if not abs(qpos[i]) <= MAX_STATE_VALUE:
            return STATE_BAD_QPOS
    for i in range(qvel.shape[0]):
        if not abs(qvel[i]) <= MAX_STATE_VALUE:
            return STATE_BAD_QVEL
    for w in range(warnings.shape[0]):
        if fatal[w] and warnings[w] > 0:
            return STATE_WARNING + w
    return STATE_SOUND
