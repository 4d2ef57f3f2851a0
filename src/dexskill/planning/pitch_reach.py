"""Whether a finger can put its tool point on a target at any distal pitch, on the whole pitch grid at once.

`solve_in_plane(..., nearest_pitch=True)` scans the pitch outwards one step at a
time and only then reports that no pitch is feasible: thousands of solutions.
`reach_status` evaluates the same grid in one numpy pass, and
`solve_nearest_pitch` finds the same pitch from it with only the final bisection.
"""

from __future__ import annotations

import numpy as np

from dexskill.hands import Finger
from dexskill.hands.allegro import JOINT_OFFSETS, LOWER_LIMITS, UPPER_LIMITS
from dexskill.hands.ik_status import IKStatus
from dexskill.hands.working_plane import LIMIT_TOLERANCE_RAD, IKResult, solve_in_plane

PITCH_GRID_STEP_RAD = float(np.deg2rad(0.25))
"""The grid's step [rad], the IK's own scan step."""
PITCH_GRID_RANGE_RAD = float(np.sum(UPPER_LIMITS[1:4] - LOWER_LIMITS[1:4]))
"""How far either way from the asked pitch the grid runs [rad]: every pitch the limits allow."""
FINE_POINTS = 16
"""Extra pitches within one step of the asked one, where the IK's secant search also looks."""
TOLERANCE_RAD = 1e-6
"""Joint-limit slack [rad], looser than the IK's 1e-9: a pitch it might accept is never ruled out."""

_STEPS = int(PITCH_GRID_RANGE_RAD / PITCH_GRID_STEP_RAD)
_SCAN = np.outer(np.arange(1, _STEPS + 1) * PITCH_GRID_STEP_RAD, [1.0, -1.0]).ravel()
"""The IK scan's pitch offsets in its order: one step up, one down, two up, …"""
_GRID = np.concatenate([_SCAN, np.linspace(-PITCH_GRID_STEP_RAD, PITCH_GRID_STEP_RAD, FINE_POINTS)])
"""The scan's offsets, then pitches within one step of the asked one [rad]."""


def _wrap_near(angle: np.ndarray, reference: float) -> np.ndarray:
    return reference + np.mod(angle - reference + np.pi, 2.0 * np.pi) - np.pi


def _feasible(
    finger: Finger, uv: np.ndarray, q_finger: np.ndarray, tool_distal: np.ndarray, pitch: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per pitch: some branch within the limits ± `TOLERANCE_RAD`; the same ± the IK's own
    tolerance; and a two-link solution at all."""
    i = finger.value
    base_z, l1, l2 = (float(JOINT_OFFSETS[i, j, 2]) for j in (1, 2, 3))
    ox, oz = float(tool_distal[0]), float(tool_distal[2])
    c, s = np.cos(pitch), np.sin(pitch)
    dx = float(uv[0]) - (ox * c + oz * s)
    dz = float(uv[1]) - (-ox * s + oz * c) - base_z
    c2 = (dx * dx + dz * dz - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    geometric = np.abs(c2) <= 1.0 + 1e-12
    loose = np.zeros_like(geometric)
    strict = np.zeros_like(geometric)
    lo, hi = LOWER_LIMITS[finger.joints], UPPER_LIMITS[finger.joints]
    r0, r1, r2, r3 = (float(v) for v in q_finger)
    if not (np.any(geometric) and lo[0] - LIMIT_TOLERANCE_RAD <= r0 <= hi[0] + LIMIT_TOLERANCE_RAD):
        return loose, strict, geometric
    c2 = np.clip(c2, -1.0, 1.0)
    heading = np.arctan2(dx, dz)
    for sign in (1.0, -1.0):
        t2 = sign * np.arccos(c2)
        t1 = heading - np.arctan2(l2 * np.sin(t2), l1 + l2 * c2)
        q = np.stack([_wrap_near(t1, r1), _wrap_near(t2, r2), np.zeros_like(t1)])
        q[2] = _wrap_near(pitch - q[0] - q[1], r3)
        excess = np.max(np.maximum(lo[1:, None] - q, q - hi[1:, None]), axis=0)
        loose |= geometric & (excess <= TOLERANCE_RAD)
        strict |= geometric & (excess <= LIMIT_TOLERANCE_RAD)
    return loose, strict, geometric


def reach_status(
    finger: Finger,
    p_plane_target: np.ndarray,
    q_finger: np.ndarray,
    tool_distal: np.ndarray,
    pitch_rad: float,
) -> IKStatus:
    """Whether some distal pitch near ``pitch_rad`` puts the tool point on the target within the limits.

    Args:
        finger: index, middle or ring (the thumb has no free pitch).
        p_plane_target: the tool point's target (u, v) in the finger's plane [m]. (2,)
        q_finger: the finger's current joints [rad], (4,): joint 0 fixes the plane,
            the others pick the branch of each angle as the IK does.
        tool_distal: the tool point in the distal link's frame [m]. (3,)
        pitch_rad: the pitch q1 + q2 + q3 asked for [rad]; the grid runs every pitch the
            limits allow either way from it.

    Returns:
        `IKStatus.REACHABLE` when a pitch of the grid reaches it within the limits,
        `IKStatus.OUTSIDE_LIMITS` when only beyond them, `IKStatus.OUT_OF_REACH` when at none.

    Raises:
        ValueError: ``finger`` is the thumb.
    """
    if finger is Finger.THUMB:
        raise ValueError("the thumb's in-plane IK has no free pitch")
    loose, _strict, geometric = _feasible(finger, p_plane_target, q_finger, tool_distal, pitch_rad + _GRID)
    if np.any(loose):
        return IKStatus.REACHABLE
    return IKStatus.OUTSIDE_LIMITS if np.any(geometric) else IKStatus.OUT_OF_REACH


def solve_nearest_pitch(
    finger: Finger,
    p_plane_target: np.ndarray,
    q_finger: np.ndarray,
    tool_distal: np.ndarray,
    pitch_rad: float,
) -> IKResult:
    """``solve_in_plane(..., pitch_rad=pitch_rad, nearest_pitch=True)``, found without its step-by-step scan.

    The grid says in one pass which of the scan's steps is the first feasible one;
    the same bisection towards ``pitch_rad`` then finds the same boundary. Where the
    IK's own search near ``pitch_rad`` (within one step) may decide, it is asked itself.

    Args:
        finger: index, middle or ring.
        p_plane_target: the tool point's target (u, v) in the finger's plane [m]. (2,)
        q_finger: the finger's current joints [rad], (4,).
        tool_distal: the tool point in the distal link's frame [m]. (3,)
        pitch_rad: the pitch q1 + q2 + q3 asked for [rad].

    Returns:
        The IK's result: the joints at the feasible pitch nearest ``pitch_rad``, or why none.

    Raises:
        ValueError: ``finger`` is the thumb.
    """
    if finger is Finger.THUMB:
        raise ValueError("the thumb's in-plane IK has no free pitch")
    uv = np.asarray(p_plane_target, dtype=float)
    direct = solve_in_plane(finger, uv, q_finger, tool_distal=tool_distal, pitch_rad=pitch_rad)
    if direct.q is not None:
        return direct
    loose, strict, geometric = _feasible(finger, uv, q_finger, tool_distal, pitch_rad + _GRID)
    if not np.any(loose):
        status = IKStatus.OUTSIDE_LIMITS if np.any(geometric) else IKStatus.OUT_OF_REACH
        return IKResult(status, None, uv)
    near = np.any(loose[-FINE_POINTS:])
    strict = strict[: len(_SCAN)]
    if near or not np.any(strict) or int(np.argmax(strict)) < 2:
        return solve_in_plane(
            finger, uv, q_finger, tool_distal=tool_distal, pitch_rad=pitch_rad, nearest_pitch=True
        )
    first = int(np.argmax(strict))
    inside = pitch_rad + float(_SCAN[first])
    outside = inside - float(np.sign(_SCAN[first])) * PITCH_GRID_STEP_RAD
    for _ in range(40):  # the IK's own bisection, on its own feasibility test
        mid = 0.5 * (inside + outside)
        if solve_in_plane(finger, uv, q_finger, tool_distal=tool_distal, pitch_rad=mid).q is None:
            outside = mid
        else:
            inside = mid
    found = solve_in_plane(finger, uv, q_finger, tool_distal=tool_distal, pitch_rad=inside)
    if found.q is None:  # a float's last bit apart from the IK's own test: let it search
        return solve_in_plane(
            finger, uv, q_finger, tool_distal=tool_distal, pitch_rad=pitch_rad, nearest_pitch=True
        )
    return found
