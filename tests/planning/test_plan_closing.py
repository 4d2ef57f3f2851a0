"""A plan records the closing its trial and turning test closed by, and a run from it closes so.

A plan chosen by a trial that closed towards the thumb says nothing of how the balanced closing
(`Closing.SENSED_NORMAL`) holds or turns from it (docs/planning.md, "Plans judged by the closing
they run with"), so the closing is part of the plan, of its JSON and of its cache key."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from dexskill.control import Closing, Direction, Phase
from dexskill.core.errors import ConfigError
from dexskill.data import shipped
from dexskill.experiments.grasp_setups import shipped_plan
from dexskill.experiments.inhand_rotation import RotationOptions, run_rotation
from dexskill.experiments.rotation_run import RotationRun
from dexskill.planning import GraspPlan, cache_dir, hold_trial, plan_grasp, plan_key
from dexskill.sim import load_object
from dexskill.sim.objects import ObjectSpec
from dexskill.sim.random_objects import random_objects

SHORT = (Phase(Direction.CW, iterations=3),)


@pytest.fixture(autouse=True)
def _own_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("DEXSKILL_CACHE", str(tmp_path / "cache"))


def test_a_shipped_plan_file_without_a_closing_closes_towards_the_thumb() -> None:
    for name, path in shipped("plans", ".json").items():
        doc = json.loads(path.read_text(encoding="utf-8"))
        assert "closing" not in doc, name  # written before plans recorded it, and kept so
        plan = GraspPlan.from_json(doc)
        assert plan.setup is not None and plan.setup.closing is Closing.TOWARDS_THUMB


def test_a_plan_with_an_unknown_closing_is_refused_naming_it() -> None:
    path = shipped("plans", ".json")["bottle"]
    doc = json.loads(path.read_text(encoding="utf-8")) | {"closing": "sideways"}
    with pytest.raises(ConfigError, match="sideways"):
        GraspPlan.from_json(doc)


@pytest.fixture(scope="module")
def object_22() -> tuple[ObjectSpec, GraspPlan]:
    """Seed 0's random object 22 and its plan for the balanced closing (no turning test)."""
    spec = random_objects(23, 0)[22]
    return spec, plan_grasp(spec, closing=Closing.SENSED_NORMAL, use_cache=False)


def test_a_plan_made_for_the_balanced_closing_records_it_and_keeps_it_apart_in_the_cache(
    object_22: tuple[ObjectSpec, GraspPlan],
) -> None:
    spec, plan = object_22
    assert plan.setup is not None and plan.setup.closing is Closing.SENSED_NORMAL
    doc = json.loads(json.dumps(plan.to_json()))
    assert doc["closing"] == Closing.SENSED_NORMAL.value
    again = GraspPlan.from_json(doc)
    assert again.setup is not None and again.setup.closing is Closing.SENSED_NORMAL
    # Cached under a key of its own: a plan for the default closing is never read from it.
    key = plan_key(spec, 5.0, 0, closing=Closing.SENSED_NORMAL)
    assert key != plan_key(spec, 5.0, 0)
    cache_dir().mkdir(parents=True)
    (cache_dir() / f"{key}.json").write_text(json.dumps(doc), encoding="utf-8")
    cached = plan_grasp(spec, trials=0, closing=Closing.SENSED_NORMAL)
    assert cached.cached and cached.setup is not None and cached.setup.closing is Closing.SENSED_NORMAL
    with pytest.raises(ConfigError, match="closing must be one of"):
        plan_grasp(spec, trials=0, closing="sensed-normal")  # type: ignore[arg-type]


def test_the_trial_closes_as_the_setup_records_unless_told_otherwise() -> None:
    spec = load_object("flat-jar")
    plan = shipped_plan(spec)
    assert plan is not None and plan.setup is not None
    balanced = dataclasses.replace(plan.setup, closing=Closing.SENSED_NORMAL)
    by_setup = hold_trial(spec, balanced, hold_s=0.2)
    by_name = hold_trial(spec, plan.setup, hold_s=0.2, closing=Closing.SENSED_NORMAL)
    towards = hold_trial(spec, balanced, hold_s=0.2, closing=Closing.TOWARDS_THUMB)
    default = hold_trial(spec, plan.setup, hold_s=0.2)
    # The same closing by either path moves the object alike, to the bit; the other closing not.
    assert by_setup.slip_m == by_name.slip_m
    assert towards.slip_m == default.slip_m
    assert by_setup.slip_m != default.slip_m


def test_a_run_from_a_balanced_plan_closes_balanced() -> None:
    spec = load_object("flat-jar")
    plan = shipped_plan(spec)
    assert plan is not None and plan.setup is not None
    options = RotationOptions(protocol=SHORT, statics_floor=False)
    balanced = dataclasses.replace(plan.setup, closing=Closing.SENSED_NORMAL)
    from_setup = run_rotation(spec, options, setup=balanced)
    by_options = run_rotation(spec, options.with_closing(Closing.SENSED_NORMAL), setup=plan.setup)
    default = run_rotation(spec, options, setup=plan.setup)

    def forces(run: RotationRun) -> np.ndarray:
        return np.array([s.true_forces_n for s in run.samples])

    # The run closes, settles and turns as the options' balanced closing would: the same truth.
    np.testing.assert_array_equal(forces(from_setup), forces(by_options))
    assert forces(from_setup).shape != forces(default).shape or not np.array_equal(
        forces(from_setup), forces(default)
    )


def test_random_object_22_has_a_plan_the_balanced_closing_holds_and_the_default_slips_out_of(
    object_22: tuple[ObjectSpec, GraspPlan],
) -> None:
    # Seed 0's object 22 had no plan: each tripod tried slid until a pad's patch left its sensing
    # area once the weld let go (docs/planning.md, "Slip from the release").
    spec, plan = object_22
    assert plan.setup is not None, plan.reason
    held = hold_trial(spec, plan.setup, hold_s=3.0)
    assert held, held.reason
    assert held.hold_slip_m <= 1e-3
    towards = hold_trial(spec, plan.setup, hold_s=3.0, closing=Closing.TOWARDS_THUMB)
    assert not towards
    assert towards.reason == "the object slipped out while held"
