"""Tripods that hold but do not turn: the wide rounds' own trials before the first held one is the plan."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from dexskill.control import Closing
from dexskill.experiments.grasp_setups import TurnsBothWays
from dexskill.planning import GraspSetup, TripodParams, plan_grasp
from dexskill.planning.mechanics import Assessment
from dexskill.sim import load_object
from dexskill.sim.random_objects import random_objects


class _TiltedOnly:
    """A stand-in turning test that passes only a tripod whose object is tilted (a wide round's)."""

    name = "tilted-only"

    def __init__(self, passes: bool) -> None:
        self.passes = passes
        self.judged: list[SimpleNamespace] = []

    def __call__(self, setup: SimpleNamespace) -> bool:
        self.judged.append(setup)
        params = setup.params
        return self.passes and (params.tilt_across_rad != 0.0 or params.tilt_out_rad != 0.0)


@pytest.fixture
def every_tripod_holds(monkeypatch: pytest.MonkeyPatch) -> None:
    from dexskill.planning import planner

    def search(judge: object, low: np.ndarray, high: np.ndarray, seed: int) -> SimpleNamespace:
        # Twenty allowed tripods far apart, different in every round; tilted only in the wide rounds,
        # whose bounds free the tilts.
        rng = np.random.default_rng(seed + int(1000 * high[9]))
        seen = [
            (
                float(k),
                SimpleNamespace(params=TripodParams.from_vector(rng.uniform(low, high)), contacts=()),
                Assessment(k, 0.0, None),
            )
            for k in range(20)
        ]
        return SimpleNamespace(seen=seen)

    monkeypatch.setattr(planner, "_search", search)
    monkeypatch.setattr(planner, "_setup", lambda tripod, *_closing: tripod)
    monkeypatch.setattr(planner, "_holds", lambda *args, **kwargs: True)


@pytest.mark.usefixtures("every_tripod_holds")
def test_when_no_held_tripod_turns_the_wide_rounds_try_more_and_the_first_held_is_the_plan() -> None:
    from dexskill.planning import planner

    accept = _TiltedOnly(passes=False)
    lines: list[str] = []
    plan = plan_grasp(load_object("bottle"), accept=accept, use_cache=False, progress=lines.append)
    assert len(accept.judged) == planner.TRIALS + planner.TURN_TRIALS
    tilted = [s for s in accept.judged if s.params.tilt_across_rad != 0.0 or s.params.tilt_out_rad != 0.0]
    assert len(tilted) == planner.TURN_TRIALS  # the extra trials are the wide rounds' tripods
    assert any(line.startswith("no held tripod passed the further test") for line in lines)
    assert plan.feasible and plan.setup is accept.judged[0]  # none passed: the first held, as before


@pytest.mark.usefixtures("every_tripod_holds")
def test_a_wide_rounds_tripod_that_turns_is_the_plan() -> None:
    from dexskill.planning import planner

    accept = _TiltedOnly(passes=True)
    plan = plan_grasp(load_object("bottle"), accept=accept, use_cache=False)
    assert len(accept.judged) == planner.TRIALS + 1
    assert plan.feasible and plan.setup is accept.judged[-1]
    assert plan.setup.params.tilt_across_rad != 0.0


# The plan of random object 8 (seed 0, a prism) from its wide rounds (PLANNER_VERSION 11): its first
# rounds allowed one tripod, which held but stopped clockwise at -6.9° on the leading pads' edges.
PRISM_8_SETUP = dict(
    q_preshape=np.array(
        [
            *(-0.2332336855937875, 0.047688720545167484, 1.709, 0.15050969892687327),
            *(-0.3332336855937875, 0.17868718304668318, 1.709, 0.23536472423934462),
            *(0.0, -0.19, -0.17, -0.22),
            *(1.1655410500760537, 0.5993046995079593, 0.23334607473953684, 1.1594852887635074),
        ]
    ),
    object_pos=np.array([0.07685390724142643, 0.006963974860561401, 0.0015784415104032022]),
    object_quat=np.array([0.6894807903463045, -0.6691371271070736, 0.03194065601938566, 0.2754115817524357]),
)

# Random object 27 (seed 0, a box), its fifth wide-round tripod after eleven of the first rounds held
# and none turned (each lost middle's touch clockwise).
BOX_27_SETUP = dict(
    q_preshape=np.array(
        [
            *(0.27275758689356144, -0.15107776834846876, 1.637894725985726, -0.227),
            *(0.17275758689356144, 0.13117612749900198, 1.6787917029991855, -0.227),
            *(0.0, -0.19, -0.17, -0.22),
            *(1.2398594757208996, 0.407215856968386, 0.1137660644592513, 1.3810780780335374),
        ]
    ),
    object_pos=np.array([0.07598214064875904, 0.04628971643995046, 0.023039678412856715]),
    object_quat=np.array([0.08756068061054138, -0.3452738179110347, 0.541457326297184, 0.7615399409586218]),
)


@pytest.mark.parametrize(
    ("index", "setup"), [(8, PRISM_8_SETUP), (27, BOX_27_SETUP)], ids=["prism-8", "box-27"]
)
def test_a_random_object_turns_both_ways_from_its_wide_rounds_tripod(index: int, setup: dict) -> None:
    spec = random_objects(index + 1, seed=0)[index]
    planned = GraspSetup(**setup, thumb_along_pad=True, closing=Closing.SENSED_NORMAL)
    assert TurnsBothWays(spec)(planned)
