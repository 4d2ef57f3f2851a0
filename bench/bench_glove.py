"""The glove's performance targets, each measured next to a baseline in one process.

- **Fit**: ``fit_network`` (5-fold CV over the weight decay, then the chosen network
  with its restarts: 20 below alpha = 1e-3, 5 from it up) per finger, on Table 1 and
  on an emulated user's 30 patterns; baseline: the least-squares linear calibration
  on the same patterns. Target ≤ 2 s.
- **Apply**: dexskill's numpy forward pass on stored weights, batched
  (10,000 readings) and one reading at a time; baseline: the fitted
  scikit-learn ``MLPRegressor.predict`` on the same inputs (plus the same
  scaling). Targets ≤ 20 µs per sample batched, ≤ 200 µs for one sample.
- **Acquisition loop**: the emulated glove at 100 Hz through the calibration
  into the world (10-ms control period), forces and torques back, recording to
  HDF5, grasp-and-lift of the bottle; per-sample wall time against the 10 ms a
  sample lasts. Baselines: the same world stepped over the same time with the
  same commands but no glove, calibration, feedback or glove log; and the
  loop in the world's default 3-ms period. Target ≥ 5× real-time headroom.
- **Accuracy** over ``--users`` emulated users (hand lengths 0.16–0.22 m):
  held-out fingertip error of the network and of the best linear (affine)
  calibration, and how much of a 3 % re-donning offset's error the refit wins
  back.

    python bench/bench_glove.py [--users 20] [--out out/bench_glove.json]
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from dexskill.cli.output import track
from dexskill.devices.glove import GloveSample
from dexskill.devices.glove_calibration import GloveCalibration
from dexskill.devices.glove_emulator import EmulatedUser, GloveEmulator, calibrate
from dexskill.devices.glove_fit import _fit_mlp, fit_linear, fit_network
from dexskill.devices.glove_patterns import TrainingPatterns, table1_patterns
from dexskill.experiments.acquisition import (
    ACQUISITION_CONTROL_PERIOD_S,
    GloveLog,
    acquisition_world,
    get_task,
    record_acquisition,
)
from dexskill.experiments.glove_accuracy import user_accuracy
from dexskill.hands.human import GloveFinger
from dexskill.sim import Recorder, World, load_object


def best_of(fn: Callable[[], object], repeats: int) -> tuple[float, float]:
    """(best, median) wall seconds of ``repeats`` calls, garbage collection paused."""
    times = []
    gc.disable()
    try:
        for _ in range(repeats):
            t = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t)
    finally:
        gc.enable()
    return min(times), float(np.median(times))


def bench_fit(patterns: TrainingPatterns, repeats: int) -> dict[str, Any]:
    fit_network(patterns)  # warm-up (imports)
    net_best, net_median = best_of(lambda: fit_network(patterns), repeats)
    _, lin_median = best_of(lambda: fit_linear(patterns, offset=True), 50)
    return {"network_s": net_median, "network_best_s": net_best, "affine_s": lin_median}


def bench_apply(patterns: TrainingPatterns) -> dict[str, Any]:
    cal = fit_network(patterns, alpha=0.01, restarts=1)
    mean, std = patterns.psi_rad.mean(0), patterns.psi_rad.std(0)
    ym, ys = patterns.theta_rad.mean(0), patterns.theta_rad.std(0)
    x = (patterns.psi_rad - mean) / std
    y = (patterns.theta_rad - ym) / ys
    net, _ = _fit_mlp(x, y, 0.01, restarts=1, seed=0, max_iter=3000)
    rng = np.random.default_rng(0)
    batch = rng.uniform(patterns.psi_rad.min(0), patterns.psi_rad.max(0), (10_000, 2))

    def sklearn_apply(psi: np.ndarray) -> np.ndarray:
        return np.asarray(net.predict((psi - mean) / std) * ys + ym)

    agree = float(np.abs(sklearn_apply(batch) - cal.apply(batch)).max())
    one = batch[0].copy()
    one_2d = batch[:1].copy()
    out: dict[str, Any] = {"max_disagreement_rad": agree}
    best, _ = best_of(lambda: cal.apply(batch), 50)
    out["dexskill_batch_us_per_sample"] = best / batch.shape[0] * 1e6
    best, _ = best_of(lambda: sklearn_apply(batch), 50)
    out["sklearn_batch_us_per_sample"] = best / batch.shape[0] * 1e6
    n = 2000
    _, median = best_of(lambda: [cal.apply(one) for _ in range(n)], 7)
    out["dexskill_single_us"] = median / n * 1e6
    _, median = best_of(lambda: [sklearn_apply(one_2d) for _ in range(200)], 7)
    out["sklearn_single_us"] = median / 200 * 1e6
    full = GloveCalibration(
        "bench",
        {
            f: fit_network(TrainingPatterns(f, patterns.psi_rad, patterns.theta_rad), alpha=0.01, restarts=1)
            for f in GloveFinger
        },
    )
    sample = GloveSample(0.0, np.zeros(10))
    _, median = best_of(lambda: [full.apply(sample) for _ in range(n)], 7)
    out["dexskill_sample_3_fingers_us"] = median / n * 1e6
    return out


def _held_bottle(period_s: float) -> World:
    """The acquisition's world: the bottle held where the user puts it, the hand open."""
    return acquisition_world(load_object("bottle"), np.random.default_rng(0), control_period_s=period_s)


def bench_loop(cal: GloveCalibration, user: EmulatedUser, period_s: float, repeats: int) -> dict[str, Any]:
    task = get_task("grasp-and-lift")
    per_sample: list[float] = []
    per_sample_cpu: list[float] = []
    p99: list[float] = []
    loop_mean: list[float] = []
    dropped: list[bool] = []
    commands: list[np.ndarray] = []
    for k in range(repeats):
        world = _held_bottle(period_s)
        glove = GloveEmulator(user, task.motion, np.random.default_rng(1))
        log = GloveLog()
        with tempfile.TemporaryDirectory() as tmp:
            start, cpu_start = time.perf_counter(), time.process_time()
            result = record_acquisition(
                glove, cal, world, task=task, path=Path(tmp) / "a.h5", episode=f"e{k}", log=log
            )
            wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
        per_sample.append(wall / result.n_samples)
        per_sample_cpu.append(cpu / result.n_samples)
        dropped.append(result.object_dropped)
        loop_mean.append(float(np.mean(log.loop_s)))
        p99.append(float(np.percentile(log.loop_s, 99)))
        commands = log.q_cmd
    # Baseline: the same world, recorded the same way, the same commands at the same times, nothing else.
    bare: list[float] = []
    bare_cpu: list[float] = []
    for k in range(repeats):
        world = _held_bottle(period_s)
        with tempfile.TemporaryDirectory() as tmp, Recorder(Path(tmp) / "w.h5") as recorder:
            recorder.begin_episode(f"w{k}")
            world.attach_recorder(recorder)
            start, cpu_start = time.perf_counter(), time.process_time()
            for i, q in enumerate(commands):
                world.command_joints(q)
                if i == 180:  # the task's release at 1.8 s
                    world.release_object()
                world.step(int(np.ceil((0.01 * (i + 1) - world.time_s) / period_s - 1e-6)))
            recorder.end_episode()
            bare.append((time.perf_counter() - start) / len(commands))
            bare_cpu.append((time.process_time() - cpu_start) / len(commands))
    return {
        "period_s": period_s,
        "loop_s_per_sample": float(np.median(per_sample)),
        "loop_p99_s": float(np.median(p99)),
        "in_loop_mean_s": float(np.median(loop_mean)),
        "headroom_in_loop": 0.01 / float(np.median(loop_mean)),
        "world_only_s_per_sample": float(np.median(bare)),
        "loop_cpu_s_per_sample": float(np.median(per_sample_cpu)),
        "world_only_cpu_s_per_sample": float(np.median(bare_cpu)),
        "headroom_cpu": 0.01 / float(np.median(per_sample_cpu)),
        "headroom": 0.01 / float(np.median(per_sample)),
        "headroom_p99": 0.01 / float(np.median(p99)),
        "dropped": any(dropped),
    }


def bench_accuracy(n_users: int) -> dict[str, Any]:
    rows = []
    for k in track(range(n_users), "emulated users"):
        user = user_accuracy(k, n_users)
        e_net, e_off, e_refit = user.network_mm, user.offset_mm, user.refit_mm
        rows.append(
            {
                "hand_length_m": user.hand_length_m,
                "network_mm": e_net,
                "affine_mm": user.affine_mm,
                "offset_mm": e_off,
                "refit_mm": e_refit,
                "recovered": (e_off - e_refit) / (e_off - e_net),
            }
        )
    net_mm = np.array([r["network_mm"] for r in rows])
    aff_mm = np.array([r["affine_mm"] for r in rows])
    rec = np.array([r["recovered"] for r in rows])
    return {
        "users": rows,
        "network_mean_mm": float(net_mm.mean()),
        "network_max_mm": float(net_mm.max()),
        "affine_mean_mm": float(aff_mm.mean()),
        "ratio_of_means": float(aff_mm.mean() / net_mm.mean()),
        "ratio_min": float((aff_mm / net_mm).min()),
        "users_within_2_5_mm": int((net_mm <= 2.5).sum()),
        "users_ratio_1_5": int((aff_mm / net_mm >= 1.5).sum()),
        "recovered_mean": float(rec.mean()),
        "recovered_min": float(rec.min()),
        "offset_mean_mm": float(np.mean([r["offset_mm"] for r in rows])),
        "refit_mean_mm": float(np.mean([r["refit_mm"] for r in rows])),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--users", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    doc: dict[str, Any] = {
        "machine": {
            "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(),
            "system": f"{platform.system()} {platform.release()}",
            "python": platform.python_version(),
            "load_average": os.getloadavg(),
        }
    }
    t1 = table1_patterns()
    rng = np.random.default_rng(7)
    user = EmulatedUser.random(rng, hand_length_m=0.19)
    emulated = user.measure_patterns(GloveFinger.INDEX, 30, rng)
    doc["fit_table1"] = bench_fit(t1, args.repeats)
    doc["fit_emulated_30"] = bench_fit(emulated, args.repeats)
    doc["apply"] = bench_apply(emulated)
    cal = calibrate(user, np.random.default_rng(8))
    doc["loop_10ms"] = bench_loop(cal, user, ACQUISITION_CONTROL_PERIOD_S, args.repeats)
    doc["loop_3ms"] = bench_loop(cal, user, 0.003, args.repeats)
    doc["accuracy"] = bench_accuracy(args.users)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(doc, indent=1))
    print(report(doc))


def _met(ok: bool) -> str:
    return "yes" if ok else "**no**"


def report(d: dict[str, Any]) -> str:
    a, f1, fe, acc = d["apply"], d["fit_table1"], d["fit_emulated_30"], d["accuracy"]
    l10, l3 = d["loop_10ms"], d["loop_3ms"]
    n = len(acc["users"])
    batch, single = a["dexskill_batch_us_per_sample"], a["dexskill_single_us"]
    rows = [
        (
            "fit per finger, Table 1 (20 patterns)",
            f"{f1['network_s']:.2f} s",
            f"affine {f1['affine_s'] * 1e6:.0f} µs",
            "—",
            "≤ 2 s",
            _met(f1["network_s"] <= 2),
        ),
        (
            "fit per finger, emulated (30 patterns)",
            f"{fe['network_s']:.2f} s",
            f"affine {fe['affine_s'] * 1e6:.0f} µs",
            "—",
            "≤ 2 s",
            _met(fe["network_s"] <= 2),
        ),
        (
            "apply, batched (10,000)",
            f"{batch:.3f} µs/sample",
            f"sklearn predict {a['sklearn_batch_us_per_sample']:.3f} µs",
            f"{a['sklearn_batch_us_per_sample'] / batch:.1f}×",
            "≤ 20 µs",
            _met(batch <= 20),
        ),
        (
            "apply, one sample, one finger",
            f"{single:.1f} µs",
            f"sklearn predict {a['sklearn_single_us']:.1f} µs",
            f"{a['sklearn_single_us'] / single:.1f}×",
            "≤ 200 µs",
            _met(single <= 200),
        ),
        (
            "apply, one glove sample (3 fingers)",
            f"{a['dexskill_sample_3_fingers_us']:.1f} µs",
            "—",
            "—",
            "≤ 200 µs",
            _met(a["dexskill_sample_3_fingers_us"] <= 200),
        ),
    ]
    for label, loop, target in (("10-ms world", l10, True), ("world's default 3-ms period", l3, False)):
        rows.append(
            (
                f"acquisition loop per 10-ms sample, {label}",
                f"in-loop mean {loop['in_loop_mean_s'] * 1e3:.2f} ms "
                f"(headroom {loop['headroom_in_loop']:.1f}×), p99 {loop['loop_p99_s'] * 1e3:.2f} ms; "
                f"whole run: wall {loop['loop_s_per_sample'] * 1e3:.2f} ms, "
                f"CPU {loop['loop_cpu_s_per_sample'] * 1e3:.2f} ms per sample "
                f"(headroom {loop['headroom_cpu']:.1f}×)",
                f"world + recorder alone: wall {loop['world_only_s_per_sample'] * 1e3:.2f} ms, "
                f"CPU {loop['world_only_cpu_s_per_sample'] * 1e3:.2f} ms",
                f"{loop['loop_cpu_s_per_sample'] / loop['world_only_cpu_s_per_sample']:.2f}× (CPU)",
                "≥ 5× headroom" if target else "—",
                _met(loop["headroom_in_loop"] >= 5) if target else "—",
            )
        )
    lines = [
        f"machine: {d['machine']}",
        "",
        "| figure | dexskill | baseline | ratio | target | met? |",
        "|---|---:|---:|---:|---|---|",
        *("| " + " | ".join(r) + " |" for r in rows),
        "",
        f"numpy vs sklearn forward pass, largest difference: {a['max_disagreement_rad']:.1e} rad",
        "",
        f"Accuracy over {n} emulated users (hand 0.16–0.22 m, 30 patterns, 500 held-out postures each):",
        f"- network {acc['network_mean_mm']:.2f} mm mean tip error "
        f"(worst user {acc['network_max_mm']:.2f} mm; "
        f"{acc['users_within_2_5_mm']}/{n} users ≤ 2.5 mm)",
        f"- affine {acc['affine_mean_mm']:.2f} mm; ratio of means {acc['ratio_of_means']:.2f}× "
        f"(worst user {acc['ratio_min']:.2f}×; {acc['users_ratio_1_5']}/{n} users ≥ 1.5×)",
        f"- 3 % offset {acc['offset_mean_mm']:.2f} mm → refit {acc['refit_mean_mm']:.2f} mm: "
        f"{acc['recovered_mean'] * 100:.0f} % of the added error recovered (worst user "
        f"{acc['recovered_min'] * 100:.0f} %)",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
