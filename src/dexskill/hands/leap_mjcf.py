"""MJCF of the right LEAP Hand with WTS-FT-sized fingertips, generated from :mod:`dexskill.hands.leap`.

Laid out as the Allegro's model (:mod:`dexskill.hands.allegro_mjcf`): bodies
``{finger}_link{j}``, joints ``{finger}_j{j}``, actuators ``{finger}_a{j}``, sites
``{finger}_tip`` and ``{finger}_pad``, the pad geom ``{finger}_pad``, the palm ``palm``
= world frame, no hand self-collision, so the world, its kernels and the tactile layer
run on it unchanged. Link frames, ranges and masses from the URDF [L1]; inertials and
collision boxes from MuJoCo Menagerie [L3]; the fingertip is the Allegro's 12-mm
WTS-FT sphere (docs/world.md, "The LEAP hand").
"""

from __future__ import annotations

import numpy as np

from dexskill.hands.allegro import PAD_RADIUS_M, Finger
from dexskill.hands.allegro_mjcf import (
    ServoGains,
    hand_actuators_xml,
    hand_defaults_xml,
    matrix_to_quat,
    mjcf_numbers,
)
from dexskill.hands.leap import (
    EFFORT_LIMIT_NM,
    JOINT_AXIS_LINK,
    JOINT_POS_PARENT,
    JOINT_ROT_PARENT,
    LINK_MASSES_KG,
    LOWER_LIMITS,
    PAD_CENTRE_LINK,
    PALM_MASS_KG,
    R_LINK_PAD,
    R_PALM_URDF,
    TIP_CENTRE_LINK,
    UPPER_LIMITS,
)

LEAP_GAINS = ServoGains(kp=3.0, kv=0.1, damping=0.03, armature=0.001, max_torque_nm=EFFORT_LIMIT_NM)
"""The LEAP's servo in MuJoCo: Menagerie's kp 3.0 N m/rad and damping 0.03 [L3], the URDF's
0.95 N m torque limit [L1]; kv 0.1 N m s/rad (the Allegro's) instead of Menagerie's 0.01, which
leaves a 3-ms control period ringing."""

# Inertials [L3]: (COM [m], principal axes (w, x, y, z), principal moments [kg m²]) per link.
_FINGER_INERTIALS = (
    (
        (-0.022516, 0.033882, 0.016359),
        (0.388092, 0.677951, -0.247713, 0.573067),
        (1.74972e-05, 1.61504e-05, 7.21342e-06),
    ),
    ((0.0075, -0.0002, -0.011), (0.0, 0.707107, 0.0, 0.707107), (4.8853e-06, 4.3733e-06, 3.0933e-06)),
    (
        (0.0054215, -0.029148, 0.015),
        (0.687228, 0.687228, 0.166487, 0.166487),
        (8.28004e-06, 8.1598e-06, 5.39516e-06),
    ),
    (
        (-0.0008794, -0.027019, 0.014594),
        (0.702905, 0.710643, -0.0212937, -0.0214203),
        (3.71863e-06, 3.02396e-06, 1.6518e-06),
    ),
)
_THUMB_INERTIALS = (
    ((0.0075, -0.0002, -0.011), (0.0, 0.707107, 0.0, 0.707107), (4.8853e-06, 4.3733e-06, 3.0933e-06)),
    ((0.0, 0.0, -0.0070806), (0.707107, 0.707107, 0.0, 0.0), (6.1932e-07, 5.351e-07, 2.1516e-07)),
    (
        (-0.0020593, 0.015912, -0.013733),
        (0.698518, 0.697382, -0.104933, 0.121324),
        (9.87104e-06, 9.32653e-06, 4.36203e-06),
    ),
    (
        (0.00096191, -0.024203, -0.014419),
        (0.35287, 0.311272, -0.632839, 0.614904),
        (2.08591e-05, 2.0402e-05, 4.71335e-06),
    ),
)
_PALM_INERTIAL = (
    (-0.049542, -0.042914, -0.010227),
    (0.565586, 0.427629, -0.574956, 0.408254),
    (0.000407345, 0.000304759, 0.000180736),
)

# Collision boxes [L3]: (half sizes [m], centre [m]) in each link's frame, the larger ones; the
# fingertips' meshes, and the thin plates where they join, are replaced by the pad sphere.
_FINGER_BOXES = (
    (
        ((0.01, 0.003, 0.017), (0.0, 0.018, 0.0147)),
        ((0.014, 0.02, 0.01), (-0.027, 0.042, 0.015)),
        ((0.017, 0.003, 0.01), (-0.0262, 0.02, 0.0146)),
        ((0.01, 0.012, 0.004), (-0.0295, 0.035, 0.029)),
    ),
    (((0.017, 0.013, 0.011), (0.0075, -0.0002, -0.011)),),
    (((0.01, 0.002, 0.017), (0.0, -0.016, 0.015)), ((0.017, 0.011, 0.013), (0.0075, -0.035, 0.015))),
    (((0.01, 0.003, 0.015), (0.0, -0.017, 0.015)),),
)
_THUMB_BOXES = (
    (((0.017, 0.013, 0.011), (-0.0075, -0.0002, -0.011)),),
    (((0.009, 0.0165, 0.002), (0.0, 0.0, -0.0015)),),
    (((0.01, 0.02, 0.012), (0.0, 0.0105, -0.014)), ((0.01, 0.002, 0.016), (0.0, 0.031, -0.015))),
    (((0.01, 0.018, 0.012), (0.0, -0.0085, -0.015)),),
)
# The palm's boxes in the URDF's palm_lower frame [L3]: (half sizes, centre, orientation (w, x, y, z)).
_PALM_BOXES = (
    ((0.011, 0.013, 0.017), (-0.009, 0.008, -0.011), (1.0, 0.0, 0.0, 0.0)),
    ((0.011, 0.013, 0.017), (-0.009, -0.037, -0.011), (1.0, 0.0, 0.0, 0.0)),
    ((0.011, 0.013, 0.017), (-0.009, -0.082, -0.011), (1.0, 0.0, 0.0, 0.0)),
    ((0.029, 0.01, 0.023), (-0.066, -0.078, -0.0115), (0.989016, 0.0, 0.0, -0.147806)),
    ((0.01, 0.06, 0.015), (-0.03, -0.035, -0.003), (1.0, 0.0, 0.0, 0.0)),
    ((0.005, 0.06, 0.01), (-0.032, -0.035, -0.024), (0.923956, 0.0, 0.382499, 0.0)),
    ((0.012, 0.058, 0.023), (-0.048, -0.033, -0.0115), (1.0, 0.0, 0.0, 0.0)),
    ((0.022, 0.026, 0.023), (-0.078, -0.053, -0.0115), (1.0, 0.0, 0.0, 0.0)),
    ((0.002, 0.018, 0.017), (-0.098, -0.009, -0.006), (1.0, 0.0, 0.0, 0.0)),
    ((0.022, 0.028, 0.002), (-0.078, -0.003, 0.01), (1.0, 0.0, 0.0, 0.0)),
)


def _quat_matrix(quat: tuple[float, float, float, float]) -> np.ndarray:
    w, x, y, z = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _link_xml(finger: Finger, link: int, indent: str, gravcomp: bool) -> str:
    i = finger.value
    label = finger.label
    joint = 4 * i + link
    com, axes, moments = (_THUMB_INERTIALS if finger is Finger.THUMB else _FINGER_INERTIALS)[link]
    boxes = (_THUMB_BOXES if finger is Finger.THUMB else _FINGER_BOXES)[link]
    comp_body, comp_joint = (' gravcomp="1"', ' actuatorgravcomp="true"') if gravcomp else ("", "")
    pos, quat = JOINT_POS_PARENT[i, link], matrix_to_quat(JOINT_ROT_PARENT[i, link])
    lines = [
        f'{indent}<body name="{label}_link{link}" pos="{mjcf_numbers(pos)}" quat="{mjcf_numbers(quat)}"'
        f"{comp_body}>",
        f'{indent}  <joint name="{label}_j{link}" axis="{mjcf_numbers(JOINT_AXIS_LINK)}" '
        f'range="{LOWER_LIMITS[joint]:.9g} {UPPER_LIMITS[joint]:.9g}"{comp_joint}/>',
        f'{indent}  <inertial pos="{mjcf_numbers(com)}" quat="{mjcf_numbers(axes)}" '
        f'mass="{LINK_MASSES_KG[i, link]:.9g}" diaginertia="{mjcf_numbers(moments)}"/>',
    ]
    for k, (half, centre) in enumerate(boxes):
        lines.append(
            f'{indent}  <geom name="{label}_link{link}_col{k}" type="box" size="{mjcf_numbers(half)}" '
            f'pos="{mjcf_numbers(centre)}" class="leap_link"/>'
        )
    if link == 3:
        lines += [
            f'{indent}  <geom name="{label}_pad" type="sphere" size="{PAD_RADIUS_M:.12g}" '
            f'pos="{mjcf_numbers(TIP_CENTRE_LINK[i])}" class="leap_pad"/>',
            f'{indent}  <site name="{label}_pad" pos="{mjcf_numbers(PAD_CENTRE_LINK[i])}" '
            f'quat="{mjcf_numbers(matrix_to_quat(R_LINK_PAD))}" size="0.002" rgba="0 0.8 0.2 1"/>',
            f'{indent}  <site name="{label}_tip" pos="{mjcf_numbers(TIP_CENTRE_LINK[i])}" size="0.002" '
            'rgba="1 1 0 1"/>',
        ]
    else:
        lines.append(_link_xml(finger, link + 1, indent + "  ", gravcomp))
    lines.append(f"{indent}</body>")
    return "\n".join(lines)


def leap_defaults_xml(gains: ServoGains = LEAP_GAINS) -> str:
    """The ``<default>`` classes of the LEAP (the Allegro's contact settings, rubber tips of friction 1).

    Args:
        gains: the joint servo and damping parameters.

    Returns:
        The MJCF ``<default>`` element.
    """
    return hand_defaults_xml(gains, name="leap", link_rgba="0.15 0.15 0.17 1")


def leap_body_xml(*, indent: str = "    ", gravity_compensation: bool = False) -> str:
    """The palm body with the four fingers, for a ``<worldbody>``.

    Args:
        indent: the indentation of the palm's ``<body>`` line.
        gravity_compensation: make MuJoCo cancel the links' weight through the joint actuators.

    Returns:
        The MJCF ``<body>`` element.
    """
    com, axes, moments = _PALM_INERTIAL
    palm_axes = matrix_to_quat(R_PALM_URDF @ _quat_matrix(axes))
    lines = [
        f'{indent}<body name="palm" childclass="leap">',
        f'{indent}  <inertial pos="{mjcf_numbers(R_PALM_URDF @ np.array(com))}" '
        f'quat="{mjcf_numbers(palm_axes)}" mass="{PALM_MASS_KG:.9g}" diaginertia="{mjcf_numbers(moments)}"/>',
    ]
    for k, (half, centre, quat) in enumerate(_PALM_BOXES):
        box_quat = matrix_to_quat(R_PALM_URDF @ _quat_matrix(quat))
        lines.append(
            f'{indent}  <geom name="palm_col{k}" type="box" size="{mjcf_numbers(half)}" '
            f'pos="{mjcf_numbers(R_PALM_URDF @ np.array(centre))}" quat="{mjcf_numbers(box_quat)}" '
            'class="leap_link"/>'
        )
    for finger in Finger:
        lines.append(_link_xml(finger, 0, indent + "  ", gravity_compensation))
    lines.append(f"{indent}</body>")
    return "\n".join(lines)


def leap_mjcf(gains: ServoGains = LEAP_GAINS) -> str:
    """A standalone model of the LEAP alone, fixed at the world origin (palm frame = world frame).

    Args:
        gains: the joint servo and damping parameters.

    Returns:
        The MJCF document.
    """
    return f"""<mujoco model="leap_right_wtsft">
  <!-- Generated by dexskill.hands.leap_mjcf from the LEAP's published kinematics; do not edit by hand. -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="10"/>
{leap_defaults_xml(gains)}
  <worldbody>
{leap_body_xml()}
  </worldbody>
  <actuator>
{hand_actuators_xml(default_class="leap")}
  </actuator>
</mujoco>
"""
