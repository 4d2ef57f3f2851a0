"""The shipped objects' plans: which objects take them, and where they put each pad's contact."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dexskill.devices.tactile import PAD_LENGTH_M, PAD_WIDTH_M
from dexskill.experiments.grasp_setups import (
    SHIPPED_SETUPS,
    SweepRun,
    TurnsThroughSweep,
    force_shortfall,
    planned_setup,
    shipped_plan,
)
from dexskill.hands import forward_kinematics
from dexskill.hands.allegro import pad_coordinates
from dexskill.sim.objects import load_object

PLANNED = ("bottle", "curvy-bottle", "flat-jar")
"""The shipped objects, each of which starts from its plan (docs/rotation.md)."""


@pytest.mark.parametrize("name", PLANNED)
def test_a_shipped_plan_puts_every_contact_on_its_sensing_area_as_the_kinematics_place_it(name: str) -> None:
    spec = load_object(name)
    plan = shipped_plan(spec)
    assert plan is not None and plan.setup is not None and plan.cached
    setup, used = planned_setup(spec)
    assert used is not None and used.epsilon == plan.epsilon
    np.testing.assert_array_equal(setup.q_preshape, plan.setup.q_preshape)
    np.testing.assert_array_equal(setup.object_pos, plan.setup.object_pos)
    kin = forward_kinematics(plan.setup.q_preshape)
    for contact in plan.contacts:
        # The plan's pad offset against the same point put on the pad by forward kinematics.
        T = kin.T_palm_pad(contact.finger)
        p_pad = T[:3, :3].T @ (contact.point_palm - T[:3, 3])
        np.testing.assert_allclose(pad_coordinates(p_pad), contact.pad_offset_m, atol=2e-4)
        # The planner's margins for the patch: 2.5 mm across and 5 mm along inside the sensing area.
        across, along = np.abs(contact.pad_offset_m)
        assert across <= PAD_WIDTH_M / 2 - 0.0025 and along <= PAD_LENGTH_M / 2 - 0.005, contact


@pytest.mark.parametrize("name", PLANNED)
def test_no_run_starts_from_a_hand_searched_setup_and_an_object_made_otherwise_takes_no_shipped_plan(
    name: str,
) -> None:
    spec = load_object(name)
    setup, plan = planned_setup(spec)
    assert plan is not None and plan.cached  # the shipped file, not a fresh plan
    assert not np.array_equal(setup.q_preshape, SHIPPED_SETUPS[name].q_preshape)
    heavier = dataclasses.replace(spec, mass_kg=spec.mass_kg * 1.5)
    assert shipped_plan(heavier) is None  # made otherwise than the shipped file says: planned afresh


def _sweep_run(**changes: object) -> SweepRun:
    on_the_lines = SweepRun(
        friction_scale=1.0,
        mass_scale=1.0,
        cw_deg=-15.0,
        ccw_deg=15.0,
        dropped=False,
        estimate_error_deg=3.0,
        force_rms_n=(0.5, 0.5, 0.5),
        force_max_n=(1.5, 1.5, 1.5),
        tactile_rms_n=(9.0, 9.0, 0.5),  # only the thumb's tactile reading is judged
    )
    return dataclasses.replace(on_the_lines, **changes)


@pytest.mark.parametrize(
    ("changes", "turning", "forces"),
    [
        ({}, True, True),
        ({"dropped": True}, False, False),
        ({"ccw_deg": 14.9}, False, False),
        ({"estimate_error_deg": float("nan")}, False, False),  # no estimate is no pass
        ({"force_rms_n": (0.5, 0.51, 0.5)}, True, False),
        ({"force_max_n": (1.5, 1.5, 1.51)}, True, False),
        ({"tactile_rms_n": (0.0, 0.0, 0.51)}, True, False),
    ],
)
def test_the_sweep_test_judges_each_line_and_the_force_lines_only_when_asked(
    changes: dict[str, object], turning: bool, forces: bool
) -> None:
    test = TurnsThroughSweep(load_object("bottle"))
    run = _sweep_run(**changes)
    assert test.passes(run) is forces
    assert dataclasses.replace(test, force_line=False).passes(run) is turning
    assert test.name != dataclasses.replace(test, force_line=False).name  # the cache tells them apart


def test_the_shortfall_is_the_worst_figure_over_its_line() -> None:
    test = TurnsThroughSweep(load_object("bottle"))
    runs = [_sweep_run(), _sweep_run(force_rms_n=(0.2, 0.2, 0.9)), _sweep_run(force_max_n=(3.0, 0.1, 0.1))]
    assert force_shortfall(test, runs[:1]) == pytest.approx(1.0)
    assert force_shortfall(test, runs[:2]) == pytest.approx(1.8)
    assert force_shortfall(test, runs) == pytest.approx(2.0)
