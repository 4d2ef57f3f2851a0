"""MJCF of the right Allegro hand with WTS-FT fingertips, generated from :mod:`dexskill.hands.allegro`.

The model is written from the same constants as the numpy kinematics, so the
two cannot drift apart (a test compares them over random poses): no hand
self-collision, primitive collision geoms, position actuators limited to
±0.7 N m, box inertias from the published masses. Bodies ``{finger}_link{j}``,
joints ``{finger}_j{j}``, actuators ``{finger}_a{j}``, sites ``{finger}_tip``
and ``{finger}_pad``, the pad geom ``{finger}_pad``; the palm body ``palm`` is
the world frame. docs/world.md gives each choice and what it avoids.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dexskill.hands.allegro import (
    BASE_POS_PALM,
    BASE_ROT_PALM,
    JOINT_AXES,
    JOINT_OFFSETS,
    LINK_COMS,
    LINK_MASSES,
    LOWER_LIMITS,
    PAD_CENTRE_DISTAL,
    PAD_RADIUS_M,
    R_DISTAL_PAD,
    TIP_CENTRE_DISTAL,
    UPPER_LIMITS,
    Finger,
)

HAND_CONTYPE = 1
HAND_CONAFFINITY = 2
LINK_RADIUS_M = 0.0095


@dataclass(frozen=True)
class ServoGains:
    """Joint servo parameters of the model (IsaacGym's identified values).

    ``kp`` [N m/rad] and ``kv`` [N m s/rad] act in MuJoCo's position actuators;
    HORA and Isaac Lab use 3.0 / 0.1 for the Allegro. ``max_torque_nm`` is the
    actuator force range.
    """

    kp: float = 3.0
    kv: float = 0.1
    damping: float = 0.02
    armature: float = 0.001
    max_torque_nm: float = 0.7


def mjcf_numbers(values: np.ndarray | list[float] | tuple[float, ...]) -> str:
    """Numbers as an MJCF attribute value, space-separated, 12 significant digits.

    Args:
        values: the numbers.

    Returns:
        The attribute text (``"0.1 0 -0.05"``).
    """
    return " ".join(f"{float(v):.12g}" for v in values)


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method), w ≥ 0.

    Args:
        R: the rotation, (3, 3).

    Returns:
        The quaternion (4,).
    """
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0, 0.0, 0.0, 0.0]
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    out = np.array(q)
    return out / np.linalg.norm(out) * (1 if out[0] >= 0 else -1)


def _box_inertia(mass: float, full: np.ndarray) -> np.ndarray:
    a, b, c = full
    return mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])


def _segment(finger: Finger, link: int) -> np.ndarray:
    """Vector from this link's joint to the next joint (or to the tip centre), link frame [m]."""
    i = finger.value
    return JOINT_OFFSETS[i, link + 1] if link < 3 else TIP_CENTRE_DISTAL[i]


def _link_xml(finger: Finger, link: int, indent: str, gains: ServoGains, gravcomp: bool) -> str:
    i = finger.value
    name = f"{finger.label}_link{link}"
    joint = 4 * i + link
    pos = BASE_POS_PALM[i] if link == 0 else JOINT_OFFSETS[i, link]
    quat = matrix_to_quat(BASE_ROT_PALM[i]) if link == 0 else np.array([1.0, 0, 0, 0])
    seg = _segment(finger, link)
    length = float(np.linalg.norm(seg))
    full = np.array([2 * LINK_RADIUS_M, 2 * LINK_RADIUS_M, max(length, 2 * LINK_RADIUS_M)])
    # Gravity compensation by MuJoCo (at every physics step, from the model's own masses): the
    # link's weight is cancelled through its joint's actuator, so it counts against the ±0.7 N m.
    comp_body, comp_joint = (' gravcomp="1"', ' actuatorgravcomp="true"') if gravcomp else ("", "")
    lines = [
        f'{indent}<body name="{name}" pos="{mjcf_numbers(pos)}" quat="{mjcf_numbers(quat)}"{comp_body}>',
        f'{indent}  <joint name="{finger.label}_j{link}" axis="{mjcf_numbers(JOINT_AXES[i, link])}" '
        f'range="{LOWER_LIMITS[joint]:.9g} {UPPER_LIMITS[joint]:.9g}"{comp_joint}/>',
        f'{indent}  <inertial pos="{mjcf_numbers(LINK_COMS[i, link])}" mass="{LINK_MASSES[i, link]:.9g}" '
        f'diaginertia="{mjcf_numbers(_box_inertia(LINK_MASSES[i, link], full))}"/>',
    ]
    # The distal link's capsule stops where the fingertip sphere takes over.
    end = seg if link < 3 else seg - np.array([0.0, 0.0, PAD_RADIUS_M])
    lines.append(
        f'{indent}  <geom name="{name}_col" type="capsule" size="{LINK_RADIUS_M}" '
        f'fromto="0 0 0 {mjcf_numbers(end)}" class="allegro_link"/>'
    )
    if link == 3:
        lines.extend(_fingertip_xml(finger, indent + "  "))
    else:
        lines.append(_link_xml(finger, link + 1, indent + "  ", gains, gravcomp))
    lines.append(f"{indent}</body>")
    return "\n".join(lines)


def _fingertip_xml(finger: Finger, indent: str) -> list[str]:
    """The WTS-FT fingertip: a sphere of the stock tip's size whose palmar side carries the pad."""
    i = finger.value
    label = finger.label
    pad_quat = matrix_to_quat(R_DISTAL_PAD)
    return [
        f'{indent}<geom name="{label}_pad" type="sphere" size="{PAD_RADIUS_M:.12g}" '
        f'pos="{mjcf_numbers(TIP_CENTRE_DISTAL[i])}" class="allegro_pad"/>',
        f'{indent}<site name="{label}_pad" pos="{mjcf_numbers(PAD_CENTRE_DISTAL[i])}" '
        f'quat="{mjcf_numbers(pad_quat)}" size="0.002" rgba="0 0.8 0.2 1"/>',
        f'{indent}<site name="{label}_tip" pos="{mjcf_numbers(TIP_CENTRE_DISTAL[i])}" '
        f'size="0.002" rgba="1 1 0 1"/>',
    ]


def hand_defaults_xml(
    gains: ServoGains = ServoGains(), *, name: str = "allegro", link_rgba: str = "0.15 0.15 0.17 1"
) -> str:
    """The ``<default>`` classes the hand bodies use: ``NAME``, ``NAME_link`` and ``NAME_pad``.

    Every hand the world holds (the Allegro, a user's own, the LEAP) shares the contact
    settings and the pads' colour; the class name and the links' colour are its own.

    Args:
        gains: the joint servo and damping parameters.
        name: the top class's name.
        link_rgba: the links' colour.

    Returns:
        The MJCF ``<default>`` element.
    """
    contact = (
        f'contype="{HAND_CONTYPE}" conaffinity="{HAND_CONAFFINITY}" condim="4" friction="1 0.005 0.0001" '
        'solref="0.004 1" solimp="0.95 0.99 0.001"'
    )
    return f"""  <default>
    <default class="{name}">
      <joint damping="{gains.damping:.9g}" armature="{gains.armature:.9g}" limited="true"/>
      <position kp="{gains.kp:.9g}" kv="{gains.kv:.9g}" forcelimited="true"
                forcerange="{-gains.max_torque_nm:.9g} {gains.max_torque_nm:.9g}" ctrllimited="false"/>
      <default class="{name}_link">
        <geom {contact} rgba="{link_rgba}"/>
      </default>
      <default class="{name}_pad">
        <geom {contact} rgba="0.85 0.85 0.8 1"/>
      </default>
    </default>
  </default>"""


def hand_body_xml(
    gains: ServoGains = ServoGains(), *, indent: str = "    ", gravity_compensation: bool = False
) -> str:
    """The palm body with the four fingers, for a ``<worldbody>``.

    Args:
        gains: the joint servo and damping parameters.
        indent: the indentation of the palm's ``<body>`` line.
        gravity_compensation: make MuJoCo cancel the links' weight through the
            joint actuators (body ``gravcomp`` with joint ``actuatorgravcomp``),
            as the Allegro's PID loop does.

    Returns:
        The MJCF ``<body>`` element.
    """
    lines = [
        f'{indent}<body name="palm" childclass="allegro">',
        f'{indent}  <geom name="palm_col" type="box" pos="-0.0093 0 -0.0475" size="0.0204 0.0565 0.0475" '
        f'class="allegro_link"/>',
    ]
    for finger in Finger:
        lines.append(_link_xml(finger, 0, indent + "  ", gains, gravity_compensation))
    lines.append(f"{indent}</body>")
    return "\n".join(lines)


def hand_actuators_xml(*, indent: str = "    ", default_class: str = "allegro") -> str:
    """One position actuator per joint slot, in joint order, for an ``<actuator>`` section.

    Both hands name their joints and actuators alike; only the default class differs.

    Args:
        indent: the indentation of each line.
        default_class: the MJCF default class holding the servo's gains (``allegro``, ``human``).

    Returns:
        The 16 MJCF ``<position>`` elements.
    """
    return "\n".join(
        f'{indent}<position name="{f.label}_a{j}" joint="{f.label}_j{j}" class="{default_class}"/>'
        for f in Finger
        for j in range(4)
    )


def hand_mjcf(gains: ServoGains = ServoGains()) -> str:
    """A standalone model of the hand alone, fixed at the world origin (palm frame = world frame).

    Args:
        gains: the joint servo and damping parameters.

    Returns:
        The MJCF document.
    """
    return f"""<mujoco model="allegro_right_wtsft">
  <!-- Generated by dexskill.hands.allegro_mjcf from the hand's published kinematics; do not edit by hand. -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="10"/>
{hand_defaults_xml(gains)}
  <worldbody>
{hand_body_xml(gains)}
  </worldbody>
  <actuator>
{hand_actuators_xml()}
  </actuator>
</mujoco>
"""
