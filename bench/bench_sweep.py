"""Sweep throughput: 1 against 2 local workers, and Ray's overhead, over the same 40 episodes in one run.

The 40 episodes are two shipped objects (bottle, flat-jar) × friction ×0.8, ×1.0 ×
F_d 4, 5 N × five tactile-noise seeds, each closed on, turned by the paper's
protocol (clockwise until a limit, then counter-clockwise until a limit) and let
go: about 2 s an episode.

1. **1 worker** (the baseline) and **2 workers**: `run_sweep` on the local
   process pool, each from a cold pool (spawned workers import dexskill), the
   sweep's wall time as a user sees it. Target: 2 workers ≥ 1.8× faster.
2. **Ray**: the same episodes as Ray tasks on a local instance of 2 CPUs
   (``ray.init(num_cpus=2)``, no dashboard); ``ray.init`` is timed apart.
   A sweep's overhead per episode is (its wall time − Σ episode wall times / 2)
   × 2 / 40: what the sweep spent beyond its episodes' own time (worker start and
   imports, scheduling, results, the last episode's tail), each sweep measured
   against its own episodes, so that a load that changes between sweeps cancels.
   Ray's overhead against the mean episode's time, and its excess over the
   2-worker pool's. Target ≤ 5 %. The rows must equal the pool's (every column
   but ``wall_s`` and ``worker``): exit status 1 if not.

The three sweeps run in one process, one after another; the machine's load
average is printed before each, since another process on the machine slows the
2-worker sweeps most.

    python bench/bench_sweep.py [--skip-ray] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")

import pyarrow.parquet as pq

from dexskill.experiments.sweep import SweepResult, run_sweep
from dexskill.experiments.sweep_spec import SweepSpec, load_sweep_spec

SPEC = """
[sweep]
name = "bench"
timeout_s = 300

[axes]
object = ["bottle", "flat-jar"]
friction_scale = [0.8, 1.0]
force_n = [4.0, 5.0]
seed = [0, 1, 2, 3, 4]
protocol = "paper"
"""

WHERE_THEY_RAN = ["wall_s", "worker"]


def _spec(folder: Path) -> SweepSpec:
    path = folder / "bench.toml"
    path.write_text(SPEC, encoding="utf-8")
    return load_sweep_spec(path)


def _load() -> str:
    return " / ".join(f"{v:.2f}" for v in os.getloadavg())


def _overhead_s(result: SweepResult, rows: list[dict[str, Any]], workers: int) -> float:
    """The sweep's wall time beyond its episodes' own, per episode [s]."""
    return (result.wall_s - sum(r["wall_s"] for r in rows) / workers) * workers / len(rows)


def _sweep(spec: SweepSpec, out: Path, **kwargs: Any) -> tuple[SweepResult, list[dict[str, Any]]]:
    result = run_sweep(spec, out, report=False, **kwargs)
    rows = pq.read_table(out / "results.parquet").to_pylist()
    if result.counts["ok"] != len(rows):
        raise SystemExit(f"{out}: {result.counts}: every benchmark episode must run to its end")
    return result, rows


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--skip-ray", action="store_true")
    parser.add_argument("--out", type=Path, default=None, help="also write the figures as JSON")
    args = parser.parse_args()
    cpu = platform.processor() or platform.machine()
    print(f"machine: {cpu}, {os.cpu_count()} cores, Python {platform.python_version()}")
    figures: dict[str, Any] = {"machine": {"cpu": cpu, "cores": os.cpu_count()}}
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        folder = Path(tmp)
        spec = _spec(folder)
        n = len(spec.episodes())
        runs: dict[str, tuple[SweepResult, list[dict[str, Any]]]] = {}
        for workers in (1, 2):
            print(f"load average before {workers} worker(s): {_load()}")
            runs[f"pool-{workers}"] = _sweep(spec, folder / f"pool-{workers}", workers=workers)
        one, two = runs["pool-1"][0], runs["pool-2"][0]
        episode_s = [r["wall_s"] for r in runs["pool-1"][1]]
        mean_episode_s = sum(episode_s) / len(episode_s)
        speedup = one.wall_s / two.wall_s
        figures |= {
            "episodes": n,
            "mean_episode_s": mean_episode_s,
            "pool_1_s": one.wall_s,
            "pool_2_s": two.wall_s,
            "speedup": speedup,
        }
        print(f"{n} episodes, mean episode {mean_episode_s:.2f} s (1 worker, in the worker)")
        print(f"1 worker (baseline): {one.wall_s:.1f} s; 2 workers: {two.wall_s:.1f} s")
        print(f"speed-up, 2 ÷ 1: {speedup:.2f}× (target ≥ 1.8×: {'met' if speedup >= 1.8 else 'NOT met'})")
        identical = True
        if not args.skip_ray:
            import ray

            print(f"load average before Ray: {_load()}")
            start = time.perf_counter()
            ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
            init_s = time.perf_counter() - start
            try:
                on_ray, ray_rows = _sweep(spec, folder / "ray", ray_address="auto")
            finally:
                ray.shutdown()
            ray_mean_s = sum(r["wall_s"] for r in ray_rows) / n
            overhead_s = _overhead_s(on_ray, ray_rows, 2)
            pool_overhead_s = _overhead_s(two, runs["pool-2"][1], 2)
            share = overhead_s / ray_mean_s
            excess = (overhead_s - pool_overhead_s) / ray_mean_s
            pool_rows = [{k: v for k, v in r.items() if k not in WHERE_THEY_RAN} for r in runs["pool-2"][1]]
            ray_same = [{k: v for k, v in r.items() if k not in WHERE_THEY_RAN} for r in ray_rows]
            identical = pool_rows == ray_same
            figures |= {
                "ray_init_s": init_s,
                "ray_s": on_ray.wall_s,
                "ray_mean_episode_s": ray_mean_s,
                "ray_overhead_per_episode_s": overhead_s,
                "pool_2_overhead_per_episode_s": pool_overhead_s,
                "ray_overhead_share": share,
                "ray_excess_over_pool_share": excess,
                "ray_rows_identical": identical,
            }
            print(f"ray.init: {init_s:.1f} s (once per sweep, not counted below)")
            print(
                f"Ray, 2 CPUs: {on_ray.wall_s:.1f} s, mean episode {ray_mean_s:.2f} s; overhead per episode "
                f"{overhead_s * 1000:.0f} ms = {share * 100:.1f} % of an episode; the 2-worker pool's "
                f"{pool_overhead_s * 1000:.0f} ms; Ray's excess {excess * 100:+.1f} % "
                f"(target ≤ 5 %: {'met' if excess <= 0.05 else 'NOT met'})"
            )
            print(f"Ray's rows equal the pool's, every metric: {identical}")
    if args.out is not None:
        args.out.write_text(json.dumps(figures, indent=2) + "\n", encoding="utf-8")
    if not identical:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
