"""The hold experiment as a library call: its result, its JSON and its callbacks."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dexskill.control import GraspStatus
from dexskill.core.errors import ConfigError
from dexskill.experiments import HoldResult, hold_grasp
from dexskill.hands import Finger
from dexskill.sim import World, load_object


def test_a_short_hold_of_the_bottle_grasps_it_and_reports_it() -> None:
    seen: list[World] = []
    calls = []
    result = hold_grasp(
        load_object("bottle"),
        hold_s=0.2,
        prepare=seen.append,
        on_iteration=lambda world: calls.append(world.time_s),
    )
    assert isinstance(result, HoldResult) and result
    assert result.grasp is GraspStatus.GRASPED and not result.dropped
    assert list(result.fingers) == [Finger.INDEX, Finger.MIDDLE, Finger.THUMB]
    assert len(seen) == 1 and calls == sorted(calls) and len(calls) > 1
    doc = json.loads(json.dumps(result.to_json()))
    assert list(doc) == ["object", "grasp", "dropped", "slip_mm", "fingers", "force_floor_n"]
    assert doc["slip_mm"] == pytest.approx(result.slip_m * 1000.0)
    for finger, row in result.fingers.items():
        assert row.min_n <= row.mean_n <= row.max_n
        assert doc["fingers"][finger.label]["true_mean_n"] == row.true_mean_n
    assert np.isfinite(result.force_floor_n)


@pytest.mark.parametrize("hold_s", [0.0, -1.0, float("nan")])
def test_a_hold_needs_a_positive_duration(hold_s: float) -> None:
    with pytest.raises(ConfigError, match="hold_s"):
        hold_grasp(load_object("bottle"), hold_s=hold_s)
