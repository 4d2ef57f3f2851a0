"""The thumb's statics target: its closed form against the statics LP, its normals against sense_contacts."""

from __future__ import annotations

import numpy as np
import pytest

from dexskill.control import REGULATED_FINGERS, TRIPOD_PRESHAPE, ForceRegulation, sense_contacts
from dexskill.control.force_regulation import ThumbTarget
from dexskill.control.support import statics_support_n
from dexskill.control.touch import contact_normals_palm
from dexskill.devices import TactileFrame
from dexskill.devices.tactile import COLUMNS, ROWS
from dexskill.grasp import Contact, ContactModel, nearest_to_targets
from dexskill.grasp.contact import MAX_MU
from dexskill.hands.allegro import Finger


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


@pytest.mark.parametrize("seed", range(8))
def test_the_closed_form_is_the_thumb_normal_force_the_lp_balances(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n_t = _unit(np.array([1.0, 0.0, 0.0]) + 0.3 * rng.normal(size=3))
    n_i = _unit(np.array([-1.0, 0.4, 0.0]) + 0.3 * rng.normal(size=3))
    n_m = _unit(np.array([-1.0, -0.4, 0.0]) + 0.3 * rng.normal(size=3))
    regulation = ForceRegulation(target_n=(4.0, 6.0, 5.0), thumb=ThumbTarget.STATICS)
    closed = statics_support_n(regulation, {Finger.INDEX: n_i, Finger.MIDDLE: n_m, Finger.THUMB: n_t})
    # The internal-force balance only: every contact at the reference point, so no moments; the
    # leading fingers frictionless at their targets, the thumb free with ample friction.
    origin = np.zeros(3)
    contacts = [
        Contact(origin, n_i, model=ContactModel.FRICTIONLESS),
        Contact(origin, n_m, model=ContactModel.FRICTIONLESS),
        Contact(origin, n_t, model=ContactModel.POINT_FRICTION, mu=MAX_MU),
    ]
    lp = nearest_to_targets(contacts, np.zeros(6), [4.0, 6.0], groups=[[0], [1]])
    assert lp.spread_n == pytest.approx(0.0, abs=1e-6)
    assert lp.c is not None
    assert closed == pytest.approx(float(lp.c[2]), abs=1e-6)  # columns: index, middle, thumb's normal first


def test_the_fast_normals_are_those_of_the_sensed_contacts() -> None:
    forces = np.zeros((ROWS, COLUMNS))
    forces[2:5, 1:3] = 0.4
    forces[3, 0] = 0.2
    frames = [TactileFrame.from_forces(forces, 0.0) for _ in range(4)]
    q = TRIPOD_PRESHAPE + 0.05
    fast = contact_normals_palm(q, frames, REGULATED_FINGERS)
    sensed = sense_contacts(q, frames, REGULATED_FINGERS)
    for finger in REGULATED_FINGERS:
        contact, normal = sensed[finger], fast[finger]
        assert contact is not None and normal is not None
        np.testing.assert_allclose(normal, contact.normal_palm, atol=1e-12)


def test_without_every_touch_there_is_no_statics_target() -> None:
    regulation = ForceRegulation(5.0, thumb=ThumbTarget.STATICS)
    n = np.array([1.0, 0.0, 0.0])
    assert statics_support_n(regulation, {Finger.INDEX: None, Finger.MIDDLE: -n, Finger.THUMB: n}) is None
    assert statics_support_n(regulation, {Finger.INDEX: -n, Finger.MIDDLE: -n, Finger.THUMB: n}) == 10.0


@pytest.mark.parametrize("seed", range(4))
def test_with_the_leading_fingers_aiming_below_f_d_the_closed_form_is_the_lp_balance_at_their_aims(
    seed: int,
) -> None:
    """Under ``share_load`` index and middle aim at 2 F_d / (1 + c), not F_d: the thumb balances those."""
    rng = np.random.default_rng(100 + seed)
    n_t = _unit(np.array([1.0, 0.0, 0.0]) + 0.3 * rng.normal(size=3))
    n_i = _unit(np.array([-1.0, 0.4, 0.0]) + 0.3 * rng.normal(size=3))
    n_m = _unit(np.array([-1.0, -0.4, 0.0]) + 0.3 * rng.normal(size=3))
    regulation = ForceRegulation(target_n=5.0, thumb=ThumbTarget.STATICS)
    aims = {Finger.INDEX: 3.6, Finger.MIDDLE: 3.9}
    normals = {Finger.INDEX: n_i, Finger.MIDDLE: n_m, Finger.THUMB: n_t}
    closed = statics_support_n(regulation, normals, leading_targets_n=aims)
    origin = np.zeros(3)
    contacts = [
        Contact(origin, n_i, model=ContactModel.FRICTIONLESS),
        Contact(origin, n_m, model=ContactModel.FRICTIONLESS),
        Contact(origin, n_t, model=ContactModel.POINT_FRICTION, mu=MAX_MU),
    ]
    lp = nearest_to_targets(contacts, np.zeros(6), [3.6, 3.9], groups=[[0], [1]])
    assert lp.spread_n == pytest.approx(0.0, abs=1e-6)
    assert lp.c is not None
    assert closed == pytest.approx(float(lp.c[2]), abs=1e-6)
    at_f_d = statics_support_n(regulation, normals)
    assert at_f_d is not None and closed is not None and closed < at_f_d  # lower aims, less to balance
