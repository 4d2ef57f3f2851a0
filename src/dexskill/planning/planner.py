"""The initial-grasp planner: a tripod for any object the hand can hold, from its description alone.

`plan_grasp` samples tripod placements (a scrambled Sobol sequence), refines the
best with Nelder–Mead on the cost of `dexskill.planning.mechanics`, and tries the
best few in the simulated world before it keeps one. Plans are cached by the
object's content (docs/planning.md).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize

from dexskill.control import FORCE_RANGE_N, Closing
from dexskill.core.config import as_float, as_int
from dexskill.core.errors import ConfigError, DexskillError
from dexskill.core.io import atomic_write_text
from dexskill.planning.mechanics import (
    FAR_FROM_ALLOWED,
    LINK_TOO_NEAR,
    MASS_SCALES,
    MAX_THUMB_FORCE_N,
    MIN_LINK_CLEARANCE_M,
    OFF_SENSING_AREA,
    WORST_FRICTION_SCALE,
    Assessment,
    TripodJudge,
)
from dexskill.planning.plan import Acceptance, GraspPlan, cache_dir, plan_key
from dexskill.planning.setup import GraspSetup
from dexskill.planning.trial import hold_trial
from dexskill.planning.tripod import THUMB_ROTATION_RAD, Tripod, TripodParams, design_tripod
from dexskill.sim.object_geometry import ObjectGeometry
from dexskill.sim.objects import ObjectSpec, Shape
from dexskill.sim.world_config import too_wide

MIN_WIDTH_M = 0.03
"""Narrowest object the tripod can hold across [m]: index, middle and thumb meet below it."""
MIN_LENGTH_M = 0.06
"""Shortest along its axis [m]: index's and middle's planes lie about 45 mm apart."""

SAMPLES = 128
"""Sobol samples of the placement before refining."""
STARTS = 3
"""How many of the best samples Nelder–Mead refines."""
REFINE_EVALUATIONS = 60
"""Cost evaluations per refinement."""
TRIALS = 12
"""How many distinct tripods are tried in the simulated world, at most. With the short hold a
tripod that drops the object costs little; of random objects 0–19 two boxes turned only with
the eleventh tried (docs/benchmarks.md)."""
ROUNDS = 3
"""Search rounds, each with fresh samples, while no tried tripod has passed (held, and the further test)."""
WIDE_ROUNDS = 3
"""Further rounds when none of the `ROUNDS` allowed a tripod, none of those tried held, or those
that held did not pass the further test (`TURN_TRIALS`): the object's axis tilted off the
turning axis and thumb joint 12 free (`_bounds`); when none was allowed, contacts also allowed
further across the pads (`TripodJudge.widen`)."""
TRIALS_PER_ROUND = 8
"""How many of a round's tripods are tried before the next round samples afresh: the best of one
round's samples often share one way of failing (random object 14, seed 0, dropped by all twelve
of its first round, held by the first of the second; object 1 turned with the eighth of its first)."""
HOLD_TRIAL_S = 3.0
"""How long a tried tripod must hold the object, once settled, with at most 1 mm of slip [s]."""
SHORT_HOLD_TRIAL_S = 1.0
"""The first part of that trial [s], run before the further test: a tripod that fails it would
fail the full trial, and only the tripod kept is held the full `HOLD_TRIAL_S`."""

_FIRST_LOW = [0.06, -0.015, 0.1, -0.3, np.radians(25.0), np.radians(-30.0), np.radians(-30.0), 0.0, 0.0]
_FIRST_HIGH = [0.115, 0.05, 0.6, 0.3, np.radians(100.0), np.radians(20.0), np.radians(30.0), 0.0, 0.0]
_LOW = np.array([*_FIRST_LOW, 0.0, 0.0, THUMB_ROTATION_RAD])  # the tilts and thumb joint 12 fixed
_HIGH = np.array([*_FIRST_HIGH, 0.0, 0.0, THUMB_ROTATION_RAD])
TILT_RAD = 0.5
"""How far a wide round (`WIDE_ROUNDS`) tilts the object's own axis off the turning axis, either
way about each of the two directions across it [rad]."""
WIDE_TRIALS = 8
"""Further world trials the wide rounds may make when every tripod of the first rounds was dropped."""
TURN_TRIALS = 8
"""Further world trials the wide rounds may make when tripods of the first rounds held but none
passed the further test: the first rounds of random object 8 (seed 0) allowed one tripod, which
held and did not turn, and was the plan; its fourth wide tripod turns, and object 27's fifth
(after eleven of the first rounds). The first held stays the plan when none of these passes
either (docs/planning.md, "Tripods that hold but do not turn")."""
THUMB_ROTATION_LOW_RAD = 1.0
"""The lowest thumb joint 12 such a round tries [rad] (its upper limit is the first round's)."""
DEFAULT_CLOSING = Closing.SENSED_NORMAL
"""The closing a new plan is judged by (its trial and the further test), and so the closing a
run from it uses (``GraspSetup.closing``). The balanced closing: planned with it, seed 0's random
objects 0–59 are held 57 times and turned 53 (53 and 52 with the towards-thumb closing), seed 1's
0–19 19 and 18 (18 and 17) (docs/planning.md, "Plans judged by the closing they run with")."""


def _bounds(
    spec: ObjectSpec, geometry: ObjectGeometry, *, wide: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """The variables' ranges; ``wide`` also frees the object's tilt and thumb joint 12.

    The `ROUNDS` keep the object's axis on the turning axis and the thumb's rotation at its
    limit; the `WIDE_ROUNDS`, run when those allowed no tripod (its contacts off the pads'
    sensing areas, most often: a slanted face across a pad, or a flat one at the thumb's tip),
    let the object tilt and the thumb's plane turn, so such faces can meet the pads centred.
    """
    low, high = _LOW.copy(), _HIGH.copy()
    if wide:
        low[9:11], high[9:11] = -TILT_RAD, TILT_RAD
        low[11] = THUMB_ROTATION_LOW_RAD
    length = _length(geometry)
    room = float(np.clip(0.5 * length - 0.03, 0.0, 0.015))
    low[7], high[7] = -room, room
    period = {Shape.PRISM: 2.0 * np.pi / (spec.sides or 1), Shape.BOX: np.pi, Shape.ELLIPSOID: np.pi}
    high[8] = period.get(spec.shape, 2.0 * np.pi if spec.shape is Shape.MESH else 0.0)
    return low, high


def _length(geometry: ObjectGeometry) -> float:
    return float(geometry.extents_m[2])


def _out_of_range(spec: ObjectSpec, geometry: ObjectGeometry, force_n: float) -> str | None:
    width = geometry.max_width_m
    wide = too_wide(width)  # the world's own limit and words
    if wide is not None:
        return wide
    if width < MIN_WIDTH_M:
        limit = f"the tripod holds from {MIN_WIDTH_M * 1000:.0f} mm"
        return f"too small: {width * 1000:.0f} mm across its axis; {limit}"
    length = _length(geometry)
    if length < MIN_LENGTH_M:
        limit = f"index and middle need {MIN_LENGTH_M * 1000:.0f} mm"
        return f"too short: {length * 1000:.0f} mm along its axis; {limit}"
    # Three contacts pressing at most 2 F_d plus the thumb's largest force carry at most
    # sqrt(1 + mu^2) times their sum, whatever their directions.
    carried = float(np.hypot(1.0, spec.friction)) * (2.0 * force_n + MAX_THUMB_FORCE_N)
    weight = spec.mass_kg * 9.81
    if weight > carried:
        return (
            f"too heavy: {weight:.1f} N of weight; at F_d {force_n:g} N and friction {spec.friction:g} "
            f"the tripod carries at most {carried:.1f} N"
        )
    return None


def _infeasible_reason(best: Assessment, spec: ObjectSpec, force_n: float) -> str:
    if best.violations.get("statics allows no balance near F_d", 0.0) > 0.0 and not np.isfinite(
        best.statics_floor_n
    ):
        weight = spec.mass_kg * 9.81 * max(MASS_SCALES)
        return (
            f"too heavy: at friction ×{WORST_FRICTION_SCALE:g} no tripod at F_d {force_n:g} N carries "
            f"{weight:.1f} N"
        )
    if best.violations.get("no force closure", 0.0) > 0.0:
        return "no force-closure tripod: the reachable contacts cannot resist every wrench"
    # Which pad or link, and how far: of the nearest tripod the search found, not a bound on all.
    found = []
    if best.violations.get(LINK_TOO_NEAR, 0.0) > 0.0:
        found.append(
            f"a link comes within {best.clearance_m * 1000:.1f} mm of the object, where "
            f"{MIN_LINK_CLEARANCE_M * 1000:.0f} mm is kept"
        )
    if best.violations.get(OFF_SENSING_AREA, 0.0) > 0.0 and best.off_area is not None:
        found.append(best.off_area)
    if best.reason in (LINK_TOO_NEAR, OFF_SENSING_AREA) and found:
        return (
            f"no tripod the hand can form holds it ({best.reason}: in the nearest found, {'; '.join(found)})"
        )
    return f"no tripod the hand can form holds it ({best.reason})"


@dataclass
class _Search:
    judge: TripodJudge
    low: np.ndarray
    high: np.ndarray
    seen: list[tuple[float, Tripod, Assessment]]

    def cost(self, x: np.ndarray) -> float:
        x = np.clip(x, self.low, self.high)
        # A placement far from allowed is scored by its placement alone: solving its room to close
        # and turn took most of the search's time and cannot bring it within the limits.
        tripod = design_tripod(self.judge.geometry, TripodParams.from_vector(x), keep_placement=self._near)
        assessment = self.judge.assess(tripod)
        if not isinstance(tripod, str):
            self.seen.append((assessment.cost, tripod, assessment))
        return assessment.cost

    def _near(self, tripod: Tripod) -> bool:
        return self.judge.placement_violation(tripod) <= FAR_FROM_ALLOWED


def _search(judge: TripodJudge, low: np.ndarray, high: np.ndarray, seed: int) -> _Search:
    from scipy.stats import qmc  # here: scipy.stats costs 0.5 s to import, and a cached plan never samples

    search = _Search(judge, low, high, [])
    free = high > low
    sobol = qmc.Sobol(int(free.sum()), scramble=True, seed=seed).random(SAMPLES)
    samples = np.tile(low, (SAMPLES, 1))
    samples[:, free] = qmc.scale(sobol, low[free], high[free])
    costs = np.array([search.cost(x) for x in samples])
    span = np.where(free, high - low, 0.0)
    for start in samples[np.argsort(costs)[:STARTS]]:
        simplex = [start] + [np.clip(start + 0.15 * span * e, low, high) for e in np.eye(len(low))[free]]
        reduced = np.array(simplex)[:, free]

        def on_free(y: np.ndarray, x0: np.ndarray = start) -> float:
            x = x0.copy()
            x[free] = y
            return search.cost(x)

        minimize(
            on_free,
            reduced[0],
            method="Nelder-Mead",
            options={"maxfev": REFINE_EVALUATIONS, "initial_simplex": reduced, "xatol": 1e-4, "fatol": 1e-3},
        )
    return search


def plan_grasp(
    spec: ObjectSpec,
    *,
    force_n: float = 5.0,
    seed: int = 0,
    use_cache: bool = True,
    trials: int = TRIALS,
    accept: Acceptance | None = None,
    progress: Callable[[str], None] | None = None,
    closing: Closing = DEFAULT_CLOSING,
) -> GraspPlan:
    """Plan the initial tripod for ``spec``: the object's pose in the palm and the open preshape.

    Args:
        spec: the object (its shape, size, mass and friction may be used: the user
            hands it over; the controller after it still sees only touch and joints).
        force_n: F_d of index and middle [N], within `FORCE_RANGE_N`.
        seed: the sampling's seed; the same seed gives the same plan.
        use_cache: read and write the plan cache (`cache_dir`).
        trials: how many of the best tripods to try in the simulated world (0: none;
            the best by mechanics alone is kept).
        accept: a further test a tripod that holds must pass (the rotation experiment
            passes one that turns the object both ways); its ``name`` enters the cache key.
            When no tried tripod passes it, the first that held is kept.
        progress: called with a line on each stage.
        closing: how the fingers close in each tripod's trial and in the further test (a
            run from the setup closes as ``accept`` ran it); the plan's setup records it, and
            it enters the cache key.

    Returns:
        The plan; ``feasible`` False with a ``reason`` when no tripod holds.

    Raises:
        ConfigError: ``force_n``, ``seed`` or ``trials`` out of range.
    """
    low_f, high_f = FORCE_RANGE_N
    force_n = as_float(force_n, "force_n", minimum=low_f, maximum=high_f, unit="N")
    seed = as_int(seed, "seed", minimum=0, maximum=2**32 - 1)
    trials = as_int(trials, "trials", minimum=0, maximum=20)
    started = time.perf_counter()
    if not isinstance(closing, Closing):
        names = ", ".join(c.value for c in Closing)
        raise ConfigError(f"closing must be one of {names}, got {closing!r}")
    key = plan_key(spec, force_n, seed, accept.name if accept is not None else "", closing)
    path = cache_dir() / f"{key}.json"
    if use_cache and path.is_file():
        try:
            plan = GraspPlan.from_json(json.loads(path.read_text(encoding="utf-8")))
            return replace(plan, object_name=spec.name, seconds=time.perf_counter() - started)
        except (ConfigError, OSError, ValueError):
            pass  # a damaged cache entry is planned again and overwritten
    plan = _plan(spec, force_n, seed, trials, accept, progress, closing)
    plan = replace(plan, seconds=time.perf_counter() - started)
    if use_cache:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(path, json.dumps(plan.to_json()), what="grasp-plan cache")
        except (ConfigError, OSError):
            pass  # a cache that cannot be written only costs time
    return plan


def _plan(
    spec: ObjectSpec,
    force_n: float,
    seed: int,
    trials: int,
    accept: Acceptance | None,
    progress: Callable[[str], None] | None,
    closing: Closing = DEFAULT_CLOSING,
) -> GraspPlan:
    say = progress or (lambda _line: None)
    geometry = ObjectGeometry.from_spec(spec)
    why = _out_of_range(spec, geometry, force_n)
    if why is not None:
        return GraspPlan(spec.name, False, why, None)
    judge = TripodJudge(spec, force_n, geometry)
    low, high = _bounds(spec, geometry, wide=True)
    span = np.maximum(high - low, 1e-9)
    any_allowed = False
    tried: list[tuple[float, Tripod, Assessment]] = []
    held: list[tuple[float, Tripod, Assessment]] = []
    best: Assessment | None = None
    chosen = None
    earlier: list[Tripod] = []  # the first rounds' designs, judged again if the limits widen
    # Tried only after every round: the wide rounds' tripods allowed but for a contact further along
    # its pad than the margin and still read (`Assessment.read_along`), and the first rounds' designs
    # that the widened limits allow. Every object planned before keeps its plan.
    later: list[tuple[float, Tripod, Assessment]] = []
    wide_budget = trials + WIDE_TRIALS
    round_ = 0
    while round_ < ROUNDS + WIDE_ROUNDS:
        wide = round_ >= ROUNDS
        if round_ == ROUNDS:
            if held:
                # Held, but none turned: the wider space's placements get a few trials of their
                # own before the first held one is the plan (the fallback below).
                wide_budget = len(tried) + TURN_TRIALS
                say(
                    "no held tripod passed the further test:"
                    " the next rounds also tilt the object and turn the thumb's plane"
                )
            elif any_allowed:
                # Every tripod the first rounds allowed was dropped: theirs is one way of failing,
                # and the wider space holds other placements (random objects 22, 23, 40, seed 0).
                say(
                    "no tried tripod held it: the next rounds also tilt the object and turn the thumb's plane"
                )
            else:
                say("no allowed tripod: the next rounds also tilt the object and turn the thumb's plane")
                judge.widen()
                best = None  # judged by the wider limits from here
                later.extend(_rejudge(judge, earlier))
        budget = wide_budget if wide else trials
        say(f"round {round_ + 1}: sampling {SAMPLES} placements and refining the best {STARTS}")
        # The wide rounds draw the seeds of the first rounds again, in their larger space.
        search = _search(judge, *_bounds(spec, geometry, wide=wide), seed + round_ % ROUNDS)
        if not wide:
            earlier.extend(item[1] for item in search.seen)
        ranked = sorted(search.seen, key=lambda item: item[0])
        later.extend(item for item in ranked if item[2].read_along)
        if ranked and (best is None or ranked[0][2].cost < best.cost):
            best = ranked[0][2]
        # A tripod whose finger would turn on two joint stops is tried after the others.
        allowed = sorted(
            (item for item in ranked if item[2].violation == 0.0), key=lambda item: item[2].pinned
        )
        any_allowed = any_allowed or bool(allowed)
        fresh = _distinct(allowed, span, tried)
        if trials == 0 and fresh:
            chosen = fresh[0]
            break
        for item in fresh[: max(min(budget - len(tried), TRIALS_PER_ROUND), 0)]:
            say(f"trying tripod {len(tried) + 1} in the simulated world")
            tried.append(item)
            setup = _setup(item[1], closing)
            if accept is None:
                if _holds(spec, setup, force_n):
                    chosen = item
                    break
                continue
            # The short hold is the full trial's first part: a tripod that fails it would fail the
            # full one. The full hold is run only for a tripod that passes the further test.
            if not _holds(spec, setup, force_n, SHORT_HOLD_TRIAL_S):
                continue
            if not _accepted(accept, setup, say):
                say(f"tripod {len(tried)} holds but does not pass the further test")
                held.append(item)
            elif _holds(spec, setup, force_n):
                chosen = item
                break
        if chosen is not None or (len(tried) >= budget and (wide or trials == 0)):
            break
        # The first rounds' trials spent and none passed: on to the wide rounds.
        round_ = ROUNDS if not wide and len(tried) >= budget else round_ + 1
    if chosen is None and trials > 0:
        for item in _distinct(sorted(later, key=lambda item: item[0]), span, tried)[:WIDE_TRIALS]:
            say(f"trying tripod {len(tried) + 1} (one the rounds' limits passed over) in the world")
            tried.append(item)
            setup = _setup(item[1], closing)
            if not _holds(spec, setup, force_n, SHORT_HOLD_TRIAL_S if accept is not None else HOLD_TRIAL_S):
                continue
            if accept is None:
                chosen = item
                break
            if not _accepted(accept, setup, say):
                held.append(item)  # after those held before: the first of them stays the plan
            elif _holds(spec, setup, force_n):
                chosen = item
                break
    if chosen is None:  # none passed the further test: the first tried that holds the full trial
        chosen = next((item for item in held if _holds(spec, _setup(item[1], closing), force_n)), None)
    if chosen is None:
        if tried:
            return GraspPlan(spec.name, False, "no planned tripod held it in the simulated world", None)
        if best is None:
            return GraspPlan(spec.name, False, "no tripod the hand can form reaches it", None)
        return GraspPlan(spec.name, False, _infeasible_reason(best, spec, force_n), None)
    _cost, tripod, assessment = chosen
    return GraspPlan(
        object_name=spec.name,
        feasible=True,
        reason=None,
        setup=_setup(tripod, closing),
        contacts=tripod.contacts,
        epsilon=assessment.epsilon,
        statics_floor_n=assessment.statics_floor_n,
        thumb_force_n=assessment.thumb_force_n,
    )


def _rejudge(judge: TripodJudge, tripods: list[Tripod]) -> list[tuple[float, Tripod, Assessment]]:
    """Those of ``tripods`` that ``judge``'s limits allow now (or allow but for a contact along its
    pad that it still reads: `Assessment.read_along`), each with its cost. A design whose room to
    close and turn was never solved (its placement was far from allowed) is left out.

    The wide rounds' limits allow what the first rounds' did and more, so a design those rounds
    made may be allowed now.
    """
    out = []
    for tripod in tripods:
        if tripod.q_reach.shape[0] > 1:
            assessment = judge.assess(tripod)
            if assessment.violation == 0.0 or assessment.read_along:
                out.append((assessment.cost, tripod, assessment))
    return out


def _setup(tripod: Tripod, closing: Closing = DEFAULT_CLOSING) -> GraspSetup:
    return GraspSetup(tripod.q, tripod.object_pos, tripod.object_quat, thumb_along_pad=True, closing=closing)


def _accepted(accept: Acceptance, setup: GraspSetup, say: Callable[[str], None]) -> bool:
    """``accept(setup)``; a project error inside it (the run it makes failed) counts as not passed."""
    try:
        return accept(setup)
    except DexskillError as exc:
        say(f"the further test failed on this tripod: {exc}")
        return False


def _holds(spec: ObjectSpec, setup: GraspSetup, force_n: float, hold_s: float = HOLD_TRIAL_S) -> bool:
    """Held ``hold_s`` in the simulated world as described; the statics already allowed for less friction."""
    return bool(hold_trial(spec, setup, force_n=force_n, hold_s=hold_s))


def _distinct(
    ranked: list[tuple[float, Tripod, Assessment]],
    span: np.ndarray,
    tried: list[tuple[float, Tripod, Assessment]],
    min_distance: float = 0.15,
) -> list[tuple[float, Tripod, Assessment]]:
    """The ranked tripods without near-duplicates of a better one or of one already tried.

    Two tripods are near-duplicates when their variables, each scaled by its range
    ``span``, lie within ``min_distance`` of each other: the world's trials then
    try placements that differ, not the same one refined.
    """
    kept: list[tuple[float, Tripod, Assessment]] = []
    for item in ranked:
        x = item[1].params.vector() / span
        if all(np.linalg.norm(x - other[1].params.vector() / span) > min_distance for other in kept + tried):
            kept.append(item)
    return kept
