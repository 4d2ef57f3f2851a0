"""The numpy reference of the per-period work that :mod:`dexskill.sim.fast_path` runs compiled.

`World` takes this path with ``WorldConfig(compiled=False)``; the two give the
same tactile counts and recorded rows, which the kernel tests check.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from dexskill.devices.tactile import TactileFrame, quantise
from dexskill.hands.allegro import N_JOINTS, PAD_RADIUS_M, pad_surface
from dexskill.sim.tactile_synthesis import TactileSynthesizer


def tactile_counts(
    synth: TactileSynthesizer,
    T_pads: np.ndarray,
    T_world_object: np.ndarray,
    sensed_n: np.ndarray,
    noise_std_n: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """The four pads' WTS-FT counts (4, ROWS, COLUMNS) uint16.

    Args:
        synth: the object's tactile synthesis.
        T_pads: pad frames in the palm frame. (4, 4, 4)
        T_world_object: the object frame in the palm frame. (4, 4)
        sensed_n: normal force [N] on each pad's sensing area. (4,)
        noise_std_n: standard deviation [N] of the noise added to each texel; 0: none.
        rng: draws the noise.

    Returns:
        The counts (4, ROWS, COLUMNS) uint16.
    """
    # The synthesis finds the object's pieces the pads reach by itself.
    forces = synth.texel_forces(T_pads, T_world_object, sensed_n)
    if noise_std_n > 0:
        forces += rng.normal(0.0, noise_std_n, size=forces.shape)
    return quantise(forces)


def step_fields(
    data: Any,
    q_target: np.ndarray,
    counts: np.ndarray,
    frames: Sequence[TactileFrame],
    T_pads: np.ndarray,
    object_state: tuple[np.ndarray, np.ndarray, np.ndarray] | None,
    truth: tuple[np.ndarray, np.ndarray],
) -> dict[str, Any]:
    """One control step's recorded fields by name (`dexskill.sim.step_schema.STEP_FIELDS`).

    Args:
        data: the world's ``mujoco.MjData``.
        q_target: the servo targets [rad]. (16,)
        counts: the pads' counts. (4, ROWS, COLUMNS)
        frames: the pads' tactile frames, hand order.
        T_pads: pad frames in the palm frame. (4, 4, 4)
        object_state: the object's position [m] (3,), orientation (w, x, y, z) (4,) and
            velocity (6,); None for the hand alone.
        truth: the pads' true contacts, as `dexskill.sim.ground_truth.pad_force_sums` gives
            them: total normal force [N] (4,) and force-weighted point, world frame [m] (4, 3),
            NaN where a pad carries nothing.

    Returns:
        Each field's value by name; arrays may be views of the simulator's buffers (the
        recorder copies them).
    """
    points = np.full((4, 3), np.nan)
    forces = np.zeros(4)
    contacts = [(i, c) for i, c in enumerate(f.contact() for f in frames) if c is not None]
    if contacts:
        # All barycentres onto the rounded fingertip at once, then each into the palm frame.
        surface, _normals = pad_surface(np.stack([c.point_pad for _, c in contacts]))
        for (i, contact), point in zip(contacts, surface, strict=True):
            points[i] = T_pads[i, :3, :3] @ point + T_pads[i, :3, 3]
            forces[i] = contact.force_n
    truth_n, truth_points = truth
    # The normal is the point seen from the fingertip sphere's centre, below the pad site.
    centres = T_pads[:, :3, 3] - PAD_RADIUS_M * T_pads[:, :3, 2]
    normals = np.full((4, 3), np.nan)
    loaded = truth_n > 0
    offsets = truth_points[loaded] - centres[loaded]
    normals[loaded] = offsets / np.linalg.norm(offsets, axis=1, keepdims=True)
    if object_state is not None:
        pos, quat, vel = object_state
    else:
        pos, quat, vel = np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(6)
    d = data
    return {
        "t_s": float(d.time),
        "q_cmd": q_target,
        "q": d.qpos[:N_JOINTS],
        "qd": d.qvel[:N_JOINTS],
        "tau": d.qfrc_actuator[:N_JOINTS],
        "tactile_counts": counts,
        "contact_point_palm": points,
        "contact_force_n": forces,
        "truth_point_world": truth_points,
        "truth_normal_world": normals,
        "truth_force_n": truth_n,
        "object_pos": pos,
        "object_quat": quat,
        "object_vel": vel,
    }
