"""How hard the supporting finger, the thumb, should press (seed 001: "the Thumb works as supporting finger").

Index and middle lie side by side against the thumb. If all three pressed with
the same F_d, their normals would have to spread widely or friction would have
to carry the difference (docs/world.md, the tripod finding). The thumb can
instead take what the leading fingers push, measured by touch alone:

    F_T* = −(F_I n_I + F_M n_M) · n_T

with F the tactile forces and n the fingertips' outward normals at the tactile
barycentres (:mod:`dexskill.control.touch`) — no object model involved.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from enum import Enum

from dexskill.control.touch import SensedContact, sense_contacts
from dexskill.devices.hand_interface import HandInterface
from dexskill.hands.allegro import Finger


class SupportMode(Enum):
    """What the thumb regulates."""

    FORCE = "force"  # its own target, like the other fingers
    BALANCE = "balance"  # what the leading fingers push along its normal
    HOLD = "hold"  # nothing: it keeps its point (safety reactions apart)


def balance_force(
    contacts: Mapping[Finger, SensedContact | None], support: Finger = Finger.THUMB
) -> float | None:
    """F_T* [N] from the sensed contacts, or None unless the support and a leading finger all touch."""
    thumb = contacts.get(support)
    leading = [c for f, c in contacts.items() if f is not support]
    if thumb is None or not leading or any(c is None for c in leading):
        return None
    push = sum((c.force_n * c.normal_palm for c in leading if c is not None), start=0.0 * thumb.normal_palm)
    return float(-(push @ thumb.normal_palm))


SHARE_BOUNDS = (0.5, 2.0)
"""The thumb's share c that :func:`shared_leading_target` believes: beyond it the grasp is no tripod pinch."""


def shared_leading_target(thumb_n: float, leading_n: Sequence[float], target_n: float) -> float:
    """The leading fingers' target 2 F_d / (1 + c), F_d = ``target_n``, sharing the error with the thumb [N].

    c = F_T / mean(F_leading) is the thumb's share of the leading fingers' push,
    read by touch. The supporting thumb carries what they push, so all three at
    F_d is no static grasp; at this target the leading fingers sit as far below
    F_d as the thumb sits above it — with parallel normals and no help from friction,
    the smallest largest error the geometry allows (the statics floor of
    docs/rotation.md can be lower where friction helps). c is clipped to
    :data:`SHARE_BOUNDS`.
    """
    share = thumb_n / (sum(leading_n) / len(leading_n))
    share = min(max(share, SHARE_BOUNDS[0]), SHARE_BOUNDS[1])
    return 2.0 * target_n / (1.0 + share)


def support_target(
    mode: SupportMode,
    hand: HandInterface,
    fingers: Sequence[Finger],
    own_target_n: float,
    *,
    bounds_n: tuple[float, float] | None = None,
) -> float | None:
    """The thumb's force target [N] under ``mode``; None when it is to keep its point.

    BALANCE falls back to ``own_target_n`` while a finger has lost touch, and is
    clipped to ``bounds_n`` when given.
    """
    if mode is SupportMode.HOLD:
        return None
    if mode is SupportMode.FORCE:
        return own_target_n
    balance = balance_force(sense_contacts(hand.joint_positions(), hand.tactile_frames(), fingers))
    if balance is None:
        return own_target_n
    return balance if bounds_n is None else min(max(balance, bounds_n[0]), bounds_n[1])
