"""The initial-grasp planner's speed and success, next to its baseline in one process.

- **Plan**: `plan_grasp` on the three shipped objects and on the random family
  (seeds ``--seed``, objects 0 … ``--objects`` − 1), with the rotation experiment as
  its further test (as `sim grasp` and `rotate` plan), cold (no cache); the median
  and the spread (wall and CPU seconds: on a shared machine the CPU seconds are the
  planner's own), and how many plans hold and turn. Target: median ≤ 10 s.
- **Cached**: the same plans read back from the cache. Target ≤ 50 ms.
- **Baseline**: the grid study the planner replaced, ``examples/tripod_reach.py``
  (its coarse grid, on the bottle only: no world trial), timed as a subprocess.
- **Nearest facing**: the tripod's IK (`planning.pitch_reach.solve_nearest_pitch`)
  against the hand's own pitch scan (`solve_in_plane(..., nearest_pitch=True)`) on
  the same random targets, alternating, with the ratio; the answers must agree.

    python bench/bench_planner.py [--objects 10] [--seed 0] [--skip-baseline] [--ik-only] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from dexskill.experiments.grasp_setups import TurnsBothWays
from dexskill.hands import Finger
from dexskill.hands.allegro import LOWER_LIMITS, TIP_CENTRE_DISTAL, UPPER_LIMITS
from dexskill.hands.working_plane import solve_in_plane
from dexskill.planning import plan_grasp
from dexskill.planning.pitch_reach import solve_nearest_pitch
from dexskill.sim import load_object, shipped_objects
from dexskill.sim.objects import ObjectSpec
from dexskill.sim.random_objects import random_objects

ROOT = Path(__file__).resolve().parent.parent


def plan_all(specs: list[ObjectSpec]) -> list[dict[str, Any]]:
    """Plan each object cold and then cached; one row per object."""
    rows = []
    for spec in specs:
        accept = TurnsBothWays(spec)
        t0, c0 = time.perf_counter(), time.process_time()
        plan = plan_grasp(spec, accept=accept)
        cold, cold_cpu = time.perf_counter() - t0, time.process_time() - c0
        t0 = time.perf_counter()
        again = plan_grasp(spec, accept=accept)
        cached = time.perf_counter() - t0
        turns = bool(plan.setup is not None and accept(plan.setup))
        rows.append(
            {
                "object": spec.name,
                "shape": spec.shape.value,
                "feasible": plan.feasible,
                "reason": plan.reason,
                "turns_both_ways": turns,
                "seconds": cold,
                "cpu_seconds": cold_cpu,
                "cached_seconds": cached,
                "cache_hit": again.cached,
            }
        )
        print(
            f"{spec.name:14s} {spec.shape.value:10s} {cold:6.1f} s ({cold_cpu:5.1f} CPU s)  "
            f"cached {cached * 1000:5.1f} ms  "
            f"{'holds' if plan.feasible else 'no plan'}{', turns both ways' if turns else ''}"
            f"{'' if plan.feasible else ': ' + str(plan.reason)}",
            flush=True,
        )
    return rows


def nearest_facing(n: int = 300, seed: int = 0) -> dict[str, float]:
    """Median time of the tripod's nearest-facing IK and of the hand's pitch scan [s], on the same targets."""
    rng = np.random.default_rng(seed)
    finger = Finger.INDEX
    tool = TIP_CENTRE_DISTAL[finger.value]
    fast, scan = [], []
    for _ in range(n):
        q = rng.uniform(LOWER_LIMITS[finger.joints], UPPER_LIMITS[finger.joints])
        uv = rng.uniform([-0.02, 0.0], [0.12, 0.13])
        pitch = float(rng.uniform(-1.0, 3.0))
        t0 = time.perf_counter()
        exact = solve_in_plane(finger, uv, q, tool_distal=tool, pitch_rad=pitch, nearest_pitch=True)
        t1 = time.perf_counter()
        found = solve_nearest_pitch(finger, uv, q, tool, pitch)
        t2 = time.perf_counter()
        if (exact.q is None) != (found.q is None):
            raise SystemExit(f"the two IK paths disagree at {uv}, {q}, {pitch}")
        scan.append(t1 - t0)
        fast.append(t2 - t1)
    return {
        "scan_median_s": float(np.median(scan)),
        "fast_median_s": float(np.median(fast)),
        "scan_mean_s": float(np.mean(scan)),
        "fast_mean_s": float(np.mean(fast)),
    }


def baseline_grid_s() -> float:
    """Wall time of the coarse grid study the planner replaced [s]."""
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, str(ROOT / "examples" / "tripod_reach.py")],
        check=True,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT / "src")},
    )
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--objects", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--skip-baseline", action="store_true")
    parser.add_argument("--ik-only", action="store_true", help="only the nearest-facing IK comparison")
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "bench_planner.json")
    args = parser.parse_args()
    os.environ["DEXSKILL_CACHE"] = tempfile.mkdtemp(prefix="dexskill-bench-plans-")
    cpu = platform.processor() or platform.machine()
    print(f"machine: {cpu}, {os.cpu_count()} cores, Python {platform.python_version()}")
    ik = nearest_facing()
    print(
        f"nearest facing, index: the hand's scan {ik['scan_mean_s'] * 1e3:.2f} ms mean "
        f"({ik['scan_median_s'] * 1e3:.2f} median), the tripod's {ik['fast_mean_s'] * 1e3:.2f} ms mean "
        f"({ik['fast_median_s'] * 1e3:.2f} median): {ik['scan_mean_s'] / ik['fast_mean_s']:.1f}x by the mean"
    )
    if args.ik_only:
        return
    specs = [load_object(n) for n in shipped_objects()] + random_objects(args.objects, args.seed)
    rows = plan_all(specs)
    cold = np.array([r["seconds"] for r in rows])
    cold_cpu = np.array([r["cpu_seconds"] for r in rows])
    cached = np.array([r["cached_seconds"] for r in rows])
    random_rows = rows[len(shipped_objects()) :]
    summary: dict[str, Any] = {
        "machine": f"{cpu}, {os.cpu_count()} cores",
        "nearest_facing": ik,
        "plan_median_s": float(np.median(cold)),
        "plan_median_cpu_s": float(np.median(cold_cpu)),
        "load_average": os.getloadavg(),
        "plan_range_s": [float(cold.min()), float(cold.max())],
        "cached_median_ms": float(np.median(cached) * 1000),
        "random_feasible": sum(r["feasible"] for r in random_rows),
        "random_turns_both_ways": sum(r["turns_both_ways"] for r in random_rows),
        "random_count": len(random_rows),
        "rows": rows,
    }
    print(
        f"plan: median {summary['plan_median_s']:.1f} s ({cold.min():.1f}–{cold.max():.1f} s; "
        f"{summary['plan_median_cpu_s']:.1f} CPU s; target ≤ 10 s; load {os.getloadavg()[0]:.1f}); "
        f"cached: median {summary['cached_median_ms']:.1f} ms (target ≤ 50 ms)"
    )
    print(
        f"random family: {summary['random_feasible']} / {len(random_rows)} hold 3 s, "
        f"{summary['random_turns_both_ways']} / {len(random_rows)} turn ≥ 10° each way"
    )
    if not args.skip_baseline:
        grid = baseline_grid_s()
        summary["baseline_grid_s"] = grid
        print(
            f"baseline, the coarse grid study on the bottle: {grid:.0f} s; the planner's median is "
            f"{grid / summary['plan_median_s']:.1f}× faster, and it tries its tripods in the world"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summary, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
