"""Skill extraction's speed on 10-s demonstrations, next to a per-sample baseline in one process.

- **World recording**: `dexskill sim grasp --hold 9` on the bottle records about 10 s of the
  Allegro closing and holding; `extract` reads it, replays the joints for the fingertips'
  poses, finds states and phases and solves c(t). Target: ≤ 1 s.
- **Rotate recording**: the same for `dexskill rotate` on the bottle (rolling contacts), per
  second of recording.
- **Pen rig**: the four-fingertip pen of seed 000 §4.2 stretched to 10 s, in memory.
- **Baseline**: the same skills' c(t) solved sample by sample with `optimize_forces`, a new
  LP per sample (no warm start, no phase structure): what extraction would cost without
  `solve_trajectory`'s one optimizer per phase.

    python bench/bench_skill_extract.py [--repeats 3] [--out FILE]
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

from dexskill.experiments.pen import PenScenario
from dexskill.grasp import Contact, optimize_forces
from dexskill.skills.demonstration import demonstration_from_episode
from dexskill.skills.extract import extract, extract_demonstration
from dexskill.skills.forces import solve_skill_forces
from dexskill.skills.model import ContactState, Skill
from dexskill.skills.pen_rig import demonstrate_pen


def record(args: list[str], folder: Path) -> Path:
    """Run a dexskill command that records, return the recording."""
    env = {**os.environ, "DEXSKILL_CACHE": str(folder / "cache")}
    command = str(Path(sys.executable).parent / "dexskill")
    subprocess.run([command, *args], check=True, env=env, capture_output=True)
    return next(folder.rglob("*.h5"))


def best_of(repeats: int, work: Any) -> tuple[float, Any]:
    """The best wall time of ``repeats`` calls and the last result."""
    times, result = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = work()
        times.append(time.perf_counter() - t0)
    return min(times), result


def per_sample_baseline(skill: Skill) -> float:
    """Solve the skill's c(t) with a fresh LP per sample; returns the seconds it took."""
    t0 = time.perf_counter()
    for i in range(len(skill.t_s)):
        phase = skill.phase_at(float(skill.t_s[i]))
        if len(phase.contacts) < 2:
            continue
        contacts = [
            Contact(
                position=skill.points_obj[i, pc.index],
                normal=skill.normals_obj[i, pc.index],
                mu=skill.contacts[pc.index].mu,
                tangents=(skill.tangents_obj[i, pc.index, 0], skill.tangents_obj[i, pc.index, 1]),
                min_normal=skill.f0_n,
                slip=pc.slip_obj if pc.state is ContactState.SLIDING else None,
            )
            for pc in phase.contacts
        ]
        optimize_forces(contacts, skill.wrench_obj[i])
    return time.perf_counter() - t0


def forces_seconds(skill: Skill) -> float:
    """The seconds extraction spends in c(t) alone, re-solved on the skill's own phases."""
    t0 = time.perf_counter()
    solve_skill_forces(
        skill.t_s,
        skill.phases,
        skill.points_obj,
        skill.normals_obj,
        skill.tangents_obj,
        [c.mu for c in skill.contacts],
        skill.wrench_obj,
        f0_n=skill.f0_n,
    )
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        grasp_dir = folder / "grasp"
        grasp_dir.mkdir()
        grasp = record(
            ["sim", "grasp", "--object", "bottle", "--hold", "9", "--record", str(grasp_dir / "g.h5")],
            grasp_dir,
        )
        rotate_dir = folder / "rotate"
        rotate = record(["rotate", "--object", "bottle", "--out", str(rotate_dir), "--no-video"], rotate_dir)
        for label, path in (
            ("world recording: sim grasp, bottle", grasp),
            ("world recording: rotate, bottle", rotate),
        ):
            seconds, skill = best_of(args.repeats, lambda path=path: extract(path))
            replay, _ = best_of(args.repeats, lambda path=path: demonstration_from_episode(path))
            rows.append(_row(label, skill, seconds, replay))
        long_pen = PenScenario(t_switch_s=(0.0, 2.0, 4.0, 6.0, 8.0), duration_s=10.0, length_m=0.2)
        demo = demonstrate_pen(long_pen)
        seconds, skill = best_of(args.repeats, lambda: extract_demonstration(demo))
        rows.append(_row("pen rig, 10 s, in memory", skill, seconds, 0.0))
    report = {
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "target_s_per_10_s": 1.0,
        "rows": rows,
    }
    text = json.dumps(report, indent=2)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")


def _row(label: str, skill: Skill, seconds: float, replay_s: float) -> dict[str, Any]:
    baseline = per_sample_baseline(skill)
    forces = forces_seconds(skill)
    return {
        "case": label,
        "duration_s": skill.duration_s,
        "samples": len(skill.t_s),
        "phases": len(skill.phases),
        "extract_s": seconds,
        "extract_s_per_10_s": seconds * 10.0 / skill.duration_s,
        "replay_s": replay_s,
        "forces_s": forces,
        "baseline_forces_s": baseline,
        "forces_speed_up": baseline / forces if forces > 0 else float(np.nan),
    }


if __name__ == "__main__":
    main()
