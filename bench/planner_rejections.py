"""Which of the planner's checks rejects the tripods of an object: counts per check, per object.

For each random object named (seed ``--seed``) the planner's own search rounds are run
(`dexskill.planning.planner._search`, the same samples and refinements `plan_grasp`
makes) and every design is tallied: the reason `design_tripod` gave for none (a finger
out of reach, no room to close or turn, a ray off the object) or, for a designed
tripod, each limit of `TripodJudge.assess` it breaks (a tripod may break several), and of
the designs with every contact on its sensing area how many had their force closure judged
and had it (whether the hand, not the search, is the limit). The rounds follow the planner's:
wide ones when the first allowed no tripod or none of those tried held the object, and after
them the tripods allowed but for the margin along (`Assessment.read_along`, and the first
rounds' designs judged again).
Then the first ``--trials`` distinct allowed tripods of each round are held 1 s in the
simulated world (`hold_trial`), with their ε, statics floor and pad offsets.
A diagnostic, not a benchmark: it reads the planner's private search.

    python bench/planner_rejections.py --seed 0 --ids 8,10,12,14,16
"""

from __future__ import annotations

import argparse
import collections
import os
from typing import ClassVar

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from dexskill.planning import planner
from dexskill.planning.mechanics import TripodJudge
from dexskill.planning.trial import hold_trial
from dexskill.planning.tripod import TripodParams, design_tripod
from dexskill.sim.object_geometry import ObjectGeometry
from dexskill.sim.random_objects import random_objects

OFF_AREA = "a contact lies off its pad's sensing area"


class _Tally(planner._Search):
    """The planner's search, counting what rejects each design."""

    counts: ClassVar[collections.Counter[str]] = collections.Counter()

    def cost(self, x: np.ndarray) -> float:
        x = np.clip(x, self.low, self.high)
        tripod = design_tripod(self.judge.geometry, TripodParams.from_vector(x), keep_placement=self._near)
        assessment = self.judge.assess(tripod)
        if isinstance(tripod, str):
            self.counts["no design: " + tripod.split(" (")[0]] += 1
        else:
            self.seen.append((assessment.cost, tripod, assessment))
            self.counts["designed"] += 1
            for name, amount in assessment.violations.items():
                self.counts[name] += amount > 0.0
            self.counts["allowed"] += assessment.violation == 0.0
            # Whether the hand is the limit: of the designs with every contact on its sensing area,
            # those whose force closure was judged (the solvers run only near the limits) and held.
            if assessment.violations.get(OFF_AREA, 1.0) == 0.0:
                self.counts["on the sensing areas"] += 1
                if "no force closure" in assessment.violations:
                    self.counts["on the sensing areas, force closure judged"] += 1
                    self.counts["on the sensing areas, force closure"] += (
                        assessment.violations["no force closure"] == 0.0
                    )
        return assessment.cost


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--ids", default="8,10,12,14,16")
    parser.add_argument("--trials", type=int, default=4, help="distinct allowed tripods held per round")
    parser.add_argument(
        "--plan-seed", type=int, default=0, help="the planner's own seed (plan_grasp's, 0 by default)"
    )
    args = parser.parse_args()
    ids = [int(i) for i in args.ids.split(",")]
    specs = random_objects(max(ids) + 1, args.seed)
    planner._Search = _Tally  # type: ignore[misc]  # the rounds below build their search from it
    for i in ids:
        spec = specs[i]
        geometry = ObjectGeometry.from_spec(spec)
        print(
            f"== {spec.name} {spec.shape.value}, {geometry.max_width_m * 1000:.0f} mm across, "
            f"{spec.mass_kg:.3f} kg, friction {spec.friction:.2f}",
            flush=True,
        )
        why = planner._out_of_range(spec, geometry, 5.0)
        if why is not None:
            print(f"  refused before the search: {why}")
            continue
        _Tally.counts = collections.Counter()
        judge = TripodJudge(spec, 5.0, geometry)
        low, high = planner._bounds(spec, geometry, wide=True)
        span = np.maximum(high - low, 1e-9)
        tried: list[tuple[float, object, object]] = []
        any_allowed = False  # as the planner: wide rounds when its rounds allowed none or held none
        any_held = False
        earlier: list = []  # the first rounds' designs, judged again when the limits widen
        later: list = []  # as the planner's: tried after every round
        for round_ in range(planner.ROUNDS + planner.WIDE_ROUNDS):
            wide = round_ >= planner.ROUNDS
            if round_ == planner.ROUNDS:
                if any_held:
                    break
                if not any_allowed:
                    judge.widen()
                    later.extend(planner._rejudge(judge, earlier))
                    print(
                        f"  the first rounds' designs the wide limits allow (or the pad reads): {len(later)}"
                    )
            bounds = planner._bounds(spec, geometry, wide=wide)
            # The planner's rounds draw from its own seed, whichever family the object is of.
            search = planner._search(judge, *bounds, args.plan_seed + round_ % planner.ROUNDS)
            if not wide:
                earlier.extend(item[1] for item in search.seen)
            ranked = sorted(search.seen, key=lambda item: item[0])
            later.extend(item for item in ranked if item[2].read_along)
            allowed = [it for it in ranked if it[2].violation == 0.0]
            any_allowed = any_allowed or bool(allowed)
            fresh = planner._distinct(allowed, span, tried)  # type: ignore[arg-type]
            print(f"  round {round_ + 1}: {len(fresh)} distinct allowed tripods")
            if not allowed and ranked:  # what keeps the nearest designs out
                for _cost, tripod, a in ranked[:3]:
                    offsets = [np.round(c.pad_offset_m * 1000, 1).tolist() for c in tripod.contacts]
                    broken = ", ".join(f"{k} {v:.2f}" for k, v in a.violations.items() if v > 0.0)
                    print(f"    best: cost {a.cost:.2f}, pad offsets I/M/T {offsets} mm; {broken}")
            for _cost, tripod, a in fresh[: args.trials]:
                tried.append((_cost, tripod, a))
                result = hold_trial(spec, planner._setup(tripod), hold_s=1.0)
                any_held = any_held or result.held
                offsets = [np.round(c.pad_offset_m * 1000, 1).tolist() for c in tripod.contacts]
                print(
                    f"    held 1 s: {result.held} (slip {result.hold_slip_m * 1000:.2f} mm settled, "
                    f"{result.slip_m * 1000:.1f} mm from the release; {result.reason}); "
                    f"ε {a.epsilon:.3f}, floor {a.statics_floor_n:.2f} N, pad offsets I/M/T {offsets} mm"
                )
        if not any_held and later:
            fresh = planner._distinct(sorted(later, key=lambda item: item[0]), span, tried)  # type: ignore[arg-type]
            print(f"  after the rounds: {len(fresh)} distinct tripods, tried as the planner tries them")
            for _cost, tripod, a in fresh[: args.trials]:
                tried.append((_cost, tripod, a))
                result = hold_trial(spec, planner._setup(tripod), hold_s=1.0)
                offsets = [np.round(c.pad_offset_m * 1000, 1).tolist() for c in tripod.contacts]
                print(f"    held 1 s: {result.held} ({result.reason}); pad offsets I/M/T {offsets} mm")
        for name, count in sorted(_Tally.counts.items(), key=lambda kv: -kv[1]):
            print(f"  {count:5d}  {name}")


if __name__ == "__main__":
    main()
