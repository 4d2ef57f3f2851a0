"""The in-hand rotation experiment of seed 001 §IV, in the virtual world, with the metrics it lacked.

:func:`run_rotation` puts the object in the open tripod, closes the fingers
until each feels F_d, lets the object go, turns it by the protocol's phases and
opens the hand, returning a :class:`RotationRun`; :class:`RotationOptions`
holds everything about a run but the object. The controller sees only joints
and tactile frames; the metrics also read the simulator's truth. The stages
and the metrics are described in docs/experiments.md ("In-hand rotation").
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from dexskill.control import (
    REGULATED_FINGERS,
    Closing,
    ForceGrasp,
    ForceRegulation,
    GraspConfig,
    GraspStatus,
)
from dexskill.control.direction import Direction
from dexskill.control.force_regulation import ThumbTarget
from dexskill.control.grasp_monitor import GraspMonitor
from dexskill.control.loop_guard import LoopGuard
from dexskill.control.protocol import PAPER_PROTOCOL, Phase
from dexskill.control.rotation_estimate import RotationEstimator
from dexskill.control.rotation_estimate import twist_about_y as matrix_twist_about_y
from dexskill.control.touch import contact_forces_n
from dexskill.control.virtual_contact import (
    StepStatus,
    VirtualContactConfig,
    VirtualContactController,
)
from dexskill.core.config import as_float
from dexskill.core.errors import ConfigError
from dexskill.experiments.grasp_setups import GraspSetup, planned_setup
from dexskill.experiments.hand_backend import CommandedHand, HandBackend
from dexskill.experiments.rotation_run import PhaseLimit, PhaseResult, RotationRun, Sample
from dexskill.experiments.statics import force_floor
from dexskill.hands.allegro import Finger, forward_kinematics
from dexskill.sim.objects import ObjectSpec
from dexskill.sim.world import World

_LIMITS = {
    StepStatus.WORKSPACE_LIMIT: PhaseLimit.WORKSPACE,
    StepStatus.SENSOR_EDGE: PhaseLimit.PAD_EDGE,
    StepStatus.WEAK_GRIP: PhaseLimit.WEAK_GRIP,
    StepStatus.CONTACT_LOST: PhaseLimit.CONTACT_LOST,
    StepStatus.TOUCH_LOST: PhaseLimit.CONTACT_LOST,
}
"""The phase limit behind each status that can end a phase."""

DEFAULT_REGULATION = ForceRegulation(5.0, thumb=ThumbTarget.STATICS)
"""The run's default targets: F_d = 5 N on index and middle, the thumb at what statics asks of it."""

RECENTRE_ACROSS_M = 0.002
"""The run's default re-centring margin [m] (``VirtualContactConfig.recentre_across_m``): a leading
contact further than this across its pad brings the pad back under it (docs/rotation.md)."""

BALANCED_SETTLE_ITERATIONS = 10
"""Hold iterations at most before each direction's first turn after a ``Closing.SENSED_NORMAL``
closing (``VirtualContactConfig.settle_iterations``, set by :meth:`RotationOptions.with_closing`).

The balance leaves index and middle where it put them (on the flat jar index at 2.6–2.8 N,
near or below the weak-grip limit), and a weak grip judged at once would end the first
turn before the controller's Δd has raised them; the settle holds the turn while a finger
is weak, at most this long (docs/planning.md)."""

SETTLE_S = 0.3
RELEASE_S = 0.3
LOST_REPORT_S = 0.5


@dataclass(frozen=True)
class RotationOptions:
    """Everything about a run that is not the object.

    The closing routine and the controller regulate the same targets: ``grasp`` and
    ``controller`` must carry the same :class:`ForceRegulation`
    (:meth:`with_regulation` sets both); by default :data:`DEFAULT_REGULATION`.
    By default both share the load (``share_load``: the hold after the weld lets go
    as the planner's hold trial holds, and the turn) and the controller re-centres
    its leading contacts across their pads (:data:`RECENTRE_ACROSS_M`), for every
    object alike (docs/rotation.md, "The shared hold and the re-centred contacts").
    """

    protocol: tuple[Phase, ...] = PAPER_PROTOCOL
    controller: VirtualContactConfig = field(
        default_factory=lambda: VirtualContactConfig(
            regulation=DEFAULT_REGULATION, share_load=True, recentre_across_m=RECENTRE_ACROSS_M
        )
    )
    grasp: GraspConfig = field(
        default_factory=lambda: GraspConfig(regulation=DEFAULT_REGULATION, share_load=True)
    )
    seed: int = 0
    friction_scale: float = 1.0
    mass_scale: float = 1.0
    monitor: GraspMonitor = field(default_factory=GraspMonitor)
    statics_floor: bool = True
    """Solve the statics floor (one LP, :func:`dexskill.experiments.statics.force_floor`) at every
    rotating iteration."""
    wall_limit_s: float = 300.0
    """Wall-clock limit [s] of a run that follows the protocol; beyond it the run raises
    `SimulationError`. A run takes about 2 s; live commands (``directions``) have no limit
    but the closing routine's own (``GraspConfig.wall_limit_s``)."""

    def __post_init__(self) -> None:
        as_float(self.wall_limit_s, "wall_limit_s", minimum=1e-3, unit="s")
        if self.grasp.regulation != self.controller.regulation:
            raise ConfigError(
                "grasp.regulation and controller.regulation must be the same force regulation, got "
                f"{self.grasp.regulation} and {self.controller.regulation}"
            )

    @property
    def regulation(self) -> ForceRegulation:
        """The F_d and deadband both the closing routine and the controller regulate to."""
        return self.controller.regulation

    def with_regulation(self, regulation: ForceRegulation) -> RotationOptions:
        """These options with another force regulation.

        Args:
            regulation: the F_d and deadband for both the closing routine and the controller.

        Returns:
            A copy with ``regulation`` in ``grasp`` and ``controller``.
        """
        return dataclasses.replace(
            self,
            grasp=dataclasses.replace(self.grasp, regulation=regulation),
            controller=dataclasses.replace(self.controller, regulation=regulation),
        )

    def with_closing(self, closing: Closing) -> RotationOptions:
        """These options with the closing routine closing by ``closing``.

        After ``Closing.SENSED_NORMAL`` the controller settles before each direction's
        first turn (:data:`BALANCED_SETTLE_ITERATIONS`, unless ``settle_iterations`` is set
        already): the balance left the leading fingers below their targets.

        Args:
            closing: how the fingers close.

        Returns:
            A copy with ``closing`` in ``grasp`` and, for the balanced closing, the settle.
        """
        controller = self.controller
        if closing is Closing.SENSED_NORMAL and controller.settle_iterations == 0:
            controller = dataclasses.replace(controller, settle_iterations=BALANCED_SETTLE_ITERATIONS)
        return dataclasses.replace(
            self, grasp=dataclasses.replace(self.grasp, closing=closing), controller=controller
        )

    def with_shared_load(self, share: bool = True) -> RotationOptions:
        """These options with index and middle sharing the force error with the thumb, or not.

        The planner's hold trial (:func:`dexskill.planning.trial.hold_trial`) holds with the
        shared load; without it, index and middle press at F_d against a thumb that keeps its
        point, and on some random objects the object slides along its axis once the weld lets
        go (docs/rotation.md, "The shared hold and the re-centred contacts").

        Args:
            share: whether the closing routine's hold and the controller share the load.

        Returns:
            A copy with ``share_load`` set in ``grasp`` and ``controller``.
        """
        return dataclasses.replace(
            self,
            grasp=dataclasses.replace(self.grasp, share_load=share),
            controller=dataclasses.replace(self.controller, share_load=share),
        )


def twist_about_y(quat_now: np.ndarray, quat_start: np.ndarray) -> float:
    """The object's turn about the palm's y axis since a start pose: the twist of its swing–twist split.

    Args:
        quat_now: the object's orientation now, (w, x, y, z).
        quat_start: its orientation at the start, (w, x, y, z).

    Returns:
        The turn [rad], positive about the palm's +y.
    """
    r_now = Rotation.from_quat(np.roll(quat_now, -1))
    r_start = Rotation.from_quat(np.roll(quat_start, -1))
    return matrix_twist_about_y((r_now * r_start.inv()).as_matrix())


class _Slip:
    """Accumulates how far each contact's fingertip and object points part, from the simulator's truth."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.total = np.zeros(3)
        self._last: list[tuple[int, np.ndarray, np.ndarray] | None] = [None] * 3

    def update(self) -> None:
        w = self.world
        T_obj = w.T_world_object()
        kin = forward_kinematics(w.joint_positions())
        truth = w.pad_contacts()
        current: list[tuple[int, np.ndarray, np.ndarray] | None] = []
        for k, finger in enumerate(REGULATED_FINGERS):
            previous = self._last[k]
            if previous is not None:
                _, p_distal, p_object = previous
                p_finger = kin.point(finger, p_distal)
                p_obj = T_obj[:3, :3] @ p_object + T_obj[:3, 3]
                self.total[k] += float(np.linalg.norm(p_finger - p_obj))
            point = truth[finger.value].point_world
            if point is None:
                current.append(None)
                continue
            i = finger.value
            p_distal_now = kin.R_palm_link[i, 3].T @ (point - kin.p_palm_link[i, 3])
            p_object_now = T_obj[:3, :3].T @ (point - T_obj[:3, 3])
            current.append((k, p_distal_now, p_object_now))
        self._last = current


@dataclass
class _Runner:
    spec: ObjectSpec
    options: RotationOptions
    setup: GraspSetup
    on_sample: Callable[[World, Sample], None] | None = None
    directions: Iterable[Direction] | None = None
    backend: HandBackend | None = None
    on_controller: Callable[[VirtualContactController], None] | None = None
    world: World = field(init=False)
    hand: CommandedHand = field(init=False)
    """What the controller drives: the world itself, or a backend's driver of the world."""
    run: RotationRun = field(init=False)
    _quat0: np.ndarray = field(init=False)
    _estimating: bool = field(init=False, default=False)
    _guard: LoopGuard | None = field(init=False, default=None)
    _limit: tuple[PhaseLimit | None, tuple[str, ...]] = field(init=False, default=(None, ()))
    """The limit behind the last iteration's reason to end, and the fingers that hit it."""
    _estimator: RotationEstimator = field(
        init=False, default_factory=lambda: RotationEstimator(two_contact_turns=True)
    )

    def __post_init__(self) -> None:
        # A run closes as its setup's plan was judged, unless the options name another closing.
        closing = self.setup.closing_for(self.options.grasp.closing)
        if closing is not self.options.grasp.closing:
            self.options = self.options.with_closing(closing)
        opts = self.options
        try:
            spec = dataclasses.replace(
                self.spec,
                friction=self.spec.friction * opts.friction_scale,
                mass_kg=self.spec.mass_kg * opts.mass_scale,
            )
        except ConfigError as exc:
            raise ConfigError(
                f"{exc} (after friction_scale {opts.friction_scale:g}, mass_scale {opts.mass_scale:g})"
            ) from None
        if self.backend is None:
            self.world = self.setup.world(spec, seed=opts.seed)
        else:
            self.world = self.backend.world(self.setup, spec, seed=opts.seed)
        self.hand = self.world
        self.run = RotationRun(
            self.spec.name,
            grasp_status="not-started",
            force_targets_n=np.array([opts.controller.target(f) for f in REGULATED_FINGERS]),
        )
        self._quat0 = self.world.object_pose()[1]

    def sample(
        self,
        stage: str,
        *,
        status: str = "",
        health: tuple[float, float] | None = None,
        floor_n: float = float("nan"),
        targets_n: np.ndarray | None = None,
    ) -> None:
        w, h = self.world, self.hand
        # What the rotation controller reads (clipped pads through the estimate where it is asked for).
        estimated = self.options.controller.estimated_fingers
        read = contact_forces_n(h.tactile_frames(), REGULATED_FINGERS, estimated=estimated)
        forces = np.array(list(read.values()))
        truth = w.pad_contacts()
        eps, margin = health if health is not None else (float("nan"), float("nan"))
        s = Sample(
            time_s=w.time_s,
            stage=stage,
            q_command=h.q_target,
            q_measured=h.joint_positions(),
            forces_n=forces,
            true_angle_rad=twist_about_y(w.object_pose()[1], self._quat0),
            estimated_angle_rad=self._estimator.angle_rad if self._estimating else float("nan"),
            epsilon=eps,
            friction_margin_n=margin,
            status=status,
            object_quat=w.object_pose()[1],
            true_forces_n=np.array([truth[f.value].normal_force_n for f in REGULATED_FINGERS]),
            force_floor_n=floor_n,
            force_targets_n=np.full(3, np.nan) if targets_n is None else targets_n,
            saturated=np.array([h.tactile_frames()[f.value].saturated for f in REGULATED_FINGERS]),
        )
        self.run.samples.append(s)
        if self.on_sample is not None:
            self.on_sample(w, s)
        if self._guard is not None:  # every loop of the run samples once per iteration
            self._guard.check(w.time_s)

    def execute(self) -> RotationRun:
        """The whole run; `SimulationError` if the world diverges or the run overruns its wall limit."""
        opts, w, h, run = self.options, self.world, self.hand, self.run
        if self.directions is None:
            self._guard = LoopGuard(f"{self.spec.where}: the rotation run", opts.wall_limit_s)
        self.sample("initial")
        h.step(round(0.05 / h.control_period_s))
        self.sample("initial")
        routine = ForceGrasp(h, self.setup.grasp_config(opts.grasp))
        outcome = routine.close(on_iteration=lambda _f: self.sample("grasp"))
        run.grasp_status = outcome.status.value
        if outcome.status is not GraspStatus.GRASPED:
            forces = ", ".join(f"{f.label} {v:.2f} N" for f, v in outcome.forces_n.items())
            blocked = ", ".join(f.label for f in outcome.blocked)
            why = f"; {blocked} reached the edge of the workspace" if blocked else ""
            run.message = (
                f"{self.spec.name} cannot be grasped: the closing routine ended {outcome.status.value} "
                f"after {outcome.time_s:.2f} s ({forces}){why}"
            )
            return run
        w.release_object()
        routine.hold(SETTLE_S, on_iteration=lambda _f: self.sample("grasp"))
        untouched = [f.label for f, v in routine.forces().items() if v < opts.controller.contact_floor_n]
        if self._lost() or untouched:
            run.dropped = True
            run.lost_at_s = w.time_s
            run.lost_detected_at_s = w.time_s
            felt = f" ({', '.join(untouched)} no longer touch it)" if untouched else ""
            run.message = f"{self.spec.name} slipped out of the grasp when it was let go{felt}"
            return run
        controller = VirtualContactController(h, routine.commanded, opts.controller)
        if self.on_controller is not None:
            self.on_controller(controller)
        # Angles count from here: the grasp has settled, the rotation starts (truth and estimate alike).
        self._estimator.reset(h.joint_positions(), h.tactile_frames())
        self._quat0 = w.object_pose()[1]
        self._estimating = True
        for earlier in run.samples:  # the grasp's own motion, counted from the same start
            earlier.true_angle_rad = twist_about_y(earlier.object_quat, self._quat0)
        slip = _Slip(w)
        slip.update()
        if self.directions is not None:
            self._interactive(self.directions, controller, slip)
        else:
            for phase in opts.protocol:
                self._phase(phase, controller, slip)
                if run.dropped or controller.stopped:
                    break
        run.slip_m = slip.total
        self._release()
        return run

    def _lost(self) -> bool:
        return self.world.object_dropped()

    def _open_phase(self, direction: Direction) -> PhaseResult:
        result = PhaseResult(direction)
        result.start_angle_rad = self.run.samples[-1].true_angle_rad
        result.start_estimate_rad = self._estimator.angle_rad
        self.run.phases.append(result)
        return result

    def _close_phase(self, result: PhaseResult) -> None:
        result.end_angle_rad = self.run.samples[-1].true_angle_rad
        result.end_estimate_rad = self._estimator.angle_rad
        if self.run.lost_at_s is not None:
            self.run.dropped = True

    def _iterate(
        self, direction: Direction, controller: VirtualContactController, slip: _Slip, result: PhaseResult
    ) -> tuple[StepStatus, str | None]:
        """One iteration with its metrics: its status, and why the run must end (None: it goes on)."""
        w, run = self.world, self.run
        report = controller.iterate(direction)
        self._estimator.update(self.hand.joint_positions(), self.hand.tactile_frames())
        slip.update()
        health = self.options.monitor.assess(self._estimator.contacts)  # sensed once, by the estimator
        stage = direction.name.lower() if direction is not Direction.STOP else "hold"
        moved = report.status is StepStatus.MOVED
        floor = (
            force_floor(w, self.run.force_targets_n) if moved and self.options.statics_floor else float("nan")
        )
        targets = (
            np.array([report.targets_n[f] for f in REGULATED_FINGERS])
            if len(report.targets_n) == len(REGULATED_FINGERS)
            else None
        )
        self.sample(
            stage,
            status=report.status.value,
            health=(health.epsilon, health.friction_margin_n),
            floor_n=floor,
            targets_n=targets,
        )
        fingers = tuple(f.label for f in report.blocked)
        self._limit = (_LIMITS.get(report.status), fingers)
        if moved:
            result.iterations += 1
        if run.lost_at_s is None and self._lost():
            run.lost_at_s = w.time_s
        if report.status is StepStatus.CONTACT_LOST:
            run.dropped = True
            run.lost_detected_at_s = w.time_s
            run.message = f"{self.spec.name}: {report.reason} at t = {w.time_s:.2f} s"
            return report.status, f"contact lost ({report.reason})"
        if run.lost_at_s is not None and w.time_s - run.lost_at_s > LOST_REPORT_S:
            self._limit = (PhaseLimit.OBJECT_LOST, ())
            run.dropped = True
            run.lost_detected_at_s = w.time_s
            return report.status, "object lost"
        if report.status is StepStatus.WORKSPACE_LIMIT:
            return report.status, f"workspace limit ({report.reason})"
        if report.status is StepStatus.SENSOR_EDGE:
            return StepStatus.WORKSPACE_LIMIT, f"sensor edge ({report.reason})"
        if report.status is StepStatus.WEAK_GRIP:
            return StepStatus.WORKSPACE_LIMIT, f"weak grip ({report.reason})"
        if report.status is StepStatus.TOUCH_LOST:
            return StepStatus.WORKSPACE_LIMIT, f"touch lost ({report.reason})"
        return report.status, None

    def _phase(self, phase: Phase, controller: VirtualContactController, slip: _Slip) -> None:
        result = self._open_phase(phase.direction)
        for _ in range(phase.iterations):
            status, ended = self._iterate(phase.direction, controller, slip, result)
            if ended is not None and status is StepStatus.WORKSPACE_LIMIT and self._touch_missing(controller):
                # A finger without touch runs into its limit chasing the object: that is no limit of the
                # rotation. Hold still until the contact is back or the controller declares it lost.
                status, ended = self._wait_for_touch(controller, slip, result)
            if ended is not None and (status is not StepStatus.WORKSPACE_LIMIT or phase.until_limit):
                result.ended_by = ended
                result.limit, result.limit_fingers = self._limit
                break
        else:
            result.ended_by = "iterations" if not phase.until_limit else "iteration cap"
            result.limit = PhaseLimit.ITERATIONS if not phase.until_limit else PhaseLimit.ITERATION_CAP
        self._close_phase(result)

    def _touch_missing(self, controller: VirtualContactController) -> bool:
        return min(controller.forces().values()) < controller.config.contact_floor_n

    def _wait_for_touch(
        self, controller: VirtualContactController, slip: _Slip, result: PhaseResult
    ) -> tuple[StepStatus, str | None]:
        status, ended = StepStatus.HELD, None
        for _ in range(controller.config.lost_iterations + 1):
            status, ended = self._iterate(Direction.STOP, controller, slip, result)
            if status is StepStatus.CONTACT_LOST or not self._touch_missing(controller):
                return status, ended
        # Still without touch: the grip holds on the other two, but the turn cannot go on.
        untouched = tuple(f.label for f in _untouched(controller))
        self._limit = (PhaseLimit.CONTACT_LOST, untouched)
        names = ", ".join(untouched)
        return StepStatus.WORKSPACE_LIMIT, f"touch lost (no touch on {names}: the grip holds)"

    def _interactive(
        self, directions: Iterable[Direction], controller: VirtualContactController, slip: _Slip
    ) -> None:
        """Follow live commands (keyboard, viewer); a phase per run of one direction, a limit only pauses."""
        result: PhaseResult | None = None
        for direction in directions:
            if result is None or direction is not result.direction:
                if result is not None:
                    result.ended_by, result.limit = "command", PhaseLimit.COMMAND
                    self._close_phase(result)
                result = self._open_phase(direction)
            status, ended = self._iterate(direction, controller, slip, result)
            if ended is not None and status is not StepStatus.WORKSPACE_LIMIT:
                result.ended_by = ended
                result.limit, result.limit_fingers = self._limit
                break
        if result is not None:
            if not result.ended_by:
                result.ended_by, result.limit = "user quit", PhaseLimit.QUIT
            self._close_phase(result)

    def _release(self) -> None:
        h = self.hand
        h.command_joints(self.setup.q_preshape)
        period = h.control_period_s
        for _ in range(round(RELEASE_S / (10 * period))):
            h.step(10)
            self.sample("release")


def _untouched(controller: VirtualContactController) -> list[Finger]:
    """The fingers whose tactile force is below the controller's contact floor."""
    return [f for f, v in controller.forces().items() if v < controller.config.contact_floor_n]


def run_rotation(
    spec: ObjectSpec,
    options: RotationOptions | None = None,
    *,
    setup: GraspSetup | None = None,
    on_sample: Callable[[World, Sample], None] | None = None,
    prepare: Callable[[World], None] | None = None,
    directions: Iterable[Direction] | None = None,
    backend: HandBackend | None = None,
    on_controller: Callable[[VirtualContactController], None] | None = None,
) -> RotationRun:
    """Run the experiment on one object.

    Args:
        spec: the object.
        options: everything else about the run; the defaults by default.
        setup: where the object is put and how the hand opens; by default
            :func:`~dexskill.experiments.grasp_setups.planned_setup` (its plan's
            figures then go to the run's ``plan``).
        on_sample: called with the world and each sample as it is taken.
        prepare: sees the world before anything moves (recorders, cameras).
        directions: live commands (the keyboard, the web viewer) instead of the
            protocol: one iteration per command, until they end.
        backend: the hand the controller drives, built on the world (the emulated
            CAN bus and serial ports of :mod:`dexskill.sim.emulators`); the world
            itself when None. The metrics read the world's truth either way.
        on_controller: sees the rotation controller once the grasp has settled, before its
            first iteration (the web viewer reads its virtual points and sets its F_d).

    Returns:
        The run: its samples, phases and end, with ``metrics()``.

    Raises:
        SimulationError: the world diverges, or a run that follows the protocol outlasts
            ``options.wall_limit_s``.
    """
    opts = options or RotationOptions()
    plan = None
    if setup is None:
        setup, plan = planned_setup(spec, force_n=opts.regulation.targets_n[0])
    runner = _Runner(spec, opts, setup, on_sample, directions, backend, on_controller)
    if plan is not None:
        runner.run.plan = {
            "epsilon": plan.epsilon,
            "statics_floor_n": plan.statics_floor_n,
            "cached": plan.cached,
        }
    if prepare is not None:
        prepare(runner.world)
    if backend is None:
        return runner.execute()
    with backend.connect(runner.world) as hand:
        runner.hand = hand
        return runner.execute()
