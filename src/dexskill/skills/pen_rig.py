"""The pen of seed 000 §4.2 demonstrated in MuJoCo by four scripted fingertips: extraction's ground truth.

Four fingertip spheres, each on two servoed slide joints, squeeze a pen of radius r (fingers 1
and 4 from above, 2 and 3 from below, as :class:`~dexskill.experiments.pen.PenScenario`
places them) and slide along it one after another at α. The pen is a free body in the
fingers' plane (x, y and the turn about z); gravity is −y. What MuJoCo's contacts do is
recorded as a :class:`~dexskill.skills.demonstration.Demonstration`. Friction uses elliptic
cones at impratio 100: at 10 the squeezed pen creeps about 1.4 mm over the script.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from dexskill.core.config import as_float
from dexskill.experiments.pen import N_FINGERS, PenScenario
from dexskill.skills.demonstration import Demonstration

FINGER_NAMES = ("index", "middle", "ring", "thumb")
"""The names the rig's fingers 1–4 go by in the demonstration."""


@dataclass(frozen=True)
class PenRig:
    """The rig's settings.

    Attributes:
        tip_radius_m: the fingertips' sphere radius [m].
        squeeze_m: how far each fingertip's target lies inside the pen [m]; with
            ``stiffness_n_m`` it sets the squeeze.
        stiffness_n_m: the fingertip servos' stiffness [N/m].
        record_period_s: the demonstration's sample period [s].
        settle_s: time to settle the squeeze before the script starts [s] (not recorded).
    """

    tip_radius_m: float = 0.008
    squeeze_m: float = 0.0012
    stiffness_n_m: float = 8000.0
    record_period_s: float = 0.003
    settle_s: float = 0.5

    def __post_init__(self) -> None:
        for name, low, high, unit in (
            ("tip_radius_m", 1e-3, 0.05, "m"),
            ("squeeze_m", 0.0, 0.02, "m"),
            ("stiffness_n_m", 1.0, 1e5, "N/m"),
            ("record_period_s", 1e-3, 0.1, "s"),
            ("settle_s", 0.0, 10.0, "s"),
        ):
            object.__setattr__(
                self,
                name,
                as_float(getattr(self, name), f"pen rig {name}", minimum=low, maximum=high, unit=unit),
            )


def _side(i: int) -> tuple[float, float]:
    """Finger i's (side of the pen along y: +1 above, −1 below; sign of its x)."""
    return ((1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0), (1.0, 1.0))[i]


def pen_rig_mjcf(scenario: PenScenario, rig: PenRig) -> str:
    """The rig's MJCF: the pen in the plane and four servoed fingertips.

    Args:
        scenario: the pen (radius, length, weight, friction, finger distances).
        rig: the rig's settings.

    Returns:
        The model's XML.
    """
    mass = scenario.weight_n / 9.81
    half = scenario.length_m / 2
    r = scenario.radius_m
    fingers = []
    actuators = []
    for i in range(N_FINGERS):
        name = f"f{i + 1}"
        fingers.append(
            f'    <body name="{name}" pos="0 0 0">\n'
            f'      <joint name="{name}_x" type="slide" axis="1 0 0" range="-1 1" damping="5"/>\n'
            f'      <joint name="{name}_y" type="slide" axis="0 1 0" range="-1 1" damping="5"/>\n'
            f'      <geom name="{name}_tip" type="sphere" size="{rig.tip_radius_m}" mass="0.01" '
            f'friction="{scenario.mu} 0.001 0.0001" rgba="0.9 0.7 0.6 1"/>\n'
            f"    </body>"
        )
        for axis in ("x", "y"):
            actuators.append(
                f'    <position name="{name}_{axis}" joint="{name}_{axis}" kp="{rig.stiffness_n_m}" '
                f'ctrlrange="-1 1" ctrllimited="true"/>'
            )
    return (
        '<mujoco model="pen rig">\n'
        '  <option timestep="0.001" gravity="0 -9.81 0" cone="elliptic" impratio="100" '
        'noslip_iterations="3"/>\n'
        "  <worldbody>\n"
        '    <body name="pen" pos="0 0 0">\n'
        '      <joint name="pen_x" type="slide" axis="1 0 0"/>\n'
        '      <joint name="pen_y" type="slide" axis="0 1 0"/>\n'
        '      <joint name="pen_turn" type="hinge" axis="0 0 1"/>\n'
        f'      <geom name="pen" type="cylinder" fromto="{-half} 0 0 {half} 0 0" size="{r}" mass="{mass}" '
        f'friction="{scenario.mu} 0.001 0.0001" rgba="0.2 0.3 0.8 1"/>\n'
        "    </body>\n" + "\n".join(fingers) + "\n  </worldbody>\n"
        "  <actuator>\n" + "\n".join(actuators) + "\n  </actuator>\n</mujoco>\n"
    )


def demonstrate_pen(scenario: PenScenario | None = None, rig: PenRig | None = None) -> Demonstration:
    """Run the pen's sliding script on the rig and record what its contacts do.

    Each fingertip's target follows φ_i(t) of the scenario (eq. 15) along the pen, measured
    from the pen's centre wherever it has moved, and presses ``squeeze_m`` into it across;
    the pen is held by nothing but the fingers.

    Args:
        scenario: the pen and its sliding schedule; the paper's defaults when None.
        rig: the rig's settings; the defaults when None.

    Returns:
        The demonstration: the pen's pose, each fingertip's contact point, inward normal,
        normal force and pose, every ``record_period_s`` from the script's start.
    """
    sc = scenario or PenScenario()
    rig = rig or PenRig()
    model = mujoco.MjModel.from_xml_string(pen_rig_mjcf(sc, rig))
    data = mujoco.MjData(model)
    pen_body = model.body("pen").id
    pen_geom = model.geom("pen").id
    tips = [model.geom(f"f{i + 1}_tip").id for i in range(N_FINGERS)]
    tip_bodies = [model.body(f"f{i + 1}").id for i in range(N_FINGERS)]
    signs = np.array([_side(i) for i in range(N_FINGERS)])
    y_target = signs[:, 0] * (sc.radius_m + rig.tip_radius_m - rig.squeeze_m)
    y_start = signs[:, 0] * (sc.radius_m + rig.tip_radius_m + 0.002)
    for i in range(N_FINGERS):
        data.qpos[model.joint(f"f{i + 1}_x").qposadr[0]] = signs[i, 1] * sc.l_m[i]
        data.qpos[model.joint(f"f{i + 1}_y").qposadr[0]] = y_start[i]

    def command(t_s: float, y: np.ndarray) -> None:
        x = signs[:, 1] * sc.phi(np.array([max(t_s, 0.0)]))[0]
        for i in range(N_FINGERS):
            data.ctrl[2 * i] = x[i]
            data.ctrl[2 * i + 1] = y[i]

    # Settle: close onto the pen, squeezing, while the pen is free to find its place.
    settle_steps = round(rig.settle_s / model.opt.timestep)
    for k in range(settle_steps):
        w = min(1.0, 2.0 * k / max(settle_steps, 1))
        command(0.0, (1 - w) * y_start + w * y_target)
        mujoco.mj_step(model, data)
    every = max(1, round(rig.record_period_s / model.opt.timestep))
    n = int(np.floor(sc.duration_s / (every * model.opt.timestep) + 1e-9)) + 1
    t = np.arange(n) * every * model.opt.timestep
    pen_pos = np.zeros((n, 3))
    pen_quat = np.zeros((n, 4))
    points = np.full((n, N_FINGERS, 3), np.nan)
    normals = np.full((n, N_FINGERS, 3), np.nan)
    forces = np.zeros((n, N_FINGERS))
    T_tip = np.zeros((n, N_FINGERS, 4, 4))
    wrench = np.zeros(6)
    start = data.time
    for s in range(n):
        while data.time - start < t[s] - 1e-9:
            command(data.time - start, y_target)
            mujoco.mj_step(model, data)
        pen_pos[s] = data.xpos[pen_body]
        pen_quat[s] = data.xquat[pen_body]
        for i, body in enumerate(tip_bodies):
            T_tip[s, i, :3, :3] = data.xmat[body].reshape(3, 3)
            T_tip[s, i, :3, 3] = data.xpos[body]
            T_tip[s, i, 3, 3] = 1.0
        weighted = np.zeros((N_FINGERS, 3))
        for c in range(data.ncon):
            contact = data.contact[c]
            pair = {int(contact.geom1), int(contact.geom2)}
            if pen_geom not in pair:
                continue
            other = (pair - {pen_geom}).pop()
            if other not in tips:
                continue
            i = tips.index(other)
            mujoco.mj_contactForce(model, data, c, wrench)
            f_n = max(float(wrench[0]), 0.0)
            # The frame's first axis points from geom1 to geom2; inward is towards the pen.
            axis = np.array(contact.frame[:3])
            inward = axis if int(contact.geom2) == pen_geom else -axis
            forces[s, i] += f_n
            # MuJoCo's point lies midway through the overlap; the pen's own surface is half
            # the overlap (dist < 0) back out along the normal.
            weighted[i] += f_n * (np.array(contact.pos) + 0.5 * float(contact.dist) * inward)
            normals[s, i] = inward
        touching = forces[s] > 0
        points[s, touching] = weighted[touching] / forces[s, touching, None]
        normals[s, ~touching] = np.nan
    return Demonstration(
        t_s=t,
        object_pos_world=pen_pos,
        object_quat_world=pen_quat,
        fingers=FINGER_NAMES,
        points_world=points,
        normals_world=normals,
        normal_force_n=forces,
        T_world_tip=T_tip,
        mass_kg=float(model.body_mass[pen_body]),
        mu=sc.mu,
        gravity_world=np.array(model.opt.gravity, dtype=float),
        provenance={"source": "pen rig", "object": "pen", "hand": "scripted four-finger rig"},
    )
