"""A recorded episode as MCAP for ROS 2 and Foxglove (docs/recording.md, "Open a run in Foxglove").

One message per step on each channel, ROS 2 message definitions in CDR
(mcap-ros2-support), log time = the step's ``t_s``:

- ``/joint_states`` and ``/joint_commands``: ``sensor_msgs/msg/JointState``
  (q, q̇, τ; q_cmd), joints ``joint_0.0`` … ``joint_15.0`` as the ROS driver names them;
- ``/tactile/<finger>``: ``wts_driver/msg/Frame``, the ROS WTS driver's message;
- ``/contact_wrench/<finger>``: ``geometry_msgs/msg/WrenchStamped``, the true
  contact force on the pad and its moment about the palm origin, in ``palm``;
- ``/tf``: ``tf2_msgs/msg/TFMessage``, ``palm`` → ``object``.

The episode's attributes go into a metadata record named ``dexskill``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from mcap_ros2.writer import Writer

from dexskill.core.io import atomic_write, output_file
from dexskill.devices.tactile import COLUMNS, FULL_SCALE_COUNTS, ROWS, TEXEL_PITCH_M
from dexskill.hands.allegro import FINGERS, N_JOINTS
from dexskill.sim.recording_reader import load_episode

_SEP = "=" * 80 + "\n"
_TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
_HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
_VECTOR = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
_DEPS = _SEP + _HEADER + _SEP + _TIME

JOINT_STATE = (
    "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n"
    + _DEPS
)
WTS_FRAME = (
    "std_msgs/Header header\nuint16 rows\nuint16 cols\nfloat32 cell_width\nfloat32 cell_height\n"
    "uint16 full_scale_output\nuint16[] data\n" + _DEPS
)
WRENCH_STAMPED = (
    "std_msgs/Header header\ngeometry_msgs/Wrench wrench\n"
    + _DEPS
    + _SEP
    + "MSG: geometry_msgs/Wrench\ngeometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque\n"
    + _SEP
    + _VECTOR
)
TF_MESSAGE = (
    "geometry_msgs/TransformStamped[] transforms\n"
    + _SEP
    + "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\n"
    + "geometry_msgs/Transform transform\n"
    + _DEPS
    + _SEP
    + "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n"
    + _SEP
    + _VECTOR
    + _SEP
    + "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
)
JOINT_NAMES = tuple(f"joint_{j}.0" for j in range(N_JOINTS))
"""The ROS driver's joint names, index 0–3, middle 4–7, ring 8–11, thumb 12–15."""
PALM_FRAME = "palm"
OBJECT_FRAME = "object"


@dataclass(frozen=True)
class McapExport:
    """What was written: the file, the episode and each channel's message count."""

    path: Path
    episode: str
    messages: dict[str, int]

    def to_json(self) -> dict[str, Any]:
        """The export as JSON.

        Returns:
            ``{"path", "episode", "messages": {channel: count}}``.
        """
        return {"path": str(self.path), "episode": self.episode, "messages": dict(self.messages)}


def _stamp(t_s: float) -> dict[str, int]:
    ns = round(t_s * 1e9)
    return {"sec": ns // 10**9, "nanosec": ns % 10**9}


def _vector(v: np.ndarray) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def export_mcap(recording: str | Path, out: str | Path, *, episode: str | None = None) -> McapExport:
    """Write one episode of a recording as MCAP.

    Args:
        recording: the HDF5 recording (``dexskill rotate --out`` writes ``recording.h5``).
        out: the MCAP file to write (replaced atomically).
        episode: the episode's name; the first when None.

    Returns:
        The file and each channel's message count.

    Raises:
        StoreError: the recording cannot be read or lacks the episode.
        ConfigError: ``out`` cannot be written, or is the recording itself.
    """
    out_path = output_file(out, what="MCAP file", reads={"recording": recording})
    ep = load_episode(recording, episode)
    counts: dict[str, int] = {}
    with atomic_write(out_path, what="MCAP file") as tmp, tmp.open("wb") as f:
        writer = Writer(f)
        joint_state = writer.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        frame = writer.register_msgdef("wts_driver/msg/Frame", WTS_FRAME)
        wrench = writer.register_msgdef("geometry_msgs/msg/WrenchStamped", WRENCH_STAMPED)
        tf = writer.register_msgdef("tf2_msgs/msg/TFMessage", TF_MESSAGE)

        def put(topic: str, schema: Any, message: dict[str, Any], t_s: float, seq: int) -> None:
            ns = round(t_s * 1e9)
            writer.write_message(topic, schema, message, log_time=ns, publish_time=ns, sequence=seq)
            counts[topic] = counts.get(topic, 0) + 1

        names = list(JOINT_NAMES)
        for i in range(ep.n_steps):
            t = float(ep.t_s[i])
            header = {"stamp": _stamp(t), "frame_id": PALM_FRAME}
            put(
                "/joint_states",
                joint_state,
                {
                    "header": header,
                    "name": names,
                    "position": ep.q[i].tolist(),
                    "velocity": ep.qd[i].tolist(),
                    "effort": ep.tau[i].tolist(),
                },
                t,
                i,
            )
            put(
                "/joint_commands",
                joint_state,
                {
                    "header": header,
                    "name": names,
                    "position": ep.q_cmd[i].tolist(),
                    "velocity": [],
                    "effort": [],
                },
                t,
                i,
            )
            for finger in FINGERS:
                pad = finger.value
                put(
                    f"/tactile/{finger.label}",
                    frame,
                    {
                        "header": header,
                        "rows": ROWS,
                        "cols": COLUMNS,
                        "cell_width": TEXEL_PITCH_M,
                        "cell_height": TEXEL_PITCH_M,
                        "full_scale_output": FULL_SCALE_COUNTS,
                        "data": ep.tactile_counts[i, pad].reshape(-1).astype(int).tolist(),
                    },
                    t,
                    i,
                )
                force = contact_force_palm(ep.truth_normal_world[i, pad], float(ep.truth_force_n[i, pad]))
                point = ep.truth_point_world[i, pad]
                torque = np.cross(point, force) if np.all(np.isfinite(point)) else np.zeros(3)
                put(
                    f"/contact_wrench/{finger.label}",
                    wrench,
                    {"header": header, "wrench": {"force": _vector(force), "torque": _vector(torque)}},
                    t,
                    i,
                )
            pos, quat = ep.object_pos[i], ep.object_quat[i]
            transform = {
                "translation": _vector(pos),
                "rotation": {
                    "x": float(quat[1]),
                    "y": float(quat[2]),
                    "z": float(quat[3]),
                    "w": float(quat[0]),
                },
            }
            put(
                "/tf",
                tf,
                {"transforms": [{"header": header, "child_frame_id": OBJECT_FRAME, "transform": transform}]},
                t,
                i,
            )
        writer.add_metadata("dexskill", {k: str(v) for k, v in {"episode": ep.name, **ep.attrs}.items()})
        writer.finish()
    return McapExport(out_path, ep.name, counts)


def contact_force_palm(normal: np.ndarray, force_n: float) -> np.ndarray:
    """A pad's true contact force in the palm frame [N]: normal times magnitude, zero without contact.

    Args:
        normal: the contact normal (3,), NaN where there is none.
        force_n: the normal force [N].

    Returns:
        The force (3,).
    """
    if not (np.all(np.isfinite(normal)) and np.isfinite(force_n)):
        return np.zeros(3)
    return np.asarray(normal, dtype=float) * force_n
