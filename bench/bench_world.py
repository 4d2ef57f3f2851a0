"""Speed of the virtual world: a grasp held at the 333 Hz control rate against bare mj_step.

Runs, side by side in one process, on the same model in the same grasp state:

- bare: ``mujoco.mj_step`` three times per 3-ms control period (dt = 1 ms);
- full: ``World.step`` (servo feed-forward, physics, tactile synthesis of the
  four pads with noise, and recording to HDF5).

Also times the tactile synthesis alone per loaded fingertip, and the
recorder's peak memory over 1 and 10 minutes of simulated time (each in a
fresh subprocess, ``ru_maxrss``).

    python bench/bench_world.py [--minutes 10]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from dexskill.control import TRIPOD_PRESHAPE, ForceGrasp, GraspConfig
from dexskill.sim import Recorder, World, load_object


def grasping_world(name: str = "bottle") -> World:
    """The shipped object held by the weld with thumb, index and middle pressing on it."""
    world = World(load_object(name), q_initial=TRIPOD_PRESHAPE, rng=np.random.default_rng(0))
    world.command_joints(TRIPOD_PRESHAPE)
    ForceGrasp(world, GraspConfig(timeout_s=2.0)).close()
    return world


def time_bare(world: World, periods: int) -> float:
    """CPU seconds per control period of bare mj_step (a copy of the data, same state)."""
    m = world.model
    d = mujoco.MjData(m)
    mujoco.mj_copyData(d, m, world.data)
    substeps = world.config.substeps
    t0 = time.process_time()
    for _ in range(periods):
        for _ in range(substeps):
            mujoco.mj_step(m, d)
    return (time.process_time() - t0) / periods


def time_full(world: World, periods: int, h5: Path) -> float:
    with Recorder(h5, mode="w") as rec:
        rec.begin_episode("bench")
        world.attach_recorder(rec)
        t0 = time.process_time()
        world.step(periods)
        elapsed = time.process_time() - t0
        world.attach_recorder(None)
        rec.end_episode()
    return elapsed / periods


def time_tactile(world: World, repeats: int) -> tuple[float, int]:
    """CPU seconds per call of the tactile synthesis, and how many pads were loaded."""
    loaded = sum(p.sensed_force_n > 0 for p in world.pad_contacts())
    t0 = time.process_time()
    for _ in range(repeats):
        world._update_tactile()  # the synthesis the step runs, without the physics
    return (time.process_time() - t0) / repeats, int(loaded)


def recording_rss(minutes: float) -> None:
    """Child process: hold the grasp for ``minutes`` of simulated time while recording; print peak RSS."""
    world = grasping_world()
    periods = round(minutes * 60.0 / world.control_period_s)
    with tempfile.TemporaryDirectory() as tmp, Recorder(Path(tmp) / "rss.h5", mode="w") as rec:
        rec.begin_episode("rss")
        world.attach_recorder(rec)
        chunk = 20000
        done = 0
        while done < periods:
            n = min(chunk, periods - done)
            world.step(n)
            done += n
        rec.end_episode()
    print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--rss-child", type=float, default=None)
    args = parser.parse_args()
    if args.rss_child is not None:
        recording_rss(args.rss_child)
        return
    world = grasping_world()
    periods = 3000
    bare, full = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(5):
            bare.append(time_bare(world, periods))
            full.append(time_full(world, periods, Path(tmp) / "bench.h5"))
    tactile, loaded = time_tactile(world, 2000)
    b, f = float(np.median(bare)), float(np.median(full))
    period = world.control_period_s
    print(f"machine: {os.cpu_count()} CPUs; mujoco {mujoco.__version__}; numpy {np.__version__}")
    print(
        f"bare mj_step x{world.config.substeps}: {b * 1e6:8.1f} µs per 3-ms period  (RTF {period / b:5.1f}x)"
    )
    print(f"World.step (all):  {f * 1e6:8.1f} µs per 3-ms period  (RTF {period / f:5.1f}x)")
    print(f"overhead: {100 * (f / b - 1):5.1f} % over bare mj_step (target <= 35 %); RTF target >= 20x")
    print(
        f"tactile synthesis: {tactile * 1e6:7.1f} µs per frame for {loaded} loaded pads "
        f"= {tactile * 1e6 / max(loaded, 1):6.1f} µs per loaded fingertip (target <= 30)"
    )
    for minutes in (1.0, args.minutes):
        out = subprocess.run(
            [sys.executable, __file__, "--rss-child", str(minutes)],
            capture_output=True,
            text=True,
            check=True,
        )
        print(f"peak RSS recording {minutes:4.1f} min: {float(out.stdout.strip()):7.1f} MiB")


if __name__ == "__main__":
    main()
