"""HandInterface as behaviour: what a controller may rely on, checked on every implementation.

A runtime ``isinstance`` check against the Protocol only sees that the method
names exist. These tests use the methods as a controller would and hold each
hand to the protocol's docstrings: the clock, the joint read-out, the four
tactile frames, commands that move the joints, and refused targets that send
nothing. The simulated World and the stand-in hands of the controller tests
all run them; a new implementation joins ``HANDS``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from dexskill.control import TRIPOD_PRESHAPE
from dexskill.core.errors import SafetyStop
from dexskill.devices import COLUMNS, ROWS, HandInterface, TactileFrame
from dexskill.hands import Finger
from dexskill.hands.allegro import LOWER_LIMITS, UPPER_LIMITS
from dexskill.sim.world import World
from tests.control.stand_in import CarryingThumbHand, WallHand

HANDS: dict[str, Callable[[], HandInterface]] = {
    "World": World,
    "WallHand": lambda: WallHand(TRIPOD_PRESHAPE),
    "CarryingThumbHand": lambda: CarryingThumbHand(2.0, 0.5, held=True),
}
"""Every HandInterface the tests know, by name. StalledHand and SlowHand break the clock on purpose."""

SETTLE_STEPS = 100
"""Control periods (0.3 s on the Allegro) after which a servo has covered most of a 0.2 rad move."""


@pytest.fixture(params=list(HANDS))
def hand(request: pytest.FixtureRequest) -> HandInterface:
    return HANDS[request.param]()


def _ring_moved(q: np.ndarray, delta_rad: float = 0.2) -> np.ndarray:
    """``q`` with the ring finger's joints turned by ``delta_rad`` towards the middle of their range.

    The ring finger grasps nothing in any of the hands, so moving it presses on nothing.
    """
    target = q.copy()
    joints = Finger.RING.joints
    middle = 0.5 * (LOWER_LIMITS[joints] + UPPER_LIMITS[joints])
    target[joints] += np.clip(middle - q[joints], -delta_rad, delta_rad)
    return target


def test_step_advances_the_clock_by_whole_control_periods(hand: HandInterface) -> None:
    period = hand.control_period_s
    assert np.isfinite(period) and period > 0
    t0 = hand.time_s
    hand.step()
    assert hand.time_s == pytest.approx(t0 + period)
    hand.step(7)
    assert hand.time_s == pytest.approx(t0 + 8 * period)
    hand.step(0)
    assert hand.time_s == pytest.approx(t0 + 8 * period)


def test_joint_positions_are_sixteen_angles_inside_the_limits(hand: HandInterface) -> None:
    q = hand.joint_positions()
    assert q.shape == (16,) and q.dtype == np.float64
    assert np.all(np.isfinite(q))
    assert np.all(q >= LOWER_LIMITS - 1e-3) and np.all(q <= UPPER_LIMITS + 1e-3)
    # A read-out is the caller's to keep: changing it changes nothing in the hand.
    q[:] = 0.0
    assert not np.array_equal(hand.joint_positions(), q)


def test_tactile_frames_are_one_frame_per_pad(hand: HandInterface) -> None:
    hand.step()
    frames = list(hand.tactile_frames())
    assert len(frames) == 4
    for frame in frames:
        assert isinstance(frame, TactileFrame)
        assert frame.forces_n.shape == (ROWS, COLUMNS)
        assert np.all(np.isfinite(frame.forces_n)) and np.all(frame.forces_n >= 0.0)


def test_a_command_then_steps_move_the_joints_to_the_target(hand: HandInterface) -> None:
    q0 = hand.joint_positions()
    target = _ring_moved(q0)
    start_error = np.abs(target - q0).max()
    assert start_error > 0.1
    hand.command_joints(target)
    target[:] = q0  # the hand keeps its own copy of the command
    hand.step(SETTLE_STEPS)
    error = np.abs(hand.joint_positions() - _ring_moved(q0)).max()
    assert error < 0.2 * start_error


@pytest.mark.parametrize(
    ("joint", "value", "why"),
    [
        (13, np.nan, "not finite"),
        (5, np.inf, "not finite"),
        (0, UPPER_LIMITS[0] + 0.05, "beyond a limit"),
        (10, LOWER_LIMITS[10] - 0.05, "beyond a limit"),
    ],
)
def test_a_refused_target_sends_nothing(hand: HandInterface, joint: int, value: float, why: str) -> None:
    q0 = hand.joint_positions()
    good = _ring_moved(q0)
    hand.command_joints(good)
    bad = good.copy()
    bad[joint] = value
    with pytest.raises(SafetyStop):
        hand.command_joints(bad)
    hand.step(SETTLE_STEPS)
    # The hand still follows the last good target, as if the bad one had never been sent.
    q = hand.joint_positions()
    assert np.abs(q - good).max() < 0.2 * np.abs(good - q0).max(), why
    assert np.all(q >= LOWER_LIMITS - 1e-3) and np.all(q <= UPPER_LIMITS + 1e-3)


# -- the checks fail on a hand that breaks the protocol -------------------------------------------


class _DeafHand(WallHand):
    """Takes every command and moves nothing."""

    def command_joints(self, q_target: np.ndarray) -> None:
        super().command_joints(self._q)


class _SharingHand(WallHand):
    """Hands out its own joint array."""

    def joint_positions(self) -> np.ndarray:
        return self._q


class _RashHand(WallHand):
    """Applies a target before it checks it."""

    def command_joints(self, q_target: np.ndarray) -> None:
        self._q = np.clip(np.nan_to_num(np.asarray(q_target, dtype=float)), LOWER_LIMITS, UPPER_LIMITS)
        super().command_joints(q_target)


class _ThreePadHand(WallHand):
    def tactile_frames(self) -> list[TactileFrame]:
        return list(super().tactile_frames())[:3]


@pytest.mark.parametrize(
    ("broken", "check"),
    [
        (_DeafHand, lambda h: test_a_command_then_steps_move_the_joints_to_the_target(h)),
        (_SharingHand, lambda h: test_joint_positions_are_sixteen_angles_inside_the_limits(h)),
        (_RashHand, lambda h: test_a_refused_target_sends_nothing(h, 10, LOWER_LIMITS[10] - 0.05, "")),
        (_ThreePadHand, lambda h: test_tactile_frames_are_one_frame_per_pad(h)),
    ],
    ids=["deaf", "sharing", "rash", "three-pads"],
)
def test_a_hand_that_breaks_the_protocol_fails_its_check(
    broken: type[WallHand], check: Callable[[HandInterface], None]
) -> None:
    with pytest.raises(AssertionError):
        check(broken(TRIPOD_PRESHAPE))
