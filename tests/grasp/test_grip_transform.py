"""The grip transform G (eqs. 3–13) over random grasps of 3–6 contacts."""

import numpy as np
import pytest
from hypothesis import given, settings

from dexskill.core import GraspError
from dexskill.grasp import Contact, ContactModel, GripTransform, grip_transforms, wrench_matrix, wrench_rank
from tests.helpers import random_contacts, seeds


def _random_transform(seed: int) -> tuple[np.random.Generator, GripTransform]:
    rng = np.random.default_rng(seed)
    contacts = random_contacts(rng, int(rng.integers(3, 7)))
    W = wrench_matrix(contacts)
    assert wrench_rank(W) == 6  # random contacts on a sphere: full rank almost surely
    return rng, GripTransform.from_wrench_matrix(W)


@settings(max_examples=60)
@given(seeds)
def test_G_is_invertible_and_N_orthonormal(seed: int) -> None:
    _, g = _random_transform(seed)
    n = g.n
    assert g.N.shape == (n, n - 6)
    assert np.allclose(g.N.T @ g.N, np.eye(n - 6), atol=1e-10)
    assert np.allclose(g.W @ g.N, 0.0, atol=1e-10)
    assert np.allclose(g.W @ g.W_pinv, np.eye(6), atol=1e-9)
    assert np.allclose(g.G_inv_T @ g.G.T, np.eye(n), atol=1e-8)
    assert np.linalg.matrix_rank(g.G) == n


@settings(max_examples=60)
@given(seeds)
def test_c_round_trips_through_F(seed: int) -> None:
    rng, g = _random_transform(seed)
    c = rng.normal(size=g.n)
    F = g.generalized_forces(c)
    assert np.allclose(F[:6], g.W @ c)  # eq. 2: top of F is W c = -f
    assert np.allclose(g.contact_intensities(F), c, atol=1e-9)
    f, f_int = -F[:6], F[6:]
    assert np.allclose(g.intensities(f, f_int), c, atol=1e-9)


@settings(max_examples=60)
@given(seeds)
def test_particular_solution_balances_and_is_orthogonal_to_internal(seed: int) -> None:
    rng, g = _random_transform(seed)
    f = rng.normal(size=6)
    c_p = g.particular(f)
    assert np.allclose(g.W @ c_p, -f, atol=1e-9)
    assert np.allclose(g.N.T @ c_p, 0.0, atol=1e-9)
    # least norm: any other balancing c is longer
    other = c_p + g.N @ rng.normal(size=g.n - 6)
    assert np.linalg.norm(other) >= np.linalg.norm(c_p)


@settings(max_examples=60)
@given(seeds)
def test_power_is_conserved(seed: int) -> None:
    """F·V = c·d with d = G⁻¹ V (eqs. 9–12)."""
    rng, g = _random_transform(seed)
    c = rng.normal(size=g.n)
    V = rng.normal(size=g.n)
    d = g.twist_intensities(V)
    F = g.generalized_forces(c)
    assert np.isclose(F @ V, c @ d, rtol=1e-9, atol=1e-9)
    assert np.allclose(g.body_twist(d), V, atol=1e-8)
    # rigid motion (v_int = 0): d is W^T v
    V_rigid = np.concatenate([rng.normal(size=6), np.zeros(g.n - 6)])
    assert np.allclose(g.twist_intensities(V_rigid), g.W.T @ V_rigid[:6])


def test_rank_deficient_W_has_no_G() -> None:
    # three frictionless fingers cannot resist six wrench directions
    contacts = [
        Contact(position=p, normal=-np.asarray(p) / 0.05, model=ContactModel.FRICTIONLESS)
        for p in ([0.05, 0, 0], [-0.05, 0, 0], [0, 0.05, 0])
    ]
    with pytest.raises(GraspError, match="rank"):
        GripTransform.from_wrench_matrix(wrench_matrix(contacts))


def test_batched_G_matches_one_at_a_time() -> None:
    rng = np.random.default_rng(11)
    stack = np.stack(
        [wrench_matrix(random_contacts(rng, 4, models=(ContactModel.POINT_FRICTION,))) for _ in range(5)]
    )
    stack[2] = 0.0  # a degenerate sample
    G, N = grip_transforms(stack)
    for k in (0, 1, 3, 4):
        single = GripTransform.from_wrench_matrix(stack[k])
        assert np.allclose(G[k], single.G, atol=1e-9)
        assert np.allclose(N[k] @ N[k].T, single.N @ single.N.T, atol=1e-9)  # same null space
    assert np.all(np.isnan(G[2]))
