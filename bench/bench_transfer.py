"""Skill transfer's speed: planning a 10-s skill, and running it, next to the bare world in one process.

- **Planning**: a demonstrated grasp-and-lift (emulated user 0) stretched to 10 s, planned
  for the Allegro (on its cached grasp plan) and for the demonstrator's own hand.
  Target: ≤ 2 s.
- **Execution**: the plan run in the world without video; its real-time factor beside the
  **baseline**, the same world stepped with the hand holding still (physics and tactile
  synthesis only, no controller). Target: ≥ 10× real time. Each is given on wall time and
  on CPU time (``time.process_time``: what the loop costs, less the waits for other jobs on
  a shared machine), the best of the repeats.

    python bench/bench_transfer.py [--repeats 3] [--out FILE]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from dexskill.hands import ALLEGRO
from dexskill.planning import plan_grasp
from dexskill.skills import Skill, execute, extract, hand_for, skill_object, transfer
from dexskill.skills.execute import plan_world
from dexskill.skills.phases import Phase
from dexskill.skills.starter import demonstrate, emulated_user, starter_scripts


def stretched(skill: Skill, duration_s: float) -> Skill:
    """The skill played ``duration_s / duration`` times slower: the same path and contacts over longer."""
    k = duration_s / skill.duration_s
    phases = tuple(Phase(p.t0_s * k, p.t1_s * k, p.contacts) for p in skill.phases)
    return dataclasses.replace(skill, t_s=skill.t_s * k, phases=phases)


def world_only_rtf(plan: Any, periods: int) -> tuple[float, float]:
    """Simulated over wall and over CPU time of the plan's world, the hand held at its first posture."""
    world = plan_world(plan)
    world.step()
    started, cpu = time.perf_counter(), time.process_time()
    for _ in range(periods):
        world.step()
    simulated = periods * world.control_period_s
    return simulated / (time.perf_counter() - started), simulated / (time.process_time() - cpu)


def execute_rtf(plan: Any) -> tuple[Any, float]:
    """A run of the plan in a world built beforehand, and its simulated over CPU time."""
    world = plan_world(plan)
    cpu = time.process_time()
    run = execute(plan, world)
    return run, float(run.t_s[-1]) / (time.process_time() - cpu)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "demo.h5"
        demo = demonstrate(starter_scripts()["grasp-and-lift"], emulated_user(0, users=1), path)
        skill = extract(path, demo.episode, name="grasp-and-lift")
    long = stretched(skill, 10.0)
    grasp = plan_grasp(skill_object(skill))  # cached per object after its first plan
    rows: dict[str, Any] = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count()}
    for name, hand in (("allegro", ALLEGRO), ("human", hand_for(skill, "human"))):
        times = []
        plan = None
        for _ in range(args.repeats):
            started = time.perf_counter()
            plan = transfer(long, hand, grasp=grasp if name == "allegro" else None)
            times.append(time.perf_counter() - started)
        assert plan is not None and plan.feasible, plan.reason if plan else None
        execute(plan)  # numba's kernels loaded outside the timings
        runs, bare = [], []
        for _ in range(args.repeats):
            runs.append(execute_rtf(plan))
            bare.append(world_only_rtf(plan, 1000))
        run = runs[0][0]
        rtf = max(r.real_time_factor for r, _ in runs)
        rtf_cpu = max(c for _, c in runs)
        baseline = max(w for w, _ in bare)
        baseline_cpu = max(c for _, c in bare)
        rows[name] = {
            "plan_s_best": min(times),
            "plan_s_median": float(np.median(times)),
            "execute_rtf": rtf,
            "execute_rtf_cpu": rtf_cpu,
            "world_only_rtf": baseline,
            "world_only_rtf_cpu": baseline_cpu,
            "execute_over_world": rtf / baseline,
            "completed": run.completed,
            "load_average": os.getloadavg()[0],
        }
        print(
            f"{name:8s} plan {min(times):.2f} s (median {np.median(times):.2f}) for 10 s of skill; "
            f"run {rtf:.1f}x real time ({rtf_cpu:.1f}x on CPU time), the bare world {baseline:.1f}x "
            f"({baseline_cpu:.1f}x); ratio {rtf / baseline:.2f}; completed {run.completed}; "
            f"load {os.getloadavg()[0]:.1f}"
        )
    if args.out is not None:
        args.out.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
