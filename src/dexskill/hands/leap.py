"""Kinematics of the right LEAP Hand (16 DOF) with WTS-FT-sized fingertips, in numpy.

Numbers from the LEAP URDF [L1] (link masses, ranges), cross-checked with dex-urdf
[L2] and MuJoCo Menagerie [L3] (inertials). Each finger's chain is MCP-forward →
MCP-side → PIP → DIP, so abduction rides on flexion (the Allegro's is the other way
round). Slots follow the chain: slot 0 MCP-forward, 1 MCP-side, 2 PIP, 3 DIP (the
thumb: URDF joints 12–15); :data:`URDF_JOINT_OF_SLOT` maps them to the LEAP API's
order [L4]. Frames: ``palm`` as the Allegro's (+z along the fingers, +x palmar, +y
ring → index), ``link j`` the URDF link frames, ``distal`` and ``pad`` as the
Allegro's (:data:`dexskill.hands.allegro.R_DISTAL_PAD`). docs/world.md ("The LEAP hand") gives the sources.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from dexskill.hands.allegro import PAD_RADIUS_M, R_DISTAL_PAD, Finger, check_joint_vector

FloatArray = NDArray[np.float64]

R_PALM_URDF = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
"""The URDF's ``palm_lower`` axes in the palm frame: its +x (along the fingers) is the palm's +z,
its −z (the palmar side) the palm's +x; +y (towards the index) is shared."""


def _rpy(roll: float, pitch: float, yaw: float) -> FloatArray:
    """A URDF ``rpy`` as a rotation matrix: Rz(yaw) Ry(pitch) Rx(roll)."""
    return np.asarray(Rotation.from_euler("xyz", [roll, pitch, yaw]).as_matrix())


_PI = np.pi
_FINGER_MCP_Y_M = (0.0231, -0.0224, -0.0678)
"""The MCP-forward joints' y in ``palm_lower`` [m], index, middle, ring [L1]."""

# Each joint's origin in its parent link (URDF xyz [m], rpy [rad]); the first is in palm_lower.
_FINGER_ORIGINS = (
    ((-0.0071, None, -0.0187), (_PI / 2, _PI / 2, 0.0)),  # MCP forward (URDF joint 1)
    ((-0.0122, 0.0381, 0.0145), (-_PI / 2, 0.0, _PI / 2)),  # MCP side (joint 0)
    ((0.015, 0.0143, -0.013), (_PI / 2, -_PI / 2, 0.0)),  # PIP (joint 2)
    ((0.0, -0.0361, 0.0002), (0.0, 0.0, 0.0)),  # DIP (joint 3)
)
_THUMB_ORIGINS = (
    ((-0.0694, -0.0012, -0.0216), (0.0, _PI / 2, 0.0)),  # joint 12
    ((0.0, 0.0143, -0.013), (_PI / 2, -_PI / 2, 0.0)),  # joint 13
    ((0.0, 0.0145, -0.017), (-_PI / 2, 0.0, 0.0)),  # joint 14
    ((0.0, 0.0466, 0.0002), (0.0, 0.0, _PI)),  # joint 15
)


def _origins() -> tuple[FloatArray, FloatArray]:
    pos = np.zeros((4, 4, 3))
    rot = np.zeros((4, 4, 3, 3))
    for i in range(4):
        table = _THUMB_ORIGINS if i == 3 else _FINGER_ORIGINS
        for j, (xyz, rpy) in enumerate(table):
            p = np.array([_FINGER_MCP_Y_M[i] if v is None else v for v in xyz])
            r = _rpy(*rpy)
            if j == 0:  # the URDF's palm_lower into the palm frame
                p, r = R_PALM_URDF @ p, R_PALM_URDF @ r
            pos[i, j], rot[i, j] = p, r
    return pos, rot


JOINT_POS_PARENT, JOINT_ROT_PARENT = _origins()
"""Origin of joint j's link in its parent's frame: position [m] (4, 4, 3) and rotation (4, 4, 3, 3).

For j = 0 the parent is the palm frame (the URDF's ``palm_lower`` turned by :data:`R_PALM_URDF`)."""

JOINT_AXIS_LINK = np.array([0.0, 0.0, -1.0])
"""Every joint's axis in its own link frame [L1]."""

URDF_JOINT_OF_SLOT = np.array([1, 0, 2, 3, 5, 4, 6, 7, 9, 8, 10, 11, 12, 13, 14, 15])
"""The URDF / LEAP API joint in each slot: ``q_api[URDF_JOINT_OF_SLOT] = q_slots`` (sim angles,
real = sim + π [L4])."""

LOWER_LIMITS = np.array([-0.314, -1.047, -0.506, -0.366] * 3 + [-0.349, -0.47, -1.20, -1.34])
UPPER_LIMITS = np.array([2.23, 1.047, 1.885, 2.042] * 3 + [2.094, 2.443, 1.90, 1.88])
"""Joint limits [rad] in slot order (16,), from the URDF [L1]; Menagerie's thumb joints 13 and 14
carry each other's ranges [L3], so they are not used."""

HOME_POSE = np.zeros(16)
"""The flat open hand [rad]: the URDF's zero, the LEAP API's π on every motor [L4]."""

EFFORT_LIMIT_NM = 0.95
"""Each joint's torque limit [N m] [L1] (Dynamixel XC330-M288)."""

PALM_MASS_KG = 0.237
LINK_MASSES_KG = np.array([[0.044, 0.032, 0.037, 0.016]] * 3 + [[0.032, 0.003, 0.038, 0.049]])
"""Mass of each link [kg] (4 fingers, 4 links) [L1]; the palm's :data:`PALM_MASS_KG`."""

TIP_HEAD_LINK = np.array([[0.0, -0.048, 0.015]] * 3 + [[0.0, -0.06, -0.015]])
"""The ``*_tip_head`` points of dex-urdf in each distal link [m] (4, 3) [L2]: the fingertip's end."""

R_LINK_DISTAL = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, -1.0, 0.0]])
"""The Allegro-style distal axes in a LEAP distal link: x palmar (−x of the link), y across
(−z), z towards the tip (−y). Same for the thumb."""

TIP_CENTRE_LINK = TIP_HEAD_LINK - PAD_RADIUS_M * R_LINK_DISTAL[:, 2]
"""Centre of the fingertip sphere in each distal link [m] (4, 3): the Allegro's 12-mm WTS-FT
sphere, set back from the tip head so that its end is the tip head."""

PAD_CENTRE_LINK = TIP_CENTRE_LINK + PAD_RADIUS_M * R_LINK_DISTAL[:, 0]
"""The pad frame's origin, the crest of the sensing area, in each distal link [m] (4, 3)."""

R_LINK_PAD = R_LINK_DISTAL @ R_DISTAL_PAD
"""The pad axes in a distal link: x across, y towards the tip, z palmar (the outward normal)."""


def _rotations_about_axis(angles: FloatArray) -> FloatArray:
    """Rotations by ``angles`` (...) about :data:`JOINT_AXIS_LINK` (−z) → (..., 3, 3)."""
    c, s = np.cos(angles), np.sin(angles)
    R = np.zeros((*np.shape(angles), 3, 3))
    R[..., 0, 0], R[..., 0, 1] = c, s
    R[..., 1, 0], R[..., 1, 1] = -s, c
    R[..., 2, 2] = 1.0
    return R


@dataclass(frozen=True, eq=False)
class LeapKinematics:
    """Forward kinematics of the LEAP at one configuration, all in the palm frame.

    ``R_palm_link`` (4 fingers, 4 links, 3, 3) and ``p_palm_link`` (4, 4, 3) [m] are the
    link frames (slot order), ``axis_palm`` (4, 4, 3) the joint axes.
    """

    q: FloatArray
    R_palm_link: FloatArray
    p_palm_link: FloatArray
    axis_palm: FloatArray

    def tip_centre(self, finger: Finger) -> FloatArray:
        """Centre of the fingertip sphere.

        Args:
            finger: the finger.

        Returns:
            The centre in the palm frame [m] (3,).
        """
        return self.point(finger, TIP_CENTRE_LINK[finger.value])

    def point(self, finger: Finger, p_link: FloatArray, *, link: int = 3) -> FloatArray:
        """A point fixed to a link, in the palm frame.

        Args:
            finger: the finger.
            p_link: the point in the link's frame [m] (3,).
            link: the link, 0 to 3 (distal).

        Returns:
            The point in the palm frame [m] (3,).
        """
        i = finger.value
        return np.asarray(self.p_palm_link[i, link] + self.R_palm_link[i, link] @ np.asarray(p_link))

    def T_palm_pad(self, finger: Finger) -> FloatArray:
        """Pose of the pad frame in the palm frame (the Allegro's pad convention).

        Args:
            finger: the finger.

        Returns:
            The homogeneous transform [m] (4, 4).
        """
        i = finger.value
        T = np.eye(4)
        T[:3, :3] = self.R_palm_link[i, 3] @ R_LINK_PAD
        T[:3, 3] = self.point(finger, PAD_CENTRE_LINK[i])
        return T

    def point_jacobian(self, finger: Finger, p_palm: FloatArray, *, link: int = 3) -> FloatArray:
        """Jacobian of a point fixed to ``link`` with respect to the finger's 4 joints.

        Column j is a_j × (p − p_j), zero for joints after ``link``.

        Args:
            finger: the finger.
            p_palm: the point in the palm frame [m] (3,).
            link: the link it is fixed to.

        Returns:
            J [m/rad] (3, 4).
        """
        i = finger.value
        J = np.zeros((3, 4))
        for j in range(link + 1):
            J[:, j] = np.cross(self.axis_palm[i, j], np.asarray(p_palm) - self.p_palm_link[i, j])
        return J


def forward_kinematics(q: FloatArray) -> LeapKinematics:
    """Link frames of all four fingers of the LEAP.

    Args:
        q: joint positions [rad] in slot order (16,).

    Returns:
        The link frames and joint axes in the palm frame.

    Raises:
        ConfigError: ``q`` is not 16 finite numbers.
    """
    q = check_joint_vector(q)
    R_joint = _rotations_about_axis(q.reshape(4, 4))
    R = np.empty((4, 4, 3, 3))
    p = np.empty((4, 4, 3))
    R_parent, p_parent = np.broadcast_to(np.eye(3), (4, 3, 3)), np.zeros((4, 3))
    for j in range(4):
        p[:, j] = p_parent + (R_parent @ JOINT_POS_PARENT[:, j, :, None])[..., 0]
        R[:, j] = R_parent @ JOINT_ROT_PARENT[:, j] @ R_joint[:, j]
        R_parent, p_parent = R[:, j], p[:, j]
    axes = R @ JOINT_AXIS_LINK
    return LeapKinematics(q=q, R_palm_link=R, p_palm_link=p, axis_palm=axes)


def within_limits(q: FloatArray, *, tol: float = 1e-9) -> NDArray[np.bool_]:
    """Which joints lie inside the LEAP's limits.

    Args:
        q: joint positions [rad] (16,).
        tol: slack allowed on both sides [rad].

    Returns:
        A boolean mask (16,).
    """
    arr = np.asarray(q, dtype=float)
    return np.asarray((arr >= LOWER_LIMITS - tol) & (arr <= UPPER_LIMITS + tol))


# ---------------------------------------------------------------- the tripod

TRIPOD_FINGERS = (Finger.INDEX, Finger.MIDDLE, Finger.THUMB)
PALM_SURFACE_X_M = 0.0345
"""Height of the palm's palmar face above the palm frame's origin [m] (Menagerie's palm boxes [L3])."""
TRIPOD_OBJECT_RADIUS_M = 0.030
"""Radius of the object the tripod is made for [m] (the shipped bottle's body, 60 mm across)."""
GRASP_SITE_PALM = np.array([0.070, -0.015, 0.020])
"""Where the tripod's object axis passes, palm frame [m]: 5.5 mm over the palm, between the index's
and the middle's tips (found by scanning sites for exact pad aims, docs/world.md)."""
CONTACT_ANGLE_RAD = np.deg2rad(40.0)
"""How far above the horizontal the pads touch the object [rad]: index and middle on its distal
side, the thumb on its proximal side, all pressing it down into the palm."""
TRIPOD_SQUEEZE_M = 0.008
"""How far inside the object's surface the grasping pads aim [m]: the servos press by this much."""
PRESHAPE_GAP_M = 0.008
"""How far off the object's surface the pads sit in the open tripod [m]."""
RING_BENT_BACK = np.array([-0.3, 0.0, 0.0, 0.0])
"""The ring finger bent back at its MCP [rad]: the object lies across it, and a ring folded into the
palm would touch it with its links."""

_SEED = {
    Finger.INDEX: np.array([0.41, 0.0, 0.30, 1.55]),
    Finger.MIDDLE: np.array([0.41, 0.0, 0.30, 1.55]),
    Finger.THUMB: np.array([1.67, 0.085, 1.51, -0.83]),
}
"""Where each finger's fit starts [rad] (the scan's posture)."""


@dataclass(frozen=True)
class LeapTripod:
    """The LEAP's thumb, index and middle around a cylinder lying across the fingers (axis along y).

    Attributes:
        q_rad: the hand's joints [rad] (16,), the ring bent back (:data:`RING_BENT_BACK`).
        site_palm: where the cylinder's axis passes, palm frame [m] (3,).
        residual_m: the largest miss of a pad's sphere centre from its aim [m].
    """

    q_rad: FloatArray
    site_palm: FloatArray
    residual_m: float


def contact_direction(finger: Finger, angle_rad: float = CONTACT_ANGLE_RAD) -> FloatArray:
    """Unit vector from the object's axis to a finger's contact in the tripod, palm frame.

    Args:
        finger: index, middle (on the distal side, +z) or thumb (the proximal side, −z).
        angle_rad: the contact's angle above the horizontal [rad].

    Returns:
        The direction (3,).
    """
    sign = -1.0 if finger is Finger.THUMB else 1.0
    return np.array([np.sin(angle_rad), 0.0, sign * np.cos(angle_rad)])


def _aim_residuals(
    v: FloatArray, finger: Finger, site: FloatArray, reach_m: float, u: FloatArray | None
) -> FloatArray:
    """A finger's misses: its pad sphere's centre from its aim, its pad's normal from the axis."""
    q = np.zeros(16)
    q[finger.joints] = v
    kin = forward_kinematics(q)
    tip = kin.tip_centre(finger)
    to_axis = site - tip
    to_axis[1] = 0.0  # the axis runs along y
    dist = float(np.linalg.norm(to_axis))
    if u is None:  # anywhere around the axis, the pad facing it
        miss, facing = np.array([dist - reach_m, 0.0]), kin.T_palm_pad(finger)[:3, 2] - to_axis / dist
    else:
        miss, facing = (tip - site - reach_m * u)[[0, 2]], kin.T_palm_pad(finger)[:3, 2] + u
    # Where along the axis a pad touches is free, except that the thumb stays between the fingers.
    across = 0.3 * (tip[1] - site[1]) if finger is Finger.THUMB else 0.05 * v[1]
    return np.concatenate([miss, 0.03 * facing, [across], 0.001 * (v - _SEED[finger])])


def tripod(
    *,
    site_palm: FloatArray = GRASP_SITE_PALM,
    object_radius_m: float = TRIPOD_OBJECT_RADIUS_M,
    gap_m: float = -TRIPOD_SQUEEZE_M,
    at_contact_angle: bool = True,
) -> LeapTripod:
    """The posture in which thumb, index and middle face a cylinder across the fingers.

    Per finger, a bounded least-squares fit (the joint limits as bounds; index and
    middle flex only forwards) puts the pad sphere's centre ``object_radius_m`` +
    ``gap_m`` + :data:`PAD_RADIUS_M` from the axis, along :func:`contact_direction`
    (or anywhere around it), the pad facing the axis.

    Args:
        site_palm: where the cylinder's axis passes, palm frame [m] (3,).
        object_radius_m: the cylinder's radius [m].
        gap_m: how far outside the surface the pads aim [m]; negative presses in.
        at_contact_angle: aim along :func:`contact_direction`; False leaves the angle
            free (the open tripod, whose wider aims the fingers reach at other angles).

    Returns:
        The posture and the site.
    """
    site = np.asarray(site_palm, dtype=float)
    reach = object_radius_m + gap_m + PAD_RADIUS_M
    q = np.zeros(16)
    q[Finger.RING.joints] = RING_BENT_BACK
    worst = 0.0
    for finger in TRIPOD_FINGERS:
        u = contact_direction(finger) if at_contact_angle else None
        lo, hi = LOWER_LIMITS[finger.joints], UPPER_LIMITS[finger.joints]
        if finger is not Finger.THUMB:
            lo = np.where(np.arange(4) == 1, lo, np.maximum(lo, 0.0))
        fit = least_squares(
            _aim_residuals, np.clip(_SEED[finger], lo, hi), bounds=(lo, hi), args=(finger, site, reach, u)
        )
        q[finger.joints] = fit.x
        worst = max(worst, float(np.linalg.norm(_aim_residuals(fit.x, finger, site, reach, u)[:2])))
    return LeapTripod(q, site, worst)


TRIPOD_PRESHAPE = np.array(
    [0.2578, 0.0, 0.1461, 1.4119] * 2 + [*RING_BENT_BACK] + [1.6405, 0.0988, 0.8478, 0.1034]
)
"""The open tripod [rad]: every pad :data:`PRESHAPE_GAP_M` off a 60-mm object at the grasp site,
facing it (``tripod(gap_m=PRESHAPE_GAP_M, at_contact_angle=False).q_rad``, rounded; a test holds
them together)."""

TRIPOD_GRASP = np.array(
    [0.4433, 0.0, 0.2131, 1.6112] * 2 + [*RING_BENT_BACK] + [1.6717, 0.0851, 1.5097, -0.8246]
)
"""The closed tripod [rad]: the pads aim :data:`TRIPOD_SQUEEZE_M` inside that object
(``tripod().q_rad``, rounded), so that the position servos press on it."""
