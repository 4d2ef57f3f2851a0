"""Re-centring a leading contact across its pad with the abduction joint (``recentre_across_m``)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pytest

from dexskill.control import TRIPOD_PRESHAPE, Direction
from dexskill.control.virtual_contact import VirtualContactConfig, VirtualContactController
from dexskill.core.errors import ConfigError
from dexskill.devices import TactileFrame
from dexskill.devices.tactile import COLUMNS, ROWS, TEXEL_PITCH_M
from dexskill.hands import Finger, forward_kinematics
from tests.control.stand_in import STIFFNESS_N_PER_M, WallHand

OFFSET_M = 0.005
"""How far across its pad each leading finger's contact starts [m]."""
LIT_ROWS = slice(1, 7)


class SideContactHand(WallHand):
    """Walls as in `WallHand`, but each leading finger touches a ridge fixed in the palm frame.

    The ridge lies ``OFFSET_M`` across the pad at the start; the frame lights the two
    columns about it so that the barycentre across is where the ridge meets the pad.
    """

    def __init__(self) -> None:
        super().__init__(TRIPOD_PRESHAPE, gap_m=-5.0 / STIFFNESS_N_PER_M)
        kin = forward_kinematics(TRIPOD_PRESHAPE)
        self.ridges = {
            f: kin.T_palm_pad(f)[:3, 3] + OFFSET_M * kin.T_palm_pad(f)[:3, 0]
            for f in (Finger.INDEX, Finger.MIDDLE)
        }

    def across_m(self, finger: Finger) -> float:
        """The ridge's distance across the pad from its centre line [m], by forward kinematics."""
        T = forward_kinematics(self._q).T_palm_pad(finger)
        return float((self.ridges[finger] - T[:3, 3]) @ T[:3, 0])

    def tactile_frames(self) -> Sequence[TactileFrame]:
        frames = list(super().tactile_frames())
        centres = (np.arange(COLUMNS) - (COLUMNS - 1) / 2) * TEXEL_PITCH_M
        for finger in self.ridges:
            a = float(np.clip(self.across_m(finger), centres[0], centres[-1]))
            k = min(int((a - centres[0]) // TEXEL_PITCH_M), COLUMNS - 2)
            w = (a - centres[k]) / TEXEL_PITCH_M
            forces = np.zeros((ROWS, COLUMNS))
            per_row = self.force(finger) / len(range(ROWS)[LIT_ROWS])
            forces[LIT_ROWS, k] = (1 - w) * per_row
            forces[LIT_ROWS, k + 1] = w * per_row
            frames[finger.value] = TactileFrame.from_forces(forces, self._t)
        return frames


def _sensed_across_m(hand: SideContactHand, finger: Finger) -> float:
    contact = hand.tactile_frames()[finger.value].contact()
    assert contact is not None
    return float(contact.point_pad[0])


def test_a_contact_off_centre_is_brought_back_within_the_margin_by_abduction_alone() -> None:
    margin_m = 0.002
    hand = SideContactHand()
    assert _sensed_across_m(hand, Finger.MIDDLE) == pytest.approx(OFFSET_M, abs=3e-4)
    controller = VirtualContactController(
        hand, TRIPOD_PRESHAPE, VirtualContactConfig(recentre_across_m=margin_m)
    )
    for _ in range(10):
        controller.iterate(Direction.STOP)
    for finger in (Finger.INDEX, Finger.MIDDLE):
        # Touch and kinematics agree that the pad now lies under the ridge, within the margin.
        assert abs(hand.across_m(finger)) <= margin_m + 3e-4, finger
        assert _sensed_across_m(hand, finger) == pytest.approx(hand.across_m(finger), abs=3e-4)
        assert controller.q_command[finger.joints.start] != TRIPOD_PRESHAPE[finger.joints.start]
    # The thumb has no abduction to steer by: its joints 12 and 13 stay.
    np.testing.assert_array_equal(controller.q_command[12:14], TRIPOD_PRESHAPE[12:14])


def test_without_recentring_the_abduction_joints_stay_and_the_contact_stays_off_centre() -> None:
    hand = SideContactHand()
    controller = VirtualContactController(hand, TRIPOD_PRESHAPE)
    for _ in range(10):
        controller.iterate(Direction.STOP)
    for finger in (Finger.INDEX, Finger.MIDDLE):
        assert controller.q_command[finger.joints.start] == TRIPOD_PRESHAPE[finger.joints.start]
        assert hand.across_m(finger) == pytest.approx(OFFSET_M, abs=3e-4)


@pytest.mark.parametrize("margin_m", [0.0, -0.001, 0.006, float("nan")])
def test_a_recentring_margin_beyond_the_texel_centres_is_refused(margin_m: float) -> None:
    with pytest.raises(ConfigError, match="recentre_across_m"):
        VirtualContactConfig(recentre_across_m=margin_m)


class DraggedContactHand(SideContactHand):
    """The ridge moves with the pad, as an object the pad drags across by friction: the contact
    stays ``OFFSET_M`` across however the abduction joint turns."""

    def across_m(self, finger: Finger) -> float:
        return OFFSET_M


@pytest.mark.parametrize("slack_m", [0.0005, 0.0015])
def test_a_contact_that_follows_the_pad_moves_it_across_no_further_than_the_slack(slack_m: float) -> None:
    hand = DraggedContactHand()
    config = VirtualContactConfig(recentre_across_m=0.002, recentre_slack_m=slack_m)
    controller = VirtualContactController(hand, TRIPOD_PRESHAPE, config)
    for _ in range(20):  # at 0.01 rad an iteration, unbounded it would turn 0.2 rad
        controller.iterate(Direction.STOP)
    start = forward_kinematics(TRIPOD_PRESHAPE)
    now = forward_kinematics(controller.q_command)
    for finger in (Finger.INDEX, Finger.MIDDLE):
        # How far the pad moved across itself, by kinematics; one step may overshoot the slack.
        T0 = start.T_palm_pad(finger)
        travel_m = abs(float((now.T_palm_pad(finger)[:3, 3] - T0[:3, 3]) @ T0[:3, 0]))
        one_step_m = 0.01 * 0.1  # RECENTRE_STEP_RAD at most 0.1 m from the abduction axis
        assert 0.5 * slack_m < travel_m <= slack_m + one_step_m, finger
        assert _sensed_across_m(hand, finger) == pytest.approx(OFFSET_M, abs=3e-4)


@pytest.mark.parametrize("slack_m", [0.0, -0.001, float("inf"), float("nan")])
def test_a_recentring_slack_that_is_not_a_positive_number_is_refused(slack_m: float) -> None:
    with pytest.raises(ConfigError, match="recentre_slack_m"):
        VirtualContactConfig(recentre_slack_m=slack_m)
