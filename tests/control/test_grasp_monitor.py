"""Grasp health from sensed contacts: force closure, ε and the friction margin."""

from __future__ import annotations

import numpy as np
import pytest

from dexskill.control.grasp_monitor import GraspMonitor
from dexskill.control.touch import SensedContact
from dexskill.hands import Finger

FINGERS = (Finger.INDEX, Finger.MIDDLE, Finger.THUMB)


def _ring(angles_deg: list[float], forces: list[float]) -> list[SensedContact]:
    out = []
    for finger, angle, force in zip(FINGERS, angles_deg, forces, strict=True):
        a = np.radians(angle)
        radial = np.array([np.sin(a), 0.0, np.cos(a)])
        out.append(SensedContact(finger, 0.03 * radial, -radial, np.zeros(3), force, False))
    return out


def test_three_contacts_120_degrees_apart_at_equal_force_are_healthy() -> None:
    health = GraspMonitor(mu=0.5).assess(_ring([0, 120, 240], [5, 5, 5]))
    assert health.n_contacts == 3
    assert health.epsilon > 0
    assert health.friction_margin_n > 0


def test_forces_that_cannot_balance_inside_the_cones_have_no_margin() -> None:
    # Two fingers side by side against one thumb, all at 5 N: the thumb would need 10 N.
    health = GraspMonitor(mu=0.3, band=0.1).assess(_ring([0, 10, 185], [5, 5, 5]))
    assert np.isnan(health.friction_margin_n) or health.friction_margin_n < 0


def test_more_friction_means_a_wider_margin_and_a_larger_epsilon() -> None:
    contacts = _ring([0, 120, 240], [5, 5, 5])
    low, high = GraspMonitor(mu=0.3).assess(contacts), GraspMonitor(mu=0.8).assess(contacts)
    assert high.friction_margin_n > low.friction_margin_n
    assert high.epsilon > low.epsilon


def test_a_single_contact_is_no_grasp() -> None:
    health = GraspMonitor().assess(_ring([0, 120, 240], [5, 0, 0]))
    assert health.n_contacts == 1 and health.epsilon == 0.0 and np.isnan(health.friction_margin_n)


@pytest.mark.parametrize("band", [0.0, -0.1, 1.0])
def test_bad_band_is_refused(band: float) -> None:
    from dexskill.core.errors import ConfigError

    with pytest.raises(ConfigError, match="band"):
        GraspMonitor(band=band)
