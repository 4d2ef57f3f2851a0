"""Speed of the virtual world: a grasp held at the 333 Hz control rate against bare mj_step.

Runs, side by side in one process, on the same model in the same grasp state:

- bare: ``mujoco.mj_step`` three times per 3-ms control period (dt = 1 ms), on
  the world's own model (with the pads' ``contact`` sensors and the actuators'
  gravity compensation, which MuJoCo computes inside ``mj_step``), and for
  comparison on the same model without the pad sensors;
- full: ``World.step`` (servo integral, physics, tactile synthesis of the four
  pads with noise, and recording to HDF5) on its compiled path, and on the numpy
  reference path (``WorldConfig(compiled=False)``).

Also times the tactile synthesis per loaded fingertip, for each shipped object
held in the tripod: the compiled ``TactileSynthesizer.texel_forces_into`` and the
numpy ``texel_forces`` alone, against a baseline that casts ray by ray (``ObjectGeometry.ray_distance`` then
``winkler_loads``, the path the synthesis took before it was batched) on the
same poses, with their largest disagreement; and the world's whole tactile
update (contacts read from MuJoCo, synthesis, noise, quantisation, frames).
Last, the recorder's peak memory over 1 and 10 minutes of simulated time (each
in a fresh subprocess, ``ru_maxrss``).

    python bench/bench_world.py [--minutes 10] [--skip-rss]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from dexskill.cli.output import track
from dexskill.control import TRIPOD_PRESHAPE, ForceGrasp, GraspConfig
from dexskill.devices.tactile import COLUMNS, ROWS, TEXEL_PITCH_M
from dexskill.hands.allegro import pad_surface
from dexskill.sim import Recorder, TactileSynthesizer, World, WorldConfig, load_object, shipped_objects
from dexskill.sim.object_geometry import ObjectGeometry
from dexskill.sim.tactile_synthesis import PadModel, _sample_grid, winkler_loads


def grasping_world(name: str = "bottle", *, compiled: bool = True) -> World:
    """The shipped object held by the weld with thumb, index and middle pressing on it."""
    world = World(
        load_object(name),
        q_initial=TRIPOD_PRESHAPE,
        rng=np.random.default_rng(0),
        config=WorldConfig(compiled=compiled),
    )
    world.command_joints(TRIPOD_PRESHAPE)
    ForceGrasp(world, GraspConfig(timeout_s=2.0)).close()
    return world


def time_bare(world: World, periods: int, *, pad_sensors: bool = True) -> float:
    """CPU seconds per control period of bare mj_step (a copy of the data, same state).

    ``pad_sensors`` False: the same world compiled without its pads' ``contact`` sensors.
    """
    if pad_sensors:
        m = world.model
        d = mujoco.MjData(m)
        mujoco.mj_copyData(d, m, world.data)
    else:
        head, rest = world.xml.split("<sensor>")
        m = mujoco.MjModel.from_xml_string(head + rest.split("</sensor>", 1)[1])
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:], d.ctrl[:] = world.data.qpos, world.data.qvel, world.data.ctrl
        mujoco.mj_forward(m, d)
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


def _cpu_per_call(call: Callable[[], object], repeats: int, runs: int = 5) -> float:
    """Median over ``runs`` of the CPU seconds per call, ``repeats`` calls a run."""
    times = []
    for _ in range(runs):
        t0 = time.process_time()
        for _ in range(repeats):
            call()
        times.append((time.process_time() - t0) / repeats)
    return float(np.median(times))


class PerRayBaseline:
    """Texel forces ray by ray: each pad's sample rays moved into the object frame, then
    `ObjectGeometry.ray_distance` and `winkler_loads` (the unbatched path)."""

    def __init__(self, geometry: ObjectGeometry, model: PadModel) -> None:
        self.geometry, self.model = geometry, model
        self.points, self.normals = pad_surface(_sample_grid(model.samples_per_texel))
        self.k_area = model.stiffness_n_per_m3 * TEXEL_PITCH_M**2 / model.samples_per_texel**2

    def texel_forces(
        self, T_world_pads: np.ndarray, T_world_object: np.ndarray, force_n: np.ndarray
    ) -> np.ndarray:
        R_ow = T_world_object[:3, :3].T
        gaps = np.full((len(T_world_pads), len(self.points)), np.inf)
        for p in np.flatnonzero(force_n > 0):
            R = R_ow @ T_world_pads[p, :3, :3]
            t = R_ow @ (T_world_pads[p, :3, 3] - T_world_object[:3, 3])
            dirs = self.normals @ R.T
            origins = self.points @ R.T + t - self.model.backoff_m * dirs
            gaps[p] = self.geometry.ray_distance(origins, dirs) - self.model.backoff_m
        loads = winkler_loads(gaps, force_n, self.k_area)
        return loads.reshape(len(T_world_pads), ROWS * COLUMNS, -1).sum(axis=2).reshape(-1, ROWS, COLUMNS)


@dataclass(frozen=True)
class TactileTiming:
    """CPU seconds per call for one object held in the tripod, and the check that both paths agree."""

    name: str
    loaded: int
    compiled_s: float
    synthesis_s: float
    baseline_s: float
    world_update_s: float
    max_difference_n: float


def time_tactile(name: str, repeats: int) -> TactileTiming:
    """Tactile synthesis on a tripod grasp of ``name``: batched, per ray, and the world's whole update."""
    world = grasping_world(name)
    assert world.geometry is not None
    T_pads = world._pad_poses()
    T_object = world.T_world_object()
    sensed = np.array([p.sensed_force_n for p in world.pad_contacts()])
    synth = TactileSynthesizer(world.geometry, world.config.pad)
    baseline = PerRayBaseline(world.geometry, world.config.pad)
    reference = synth.texel_forces(T_pads, T_object, sensed)
    d = world.data
    sites = np.asarray(world._ids.pad_sites, dtype=np.int64)
    body = int(world._ids.object_body)
    out = np.zeros((4, ROWS * COLUMNS))

    def compiled() -> None:
        synth.texel_forces_into(d.site_xpos, d.site_xmat, sites, d.xpos, d.xmat, body, sensed, out)

    compiled()
    difference = max(
        float(np.abs(reference - baseline.texel_forces(T_pads, T_object, sensed)).max()),
        float(np.abs(reference.reshape(4, -1) - out).max()),
    )
    return TactileTiming(
        name=name,
        loaded=int((sensed > 0).sum()),
        compiled_s=_cpu_per_call(compiled, repeats),
        synthesis_s=_cpu_per_call(lambda: synth.texel_forces(T_pads, T_object, sensed), repeats),
        baseline_s=_cpu_per_call(lambda: baseline.texel_forces(T_pads, T_object, sensed), repeats),
        # What the step runs after the physics: contacts, synthesis, noise, quantisation, frames.
        world_update_s=_cpu_per_call(world._fast.tactile if world._fast else world._update_tactile, repeats),
        max_difference_n=difference,
    )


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
    parser.add_argument("--skip-rss", action="store_true", help="skip the peak-memory recordings")
    args = parser.parse_args()
    if args.rss_child is not None:
        recording_rss(args.rss_child)
        return
    world = grasping_world()
    reference_world = grasping_world(compiled=False)
    periods = 3000
    bare, bare_plain, full, numpy_path = [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in track(range(5), "world timings"):  # interleaved, so that machine load hits all alike
            bare.append(time_bare(world, periods))
            bare_plain.append(time_bare(world, periods, pad_sensors=False))
            full.append(time_full(world, periods, Path(tmp) / "bench.h5"))
            numpy_path.append(time_full(reference_world, periods // 5, Path(tmp) / "reference.h5"))
    b, b0, f, r = (float(np.median(x)) for x in (bare, bare_plain, full, numpy_path))
    period = world.control_period_s
    print(f"machine: {os.cpu_count()} CPUs; mujoco {mujoco.__version__}; numpy {np.__version__}")
    n = world.config.substeps
    print(f"bare mj_step x{n}:                  {b * 1e6:7.1f} µs per 3-ms period  (RTF {period / b:5.1f}x)")
    print(
        f"bare mj_step x{n}, no pad sensors:  {b0 * 1e6:7.1f} µs per 3-ms period  (RTF {period / b0:5.1f}x)"
    )
    print(f"World.step (all, compiled):       {f * 1e6:7.1f} µs per 3-ms period  (RTF {period / f:5.1f}x)")
    print(f"World.step (all, numpy reference): {r * 1e6:6.1f} µs per 3-ms period  (RTF {period / r:5.1f}x)")
    print(f"overhead: {100 * (f / b - 1):5.1f} % over bare mj_step (target <= 35 %); RTF target >= 20x")
    print(f"          {100 * (f / b0 - 1):5.1f} % over bare mj_step without the pad sensors")
    print(f"compiled / numpy reference: {f / r:.3f} ({r / f:.1f}x faster)")
    print("tactile synthesis, µs per loaded fingertip (target <= 30):")
    print(
        "  object        pads  compiled  numpy texel_forces  per-ray baseline  world update  max |diff| [N]"
    )
    for name in shipped_objects():
        t = time_tactile(name, 2000)
        n = max(t.loaded, 1)
        print(
            f"  {t.name:12s}  {t.loaded:4d}  {t.compiled_s * 1e6 / n:8.1f}  {t.synthesis_s * 1e6 / n:18.1f}"
            f"  {t.baseline_s * 1e6 / n:16.1f}  {t.world_update_s * 1e6 / n:12.1f}  {t.max_difference_n:.1e}"
        )
    for minutes in () if args.skip_rss else (1.0, args.minutes):
        out = subprocess.run(
            [sys.executable, __file__, "--rss-child", str(minutes)],
            capture_output=True,
            text=True,
            check=True,
        )
        print(f"peak RSS recording {minutes:4.1f} min: {float(out.stdout.strip()):7.1f} MiB")


if __name__ == "__main__":
    main()
