"""Random objects through the planner: held, turned, why each ends, and the planning time.

Each object of the random family (seed ``--seed``, objects ``--ids``) is planned cold
with the turning test `sim grasp` and `rotate` use (`TurnsBothWays`), then the
rotation experiment is run from its plan, each phase until its limit but at most 30
iterations. The plan's 3-s trial is run again for the object's slip from the weld's
release. One JSON line per object goes to ``--out`` (appended, so two processes
can share the 2 cores on halves of the list), with the plan's reason, the CPU
seconds of the planning (`time.process_time`: the planner's own time on a shared
machine), the load average, and each phase's turn and limit. ``--summary`` reads
such files back and prints the counts docs/rotation.md reports.

    python bench/campaign_random_objects.py --seed 0 --ids 0-19 --out out/campaign.jsonl
    python bench/campaign_random_objects.py --summary out/campaign.jsonl

``--closing`` plans with that closing (`plan_grasp(..., closing=)`: the trials and the
turning test close so), and the trial and the run from the plan close as it records.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from dexskill.control import Closing, Direction, Phase
from dexskill.core.errors import DexskillError
from dexskill.experiments.grasp_setups import TurnsBothWays
from dexskill.experiments.inhand_rotation import RotationOptions, run_rotation
from dexskill.planning import hold_trial, plan_grasp
from dexskill.planning.planner import DEFAULT_CLOSING, HOLD_TRIAL_S
from dexskill.sim.objects import ObjectSpec
from dexskill.sim.random_objects import random_objects

MIN_TURN_DEG = 10.0
"""How far each phase must turn for the object to count as turned [deg]."""


def _ids(text: str) -> list[int]:
    """``0-19`` or ``3,8,12`` as a list of object numbers."""
    out: list[int] = []
    for part in text.split(","):
        low, _, high = part.partition("-")
        out.extend(range(int(low), int(high or low) + 1))
    return out


def run_one(spec: ObjectSpec, closing: Closing = DEFAULT_CLOSING) -> dict[str, Any]:
    """Plan ``spec`` cold with ``closing`` and turn it from its plan; the row the campaign writes."""
    c0, t0 = time.process_time(), time.perf_counter()
    plan = plan_grasp(spec, accept=TurnsBothWays(spec), use_cache=False, closing=closing)
    row: dict[str, Any] = {
        "object": spec.name,
        "closing": closing.value,
        "shape": spec.shape.value,
        "held": plan.feasible,
        "reason": plan.reason,
        "cpu_s": time.process_time() - c0,
        "wall_s": time.perf_counter() - t0,
        "load": os.getloadavg()[0],
        "turned": False,
    }
    if plan.setup is None:
        return row
    # The plan's own trial again, for its slip from the weld's release (not in the CPU seconds).
    trial = hold_trial(spec, plan.setup, hold_s=HOLD_TRIAL_S)
    row["release_slip_mm"] = round(trial.slip_m * 1000, 2)
    row["hold_slip_mm"] = round(trial.hold_slip_m * 1000, 2)
    protocol = (Phase(Direction.CW, iterations=30), Phase(Direction.CCW, iterations=30))
    try:
        run = run_rotation(spec, RotationOptions(protocol=protocol, statics_floor=False), setup=plan.setup)
    except DexskillError as exc:
        row["reason"] = f"the rotation run failed: {exc}"
        return row
    row["dropped"] = bool(run.dropped)
    row["grasp"] = run.grasp_status  # the run's own closing: "grasped", or how it ended
    metrics = run.metrics()
    row["estimate_error_max_deg"] = round(float(metrics["max_estimate_error_deg"]), 2)
    for key in ("force_error_vs_target_rms_n", "force_error_vs_target_max_n", "tactile_vs_true_rms_n"):
        row[key] = {finger: round(float(v), 3) for finger, v in metrics[key].items()}
    row["phases"] = [
        {
            "direction": p.direction.name.lower(),
            "rotation_deg": round(p.rotation_deg, 1),
            "limit": p.limit.value if p.limit is not None else None,
            "fingers": list(p.limit_fingers),
        }
        for p in run.phases
    ]
    turns = {p.direction: p.rotation_deg for p in run.phases}
    row["turned"] = (
        not run.dropped
        and turns.get(Direction.CW, 0.0) <= -MIN_TURN_DEG
        and turns.get(Direction.CCW, 0.0) >= MIN_TURN_DEG
    )
    return row


def _force_and_estimate(rows: list[dict[str, Any]]) -> None:
    """Print issue 15's estimate and force lines over the turned objects (rows that record them)."""
    turned = [r for r in rows if r["turned"] and "estimate_error_max_deg" in r]
    if not turned:
        return
    estimate = np.array([r["estimate_error_max_deg"] for r in turned])
    print(
        f"estimate error max over {len(turned)} turned: median {np.median(estimate):.1f}°, "
        f"largest {estimate.max():.1f}°, within 5° {int((estimate <= 5.0).sum())}"
    )
    for finger in ("index", "middle", "thumb"):
        rms = np.array([r["force_error_vs_target_rms_n"][finger] for r in turned])
        peak = np.array([r["force_error_vs_target_max_n"][finger] for r in turned])
        tactile = np.array([r["tactile_vs_true_rms_n"][finger] for r in turned])
        met = int(((rms <= 0.5) & (peak <= 1.5)).sum())
        print(
            f"  {finger:6s} true vs target RMS median {np.median(rms):.2f} N, max median "
            f"{np.median(peak):.2f} N, within 0.5 / 1.5 N {met}; tactile vs true RMS median "
            f"{np.median(tactile):.2f} N, within 0.5 N {int((tactile <= 0.5).sum())}"
        )


def summary(paths: list[Path]) -> None:
    """Print held / turned per shape, the reasons and the median CPU seconds of ``paths``' rows."""
    rows = [json.loads(line) for path in paths for line in path.read_text().splitlines() if line.strip()]
    rows.sort(key=lambda r: int(r["object"].rsplit("-", 1)[1]))
    shapes = sorted({r["shape"] for r in rows})
    n = len(rows)
    held = sum(r["held"] for r in rows)
    turned = sum(r["turned"] for r in rows)
    print(f"{n} objects: held {held} ({100 * held / n:.0f} %), turned {turned} ({100 * turned / n:.0f} %)")
    for shape in shapes:
        mine = [r for r in rows if r["shape"] == shape]
        held_here, turned_here = sum(r["held"] for r in mine), sum(r["turned"] for r in mine)
        print(f"  {shape:11s} {len(mine):3d}: held {held_here}, turned {turned_here}")
    slips = [r["release_slip_mm"] for r in rows if "release_slip_mm" in r]
    if slips:
        within = sum(s <= 1.0 for s in slips)
        print(
            f"slip from the weld's release, held: median {np.median(slips):.1f} mm "
            f"({min(slips):.1f}–{max(slips):.1f}); within 1 mm: {within} of {n}"
        )
    _force_and_estimate(rows)
    cpu = np.array([r["cpu_s"] for r in rows])
    loads = [r["load"] for r in rows]
    spread = f"{cpu.min():.1f}–{cpu.max():.1f}"
    print(f"plan CPU s: median {np.median(cpu):.1f} ({spread}); load {min(loads):.1f}–{max(loads):.1f}")
    for r in rows:
        ends = "; ".join(
            f"{p['direction']} {p['rotation_deg']:+.1f}° {p['limit']} {','.join(p['fingers'])}"
            for p in r.get("phases", [])
        )
        if r.get("dropped") and not ends:
            ends = f"dropped before turning (the run's closing: {r.get('grasp', 'not recorded')})"
        print(
            f"  {r['object']:13s} {r['shape']:10s} {'held' if r['held'] else 'no plan':7s} "
            f"{'turned' if r['turned'] else '      '} {r['cpu_s']:5.1f} CPU s  {r['reason'] or ends}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--ids", type=_ids, default=_ids("0-19"))
    parser.add_argument("--out", type=Path, default=Path("out") / "campaign_random_objects.jsonl")
    parser.add_argument("--summary", type=Path, nargs="+", help="only print the counts of these files")
    parser.add_argument(
        "--closing",
        default=DEFAULT_CLOSING.value,
        choices=[c.value for c in Closing],
        help=f"the closing the plans are judged by and the runs use (default {DEFAULT_CLOSING.value})",
    )
    args = parser.parse_args()
    if args.summary:
        summary(args.summary)
        return
    specs = random_objects(max(args.ids) + 1, args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    for i in args.ids:
        row = run_one(specs[i], Closing(args.closing))
        with args.out.open("a", encoding="utf-8") as file:
            file.write(json.dumps(row) + "\n")
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
