"""MJCF of the glove's human hand (:mod:`dexskill.hands.human`) with the user's phalanx lengths.

Laid out as the Allegro's model (:mod:`dexskill.hands.allegro_mjcf`): the same
names (bodies ``{finger}_link{j}``, joints ``{finger}_j{j}``, actuators
``{finger}_a{j}``, sites ``{finger}_tip`` and ``{finger}_pad``, the pad geom
``{finger}_pad``, the palm ``palm`` = world frame) and the same 16 joint slots.
Slot 0 of a finger is its spread: the index's follows the glove's abduction
sensor, the others' are held at 0. Slots 1–3 are θ1, θ2, θ3 of the finger's
glove chain (middle and ring both take ``others``). The fingertip is the WTS-FT
sphere of :data:`PAD_RADIUS_M`, centred on the chain's tip; docs/glove.md gives each choice.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from dexskill.hands.allegro import PAD_RADIUS_M, R_DISTAL_PAD, Finger
from dexskill.hands.allegro_mjcf import (
    ServoGains,
    hand_actuators_xml,
    hand_defaults_xml,
    matrix_to_quat,
    mjcf_numbers,
)
from dexskill.hands.human import (
    DIP_PIP_COUPLING,
    HAND_LENGTH_M,
    LOWER_LIMITS_RAD,
    UPPER_LIMITS_RAD,
    GloveFinger,
    UserProfile,
)

FloatArray = NDArray[np.float64]
_GAINS = ServoGains()

GLOVE_CHAIN: dict[Finger, GloveFinger] = {
    Finger.INDEX: GloveFinger.INDEX,
    Finger.MIDDLE: GloveFinger.OTHERS,
    Finger.RING: GloveFinger.OTHERS,
    Finger.THUMB: GloveFinger.THUMB,
}
"""The glove chain whose θ1..θ3 each finger of the model follows."""

INDEX_SPREAD_LIMIT_RAD = np.deg2rad(20.0)
"""Range of the index's spread (slot 0) either way [rad]: a human's MCP abduction."""

FIXED_SLOT_RANGE_RAD = 1e-4
"""Half-width of the MJCF range of a slot the glove does not drive [rad] (MuJoCo needs a range > 0).

The world's own limits for those slots are exactly 0, so a command other than 0 is refused.
"""

# The layout of an average (19 cm) hand [m]; a user's scales with hand_length_m / 0.19.
_MCP_PALM = np.array(
    [
        [0.0, 0.021, -0.004],  # index
        [0.0, 0.0, 0.0],  # middle
        [0.0, -0.020, -0.004],  # ring
        [0.006, 0.026, -0.064],  # thumb CMC
    ]
)
_PALM_HALF = np.array([0.019, 0.040, 0.041])
_PALM_CENTRE = np.array([-0.002, 0.0, -0.053])
_LINK_RADIUS_M = 0.0085
_THUMB_RADIUS_M = 0.0095
_PHALANX_MASS_KG = np.array([0.012, 0.007, 0.004])
"""Proximal, middle, distal phalanx masses of a 19-cm hand [kg] (scaled with the cube of the size)."""


def _unit(v: FloatArray) -> FloatArray:
    return v / np.linalg.norm(v)


def _frame(along: FloatArray, palmar: FloatArray) -> FloatArray:
    """Rotation whose z is ``along`` (the extended finger) and x the palmar side it flexes towards."""
    z = _unit(np.asarray(along, dtype=float))
    x = _unit(np.asarray(palmar, dtype=float) - np.dot(palmar, z) * z)
    return np.stack([x, np.cross(z, x), z], axis=1)


THUMB_BASE_ROT = _frame(np.array([0.368, 0.236, -0.900]), np.array([0.927, -0.175, 0.333]))
"""The thumb's base frame in the palm [-]: chosen with the tripod fit (:func:`tripod`) so that its pad
opposes index and middle across a 60-mm object in a natural posture (docs/glove.md)."""

TRIPOD_SEED_DEG = np.array([[42.8, 51.8], [47.3, 57.6], [54.5, 53.3]])
"""Where the tripod fit starts [deg]: θ1, θ2 of index, others, thumb, the fit of a 19-cm hand."""

GRASP_SITE_HUMAN_PALM = np.array([0.051, 0.008, -0.0158])
"""Where the tripod fit starts the object's axis in a 19-cm hand's palm frame [m] (scaled with the hand)."""

TRIPOD_OBJECT_RADIUS_M = 0.030
"""Radius of the object the default tripod closes on [m] (the shipped bottle's body)."""

PALM_GAP_M = 0.001
"""Gap between the object and the palm in the tripod [m]: the palm takes the weight once it is let go."""
TRIPOD_EDGE_MARGIN_M = 0.004
"""How far inside the palm's distal edge the tripod's object axis stays [m]."""

TRIPOD_SQUEEZE_M = 0.008
"""How far inside the object's surface the tripod's pads aim [m]: the servo presses by this much."""


@dataclass(frozen=True)
class Tripod:
    """A user's tripod on a cylinder across the fingers (its axis along the palm's y).

    Attributes:
        theta_rad: the operator's posture [rad] (3, 3), rows index, others, thumb;
            columns θ1, θ2, θ3 (θ3 = ⅔ θ2, the "natural look").
        site_palm: where the cylinder's axis passes, palm frame [m] (3,).
        residual_m: the largest miss of a pad's aim [m] (0 when the fit is exact).
    """

    theta_rad: FloatArray
    site_palm: FloatArray
    residual_m: float


def finger_base(finger: Finger, user: UserProfile) -> tuple[FloatArray, FloatArray]:
    """Where a finger's first joint sits and how its base frame is turned, in the palm frame.

    Args:
        finger: the finger.
        user: the operator (the layout scales with the hand length).

    Returns:
        The position [m] (3,) and the rotation (3, 3) of the base frame: z along the
        extended finger, x palmar, flexion about y.
    """
    scale = user.hand_length_m / HAND_LENGTH_M
    rot = THUMB_BASE_ROT if finger is Finger.THUMB else np.eye(3)
    return _MCP_PALM[finger.value] * scale, rot


def joint_limits(*, spread: bool = True) -> tuple[FloatArray, FloatArray]:
    """The human hand's joint limits in the 16 slots [rad].

    Args:
        spread: let the index spread (slot 0) move within ±20°; False holds it at 0.

    Returns:
        Lower and upper limits, each (16,).
    """
    lower, upper = np.zeros(16), np.zeros(16)
    for finger in Finger:
        lower[4 * finger.value + 1 : 4 * finger.value + 4] = LOWER_LIMITS_RAD
        upper[4 * finger.value + 1 : 4 * finger.value + 4] = UPPER_LIMITS_RAD
    if spread:
        lower[0], upper[0] = -INDEX_SPREAD_LIMIT_RAD, INDEX_SPREAD_LIMIT_RAD
    return lower, upper


def _tip_and_normal(
    finger: Finger, user: UserProfile, theta12_rad: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The pad sphere's centre [m] and the pad's outward normal, palm frame, spread 0, θ3 = ⅔ θ2."""
    pos, rot = finger_base(finger, user)
    theta = np.array([theta12_rad[0], theta12_rad[1], DIP_PIP_COUPLING * theta12_rad[1]])
    phi = np.cumsum(theta)
    lengths = user.chain(GLOVE_CHAIN[finger]).lengths_m
    along, palmar = (lengths * np.cos(phi)).sum(), (lengths * np.sin(phi)).sum()
    # Finger plane (x along, y palmar) into the base frame (z along, x palmar); flexion about y.
    tip = pos + rot @ np.array([palmar, 0.0, along])
    normal = rot @ np.array([np.cos(phi[-1]), 0.0, -np.sin(phi[-1])])
    return tip, normal


def tripod(
    user: UserProfile,
    *,
    object_radius_m: float = TRIPOD_OBJECT_RADIUS_M,
    squeeze_m: float = TRIPOD_SQUEEZE_M,
) -> Tripod:
    """The posture in which a user's thumb, index and middle close on a cylinder across the fingers.

    A least-squares fit over θ1, θ2 of the three chains and the cylinder's place in
    the finger plane: each pad's sphere centre lies ``object_radius_m`` +
    :data:`PAD_RADIUS_M` − ``squeeze_m`` from the axis, the pad facing it, the
    cylinder clear of the palm. It starts from :data:`TRIPOD_SEED_DEG`, so the same
    user always gets the same posture.

    Args:
        user: the operator.
        object_radius_m: the cylinder's radius [m].
        squeeze_m: how far inside the surface the pads aim [m].

    Returns:
        The posture and the cylinder's site.
    """
    scale = user.hand_length_m / HAND_LENGTH_M
    y_m = 0.008 * scale
    reach = object_radius_m + PAD_RADIUS_M - squeeze_m
    palm_top_m = (_PALM_CENTRE[0] + _PALM_HALF[0]) * scale
    palm_edge_m = (_PALM_CENTRE[2] + _PALM_HALF[2]) * scale - TRIPOD_EDGE_MARGIN_M
    fingers = (Finger.INDEX, Finger.MIDDLE, Finger.THUMB)

    def residuals(v: FloatArray) -> FloatArray:
        centre = np.array([v[6], y_m, v[7]])
        out = []
        for k, finger in enumerate(fingers):
            tip, normal = _tip_and_normal(finger, user, v[2 * k : 2 * k + 2])
            d = centre - tip
            d[1] = 0.0  # the cylinder's axis runs along y
            dist = float(np.linalg.norm(d))
            out += [dist - reach, 0.02 * (1.0 - float(normal @ d) / dist)]
        # The palm takes the weight once it is let go: a small gap, and the axis over the palm.
        out.append(3.0 * (v[6] - object_radius_m - palm_top_m - PALM_GAP_M))
        out.append(3.0 * max(0.0, v[7] - palm_edge_m))
        out += list(0.01 * (v[:6] - np.deg2rad(TRIPOD_SEED_DEG).ravel()))
        return np.array(out)

    start = np.concatenate([np.deg2rad(TRIPOD_SEED_DEG).ravel(), GRASP_SITE_HUMAN_PALM[[0, 2]] * scale])
    fit = least_squares(residuals, start, xtol=1e-12, ftol=1e-12)
    v = fit.x
    theta = np.array([[v[2 * k], v[2 * k + 1], DIP_PIP_COUPLING * v[2 * k + 1]] for k in range(3)])
    misses = np.abs(residuals(v)[[0, 2, 4]])
    return Tripod(theta, np.array([v[6], y_m, v[7]]), float(misses.max()))


def _box_inertia(mass: float, full: FloatArray) -> FloatArray:
    a, b, c = full
    return mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])


def _range(lo: float, hi: float) -> str:
    if hi - lo < 2 * FIXED_SLOT_RANGE_RAD:
        lo, hi = lo - FIXED_SLOT_RANGE_RAD, hi + FIXED_SLOT_RANGE_RAD
    return f"{lo:.9g} {hi:.9g}"


def _finger_xml(finger: Finger, user: UserProfile, indent: str, gravcomp: bool) -> str:
    label = finger.label
    scale = user.hand_length_m / HAND_LENGTH_M
    lengths = user.chain(GLOVE_CHAIN[finger]).lengths_m
    radius = (_THUMB_RADIUS_M if finger is Finger.THUMB else _LINK_RADIUS_M) * scale
    lower, upper = joint_limits()
    pos, rot = finger_base(finger, user)
    comp_body, comp_joint = (' gravcomp="1"', ' actuatorgravcomp="true"') if gravcomp else ("", "")
    # Slot 0 (spread about the palm normal for the fingers; the thumb's held rotation) at the base.
    spread_axis = "1 0 0"
    j0 = 4 * finger.value
    quat = mjcf_numbers(matrix_to_quat(rot))
    lines = [
        f'{indent}<body name="{label}_link0" pos="{mjcf_numbers(pos)}" quat="{quat}"{comp_body}>',
        f'{indent}  <joint name="{label}_j0" axis="{spread_axis}" range="{_range(lower[j0], upper[j0])}"'
        f"{comp_joint}/>",
        f'{indent}  <inertial pos="0 0 0" mass="0.001" diaginertia="1e-8 1e-8 1e-8"/>',
    ]
    closers = [f"{indent}</body>"]
    offset = 0.0
    for link in (1, 2, 3):
        ind = indent + "  " * link
        length = float(lengths[link - 1])
        mass = float(_PHALANX_MASS_KG[link - 1]) * scale**3
        full = np.array([2 * radius, 2 * radius, length])
        lines += [
            f'{ind}<body name="{label}_link{link}" pos="0 0 {offset:.12g}"{comp_body}>',
            f'{ind}  <joint name="{label}_j{link}" axis="0 1 0" '
            f'range="{_range(lower[j0 + link], upper[j0 + link])}"{comp_joint}/>',
            f'{ind}  <inertial pos="0 0 {length / 2:.12g}" mass="{mass:.9g}" '
            f'diaginertia="{mjcf_numbers(_box_inertia(mass, full))}"/>',
        ]
        # The distal capsule stops where the fingertip sphere takes over.
        end = length if link < 3 else max(length - PAD_RADIUS_M, 0.0)
        if end > 0:
            lines.append(
                f'{ind}  <geom name="{label}_link{link}_col" type="capsule" size="{radius:.9g}" '
                f'fromto="0 0 0 0 0 {end:.12g}" class="human_link"/>'
            )
        closers.insert(0, f"{ind}</body>")
        offset = length
    ind = indent + "  " * 4
    tip = np.array([0.0, 0.0, offset])
    lines += [
        f'{ind}<geom name="{label}_pad" type="sphere" size="{PAD_RADIUS_M:.12g}" pos="{mjcf_numbers(tip)}" '
        f'class="human_pad"/>',
        f'{ind}<site name="{label}_pad" pos="{mjcf_numbers(tip + np.array([PAD_RADIUS_M, 0.0, 0.0]))}" '
        f'quat="{mjcf_numbers(matrix_to_quat(R_DISTAL_PAD))}" size="0.002" rgba="0 0.8 0.2 1"/>',
        f'{ind}<site name="{label}_tip" pos="{mjcf_numbers(tip)}" size="0.002" rgba="1 1 0 1"/>',
    ]
    return "\n".join(lines + closers)


def human_defaults_xml(gains: ServoGains = _GAINS) -> str:
    """The ``<default>`` classes of the human hand (the Allegro's contact settings, skin friction 1).

    Args:
        gains: the joint servo and damping parameters.

    Returns:
        The MJCF ``<default>`` element.
    """
    return hand_defaults_xml(gains, name="human", link_rgba="0.87 0.72 0.62 1")


def human_body_xml(user: UserProfile, *, indent: str = "    ", gravity_compensation: bool = False) -> str:
    """The palm body with the four fingers of one user's hand, for a ``<worldbody>``.

    Args:
        user: the operator: the phalanges come from the profile, the palm scales with
            its hand length.
        indent: the indentation of the palm's ``<body>`` line.
        gravity_compensation: make MuJoCo cancel the links' weight through the joint actuators.

    Returns:
        The MJCF ``<body>`` element.
    """
    scale = user.hand_length_m / HAND_LENGTH_M
    lines = [
        f'{indent}<body name="palm" childclass="human">',
        f'{indent}  <geom name="palm_col" type="box" pos="{mjcf_numbers(_PALM_CENTRE * scale)}" '
        f'size="{mjcf_numbers(_PALM_HALF * scale)}" class="human_link"/>',
    ]
    for finger in Finger:
        lines.append(_finger_xml(finger, user, indent + "  ", gravity_compensation))
    lines.append(f"{indent}</body>")
    return "\n".join(lines)


def human_mjcf(user: UserProfile, gains: ServoGains = _GAINS) -> str:
    """A standalone model of one user's hand alone, fixed at the world origin (palm frame = world frame).

    Args:
        user: the operator.
        gains: the joint servo and damping parameters.

    Returns:
        The MJCF document.
    """
    return f"""<mujoco model="human_hand_{user.name}">
  <!-- Generated by dexskill.hands.human_mjcf from the user's profile; do not edit by hand. -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="10"/>
{human_defaults_xml(gains)}
  <worldbody>
{human_body_xml(user)}
  </worldbody>
  <actuator>
{hand_actuators_xml(default_class="human")}
  </actuator>
</mujoco>
"""
