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

from collections.abc import Mapping
from enum import Enum

from dexskill.control.touch import SensedContact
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
