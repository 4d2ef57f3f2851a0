"""The executor's tracking of rolling tips (issue 17): the material motion it reads, against hand kinematics.

A rigid tip that rolls without slip moves its material at the contact with the object's
surface there, so the executor reads each tip's material motion from the joints and keeps
it on the object's planned surface motion. Checked here: the material motion of a tip
rolling round a still cylinder is nil, of a tip spinning in place the arc its radius
sweeps; the surface motion of a turning object at a point fixed on it is that point's
displacement, at a point that moves over a still object nil; the material point's
Jacobian against finite differences of forward kinematics; and a clockwise roll on a
cylinder larger than the skill's, where the index and middle PIP sit at their limit,
turning the object within 10 % of its plan.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dexskill.hands import ALLEGRO
from dexskill.planning import plan_grasp
from dexskill.sim.objects import ObjectSpec, Shape
from dexskill.sim.random_objects import random_object
from dexskill.skills import execute, extract, transfer
from dexskill.skills.execute import material_path_m, surface_path_m
from dexskill.skills.hand_ik import HandIK
from dexskill.skills.other_object import turn_figures
from dexskill.skills.starter import demonstrate, emulated_user, starter_scripts
from dexskill.skills.transfer import TransferPlan

R_OBJ_M = 0.03
R_TIP_M = 0.012
CYLINDER = ObjectSpec(name="cyl", shape=Shape.CYLINDER, mass_kg=0.1, radius=R_OBJ_M, height=0.1)


def test_a_tip_rolling_round_a_still_cylinder_moves_no_material_at_the_contact() -> None:
    phi = np.linspace(0.0, 0.4, 81)
    radial = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=1)
    centres = (R_OBJ_M + R_TIP_M) * radial
    turns = Rotation.from_rotvec(np.outer((R_OBJ_M + R_TIP_M) / R_TIP_M * phi, [0.0, 0.0, 1.0])).as_matrix()
    path = material_path_m(centres, turns, -radial, R_TIP_M)
    # Against the centre's 16.8-mm arc: nil to the midpoint rule's second order.
    assert np.abs(path).max() < 1e-5


def test_a_tip_spinning_in_place_moves_its_contact_material_by_the_arc() -> None:
    angle = np.linspace(0.0, 0.3, 61)
    centres = np.zeros((angle.size, 3))
    turns = Rotation.from_rotvec(np.outer(angle, [0.0, 0.0, 1.0])).as_matrix()
    normal = np.tile([1.0, 0.0, 0.0], (angle.size, 1))
    path = material_path_m(centres, turns, normal, R_TIP_M)
    # ω × r n with ω along z, n along x: along +y, r × the angle.
    np.testing.assert_allclose(path[-1], [0.0, R_TIP_M * 0.3, 0.0], atol=1e-7)


def _plan(object_quat: np.ndarray, points_obj: np.ndarray, object_pos: np.ndarray) -> TransferPlan:
    m = len(object_quat)
    return TransferPlan(
        "roll",
        ALLEGRO,
        CYLINDER,
        True,
        None,
        (0,),
        (0,),
        np.linspace(0.0, 1.0, m),
        object_pos,
        object_quat,
        np.ones((m, 1), dtype=bool),
        points_obj,
        -points_obj / np.linalg.norm(points_obj, axis=2, keepdims=True),
    )


def test_the_surface_at_a_point_fixed_on_a_turning_object_moves_as_that_point() -> None:
    m = 101
    s = np.linspace(0.0, 1.0, m)
    R_t = Rotation.from_rotvec(np.outer(0.6 * s, [0.2, 1.0, -0.3]))
    object_pos = np.stack([0.01 * s, -0.004 * s**2, 0.003 * np.sin(2 * s)], axis=1)
    point = np.array([R_OBJ_M, 0.0, 0.02])
    plan = _plan(R_t.as_quat(scalar_first=True), np.tile(point, (m, 1, 1)), object_pos)
    path = surface_path_m(plan)
    displaced = object_pos + R_t.apply(point) - (object_pos[0] + R_t[0].apply(point))
    np.testing.assert_allclose(path[:, 0], displaced, atol=2e-6)


def test_the_surface_under_a_contact_moving_over_a_still_object_stays() -> None:
    m = 61
    phi = np.linspace(0.0, 0.5, m)
    points = (R_OBJ_M * np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=1))[:, None, :]
    plan = _plan(np.tile([1.0, 0.0, 0.0, 0.0], (m, 1)), points, np.tile([0.1, 0.0, 0.0], (m, 1)))
    assert np.abs(surface_path_m(plan)).max() < 1e-12


def test_the_material_jacobians_match_forward_kinematics() -> None:
    ik = HandIK(ALLEGRO)
    q = np.clip(np.full(16, 0.5), ALLEGRO.lower_limits, ALLEGRO.upper_limits)
    arms = np.array([[0.004, -0.006, 0.009], [0.0, 0.012, 0.0], [-0.01, 0.0, 0.003], [0.005, 0.005, -0.008]])
    centres, turns, jacobians = ik.material_jacobians(q, arms)
    np.testing.assert_allclose(centres, ik.tip_frames(q)[0])
    for finger in range(4):
        fixed = turns[finger].T @ arms[finger]  # the material point in the tip's own frame
        numeric = np.zeros((3, 4))
        for j in range(4):
            dq = np.zeros(16)
            dq[4 * finger + j] = 1e-6
            (c_hi, r_hi), (c_lo, r_lo) = ik.tip_frames(q + dq), ik.tip_frames(q - dq)
            numeric[:, j] = (c_hi[finger] + r_hi[finger] @ fixed - c_lo[finger] - r_lo[finger] @ fixed) / 2e-6
        np.testing.assert_allclose(jacobians[finger], numeric, atol=1e-6)
        # The material point is not the centre: the tip's turn moves it too.
        assert np.abs(jacobians[finger] - ik.jacobian(q, finger)).max() > 1e-3


@pytest.mark.slow
def test_the_clockwise_roll_on_a_larger_cylinder_turns_it_as_planned(
    tmp_path: Path, shared_calibrations: None
) -> None:
    """Seed 7's cylinder 1.135x the roller's size: the index and middle PIP at their 1.709-rad limit.

    Before the executor tracked the tips' material it turned 0.75-0.76 of its plan (seed 0,
    users 0-4, docs/transfer.md).
    """
    path = tmp_path / "cw.h5"
    demo = demonstrate(starter_scripts()["rotate-cw"], emulated_user(0, users=1), path)
    roll = extract(path, demo.episode, name="rotate-cw")
    spec = random_object(np.random.default_rng([7, 1]), shape=Shape.CYLINDER, name="cyl-1")
    assert spec.radius is not None and 1.1 <= 2 * spec.radius / 0.06 <= 1.2
    plan = transfer(roll, ALLEGRO, spec=spec, grasp=plan_grasp(spec, trials=0, use_cache=False))
    assert plan.feasible, plan.reason
    assert plan.rolling.any()
    result = execute(plan)
    assert result.completed and not result.dropped, result.reason
    turn = turn_figures(plan, result)
    assert turn.planned_deg < -8.0  # a roll, clockwise about the cylinder's axis
    assert abs(turn.ratio - 1.0) <= 0.1, turn
    assert result.rotation_rms_deg <= 5.0 and result.position_rms_mm <= 5.0
    assert result.force_error_rms_n <= 0.5
