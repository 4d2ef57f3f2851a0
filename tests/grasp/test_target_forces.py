"""nearest_to_targets: the closest statics lets every normal force come to its target."""

import itertools

import numpy as np
import pytest

from dexskill.core.errors import ConfigError
from dexskill.grasp import Contact, ContactModel, nearest_to_targets, wrench_matrix

R = 0.03
NO_LOAD = np.zeros(6)


def _ring(angles_deg: list[float], y_m: list[float], model: ContactModel, mu: float = 0.0) -> list[Contact]:
    """Contacts around a cylinder of radius R whose axis is y, pushing towards the axis."""
    out = []
    for angle, y in zip(angles_deg, y_m, strict=True):
        a = np.deg2rad(angle)
        radial = np.array([np.sin(a), 0.0, np.cos(a)])
        torsion = 0.005 if model is ContactModel.SOFT_FINGER else 0.0
        out.append(Contact(R * radial + [0, y, 0], -radial, model=model, mu=mu, torsion_mu=torsion))
    return out


def test_two_fingers_side_by_side_against_a_thumb_frictionless_meet_at_five_thirds() -> None:
    # Without friction the only balanced forces are s (1, 1, 2): the thumb carries both pushes.
    # max(|s - 5|, |2s - 5|) is smallest at s = 10/3, where both are 5/3.
    contacts = _ring([0.0, 0.0, 180.0], [0.02, -0.02, 0.0], ContactModel.FRICTIONLESS)
    result = nearest_to_targets(contacts, NO_LOAD, 5.0)
    assert result.spread_n == pytest.approx(5.0 / 3.0, abs=1e-7)
    assert result.normal_n == pytest.approx([10 / 3, 10 / 3, 20 / 3], abs=1e-6)


def test_normals_120_degrees_apart_meet_any_equal_target() -> None:
    contacts = _ring([0.0, 120.0, 240.0], [0.0, 0.0, 0.0], ContactModel.FRICTIONLESS)
    result = nearest_to_targets(contacts, NO_LOAD, 5.0)
    assert result.spread_n == pytest.approx(0.0, abs=1e-7)
    assert result.normal_n == pytest.approx([5.0, 5.0, 5.0], abs=1e-6)


@pytest.mark.parametrize("mu", [0.3, 0.7, 1.0])
def test_solution_balances_the_load_inside_the_friction_box(mu: float) -> None:
    contacts = _ring([0.0, 20.0, 190.0], [0.025, -0.025, 0.0], ContactModel.SOFT_FINGER, mu)
    weight = np.array([0.0, 0.0, -1.47, 0.0, 0.0, 0.0])
    result = nearest_to_targets(contacts, weight, 5.0)
    assert result
    c = result.c
    assert c is not None
    assert np.abs(wrench_matrix(contacts) @ c + weight).max() < 1e-8  # W c = -f
    for k in range(3):
        cn, t1, t2, tau = c[4 * k : 4 * k + 4]
        assert cn >= -1e-9
        assert max(abs(t1), abs(t2)) <= mu * cn + 1e-8
        assert abs(tau) <= 0.005 * cn + 1e-10
    assert np.abs(result.normal_n - 5.0).max() == pytest.approx(result.spread_n, abs=1e-7)


def test_more_friction_never_widens_the_spread_and_frictionless_is_the_widest() -> None:
    weight = np.array([0.0, 0.0, -1.47, 0.0, 0.0, 0.0])
    angles, ys = [0.0, 20.0, 190.0], [0.025, -0.025, 0.0]
    frictionless = nearest_to_targets(_ring(angles, ys, ContactModel.FRICTIONLESS), weight, 5.0).spread_n
    spreads = [
        nearest_to_targets(_ring(angles, ys, ContactModel.POINT_FRICTION, mu), weight, 5.0).spread_n
        for mu in (0.1, 0.5, 1.0, 2.0)
    ]
    assert all(b <= a + 1e-9 for a, b in itertools.pairwise(spreads))
    assert spreads[0] <= frictionless + 1e-9
    assert spreads[-1] < frictionless - 0.1  # friction does part of the work


def test_a_sampled_balanced_force_set_is_never_closer_than_the_optimum() -> None:
    # An independent path: random balanced, friction-feasible force sets built from the null space of W.
    contacts = _ring([0.0, 20.0, 190.0], [0.025, -0.025, 0.0], ContactModel.POINT_FRICTION, 0.8)
    W = wrench_matrix(contacts)
    optimum = nearest_to_targets(contacts, NO_LOAD, 5.0).spread_n
    _, s, vt = np.linalg.svd(W)
    null = vt[np.sum(s > 1e-9) :].T
    rng = np.random.default_rng(0)
    feasible = 0
    for _ in range(20_000):
        c = null @ rng.normal(size=null.shape[1]) * 8.0
        cn, ct = c[0::3], np.stack([c[1::3], c[2::3]], axis=1)
        if np.all(cn >= 0) and np.all(np.abs(ct).max(axis=1) <= 0.8 * cn):
            feasible += 1
            assert np.abs(cn - 5.0).max() >= optimum - 1e-9
    assert feasible > 100


def test_groups_sum_a_pads_contacts_and_ungrouped_contacts_are_free() -> None:
    # The thumb touches in two points; a fourth, untargeted contact can take any load.
    contacts = _ring([0.0, 0.0, 175.0, 185.0], [0.02, -0.02, 0.0, 0.0], ContactModel.FRICTIONLESS)
    grouped = nearest_to_targets(contacts, NO_LOAD, 5.0, groups=[[0], [1], [2, 3]])
    assert grouped.spread_n == pytest.approx(5.0 / 3.0, abs=0.05)
    # A helper beside the thumb: free, it carries what the thumb's low target leaves (0 spread);
    # targeted too, the two must share, and all four miss their targets by 1 N.
    helper = _ring([0.0, 0.0, 180.0, 180.0], [0.02, -0.02, 0.0, 0.0], ContactModel.FRICTIONLESS)
    free = nearest_to_targets(helper, NO_LOAD, [5.0, 5.0, 3.0], groups=[[0], [1], [2]])
    assert free.spread_n == pytest.approx(0.0, abs=1e-7)
    assert free.c is not None and free.c[3] == pytest.approx(7.0, abs=1e-6)  # the free contact's load
    targeted = nearest_to_targets(helper, NO_LOAD, [5.0, 5.0, 3.0, 3.0])
    assert targeted.spread_n == pytest.approx(1.0, abs=1e-7)


def test_an_unbalanceable_load_is_reported_not_solved() -> None:
    contacts = _ring([0.0], [0.0], ContactModel.FRICTIONLESS)
    sideways = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    result = nearest_to_targets(contacts, sideways, 5.0)
    assert not result and result.spread_n == float("inf") and result.c is None


@pytest.mark.parametrize(
    ("wrench", "targets", "groups", "match"),
    [
        (np.full(5, 0.0), 5.0, None, "wrench"),
        (np.array([np.nan, 0, 0, 0, 0, 0]), 5.0, None, "wrench"),
        (NO_LOAD, -1.0, None, "targets_n"),
        (NO_LOAD, 5.0, [[0], [7]], "groups"),
        (NO_LOAD, 5.0, [[]], "groups"),
    ],
)
def test_bad_input_names_the_problem(
    wrench: np.ndarray, targets: float, groups: list[list[int]] | None, match: str
) -> None:
    contacts = _ring([0.0, 180.0], [0.0, 0.0], ContactModel.FRICTIONLESS)
    with pytest.raises(ConfigError, match=match):
        nearest_to_targets(contacts, wrench, targets, groups=groups)


def test_a_frictionless_soft_finger_still_bounds_its_torsion() -> None:
    from dexskill.grasp.problem import friction_rows

    rows = friction_rows(ContactModel.SOFT_FINGER, 0.0, 0.005, None)
    c = np.array([5.0, 0.0, 0.0, 1.0])  # 1 N m of torsion on 5 N: far beyond 0.005 m x 5 N
    assert (rows @ c).max() > 0  # some row is violated
    assert (rows @ np.array([5.0, 0.0, 0.0, 0.02])).max() <= 0  # 0.02 N m is within 0.025
