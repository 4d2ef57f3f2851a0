"""What the fingertips feel, in the palm frame: tactile barycentres placed by the finger's kinematics.

Model-free in the sense of seed 001: the object is unknown, but the hand's own
geometry is not. A WTS-FT frame gives the barycentre of the pressed texels in
matrix coordinates; the rounded fingertip (:func:`dexskill.hands.pad_surface`)
turns that into a point and an outward normal on the pad, and the forward
kinematics of the *measured* joints put both in the palm frame.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from dexskill.control.pad_force import estimate_pad_force
from dexskill.devices.tactile import COLUMNS, TEXEL_PITCH_M, TactileContact, TactileFrame
from dexskill.hands.allegro import (
    PAD_RADIUS_M,
    Finger,
    HandKinematics,
    forward_kinematics,
    pad_surface,
)


@dataclass(frozen=True, eq=False)
class SensedContact:
    """One fingertip's contact as the hand senses it (palm frame).

    ``normal_palm`` is the fingertip's outward unit normal at the contact —
    the direction the finger pushes the object. ``p_distal`` is the same
    point in the distal-link frame: the material point of the fingertip that
    touches, which the rotation estimate follows as the joints move.
    """

    finger: Finger
    p_palm: np.ndarray
    normal_palm: np.ndarray
    p_distal: np.ndarray
    force_n: float
    saturated: bool


OUTER_COLUMN_M = (COLUMNS - 1) / 2 * TEXEL_PITCH_M
"""How far across [m] the outermost texel columns' centres lie from the pad's centre line."""


def cut_patch_point_pad(frame: TactileFrame, contact: TactileContact) -> np.ndarray:
    """The contact's pad point (x, y) [m]: the barycentre, moved out to the outermost column where that
    column is the patch's heaviest.

    A patch whose heaviest column is an outermost one has its crest at or beyond that
    column's centre, and the sensing area's side cuts what lies further: its
    barycentre, pulled in by the inner column's share, reads the contact too far
    inside (on the bottle's thumb 20° across where the true contact lies at 36°,
    docs/planning.md). Beyond the column's centre nothing on the matrix says how far
    the crest lies, so the point goes to the centre and no further. Along the pad,
    and wherever the heaviest column is an inner one, it is the barycentre.

    Args:
        frame: the pad's frame.
        contact: its contact (``frame.contact()``).

    Returns:
        (x, y) in the pad frame [m], (2,).
    """
    point = np.array(contact.point_pad[:2], dtype=float)
    sums = frame.forces_n.sum(axis=0)  # (COLUMNS,)
    heaviest = int(np.argmax(sums))
    if heaviest == 0 and point[0] > -OUTER_COLUMN_M:
        point[0] = -OUTER_COLUMN_M
    elif heaviest == COLUMNS - 1 and point[0] < OUTER_COLUMN_M:
        point[0] = OUTER_COLUMN_M
    return point


def sense_contact(
    finger: Finger, contact: TactileContact, kin: HandKinematics, *, point_pad: np.ndarray | None = None
) -> SensedContact:
    """Place one tactile contact with the kinematics of the measured joints.

    Args:
        finger: the finger whose pad felt it.
        contact: its pad's contact (barycentre in pad coordinates, force).
        kin: the forward kinematics of the measured joints.
        point_pad: where on the pad (x, y) [m] (2,); None: the barycentre.

    Returns:
        The contact in the palm frame, with its point in the distal frame.
    """
    point_pad, normal_pad = pad_surface(contact.point_pad[:2] if point_pad is None else point_pad)
    T = kin.T_palm_pad(finger)
    p_palm = T[:3, :3] @ point_pad + T[:3, 3]
    normal = T[:3, :3] @ normal_pad
    i = finger.value
    p_distal = kin.R_palm_link[i, 3].T @ (p_palm - kin.p_palm_link[i, 3])
    return SensedContact(finger, p_palm, normal, p_distal, contact.force_n, contact.saturated)


def sense_contacts(
    q: np.ndarray, frames: Sequence[TactileFrame], fingers: Iterable[Finger], *, cut_aware: bool = False
) -> dict[Finger, SensedContact | None]:
    """Each listed finger's sensed contact, or None where its pad feels nothing.

    Args:
        q: the measured joint positions [rad] (16,).
        frames: the tactile frames, indexed by ``Finger.value``.
        fingers: the fingers to read.
        cut_aware: place a patch that the sensing area's side cuts at its outermost
            column (:func:`cut_patch_point_pad`) rather than at its barycentre.

    Returns:
        The contact of each finger, in the order given.
    """
    kin = forward_kinematics(q)
    out: dict[Finger, SensedContact | None] = {}
    for finger in fingers:
        frame = frames[finger.value]
        contact = frame.contact()
        if contact is None:
            out[finger] = None
            continue
        point = cut_patch_point_pad(frame, contact) if cut_aware else None
        out[finger] = sense_contact(finger, contact, kin, point_pad=point)
    return out


ESTIMATED_FINGERS = frozenset({Finger.THUMB})
"""The fingers worth reading through the saturation-aware estimate when it is asked for
(``VirtualContactConfig.estimated_fingers``): the thumb, which at its statics targets (8–10 N)
clips on nearly every iteration. Index and middle at F_d = 5 N clip mostly where their patch runs
to the pad's edge and the fit extrapolates (docs/rotation.md, "Reading through the clip")."""


def contact_forces_n(
    frames: Sequence[TactileFrame],
    fingers: Iterable[Finger],
    *,
    estimated: frozenset[Finger] = frozenset(),
) -> dict[Finger, float]:
    """Each listed finger's tactile contact force, 0 where its pad feels nothing.

    The plain sum of the pressed texels; on the fingers of ``estimated``, where
    texels clip at full scale, the saturation-aware estimate of
    :func:`dexskill.control.pad_force.estimate_pad_force`.

    Args:
        frames: the tactile frames, indexed by ``Finger.value``.
        fingers: the fingers to read.
        estimated: the fingers read through the estimate (the rotation controller's
            :data:`ESTIMATED_FINGERS`); the others read their plain sum.

    Returns:
        The force of each finger [N], in the order given.
    """
    out: dict[Finger, float] = {}
    for finger in fingers:
        frame = frames[finger.value]
        contact = frame.contact()
        if contact is None:
            out[finger] = 0.0
        else:
            clipped = contact.saturated and finger in estimated
            out[finger] = estimate_pad_force(frame).force_n if clipped else contact.force_n
    return out


def contact_normals_palm(
    q: np.ndarray, frames: Sequence[TactileFrame], fingers: Iterable[Finger]
) -> dict[Finger, np.ndarray | None]:
    """Each listed finger's outward pad normal at its tactile barycentre, in the palm frame.

    The normals of :func:`sense_contacts` without the points: what the thumb's statics
    target reads every iteration, in plain floats where numpy's per-call cost would
    dominate (the pad's arc as in :func:`dexskill.hands.pad_surface`, then the
    distal link's rotation of the measured joints).

    Args:
        q: the measured joint positions [rad] (16,).
        frames: the tactile frames, indexed by ``Finger.value``.
        fingers: the fingers to read.

    Returns:
        Each finger's unit normal (3,), None where its pad feels nothing; in the order given.
    """
    kin: HandKinematics | None = None
    out: dict[Finger, np.ndarray | None] = {}
    for finger in fingers:
        contact = frames[finger.value].contact()
        if contact is None:
            out[finger] = None
            continue
        if kin is None:
            kin = forward_kinematics(q)
        x, y = float(contact.point_pad[0]), float(contact.point_pad[1])
        a, b = x / PAD_RADIUS_M, y / PAD_RADIUS_M
        cb = math.cos(b)
        # The pad's normal (sin a cos b, sin b, cos a cos b) in the distal frame (R_DISTAL_PAD).
        n_distal = np.array([math.cos(a) * cb, math.sin(a) * cb, math.sin(b)])
        out[finger] = kin.R_palm_link[finger.value, 3] @ n_distal
    return out
