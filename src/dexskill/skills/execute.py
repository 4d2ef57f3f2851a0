"""Run a transfer plan in the world: position-controlled fingers apply force targets through virtual points.

Seed 001's law, generalised from one Δd per finger to a force target per contact: each
touching finger is commanded to a virtual contact point inside the object, its nominal
tip path pushed along the planned contact normal by a depth d that the tactile force
error adjusts every control period. The control reads joints and touch only
(:class:`dexskill.devices.HandInterface`); the object's pose is read for the metrics.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from dexskill.devices.tactile import DEFAULT_THRESHOLD_N as TOUCH_THRESHOLD_N
from dexskill.hands.allegro import FINGERS
from dexskill.sim import World, WorldConfig
from dexskill.sim.recorder import Recorder
from dexskill.sim.world import RELEASE_RAMP_S
from dexskill.skills.execute_kernels import after_step, control_period
from dexskill.skills.hand_ik import HandIK
from dexskill.skills.transfer import TransferPlan

FloatArray = NDArray[np.float64]

PRESS_GAIN = 0.05
"""How much a finger's commanded press grows per newton of tactile force error per period [-]."""

PRESS_RANGE_N = (0.0, 20.0)
"""The commanded press [N]."""

TOUCH_FORCE_N = 0.5
"""The press a finger starts with when its contact begins [N]."""

RELEASE_DELAY_S = 0.3
"""How long every planned contact has touched before the support lets go of the object [s]."""

LOST_CONTACT_N = 0.05
"""Below this tactile force a touching finger has lost its contact [N] ..."""

LOST_CONTACT_S = 0.25
"""... when it stays below it this long [s]."""

PAD_NORMAL_EVERY = 10
"""The support's pad normals are read from the joints every this many periods (they turn slowly)."""

SETTLE_S = 0.2
"""Force errors are judged once a contact has touched this long [s]."""

TAKE_S = 0.3
"""How long after the support has gone the grasp has taken the object, and its motion is judged [s]."""

ROLL_TRACK_EVERY = 5
"""On a roll, the tips' material motion is read from the joints every this many periods (15 ms on
the Allegro): every 10 left the counter-clockwise roll on seed 8's cyl-1 at 0.87-0.90 of its plan,
the thumb's joint 12 at its limit; every 5, 0.98 (user 0)."""

ROLL_TRACK_GAIN = 0.3
"""The share of its rolling tip's lag behind its planned material path that each reading adds
to the finger's joint offset [-] (an integral action: the servos give under the contact's load)."""


LIMIT_MARGIN_RAD = 0.005
"""A joint command this near its limit counts as at it [rad]."""

ROLL_DAMPING_M2 = 2.5e-5
"""The damping of the least-squares step from a tip's lag to its joints [m²] (5 mm squared)."""


def _rotvecs(rotations: FloatArray) -> FloatArray:
    """The rotation vectors of rotation matrices turning by well under π [rad] (k, 3).

    scipy's ``Rotation`` does the same in ten times the time, which a reading every few
    periods cannot spare.
    """
    skew = np.stack(
        [
            rotations[:, 2, 1] - rotations[:, 1, 2],
            rotations[:, 0, 2] - rotations[:, 2, 0],
            rotations[:, 1, 0] - rotations[:, 0, 1],
        ],
        axis=1,
    )
    cos = np.clip((np.trace(rotations, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    sin = np.sin(angle)
    scale = np.where(sin > 1e-9, angle / np.where(sin > 1e-9, 2.0 * sin, 1.0), 0.5)
    return np.asarray(skew * scale[:, None])


def material_path_m(
    centres: FloatArray, rotations: FloatArray, normals: FloatArray, radius_m: float
) -> FloatArray:
    """How far a tip's material at its contact has moved, summed step by step, palm frame [m] (k, 3).

    A rigid tip that rolls without slip carries the object's surface with its material at
    the contact, a pad radius along the contact's inward normal from its centre: each step
    adds the centre's motion and the tip's turn about it, taken at that point.

    Args:
        centres: the tip's centre [m] (k, 3).
        rotations: the tip's orientation (k, 3, 3).
        normals: the contact's inward normal (k, 3).
        radius_m: the pad radius [m].

    Returns:
        The summed motion, zero at the first row.
    """
    out = np.zeros_like(centres)
    if len(centres) < 2:
        return out
    turn = _rotvecs(np.einsum("kij,kmj->kim", rotations[1:], rotations[:-1]))
    contact = 0.5 * (centres[1:] + centres[:-1]) + radius_m * 0.5 * (normals[1:] + normals[:-1])
    arm = contact - 0.5 * (centres[1:] + centres[:-1])
    out[1:] = np.cumsum(centres[1:] - centres[:-1] + np.cross(turn, arm), axis=0)
    return out


@dataclass(frozen=True, eq=False)
class ExecutionResult:
    """How a run of a plan went, with its time series for plots.

    Attributes:
        skill, hand, object: what ran.
        completed: the run reached the plan's end without a drop or a lost contact.
        reason: why it ended early; None when completed.
        dropped: the object fell.
        position_rms_mm, rotation_rms_deg: the object's pose against the plan while the
            hand carries it (RMS).
        final_position_error_mm, final_rotation_error_deg: the same at the last carried sample.
        force_error_rms_n, force_error_max_n: tactile force against target over settled contacts.
        wall_s: how long the run took, building the world included [s].
        real_time_factor: simulated time over the control loop's wall time.
        take_position_mm, take_rotation_deg: how far the object settled from its planned
            pose when the grasp took it, :data:`TAKE_S` after the support had gone; the
            errors above are of the motion from there.
        t_s: control periods' times [s] (n,).
        object_pos_palm, planned_pos_palm: achieved and planned positions [m] (n, 3).
        rotation_deg, planned_rotation_deg: achieved and planned rotation from the start [deg] (n,).
        force_n, target_n: tactile force and target per plan column [N] (n, c).
        active: whether each column touches (n, c).
        carried: whether the hand carries the object at each period (n,).
        judged: the periods the motion errors are taken over (n,): carried, from the take on.
        object_quat_palm, planned_quat_palm: achieved and planned orientations, w x y z (n, 4).
        press_n: each finger's commanded press along its contact normal [N] (n, c).
        fingers: the finger of each column, by name.
    """

    skill: str
    hand: str
    object: str
    completed: bool
    reason: str | None
    dropped: bool
    position_rms_mm: float
    rotation_rms_deg: float
    final_position_error_mm: float
    final_rotation_error_deg: float
    force_error_rms_n: float
    force_error_max_n: float
    wall_s: float
    real_time_factor: float
    take_position_mm: float
    take_rotation_deg: float
    t_s: FloatArray = field(repr=False)
    object_pos_palm: FloatArray = field(repr=False)
    planned_pos_palm: FloatArray = field(repr=False)
    rotation_deg: FloatArray = field(repr=False)
    planned_rotation_deg: FloatArray = field(repr=False)
    force_n: FloatArray = field(repr=False)
    target_n: FloatArray = field(repr=False)
    active: NDArray[np.bool_] = field(repr=False)
    carried: NDArray[np.bool_] = field(repr=False)
    press_n: FloatArray = field(repr=False)
    fingers: tuple[str, ...] = ()
    judged: NDArray[np.bool_] = field(repr=False, default_factory=lambda: np.zeros(0, dtype=bool))
    object_quat_palm: FloatArray = field(repr=False, default_factory=lambda: np.zeros((0, 4)))
    planned_quat_palm: FloatArray = field(repr=False, default_factory=lambda: np.zeros((0, 4)))

    def to_json(self) -> dict[str, Any]:
        """The run's figures: the keys of ``dexskill skill run --json``."""
        return {
            "skill": self.skill,
            "hand": self.hand,
            "object": self.object,
            "completed": self.completed,
            "reason": self.reason,
            "position_rms_mm": round(self.position_rms_mm, 4),
            "rotation_rms_deg": round(self.rotation_rms_deg, 4),
            "final_position_error_mm": round(self.final_position_error_mm, 4),
            "final_rotation_error_deg": round(self.final_rotation_error_deg, 4),
            "force_error_rms_n": round(self.force_error_rms_n, 4),
            "force_error_max_n": round(self.force_error_max_n, 4),
            "dropped": self.dropped,
            "take_position_mm": round(self.take_position_mm, 4),
            "take_rotation_deg": round(self.take_rotation_deg, 4),
            "real_time_factor": round(self.real_time_factor, 2),
        }


def _angle_deg(q_a: FloatArray, q_b: FloatArray) -> FloatArray:
    """The rotation angle between unit quaternions, row by row [deg]."""
    dot = np.abs(np.einsum("ij,ij->i", np.broadcast_to(q_a, q_b.shape), q_b))
    return np.asarray(np.degrees(2.0 * np.arccos(np.clip(dot, 0.0, 1.0))))


def _relative(q_from: FloatArray, q_to: FloatArray) -> FloatArray:
    """Each rotation of ``q_to`` (n, 4) expressed relative to ``q_from`` (4,), as quaternions w x y z."""
    base = Rotation.from_quat(q_from, scalar_first=True)
    return np.asarray((base.inv() * Rotation.from_quat(q_to, scalar_first=True)).as_quat(scalar_first=True))


def _release_time(plan: TransferPlan) -> float:
    """When the support lets go: every column that ever touches has touched for :data:`RELEASE_DELAY_S`.

    Never, for a plan whose object stays on its support (``support_kept``).
    """
    if plan.support_kept:
        return float("inf")
    touching = plan.active.sum(axis=1)
    full = np.flatnonzero(touching == touching.max())
    return float(plan.t_s[full[0]]) + RELEASE_DELAY_S


def _rehold_time(plan: TransferPlan, release_s: float) -> float:
    """When the support takes the object back: fewer than two contacts remain after the release."""
    after = (plan.t_s > release_s) & (plan.active.sum(axis=1) < 2)
    rows = np.flatnonzero(after)
    return float(plan.t_s[rows[0]]) if rows.size else np.inf


def surface_path_m(plan: TransferPlan) -> FloatArray:
    """How far the object's surface at each planned contact moves, summed, palm frame [m] (m, c, 3).

    The object's velocity at the contact point, not the contact's own motion over the
    surface: a tip that rolls over the object without slip moves its material at the
    contact as far as this. Steps where the contact is unknown (NaN) add nothing.

    Args:
        plan: the plan.

    Returns:
        The summed motion, zero at the first sample.
    """
    m, cols = plan.active.shape
    out = np.zeros((m, cols, 3))
    if m < 2:
        return out
    R_plan = Rotation.from_quat(plan.object_quat_palm, scalar_first=True)
    pos = plan.object_pos_palm
    contact = pos[:, None, :] + np.einsum("mij,mcj->mci", R_plan.as_matrix(), plan.points_obj)
    turn = (R_plan[1:] * R_plan[:-1].inv()).as_rotvec()
    centre = 0.5 * (pos[1:] + pos[:-1])
    for col in range(cols):
        arm = 0.5 * (contact[1:, col] + contact[:-1, col]) - centre
        out[1:, col] = np.cumsum(np.nan_to_num(pos[1:] - pos[:-1] + np.cross(turn, arm)), axis=0)
    return out


def _track_tips(
    ik: HandIK,
    q_measured: FloatArray,
    t_s: float,
    fingers: tuple[int, ...],
    active: NDArray[np.bool_],
    normals_palm: FloatArray,
    plan_t_s: FloatArray,
    surface_path: FloatArray,
    last_reading: list[tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None],
    lag: FloatArray,
    offset: FloatArray,
    q_nominal: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
) -> None:
    """Read the tips' material motion from the joints; ``lag``, ``offset``, ``last_reading`` updated.

    Args:
        ik: the hand's kinematics.
        q_measured: the measured joints [rad] (16,).
        t_s: the period's time [s].
        fingers: each column's finger.
        active: whether each column touches now (c,).
        normals_palm: the planned contact normals now, palm frame (c, 3).
        plan_t_s: the plan's sample times [s] (m,).
        surface_path: the object's planned surface motion at each contact
            (:func:`surface_path_m`) [m] (m, c, 3).
        last_reading: per column, the planned surface motion, tip centre, orientation and
            normal at its last reading; None where it did not touch.
        lag: each column's summed lag behind the surface's planned motion [m] (c, 3).
        offset: the joint offsets [rad] (16,).
        q_nominal: the plan's joints now [rad] (16,).
        lower, upper: the joint limits [rad] (16,).
    """
    arms = np.zeros((4, 3))
    for col, f in enumerate(fingers):
        arms[f] = ik.pad_radius_m[f] * normals_palm[col]
    centres, turns, jacobians = ik.material_jacobians(q_measured, arms)
    row = int(np.clip(np.searchsorted(plan_t_s, t_s, side="right") - 1, 0, len(plan_t_s) - 2))
    frac = float(np.clip((t_s - plan_t_s[row]) / (plan_t_s[row + 1] - plan_t_s[row]), 0.0, 1.0))
    surface_now = (1.0 - frac) * surface_path[row] + frac * surface_path[row + 1]
    for col, f in enumerate(fingers):
        joints = slice(4 * f, 4 * f + 4)
        if not active[col]:
            lag[col] = 0.0
            offset[joints] = 0.0
            last_reading[col] = None
            continue
        before = last_reading[col]
        last_reading[col] = (surface_now[col], centres[f], turns[f], normals_palm[col])
        if before is None:
            continue
        moved = material_path_m(
            np.stack([before[1], centres[f]]),
            np.stack([before[2], turns[f]]),
            np.stack([before[3], normals_palm[col]]),
            float(ik.pad_radius_m[f]),
        )[1]
        lag[col] += surface_now[col] - before[0] - moved
        n = normals_palm[col]
        tangential = lag[col] - (lag[col] @ n) * n  # the normal is the press's
        J = jacobians[f]
        step = J.T @ np.linalg.solve(J @ J.T + ROLL_DAMPING_M2 * np.eye(3), tangential)
        # A joint at its limit cannot take its share (the clockwise roll's PIP at 1.709 rad):
        # the others take the step without it.
        command = q_nominal[joints] + offset[joints]
        stuck = ((command >= upper[joints] - LIMIT_MARGIN_RAD) & (step > 0)) | (
            (command <= lower[joints] + LIMIT_MARGIN_RAD) & (step < 0)
        )
        if stuck.any() and not stuck.all():
            J = np.where(stuck[None, :], 0.0, J)
            step = J.T @ np.linalg.solve(J @ J.T + ROLL_DAMPING_M2 * np.eye(3), tangential)
        offset[joints] += ROLL_TRACK_GAIN * step


def plan_world(plan: TransferPlan, *, seed: int = 0) -> World:
    """A world of the plan's hand and object at its start: the object held, the hand at the first posture.

    Args:
        plan: the plan.
        seed: the tactile noise's seed.

    Returns:
        The world at time 0, its fingers commanded to stay.
    """
    q0 = np.clip(plan.q[0], plan.hand.lower_limits, plan.hand.upper_limits)
    world = World(
        plan.spec,
        config=WorldConfig(hand=plan.hand),
        q_initial=q0,
        object_pos=plan.object_pos_palm[0],
        object_quat=plan.object_quat_palm[0],
        rng=np.random.default_rng(seed),
    )
    world.command_joints(q0)
    return world


def execute(
    plan: TransferPlan,
    world: World | None = None,
    *,
    seed: int = 0,
    recorder: Recorder | None = None,
    progress: Callable[[float], None] | None = None,
    observer: Callable[[World], None] | None = None,
) -> ExecutionResult:
    """Run ``plan`` in a new world of its hand and object.

    Args:
        plan: a feasible plan (:func:`dexskill.skills.transfer`).
        world: the world to run in, at time 0 with the plan's hand and object held at the
            plan's start; None builds it.
        seed: the tactile noise's seed of a world built here.
        recorder: records every control period when given.
        progress: called with the fraction done, now and then.
        observer: called with the world after every control period (a film's capture).

    Returns:
        The run's figures and time series.

    Raises:
        ConfigError: the plan is not feasible, or ``world`` is not at its start.
    """
    from dexskill.core.errors import ConfigError

    if not plan.feasible:
        raise ConfigError(f"skill {plan.skill!r} cannot run on {plan.hand.name}: {plan.reason}")
    started = time.perf_counter()
    if world is None:
        world = plan_world(plan, seed=seed)
    elif world.hand.name != plan.hand.name or world.spec is None or world.time_s != 0.0:
        raise ConfigError(f"execute: the world must hold {plan.hand.name}'s hand and an object, at time 0")
    if recorder is not None:
        world.attach_recorder(recorder)
    dt = world.control_period_s
    n = int(np.floor(plan.duration_s / dt)) + 1
    cols = len(plan.fingers)
    fingers = [FINGERS[f] for f in plan.fingers]
    pad_rows = np.array([f.value for f in fingers])
    normals_palm = np.einsum(
        "mij,mcj->mci",
        Rotation.from_quat(plan.object_quat_palm, scalar_first=True).as_matrix(),
        plan.normals_obj,
    )
    press = np.zeros(cols)
    was_active = np.zeros(cols, dtype=bool)
    low_since = np.full(cols, np.nan)
    release_s = _release_time(plan)
    rehold_s = _rehold_time(plan, release_s)
    released = False
    # The thumb holds its point once the support has gone (seed 001's supporting thumb): the
    # fingers regulate their forces against it, so the grip's error is not split across all.
    support = np.array([FINGERS[f].label == "thumb" for f in plan.fingers])
    rec_t = np.zeros(n)
    rec_pos = np.zeros((n, 3))
    rec_quat = np.zeros((n, 4))
    record = np.zeros((n, 4, cols))  # measured, target, goal, press per period (control_period)
    ik = HandIK(plan.hand)
    carried = np.zeros(n, dtype=bool)
    settled = np.zeros((n, cols), dtype=bool)
    reason: str | None = None
    lower, upper = plan.hand.lower_limits, plan.hand.upper_limits
    last_row = len(plan.t_s) - 1
    last = 0
    # Every period's plan values, interpolated up front: the loop only reads rows.
    times = np.arange(n) * dt
    rows = np.clip(np.searchsorted(plan.t_s, times, side="right") - 1, 0, last_row)
    nexts = np.minimum(rows + 1, last_row)
    span = np.where(nexts > rows, plan.t_s[nexts] - plan.t_s[rows], 1.0)
    fracs = np.clip((times - plan.t_s[rows]) / span, 0.0, 1.0)
    fracs[nexts == rows] = 0.0
    # Each joint is set ahead of the plan by its servo's lag behind a moving set point, so
    # that the fingers are where the plan has them (the demonstrator's did not lag its path).
    q_noms = np.column_stack(
        [np.interp(times + ik.servo_lag_s[j], plan.t_s, plan.q[:, j]) for j in range(plan.q.shape[1])]
    )
    targets = (1 - fracs)[:, None] * plan.force_n[rows] + fracs[:, None] * plan.force_n[nexts]
    actives = np.where((fracs < 0.5)[:, None], plan.active[rows], plan.active[nexts])
    pushes = np.ascontiguousarray(
        np.einsum("ncij,ncj->nci", plan.tip_compliance[rows], normals_palm[rows])
    )  # rad per N
    # The support follows the leading fingers only while it and one of them touch.
    support_on = (actives & ~support).any(axis=1) & actives[:, support].all(axis=1) & support.any()
    finger_of_column = np.array(plan.fingers, dtype=np.intp)
    touch_since = np.full(cols, np.inf)
    pads = np.zeros((cols, 3))
    measured = np.zeros(cols)
    goal = np.zeros(cols)
    q_cmd = np.zeros(plan.q.shape[1])
    # A tip under load stands off its planned pose (its servos give under the contact's
    # tangential load, and a joint at its limit cannot follow), while a rigid tip that rolls
    # carries the object with its material at the contact: the object turns short of the plan
    # (the clockwise roll 0.75-0.93). On a plan with a roll, once the support has gone, each
    # touching tip's material motion is read from the joints against the object's planned
    # surface motion at its contact, and the tangential lag is integrated into that finger's
    # joint offset: closed on joints only, never on the object's pose.
    tracking = plan.rolling.shape == plan.active.shape and bool(plan.rolling.any())
    surface_path = surface_path_m(plan) if tracking else np.zeros((0, cols, 3))
    roll_offset = np.zeros(plan.q.shape[1])
    lag = np.zeros((cols, 3))
    last_reading: list[tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None] = [None] * cols
    frames = world.tactile_frames()
    # Compiled (or loaded from numba's cache) here, on copies, so that the loop's time is the run's.
    control_period(
        world.time_s,
        (frames[0].forces_n, frames[1].forces_n, frames[2].forces_n, frames[3].forces_n),
        pad_rows,
        TOUCH_THRESHOLD_N,
        actives[0],
        targets[0],
        support,
        bool(support_on[0]),
        plan.support_floor,
        pads,
        TOUCH_FORCE_N,
        PRESS_GAIN,
        PRESS_RANGE_N[0],
        PRESS_RANGE_N[1],
        q_noms[0],
        pushes[0],
        finger_of_column,
        lower,
        upper,
        press.copy(),
        was_active.copy(),
        touch_since.copy(),
        measured.copy(),
        goal.copy(),
        q_cmd.copy(),
        0,
        record.copy(),
    )
    after_step(
        0.0,
        0.0,
        True,
        actives[0],
        measured,
        touch_since,
        SETTLE_S,
        LOST_CONTACT_N,
        LOST_CONTACT_S,
        low_since.copy(),
        0,
        settled.copy(),
    )
    loop_started = time.perf_counter()
    for i in range(n):
        last = i
        t = world.time_s
        active = actives[i]
        target = targets[i]
        if support_on[i] and i % PAD_NORMAL_EVERY == 0:
            # The support follows what the leading fingers push along its normal (seed 001's
            # balancing thumb), on the pads' normals from the joints: the grip stays internal.
            pads = ik.pad_directions(world.joint_positions())[list(plan.fingers)]
        if tracking and released and i % ROLL_TRACK_EVERY == 0:
            _track_tips(
                ik,
                world.joint_positions(),
                t,
                plan.fingers,
                active,
                normals_palm[rows[i]],
                plan.t_s,
                surface_path,
                last_reading,
                lag,
                roll_offset,
                q_noms[i],
                lower,
                upper,
            )
        frames = world.tactile_frames()
        control_period(
            t,
            (frames[0].forces_n, frames[1].forces_n, frames[2].forces_n, frames[3].forces_n),
            pad_rows,
            TOUCH_THRESHOLD_N,
            active,
            target,
            support,
            bool(support_on[i]),
            plan.support_floor,
            pads,
            TOUCH_FORCE_N,
            PRESS_GAIN,
            PRESS_RANGE_N[0],
            PRESS_RANGE_N[1],
            q_noms[i] + roll_offset if tracking else q_noms[i],
            pushes[i],
            finger_of_column,
            lower,
            upper,
            press,
            was_active,
            touch_since,
            measured,
            goal,
            q_cmd,
            i,
            record,
        )
        world.command_joints(q_cmd)
        if not released and t >= release_s:
            world.release_object()
            released = True
        if released and t >= rehold_s and not world.object_held:
            world.hold_object(True)
        world.step()
        if observer is not None:
            observer(world)
        now = world.time_s
        rec_t[i] = now
        rec_pos[i], rec_quat[i] = world.object_pose()
        carried[i] = released and now < rehold_s and not world.object_held
        gone = after_step(
            t,
            now,
            bool(carried[i]) or plan.support_kept,  # a grip on a supported object can be lost too
            active,
            measured,
            touch_since,
            SETTLE_S,
            LOST_CONTACT_N,
            LOST_CONTACT_S,
            low_since,
            i,
            settled,
        )
        if world.object_dropped():
            reason = f"dropped the object at t = {now:.2f} s"
            break
        if gone >= 0:
            reason = f"lost the {fingers[gone].label} contact at t = {now:.2f} s"
            break
        if progress is not None and i % 200 == 0:
            progress(i / n)
    if recorder is not None:
        world.attach_recorder(None)
    keep = slice(0, last + 1)
    loop_s = time.perf_counter() - loop_started
    wall = time.perf_counter() - started
    rec_force, rec_target, rec_press = record[:, 0], record[:, 1], record[:, 3]
    rows, frac = rows[keep], fracs[keep]
    nxt_rows = np.minimum(rows + 1, last_row)
    planned_pos = (1 - frac)[:, None] * plan.object_pos_palm[rows] + frac[:, None] * plan.object_pos_palm[
        nxt_rows
    ]
    planned_quat = np.where(
        (frac >= 0.5)[:, None], plan.object_quat_palm[nxt_rows], plan.object_quat_palm[rows]
    )
    quat0 = plan.object_quat_palm[0]
    judged = carried[keep] & (rec_t[keep] >= release_s + RELEASE_RAMP_S + TAKE_S)
    if not judged.any():
        judged = carried[keep] if carried[keep].any() else np.ones(last + 1, dtype=bool)
    # The skill's motion is judged from where the grasp took the object: the pose it settled
    # into once the support had gone (reported as the take), against the plan's from there.
    anchor = int(np.flatnonzero(judged)[0])
    take_pos_mm = float(np.linalg.norm(rec_pos[anchor] - planned_pos[anchor]) * 1000)
    take_rot_deg = float(_angle_deg(planned_quat[anchor : anchor + 1], rec_quat[anchor : anchor + 1])[0])
    moved = rec_pos[keep] - rec_pos[anchor]
    planned_moved = planned_pos - planned_pos[anchor]
    err_pos = np.linalg.norm(moved - planned_moved, axis=1) * 1000
    turned = _relative(rec_quat[anchor], rec_quat[keep])
    planned_turned = _relative(planned_quat[anchor], planned_quat)
    err_rot = _angle_deg(planned_turned, turned)
    force_err = (rec_force[keep] - rec_target[keep])[settled[keep]]
    final = int(np.flatnonzero(judged)[-1])
    return ExecutionResult(
        plan.skill,
        plan.hand.name,
        plan.spec.name,
        reason is None,
        reason,
        world.object_dropped(),
        float(np.sqrt(np.mean(err_pos[judged] ** 2))),
        float(np.sqrt(np.mean(err_rot[judged] ** 2))),
        float(err_pos[final]),
        float(err_rot[final]),
        float(np.sqrt(np.mean(force_err**2))) if force_err.size else 0.0,
        float(np.max(np.abs(force_err))) if force_err.size else 0.0,
        wall,
        float(rec_t[last] / loop_s) if loop_s > 0 else float("inf"),
        take_pos_mm,
        take_rot_deg,
        rec_t[keep],
        rec_pos[keep],
        planned_pos,
        _angle_deg(quat0[None], rec_quat[keep]),
        _angle_deg(quat0[None], planned_quat),
        rec_force[keep],
        rec_target[keep],
        actives[keep],
        carried[keep],
        rec_press[keep],
        tuple(f.label for f in fingers),
        judged,
        rec_quat[keep],
        planned_quat,
    )
