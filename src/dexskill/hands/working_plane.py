"""Working planes Π_i of the Allegro fingers and inverse kinematics inside them (seed 001 §III-B).

A finger moves a point of its fingertip (the *tool point*, in the distal-link
frame) inside its working plane, fixed by joint 0 (index, middle, ring) or
joint 13 (thumb); IK solves the in-plane joints. The fingers' redundancy is
resolved by the distal pitch q1 + q2 + q3, held unless infeasible. The outcome
is an :class:`IKResult` (:class:`~dexskill.hands.ik_status.IKStatus`): a pose
is never clipped to the limits silently. docs/world.md gives the strategy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dexskill.core.errors import ConfigError
from dexskill.hands.allegro import (
    JOINT_OFFSETS,
    LOWER_LIMITS,
    PAD_CENTRE_DISTAL,
    UPPER_LIMITS,
    Finger,
    forward_kinematics,
)
from dexskill.hands.ik_status import IKStatus

_PITCH_SCAN_STEP = np.deg2rad(0.25)
# Every pitch the joint limits allow, q1 + q2 + q3 ∈ [−0.60, 4.94] rad, is within this of any other.
_PITCH_SCAN_RANGE = float(np.sum(UPPER_LIMITS[1:4] - LOWER_LIMITS[1:4]))


@dataclass(frozen=True, eq=False)
class IKResult:
    """Outcome of an in-plane IK request; tests as true only when reachable.

    ``q`` (4,) holds the finger's joints [rad] when reachable, else None.
    ``p_plane_target`` (2,) is the requested point in plane coordinates [m]
    and ``off_plane_m`` how far a 3-D target lay from the plane (0 for 2-D
    requests).
    """

    status: IKStatus
    q: np.ndarray | None
    p_plane_target: np.ndarray
    off_plane_m: float = 0.0

    def __bool__(self) -> bool:
        return self.status is IKStatus.REACHABLE


def default_tool_point(finger: Finger) -> np.ndarray:
    """The pad centre in the distal-link frame.

    Args:
        finger: the finger.

    Returns:
        The tool point [m], shape (3,).
    """
    return np.asarray(PAD_CENTRE_DISTAL[finger.value].copy())


def _finite(values: np.ndarray) -> bool:
    # A handful of floats at the control rate: plain Python beats numpy's reduction machinery.
    return all(map(math.isfinite, values.tolist()))


def _finger_q(q: np.ndarray) -> np.ndarray:
    arr = np.asarray(q, dtype=float)
    if arr.shape != (4,) or not _finite(arr):
        raise ConfigError(f"a finger's joint vector must be 4 finite values, got {arr}")
    return arr


def _full_q(finger: Finger, q_finger: np.ndarray) -> np.ndarray:
    q = np.zeros(16)
    q[finger.joints] = q_finger
    return q


def plane_pose(finger: Finger, q_finger: np.ndarray) -> np.ndarray:
    """Pose of Σ_i in the palm frame.

    Args:
        finger: the finger.
        q_finger: the finger's joints [rad], shape (4,).

    Returns:
        The homogeneous transform, shape (4, 4) [m].

    Raises:
        ConfigError: ``q_finger`` is not 4 finite values.
    """
    return forward_kinematics(_full_q(finger, _finger_q(q_finger))).T_palm_plane(finger)


def to_plane(T_palm_plane: np.ndarray, p_palm: np.ndarray) -> tuple[np.ndarray, float]:
    """Project a palm-frame point onto Π.

    Args:
        T_palm_plane: pose of Σ_i in the palm frame, shape (4, 4).
        p_palm: the point in the palm frame [m], shape (3,).

    Returns:
        Its plane coordinates (u, v) [m], shape (2,), and its signed distance
        from the plane [m].
    """
    R, t = T_palm_plane[:3, :3], T_palm_plane[:3, 3]
    local = R.T @ (np.asarray(p_palm, dtype=float) - t)
    return np.array([local[0], local[2]]), float(local[1])


def from_plane(T_palm_plane: np.ndarray, p_plane: np.ndarray, *, normal_offset_m: float = 0.0) -> np.ndarray:
    """A point of Π in the palm frame.

    Args:
        T_palm_plane: pose of Σ_i in the palm frame, shape (4, 4).
        p_plane: plane coordinates (u, v) [m], shape (2,).
        normal_offset_m: offset along the plane's normal [m].

    Returns:
        The point in the palm frame [m], shape (3,).
    """
    u, v = np.asarray(p_plane, dtype=float)
    return np.asarray(T_palm_plane[:3, :3] @ np.array([u, normal_offset_m, v]) + T_palm_plane[:3, 3])


def _rotate(offset: np.ndarray, angle: float | np.ndarray) -> np.ndarray:
    """In-plane image of a distal-frame (x, z) offset after a rotation by ``angle`` about y."""
    c, s = np.cos(angle), np.sin(angle)
    ox, oz = offset
    return np.stack([ox * c + oz * s, -ox * s + oz * c], axis=-1)


def in_plane_point(finger: Finger, q_finger: np.ndarray, tool_distal: np.ndarray) -> np.ndarray:
    """Plane coordinates of the tool point for the finger's joints, by the planar chain.

    Args:
        finger: the finger.
        q_finger: the finger's joints [rad], shape (4,).
        tool_distal: the tool point in the distal-link frame [m], shape (3,).

    Returns:
        (u, v) [m], shape (2,).

    Raises:
        ConfigError: ``q_finger`` is not 4 finite values.
    """
    q = _finger_q(q_finger)
    tool = np.asarray(tool_distal, dtype=float)
    if finger is Finger.THUMB:
        base = np.array([0.0, JOINT_OFFSETS[3, 2, 2]])
        l1 = JOINT_OFFSETS[3, 3, 2]
        a1 = q[2]
        j_last = base + l1 * np.array([np.sin(a1), np.cos(a1)])
        return np.asarray(j_last + _rotate(tool[[0, 2]], q[2] + q[3]))
    i = finger.value
    base = np.array([0.0, JOINT_OFFSETS[i, 1, 2]])
    l1, l2 = JOINT_OFFSETS[i, 2, 2], JOINT_OFFSETS[i, 3, 2]
    a1, a2 = q[1], q[1] + q[2]
    j3 = base + l1 * np.array([np.sin(a1), np.cos(a1)]) + l2 * np.array([np.sin(a2), np.cos(a2)])
    return np.asarray(j3 + _rotate(tool[[0, 2]], q[1] + q[2] + q[3]))


def _two_link(d: np.ndarray | tuple[float, float], l1: float, l2: float) -> list[tuple[float, float]] | None:
    """Both (θ1, θ2) with l1·e(θ1) + l2·e(θ1+θ2) = d, e(a) = (sin a, cos a); None out of reach."""
    # Scalar math on floats: this runs several times per IK call, at the control rate.
    dx, dz = float(d[0]), float(d[1])
    c2 = (dx * dx + dz * dz - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    if c2 > 1.0 + 1e-12 or c2 < -1.0 - 1e-12:
        return None
    c2 = min(1.0, max(-1.0, c2))
    heading = math.atan2(dx, dz)
    out = []
    for t2 in (math.acos(c2), -math.acos(c2)):
        t1 = heading - math.atan2(l2 * math.sin(t2), l1 + l2 * c2)
        out.append((t1, t2))
    return out


def _wrap_near(angle: float, reference: float) -> float:
    return reference + (angle - reference + math.pi) % (2 * math.pi) - math.pi


LIMIT_TOLERANCE_RAD = 1e-9
"""How far beyond a limit a solution may land by rounding; it is then put on the limit.

A pose sitting on a joint stop (the tripod preshape has one) solves to that stop
± a few 1e-16 rad. Without this tolerance such a pose reads as infeasible and IK
falls back to scanning the pitch on every call. It equals the hand interface's
own tolerance for a target (``World`` accepts 1e-9 rad beyond a limit).
"""


_LO = [LOWER_LIMITS[4 * i : 4 * i + 4].tolist() for i in range(4)]
_HI = [UPPER_LIMITS[4 * i : 4 * i + 4].tolist() for i in range(4)]

Solution = tuple[float, float, float, float]
"""A finger's four joints [rad] as plain floats: IK builds and compares many at the control rate."""


def _within(q: Sequence[float], finger: Finger) -> bool:
    # Four floats: plain Python compares them several times faster than two numpy reductions.
    tol = LIMIT_TOLERANCE_RAD
    lo, hi = _LO[finger.value], _HI[finger.value]
    return all(a - tol <= v <= b + tol for v, a, b in zip(q, lo, hi, strict=True))


def _finger_solutions(
    finger: Finger, target: np.ndarray, pitch: float, q_now: np.ndarray, tool_xz: np.ndarray
) -> tuple[list[Solution], bool]:
    """Joint vectors reaching ``target`` with distal pitch ``pitch``; and whether any is geometric."""
    i = finger.value
    l1, l2 = _L1[i], _L2[i]
    c, s = math.cos(pitch), math.sin(pitch)
    ox, oz = float(tool_xz[0]), float(tool_xz[1])
    # The last joint's position: the target less the tool offset turned by the pitch (see _rotate).
    j3 = (float(target[0]) - (ox * c + oz * s), float(target[1]) - (-ox * s + oz * c) - _BASE_Z[i])
    pairs = _two_link(j3, l1, l2)
    if pairs is None:
        return [], False
    q0, r1, r2, r3 = q_now.tolist()
    sols = []
    for t1, t2 in pairs:
        q1 = _wrap_near(t1, r1)
        q2 = _wrap_near(t2, r2)
        q3 = _wrap_near(pitch - q1 - q2, r3)
        sols.append((q0, q1, q2, q3))
    return sols, True


_BASE_Z = [float(JOINT_OFFSETS[i, 1, 2]) for i in range(3)]
_L1 = [float(JOINT_OFFSETS[i, 2, 2]) for i in range(3)]
_L2 = [float(JOINT_OFFSETS[i, 3, 2]) for i in range(3)]


def _pick(sols: Sequence[Sequence[float]], q_now: np.ndarray, finger: Finger) -> np.ndarray | None:
    ok = [s for s in sols if _within(s, finger)]
    if not ok:
        return None
    if len(ok) == 1:
        best = ok[0]
    else:
        now = q_now.tolist()
        best = min(ok, key=lambda s: sum((a - b) ** 2 for a, b in zip(s, now, strict=True)))
    return np.clip(np.array(best), LOWER_LIMITS[finger.joints], UPPER_LIMITS[finger.joints])


def solve_in_plane(
    finger: Finger,
    p_plane_target: np.ndarray,
    q_finger: np.ndarray,
    *,
    tool_distal: np.ndarray | None = None,
    pitch_rad: float | None = None,
    nearest_pitch: bool = False,
) -> IKResult:
    """Joints that put the tool point at ``p_plane_target`` in the finger's current plane.

    Args:
        finger: the finger.
        p_plane_target: the target (u, v) [m], shape (2,).
        q_finger: the current pose [rad], shape (4,): it fixes the plane and
            picks among solutions.
        tool_distal: the tool point in the distal-link frame [m], shape (3,);
            default `default_tool_point`.
        pitch_rad: a distal pitch q1 + q2 + q3 to reach [rad] instead of holding
            the current one (index, middle, ring only).
        nearest_pitch: when no pose within the limits has ``pitch_rad``, use the
            feasible pitch nearest to it, found as when holding the current one.

    Returns:
        The joints when reachable, else out of reach or outside the limits.

    Raises:
        ConfigError: a pose, target or tool point that is not finite or of the
            wrong shape.
    """
    q_now = _finger_q(q_finger)
    target = np.asarray(p_plane_target, dtype=float)
    if target.shape != (2,) or not _finite(target):
        raise ConfigError(f"p_plane_target must be 2 finite plane coordinates [m], got {target}")
    tool = default_tool_point(finger) if tool_distal is None else np.asarray(tool_distal, dtype=float)
    if tool.shape != (3,) or not _finite(tool):
        raise ConfigError(f"tool_distal must be a finite 3-vector [m], got {tool}")
    tool_xz = tool[[0, 2]]
    if finger is Finger.THUMB:
        return _solve_thumb(target, q_now, tool_xz)
    pitch_now = float(q_now[1] + q_now[2] + q_now[3]) if pitch_rad is None else float(pitch_rad)
    sols, geometric = _finger_solutions(finger, target, pitch_now, q_now, tool_xz)
    best = _pick(sols, q_now, finger)
    if best is not None:
        return IKResult(IKStatus.REACHABLE, best, target)
    if pitch_rad is not None and not nearest_pitch:
        status = IKStatus.OUTSIDE_LIMITS if geometric else IKStatus.OUT_OF_REACH
        return IKResult(status, None, target)
    i = finger.value
    reach = JOINT_OFFSETS[i, 2, 2] + JOINT_OFFSETS[i, 3, 2] + float(np.hypot(*tool_xz))
    if np.hypot(target[0], target[1] - JOINT_OFFSETS[i, 1, 2]) > reach:
        return IKResult(IKStatus.OUT_OF_REACH, None, target)
    at_limit = _limit_pitch(finger, target, q_now, tool_xz, pitch_now, sols)
    if at_limit is not None:
        return IKResult(IKStatus.REACHABLE, at_limit, target)
    return _scan_pitch(finger, target, q_now, tool_xz, pitch_now, geometric)


def _limit_pitch(
    finger: Finger,
    target: np.ndarray,
    q_now: np.ndarray,
    tool_xz: np.ndarray,
    pitch_now: float,
    sols: list[Solution],
) -> np.ndarray | None:
    """The pose at the nearest pitch that puts a violated joint on its limit, when it lies within a scan step.

    A finger running along a joint stop (a rotation pushes it there) needs a new
    pitch at every step; the scan and its bisection cost ~80 solutions each time.
    The boundary the bisection converges to is where the violating joint equals
    its limit: a secant search on the pitch finds it in a few solutions. Anything
    it does not settle is left to the scan.
    """
    lo, hi = LOWER_LIMITS[finger.joints], UPPER_LIMITS[finger.joints]
    best: tuple[float, np.ndarray] | None = None
    for branch, sol in enumerate(sols):
        for j in (1, 2, 3):
            limit = float(lo[j]) if sol[j] < lo[j] else float(hi[j]) if sol[j] > hi[j] else None
            if limit is None:
                continue

            def excess(pitch: float, branch: int = branch, j: int = j, limit: float = limit) -> float | None:
                cand, _geo = _finger_solutions(finger, target, pitch, q_now, tool_xz)
                return None if len(cand) <= branch else float(cand[branch][j]) - limit

            p0, p1 = pitch_now, pitch_now + 1e-4
            f0, f1 = float(sol[j]) - limit, excess(p1)
            for _ in range(12):
                if f1 is None or f1 == f0:
                    break
                p0, p1, f0 = p1, p1 - f1 * (p1 - p0) / (f1 - f0), f1
                f1 = excess(p1)
                if f1 is not None and abs(f1) < 1e-13:
                    break
            if f1 is None or abs(f1) >= 1e-12 or abs(p1 - pitch_now) > _PITCH_SCAN_STEP:
                continue
            found = _pick(_finger_solutions(finger, target, p1, q_now, tool_xz)[0], q_now, finger)
            if found is not None and (best is None or abs(p1 - pitch_now) < best[0]):
                best = (abs(p1 - pitch_now), found)
    return None if best is None else best[1]


def _scan_pitch(
    finger: Finger,
    target: np.ndarray,
    q_now: np.ndarray,
    tool_xz: np.ndarray,
    pitch_now: float,
    geometric: bool,
) -> IKResult:
    """The feasible pitch nearest the current one, by a scan outwards and bisection at the boundary."""
    steps = int(_PITCH_SCAN_RANGE / _PITCH_SCAN_STEP)
    for k in range(1, steps + 1):
        for sign in (1.0, -1.0):
            pitch = pitch_now + sign * k * _PITCH_SCAN_STEP
            sols, geo = _finger_solutions(finger, target, pitch, q_now, tool_xz)
            geometric = geometric or geo
            if _pick(sols, q_now, finger) is None:
                continue
            inside, outside = pitch, pitch - sign * _PITCH_SCAN_STEP
            for _ in range(40):
                mid = 0.5 * (inside + outside)
                mid_sols, _geo = _finger_solutions(finger, target, mid, q_now, tool_xz)
                if _pick(mid_sols, q_now, finger) is None:
                    outside = mid
                else:
                    inside = mid
            sols, _geo = _finger_solutions(finger, target, inside, q_now, tool_xz)
            best = _pick(sols, q_now, finger)
            assert best is not None  # `inside` is feasible by construction
            return IKResult(IKStatus.REACHABLE, best, target)
    status = IKStatus.OUTSIDE_LIMITS if geometric else IKStatus.OUT_OF_REACH
    return IKResult(status, None, target)


def _solve_thumb(target: np.ndarray, q_now: np.ndarray, tool_xz: np.ndarray) -> IKResult:
    base = np.array([0.0, JOINT_OFFSETS[3, 2, 2]])
    l1 = float(JOINT_OFFSETS[3, 3, 2])
    l2 = float(np.hypot(*tool_xz))
    # The tool offset makes the second link's direction lead joint 15 by alpha.
    alpha = float(np.arctan2(tool_xz[0], tool_xz[1]))
    pairs = _two_link(target - base, l1, l2)
    if pairs is None:
        return IKResult(IKStatus.OUT_OF_REACH, None, target)
    q12, q13, r14, r15 = q_now.tolist()
    sols = []
    for t1, t2 in pairs:
        sols.append((q12, q13, _wrap_near(t1, r14), _wrap_near(t2 - alpha, r15)))
    best = _pick(sols, q_now, Finger.THUMB)
    if best is None:
        return IKResult(IKStatus.OUTSIDE_LIMITS, None, target)
    return IKResult(IKStatus.REACHABLE, best, target)


def solve_point(
    finger: Finger,
    p_palm_target: np.ndarray,
    q_finger: np.ndarray,
    *,
    tool_distal: np.ndarray | None = None,
    pitch_rad: float | None = None,
) -> IKResult:
    """IK for a palm-frame point: projected onto the current plane Π_i, then :func:`solve_in_plane`.

    Args:
        finger: the finger.
        p_palm_target: the target in the palm frame [m], shape (3,).
        q_finger: the current pose [rad], shape (4,).
        tool_distal: the tool point in the distal-link frame [m], shape (3,);
            default `default_tool_point`.
        pitch_rad: a distal pitch to reach [rad] instead of holding the current one.

    Returns:
        As `solve_in_plane`, with ``off_plane_m`` the target's distance from the plane.

    Raises:
        ConfigError: a pose, target or tool point that is not finite or of the
            wrong shape.
    """
    p = np.asarray(p_palm_target, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ConfigError(f"p_palm_target must be a finite 3-vector [m], got {p}")
    T = plane_pose(finger, q_finger)
    uv, off = to_plane(T, p)
    result = solve_in_plane(finger, uv, q_finger, tool_distal=tool_distal, pitch_rad=pitch_rad)
    return IKResult(result.status, result.q, result.p_plane_target, off_plane_m=off)


def in_workspace(
    finger: Finger, p_plane_target: np.ndarray, q_finger: np.ndarray, *, tool_distal: np.ndarray | None = None
) -> bool:
    """Whether the finger can put its tool point at (u, v) in its plane within its joint limits.

    Args:
        finger: the finger.
        p_plane_target: the target (u, v) [m], shape (2,).
        q_finger: the current pose [rad], shape (4,).
        tool_distal: the tool point in the distal-link frame [m]; default
            `default_tool_point`.

    Returns:
        True when `solve_in_plane` finds a reachable pose.
    """
    return bool(solve_in_plane(finger, p_plane_target, q_finger, tool_distal=tool_distal))
