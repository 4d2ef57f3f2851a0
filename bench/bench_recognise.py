"""The assistant's recogniser: the cost of one update with 10 and 100 skills, against the DTW baseline's.

Skills: random keyframed hand motions (10 features, 2.6 s), each a motion model of four
demonstrations by hands of 0.16–0.22 m. The stream: one performance of the first skill at
100 Hz, speed 1.2. An update of dexskill's recogniser is timed sample by sample
(``Recogniser.update``); the baseline's update is what the DTW baseline of ``assist
evaluate`` needs for a new answer: open-end DTW (dtaidistance, C) of the stream so far,
every 5th sample, against every stored demonstration, timed at 40 % of the motion.

    python bench/bench_recognise.py [--out out/bench_recognise.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from dexskill.skills.assist_eval import DTW_STRIDE, dtw_top
from dexskill.skills.motion_model import N_FEATURES, MotionModel, motion_from_stream
from dexskill.skills.recognise import Recogniser

RATE_HZ = 100.0


def keyframes(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A random skill: keyframe times [s] and postures [rad] (k, 10)."""
    times = np.concatenate([[0.0, 0.3], np.sort(rng.uniform(0.5, 2.3, 3)), [2.6]])
    postures = np.deg2rad(rng.uniform(0.0, 70.0, (6, N_FEATURES)))
    postures[:2] = np.deg2rad(8.0)
    return times, postures


def perform(
    frames: tuple[np.ndarray, np.ndarray], rng: np.random.Generator, speed: float, length_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """One performance at 100 Hz: times (m,), features (m, 10)."""
    times, postures = frames
    shaped = postures[0] + (1.0 - 4.0 * (length_m - 0.19)) * (postures - postures[0])
    t = np.arange(0.0, times[-1] / speed, 1.0 / RATE_HZ)
    x = np.stack([np.interp(t, times / speed, shaped[:, j]) for j in range(N_FEATURES)], axis=1)
    return t, x + rng.normal(0.0, np.deg2rad(1.0), x.shape)


def model(frames: tuple[np.ndarray, np.ndarray], rng: np.random.Generator) -> MotionModel:
    """Four demonstrations, hand lengths 0.16–0.22 m."""
    out = None
    for length in np.linspace(0.16, 0.22, 4):
        t, x = perform(frames, rng, float(rng.uniform(0.8, 1.25)), float(length))
        m = motion_from_stream(t, x, hand_length_m=float(length))
        out = m if out is None else out.merged(m)
    assert out is not None
    return out


def main() -> None:
    """Time both, print the table and write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/bench_recognise.json"))
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    frames = [keyframes(rng) for _ in range(100)]
    models = {f"skill-{k}": model(f, rng) for k, f in enumerate(frames)}
    t, x = perform(frames[0], rng, 1.2, 0.18)
    rows = []
    for n_skills in (10, 100):
        bank = {k: models[k] for k in list(models)[:n_skills]}
        recogniser = Recogniser(bank, hand_length_m=0.18)
        recogniser.update(0.0, x[0])  # the kernel's first call compiles it (or loads it from the cache)
        timings = []
        for _ in range(3):
            recogniser.reset()
            for ti, xi in zip(t, x, strict=True):
                start = time.perf_counter()
                recogniser.update(float(ti), xi)
                timings.append(time.perf_counter() - start)
        ours = np.array(timings) * 1e6
        templates = [(name, demo) for name, m in bank.items() for demo in m.demos]
        prefix = x[: int(0.4 * len(x))][::DTW_STRIDE]
        dtw_timings = []
        for _ in range(5):
            start = time.perf_counter()
            dtw_top(templates, prefix)
            dtw_timings.append(time.perf_counter() - start)
        dtw_us = float(np.median(dtw_timings)) * 1e6
        rows.append(
            {
                "skills": n_skills,
                "update_median_us": float(np.median(ours)),
                "update_p99_us": float(np.percentile(ours, 99)),
                "dtw_update_us": dtw_us,
                "dtw_over_ours": dtw_us / float(np.median(ours)),
            }
        )
    doc = {
        "machine": f"{platform.processor() or platform.machine()}, {platform.python_version()}",
        "rows": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=2) + "\n")
    print("| skills | update median [µs] | p99 [µs] | DTW baseline update [µs] | DTW / ours |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['skills']} | {r['update_median_us']:.0f} | {r['update_p99_us']:.0f} | "
            f"{r['dtw_update_us']:.0f} | {r['dtw_over_ours']:.1f}× |"
        )


if __name__ == "__main__":
    main()
