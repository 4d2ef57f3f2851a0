"""The initial-grasp routine against a hand that exposes nothing but HandInterface.

The stand-in hand is kinematic: joints go where they are commanded, and each
fingertip pressing into a wall (a plane through a point, facing the finger) reads
a force k·depth on its WTS-FT frame. The routine must bring every force to F_d
using only what the protocol offers.
"""

from __future__ import annotations

import numpy as np
import pytest

from dexskill.control import TRIPOD_PRESHAPE, ForceGrasp, ForceRegulation, GraspConfig, GraspStatus
from dexskill.hands import Finger
from tests.control.stand_in import CarryingThumbHand, WallHand


@pytest.mark.parametrize("target", [2.0, 5.0])
def test_every_finger_settles_at_the_desired_force(target: float) -> None:
    hand = WallHand(TRIPOD_PRESHAPE)
    outcome = ForceGrasp(hand, GraspConfig(regulation=ForceRegulation(target), tolerance_n=0.2)).close()
    assert outcome.status is GraspStatus.GRASPED
    for finger, force in outcome.forces_n.items():
        assert force == pytest.approx(target, abs=0.2), finger
    # The ring finger, not part of the grasp, was never moved.
    np.testing.assert_array_equal(
        hand.joint_positions()[Finger.RING.joints], TRIPOD_PRESHAPE[Finger.RING.joints]
    )


def test_nothing_to_touch_times_out() -> None:
    hand = WallHand(TRIPOD_PRESHAPE)
    hand.walls = {}
    outcome = ForceGrasp(hand, GraspConfig(timeout_s=0.5)).close()
    assert not outcome
    assert outcome.status in (GraspStatus.TIMEOUT, GraspStatus.UNREACHABLE)
    assert all(force == 0.0 for force in outcome.forces_n.values())


def test_hold_keeps_regulating_when_the_wall_moves() -> None:
    hand = WallHand(TRIPOD_PRESHAPE)
    grasp = ForceGrasp(hand, GraspConfig(tolerance_n=0.2))
    assert grasp.close()
    point, normal = hand.walls[Finger.INDEX]
    hand.walls[Finger.INDEX] = (point - 0.003 * normal, normal)  # the object swells by 3 mm
    history = grasp.hold(1.0)
    assert history[0][Finger.INDEX] > 5.5  # the step in the force was felt ...
    assert history[-1][Finger.INDEX] == pytest.approx(5.0, abs=0.2)  # ... and regulated away


def test_bad_config_is_rejected() -> None:
    from dexskill.core.errors import ConfigError

    with pytest.raises(ConfigError, match="regulation"):
        GraspConfig(regulation=5.0)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="tolerance_n"):
        GraspConfig(tolerance_n=0.0)
    with pytest.raises(ConfigError, match="fingers: ring has no force target"):
        GraspConfig(fingers=(Finger.INDEX, Finger.RING))
    with pytest.raises(ConfigError, match="fingers"):
        GraspConfig(fingers=())


def test_sharing_the_load_without_a_thumb_keeping_its_point_is_rejected() -> None:
    """share_load acts only while the thumb holds its point: asked for otherwise, it says so."""
    from dexskill.control.support import SupportMode
    from dexskill.core.errors import ConfigError

    with pytest.raises(ConfigError, match="support_when_held=balance"):
        GraspConfig(share_load=True, support_when_held=SupportMode.BALANCE)
    with pytest.raises(ConfigError, match="share_load needs the thumb"):
        GraspConfig(share_load=True, fingers=(Finger.INDEX, Finger.MIDDLE))
    assert GraspConfig(share_load=True).share_load


@pytest.mark.parametrize(("base", "share"), [(2.0, 0.8), (0.5, 1.3)])
def test_sharing_the_load_puts_every_finger_equally_far_from_f_d(base: float, share: float) -> None:
    """F_T = a + b F_lead: the fixed point F_lead = (2 F_d − a) / (1 + b), the thumb as far above F_d."""
    hand = CarryingThumbHand(base, share)
    config = GraspConfig(share_load=True, tolerance_n=0.2, regulation=ForceRegulation(deadband_n=0.02))
    grasp = ForceGrasp(hand, config)
    assert grasp.close()
    hand.held = True
    grasp.hold(3.0)
    lead = (10.0 - base) / (1.0 + share)
    forces = grasp.forces()
    for finger in (Finger.INDEX, Finger.MIDDLE):
        assert forces[finger] == pytest.approx(lead, abs=0.05), finger
        assert grasp.targets[finger] == pytest.approx(lead, abs=0.05)
    assert forces[Finger.THUMB] - 5.0 == pytest.approx(5.0 - lead, abs=0.1)
    grasp.targets[Finger.INDEX] = 0.0  # a copy: the routine's own targets are not touched
    assert grasp.targets[Finger.INDEX] == pytest.approx(lead, abs=0.05)


def test_without_sharing_the_leading_fingers_keep_f_d() -> None:
    hand = CarryingThumbHand(2.0, 0.8)
    grasp = ForceGrasp(hand, GraspConfig(tolerance_n=0.2, regulation=ForceRegulation(deadband_n=0.02)))
    assert grasp.close()
    hand.held = True
    grasp.hold(3.0)
    forces = grasp.forces()
    assert forces[Finger.INDEX] == pytest.approx(5.0, abs=0.1)
    assert forces[Finger.THUMB] == pytest.approx(2.0 + 0.8 * 5.0, abs=0.15)
