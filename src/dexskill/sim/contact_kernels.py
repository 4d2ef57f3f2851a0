"""The compiled contact sums: each pad's normal force and contact point from MuJoCo's sensors.

:func:`pad_sums` reads each pad's MuJoCo ``contact`` sensor (:data:`CONTACT_SLOT` values
per contact) and gives the pad's total normal force, the force on its sensing area
(:data:`TAN_HALF_ACROSS`, :data:`SIN_HALF_ALONG`) and the force-weighted contact point.
The numpy twin is :func:`dexskill.sim.ground_truth.pad_force_sums`.
"""

from __future__ import annotations

import math

import numpy as np

from dexskill.devices.tactile import PAD_LENGTH_M, PAD_WIDTH_M, TEXEL_PITCH_M
from dexskill.hands.allegro import PAD_RADIUS_M
from dexskill.sim.jit import compiled

CONTACT_SLOT = 7
"""Values per contact in a pad's ``contact`` sensor (data ``found force pos``): found, force (3), pos (3)."""

# The pad's sensing area, as half-angles on the fingertip sphere: the texels plus half a pitch
# all round, across (x) and along (y) the finger.
_SENSING_HALF_ACROSS = (PAD_WIDTH_M / 2 + TEXEL_PITCH_M / 2) / PAD_RADIUS_M
_SENSING_HALF_ALONG = (PAD_LENGTH_M / 2 + TEXEL_PITCH_M / 2) / PAD_RADIUS_M
TAN_HALF_ACROSS = math.tan(_SENSING_HALF_ACROSS)
SIN_HALF_ALONG = math.sin(_SENSING_HALF_ALONG)
r"""The sensing area's half-angles as :func:`pad_sums` takes them: tan across, sin along.

A contact is on the sensing area when its direction v from the fingertip sphere's centre,
in pad axes, satisfies (both half-angles are below 90°)

.. math::

    |v_x| \le \tan(\alpha_\text{across})\, v_z, \qquad
    |v_y| \le \sin(\alpha_\text{along})\, \lVert v \rVert
"""


@compiled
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

    A contact is on the sensing area when its direction from the fingertip sphere's centre
    lies within the pad's half-angles (:data:`TAN_HALF_ACROSS`, :data:`SIN_HALF_ALONG`).

    Args:
        sensordata: MuJoCo's ``data.sensordata``.
        sensor_adr: where each pad's ``contact`` sensor starts in ``sensordata``, (P,).
        slots: contacts per sensor, of :data:`CONTACT_SLOT` values each.
        site_xpos: MuJoCo's ``data.site_xpos`` (nsite, 3) [m].
        site_xmat: MuJoCo's ``data.site_xmat`` (nsite, 9).
        pad_sites: the pads' site ids, (P,).
        tan_half_x: tan of the sensing area's half-angle across the finger.
        sin_half_y: sin of its half-angle along the finger.
        pad_radius_m: the fingertip sphere's radius [m].
        total_n: out, each pad's total normal force [N] (P,).
        sensed_n: out, each pad's normal force on its sensing area [N] (P,).
        points_world: out, each pad's force-weighted contact point, world frame [m] (P, 3);
            NaN where a pad has no force.

    Returns:
        How many contacts did not fit the sensors' slots: 0 unless a pad touched more than
        ``slots`` times, and then the caller must use MuJoCo's contact list instead.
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
