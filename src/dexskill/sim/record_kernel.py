"""The compiled record row: one control period's values written into the recorder's buffers.

:func:`record_row` fills row ``i`` of the recorder's packed float and uint16 buffers from
MuJoCo's state and the period's outputs, field by field in the order of
:data:`RECORD_FLOAT_FIELDS`. The true contacts are the period's pad sums; each normal is
the direction from the fingertip sphere's centre to the point. Its numpy twin is
:func:`dexskill.sim.reference_path.step_fields`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from dexskill.hands.allegro import PAD_RADIUS_M
from dexskill.sim.jit import compiled
from dexskill.sim.kernel_inputs import ObjectAddresses, RecordSources, StateViews

RECORD_FLOAT_FIELDS = (
    "t_s",
    "q_cmd",
    "q",
    "qd",
    "tau",
    "contact_point_palm",
    "contact_force_n",
    "truth_point_world",
    "truth_normal_world",
    "truth_force_n",
    "object_pos",
    "object_quat",
    "object_vel",
)
"""The float fields :func:`record_row` writes, in the order of its ``offsets``."""
(
    _T_S, _Q_CMD, _Q, _QD, _TAU, _POINTS, _FORCES, _TRUTH_POINTS, _TRUTH_NORMALS, _TRUTH_FORCES,
    _OBJECT_POS, _OBJECT_QUAT, _OBJECT_VEL,
) = range(13)  # fmt: skip


@compiled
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
    """Write row ``i`` of the recorder's packed buffers from MuJoCo's state and the period.

    The joint fields are the first ``q_target.shape[0]`` entries of ``qpos``, ``qvel`` and
    ``qfrc_actuator``; the object's are its free joint's, its angular velocity turned from
    the body frame into the world. The true contacts are ``sums`` (total force, point); a
    pad's normal is its point seen from the fingertip sphere's centre (the pad site less
    ``PAD_RADIUS_M`` along the pad's z), normalised.

    Args:
        floats: the float64 buffer (rows, float columns).
        integers: the uint16 buffer (rows, integer columns).
        i: the row to write.
        time_s: the simulation time [s].
        offsets: where each of :data:`RECORD_FLOAT_FIELDS` starts in a float row, (13,).
        counts_offset: where the tactile counts start in an integer row.
        state: a :class:`~dexskill.sim.kernel_inputs.StateViews`, as a plain tuple.
        obj: an :class:`~dexskill.sim.kernel_inputs.ObjectAddresses`, as a plain tuple.
        sources: a :class:`~dexskill.sim.kernel_inputs.RecordSources`, as a plain tuple.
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
    sums, sites = src.sums, src.pad_sites
    for p in range(sums.shape[0]):
        total = sums[p, 0]
        row[offsets[_TRUTH_FORCES] + p] = total
        if total > 0.0:
            site = sites[p]
            # The pad's z axis, column 2 of its row-major rotation, points out of the fingertip.
            R_pad = mj.site_xmat[site]
            nx = sums[p, 2] - (mj.site_xpos[site, 0] - PAD_RADIUS_M * R_pad[2])
            ny = sums[p, 3] - (mj.site_xpos[site, 1] - PAD_RADIUS_M * R_pad[5])
            nz = sums[p, 4] - (mj.site_xpos[site, 2] - PAD_RADIUS_M * R_pad[8])
            scale = 1.0 / math.sqrt(nx * nx + ny * ny + nz * nz)
            normal = (nx * scale, ny * scale, nz * scale)
        else:
            normal = (np.nan, np.nan, np.nan)
        for k in range(3):
            row[offsets[_TRUTH_POINTS] + 3 * p + k] = sums[p, 2 + k]
            row[offsets[_TRUTH_NORMALS] + 3 * p + k] = normal[k]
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
