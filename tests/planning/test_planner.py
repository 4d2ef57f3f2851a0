"""The initial-grasp planner: contacts on the real surface, a statics that balances, plans that hold."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from dexskill.core.errors import ConfigError
from dexskill.grasp import column_slices, nearest_to_targets, wrench_matrix
from dexskill.planning import GraspPlan, TripodParams, design_tripod, hold_trial, plan_grasp, plan_key
from dexskill.planning.mechanics import WORST_FRICTION_SCALE, TripodJudge
from dexskill.planning.tripod import GAP_M, PADS
from dexskill.sim import World, load_object
from dexskill.sim.objects import ObjectSpec, Shape
from dexskill.sim.world_config import MAX_OBJECT_WIDTH_M
from tests.cli.runner import run

# A placement of the bottle the planner's samples reach (within its bounds).
BOTTLE_PARAMS = TripodParams(0.1, 0.0, 0.2, 0.15, 1.15, 0.23, 0.14, -0.008, 0.0)


@pytest.fixture(autouse=True)
def _own_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("DEXSKILL_CACHE", str(tmp_path / "cache"))


@pytest.fixture(scope="module")
def bottle_judge() -> TripodJudge:
    return TripodJudge(load_object("bottle"))


def test_each_pad_starts_its_gap_off_the_surface_as_mujoco_measures_it(bottle_judge: TripodJudge) -> None:
    tripod = design_tripod(bottle_judge.geometry, BOTTLE_PARAMS)
    assert not isinstance(tripod, str), tripod
    for contact in tripod.contacts:  # the ray casts' own figure
        assert contact.gap_m == pytest.approx(GAP_M, abs=2e-4)
    # MuJoCo's collision distance, on the world's own geoms, is the independent path.
    _links, pads = bottle_judge.clearances(tripod)
    assert pads == pytest.approx(GAP_M, abs=3e-4)


def test_contacts_lie_on_the_object_and_face_out_of_it(bottle_judge: TripodJudge) -> None:
    tripod = design_tripod(bottle_judge.geometry, BOTTLE_PARAMS)
    assert not isinstance(tripod, str)
    R = tripod.R_palm_object
    for contact in tripod.contacts:
        local = R.T @ (contact.point_palm - tripod.object_pos)
        normal = R.T @ contact.normal_palm
        inside = bottle_judge.geometry.ray_distance(local[None] + 1e-3 * normal, -normal[None])
        assert inside[0] == pytest.approx(1e-3, abs=1e-5)  # the surface lies 1 mm back along the normal
        radial = np.array([local[0], local[1], 0.0])
        assert normal @ radial / np.linalg.norm(radial) > 0.99  # a body of revolution: normals radial


def test_the_statics_floor_is_a_balance_of_the_load_within_friction(bottle_judge: TripodJudge) -> None:
    tripod = design_tripod(bottle_judge.geometry, BOTTLE_PARAMS)
    assert not isinstance(tripod, str)
    contacts = bottle_judge.contacts(tripod, WORST_FRICTION_SCALE)
    spec = bottle_judge.spec
    load = np.concatenate([np.array([-9.81, 0.0, 0.0]) * spec.mass_kg * 2.0, np.zeros(3)])
    result = nearest_to_targets(contacts, load, 5.0, groups=[[0], [1]])
    assert result.c is not None
    np.testing.assert_allclose(wrench_matrix(contacts) @ result.c, -load, atol=1e-8)
    floor, thumb = bottle_judge.statics(tripod)
    assert floor >= result.spread_n - 1e-9  # the judge keeps the worst of the mass range
    normals = [result.c[s.start] for s in column_slices([c.model for c in contacts])]
    assert max(abs(normals[0] - 5.0), abs(normals[1] - 5.0)) <= result.spread_n + 1e-7
    assert thumb >= normals[2] - 1e-9


def test_the_bottle_plan_holds_and_is_served_from_the_cache() -> None:
    spec = load_object("bottle")
    plan = plan_grasp(spec)
    assert plan.feasible and plan.setup is not None, plan.reason
    assert plan.epsilon > 0.0 and plan.statics_floor_n <= 1.0
    assert [c.finger for c in plan.contacts] == list(PADS)
    # Judged again by the simulated world, longer than the planner's own trial.
    assert hold_trial(spec, plan.setup, hold_s=3.0)
    again = plan_grasp(spec)
    assert again.cached and not plan.cached
    np.testing.assert_array_equal(again.setup.q_preshape, plan.setup.q_preshape)  # type: ignore[union-attr]
    assert GraspPlan.from_json(json.loads(json.dumps(plan.to_json()))).to_json() | {"cached": False} == (
        plan.to_json()
    )


@pytest.mark.parametrize(
    ("change", "reason"),
    [
        ({"radius": 0.046}, "too large"),
        ({"radius": 0.012}, "too small"),
        ({"height": 0.05}, "too short"),
    ],
)
def test_objects_out_of_the_tripods_range_are_refused_by_name(change: dict[str, float], reason: str) -> None:
    spec = ObjectSpec(name="can", shape=Shape.CYLINDER, mass_kg=0.1, radius=0.03, height=0.12)
    plan = plan_grasp(dataclasses.replace(spec, **change), use_cache=False)
    assert not plan.feasible and plan.setup is None
    assert plan.reason is not None and plan.reason.startswith(reason)


@pytest.mark.parametrize("radius_m", [0.0426, 0.046])
def test_a_too_wide_object_gets_the_same_refusal_from_the_world_and_the_planner(radius_m: float) -> None:
    spec = ObjectSpec(name="drum", shape=Shape.CYLINDER, mass_kg=0.1, radius=radius_m, height=0.12)
    with pytest.raises(ConfigError) as refused:
        World(spec)
    plan = plan_grasp(spec, use_cache=False)
    assert plan.reason is not None and plan.reason.startswith("too large")
    # One limit, one sentence: the world's message is the planner's reason after the field it names.
    assert str(refused.value) == f"{spec.where}: radius: {plan.reason}"
    assert f"{MAX_OBJECT_WIDTH_M * 1000:.0f} mm" in plan.reason


def test_an_object_just_inside_the_width_limit_is_built_by_the_world() -> None:
    spec = ObjectSpec(name="drum", shape=Shape.CYLINDER, mass_kg=0.1, radius=0.0424, height=0.12)
    assert World(spec).geometry.max_width_m == pytest.approx(0.0848)  # type: ignore[union-attr]


def test_plan_grasp_cli_exits_2_in_one_line_for_an_object_it_cannot_hold(tmp_path: Path) -> None:
    path = tmp_path / "drum.toml"
    path.write_text('name = "drum"\nshape = "cylinder"\nradius = 0.044\nheight = 0.1\nmass = 0.2\n')
    proc = run("plan-grasp", "--object", str(path))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "too large" in lines[0] and "drum.toml" in lines[0]


def test_a_further_test_picks_among_the_tripods_that_hold() -> None:
    from dexskill.experiments.grasp_setups import TurnsBothWays

    spec = load_object("bottle")
    accept = TurnsBothWays(spec)
    plan = plan_grasp(spec, accept=accept)
    assert plan.feasible and plan.setup is not None, plan.reason
    assert accept(plan.setup)  # the rotation experiment turns it ≥ 10° each way from the plan
    # The test's name enters the cache key: a plan without it is a different entry.
    assert plan_key(spec, 5.0, 0, accept.name) != plan_key(spec, 5.0, 0)


def test_a_tripod_is_built_only_where_the_hand_can_close_and_turn(bottle_judge: TripodJudge) -> None:
    tripod = design_tripod(bottle_judge.geometry, BOTTLE_PARAMS)
    assert not isinstance(tripod, str)
    assert tripod.turn_room_rad.min() >= np.radians(15.0) - 1e-9
    from dexskill.hands import forward_kinematics
    from dexskill.hands.allegro import LOWER_LIMITS, UPPER_LIMITS

    for q in tripod.q_reach:  # closed, and turned either way: within the limits, fingertips moved in
        assert np.all(q >= LOWER_LIMITS - 1e-9) and np.all(q <= UPPER_LIMITS + 1e-9)
    closed = forward_kinematics(tripod.q_reach[0])
    for contact in tripod.contacts:
        inwards = closed.tip_centre(contact.finger) - forward_kinematics(tripod.q).tip_centre(contact.finger)
        assert inwards @ -contact.normal_palm == pytest.approx(0.006, abs=1e-4)


def test_a_users_own_object_is_rotated_from_its_plan_and_the_json_says_so() -> None:
    from dexskill.control import Direction
    from dexskill.experiments.inhand_rotation import run_rotation

    own = dataclasses.replace(load_object("bottle"), name="my-bottle")  # not the shipped file's name
    run = run_rotation(own)
    doc = run.to_json()
    assert set(doc["plan"]) == {"epsilon", "statics_floor_n", "cached"}
    assert doc["plan"]["epsilon"] > 0.0 and doc["plan"]["statics_floor_n"] <= 1.0
    turns = {p.direction: p.rotation_deg for p in run.phases}
    assert not run.dropped and turns[Direction.CW] <= -10.0 and turns[Direction.CCW] >= 10.0, turns
    from dexskill.experiments.grasp_setups import shipped_plan

    shipped = run_rotation(load_object("bottle")).to_json()["plan"]  # the shipped file's plan
    ships = shipped_plan(load_object("bottle"))
    assert ships is not None and shipped["cached"] and shipped["epsilon"] == ships.epsilon


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["plan-grasp", "--object", "bottle", "--force", "50"], "--force: must be <= 10 N"),
        (["plan-grasp", "--object", "bottle", "--force", "nan"], "--force: expected a finite number"),
        (["plan-grasp", "--object", "bottle", "--seed", "-1"], "--seed: must be >= 0"),
        (["sim", "random-objects", "--n", "0", "--out", "unused"], "--n: must be >= 1"),
        (["sim", "random-objects", "--n", "2", "--seed", "-5", "--out", "unused"], "--seed: must be >= 0"),
    ],
)
def test_bad_options_exit_2_in_one_line_naming_the_option(args: list[str], message: str) -> None:
    proc = run(*args)  # in this process: the entry point, its exit status and both streams
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], proc.stderr


def test_a_damaged_cache_entry_is_planned_again_and_overwritten(tmp_path: Path) -> None:
    from dexskill.planning import cache_dir

    spec = load_object("bottle")
    first = plan_grasp(spec, trials=0)  # the mechanics' best, no world trial: quick
    assert first.feasible and not first.cached
    (entry,) = cache_dir().glob("*.json")
    entry.write_bytes(b"\x00{not json")
    again = plan_grasp(spec, trials=0)
    assert again.feasible and not again.cached  # planned anew, not served the garbage
    np.testing.assert_allclose(again.setup.q_preshape, first.setup.q_preshape)  # type: ignore[union-attr]
    assert GraspPlan.from_json(json.loads(entry.read_text())).feasible  # rewritten whole


def test_a_placement_stopped_before_its_reach_is_the_finished_tripods_and_judged_the_same(
    bottle_judge: TripodJudge,
) -> None:
    # The search scores a placement far from allowed without solving its room to close and turn.
    finished = design_tripod(bottle_judge.geometry, BOTTLE_PARAMS)
    placed = design_tripod(bottle_judge.geometry, BOTTLE_PARAMS, keep_placement=lambda _t: False)
    assert not isinstance(finished, str) and not isinstance(placed, str)
    assert placed.q_reach.shape == (1, 16) and not placed.turn_room_rad.any()
    np.testing.assert_array_equal(placed.q, finished.q)
    np.testing.assert_array_equal(placed.object_pos, finished.object_pos)
    for a, b in zip(placed.contacts, finished.contacts, strict=True):
        np.testing.assert_array_equal(a.pad_offset_m, b.pad_offset_m)
    # The placement's violations are the assessment's, recomputed by a fresh judge.
    fresh = TripodJudge(bottle_judge.spec)
    placement_names = (
        "a contact lies off its pad's sensing area",
        "the surface curves away under a pad",
        "a link would touch the object",
        "a pad would touch the object before closing",
    )
    assessed = fresh.assess(finished).violations
    expected = sum(assessed[k] for k in placement_names)
    assert bottle_judge.placement_violation(placed) == pytest.approx(expected)


def test_the_short_hold_is_the_first_part_of_the_full_one() -> None:
    # The planner rejects on the short hold before its further test: it must never keep a tripod
    # the full hold would reject, nor reject one the full hold keeps.
    from dexskill.experiments.grasp_setups import SHIPPED_SETUPS
    from dexskill.planning.planner import HOLD_TRIAL_S, SHORT_HOLD_TRIAL_S

    spec = load_object("flat-jar")
    short = hold_trial(spec, SHIPPED_SETUPS["flat-jar"], hold_s=SHORT_HOLD_TRIAL_S)
    full = hold_trial(spec, SHIPPED_SETUPS["flat-jar"], hold_s=HOLD_TRIAL_S)
    assert full.held and short.held
    assert 0.0 < short.hold_slip_m <= full.hold_slip_m <= 1e-3
    assert short.slip_m <= full.slip_m


def test_no_round_takes_every_trial_when_its_tripods_fail(monkeypatch: pytest.MonkeyPatch) -> None:
    from types import SimpleNamespace

    from dexskill.planning import planner
    from dexskill.planning.mechanics import Assessment

    def search(judge: object, low: np.ndarray, high: np.ndarray, seed: int) -> SimpleNamespace:
        # Twenty allowed tripods far apart (no near-duplicates), different in every round.
        rng = np.random.default_rng(seed)
        seen = [
            (
                float(k),
                SimpleNamespace(params=TripodParams.from_vector(rng.uniform(low, high))),
                Assessment(k, 0.0, None),
            )
            for k in range(20)
        ]
        return SimpleNamespace(seen=seen)

    monkeypatch.setattr(planner, "_search", search)
    monkeypatch.setattr(planner, "_setup", lambda tripod, *_closing: tripod)
    monkeypatch.setattr(planner, "_holds", lambda *args, **kwargs: False)  # every tripod drops it
    lines: list[str] = []
    plan = plan_grasp(load_object("bottle"), use_cache=False, progress=lines.append)
    assert not plan.feasible and plan.reason == "no planned tripod held it in the simulated world"
    per_round: list[int] = []
    for line in lines:
        if line.startswith("round"):
            per_round.append(0)
        elif line.startswith("trying tripod"):
            per_round[-1] += 1
    # The first round's best fill only their share; a fresh round's samples get the rest. With
    # every one dropped the wide rounds follow, with trials of their own.
    first = [planner.TRIALS_PER_ROUND, planner.TRIALS - planner.TRIALS_PER_ROUND]
    assert per_round[:2] == first
    assert sum(per_round[2:]) == planner.WIDE_TRIALS and max(per_round) <= planner.TRIALS_PER_ROUND
    assert any(line.startswith("no tried tripod held it") for line in lines)


# The first allowed tripod of random object 16 (seed 0, a 7-sided prism at friction 0.63) in the
# planner's second round (PLANNER_VERSION 7): statics allows it (floor 0 N), the world dropped it.
PRISM_16_SETUP = dict(
    q_preshape=np.array(
        [
            *(-0.17585521263087722, 0.08580737615305134, 1.709, 0.15888199579574858),
            *(-0.2758552126308772, 0.16317010981060331, 1.709, 0.11925851781517682),
            *(0.0, -0.19, -0.17, -0.22),
            *(1.396, 0.41219078562744804, 0.14248144173614152, 1.1367147682764962),
        ]
    ),
    object_pos=np.array([0.07899911530083127, 0.014932825912976799, 0.00580724851773873]),
    object_quat=np.array([0.7239035969712581, -0.6524475856652653, 0.18402764165406096, 0.1280997945310026]),
)


def test_a_thumb_closing_along_its_pad_holds_what_closing_towards_the_fingers_lets_slide() -> None:
    from dexskill.control import ForceGrasp, GraspConfig, GraspStatus
    from dexskill.planning import GraspSetup
    from dexskill.sim.random_objects import random_objects

    spec = random_objects(17, 0)[16]
    towards = GraspSetup(**PRISM_16_SETUP)
    along = GraspSetup(**PRISM_16_SETUP, thumb_along_pad=True)
    # Closing towards index and middle, the thumb ends at the edge of its friction cone while the
    # weld still holds: the load the weld carries goes to a contact that cannot take more.
    world = towards.world(spec)
    assert ForceGrasp(world, towards.grasp_config(GraspConfig())).close().status is GraspStatus.GRASPED
    thumb = [c for c in world.object_contacts() if c.pad == 3]
    force = np.sum([c.force for c in thumb], axis=0)
    normal_n = float(force @ thumb[0].normal)
    tangential_n = float(np.linalg.norm(force - normal_n * thumb[0].normal))
    assert tangential_n >= 0.95 * thumb[0].mu * normal_n
    slid = hold_trial(spec, towards, hold_s=3.0)
    held = hold_trial(spec, along, hold_s=3.0)
    assert not slid and slid.hold_slip_m > 1e-3
    assert held and held.hold_slip_m <= 1e-3


def test_the_trials_slip_counts_from_the_weld_letting_go() -> None:
    from dexskill.control import ForceGrasp, ForceRegulation, GraspConfig, GraspStatus
    from dexskill.planning import GraspSetup
    from dexskill.planning.trial import SETTLE_S
    from dexskill.sim.random_objects import random_objects
    from dexskill.sim.world import RELEASE_RAMP_S

    spec = random_objects(17, 0)[16]
    setup = GraspSetup(**PRISM_16_SETUP, thumb_along_pad=True)
    trial = hold_trial(spec, setup, hold_s=1.0)
    # The same close, release and hold followed on its own: the object's farthest point from
    # where it was when the weld began to let go.
    world = setup.world(spec, seed=0)
    config = GraspConfig(regulation=ForceRegulation(target_n=5.0), share_load=True)
    routine = ForceGrasp(world, setup.grasp_config(config))
    assert routine.close().status is GraspStatus.GRASPED
    released_at = world.object_pose()[0]
    travel: list[float] = []
    world.release_object()
    routine.hold(
        RELEASE_RAMP_S + SETTLE_S + 1.0,
        on_iteration=lambda _f: travel.append(float(np.linalg.norm(world.object_pose()[0] - released_at))),
    )
    assert trial.slip_m == pytest.approx(max(travel), abs=2e-5)  # its hold runs in two parts
    # Most of it happens while the weld lets go and the grip settles, which the hold alone misses.
    assert trial.slip_m > trial.hold_slip_m + 2e-3
    assert max(travel[: len(travel) // 4]) > 2e-3
    bounded = hold_trial(spec, setup, hold_s=1.0, max_slide_m=2e-3)
    assert not bounded and "from where it was let go" in str(bounded.reason)


# The tripod that random object 21 (seed 0, a body of revolution) was held by and turned only 5.8°
# (PLANNER_VERSION 8): the middle turned with its joints 6 and 7 on their stops.
REVOLUTION_21_PARAMS = TripodParams(
    0.09632174206219024,
    0.008112280031699554,
    0.31567077392701515,
    -0.15471242645562383,
    1.3509662922359023,
    -0.17132959169113376,
    -0.07327016566830542,
    0.006842791724377201,
    0.0,
)


def test_a_tripod_whose_finger_would_turn_on_two_joint_stops_is_marked_pinned() -> None:
    from dexskill.hands.allegro import LOWER_LIMITS, UPPER_LIMITS
    from dexskill.planning.mechanics import MIN_JOINT_MARGIN_RAD
    from dexskill.sim.random_objects import random_objects

    spec = random_objects(22, 0)[21]
    judge = TripodJudge(spec)
    tripod = design_tripod(judge.geometry, REVOLUTION_21_PARAMS)
    assert not isinstance(tripod, str)
    # As the rotation run found: the closed middle already rests on two stops, joint 6 at its
    # upper limit and joint 7 at its lower (the planned preshape's nearest-to-square-on pitch),
    # and the turned and pressed poses keep two of its joints there.
    closed = tripod.q_reach[0]
    assert UPPER_LIMITS[6] - closed[6] < MIN_JOINT_MARGIN_RAD and closed[7] - LOWER_LIMITS[7] < 1e-9
    assert 0.0 <= tripod.held_pitch_margin_rad < MIN_JOINT_MARGIN_RAD
    # Every limit holds (planner version 8 kept it; the world held it 3 s): it is tried last.
    assessment = judge.assess(tripod)
    assert assessment.violation == 0.0 and assessment.pinned
    bottle = design_tripod(TripodJudge(load_object("bottle")).geometry, BOTTLE_PARAMS)
    assert not isinstance(bottle, str) and bottle.held_pitch_margin_rad >= MIN_JOINT_MARGIN_RAD


# A tripod of random object 32 (seed 0, a 73.5-mm box at friction 0.5) from the planner's wider
# round: its axis tilted off the turning axis and the thumb's joint 12 below its limit.
BOX_32_PARAMS = (
    *(0.09196243649456247, -0.0014870267714928288, 0.19518596021480825, 0.023135648987351164),
    *(1.1500264788495305, 0.34696397261139483, -0.15390155832765604, -0.0007734729970085147),
    *(2.9082672804985554, -0.26620171209315724, 0.10099481869850199, 1.1471632376415002),
)


def test_the_wider_round_tilts_the_object_so_the_thumb_meets_a_box_face_on_its_pad() -> None:
    from dexskill.planning.planner import _bounds
    from dexskill.planning.tripod import THUMB_ROTATION_RAD
    from dexskill.sim.random_objects import random_objects

    spec = random_objects(33, 0)[32]
    judge = TripodJudge(spec)
    tilted = TripodParams.from_vector(np.array(BOX_32_PARAMS))
    low, high = _bounds(spec, judge.geometry, wide=True)
    assert np.all(tilted.vector() >= low) and np.all(tilted.vector() <= high)
    first_low, first_high = _bounds(spec, judge.geometry)
    assert np.all(first_low[9:] == first_high[9:])  # the first round keeps the axis and the thumb
    tripod = design_tripod(judge.geometry, tilted)
    assert not isinstance(tripod, str)
    assessment = judge.assess(tripod)
    assert assessment.violation == 0.0 and assessment.epsilon > 0.0
    half = np.array([7.6e-3, 15.2e-3]) - np.array([2.5e-3, 5e-3])  # the strict margins hold
    assert all(np.all(np.abs(c.pad_offset_m) <= half) for c in tripod.contacts)
    flat = dataclasses.replace(
        tilted, tilt_across_rad=0.0, tilt_out_rad=0.0, thumb_rotation_rad=THUMB_ROTATION_RAD
    )
    assert judge.assess(design_tripod(judge.geometry, flat)).violation > 0.0


# The tripod random object 36 (seed 0, an ellipsoid at friction 1.02) is planned with at
# PLANNER_VERSION 10: the thirteenth tried, from its third wide round. Its first rounds allowed no
# tripod; version 9 stopped after the first wide round that allowed one, whose four tried were all
# dropped, and it had no plan.
ELLIPSOID_36_PARAMS = [
    *(0.09517209774290455, 0.0025366747228883126, 0.27940266893092425, 0.22345663372175853),
    *(1.172831477780556, 0.3443210997214758, -0.08262493492693497, 0.00039340875298336233),
    *(1.112278092353142, 0.16728247178864228, 0.05424606844961932, 1.202702778530862),
]


def test_an_object_without_a_plan_before_is_held_by_a_tripod_of_its_last_wide_round() -> None:
    from dexskill.planning.planner import _bounds
    from dexskill.planning.setup import GraspSetup
    from dexskill.sim.random_objects import random_objects

    spec = random_objects(37, 0)[36]
    judge = TripodJudge(spec)
    judge.widen()  # as its wide rounds: its first rounds allowed none
    params = TripodParams.from_vector(np.array(ELLIPSOID_36_PARAMS))
    first_low, first_high = _bounds(spec, judge.geometry)
    outside_first = (params.vector() < first_low - 1e-12) | (params.vector() > first_high + 1e-12)
    assert outside_first[9:].any()  # tilted and its thumb turned: beyond the first rounds' space
    tripod = design_tripod(judge.geometry, params)
    assert not isinstance(tripod, str)
    assert judge.assess(tripod).violation == 0.0
    setup = GraspSetup(tripod.q, tripod.object_pos, tripod.object_quat, thumb_along_pad=True)
    held = hold_trial(spec, setup, hold_s=3.0)
    assert held and held.hold_slip_m <= 1e-3
