"""The compiled tactile synthesis: texel forces of the Winkler pad layer, then counts and contact.

:func:`texel_forces` casts each pressed pad's rays into the object (:func:`cast_pad`)
and spreads the pad's normal force over its texels as the Winkler layer does;
:func:`frame_row` adds the noise, quantises to counts and locates each pad's tactile
contact. The numpy twins are :meth:`dexskill.sim.TactileSynthesizer.texel_forces`,
:func:`dexskill.devices.tactile.quantise` and :meth:`dexskill.devices.TactileFrame.contact`.
"""

from __future__ import annotations

import math

import numpy as np

from dexskill.sim.jit import compiled
from dexskill.sim.ray_kernels import cast_pad

_HUGE_M = 1e300


@compiled
def _winkler(
    gaps_m: np.ndarray, force_n: float, k_area_n_per_m: float, inv_counts: np.ndarray, loads: np.ndarray
) -> None:
    r"""Loads [N] (S,) of a Winkler layer carrying ``force_n`` over ``gaps_m`` (S,).

    The layer's indentation δ is the smallest over m of the level that the m smallest
    gaps reach; the loads follow it:

    .. math::

        \delta = \min_m \frac{F / kA + \sum_{i \le m} g_{(i)}}{m}, \qquad
        \ell_s = kA \max(0, \delta - g_s)

    This follows :func:`dexskill.sim.tactile_synthesis.winkler_loads`, the numpy path,
    operation for operation.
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


@compiled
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
    """Texel forces [N] of P pads pressed on the object, before noise, written into ``out``.

    Rays are cast up to ``reach_m`` plus F / kA (all that a load can need when the
    smallest gap is below ``reach_m``), and in full where it is not.

    Args:
        site_xpos: MuJoCo's ``data.site_xpos`` (nsite, 3) [m].
        site_xmat: MuJoCo's ``data.site_xmat`` (nsite, 9).
        pad_sites: the pads' site ids, (P,).
        xpos: MuJoCo's ``data.xpos`` (nbody, 3) [m].
        xmat: MuJoCo's ``data.xmat`` (nbody, 9).
        body: the object's body id.
        force_n: the normal force on each pad's sensing area [N] (P,).
        ray_origins: the S rays' origins, behind the pad, pad frame (S, 3) [m].
        ray_directions: their unit directions, pad frame (S, 3).
        kind: the solid's ``KIND_*`` code (:mod:`dexskill.sim.ray_kernels`).
        size: a primitive's MJCF size [m].
        planes: a polytope's face planes (pieces, faces, 4).
        n_faces: the faces of each piece, (pieces,).
        box_lo: the pieces' bounding boxes' low corners (pieces, 3) [m].
        box_hi: their high corners (pieces, 3) [m].
        k_area_n_per_m: the layer's stiffness times a sample's area, kA [N/m].
        reach_m: the gap within which a pad is expected to find the object [m].
        inv_counts: 1 / m for m = 1 … S, (S,).
        samples_per_texel: the samples of each texel; they come first, texel by texel, and any
            after them (the unread guard cells of ``PadModel.guard_texels``) carry load unread.
        out: out, the texel forces [N] (P, texels); 0 for a pad with no force.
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
        cast_pad(o_obj, u_obj, kind, size, planes, n_faces, box_lo, box_hi, max_distance, gaps)
        if not gaps.min() <= reach_m:  # the pad is farther than expected (or a NaN): cast in full
            cast_pad(o_obj, u_obj, kind, size, planes, n_faces, box_lo, box_hi, np.inf, gaps)
        _winkler(gaps, force_n[p], k_area_n_per_m, inv_counts, loads)
        for c in range(out.shape[1]):
            total = 0.0
            for k in range(samples_per_texel):
                total += loads[c * samples_per_texel + k]
            out[p, c] = total


@compiled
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
    r"""Quantise texel forces plus noise into counts and locate each pad's tactile contact.

    As :func:`dexskill.devices.tactile.quantise`, with :math:`\sigma` = ``noise_std_n``,
    :math:`z` = ``noise`` and the counts capped at full scale:

    .. math::

        n = \operatorname{rint}\!\left(
            \frac{\operatorname{clip}(F + \sigma z,\; 0,\; 2 F_\text{full})}{N_\text{count}}\right)

    The contact is the force-weighted barycentre of the texels above ``threshold_n`` and
    their summed force (:meth:`dexskill.devices.TactileFrame.contact`), placed on the rounded
    fingertip (:func:`dexskill.hands.allegro.pad_surface`) and into the world by the pad frame.

    Args:
        forces_n: texel forces [N] (P, texels).
        noise: standard normal draws (P, texels).
        noise_std_n: the noise's standard deviation [N].
        newtons_per_count: one count's force [N].
        full_scale_counts: the largest count.
        full_scale_force_n: a texel's full-scale force [N].
        threshold_n: the force a texel must exceed to count in the contact [N].
        texel_centres: the texels' centres, pad frame (texels, 2) [m].
        pad_radius_m: the fingertip sphere's radius [m].
        site_xpos: MuJoCo's ``data.site_xpos`` (nsite, 3) [m].
        site_xmat: MuJoCo's ``data.site_xmat`` (nsite, 9).
        pad_sites: the pads' site ids, (P,).
        counts: out, the quantised counts (P, texels).
        contact_points: out, each pad's contact point, world frame (P, 3) [m]; NaN where a
            pad has no contact.
        contact_forces: out, each pad's contact force [N] (P,); 0 where it has none.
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
