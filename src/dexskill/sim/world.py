"""The virtual world (seed 000 §2.2): the Allegro hand, one object, gravity, tactile fingertips.

:class:`World` implements :class:`dexskill.devices.HandInterface`, so a
controller sees it exactly as it would see the real hand: joint positions,
WTS-FT frames, joint targets, time. Everything else — the object's pose, the
true contacts, the contact wrench, the force-display torques — is ground
truth for metrics, recording and the operator's glove, never for a
model-free controller.

One control period (3 ms, the Allegro's 333 Hz) is several physics steps
(1 ms). Per period the world refreshes the servo's integral (MuJoCo
compensates gravity at every physics step), steps the physics, then
synthesises the four tactile frames and, if a recorder is attached, records the
step. That per-period work runs compiled (:mod:`dexskill.sim.kernels`) unless
``WorldConfig(compiled=False)`` asks for the numpy reference path; the two
give the same frames and rows.

A world that diverges (an object too heavy for its inertia, a force far beyond
what the hand can hold) ends in :class:`dexskill.core.errors.SimulationError` at the
first control period that shows it: a non-finite or huge state, a MuJoCo
warning that it reset the data, or time that did not advance. MuJoCo's own
warnings go to the ``dexskill.sim`` logger, rate-limited, never to
``MUJOCO_LOG.TXT`` (:func:`route_mujoco_warnings`).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from dexskill.core.errors import ConfigError, SafetyStop, SimulationError
from dexskill.devices.tactile import (
    COLUMNS,
    ROWS,
    TactileContact,
    TactileFrame,
    quantise,
)
from dexskill.hands.allegro import (
    FINGERS,
    HOME_POSE,
    LOWER_LIMITS,
    N_JOINTS,
    PAD_RADIUS_M,
    UPPER_LIMITS,
    pad_surface,
)
from dexskill.hands.servo import JointServo, ServoConfig
from dexskill.sim import kernels
from dexskill.sim.fast_path import FastPath
from dexskill.sim.object_geometry import ObjectGeometry
from dexskill.sim.objects import ObjectSpec
from dexskill.sim.recorder import Recorder
from dexskill.sim.scene import FLOOR_X_M, PAD_CONTACT_SLOTS, SceneOptions, scene_mjcf
from dexskill.sim.step_record import StepRecord
from dexskill.sim.step_schema import FIELD_NAMES
from dexskill.sim.tactile_synthesis import PadModel, TactileSynthesizer

GRASP_SITE_PALM = np.array([0.0859, 0.025, 0.0233])
"""Where the object's centre is put in the palm frame [m]: between thumb, index and middle.

It is where a 32-mm-radius object rests on the thumb's tip in
:data:`dexskill.control.initial_grasp.TRIPOD_PRESHAPE`, centred between the
index and middle working planes.
"""

AXIS_ACROSS_FINGERS = np.array([np.sqrt(0.5), -np.sqrt(0.5), 0.0, 0.0])
"""Object orientation (w, x, y, z) that lays its axis (local z) along the palm's y, across the fingers,
so that it turns about an axis parallel to the palm (seed 001 §III-A)."""

RELEASE_RAMP_S = 0.3
"""How long the user's hand takes to let go of the object [s] (:meth:`World.release_object`)."""

MAX_OBJECT_WIDTH_M = 0.09
"""Widest object the tripod opens around [m]."""

_TAN_SIN_HALF = (kernels.TAN_HALF_ACROSS, kernels.SIN_HALF_ALONG)  # the pad's sensing area
_PADS = np.arange(4)

LOGGER = logging.getLogger("dexskill.sim")
"""Where MuJoCo's warnings go (:func:`route_mujoco_warnings`). A library logs; the application
decides where to (the NullHandler keeps Python's last-resort handler from printing them)."""
LOGGER.addHandler(logging.NullHandler())

_W = mujoco.mjtWarning
_DIVERGED = {
    int(_W.mjWARN_BADQPOS): "bad qpos",
    int(_W.mjWARN_BADQVEL): "bad qvel",
    int(_W.mjWARN_BADQACC): "bad qacc",
    int(_W.mjWARN_BADCTRL): "bad ctrl",
    int(_W.mjWARN_CONTACTFULL): "contact buffer full",
    int(_W.mjWARN_CNSTRFULL): "constraint buffer full",
}
"""MuJoCo's warnings that mean the physics diverged (it resets the data on the bad-value ones)."""
_FATAL_WARNINGS = np.array([w in _DIVERGED for w in range(int(_W.mjNWARNING))])


class MujocoWarningLog:
    """MuJoCo's warning handler: each message to :data:`LOGGER`, at most ``burst`` per ``window_s``.

    A diverging simulation warns at every step (MuJoCo resets its data, which clears the
    counter that would keep the warning to once); the rest of a window is counted and
    reported in one line when the next window opens.
    """

    def __init__(self, *, burst: int = 10, window_s: float = 10.0) -> None:
        self.burst = burst
        self.window_s = window_s
        self._lock = threading.Lock()  # MuJoCo may warn from several threads
        self._window_start = -np.inf
        self._logged = 0
        self._suppressed = 0

    def __call__(self, message: str) -> None:
        now = time.monotonic()
        with self._lock:
            if now - self._window_start >= self.window_s:
                if self._suppressed:
                    LOGGER.warning(
                        "MuJoCo: %d more warnings in the last %g s", self._suppressed, self.window_s
                    )
                self._window_start, self._logged, self._suppressed = now, 0, 0
            if self._logged >= self.burst:
                self._suppressed += 1
                return
            self._logged += 1
        LOGGER.warning("MuJoCo: %s", message.strip())


def route_mujoco_warnings() -> bool:
    """Send MuJoCo's warnings to the ``dexskill.sim`` logger instead of ``MUJOCO_LOG.TXT`` and stdout.

    MuJoCo's default handler appends every warning to ``MUJOCO_LOG.TXT`` in the working
    directory (a diverging simulation writes one per step). The handler is process-wide;
    every :class:`World` installs it, unless the application has set its own
    (``mujoco.set_mju_user_warning``), which is left alone. Errors need nothing: the Python
    bindings raise them as exceptions. Returns whether this call installed it.
    """
    if mujoco.get_mju_user_warning() is not None:
        return False
    mujoco.set_mju_user_warning(MujocoWarningLog())
    return True


@dataclass(frozen=True)
class WorldConfig:
    """Everything about the world that is not the object."""

    control_period_s: float = 0.003
    scene: SceneOptions = field(default_factory=SceneOptions)
    servo: ServoConfig = field(default_factory=ServoConfig)
    pad: PadModel = field(default_factory=PadModel)
    compiled: bool = True
    """Run the per-period work through :mod:`dexskill.sim.kernels`; False: the numpy reference."""

    def __post_init__(self) -> None:
        ratio = self.control_period_s / self.scene.timestep_s
        if not (self.control_period_s > 0 and ratio >= 1 and abs(ratio - round(ratio)) < 1e-9):
            raise ConfigError(
                f"control_period_s ({self.control_period_s}) must be a whole multiple of the physics "
                f"timestep ({self.scene.timestep_s})"
            )

    @property
    def substeps(self) -> int:
        return round(self.control_period_s / self.scene.timestep_s)


@dataclass(frozen=True)
class PadContact:
    """Ground truth of one pad: the force-weighted contact point (world) and the normal force [N] on it."""

    point_world: np.ndarray | None
    normal_force_n: float
    sensed_force_n: float


@dataclass(frozen=True, eq=False)
class ObjectContact:
    """Ground truth of one hand–object contact point, world frame.

    ``pad`` is the fingertip pad (0–3, hand finger order) the contact lies on,
    or None for any other part of the hand; ``normal`` points into the object;
    ``force`` is the whole force the hand applies to the object there [N];
    ``mu`` and ``torsion_mu`` are the friction coefficients MuJoCo applies.
    """

    pad: int | None
    point: np.ndarray
    normal: np.ndarray
    normal_force_n: float
    force: np.ndarray
    mu: float
    torsion_mu: float


@dataclass
class _Ids:
    pad_geoms: np.ndarray
    pad_sites: np.ndarray
    object_body: int
    object_geoms: np.ndarray
    object_qpos: int
    object_qvel: int
    hold_eq: int
    finger_bodies: list[np.ndarray] = field(default_factory=list)


class World:
    """The hand and one object in MuJoCo, stepped at the control rate.

    ``obj`` None gives the hand alone. ``object_pos`` / ``object_quat`` (palm
    frame, w x y z) default to :data:`GRASP_SITE_PALM` with the object's axis
    across the fingers. ``rng`` seeds the tactile noise.
    """

    def __init__(
        self,
        obj: ObjectSpec | None = None,
        *,
        config: WorldConfig = WorldConfig(),
        q_initial: np.ndarray | None = None,
        object_pos: np.ndarray | None = None,
        object_quat: np.ndarray | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        route_mujoco_warnings()
        self.config = config
        self.spec = obj
        self.geometry = ObjectGeometry.from_spec(obj) if obj is not None else None
        if obj is not None and self.geometry is not None and self.geometry.max_width_m > MAX_OBJECT_WIDTH_M:
            raise ConfigError(
                f"{obj.where}: {obj.size_key}: the object is {self.geometry.max_width_m * 1000:.0f} mm "
                f"across its axis; allowed: up to {MAX_OBJECT_WIDTH_M * 1000:.0f} mm (the hand's tripod "
                f"grasp takes objects up to {MAX_OBJECT_WIDTH_M * 1000:.0f} mm)"
            )
        pos = GRASP_SITE_PALM if object_pos is None else np.asarray(object_pos, dtype=float)
        quat = AXIS_ACROSS_FINGERS if object_quat is None else np.asarray(object_quat, dtype=float)
        self._object_start = pos.copy()
        self.xml = scene_mjcf(
            obj,
            self.geometry,
            object_pos=pos,
            object_quat=quat,
            options=config.scene,
            gravity_compensation=config.servo.gravity_compensation,
        )
        try:
            self.model = mujoco.MjModel.from_xml_string(self.xml)
        except ValueError as exc:  # the compiler's verdict on an object the loader let through
            where = obj.where if obj is not None else "the world"
            message = " ".join(str(exc).split())
            raise ConfigError(f"{where}: MuJoCo cannot build the object: {message}") from None
        self.data = mujoco.MjData(self.model)
        self._warning_counts = self.data.warning.number  # a view: MuJoCo's counters, live
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._ids = self._lookup_ids()
        self._pad_of_geom = np.full(self.model.ngeom, -1, dtype=np.intp)
        self._pad_of_geom[self._ids.pad_geoms] = np.arange(4)
        self._object_geom_set = frozenset(self._ids.object_geoms.tolist())
        self._finger_of_body = {
            int(self.model.body(f"{f.label}_link{j}").id): f.value for f in FINGERS for j in range(4)
        }
        self._servo = JointServo(config.servo)
        self._synth = TactileSynthesizer(self.geometry, config.pad) if self.geometry is not None else None
        q0 = HOME_POSE if q_initial is None else np.asarray(q_initial, dtype=float)
        self._check_target(q0)
        self.data.qpos[:N_JOINTS] = q0
        self._q_target = q0.copy()
        self._tau_ff = np.zeros(N_JOINTS)
        self._apply_ctrl()
        mujoco.mj_forward(self.model, self.data)
        self._frames: tuple[TactileFrame, ...] | None = tuple(TactileFrame.zeros(0.0) for _ in FINGERS)
        self._pad_arrays = (np.zeros(4), np.zeros(4), np.full((4, 3), np.nan))
        self._pad_truth: tuple[PadContact, ...] | None = None
        self._counts = np.zeros((4, ROWS, COLUMNS), dtype=np.uint16)
        self._recorder: Recorder | None = None
        self._release_from_s: float | None = None
        self._release_ramp_s = RELEASE_RAMP_S
        if self.spec is not None:
            self._weld_solref = self.model.eq_solref[self._ids.hold_eq].copy()
            self._weld_solimp = self.model.eq_solimp[self._ids.hold_eq].copy()
        self._fast: FastPath | None = None
        if config.compiled and self._synth is not None:
            fast = self._fast_path()
            self._use_fast_path(fast)
            self._update_tactile_compiled(fast)
        else:
            self._update_tactile()

    def _use_fast_path(self, fast: FastPath) -> None:
        """Step through ``fast`` from now on: its arrays hold the world's ground truth and counts."""
        self._fast = fast
        self._pad_arrays = fast.pad_sums
        self._counts = fast.counts

    def _fast_path(self, *, slots: int = PAD_CONTACT_SLOTS) -> FastPath:
        """The compiled per-period work of this world (it needs an object); ``slots`` as in FastPath."""
        assert self._synth is not None
        return FastPath(
            self.model,
            self.data,
            self._synth,
            pad_sites=self._ids.pad_sites,
            object_body=self._ids.object_body,
            object_qpos=self._ids.object_qpos,
            object_qvel=self._ids.object_qvel,
            q_target=self._q_target,
            noise_std_n=self.config.pad.noise_std_n,
            rng=self._rng,
            exact_pad_sums=self._pad_forces,
            slots=slots,
        )

    # ------------------------------------------------------------------ setup

    def _lookup_ids(self) -> _Ids:
        m = self.model
        pad_geoms = np.array([m.geom(f"{f.label}_pad").id for f in FINGERS])
        pad_sites = np.array([m.site(f"{f.label}_pad").id for f in FINGERS])
        if self.spec is None:
            return _Ids(pad_geoms, pad_sites, -1, np.zeros(0, dtype=int), -1, -1, -1)
        body = m.body("object").id
        geoms = np.flatnonzero(m.geom_bodyid == body)
        jnt = m.joint("object_free").id
        return _Ids(
            pad_geoms,
            pad_sites,
            body,
            geoms,
            int(m.jnt_qposadr[jnt]),
            int(m.jnt_dofadr[jnt]),
            m.equality("object_hold").id,
        )

    # ------------------------------------------------------------------ HandInterface

    @property
    def control_period_s(self) -> float:
        return self.config.control_period_s

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    def joint_positions(self) -> np.ndarray:
        """Measured joint positions [rad] (16,)."""
        return np.array(self.data.qpos[:N_JOINTS])

    def joint_velocities(self) -> np.ndarray:
        """Measured joint velocities [rad/s] (16,)."""
        return np.array(self.data.qvel[:N_JOINTS])

    def tactile_frames(self) -> Sequence[TactileFrame]:
        """The WTS-FT frames of index, middle, ring and thumb, from the last control step."""
        if self._frames is None:  # the compiled path builds them only when asked
            self._frames = TactileFrame.stack_unchecked(self._counts, float(self.data.time))
        return self._frames

    def command_joints(self, q_target: np.ndarray) -> None:
        """Set the servo targets [rad] (16,); a NaN or a target beyond a limit raises SafetyStop."""
        q = np.asarray(q_target, dtype=float)
        self._check_target(q)
        self._q_target[:] = q  # in place: the compiled path holds this array

    def step(self, n_steps: int = 1) -> None:
        """Advance ``n_steps`` control periods."""
        if n_steps < 0:
            raise ConfigError(f"n_steps must be ≥ 0, got {n_steps}")
        d = self.data
        dt = self.config.control_period_s
        if self._fast is not None:
            self._step_compiled(n_steps)
            return
        for _ in range(n_steps):
            self._tau_ff = self._servo.feedforward(self._q_target, d.qpos[:N_JOINTS], dt)
            self._apply_ctrl()
            self._soften_weld()
            t_before = d.time
            for _sub in range(self.config.substeps):
                self._physics(1)
            code = _unsound_state_numpy(d.qpos, d.qvel, self._warning_counts)
            if code or not d.time > t_before:
                self._diverged(code, t_before)
            T_pads = self._update_tactile()
            if self._recorder is not None:
                # The world's own state is valid by construction: skip StepRecord's validation.
                fields = self._record_fields(T_pads)
                self._recorder.append_values(tuple(fields[name] for name in FIELD_NAMES))

    def _update_tactile_compiled(self, fast: FastPath) -> None:
        """`_update_tactile` on the compiled path: frames and ground truth are built when asked for."""
        fast.tactile()
        self._frames = None
        self._pad_truth = None

    def _step_compiled(self, n_steps: int) -> None:
        m, d, fast = self.model, self.data, self._fast
        assert fast is not None
        servo = self.config.servo
        dt = self.config.control_period_s
        kp = self.config.scene.gains.kp
        integral = self._servo.integral_nm
        substeps = self.config.substeps
        qpos, qvel, counts = d.qpos, d.qvel, self._warning_counts
        qpos16, ctrl16 = d.qpos[:N_JOINTS], d.ctrl[:N_JOINTS]
        for _ in range(n_steps):
            kernels.servo_ctrl(
                self._q_target, qpos16, integral, servo.ki, dt, servo.integral_limit_nm, kp, ctrl16
            )
            if self._release_from_s is not None:
                self._soften_weld()
            t_before = d.time
            try:
                mujoco.mj_step(m, d, substeps)
            except mujoco.FatalError as exc:
                raise self._fatal(exc, t_before) from None
            code = kernels.unsound_state(qpos, qvel, counts, _FATAL_WARNINGS)
            if code or not d.time > t_before:
                self._diverged(code, t_before)
            self._update_tactile_compiled(fast)
            if self._recorder is not None:
                fast.record(self._recorder)

    # ------------------------------------------------------------------ divergence

    def _physics(self, substeps: int) -> None:
        """``substeps`` physics steps; MuJoCo's fatal error becomes SimulationError."""
        t_before = self.data.time
        try:
            mujoco.mj_step(self.model, self.data, substeps)
        except mujoco.FatalError as exc:
            raise self._fatal(exc, t_before) from None

    def _fatal(self, exc: Exception, t_s: float) -> SimulationError:
        where = self.spec.where if self.spec is not None else "the world"
        return SimulationError(f"{where}: MuJoCo stopped at t = {t_s:.3f} s: {' '.join(str(exc).split())}")

    def _diverged(self, code: int, t_before_s: float) -> None:
        """Raise the SimulationError that says what diverged (``code`` from `kernels.unsound_state`)."""
        d = self.data
        if code == kernels.STATE_BAD_QPOS:
            what = "positions became non-finite or huge"
        elif code == kernels.STATE_BAD_QVEL:
            what = "velocities became non-finite or huge"
        elif code >= kernels.STATE_WARNING:
            w = code - kernels.STATE_WARNING
            info = int(d.warning.lastinfo[w])
            what = f"MuJoCo: {_DIVERGED[w]}"
            if w in (_W.mjWARN_BADQPOS, _W.mjWARN_BADQVEL, _W.mjWARN_BADQACC):
                body = "the object's" if self.spec is not None and info >= N_JOINTS else "the hand's"
                what += f" at DOF {info}, {body}, and it reset the simulation"
        else:
            what = f"time went from {t_before_s:.6g} s to {float(d.time):.6g} s"
        if self.spec is None:
            raise SimulationError(f"the world: the simulation diverged at t = {t_before_s:.3f} s ({what})")
        raise SimulationError(
            f"{self.spec.where}: the simulation diverged at t = {t_before_s:.3f} s ({what}); check the "
            "object's mass, size and com_offset, and the forces applied to it"
        )

    # ------------------------------------------------------------------ internals

    @staticmethod
    def _check_target(q: np.ndarray) -> None:
        if q.shape != (N_JOINTS,):
            raise SafetyStop(f"joint command must have shape (16,), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise SafetyStop(f"joint command contains NaN or infinite values: {q}")
        bad = np.flatnonzero((q < LOWER_LIMITS - 1e-9) | (q > UPPER_LIMITS + 1e-9))
        if bad.size:
            j = int(bad[0])
            raise SafetyStop(
                f"joint {j} command {q[j]:.4f} rad is outside its limits "
                f"[{LOWER_LIMITS[j]:.3f}, {UPPER_LIMITS[j]:.3f}] rad"
            )

    def _apply_ctrl(self) -> None:
        kp = self.config.scene.gains.kp
        self.data.ctrl[:N_JOINTS] = self._q_target + self._tau_ff / kp

    def _pad_forces(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per pad: total normal force, normal force on the sensing area, force-weighted point (world)."""
        d = self.data
        points = np.full((4, 3), np.nan)
        ncon = d.ncon
        if ncon == 0 or self.spec is None:
            return np.zeros(4), np.zeros(4), points
        con = d.contact
        efc = con.efc_address[:ncon]
        geom = con.geom[:ncon]
        pad = np.maximum(self._pad_of_geom[geom[:, 0]], self._pad_of_geom[geom[:, 1]])
        hit = np.flatnonzero((pad >= 0) & (efc >= 0))
        if hit.size == 0:
            return np.zeros(4), np.zeros(4), points
        pad = pad[hit]
        pos = con.pos[hit]
        # Elliptic cones: the first row is the normal force. One column per pad: (n, 4).
        per_pad = np.equal.outer(pad, _PADS) * np.maximum(d.efc_force[efc[hit]], 0.0)[:, None]
        total = per_pad.sum(axis=0)
        sites = self._ids.pad_sites[pad]
        # Each contact from the centre of the spherical fingertip, pad axes.
        v = np.einsum("ca,cab->cb", pos - d.site_xpos[sites], d.site_xmat[sites].reshape(-1, 3, 3))
        v[:, 2] += PAD_RADIUS_M
        # Inside the sensing area (the texels and half a pitch around), without the trigonometry:
        # |atan2(x, z)| <= A is z > 0 and |x| <= tan(A) z, and |arcsin(y / |v|)| <= B is |y| <= sin(B) |v|
        # (both half-angles are below 90 degrees).
        inside = (np.abs(v[:, 0]) <= _TAN_SIN_HALF[0] * v[:, 2]) & (
            np.abs(v[:, 1]) <= _TAN_SIN_HALF[1] * np.sqrt(np.einsum("ca,ca->c", v, v))
        )
        sensed = inside @ per_pad
        loaded = total > 0
        points[loaded] = (pos.T @ per_pad[:, loaded] / total[loaded]).T
        return total, sensed, points

    def _pad_poses(self) -> np.ndarray:
        """Pad frames in the palm frame (4, 4, 4) from the simulated links (numpy FK at measured q)."""
        d = self.data
        T = np.empty((4, 4, 4))
        T[:, 3] = (0.0, 0.0, 0.0, 1.0)
        sites = self._ids.pad_sites
        T[:, :3, :3] = d.site_xmat[sites].reshape(4, 3, 3)
        T[:, :3, 3] = d.site_xpos[sites]
        return T

    def _update_tactile(self) -> np.ndarray:
        """Synthesise the four frames (and the pads' ground truth); returns the pad poses it used."""
        t = self.time_s
        T_pads = self._pad_poses()
        if self._synth is None:
            self._frames = tuple(TactileFrame.zeros(t) for _ in FINGERS)
            return T_pads
        total, sensed, points = self._pad_forces()
        self._pad_arrays = (total, sensed, points)
        self._pad_truth = None  # built from the arrays when asked for (pad_contacts)
        # The synthesis finds the object's pieces the pads reach by itself.
        forces = self._synth.texel_forces(T_pads, self.T_world_object(), sensed)
        noise = self.config.pad.noise_std_n
        if noise > 0:
            forces += self._rng.normal(0.0, noise, size=forces.shape)
        self._counts = quantise(forces)
        self._frames = TactileFrame.stack_unchecked(self._counts, t)
        return T_pads

    # ------------------------------------------------------------------ ground truth and extras

    def _require_object(self) -> None:
        if self.spec is None:
            raise ConfigError("this world has no object")

    def T_world_object(self) -> np.ndarray:
        """Pose of the object frame (its geometric centre) in the world = palm frame, (4, 4)."""
        self._require_object()
        T = np.eye(4)
        b = self._ids.object_body
        T[:3, :3] = self.data.xmat[b].reshape(3, 3)
        T[:3, 3] = self.data.xpos[b]
        return T

    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Object position [m] (3,) and orientation (w, x, y, z) (4,) in the palm frame."""
        self._require_object()
        a = self._ids.object_qpos
        return np.array(self.data.qpos[a : a + 3]), np.array(self.data.qpos[a + 3 : a + 7])

    def object_velocity(self) -> np.ndarray:
        """Object linear [m/s] and angular [rad/s] velocity in the world frame, (6,)."""
        self._require_object()
        a = self._ids.object_qvel
        v = np.array(self.data.qvel[a : a + 6])
        # MuJoCo's free-joint angular velocity is in the body frame; report it in the world frame.
        R = self.data.xmat[self._ids.object_body].reshape(3, 3)
        v[3:] = R @ v[3:]
        return v

    def object_dropped(self) -> bool:
        """True once the object has fallen to the floor or far from the hand."""
        if self.spec is None:
            return False
        pos, _ = self.object_pose()
        return bool(pos[0] < FLOOR_X_M + 0.1 or np.linalg.norm(pos - self._object_start) > 0.15)

    def hold_object(self, held: bool = True) -> None:
        """Engage (or release at once) the weld that holds the object where the user put it."""
        self._require_object()
        eq = self._ids.hold_eq
        self._release_from_s = None
        self.model.eq_solref[eq] = self._weld_solref
        self.model.eq_solimp[eq] = self._weld_solimp
        self.data.eq_active[eq] = 1 if held else 0

    def release_object(self, ramp_s: float = RELEASE_RAMP_S) -> None:
        """Let go of the object like a hand does: the weld softens over ``ramp_s`` seconds, then it is gone.

        A weld switched off at once hands the grip a step load: whatever the weld
        carried (the fingers' push that gravity does not balance) becomes an
        impulse, and the object jumps. Softening it — its time constant up from
        2 ms to 2 s and its impedance down from 0.999 to 0.001, geometrically —
        lets the contacts take the load over while the fingers keep regulating.
        ``ramp_s`` 0 releases at once.
        """
        self._require_object()
        if not (np.isfinite(ramp_s) and ramp_s >= 0):
            raise ConfigError(f"ramp_s must be a finite number ≥ 0, got {ramp_s}")
        if ramp_s == 0 or not self.data.eq_active[self._ids.hold_eq]:
            self.hold_object(False)
            return
        self._release_from_s = float(self.data.time)
        self._release_ramp_s = float(ramp_s)

    @property
    def object_held(self) -> bool:
        """Whether the weld still holds the object (also while it is being released)."""
        return self.spec is not None and bool(self.data.eq_active[self._ids.hold_eq])

    def _soften_weld(self) -> None:
        start = self._release_from_s
        if start is None:
            return
        frac = (float(self.data.time) - start) / self._release_ramp_s
        eq = self._ids.hold_eq
        if frac >= 1.0:
            self.hold_object(False)
            return
        self.model.eq_solref[eq, 0] = self._weld_solref[0] * 1000.0**frac
        impedance = self._weld_solimp[0] * (1e-3 / self._weld_solimp[0]) ** frac
        self.model.eq_solimp[eq, 0] = impedance
        self.model.eq_solimp[eq, 1] = impedance

    def pad_contacts(self) -> tuple[PadContact, ...]:
        """Ground-truth contact of each pad at the last control step."""
        if self._pad_truth is None:
            total, sensed, points = self._pad_arrays
            totals, senseds = total.tolist(), sensed.tolist()
            self._pad_truth = tuple(
                PadContact(None if np.isnan(points[i, 0]) else points[i].copy(), totals[i], senseds[i])
                for i in range(4)
            )
        return self._pad_truth

    def tactile_contacts_palm(self) -> list[tuple[TactileContact, np.ndarray] | None]:
        """Each pad's tactile contact and its point in the palm frame, from the frames and measured joints."""
        T_pads = self._pad_poses()
        out: list[tuple[TactileContact, np.ndarray] | None] = []
        for i, frame in enumerate(self.tactile_frames()):
            contact = frame.contact()
            out.append(None if contact is None else (contact, _surface_point_palm(T_pads[i], contact)))
        return out

    def finger_contact_forces(self) -> np.ndarray:
        """Net force [N] each finger applies to the object, world frame, shape (4, 3)."""
        return self._finger_wrenches()[0]

    def object_contact_wrench(self) -> np.ndarray:
        """Net wrench of all hand contacts on the object about its centre of mass [N, N m], (6,)."""
        forces, moments = self._finger_wrenches()
        return np.concatenate([forces.sum(axis=0), moments.sum(axis=0)])

    def feedback_torques(self) -> np.ndarray:
        """Joint torques [N m] (16,) the contacts load each finger with: τ = Jᵀ f (seed 000 §2.2).

        These are what a force display feeds back to the operator's glove.
        """
        m, d = self.model, self.data
        tau = np.zeros(N_JOINTS)
        jacp = np.zeros((3, m.nv))
        for body, point, f_on_hand in self._hand_contacts():
            jacp[:] = 0.0
            mujoco.mj_jac(m, d, jacp, None, point, body)
            tau += jacp[:, :N_JOINTS].T @ f_on_hand
        return tau

    def object_contacts(self) -> list[ObjectContact]:
        """Every hand–object contact the physics holds now: where, which way, how hard, what friction."""
        self._require_object()
        out = []
        for c, hand_geom, towards_object, normal_n, on_object in self._contact_forces():
            pad = int(self._pad_of_geom[hand_geom])
            out.append(
                ObjectContact(
                    pad=None if pad < 0 else pad,
                    point=np.array(c.pos),
                    normal=towards_object * np.array(c.frame[:3]),
                    normal_force_n=normal_n,
                    force=on_object,
                    mu=float(c.friction[0]),
                    torsion_mu=float(c.friction[2]),
                )
            )
        return out

    def object_weight(self) -> tuple[np.ndarray, np.ndarray]:
        """The object's centre of mass (world) [m] and the gravity force on it [N]."""
        self._require_object()
        body = self._ids.object_body
        return self.data.xipos[body].copy(), self.model.body_mass[body] * self.model.opt.gravity

    def _hand_contacts(self) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """(hand body, contact point, force on the hand) for every hand–object contact, world frame."""
        out = []
        for c, hand_geom, _towards_object, _normal_n, on_object in self._contact_forces():
            # The hand feels the opposite of what it exerts on the object.
            out.append((int(self.model.geom_bodyid[hand_geom]), np.array(c.pos), -on_object))
        return out

    def _contact_forces(self) -> Iterator[tuple[Any, int, float, float, np.ndarray]]:
        """Each hand–object contact: MuJoCo's record, the hand's geom, +1 when the contact frame's
        normal points from the hand into the object (−1 the other way), the normal force [N], and the
        force the hand exerts on the object, world frame [N] (3,)."""
        m, d = self.model, self.data
        f6 = np.zeros(6)
        object_geoms = self._object_geom_set
        for k in range(d.ncon):
            c = d.contact[k]
            g1, g2 = int(c.geom[0]), int(c.geom[1])
            if (g1 in object_geoms) == (g2 in object_geoms):
                continue
            # MuJoCo gives the force geom1 exerts on geom2, in the contact frame (normal geom1 → geom2).
            mujoco.mj_contactForce(m, d, k, f6)
            hand, towards_object = (g1, 1.0) if g2 in object_geoms else (g2, -1.0)
            on_object = towards_object * (c.frame.reshape(3, 3).T @ f6[:3])
            yield c, hand, towards_object, float(f6[0]), on_object

    def _finger_wrenches(self) -> tuple[np.ndarray, np.ndarray]:
        self._require_object()
        forces = np.zeros((4, 3))
        moments = np.zeros((4, 3))
        com = self.data.xipos[self._ids.object_body]
        for body, point, f_on_hand in self._hand_contacts():
            i = self._finger_of_body.get(body)
            if i is None:
                continue  # the palm
            f_obj = -f_on_hand
            forces[i] += f_obj
            moments[i] += np.cross(point - com, f_obj)
        return forces, moments

    # ------------------------------------------------------------------ recording

    def attach_recorder(self, recorder: Recorder | None) -> None:
        """Record every control step into ``recorder`` (None detaches)."""
        self._recorder = recorder

    def step_record(self) -> StepRecord:
        """This control step as a recorder row."""
        return StepRecord(**self._record_fields(self._pad_poses()))

    def _record_fields(self, T_pads: np.ndarray) -> dict[str, Any]:
        """This control step's recorded fields by name, given the pad poses (4, 4, 4).

        Arrays may be views of the simulator's buffers: the recorder copies them.
        """
        points = np.full((4, 3), np.nan)
        forces = np.zeros(4)
        contacts = [(i, c) for i, c in enumerate(f.contact() for f in self.tactile_frames()) if c is not None]
        if contacts:
            # All barycentres onto the rounded fingertip at once, then each into the palm frame.
            surface, _normals = pad_surface(np.stack([c.point_pad for _, c in contacts]))
            for (i, contact), point in zip(contacts, surface, strict=True):
                points[i] = T_pads[i, :3, :3] @ point + T_pads[i, :3, 3]
                forces[i] = contact.force_n
        if self.spec is not None:
            pos, quat = self.object_pose()
            vel = self.object_velocity()
        else:
            pos, quat, vel = np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(6)
        d = self.data
        return {
            "t_s": float(d.time),
            "q_cmd": self._q_target,
            "q": d.qpos[:N_JOINTS],
            "qd": d.qvel[:N_JOINTS],
            "tau": d.qfrc_actuator[:N_JOINTS],
            "tactile_counts": self._counts,
            "contact_point_palm": points,
            "contact_force_n": forces,
            "object_pos": pos,
            "object_quat": quat,
            "object_vel": vel,
        }

    @property
    def q_target(self) -> np.ndarray:
        """The current servo targets [rad] (16,)."""
        return self._q_target.copy()


def _unsound_state_numpy(qpos: np.ndarray, qvel: np.ndarray, warnings: np.ndarray) -> int:
    """`kernels.unsound_state` in numpy, for the reference path."""
    with np.errstate(invalid="ignore"):
        if not np.all(np.abs(qpos) <= kernels.MAX_STATE_VALUE):
            return kernels.STATE_BAD_QPOS
        if not np.all(np.abs(qvel) <= kernels.MAX_STATE_VALUE):
            return kernels.STATE_BAD_QVEL
    raised = np.flatnonzero(_FATAL_WARNINGS & (warnings > 0))
    return kernels.STATE_WARNING + int(raised[0]) if raised.size else kernels.STATE_SOUND


def _surface_point_palm(T_palm_pad: np.ndarray, contact: TactileContact) -> np.ndarray:
    """A tactile barycentre (matrix coordinates) as a point on the rounded fingertip, palm frame [m]."""
    point, _normal = pad_surface(contact.point_pad)
    return np.asarray(T_palm_pad[:3, :3] @ point + T_palm_pad[:3, 3])
