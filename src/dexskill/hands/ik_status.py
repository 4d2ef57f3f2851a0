"""The outcome of an inverse-kinematics request, shared by the Allegro's and the human hand's IK."""

from __future__ import annotations

from enum import Enum


class IKStatus(Enum):
    """Outcome of an IK request: reached, reachable only outside the joint limits, or out of reach.

    The values are the words the error messages print (``UnreachableTarget``
    quotes them).
    """

    REACHABLE = "reachable"
    OUTSIDE_LIMITS = "outside-limits"
    OUT_OF_REACH = "out-of-reach"
