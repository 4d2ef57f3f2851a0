"""Model-free in-hand rotation through commanded virtual contact points (seed 001 §III-B, Algorithm 1).

The fingers are position-controlled, so a finger presses on the object only
because its commanded fingertip point — its *virtual contact point* P_i —
lies inside the object. Each iteration k:

1. read the direction R_k (clockwise, counter-clockwise or stop);
2. compute the working planes Π_i (fixed by the joint that is not an in-plane
   flexion, :mod:`dexskill.hands.working_plane`);
3. project the virtual points onto them — for each leading finger (index,
   middle) the thumb's point P_T as well;
4. leading fingers: P*_i = P_i ± ζ along the in-plane perpendicular to the
   segment P_i → P_T; the sign makes the points turn about the thumb in the
   commanded sense about the palm's y axis (counter-clockwise seen from +y is
   positive);
5. Δd_i from the force error e_i = F_i − F_d (below), and P_i,k+1 = P*_i moved
   by Δd_i along the line to P_T (positive Δd closes on the thumb);
6. the thumb, the supporting finger, only by Δd_T along the line to the
   leading fingers' mean point;
7. in-plane IK for all three; the hand moves only if every target lies in its
   finger's workspace. Otherwise nothing is commanded and the iteration
   reports the workspace limit.

The Δd law (docs/rotation.md): as printed,
Δd = 2λ(e + e²) for e ≤ 0 and −λe for e > 0 with Δd the change of the
distance; read literally it changes sign at e = −1 N. The text's intent is
implemented by default: too much force moves the point away from the thumb by
λe, too little moves it towards the thumb by 2λ(|e| + e²), faster, because
losing the object is worse than squeezing it. ``DeltaLaw.PRINTED`` keeps the
printed expression (with the printed sign: positive Δd towards the thumb) so
the two can be compared. Either way a step is bounded by ``max_step_m``.

Safety (beyond seed 001): a force above ``force_ceiling_n`` backs that finger off by
``backoff_m`` and suspends the rotation step for the iteration; a finger whose
force stays below ``contact_floor_n`` for ``lost_iterations`` iterations in a
row stops the controller (it holds its last targets) and reports the contact
lost. Joint targets are checked against the limits before they are sent.

Only joint positions and tactile frames are read, through
:class:`dexskill.devices.HandInterface`; the object's pose and shape are never
known.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from dexskill.control.direction import Direction
from dexskill.control.force_regulation import REGULATED_FINGERS, ForceRegulation
from dexskill.control.support import SupportMode, load_shared_targets, support_target
from dexskill.control.touch import contact_forces_n
from dexskill.core.errors import ConfigError
from dexskill.devices.hand_interface import HandInterface
from dexskill.devices.tactile import COLUMNS, ROWS, TEXEL_PITCH_M
from dexskill.hands.allegro import LOWER_LIMITS, UPPER_LIMITS, Finger, forward_kinematics
from dexskill.hands.working_plane import (
    IKStatus,
    default_tool_point,
    from_plane,
    solve_in_plane,
    to_plane,
)

_EDGE_CENTRES = np.array([(COLUMNS - 1) / 2, (ROWS - 1) / 2]) * TEXEL_PITCH_M
"""Pad coordinates [m] of the outermost texel centres, across and along: a barycentre cannot go beyond."""
_EDGE_CENTRES_XY = (float(_EDGE_CENTRES[0]), float(_EDGE_CENTRES[1]))

_PlaneAxes = tuple[list[float], list[float], list[float]]
"""A working plane's u and v axes (its frame's x and z) and origin in the palm frame, as floats."""


def _in_plane(x0: float, x1: float, x2: float, axes: _PlaneAxes) -> tuple[float, float]:
    """The palm-frame point (x0, x1, x2) [m] as (u, v) in a working plane [m].

    Plain floats: at the control rate numpy's per-call cost would dominate three 3-vectors.
    """
    a, c, o = axes
    return (
        (x0 - o[0]) * a[0] + (x1 - o[1]) * a[1] + (x2 - o[2]) * a[2],
        (x0 - o[0]) * c[0] + (x1 - o[1]) * c[1] + (x2 - o[2]) * c[2],
    )


_EDGE_GRACE_ITERATIONS = 6
_EDGE_MOTION_M = 5e-5

WEAK_GRIP_MARGIN_N = 1.5
"""How far below F_d a finger's force may sink before the turn stops (the default ``weak_grip_n``)."""

LEADING = (Finger.INDEX, Finger.MIDDLE)
SUPPORT = Finger.THUMB


class DeltaLaw(Enum):
    """Which form of the Δd force law runs: the intended one, or seed 001's as printed (docs/rotation.md)."""

    INTENDED = "intended"
    PRINTED = "printed"


class StepStatus(Enum):
    """What an iteration did."""

    MOVED = "moved"
    HELD = "held"  # a stop command: only the force adjustment ran
    WORKSPACE_LIMIT = "workspace-limit"
    SENSOR_EDGE = "sensor-edge"  # a contact reached the edge of its pad: turning on would lose it
    WEAK_GRIP = (
        "weak-grip"  # a finger's force fell below weak_grip_n: the turn waits, force regulation goes on
    )
    FORCE_CEILING = "force-ceiling"
    CONTACT_LOST = "contact-lost"


@dataclass(frozen=True)
class VirtualContactConfig:
    """Parameters of Algorithm 1 (SI units); defaults from seed 001 §IV."""

    regulation: ForceRegulation = field(default_factory=ForceRegulation)
    """F_d of each finger and the deadband around it, in which a finger's point stays."""
    lambda_m_per_n: float = 0.001
    zeta_m: float = 0.001
    law: DeltaLaw = DeltaLaw.INTENDED
    max_step_m: float = 0.002
    force_ceiling_n: float = 12.0
    backoff_m: float = 0.001
    contact_floor_n: float = 0.3
    lost_iterations: int = 5
    steps_per_iteration: int = 20
    weak_grip_n: float | None = None
    """Below this force on any finger the turn stops (a limit); None: 1.5 N below that finger's target.

    Near the end of a phase a leading finger runs into its joint limits and can no
    longer press: its force sinks while the turn goes on. Stopping once it is 1.5 N
    below its target ends the phase before the grip that holds the object weakens
    further (it bounds how far a finger falls short, one iteration late, not how far
    the thumb overshoots); the sweep (docs/rotation.md) still turns every object at
    least 15° each way. Measured from each finger's own target, so a shared load or a
    lower thumb target does not stop every turn.
    """
    edge_margin_m: float = 0.001
    """A barycentre this close to the outermost texel centres, and moving outwards, is at the pad's edge."""
    support: SupportMode = SupportMode.FORCE
    """What the thumb regulates: its own target, the balance of the leading fingers, or nothing."""
    support_gain: float = 1.0
    """The thumb's Δd relative to the leading fingers' (λ × this); a slow thumb limits drift."""
    support_deadband_n: float | None = 1.0
    """The thumb's own deadband [N] (None: the regulation's); a wide one lets it keep its point."""
    share_load: bool = False
    """Aim index and middle at 2 F_d / (1 + c), c = F_T / mean(F_I, F_M) read by touch each iteration.

    The thumb carries what the leading fingers push; with this target all three
    miss F_d by about the same amount instead of the thumb alone missing it by
    twice that (:func:`dexskill.control.support.shared_leading_target`).
    """

    def __post_init__(self) -> None:
        if not isinstance(self.regulation, ForceRegulation):
            raise ConfigError(f"regulation: expected a ForceRegulation, got {type(self.regulation).__name__}")
        lowest_n, highest_n = self.regulation.smallest_n, self.regulation.largest_n
        positive = {
            "lambda_m_per_n": self.lambda_m_per_n,
            "zeta_m": self.zeta_m,
            "max_step_m": self.max_step_m,
            "backoff_m": self.backoff_m,
        }
        for name, value in positive.items():
            if not (np.isfinite(value) and value > 0):
                raise ConfigError(f"{name} must be a finite number > 0, got {value}")
        if not (np.isfinite(self.force_ceiling_n) and self.force_ceiling_n > highest_n):
            raise ConfigError(
                f"force_ceiling_n ({self.force_ceiling_n}) must exceed every finger's F_d "
                f"(up to {highest_n:g} N)"
            )
        if not (0 <= self.contact_floor_n < lowest_n):
            raise ConfigError(
                f"contact_floor_n must lie in [0, {lowest_n:g}) N, below every F_d, "
                f"got {self.contact_floor_n}"
            )
        if self.lost_iterations < 1 or self.steps_per_iteration < 1:
            raise ConfigError("lost_iterations and steps_per_iteration must be at least 1")
        if self.weak_grip_n is not None and not (
            np.isfinite(self.weak_grip_n) and 0 <= self.weak_grip_n < lowest_n
        ):
            raise ConfigError(
                f"weak_grip_n must lie in [0, {lowest_n:g}) N, below every F_d, got {self.weak_grip_n}"
            )

    def weak_grip_threshold_n(self, target_n: float) -> float:
        """The force [N] below which a finger aiming at ``target_n`` stops the turn.

        ``weak_grip_n`` when given, else 1.5 N below the target (at least the contact floor).
        """
        if self.weak_grip_n is not None:
            return self.weak_grip_n
        return max(target_n - WEAK_GRIP_MARGIN_N, self.contact_floor_n)

    def target(self, finger: Finger) -> float:
        """F_d of ``finger`` [N], from :attr:`regulation`."""
        return self.regulation.target_for(finger)


def delta_d(error_n: float, config: VirtualContactConfig, *, deadband_n: float | None = None) -> float:
    """The adjustment Δd [m] of the distance to the thumb for a force error e = F − F_d [N].

    Positive Δd moves the virtual point towards the thumb (more force). Within
    the deadband (``config.regulation.deadband_n`` unless given) nothing moves; beyond it
    the law acts on the part of the error outside the band.
    """
    lam = config.lambda_m_per_n
    e = float(error_n)
    band = config.regulation.deadband_n if deadband_n is None else deadband_n
    if abs(e) <= band:
        return 0.0
    if deadband_n is not None:
        e -= np.sign(e) * band
    if config.law is DeltaLaw.PRINTED:
        raw = 2.0 * lam * (e + e * e) if e <= 0 else -lam * e
    else:
        raw = 2.0 * lam * (abs(e) + e * e) if e <= 0 else -lam * e
    return max(-config.max_step_m, min(config.max_step_m, float(raw)))


@dataclass(frozen=True, eq=False)
class IterationReport:
    """One iteration of Algorithm 1: what was read, decided and commanded."""

    iteration: int
    time_s: float
    direction: Direction
    status: StepStatus
    forces_n: dict[Finger, float]
    q_command: np.ndarray
    virtual_points_palm: dict[Finger, np.ndarray]
    blocked: tuple[Finger, ...] = ()
    reason: str = ""

    @property
    def moved(self) -> bool:
        return self.status in (StepStatus.MOVED, StepStatus.HELD, StepStatus.FORCE_CEILING)


@dataclass
class VirtualContactController:
    """Algorithm 1 on a :class:`HandInterface`.

    ``q_command`` (16,) are the joint targets the initial grasp left in
    place: their fingertip points are the first virtual contact points (the
    measured joints lie short of them, on the object's surface).
    """

    hand: HandInterface
    q_command: np.ndarray
    config: VirtualContactConfig = field(default_factory=VirtualContactConfig)
    iteration: int = field(init=False, default=0)
    stopped: bool = field(init=False, default=False)
    thumb_target_n: float | None = field(init=False, default=None)
    _points: dict[Finger, np.ndarray] = field(init=False, default_factory=dict)
    _low_count: dict[Finger, int] = field(init=False, default_factory=dict)
    _planes: dict[Finger, np.ndarray] = field(init=False, default_factory=dict)
    _planes_key: bytes = field(init=False, default=b"")
    _plane_axes: dict[Finger, _PlaneAxes] = field(init=False, default_factory=dict)
    _last_pad_points: dict[Finger, tuple[float, float] | None] = field(init=False, default_factory=dict)
    _last_direction: Direction = field(init=False, default=Direction.STOP)
    _same_direction: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        q = np.asarray(self.q_command, dtype=float)
        if q.shape != (16,) or not np.all(np.isfinite(q)):
            raise ConfigError(f"q_command must be 16 finite joint targets [rad], got shape {q.shape}")
        if np.any(q < LOWER_LIMITS - 1e-9) or np.any(q > UPPER_LIMITS + 1e-9):
            raise ConfigError("q_command lies beyond a joint limit")
        self.q_command = q.copy()
        kin = forward_kinematics(q)
        self._points = {f: kin.point(f, default_tool_point(f)) for f in REGULATED_FINGERS}
        self._low_count = dict.fromkeys(REGULATED_FINGERS, 0)

    # ------------------------------------------------------------------ sensing

    def forces(self) -> dict[Finger, float]:
        """The tactile contact force of each grasping finger [N] (0 without contact)."""
        return contact_forces_n(self.hand.tactile_frames(), REGULATED_FINGERS)

    def support_target_n(self, forces: dict[Finger, float]) -> float | None:
        """The thumb's force target this iteration [N]; None when it is to hold its point."""
        cfg = self.config
        bounds = (cfg.contact_floor_n, cfg.force_ceiling_n)
        return support_target(cfg.support, self.hand, REGULATED_FINGERS, cfg.target(SUPPORT), bounds_n=bounds)

    def leading_target_n(self, forces: dict[Finger, float], finger: Finger) -> float:
        """A leading finger's (index's or middle's) force target this iteration [N].

        Its F_d, or its share of the load when ``share_load``.
        """
        cfg = self.config
        if not cfg.share_load:
            return cfg.target(finger)
        own = {f: cfg.target(f) for f in LEADING}
        shared = load_shared_targets(
            forces, cfg.regulation, contact_floor_n=cfg.contact_floor_n, otherwise_n=own
        )
        return shared[finger]

    @property
    def virtual_points(self) -> dict[Finger, np.ndarray]:
        """The current virtual contact points P_i in the palm frame [m]."""
        return {f: p.copy() for f, p in self._points.items()}

    # ------------------------------------------------------------------ one iteration

    def _plane(self, finger: Finger) -> np.ndarray:
        return self._planes[finger]

    def _update_planes(self) -> None:
        """Π_i from the commanded joints, recomputed only when a plane-fixing joint changed.

        A plane is fixed by the finger's joint 0 (joints 12 and 13 for the thumb); in-plane IK
        never moves it, so during a rotation the planes are computed once.
        """
        key = self.q_command[[0, 4, 12, 13]].tobytes()
        if key != self._planes_key:
            kin = forward_kinematics(self.q_command)
            self._planes = {f: kin.T_palm_plane(f) for f in REGULATED_FINGERS}
            self._plane_axes = {
                f: (T[:3, 0].tolist(), T[:3, 2].tolist(), T[:3, 3].tolist()) for f, T in self._planes.items()
            }
            self._planes_key = key

    def _leading_point(
        self, finger: Finger, direction: Direction, force: float, target: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """P_i,k+1 for a leading finger as (u, v) in its plane [m], and that plane's pose (4, 4)."""
        cfg = self.config
        T = self._plane(finger)
        axes = self._plane_axes[finger]
        a, c, _o = axes
        # The finger's and the thumb's points, and the turn ŷ × r (ω = +y) as a direction, in Σ_i.
        x0, x1, x2 = self._points[finger].tolist()
        t0, t1, t2 = self._points[SUPPORT].tolist()
        pu, pv = _in_plane(x0, x1, x2, axes)
        tu, tv = _in_plane(t0, t1, t2, axes)
        rx, rz = x0 - t0, x2 - t2
        turn_u, turn_v = rz * a[0] - rx * a[2], rz * c[0] - rx * c[2]
        length = math.hypot(tu - pu, tv - pv)
        if length < 1e-6:
            raise ConfigError(f"{finger.label}'s virtual point coincides with the thumb's")
        du, dv = (tu - pu) / length, (tv - pv) / length
        # The in-plane perpendicular whose 3-D image turns the finger about the thumb positively
        # about the palm's y axis.
        nu, nv = -dv, du
        if nu * turn_u + nv * turn_v < 0:
            nu, nv = -nu, -nv
        shift = direction.value * cfg.zeta_m
        su, sv = pu + shift * nu, pv + shift * nv
        length_star = math.hypot(tu - su, tv - sv)
        step = delta_d(force - target, cfg)
        return np.array([su + step * (tu - su) / length_star, sv + step * (tv - sv) / length_star]), T

    def _support_point(self, force: float, target: float | None) -> tuple[np.ndarray, np.ndarray]:
        """The thumb's next point as (u, v) in its plane [m], and that plane's pose (4, 4).

        Moved by Δd_T towards the leading fingers' mean point; kept where it is when
        ``target`` [N] is None.
        """
        cfg = self.config
        T = self._plane(SUPPORT)
        axes = self._plane_axes[SUPPORT]
        x0, x1, x2 = self._points[SUPPORT].tolist()
        pu, pv = _in_plane(x0, x1, x2, axes)
        if target is None:
            return np.array([pu, pv]), T
        i0, i1, i2 = self._points[LEADING[0]].tolist()
        m0, m1, m2 = self._points[LEADING[1]].tolist()
        lu, lv = _in_plane(0.5 * (i0 + m0), 0.5 * (i1 + m1), 0.5 * (i2 + m2), axes)
        length = math.hypot(lu - pu, lv - pv)
        step = cfg.support_gain * delta_d(force - target, cfg, deadband_n=cfg.support_deadband_n)
        return np.array([pu + step * (lu - pu) / length, pv + step * (lv - pv) / length]), T

    def iterate(self, direction: Direction) -> IterationReport:
        """Run one iteration of Algorithm 1 and advance the hand by ``steps_per_iteration`` periods."""
        cfg = self.config
        forces = self.forces()
        self._update_planes()
        if self.stopped:
            return self._report(direction, StepStatus.CONTACT_LOST, forces, reason="controller stopped")
        for finger, force in forces.items():
            self._low_count[finger] = self._low_count[finger] + 1 if force < cfg.contact_floor_n else 0
        lost = tuple(f for f, n in self._low_count.items() if n >= cfg.lost_iterations)
        if lost:
            self.stopped = True
            names = ", ".join(f.label for f in lost)
            return self._report(direction, StepStatus.CONTACT_LOST, forces, lost, f"no contact on {names}")

        over = tuple(f for f in REGULATED_FINGERS if forces[f] > cfg.force_ceiling_n)
        edge = self._sensor_edge(direction)
        aims = {f: self.leading_target_n(forces, f) for f in LEADING} | {SUPPORT: cfg.target(SUPPORT)}
        weak = (
            tuple(f for f in REGULATED_FINGERS if forces[f] < cfg.weak_grip_threshold_n(aims[f]))
            if direction is not Direction.STOP
            else ()
        )
        if over:
            targets = self._backoff_points(over)
            status = StepStatus.FORCE_CEILING
        else:
            turn = Direction.STOP if edge or weak else direction
            targets = {f: self._leading_point(f, turn, forces[f], aims[f]) for f in LEADING}
            self.thumb_target_n = self.support_target_n(forces)
            targets[SUPPORT] = self._support_point(forces[SUPPORT], self.thumb_target_n)
            status = StepStatus.MOVED if direction is not Direction.STOP else StepStatus.HELD
            if edge:
                status = StepStatus.SENSOR_EDGE
            elif weak:
                status = StepStatus.WEAK_GRIP

        q_next, blocked = self._solve_joints(targets)
        if blocked == [SUPPORT] and SUPPORT not in over:
            # The thumb's own step is only its force adjustment Δd_T; at the edge of its workspace
            # it keeps its point, as a supporting finger does, and the turn goes on.
            T = self._plane(SUPPORT)
            targets[SUPPORT] = (to_plane(T, self._points[SUPPORT])[0], T)
            blocked = []
        if blocked:
            reason = ", ".join(f.label for f in blocked) + " would leave the workspace"
            self.hand.step(cfg.steps_per_iteration)
            return self._report(direction, StepStatus.WORKSPACE_LIMIT, forces, tuple(blocked), reason)
        if not ((q_next >= LOWER_LIMITS - 1e-9) & (q_next <= UPPER_LIMITS + 1e-9)).all():
            raise AssertionError(
                "IK returned a joint beyond its limit"
            )  # it never does: limits are its constraint
        q_next = np.clip(q_next, LOWER_LIMITS, UPPER_LIMITS)  # rounding at a limit, ≤ 1e-12 rad
        for finger, (uv, T) in targets.items():
            self._points[finger] = from_plane(T, uv)
        self.q_command = q_next
        self.hand.command_joints(q_next)
        self.hand.step(cfg.steps_per_iteration)
        self.iteration += 1
        if edge:
            names = ", ".join(f.label for f in edge)
            return self._report(direction, status, forces, edge, f"{names} contact at the edge of its pad")
        if weak and not over:
            names = ", ".join(f"{f.label} {forces[f]:.1f} N" for f in weak)
            return self._report(direction, status, forces, weak, f"grip too weak to turn on ({names})")
        return self._report(direction, status, forces, over, "force above the ceiling" if over else "")

    def _backoff_points(self, over: tuple[Finger, ...]) -> dict[Finger, tuple[np.ndarray, np.ndarray]]:
        """Each overloaded finger's point moved ``backoff_m`` away from its opposite, as (u, v) [m] in
        its plane with the plane's pose (4, 4); the others stay where they are and nothing turns."""
        targets = {}
        for finger in over:
            T = self._plane(finger)
            p, _ = to_plane(T, self._points[finger])
            other = (
                self._points[SUPPORT]
                if finger is not SUPPORT
                else np.mean([self._points[f] for f in LEADING], axis=0)
            )
            q_other, _ = to_plane(T, other)
            away = p - q_other
            targets[finger] = (p + self.config.backoff_m * away / np.linalg.norm(away), T)
        return targets

    def _solve_joints(
        self, targets: dict[Finger, tuple[np.ndarray, np.ndarray]]
    ) -> tuple[np.ndarray, list[Finger]]:
        """The joint targets (16,) [rad] that reach each finger's in-plane point, and the fingers
        whose point lies outside their workspace (their joints left as commanded)."""
        q_next = self.q_command.copy()
        blocked = []
        for finger, (uv, _T) in targets.items():
            result = solve_in_plane(finger, uv, self.q_command[finger.joints])
            if result.status is not IKStatus.REACHABLE or result.q is None:
                blocked.append(finger)
                continue
            q_next[finger.joints] = result.q
        return q_next, blocked

    def _sensor_edge(self, direction: Direction) -> tuple[Finger, ...]:
        """Fingers whose contact sits at the edge of the sensing area and moved outwards turning this way.

        Turning on would roll the contact off the pad: the force would read zero while the
        finger still presses, and the grasp would be lost to the controller's eyes.
        """
        frames = self.hand.tactile_frames()
        now: dict[Finger, tuple[float, float] | None] = {}
        for finger in REGULATED_FINGERS:
            contact = frames[finger.value].contact()
            now[finger] = (
                None if contact is None else (float(contact.point_pad[0]), float(contact.point_pad[1]))
            )
        # Two floats per finger at the control rate: plain Python, not numpy.
        margin = self.config.edge_margin_m
        limit_x, limit_y = _EDGE_CENTRES_XY[0] - margin, _EDGE_CENTRES_XY[1] - margin
        self._same_direction = self._same_direction + 1 if direction is self._last_direction else 0
        self._last_direction = direction
        out = []
        # Just after a reversal the pads' compliance can still carry a contact outwards by a hair:
        # judge only once the new direction has run for a few iterations, and only clear motion.
        if direction is not Direction.STOP and self._same_direction >= _EDGE_GRACE_ITERATIONS:
            for finger, point in now.items():
                before = self._last_pad_points.get(finger)
                if point is None or before is None:
                    continue
                x, y = abs(point[0]), abs(point[1])
                if (x >= limit_x and x > abs(before[0]) + _EDGE_MOTION_M) or (
                    y >= limit_y and y > abs(before[1]) + _EDGE_MOTION_M
                ):
                    out.append(finger)
        if not out:
            self._last_pad_points = now
        return tuple(out)

    def _report(
        self,
        direction: Direction,
        status: StepStatus,
        forces: dict[Finger, float],
        fingers: tuple[Finger, ...] = (),
        reason: str = "",
    ) -> IterationReport:
        return IterationReport(
            iteration=self.iteration,
            time_s=self.hand.time_s,
            direction=direction,
            status=status,
            forces_n=forces,
            q_command=self.q_command.copy(),
            virtual_points_palm=self.virtual_points,
            blocked=fingers,
            reason=reason,
        )
