"""Demonstrations with known answers, built from kinematics alone (no simulator).

Each returns a :class:`Demonstration` whose contacts, states and phases are known by
construction, for testing extraction against ground truth.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from dexskill.experiments.pen import PenScenario
from dexskill.skills.demonstration import Demonstration
from dexskill.skills.phases import RestSource

G = 9.81


def _poses(R: np.ndarray, x: np.ndarray) -> np.ndarray:
    T = np.zeros((*R.shape[:-2], 4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = x
    T[..., 3, 3] = 1.0
    return T


def pen_demo(
    scenario: PenScenario | None = None,
    *,
    dt_s: float = 0.003,
    R_world_pen: np.ndarray | None = None,
    x_world_pen: np.ndarray | None = None,
    noise_m: float = 0.0,
    rng: np.random.Generator | None = None,
) -> Demonstration:
    """The pen of seed 000 §4.2, held still at a pose while its fingers slide in turn.

    Each fingertip's frame sits at its contact and moves with it, so a sliding finger's
    contact is fixed on the finger and moves over the pen.
    """
    sc = scenario or PenScenario()
    R = np.eye(3) if R_world_pen is None else R_world_pen
    x = np.zeros(3) if x_world_pen is None else x_world_pen
    t = np.arange(0.0, sc.duration_s + 1e-9, dt_s)
    p_pen = sc.positions(t)
    if noise_m:
        p_pen = p_pen + (rng or np.random.default_rng(0)).normal(0.0, noise_m, p_pen.shape)
    p_world = p_pen @ R.T + x
    n_world = np.broadcast_to(sc.normals() @ R.T, p_world.shape).copy()
    tips = _poses(np.broadcast_to(R, (*p_world.shape[:2], 3, 3)), p_world)
    return Demonstration(
        t_s=t,
        object_pos_world=np.tile(x, (len(t), 1)),
        object_quat_world=np.tile(Rotation.from_matrix(R).as_quat(scalar_first=True), (len(t), 1)),
        fingers=("index", "middle", "ring", "thumb"),
        points_world=p_world,
        normals_world=n_world,
        normal_force_n=np.ones((len(t), 4)),
        T_world_tip=tips,
        mass_kg=sc.weight_n / G,
        mu=sc.mu,
        gravity_world=R @ np.array([0.0, -G, 0.0]),
    )


def turning_cylinder_demo(
    mode: str,
    *,
    radius_m: float = 0.03,
    tip_radius_m: float = 0.012,
    rate_rad_s: float = 0.5,
    duration_s: float = 2.0,
    dt_s: float = 0.003,
) -> Demonstration:
    """A cylinder turning about its axis (z) against one fingertip at +x, plus a still one at −x.

    ``mode`` says how the first fingertip meets the surface: ``rolling`` (it turns the
    other way, so the material points move together), ``sliding`` (it stays still, so the
    surface slips under it) or ``fixed`` (it turns with the cylinder as if glued).
    """
    t = np.arange(0.0, duration_s + 1e-9, dt_s)
    n = len(t)
    angle = rate_rad_s * t
    R_obj = Rotation.from_rotvec(np.outer(angle, [0.0, 0.0, 1.0]))
    contact = np.array([radius_m, 0.0, 0.0])
    centre = np.array([radius_m + tip_radius_m, 0.0, 0.0])
    if mode == "rolling":
        R_tip = Rotation.from_rotvec(np.outer(-angle * radius_m / tip_radius_m, [0.0, 0.0, 1.0]))
        p1 = np.tile(contact, (n, 1))
        x_tip = np.tile(centre, (n, 1))
    elif mode == "sliding":
        R_tip = Rotation.identity(n)
        p1 = np.tile(contact, (n, 1))
        x_tip = np.tile(centre, (n, 1))
    elif mode == "fixed":
        R_tip = R_obj
        p1 = R_obj.apply(contact)
        x_tip = R_obj.apply(centre)
    else:
        raise ValueError(mode)
    # The second finger holds still against the other side; it slides unless glued too.
    p2 = R_obj.apply(-contact) if mode == "fixed" else np.tile(-contact, (n, 1))
    R2 = R_obj if mode == "fixed" else Rotation.identity(n)
    x2 = R_obj.apply(-centre) if mode == "fixed" else np.tile(-centre, (n, 1))
    points = np.stack([p1, p2], axis=1)
    normals = np.stack([-p1, -p2], axis=1) / radius_m
    tips = np.stack([_poses(R_tip.as_matrix(), x_tip), _poses(R2.as_matrix(), x2)], axis=1)
    return Demonstration(
        t_s=t,
        object_pos_world=np.zeros((n, 3)),
        object_quat_world=R_obj.as_quat(scalar_first=True),
        fingers=("index", "thumb"),
        points_world=points,
        normals_world=normals,
        normal_force_n=np.ones((n, 2)),
        T_world_tip=tips,
        mass_kg=0.1,
        mu=0.8,
        gravity_world=np.array([0.0, 0.0, -G]),
    )


def shaken_box_demo(
    *, amplitude_m: float = 0.02, freq_hz: float = 1.0, duration_s: float = 2.0
) -> Demonstration:
    """A box held by three glued fingertips, shaken along world x: its inertial wrench is known."""
    dt = 0.003
    t = np.arange(0.0, duration_s + 1e-9, dt)
    w = 2 * np.pi * freq_hz
    x = np.zeros((len(t), 3))
    x[:, 0] = amplitude_m * np.sin(w * t)
    local = np.array([[0.03, 0.0, 0.0], [-0.03, 0.01, 0.0], [-0.03, -0.01, 0.0]])
    points = x[:, None, :] + local[None]
    normals = np.broadcast_to(-np.sign(local[:, :1]) * np.array([1.0, 0.0, 0.0]), points.shape).copy()
    tips = _poses(np.broadcast_to(np.eye(3), (*points.shape[:2], 3, 3)), points)
    return Demonstration(
        t_s=t,
        object_pos_world=x,
        object_quat_world=np.tile([1.0, 0.0, 0.0, 0.0], (len(t), 1)),
        fingers=("index", "middle", "thumb"),
        points_world=points,
        normals_world=normals,
        normal_force_n=np.ones((len(t), 3)),
        T_world_tip=tips,
        mass_kg=0.2,
        mu=1.0,
        gravity_world=np.array([0.0, 0.0, -G]),
    )


def resting_roller_demo(
    *,
    radius_m: float = 0.015,
    tip_radius_m: float = 0.01,
    pad_angle_deg: float = 40.0,
    palm_slip_m_s: float = 0.0,
    duration_s: float = 1.0,
    dt_s: float = 0.003,
    mass_kg: float = 0.1,
    mu: float = 0.6,
) -> Demonstration:
    """A roller (axis z) lying on a palm at −x, gravity along −x, two pads pressing on it from above.

    The pads touch at ±``pad_angle_deg`` from +x, so both push it down with gravity: they
    alone cannot hold it, and with the palm under it they need only f0. The roller moves
    across, along +y, at ``palm_slip_m_s`` with the pads, so that it slides over the still palm only
    (along its axis the palm's friction and the pads' would make a couple nothing balances).
    """
    t = np.arange(0.0, duration_s + 1e-9, dt_s)
    n = len(t)
    x_obj = np.outer(palm_slip_m_s * t, [0.0, 1.0, 0.0])
    angles = np.deg2rad([pad_angle_deg, -pad_angle_deg])
    directions = np.stack([np.cos(angles), np.sin(angles), np.zeros(2)], axis=1)
    points = x_obj[:, None, :] + radius_m * directions[None]
    normals = np.broadcast_to(-directions, (n, 2, 3)).copy()
    centres = x_obj[:, None, :] + (radius_m + tip_radius_m) * directions[None]
    tips = _poses(np.broadcast_to(np.eye(3), (n, 2, 3, 3)), centres)
    palm_point = x_obj + np.array([-radius_m, 0.0, 0.0])
    return Demonstration(
        t_s=t,
        object_pos_world=x_obj,
        object_quat_world=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
        fingers=("index", "thumb"),
        points_world=points,
        normals_world=normals,
        normal_force_n=np.ones((n, 2)),
        T_world_tip=tips,
        mass_kg=mass_kg,
        mu=mu,
        gravity_world=np.array([-G, 0.0, 0.0]),
        rest_sources=(RestSource.PALM,),
        rest_points_world=palm_point[:, None, :],
        rest_normals_world=np.tile([1.0, 0.0, 0.0], (n, 1, 1)),
        rest_depth_m=np.full((n, 1), 2e-4),
    )
