"""The touch-only rotation estimate against rigid motions built independently of it."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dexskill.control.rotation_estimate import rigid_increment
from dexskill.control.touch import SensedContact
from dexskill.hands import Finger

FINGERS = (Finger.INDEX, Finger.MIDDLE, Finger.THUMB)


def _contacts(rng: np.random.Generator) -> list[SensedContact]:
    """Three contacts on a 30-mm cylinder about the palm's y axis, at 0°, 140° and 230° around it."""
    centre = np.array([0.09, 0.02, 0.03])
    out = []
    for finger, angle, y in zip(FINGERS, (0.0, 140.0, 230.0), (0.02, -0.02, 0.0), strict=True):
        a = np.radians(angle + rng.uniform(-10, 10))
        radial = np.array([np.sin(a), 0.0, np.cos(a)])
        point = centre + 0.03 * radial + [0, y, 0]
        out.append(SensedContact(finger, point, -radial, np.zeros(3), 5.0, False))
    return out


@pytest.mark.parametrize("seed", range(5))
def test_a_small_rigid_turn_about_y_is_recovered(seed: int) -> None:
    rng = np.random.default_rng(seed)
    contacts = _contacts(rng)
    angle = rng.uniform(-0.02, 0.02)
    pivot = rng.normal(0.09, 0.02, 3)
    shift = rng.normal(0, 0.001, 3)
    R = Rotation.from_rotvec([0.0, angle, 0.0]).as_matrix()
    moved = [R @ (c.p_palm - pivot) + pivot + shift for c in contacts]
    _dt, domega = rigid_increment(contacts, moved)
    # The estimate is first order in the turn: the error is O(angle²).
    np.testing.assert_allclose(domega, [0.0, angle, 0.0], atol=2 * angle**2 + 1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_a_small_rotation_about_any_axis_is_recovered_whole(seed: int) -> None:
    """A tilt about x or z must not leak into the turn about y (it did with a y-only model)."""
    rng = np.random.default_rng(100 + seed)
    contacts = _contacts(rng)
    rotvec = rng.uniform(-0.01, 0.01, 3)
    pivot = rng.normal(0.09, 0.02, 3)
    R = Rotation.from_rotvec(rotvec).as_matrix()
    moved = [R @ (c.p_palm - pivot) + pivot for c in contacts]
    _dt, domega = rigid_increment(contacts, moved)
    np.testing.assert_allclose(domega, rotvec, atol=3 * float(rotvec @ rotvec) + 1e-12)


def test_the_twist_of_a_rotation_is_its_angle_about_y() -> None:
    from dexskill.control.rotation_estimate import twist_about_y

    for angle in (-0.6, 0.2, 1.1):
        assert twist_about_y(Rotation.from_rotvec([0, angle, 0]).as_matrix()) == pytest.approx(angle)
    assert twist_about_y(Rotation.from_rotvec([0.5, 0, 0]).as_matrix()) == pytest.approx(0.0, abs=1e-12)


def test_pad_compression_along_the_normals_does_not_count_as_turning() -> None:
    contacts = _contacts(np.random.default_rng(0))
    moved = [c.p_palm + 0.0005 * c.normal_palm for c in contacts]  # each pad pressed 0.5 mm deeper
    _dt, domega = rigid_increment(contacts, moved)
    np.testing.assert_allclose(domega, 0.0, atol=1e-12)


def test_a_pure_translation_is_no_turn() -> None:
    contacts = _contacts(np.random.default_rng(1))
    shift = np.array([0.002, -0.001, 0.003])
    dt, domega = rigid_increment(contacts, [c.p_palm + shift for c in contacts])
    np.testing.assert_allclose(domega, 0.0, atol=1e-12)
    # Only the tangential components are seen; the shift's part along every normal is not.
    assert np.linalg.norm(dt) <= np.linalg.norm(shift) + 1e-12


def test_two_contacts_are_not_enough() -> None:
    contacts = _contacts(np.random.default_rng(2))[:2]
    with pytest.raises(ValueError, match="three contacts"):
        rigid_increment(contacts, [c.p_palm for c in contacts])
