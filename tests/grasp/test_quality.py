"""Force closure and the Ferrari–Canny ε metric."""

import numpy as np
import pytest
from hypothesis import given, settings

from dexskill.grasp import Contact, ContactModel, ferrari_canny_l1, is_force_closure, primitive_wrenches
from tests.helpers import random_contacts, seeds, soft_pinch


@settings(max_examples=40, deadline=None)
@given(seeds)
def test_hull_and_lp_agree_on_force_closure(seed: int) -> None:
    rng = np.random.default_rng(seed)
    contacts = random_contacts(rng, int(rng.integers(2, 6)), mu_range=(0.05, 0.8))
    quality = ferrari_canny_l1(contacts)
    assert quality.force_closure == is_force_closure(contacts)
    assert (quality.epsilon > 0) == quality.force_closure


def test_two_frictionless_fingers_are_not_in_closure() -> None:
    contacts = [
        Contact(position=[s * 0.03, 0, 0], normal=[-s, 0, 0], model=ContactModel.FRICTIONLESS)
        for s in (1.0, -1.0)
    ]
    q = ferrari_canny_l1(contacts)
    assert not q and q.epsilon == 0.0
    assert not is_force_closure(contacts)


def test_epsilon_is_scale_free_and_grows_with_friction() -> None:
    rng = np.random.default_rng(2)
    contacts = random_contacts(rng, 4, models=(ContactModel.POINT_FRICTION,), mu_range=(0.5, 0.5))
    q = ferrari_canny_l1(contacts)
    assert q.force_closure
    scaled = [Contact(position=10 * c.position, normal=c.normal, mu=c.mu) for c in contacts]
    assert ferrari_canny_l1(scaled).epsilon == pytest.approx(q.epsilon, rel=1e-9)
    grippier = [Contact(position=c.position, normal=c.normal, mu=0.9) for c in contacts]
    assert ferrari_canny_l1(grippier).epsilon > q.epsilon


def test_epsilon_of_an_antipodal_soft_pinch_is_bounded_by_the_cone() -> None:
    """The ball inside the hull cannot be larger than the shortest primitive wrench."""
    contacts = soft_pinch()
    q = ferrari_canny_l1(contacts)
    assert q.force_closure
    P = primitive_wrenches(contacts)
    assert 0.0 < q.epsilon <= np.linalg.norm(P, axis=0).min()
