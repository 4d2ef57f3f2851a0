"""The grip a transfer plans where the hand's contacts leave it little friction to spare.

Two checks of the plan's forces against the physics they must hold in: the friction cone
itself (the LP's box admits √2 μ at its corners) and the supporting thumb's law (it presses
what the fingers push along its normal). Then the LEAP's grasp-and-lift of one demonstrator,
whose bottle slid out of the grip before either, planned and run within the bounds.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dexskill.hands import LEAP
from dexskill.skills import Skill, execute, extract, skill_object, transfer
from dexskill.skills.forces import solve_skill_forces
from dexskill.skills.phases import ContactState, Phase, PhaseContact
from dexskill.skills.starter import demonstrate, emulated_user, starter_scripts
from dexskill.skills.transfer import (
    FRICTION_MARGIN,
    HEAVY_SUPPORT_FLOOR,
    _exact_cone_forces,
    _outside_cone,
    _thumb_opposed,
)

MASS_KG = 0.15
GRAVITY_N = MASS_KG * 9.81
RADIUS_M = 0.03
MU = 1.0
TAN_ELEVATION = 0.8
"""Both contacts sit above the sphere's equator by atan(0.8), their normals pushing it down:
friction must carry the weight and that push, which needs μ > 0.8 in the cone, but only
μ > 0.8 / √2 in the box along its diagonal."""


def _high_pinch() -> tuple[np.ndarray, ...]:
    """Two contacts high on a sphere, gravity along −x, tangent frames turned 45° about the normals.

    Returns:
        t (m,), points, normals (m, 2, 3), tangents (m, 2, 2, 3), wrench (m, 6).
    """
    m = 3
    elevation = np.arctan(TAN_ELEVATION)
    s, c = np.sin(elevation), np.cos(elevation)
    points, normals, tangents = np.zeros((m, 2, 3)), np.zeros((m, 2, 3)), np.zeros((m, 2, 2, 3))
    for k, side in enumerate((1.0, -1.0)):
        outward = np.array([s, 0.0, side * c])
        normal = -outward
        up = np.array([c, 0.0, -side * s])  # in the tangent plane, towards +x
        across = np.cross(normal, up)
        # The box's corner lies along ``up``: t1 and t2 at 45° to it.
        t1, t2 = (up + across) / np.sqrt(2.0), (up - across) / np.sqrt(2.0)
        points[:, k], normals[:, k] = RADIUS_M * outward, normal
        tangents[:, k] = np.array([t1, t2])
    wrench = np.zeros((m, 6))
    wrench[:, 0] = -GRAVITY_N  # the weight, at the centre
    return np.linspace(0.0, 0.04, m), points, normals, tangents, wrench


def test_a_grip_outside_the_friction_cone_is_solved_again_inside_it_at_the_largest_margin() -> None:
    t, points, normals, tangents, wrench = _high_pinch()
    phases = (Phase(0.0, 1.0, (PhaseContact(0, ContactState.FIXED), PhaseContact(1, ContactState.FIXED))),)
    active = np.ones((len(t), 2), dtype=bool)
    f0 = 0.8
    halved = solve_skill_forces(
        t, phases, points, normals, tangents, [MU / FRICTION_MARGIN] * 2, wrench, f0_n=f0
    )
    assert not np.isfinite(halved.c).any()  # the margin leaves no grip
    box = solve_skill_forces(t, phases, points, normals, tangents, [MU] * 2, wrench, f0_n=f0)
    assert np.isfinite(box.c).all()
    assert _outside_cone(box.c, active, [MU, MU]).all()
    ratio = np.linalg.norm(box.c[..., 1:], axis=-1) / box.c[..., 0]
    assert ratio.max() > MU * 1.3  # the box's corner: up to √2 μ

    cone = _exact_cone_forces(
        box, np.ones(len(t), dtype=bool), active, t, phases, points, normals, tangents, [MU] * 2, wrench, f0
    )
    assert np.isfinite(cone.c).all()
    # μ / 1.4 < 0.8 holds no grip here; μ / 1.2 > 0.8 does, and the solver took it.
    margin = 1.2
    tangential = np.linalg.norm(cone.c[..., 1:], axis=-1)
    assert np.all(tangential <= MU / margin * cone.c[..., 0] + 1e-6)
    assert not _outside_cone(cone.c, active, [MU, MU]).any()
    # Equilibrium, summed here from the contacts' forces: the grip carries the weight.
    force = np.einsum("mk,mkj->mj", cone.c[..., 0], normals) + np.einsum(
        "mka,mkaj->mj", cone.c[..., 1:], tangents
    )
    moment = np.cross(
        points,
        np.einsum("mk,mkj->mkj", cone.c[..., 0], normals)
        + np.einsum("mka,mkaj->mkj", cone.c[..., 1:], tangents),
    ).sum(axis=1)
    np.testing.assert_allclose(force, -wrench[:, :3], atol=1e-6)
    np.testing.assert_allclose(moment, 0.0, atol=1e-7)
    # The least normal force at μ' = μ / 1.2 on the cone's edge, by hand: each contact's
    # friction μ' c_n cos θ up against its push c_n sin θ carries half the weight.
    elevation = np.arctan(TAN_ELEVATION)
    mu_used = MU / margin
    least = GRAVITY_N / 2.0 / (mu_used * np.cos(elevation) - np.sin(elevation))
    np.testing.assert_allclose(cone.c[..., 0], max(least, f0), rtol=1e-4)


def test_rows_no_margin_of_the_cone_holds_are_left_unsolved() -> None:
    t, points, normals, tangents, wrench = _high_pinch()
    phases = (Phase(0.0, 1.0, (PhaseContact(0, ContactState.FIXED), PhaseContact(1, ContactState.FIXED))),)
    active = np.ones((len(t), 2), dtype=bool)
    slippery = 0.75  # under tan θ = 0.8: no cone holds the weight; the box at 0.75 still does
    box = solve_skill_forces(t, phases, points, normals, tangents, [slippery] * 2, wrench, f0_n=0.8)
    assert np.isfinite(box.c).all() and _outside_cone(box.c, active, [slippery] * 2).all()
    cone = _exact_cone_forces(
        box,
        np.ones(len(t), dtype=bool),
        active,
        t,
        phases,
        points,
        normals,
        tangents,
        [slippery] * 2,
        wrench,
        0.8,
    )
    assert np.isnan(cone.c).all() and np.isnan(cone.residual).all()


def test_the_thumb_is_opposed_only_where_the_fingers_push_it_as_hard_as_its_plan() -> None:
    m = 4
    active = np.ones((m, 2), dtype=bool)
    R_t = Rotation.identity(m)
    index_normal = np.array([0.0, 0.0, -1.0])
    for tilt_deg, thumb_n, expected in ((0.0, 2.0, True), (50.0, 2.0, False), (50.0, 1.2, True)):
        tilt = np.radians(tilt_deg)
        thumb_normal = np.array([-np.sin(tilt), 0.0, np.cos(tilt)])
        normals = np.broadcast_to(np.array([index_normal, thumb_normal]), (m, 2, 3)).copy()
        force = np.broadcast_to(np.array([2.0, thumb_n]), (m, 2)).copy()
        # The index pushes the thumb along its normal by 2 cos(tilt): 2, 1.29, 1.29 N.
        assert _thumb_opposed((0, 3), active, force, normals, R_t) is expected
        assert bool(2.0 * np.cos(tilt) >= thumb_n) is expected
    # No thumb: nothing for the support law to give short.
    assert _thumb_opposed((0, 1), active, force, normals, R_t)


@pytest.fixture(scope="module")
def lift(tmp_path_factory: pytest.TempPathFactory, shared_calibrations: None) -> Skill:
    path: Path = tmp_path_factory.mktemp("leap-grip") / "lift.h5"
    demo = demonstrate(starter_scripts()["grasp-and-lift"], emulated_user(0, seed=0, users=5), path)
    return extract(path, demo.episode, name="grasp-and-lift")


@pytest.mark.slow
def test_the_leap_lifts_the_bottle_within_the_bounds(lift: Skill) -> None:
    # Seed 0 user 0 of 5: the LEAP's tips reach the bottle high on its far side, where the
    # thumb's normal pushes it 50° off the fingers' line. Before, the box grip asked 1.41 μ of
    # the middle and the thumb pressed 0.34 of its plan; the ring's touch went at 2.27 s.
    plan = transfer(lift, LEAP)
    assert plan.feasible, plan.reason
    assert plan.support_floor == HEAVY_SUPPORT_FLOOR  # the thumb keeps its whole target
    mu = [min(lift.contacts[i].mu, plan.spec.friction) for i in plan.tracks]
    carried = plan.active.sum(axis=1) >= 2
    assert not _outside_cone(plan.c[carried], plan.active[carried], mu).any()
    result = execute(plan)
    assert result.completed, result.reason
    assert not result.dropped
    assert result.position_rms_mm <= 5.0 and result.rotation_rms_deg <= 5.0
    assert result.force_error_rms_n <= 0.5


@pytest.mark.slow
def test_a_leap_grip_its_servos_cannot_press_is_a_cannot_naming_the_joint(lift: Skill) -> None:
    # The same grasp of a bottle ten times as heavy: every force the grip needs scales with
    # the load, so the torques do too, past the friction margin's 2 × 0.95 N m.
    heavy = dataclasses.replace(
        skill_object(lift), name="heavy-bottle", mass_kg=10 * skill_object(lift).mass_kg
    )
    plan = transfer(lift, LEAP, spec=heavy)
    assert not plan.feasible
    found = re.search(
        r"would need ([0-9.]+) N m at its joint (\d+) .* its servo gives ([0-9.]+) N m", plan.reason or ""
    )
    assert found, plan.reason
    need, joint, limit = float(found[1]), int(found[2]), float(found[3])
    assert limit == pytest.approx(0.95) and need > FRICTION_MARGIN * limit and 0 <= joint < 16
