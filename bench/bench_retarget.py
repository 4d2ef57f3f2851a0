"""Pose retargeting, dexskill against dex-retargeting's vector optimiser, on the same 10,000 poses.

Poses: emulated users, hand lengths spread over 0.16–0.22 m, each a smooth 100-Hz stream
(random key postures within a human range every 0.5 s, cosine-blended). Targets: the 4
tip centres from the palm origin and the 3 finger-to-thumb vectors of the user's hand
(``HumanHandKinematics``), scaled by s = ALLEGRO_HAND_LENGTH_M / hand length.

- **dexskill single-frame**: ``Retargeter.step`` in a Python loop, each frame warm-started.
- **dexskill batched**: ``Retargeter.match`` on all 10,000 at once, cold (from q_pref).
- **dexskill batched streams**: ``Retargeter.match(..., stream_lengths=...)`` on all 10,000
  at once, each frame warm-started from its stream's last answer (as single-frame), the 10
  streams over the cores.
- **dexskill batched, least squares**: the same with the objective before its Huber loss
  (``RetargetWeights(huber_m=0, posture=0.01)``), beside it in the same run.
- **dex-retargeting**: ``VectorOptimizer.retarget`` (NLopt SLSQP, Pinocchio, torch loss) per
  frame, warm-started from its last answer, on the same 7 vectors, scaling 1 (the targets are
  already scaled), its defaults (Huber δ 0.02 m, norm_delta 4e-3), no low-pass filter. The
  wheel ships no URDF and dex-urdf is not on PyPI, so the Allegro's URDF is written here from
  ``dexskill.hands.allegro``'s numbers (the ROS URDF v4), tip links at the same tip centres.

Error, for each method through the same function (``vector_error_m``, our FK): per pose the
mean of ‖v_robot − s v_human‖ over the 7 vectors; mean and p95 over poses.

    pip install -e '.[dev,bench]' -c requirements/bench-lock.txt
    python bench/bench_retarget.py [--poses 10000] [--out out/bench_retarget.json]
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

import numpy as np
from scipy.spatial.transform import Rotation

from dexskill.hands.allegro import (
    BASE_POS_PALM,
    BASE_ROT_PALM,
    JOINT_AXES,
    JOINT_OFFSETS,
    LOWER_LIMITS,
    TIP_CENTRE_DISTAL,
    UPPER_LIMITS,
)
from dexskill.hands.human import UserProfile
from dexskill.hands.retarget import Retargeter, RetargetWeights, allegro_tips, vector_error_m

HAND_LENGTHS_M = np.linspace(0.16, 0.22, 10)
RATE_HZ = 100.0
KEY_PERIOD_S = 0.5
THETA_RANGE_DEG = np.array([[0.0, 0.0, 0.0], [80.0, 90.0, 70.0]])
ABDUCTION_RANGE_RAD = (-0.3, 0.3)
REPEATS = 5
"""Timed runs of each dexskill path (dex-retargeting, about 100 times slower, runs once)."""
TIP_LINKS = ("link_3.0_tip", "link_7.0_tip", "link_11.0_tip", "link_15.0_tip")


def streams(n_poses: int, rng: np.random.Generator) -> list[tuple[UserProfile, np.ndarray]]:
    """One smooth stream per user, n_poses in all: (user, poses (n, 10))."""
    per_user = n_poses // len(HAND_LENGTHS_M)
    out = []
    for k, length in enumerate(HAND_LENGTHS_M):
        n_keys = int(np.ceil(per_user / RATE_HZ / KEY_PERIOD_S)) + 2
        lo, hi = np.deg2rad(THETA_RANGE_DEG)
        keys = np.concatenate(
            [
                rng.uniform(np.tile(lo, 3), np.tile(hi, 3), (n_keys, 9)),
                rng.uniform(*ABDUCTION_RANGE_RAD, (n_keys, 1)),
            ],
            axis=1,
        )
        t = np.arange(per_user) / RATE_HZ / KEY_PERIOD_S
        i = t.astype(int)
        blend = (0.5 - 0.5 * np.cos(np.pi * (t - i)))[:, None]
        out.append(
            (UserProfile(f"user{k}", hand_length_m=float(length)), keys[i] + blend * (keys[i + 1] - keys[i]))
        )
    return out


def _numbers(values: Any) -> str:
    return " ".join(repr(float(v)) for v in np.atleast_1d(values))


def allegro_urdf() -> str:
    """The right Allegro as a URDF from dexskill's numbers, with dex-urdf's link and joint names."""
    lines = ['<robot name="allegro_hand_right">', '<link name="wrist"/>']
    for f in range(4):
        parent = "wrist"
        for j in range(4):
            k = 4 * f + j
            if j == 0:
                xyz, rpy = BASE_POS_PALM[f], Rotation.from_matrix(BASE_ROT_PALM[f]).as_euler("xyz")
            else:
                xyz, rpy = JOINT_OFFSETS[f, j], np.zeros(3)
            lines += [
                f'<link name="link_{k}.0"/>',
                f'<joint name="joint_{k}.0" type="revolute">',
                f'<parent link="{parent}"/><child link="link_{k}.0"/>',
                f'<origin xyz="{_numbers(xyz)}" rpy="{_numbers(rpy)}"/>',
                f'<axis xyz="{_numbers(JOINT_AXES[f, j])}"/>',
                f'<limit lower="{_numbers(LOWER_LIMITS[k])}" upper="{_numbers(UPPER_LIMITS[k])}" effort="1" '
                'velocity="1"/></joint>',
            ]
            parent = f"link_{k}.0"
        tip = TIP_LINKS[f]
        lines += [
            f'<link name="{tip}"/>',
            f'<joint name="{tip}_joint" type="fixed"><parent link="{parent}"/><child link="{tip}"/>'
            f'<origin xyz="{_numbers(TIP_CENTRE_DISTAL[f])}" rpy="0 0 0"/></joint>',
        ]
    return "\n".join([*lines, "</robot>"])


def dex_optimizer(urdf_path: Path) -> Any:
    """dex-retargeting's VectorOptimizer on the same 7 vectors as ours, in our joint order."""
    from dex_retargeting.optimizer import VectorOptimizer
    from dex_retargeting.robot_wrapper import RobotWrapper

    robot = RobotWrapper(str(urdf_path))
    joints = [f"joint_{k}.0" for k in range(16)]
    origins = ["wrist"] * 4 + [TIP_LINKS[3]] * 3
    tasks = [*TIP_LINKS, *TIP_LINKS[:3]]
    opt = VectorOptimizer(robot, joints, origins, tasks, np.zeros((2, 7), dtype=int), scaling=1.0)
    opt.set_joint_limit(np.stack([LOWER_LIMITS, UPPER_LIMITS], axis=1))  # its own 1e-3 rad margin
    # Check the two kinematics agree (joint order, frames) before comparing answers.
    q = np.random.default_rng(0).uniform(LOWER_LIMITS, UPPER_LIMITS)
    # Pinocchio orders the joints its own way: map by name (dex-retargeting's FAQ).
    q_pin = np.zeros(robot.dof)
    q_pin[[robot.dof_joint_names.index(name) for name in joints]] = q
    robot.compute_forward_kinematics(q_pin)
    theirs = np.array([robot.get_link_pose(robot.get_link_index(t))[:3, 3] for t in TIP_LINKS])
    ours = allegro_tips(q[None])[0][0]
    assert np.abs(theirs - ours).max() < 1e-9, "the URDF and dexskill's FK disagree"
    return opt


def summary(name: str, seconds: list[float], q: np.ndarray, targets: np.ndarray) -> dict[str, Any]:
    """Speed from the fastest of the timed runs, and the error of the answers."""
    err_mm = vector_error_m(q, targets) * 1e3
    inside = bool(np.all(q >= LOWER_LIMITS - 1e-9) and np.all(q <= UPPER_LIMITS + 1e-9))
    return {
        "method": name,
        "seconds": seconds,
        "poses_per_s": len(q) / min(seconds),
        "poses_per_s_median": len(q) / float(np.median(seconds)),
        "error_mean_mm": float(err_mm.mean()),
        "error_p95_mm": float(np.percentile(err_mm, 95)),
        "within_limits": inside,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=10_000)
    parser.add_argument("--out", type=Path, default=Path("out/bench_retarget.json"))
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    users = streams(args.poses, rng)
    retargeters = [Retargeter(user) for user, _ in users]
    least_squares = Retargeter(users[0][0], weights=RetargetWeights(huber_m=0.0, posture=0.01))
    targets = np.concatenate([rt.targets(p) for rt, (_, p) in zip(retargeters, users, strict=True)])
    q_pref = np.concatenate([rt.preferred(p) for rt, (_, p) in zip(retargeters, users, strict=True)])
    # Compile (numba caches on disk) and warm up outside the timings.
    retargeters[0].step(users[0][1][0])
    retargeters[0].match(targets[:4], q_pref[:4])
    least_squares.match(targets[:4], q_pref[:4])

    # The machine is shared: the fastest of a few repeats is the least disturbed one. CPU
    # time (all threads) is kept too: poses per CPU-second is what a core does undisturbed.
    lengths = [len(poses) for _, poses in users]
    retargeters[0].match(targets[:4], q_pref[:4], stream_lengths=[2, 2])
    wall: dict[str, list[float]] = {"single": [], "batch": [], "ls": [], "streams": []}
    cpu: dict[str, list[float]] = {key: [] for key in wall}

    def timed(key: str, run: Any) -> Any:
        started, cpu_started = time.perf_counter(), time.process_time()
        out = run()
        wall[key].append(time.perf_counter() - started)
        cpu[key].append(time.process_time() - cpu_started)
        return out

    def single_frames() -> list[np.ndarray]:
        out = []
        for rt, (_, poses) in zip(retargeters, users, strict=True):
            q_last = None
            for pose in poses:
                q_last = rt.step(pose, q_last).q_rad
                out.append(q_last)
        return out

    for _ in range(REPEATS):
        q_single = timed("single", single_frames)
        batch = timed("batch", lambda: retargeters[0].match(targets, q_pref))
        batch_ls = timed("ls", lambda: least_squares.match(targets, q_pref))
        batch_streams = timed(
            "streams", lambda: retargeters[0].match(targets, q_pref, stream_lengths=lengths)
        )
    single_s, batch_s, ls_s, streams_s = wall["single"], wall["batch"], wall["ls"], wall["streams"]
    single = summary("dexskill single-frame (warm)", single_s, np.array(q_single), targets)
    batched = summary("dexskill batched (cold)", batch_s, batch.q_rad, targets)
    batched["iterations_mean"] = float(batch.iterations.mean())
    batched_ls = summary("dexskill batched least squares (cold)", ls_s, batch_ls.q_rad, targets)
    batched_ls["iterations_mean"] = float(batch_ls.iterations.mean())
    batched_streams = summary("dexskill batched streams (warm)", streams_s, batch_streams.q_rad, targets)
    batched_streams["iterations_mean"] = float(batch_streams.iterations.mean())
    rows = {"single": single, "batch": batched, "ls": batched_ls, "streams": batched_streams}
    for key, row in rows.items():
        row["cpu_seconds"] = cpu[key]
        row["poses_per_cpu_s"] = len(targets) / min(cpu[key])

    with tempfile.TemporaryDirectory() as tmp:
        urdf = Path(tmp) / "allegro_hand_right.urdf"
        urdf.write_text(allegro_urdf())
        opt = dex_optimizer(urdf)
        empty = np.zeros(0)
        start = time.perf_counter()
        q_dex, offset = [], 0
        for _, poses in users:
            q_last = (LOWER_LIMITS + UPPER_LIMITS) / 2
            for i in range(len(poses)):
                # As its SeqRetargeting does: the float32 answer, clipped, starts the next frame.
                q_out = opt.retarget(targets[offset + i], empty, q_last)
                q_last = np.clip(q_out.astype(float), LOWER_LIMITS, UPPER_LIMITS)
                q_dex.append(q_last)
            offset += len(poses)
        dex = summary(
            "dex-retargeting 0.5.0 vector (warm)", [time.perf_counter() - start], np.array(q_dex), targets
        )

    results = [single, batched, batched_streams, batched_ls, dex]
    for r in results:
        r["speed_vs_dex_retargeting"] = r["poses_per_s"] / dex["poses_per_s"]
    report = {
        "poses": len(targets),
        "machine": platform.processor() or platform.machine(),
        "load_average": os.getloadavg(),
        "results": results,
    }
    for r in results:
        print(
            f"{r['method']:38s} {r['poses_per_s']:8.0f} poses/s (median {r['poses_per_s_median']:6.0f})  "
            f"{r['speed_vs_dex_retargeting']:6.1f}×  "
            f"error mean {r['error_mean_mm']:.2f} mm  p95 {r['error_p95_mm']:.2f} mm  "
            f"limits {r['within_limits']}"
            + (f"  {r['poses_per_cpu_s']:6.0f} poses per CPU-s" if "poses_per_cpu_s" in r else "")
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
