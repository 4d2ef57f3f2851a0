"""The one-pass reach test agrees with the IK's own pitch search, which it lets the planner skip."""

from __future__ import annotations

import numpy as np
import pytest

from dexskill.hands import Finger, IKStatus
from dexskill.hands.allegro import LOWER_LIMITS, TIP_CENTRE_DISTAL, UPPER_LIMITS
from dexskill.hands.working_plane import solve_in_plane
from dexskill.planning.pitch_reach import reach_status, solve_nearest_pitch


@pytest.mark.parametrize("finger", [Finger.INDEX, Finger.MIDDLE])
def test_reach_status_agrees_with_the_ik_search_on_random_targets(finger: Finger) -> None:
    rng = np.random.default_rng(7)
    tool = TIP_CENTRE_DISTAL[finger.value]
    lo, hi = LOWER_LIMITS[finger.joints], UPPER_LIMITS[finger.joints]
    outcomes = {True: 0, False: 0}
    for _ in range(150):
        q = rng.uniform(lo, hi)
        uv = rng.uniform([-0.02, 0.0], [0.12, 0.13])  # around and beyond the finger's workspace
        pitch = float(rng.uniform(-1.0, 3.0))
        exact = solve_in_plane(finger, uv, q, tool_distal=tool, pitch_rad=pitch, nearest_pitch=True)
        fast = reach_status(finger, uv, q, tool, pitch)
        assert (fast is IKStatus.REACHABLE) == (exact.q is not None), (uv, q, pitch, exact.status)
        if exact.q is None:
            assert fast is exact.status  # and it names the same failure
        outcomes[exact.q is not None] += 1
    assert min(outcomes.values()) >= 20  # both answers were exercised


def test_the_thumb_has_no_pitch_to_search() -> None:
    with pytest.raises(ValueError, match="thumb"):
        reach_status(Finger.THUMB, np.zeros(2), np.zeros(4), np.zeros(3), 0.0)


@pytest.mark.parametrize("finger", [Finger.INDEX, Finger.MIDDLE])
def test_the_nearest_pitch_without_the_scan_is_the_iks_own(finger: Finger) -> None:
    rng = np.random.default_rng(11)
    tool = TIP_CENTRE_DISTAL[finger.value]
    lo, hi = LOWER_LIMITS[finger.joints], UPPER_LIMITS[finger.joints]
    far = 0
    for _ in range(150):
        q = rng.uniform(lo, hi)
        uv = rng.uniform([-0.02, 0.0], [0.12, 0.13])
        pitch = float(rng.uniform(-1.0, 3.0))
        exact = solve_in_plane(finger, uv, q, tool_distal=tool, pitch_rad=pitch, nearest_pitch=True)
        fast = solve_nearest_pitch(finger, uv, q, tool, pitch)
        assert fast.status is exact.status
        if exact.q is not None:
            assert fast.q is not None
            np.testing.assert_allclose(fast.q, exact.q, atol=1e-12)
            far += abs(float(np.sum(exact.q[1:])) - pitch) > 0.01  # found by the scan, not next to the pitch
    assert far >= 20
