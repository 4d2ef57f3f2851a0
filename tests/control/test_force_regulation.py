"""One force regulation owns F_d: the closing routine and the rotation controller both follow it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dexskill.control import (
    TRIPOD_PRESHAPE,
    Direction,
    ForceGrasp,
    ForceRegulation,
    GraspConfig,
    VirtualContactConfig,
    VirtualContactController,
    delta_d,
)
from dexskill.core.errors import ConfigError
from dexskill.hands import Finger
from tests.control.stand_in import STIFFNESS_N_PER_M, WallHand


def test_one_number_is_every_finger_s_target_and_three_are_index_middle_thumb() -> None:
    assert ForceRegulation().targets_n == (5.0, 5.0, 5.0)
    assert ForceRegulation(3.0).targets_n == (3.0, 3.0, 3.0)
    regulation = ForceRegulation((4.0, 4.5, np.float64(3.0)))
    assert [regulation.target_for(f) for f in (Finger.INDEX, Finger.MIDDLE, Finger.THUMB)] == [4.0, 4.5, 3.0]
    assert ForceRegulation(np.array([3.0, 3.0, 3.0])) == ForceRegulation(3.0)  # equal however written
    assert ForceRegulation(np.array(3.0)).targets_n == (3.0, 3.0, 3.0)
    assert ForceRegulation(3.0) != ForceRegulation(3.0, deadband_n=0.2)
    with pytest.raises(ConfigError, match="no target for the ring finger"):
        regulation.target_for(Finger.RING)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"target_n": 0.4}, "target_n: must be >= 0.5 N, got 0.4"),
        ({"target_n": 10.5}, "target_n: must be <= 10 N, got 10.5"),
        ({"target_n": float("nan")}, "target_n: expected a finite number"),
        ({"target_n": "5"}, "target_n: expected a number"),
        ({"target_n": True}, "target_n: expected a number"),
        ({"target_n": (5.0, 5.0, 0.1)}, r"target_n\[thumb\]: must be >= 0.5 N, got 0.1"),
        ({"target_n": (5.0, 5.0)}, "target_n: expected one number or 3 .index, middle, thumb., got 2"),
        ({"target_n": np.ones((3, 3))}, r"target_n\[index\]: expected a number"),
        ({"deadband_n": -0.1}, "deadband_n: must be >= 0 N"),
        ({"target_n": 1.0, "deadband_n": 1.0}, "deadband_n: must be below the smallest target 1 N"),
    ],
)
def test_out_of_range_values_are_refused_naming_the_field(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        ForceRegulation(**kwargs)  # type: ignore[arg-type]


def test_both_configs_take_the_regulation_and_check_their_own_bounds_against_it() -> None:
    regulation = ForceRegulation((6.0, 5.0, 4.0))
    assert GraspConfig(regulation=regulation).regulation is regulation
    controller = VirtualContactConfig(regulation=regulation)
    assert [controller.target(f) for f in (Finger.INDEX, Finger.MIDDLE, Finger.THUMB)] == [6.0, 5.0, 4.0]
    with pytest.raises(ConfigError, match=r"force_ceiling_n \(9.0\) must exceed every .* \(up to 10 N\)"):
        VirtualContactConfig(regulation=ForceRegulation(10.0), force_ceiling_n=9.0)
    with pytest.raises(ConfigError, match="weak_grip_n must lie in \\[0, 4\\) N"):
        VirtualContactConfig(regulation=regulation, weak_grip_n=4.5)
    with pytest.raises(ConfigError, match="contact_floor_n must lie in \\[0, 1\\) N"):
        VirtualContactConfig(regulation=ForceRegulation(1.0), contact_floor_n=1.0)
    for config in (GraspConfig, VirtualContactConfig):
        with pytest.raises(ConfigError, match="regulation: expected a ForceRegulation, got float"):
            config(regulation=5.0)  # type: ignore[arg-type]


def test_the_rotation_law_stays_within_the_regulation_s_deadband() -> None:
    wide = VirtualContactConfig(regulation=ForceRegulation(deadband_n=0.3))
    assert delta_d(-0.2, wide) == 0.0
    assert delta_d(-0.2, VirtualContactConfig()) > 0.0  # outside the default 0.1 N: closes on the thumb
    assert delta_d(0.2, VirtualContactConfig()) < 0.0


def test_the_closing_routine_settles_every_finger_at_its_own_target() -> None:
    regulation = ForceRegulation((3.0, 4.0, 5.0))
    hand = WallHand(TRIPOD_PRESHAPE)
    grasp = ForceGrasp(hand, GraspConfig(regulation=regulation, tolerance_n=0.2))
    outcome = grasp.close()
    assert outcome, outcome
    for finger, force in outcome.forces_n.items():
        assert force == pytest.approx(regulation.target_for(finger), abs=0.2), finger
    assert grasp.targets == {Finger.INDEX: 3.0, Finger.MIDDLE: 4.0, Finger.THUMB: 5.0}


def test_the_controller_regulates_every_finger_to_its_own_target() -> None:
    """Walls at 5 N on every pad; targets 4, 5, 6 N: index backs off, thumb presses on, middle stays."""
    regulation = ForceRegulation((4.0, 5.0, 6.0))
    config = VirtualContactConfig(regulation=regulation, support_deadband_n=None)
    hand = WallHand(TRIPOD_PRESHAPE, gap_m=-5.0 / STIFFNESS_N_PER_M)
    controller = VirtualContactController(hand, TRIPOD_PRESHAPE, config)
    for _ in range(60):
        controller.iterate(Direction.STOP)
    for finger in (Finger.INDEX, Finger.MIDDLE, Finger.THUMB):
        assert hand.force(finger) == pytest.approx(regulation.target_for(finger), abs=0.15), finger


def test_rotation_options_hold_one_regulation_for_the_closing_and_the_turn() -> None:
    from dexskill.experiments.inhand_rotation import RotationOptions

    regulation = ForceRegulation(3.0)
    options = RotationOptions().with_regulation(regulation)
    assert options.grasp.regulation == options.controller.regulation == options.regulation == regulation
    with pytest.raises(ConfigError, match=r"grasp\.regulation and controller\.regulation"):
        RotationOptions(grasp=dataclasses.replace(GraspConfig(), regulation=regulation))
