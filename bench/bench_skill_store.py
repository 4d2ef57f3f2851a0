"""The skill database's targets, next to a baseline of one ``.skill.h5`` file per skill, in one run.

- **Insert**: ``SkillStore.put`` of ``--n`` skills (default 10,000), one
  transaction each, into a fresh store. A skill is a real one: the pen of seed
  000 §4.2 demonstrated for 10 s on the four-fingertip rig and extracted at
  100 Hz (`Skill.to_parts`: 11 arrays, 405 KB before compression), its floats
  moved by 1e-9 of noise to make 20 distinct ones. Target ≤ 5 ms per insert.
  Also the first 1,000 in a bulk import, 100 per transaction.
- **Tag query**: ``find(object=O, task=T)`` (20 objects × 5 tasks, so about
  1 % of the skills match), median of 50; and the same followed by reading
  every hit's summary (what ``skill list`` prints). Target ≤ 10 ms.
- **Baseline**: the same skills written as one ``.skill.h5`` file each into a
  folder; the same query by opening every file and reading its tags. Both
  paths must return the same skills (exit 1 if not).

    python bench/bench_skill_store.py [--n 10000] [--folder DIR] [--out out/bench_skill_store.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from dexskill.experiments.pen import PenScenario
from dexskill.skills import SkillStore, extract_demonstration
from dexskill.skills.pen_rig import demonstrate_pen
from dexskill.skills.skill_file import write_skill_file
from dexskill.skills.store_parts import check_parts

DURATION_S = 10.0
RATE_HZ = 100.0
OBJECTS = tuple(f"object{i:02d}" for i in range(20))
BATCH = 100
TASKS = ("grasp-lift", "rotate-cw", "rotate-ccw", "pen-slide", "pinch-place")


def real_skill() -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """A real 10-s skill's parts: seed 000's pen on the four-fingertip rig, extracted at 100 Hz."""
    scenario = PenScenario(t_switch_s=(0.0, 2.0, 4.0, 6.0, 8.0), duration_s=DURATION_S, length_m=0.2)
    return extract_demonstration(demonstrate_pen(scenario)).to_parts()


def skill_pool(
    arrays: dict[str, np.ndarray], rng: np.random.Generator, n: int
) -> list[dict[str, np.ndarray]]:
    """``n`` distinct skills like ``arrays``: its floats moved by 1e-9 of noise (NaN stays NaN)."""
    return [
        {
            k: v + 1e-9 * rng.standard_normal(v.shape) if v.dtype == np.float64 else v
            for k, v in arrays.items()
        }
        for _ in range(n)
    ]


def skill_meta(meta: dict[str, Any], i: int) -> dict[str, Any]:
    """The real skill's meta, as demonstration ``i`` by one of 20 users."""
    provenance = {
        **meta["provenance"],
        "recording": f"demo{i:05d}.h5",
        "episode": "ep0",
        "user": f"user{i % 20}",
    }
    return {**meta, "provenance": provenance}


def skill_tags(i: int) -> dict[str, str]:
    return {"object": OBJECTS[i % 20], "task": TASKS[(i // 20) % 5], "user": f"user{i % 20}", "hand": "human"}


def scan_folder(folder: Path, wanted: dict[str, str]) -> list[str]:
    """The baseline query: open every skill file and compare its tags."""
    found = []
    for path in sorted(folder.glob("*.skill.h5")):
        with h5py.File(path, "r") as f:
            tags = json.loads(f.attrs["tags"])
            if all(tags.get(k) == v for k, v in wanted.items()):
                found.append(str(f.attrs["name"]))
    return sorted(found)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--n", type=int, default=10_000, help="skills to insert (default 10,000)")
    parser.add_argument("--folder", type=Path, default=None, help="scratch folder (default: a temp folder)")
    parser.add_argument("--out", type=Path, default=None, help="also write the numbers as JSON here")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    meta0, arrays0 = real_skill()
    pool = skill_pool(arrays0, rng, 20)  # the content differs by meta too; arrays reused for speed
    raw_kb = sum(a.nbytes for a in pool[0].values()) / 1e3
    scratch = Path(tempfile.mkdtemp(prefix="bench-skill-store-", dir=args.folder))
    try:
        db = scratch / "skills.sqlite"
        files = scratch / "files"
        files.mkdir()
        put_s = []
        with SkillStore(db) as store:
            start = time.perf_counter()
            for i in range(args.n):
                t0 = time.perf_counter()
                store.put(f"skill{i:05d}", skill_meta(meta0, i), pool[i % len(pool)], skill_tags(i))
                put_s.append(time.perf_counter() - t0)
            insert_total_s = time.perf_counter() - start
            assert len(store) == args.n
            queries = [{"object": OBJECTS[k % 20], "task": TASKS[k % 5]} for k in range(50)]
            query_s, summary_s = [], []
            for q in queries:
                t0 = time.perf_counter()
                hits = store.find(object=q["object"], task=q["task"])
                query_s.append(time.perf_counter() - t0)
            for q in queries:  # what `skill list` does: the rows, then every hit's summary
                t0 = time.perf_counter()
                durations = [s.summary["duration_s"] for s in store.find(object=q["object"], task=q["task"])]
                summary_s.append(time.perf_counter() - t0)
            assert len(durations) == len(hits)
            store_hits = sorted(s.name for s in store.find(tags=queries[0]))
        with SkillStore(scratch / "batched.sqlite") as batched:
            n_batched = min(args.n, 1000)
            start = time.perf_counter()
            for first in range(0, n_batched, BATCH):
                with batched.batch():
                    for i in range(first, min(first + BATCH, n_batched)):
                        batched.put(f"skill{i:05d}", skill_meta(meta0, i), pool[i % len(pool)], skill_tags(i))
            batched_ms = 1e3 * (time.perf_counter() - start) / n_batched
        db_mb = sum(p.stat().st_size for p in scratch.glob("skills.sqlite*")) / 1e6

        write_s = []
        start = time.perf_counter()
        for i in range(args.n):
            t0 = time.perf_counter()
            parts = check_parts(skill_meta(meta0, i), pool[i % len(pool)], skill_tags(i))
            write_skill_file(files / f"skill{i:05d}.skill.h5", name=f"skill{i:05d}", version=1, parts=parts)
            write_s.append(time.perf_counter() - t0)
        files_total_s = time.perf_counter() - start
        files_mb = sum(p.stat().st_size for p in files.iterdir()) / 1e6
        scan_s = []
        for q in queries[:3]:
            t0 = time.perf_counter()
            baseline_hits = scan_folder(files, q)
            scan_s.append(time.perf_counter() - t0)
        baseline_hits = scan_folder(files, queries[0])
    finally:
        shutil.rmtree(scratch, ignore_errors=True)

    agree = store_hits == baseline_hits
    per_insert_ms = 1e3 * insert_total_s / args.n
    per_file_ms = 1e3 * files_total_s / args.n
    query_ms = 1e3 * statistics.median(query_s)
    scan_ms = 1e3 * statistics.median(scan_s)
    report = {
        "n": args.n,
        "skill": {"arrays": len(pool[0]), "raw_kb": raw_kb, "duration_s": DURATION_S, "rate_hz": RATE_HZ},
        "store": {
            "insert_ms_mean": per_insert_ms,
            "insert_ms_median": 1e3 * statistics.median(put_s),
            "insert_ms_p99": 1e3 * float(np.percentile(put_s, 99)),
            "batched_insert_ms_mean": batched_ms,
            "query_ms_median": query_ms,
            "query_and_summaries_ms_median": 1e3 * statistics.median(summary_s),
            "query_hits": len(hits),
            "size_mb": db_mb,
        },
        "baseline_files": {"write_ms_mean": per_file_ms, "query_ms_median": scan_ms, "size_mb": files_mb},
        "ratios": {
            "insert_files_over_store": per_file_ms / per_insert_ms,
            "query_scan_over_store": scan_ms / query_ms,
        },
        "agree": agree,
        "machine": {
            "processor": platform.processor() or platform.machine(),
            "cores": os.cpu_count(),
            "system": f"{platform.system()} {platform.release()}",
            "python": platform.python_version(),
        },
    }
    print(
        f"# Skill store, {args.n} skills of {len(pool[0])} arrays, {raw_kb:.0f} KB each before compression\n"
    )
    print("| figure | store | baseline: one .skill.h5 per skill | ratio | target |")
    print("|---|---|---|---|---|")
    store_row = report["store"]
    print(
        f"| per insert, mean (median, p99) | {per_insert_ms:.2f} ms ({store_row['insert_ms_median']:.2f}, "
        f"{store_row['insert_ms_p99']:.2f}) | {per_file_ms:.2f} ms | {per_file_ms / per_insert_ms:.1f}× "
        "| ≤ 5 ms |"
    )
    print(
        f"| per insert in a bulk import ({BATCH} per transaction) "
        f"| {store_row['batched_insert_ms_mean']:.2f} ms | | | |"
    )
    print(
        f"| tag query object+task, median ({len(hits)} hits) | {query_ms:.2f} ms | {scan_ms:.0f} ms | "
        f"{scan_ms / query_ms:.0f}× | ≤ 10 ms |"
    )
    print(
        f"| the same, then every hit's summary (`meta` parsed) | "
        f"{store_row['query_and_summaries_ms_median']:.2f} ms | | | |"
    )
    print(f"| size on disk | {db_mb:.0f} MB | {files_mb:.0f} MB | | |")
    print(f"\nboth paths return the same skills: {agree}; machine: {report['machine']}")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(report, indent=2) + "\n")
    return 0 if agree else 1


if __name__ == "__main__":
    raise SystemExit(main())
