"""The slip of a planned tip over the object (`_slipped_m`), against rolling kinematics worked by hand.

A tip sphere of radius r that rolls round a fixed cylinder of radius R without slip turns
by (R + r) / r times the angle its centre goes round; one that turns only with its centre
(a spoke about the axis) drags its contact point over the surface by R times that angle;
a tip carried rigidly with a moving object does not slip at all.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from dexskill.skills.transfer import _slipped_m

R_OBJ_M = 0.03
R_TIP_M = 0.012


def _round_the_cylinder(turns_per_angle: float) -> tuple[np.ndarray, ...]:
    """One tip going 0.4 rad round a fixed cylinder (axis z), turning ``turns_per_angle`` times as far."""
    phi = np.linspace(0.0, 0.4, 81)
    radial = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=1)
    points = (R_OBJ_M * radial)[:, None, :]
    normals = -radial[:, None, :]
    centres = ((R_OBJ_M + R_TIP_M) * radial)[:, None, :]
    rotations = Rotation.from_rotvec(np.outer(turns_per_angle * phi, [0.0, 0.0, 1.0])).as_matrix()[:, None]
    active = np.ones((phi.size, 1), dtype=bool)
    return phi, centres, rotations, active, points, normals


def test_a_tip_rolling_round_a_fixed_cylinder_does_not_slip() -> None:
    phi, centres, rotations, active, points, normals = _round_the_cylinder((R_OBJ_M + R_TIP_M) / R_TIP_M)
    slipped = _slipped_m(
        centres, rotations, active, points, normals, np.zeros((phi.size, 3)), Rotation.identity(phi.size)
    )
    # Against a drag of R x 0.4 rad = 12 mm: zero to the midpoint rule's second order.
    assert np.abs(slipped).max() < 1e-5


def test_a_tip_turning_with_its_spoke_drags_its_contact_by_the_arc() -> None:
    phi, centres, rotations, active, points, normals = _round_the_cylinder(1.0)
    slipped = _slipped_m(
        centres, rotations, active, points, normals, np.zeros((phi.size, 3)), Rotation.identity(phi.size)
    )
    np.testing.assert_allclose(np.linalg.norm(slipped[-1, 0]), R_OBJ_M * phi[-1], rtol=0.01)
    # The tip's material runs ahead of the object's, along the way the contact goes round.
    tangent = np.array([-np.sin(phi[-1] / 2), np.cos(phi[-1] / 2), 0.0])
    assert slipped[-1, 0] @ tangent > 0.99 * np.linalg.norm(slipped[-1, 0])
    # Nothing is counted while the tip is off the object.
    active[:40] = False
    off = _slipped_m(
        centres, rotations, active, points, normals, np.zeros((phi.size, 3)), Rotation.identity(phi.size)
    )
    np.testing.assert_array_equal(off[:40], 0.0)
    assert np.linalg.norm(off[-1, 0]) < np.linalg.norm(slipped[-1, 0])


def test_a_tip_carried_with_a_moving_object_does_not_slip() -> None:
    m = 61
    s = np.linspace(0.0, 1.0, m)
    R_t = Rotation.from_rotvec(np.outer(0.5 * s, [0.3, 1.0, -0.2]))
    object_pos = np.stack([0.01 * s, -0.02 * s**2, 0.005 * np.sin(3 * s)], axis=1)
    point = np.array([R_OBJ_M, 0.0, 0.01])
    normal = np.array([-1.0, 0.0, 0.0])
    points = np.tile(point, (m, 1, 1))
    normals = np.tile(normal, (m, 1, 1))
    centres = (object_pos + R_t.apply(point - R_TIP_M * normal))[:, None, :]
    rotations = (R_t * Rotation.from_rotvec([0.1, 0.2, 0.3])).as_matrix()[:, None]
    slipped = _slipped_m(centres, rotations, np.ones((m, 1), dtype=bool), points, normals, object_pos, R_t)
    assert np.abs(slipped).max() < 1e-5
