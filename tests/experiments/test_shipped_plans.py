"""The shipped objects' plans: which objects take them, and where they put each pad's contact."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dexskill.devices.tactile import PAD_LENGTH_M, PAD_WIDTH_M
from dexskill.experiments.grasp_setups import SHIPPED_SETUPS, planned_setup, shipped_plan
from dexskill.hands import forward_kinematics
from dexskill.hands.allegro import pad_coordinates
from dexskill.sim.objects import load_object

PLANNED = ("curvy-bottle",)
"""The shipped objects that start from their plans (docs/rotation.md says why the bottle does not yet)."""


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


@pytest.mark.parametrize("name", ["bottle", "flat-jar"])
def test_the_others_keep_their_hand_searched_setups_and_any_other_object_takes_no_shipped_plan(
    name: str,
) -> None:
    spec = load_object(name)
    assert shipped_plan(spec) is None
    setup, plan = planned_setup(spec)
    assert setup is SHIPPED_SETUPS[name] and plan is None
    heavier = dataclasses.replace(load_object("bottle"), mass_kg=0.2)
    assert shipped_plan(heavier) is None  # made otherwise than the shipped file says: planned afresh
