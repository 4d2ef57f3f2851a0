"""Contacts, their tangent frames and the wrench matrix W (eq. 2)."""

import numpy as np
import pytest
from hypothesis import given, settings

from dexskill.core import ConfigError
from dexskill.grasp import Contact, ContactModel, wrench_matrix, wrench_matrix_batch
from tests.helpers import random_contacts, seeds


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"normal": [0.0, 0.0, 0.0]}, "normal: must be a non-zero vector"),
        ({"normal": [np.nan, 0.0, 1.0]}, "normal: must be finite"),
        ({"mu": -0.1}, "contact mu: must be >= 0, got -0.1"),
        ({"mu": 1e-9}, r"contact mu: must be 0 or in \[1e-06, 10\], got 1e-09"),
        ({"mu": 1e20}, "contact mu: must be <= 10, got 1e\\+20"),
        ({"model": "sticky"}, "allowed: frictionless, point_friction, soft_finger"),
        ({"model": ContactModel.SOFT_FINGER}, "torsion_mu"),
        ({"min_normal": 1.0, "max_normal": 0.5}, "max_normal"),
        ({"tangents": ([1.0, 0.0, 0.0], [1.0, 0.0, 0.0])}, "orthogonal"),
        ({"tangent": [0.0, 0.0, 1.0]}, "parallel to the normal"),
    ],
)
def test_bad_contacts_are_rejected(kwargs: dict[str, object], message: str) -> None:
    args: dict[str, object] = {"position": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}
    args.update(kwargs)
    with pytest.raises(ConfigError, match=message):
        Contact(**args)  # type: ignore[arg-type]


@given(seeds)
def test_tangent_frame_is_orthonormal(seed: int) -> None:
    rng = np.random.default_rng(seed)
    normal = rng.normal(size=3)
    c = Contact(position=np.zeros(3), normal=normal)
    frame = np.stack([c.normal, c.t1, c.t2])
    assert np.allclose(frame @ frame.T, np.eye(3), atol=1e-12)
    assert np.allclose(c.normal, normal / np.linalg.norm(normal))


def test_slip_is_projected_onto_the_tangent_plane() -> None:
    c = Contact(position=np.zeros(3), normal=[0, 0, 1], slip=[1.0, 0.0, 5.0])
    assert np.allclose(c.slip, [1.0, 0.0, 0.0])
    assert c.sliding
    with pytest.raises(ConfigError, match="tangent plane"):
        Contact(position=np.zeros(3), normal=[0, 0, 1], slip=[0.0, 0.0, 1.0])


@settings(max_examples=50)
@given(seeds)
def test_W_gives_contact_velocities_by_duality(seed: int) -> None:
    """Wᵀ v is each contact point's velocity along its wrench axes (an independent path)."""
    rng = np.random.default_rng(seed)
    contacts = random_contacts(rng, int(rng.integers(2, 6)))
    W = wrench_matrix(contacts)
    v, w = rng.normal(size=3), rng.normal(size=3)
    d = W.T @ np.concatenate([v, w])
    expected = []
    for c in contacts:
        velocity = v + np.cross(w, c.position)
        expected += [velocity @ c.normal, velocity @ c.t1, velocity @ c.t2]
        if c.model is ContactModel.SOFT_FINGER:
            expected.append(w @ c.normal)
    assert np.allclose(d, expected, atol=1e-12)


def test_W_force_rows_balance_a_pushed_box() -> None:
    """Two opposing fingers squeezing a box: W c = 0 for equal normals (internal force)."""
    a = Contact(position=[0.05, 0, 0], normal=[-1, 0, 0], mu=0.5)
    b = Contact(position=[-0.05, 0, 0], normal=[1, 0, 0], mu=0.5)
    W = wrench_matrix([a, b])
    assert W.shape == (6, 6)
    c = np.array([2.0, 0, 0, 2.0, 0, 0])
    assert np.allclose(W @ c, 0.0)
    lift = np.array([0, 0, 1.0, 0, 0, 1.0])  # unit intensity on each t2
    net = W @ lift
    assert np.allclose(net[:3], a.t2 + b.t2)


def test_batch_matches_single() -> None:
    rng = np.random.default_rng(3)
    contacts = random_contacts(rng, 4)
    single = wrench_matrix(contacts)
    batch = wrench_matrix_batch(
        np.stack([c.position for c in contacts])[None].repeat(3, axis=0),
        np.stack([c.normal for c in contacts]),
        np.stack([c.t1 for c in contacts]),
        np.stack([c.t2 for c in contacts]),
        [c.model for c in contacts],
    )
    assert batch.shape == (3, *single.shape)
    assert np.allclose(batch, single)
