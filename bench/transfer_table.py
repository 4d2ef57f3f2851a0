"""docs/transfer.md's tables: every starter skill from each emulated user, run on each hand.

Each user demonstrates each script on their own hand (the skill is extracted and kept in
``--cache``); each skill is then planned and run on each hand (``run_skill``, tactile seed
0). One JSON line per run on stdout (``--per-run`` adds each run's errors over time, every
0.1 s), then a markdown table of ranges per hand and skill. "met" counts runs within the
acceptance's bounds: 5 mm, 5° and 0.5 N RMS on a robot hand, 2 mm and 2° on the
demonstrator's own.

    python bench/transfer_table.py [--seed 0] [--users 5] [--hands human,allegro,leap] [--cache DIR]
        [--keep-support pen]
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import tempfile
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from dexskill.skills import Skill, extract, hand_for, run_skill
from dexskill.skills.starter import demonstrate, emulated_user, starter_scripts

SKILLS = ("grasp-and-lift", "rotate-cw", "rotate-ccw", "pinch-and-place", "pen")


def skill_of(name: str, index: int, *, seed: int, users: int, cache: Path) -> Skill:
    """User ``index``'s demonstration of script ``name``, extracted (kept in ``cache``)."""
    kept = cache / f"{name}-{seed}-{users}-{index}.pkl"
    if kept.exists():
        skill: Skill = pickle.loads(kept.read_bytes())
        return skill
    path = cache / f"{name}-{seed}-{users}-{index}.h5"
    path.unlink(missing_ok=True)
    demo = demonstrate(starter_scripts()[name], emulated_user(index, seed=seed, users=users), path)
    skill = extract(path, demo.episode, name=name)
    kept.write_bytes(pickle.dumps(skill))
    return skill


def met(doc: dict[str, Any], hand: str) -> bool:
    """The run is within the acceptance's bounds for this hand."""
    if not doc["completed"] or doc["dropped"]:
        return False
    if hand == "human":
        return bool(doc["position_rms_mm"] <= 2.0 and doc["rotation_rms_deg"] <= 2.0)
    return bool(
        doc["position_rms_mm"] <= 5.0 and doc["rotation_rms_deg"] <= 5.0 and doc["force_error_rms_n"] <= 0.5
    )


def span(values: list[float], digits: int = 2) -> str:
    """``lo–hi`` of the values, or ``–`` for none."""
    if not values:
        return "–"
    lo, hi = min(values), max(values)
    return (
        f"{lo:.{digits}f}" if round(lo, digits) == round(hi, digits) else f"{lo:.{digits}f}–{hi:.{digits}f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--users", type=int, default=5)
    parser.add_argument("--hands", default="human,allegro")
    parser.add_argument("--skills", default=",".join(SKILLS))
    parser.add_argument("--cache", type=Path, default=None)
    parser.add_argument("--per-run", action="store_true", help="each run's errors over time")
    parser.add_argument(
        "--keep-support",
        default="",
        help="skills whose object stays on its support all through, as demonstrated (e.g. pen)",
    )
    args = parser.parse_args()
    cache = args.cache or Path(tempfile.mkdtemp(prefix="transfer-table-"))
    cache.mkdir(parents=True, exist_ok=True)
    rows: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for name in args.skills.split(","):
        for index in range(args.users):
            skill = skill_of(name, index, seed=args.seed, users=args.users, cache=cache)
            for hand in args.hands.split(","):
                kept = name in args.keep_support.split(",")
                run = run_skill(skill, hand_for(skill, hand), keep_support=kept)
                doc = run.to_json()
                notes = doc.pop("plan").get("notes", [])
                doc.update(user=index, met=met(doc, hand), notes=notes)
                print(json.dumps(doc), flush=True)
                rows.setdefault((hand, name), []).append(doc)
                if args.per_run and run.result is not None:
                    r = run.result
                    err_mm = np.linalg.norm(r.object_pos_palm - r.planned_pos_palm, axis=1) * 1000
                    for t in np.arange(0.0, r.t_s[-1], 0.1):
                        k = int(np.searchsorted(r.t_s, t))
                        print(
                            f"  t={r.t_s[k]:.2f} s  |p − p_plan| {err_mm[k]:.2f} mm  "
                            f"turned {r.rotation_deg[k]:.2f}° (plan {r.planned_rotation_deg[k]:.2f}°)"
                        )
    header = (
        "hand",
        "skill",
        "completed",
        "met",
        "motion RMS [mm]",
        "rotation RMS [°]",
        "force RMS [N]",
        "the others",
    )
    print("\n| " + " | ".join(header) + " |")
    print("|---|---|---|---|---|---|---|---|")
    for (hand, name), docs in rows.items():
        done = [d for d in docs if d["completed"]]
        others = sorted({d["reason"] for d in docs if not d["completed"]})
        print(
            f"| {hand} | {name} | {len(done)}/{len(docs)} | {sum(d['met'] for d in docs)}/{len(docs)} | "
            f"{span([d['position_rms_mm'] for d in done])} | {span([d['rotation_rms_deg'] for d in done])} | "
            f"{span([d['force_error_rms_n'] for d in done])} | {'; '.join(others) or '–'} |"
        )


if __name__ == "__main__":
    main()
