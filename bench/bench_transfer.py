"""Skill transfer's speed: planning a 10-s skill, and running it, next to the bare world in one process.

- **Planning**: a demonstrated grasp-and-lift (emulated user 0) stretched to 10 s, planned
  for the Allegro (on its cached grasp plan) and for the demonstrator's own hand.
  Target: ≤ 2 s.
- **Execution**: the plan run in the world without video; its real-time factor beside the
  **baseline**, the same world stepped with the hand holding still (physics and tactile
  synthesis only, no controller). Target: ≥ 10× real time.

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


def world_only_rtf(plan: Any, periods: int) -> float:
    """Simulated over wall time of the plan's world stepped with the hand at its first posture."""
    world = plan_world(plan)
    world.step()
    started = time.perf_counter()
    for _ in range(periods):
        world.step()
    return periods * world.control_period_s / (time.perf_counter() - started)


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
        run = execute(plan)
        baseline = world_only_rtf(plan, 1000)
        rows[name] = {
            "plan_s_best": min(times),
            "plan_s_median": float(np.median(times)),
            "execute_rtf": run.real_time_factor,
            "world_only_rtf": baseline,
            "execute_over_world": run.real_time_factor / baseline,
            "completed": run.completed,
        }
        print(
            f"{name:8s} plan {min(times):.2f} s (median {np.median(times):.2f}) for 10 s of skill; "
            f"run {run.real_time_factor:.1f}x real time, the bare world {baseline:.1f}x "
            f"(ratio {run.real_time_factor / baseline:.2f}); completed {run.completed}"
        )
    if args.out is not None:
        args.out.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
