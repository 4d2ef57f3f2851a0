"""Skill acquisition, IAS flow 1 (seed 000 §2.2): the glove drives a hand in the virtual world.

Per glove sample, :func:`acquire` calibrates the readings, maps them onto the
world's hand (the operator's own, :class:`HumanMapping`, or the Allegro,
:class:`AllegroMapping`), runs the world until the next sample, sends
the contact torques back to the glove's force display and logs it all
(:class:`GloveLog`); :func:`record_acquisition` also records it to HDF5. A
:class:`Task` names the object and when its support is released ("lift").
The loop and the lift are described in docs/experiments.md ("Glove acquisition").
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from dexskill.core.errors import ConfigError, DeviceError, StoreError
from dexskill.devices.glove import (
    CHANNELS,
    FEEDBACK_JOINTS,
    N_CHANNELS,
    GloveFeedback,
    GloveSample,
    GloveSource,
    GloveStalled,
)
from dexskill.devices.glove_calibration import GloveCalibration
from dexskill.devices.glove_emulator import Motion
from dexskill.devices.glove_filter import GloveFilter
from dexskill.experiments.allegro_mapping import HUMAN_GRASP_DEG, HUMAN_OPEN_DEG, TRIPOD_OPEN, AllegroMapping
from dexskill.experiments.human_mapping import HumanMapping
from dexskill.experiments.retarget_mapping import RetargetMapping
from dexskill.hands.allegro import N_JOINTS
from dexskill.hands.hand_model import ALLEGRO, HandKind, HandModel
from dexskill.hands.human import GLOVE_FINGERS, UserProfile, default_user
from dexskill.sim.object_hold import RELEASE_RAMP_S
from dexskill.sim.objects import ObjectSpec
from dexskill.sim.recorder import Recorder
from dexskill.sim.world import World, WorldConfig

FloatArray = NDArray[np.float64]

Steer = Callable[[float, FloatArray, float], tuple[FloatArray, float]]
"""``steer(t_s, theta_rad, abduction_rad) -> (theta_rad, abduction_rad)``: what drives the hand instead."""

ACQUISITION_CONTROL_PERIOD_S = 0.01
"""Control period of the acquisition world [s]: the glove's own 10 ms.

The glove's commands change once per sample, the servo's PD runs inside MuJoCo
at the 1-ms physics rate either way, and the servo feed-forward, the tactile
frames and the recorder row are refreshed once per sample. The world's 3-ms
default would redo that work 3.3 times per sample and leave the loop about 1.7×
less real-time headroom (docs/benchmarks.md).
"""

# ---------------------------------------------------------------------- tasks


@dataclass(frozen=True)
class Task:
    """An acquisition task: the object, when its support is released, and the emulator's script.

    ``motion`` is the script of an operator driving the Allegro; :meth:`motion_for` that of
    an operator whose own hand is in the world.
    """

    name: str
    object_name: str | None
    release_at_s: float | None
    motion: Motion
    description: str
    grasps: tuple[int, ...] = ()
    """The script's key postures that are the grasp (the user's own on a human hand)."""
    hold_again_at_s: float | None = None
    """When the support takes the object again (placing it) [s], after ``release_at_s``; None: never."""

    def __post_init__(self) -> None:
        again = self.hold_again_at_s
        if again is not None and (self.release_at_s is None or again <= self.release_at_s):
            raise ConfigError(
                f"task {self.name!r}: hold_again_at_s ({again} s) must come after "
                f"release_at_s ({self.release_at_s})"
            )

    def motion_for(self, hand: HandModel) -> Motion:
        """The emulator's script for an operator driving this hand.

        On a human hand the grasp posture of the script is the user's own tripod
        (``hand.grasp_theta_rad``), so that their hand closes on the object.

        Args:
            hand: the hand in the world.

        Returns:
            The script.
        """
        if hand.grasp_theta_rad is None or not self.grasps:
            return self.motion
        postures = self.motion.postures_rad.copy()
        postures[list(self.grasps)] = hand.grasp_theta_rad
        return Motion(self.motion.times_s, postures)


def _grasp_and_lift() -> Task:
    open_ = np.deg2rad(HUMAN_OPEN_DEG)
    grasp = np.deg2rad(HUMAN_GRASP_DEG)
    times = np.array([0.0, 0.3, 1.3, 3.3])
    motion = Motion(times, np.stack([open_, open_, grasp, grasp]))
    return Task(
        "grasp-and-lift",
        "bottle",
        1.8,
        motion,
        "open hand 0.3 s, close on the object in 1 s, hold; at 1.8 s its support goes and the grasp "
        "carries it to 3.3 s",
        grasps=(2, 3),
    )


def _free_motion() -> Task:
    open_ = np.deg2rad(HUMAN_OPEN_DEG)
    grasp = np.deg2rad(HUMAN_GRASP_DEG)
    motion = Motion(np.array([0.0, 0.5, 1.0, 1.5]), np.stack([open_, grasp, open_, grasp]))
    return Task("free-motion", None, None, motion, "no object: open, close, open, close in 1.5 s")


TASKS: dict[str, Callable[[], Task]] = {"grasp-and-lift": _grasp_and_lift, "free-motion": _free_motion}


def get_task(name: str) -> Task:
    """A shipped task by name.

    Args:
        name: a key of :data:`TASKS`.

    Returns:
        A fresh task.

    Raises:
        ConfigError: an unknown name; the message lists the known ones.
    """
    if name not in TASKS:
        raise ConfigError(f"unknown task {name!r}; known tasks: {', '.join(TASKS)}")
    return TASKS[name]()


# ---------------------------------------------------------------------- the loop


class EndedBy(Enum):
    """How an acquisition ended: the source ran out, or the glove stalled."""

    SOURCE_END = "source-end"
    STALLED = "glove-stalled"


@dataclass
class GloveLog:
    """Per glove sample, what the acquisition did (the HDF5 ``glove`` group, docs/glove.md)."""

    t_s: list[float] = field(default_factory=list)
    world_t_s: list[float] = field(default_factory=list)
    world_step: list[int] = field(default_factory=list)
    psi_rad: list[FloatArray] = field(default_factory=list)
    theta_rad: list[FloatArray] = field(default_factory=list)
    q_cmd: list[FloatArray] = field(default_factory=list)
    finger_force_n: list[FloatArray] = field(default_factory=list)
    feedback_allegro_nm: list[FloatArray] = field(default_factory=list)
    feedback_glove_nm: list[FloatArray] = field(default_factory=list)
    loop_s: list[float] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.t_s)

    def arrays(self) -> dict[str, NDArray[Any]]:
        """Each column as one array, shape (samples, *the column's shape*), as the HDF5 group holds it."""
        shapes = {
            "t_s": (),
            "world_t_s": (),
            "world_step": (),
            "psi_rad": (N_CHANNELS,),
            "theta_rad": (3, 3),
            "q_cmd": (N_JOINTS,),
            "finger_force_n": (4, 3),
            "feedback_allegro_nm": (N_JOINTS,),
            "feedback_glove_nm": (len(FEEDBACK_JOINTS),),
            "loop_s": (),
        }
        out = {}
        for name, shape in shapes.items():
            values = getattr(self, name)
            dtype = np.int64 if name == "world_step" else np.float64
            out[name] = np.asarray(values, dtype=dtype).reshape((len(values), *shape))
        return out


@dataclass(frozen=True)
class AcquisitionResult:
    """How an acquisition ended, with what it measured.

    ``object_moved_m`` is how far the object's origin ended from where it started [m]
    (0 without an object); ``mean_loop_s`` the loop's own time per sample [s], the
    wait for the glove not counted.
    """

    ended_by: EndedBy
    n_samples: int
    n_world_steps: int
    duration_s: float
    object_dropped: bool
    max_finger_force_n: float
    mean_loop_s: float
    error: str = ""
    object_moved_m: float = 0.0

    def __bool__(self) -> bool:
        return self.ended_by is EndedBy.SOURCE_END and not self.object_dropped

    def to_json(self) -> dict[str, Any]:
        """What ``dexskill acquire --json`` prints after the episode's name and file.

        ``realtime_headroom`` is the glove's sample period over ``mean_loop_s``
        (above 1: the loop keeps up with the glove); None before any sample.
        """
        headroom = ACQUISITION_CONTROL_PERIOD_S / self.mean_loop_s if self.mean_loop_s > 0 else None
        return {
            "ended_by": self.ended_by.value,
            "samples": self.n_samples,
            "world_steps": self.n_world_steps,
            "duration_s": self.duration_s,
            "dropped": self.object_dropped,
            "object_moved_m": self.object_moved_m,
            "max_finger_force_n": self.max_finger_force_n,
            "mean_loop_s": self.mean_loop_s,
            "realtime_headroom": headroom,
        }


def acquisition_world(
    spec: ObjectSpec | None,
    rng: np.random.Generator,
    *,
    control_period_s: float = ACQUISITION_CONTROL_PERIOD_S,
    hand: HandModel = ALLEGRO,
    object_pos_palm: np.ndarray | None = None,
) -> World:
    """The world an acquisition drives: the hand open, the object held where the user put it.

    The Allegro starts in the open tripod (:data:`TRIPOD_OPEN`), a human hand in the
    operator's open hand (:data:`HUMAN_OPEN_DEG`).

    Args:
        spec: the task's object, or None for free motion.
        rng: the tactile noise's generator.
        control_period_s: the world's control period [s]; the glove's 10 ms by default.
        hand: the hand in the world: the Allegro, or the operator's own (``human_hand(user)``).
        object_pos_palm: where the object is held at the start, palm frame [m] (3,); the
            hand's object site (``hand.grasp_site_palm``) when None.

    Returns:
        A world whose object (if any) is welded in place until the task releases it.
    """
    q0 = (
        TRIPOD_OPEN
        if hand.kind is HandKind.ALLEGRO
        else HumanMapping(hand).to_joints(np.deg2rad(HUMAN_OPEN_DEG))
    )
    config = WorldConfig(control_period_s=control_period_s, hand=hand)
    world = World(spec, config=config, q_initial=q0, rng=rng, object_pos=object_pos_palm)
    if spec is not None:
        world.hold_object(True)
    return world


@dataclass
class RecordedTake(GloveSource):
    """A glove take read to its end first, then replayed: what an offline (zero-phase) filter needs.

    The operator performs the whole take before the hand in the world follows it, so the
    force display reaches the source only on the replay. A stall while reading ends the
    replay at the same sample, with the same error.
    """

    source: GloveSource
    samples: list[GloveSample]
    stall: GloveStalled | None = None
    _next: int = 0

    @classmethod
    def of(cls, source: GloveSource) -> RecordedTake:
        """Read ``source`` until it ends or stalls.

        Args:
            source: the glove (or its emulator or a replayed file).

        Returns:
            The take, to be replayed.
        """
        samples: list[GloveSample] = []
        try:
            while (sample := source.read()) is not None:
                samples.append(sample)
        except GloveStalled as exc:
            return cls(source, samples, exc)
        return cls(source, samples)

    @property
    def description(self) -> str:
        """The recorded source's description."""
        return self.source.description

    def read(self) -> GloveSample | None:
        """The next sample of the take; None after its end.

        Returns:
            The sample, or None.

        Raises:
            GloveStalled: the take's source stalled here.
        """
        if self._next < len(self.samples):
            self._next += 1
            return self.samples[self._next - 1]
        if self.stall is not None:
            raise self.stall
        return None

    def send_feedback(self, feedback: GloveFeedback) -> None:
        """Pass the torques on to the recorded source.

        Args:
            feedback: the torques for the feedback joints.
        """
        self.source.send_feedback(feedback)


def acquire(
    source: GloveSource,
    calibration: GloveCalibration,
    world: World,
    *,
    task: Task,
    mapping: AllegroMapping | HumanMapping | RetargetMapping | None = None,
    user: UserProfile | None = None,
    log: GloveLog | None = None,
    on_sample: Callable[[World], None] | None = None,
    sample_period_s: float = 0.01,
    steer: Steer | None = None,
    glove_filter: GloveFilter | None = None,
) -> AcquisitionResult:
    """Run flow 1 until the source ends or stalls; fills ``log`` per sample.

    The world advances until the next sample is due (one ``sample_period_s``
    past this one). A stall (:class:`GloveStalled`) stops the loop at once —
    the hand keeps its last targets and the world is not stepped further —
    and ends the result with :attr:`EndedBy.STALLED`; what was logged stays.

    Args:
        source: the glove (or its emulator or a replayed file).
        calibration: the user's calibration; it must hold every glove finger.
        world: the world to drive (:func:`acquisition_world`).
        task: when the object's support is released (and when it takes the object again).
        mapping: the glove-to-hand mapping; by default :class:`HumanMapping` for a human
            hand, the retargeter pinned on the tripod (:meth:`RetargetMapping.tripod`) for
            the Allegro (:class:`AllegroMapping`, the hand-tuned joint map, is the baseline).
        user: the operator, whose hand length scales the retargeting; the shipped
            ``default-user`` when None.
        log: where the per-sample values go; a new one by default.
        on_sample: called with the world after each sample (a viewer, a film).
        sample_period_s: the glove's sample period [s].
        steer: called per sample as ``steer(t_s, theta_rad, abduction_rad)`` with the operator's
            calibrated angles (time from the first sample); what it returns drives the hand
            instead (the assistant's completion). The log keeps the operator's own θ.
        glove_filter: a low-pass of the calibrated angles before they drive the hand (and
            ``steer``), reset at the first sample; None drives the hand with θ as calibrated.
            A zero-phase one (``zero_phase``) reads the whole take first (:class:`RecordedTake`),
            filters it, then drives the hand: an offline acquisition.

    Returns:
        How the run ended and what it measured.

    Raises:
        CalibrationError: the calibration lacks a glove finger (checked before the world moves).
    """
    _require_every_finger(calibration)
    if glove_filter is not None:
        glove_filter.reset()
    zero_phase: tuple[FloatArray, FloatArray] | None = None
    if glove_filter is not None and glove_filter.zero_phase:
        source = RecordedTake.of(source)
        zero_phase = glove_filter.filter_take(
            np.array([calibration.apply(x) for x in source.samples]).reshape(-1, 3, 3),
            np.array([float(x.psi_rad[5]) for x in source.samples]),
        )
    mapping = default_mapping(world.hand, user) if mapping is None else mapping
    log = GloveLog() if log is None else log
    dt = world.control_period_s
    t0: float | None = None
    release_at = None if world.spec is None else task.release_at_s
    hold_again_at = None if world.spec is None else task.hold_again_at_s
    ended_by, error = EndedBy.SOURCE_END, ""
    start_m = world.object_pose()[0] if world.spec is not None else None
    steps = n_read = 0
    max_force = 0.0
    while True:
        try:
            sample = source.read()
        except GloveStalled as exc:
            ended_by, error = EndedBy.STALLED, str(exc)
            break
        if sample is None:
            break
        n_read += 1
        # Timed from the sample's arrival: waiting for the glove is not the loop's work.
        start = time.perf_counter()
        if t0 is None:
            t0 = sample.t_s
        t_rel = sample.t_s - t0
        theta = calibration.apply(sample)
        abduction = float(sample.psi_rad[5])
        if zero_phase is not None:
            drive_theta, drive_abduction = zero_phase[0][n_read - 1], float(zero_phase[1][n_read - 1])
        elif glove_filter is not None:
            drive_theta, drive_abduction = glove_filter(theta, abduction)
        else:
            drive_theta, drive_abduction = theta, abduction
        if steer is not None:
            drive_theta, drive_abduction = steer(t_rel, drive_theta, drive_abduction)
        q = (
            mapping.to_joints(drive_theta, drive_abduction)
            if isinstance(mapping, HumanMapping)
            else mapping.to_allegro(drive_theta, drive_abduction)
        )
        world.command_joints(q)
        t_command, first_step = world.time_s, steps
        if release_at is not None and t_rel >= release_at - 1e-9:
            world.release_object()
            release_at = None
        if hold_again_at is not None and release_at is None and t_rel >= hold_again_at - 1e-9:
            world.hold_object(True)
            hold_again_at = None
        n = max(0, int(np.ceil((t_rel + sample_period_s - world.time_s) / dt - 1e-6)))
        world.step(n)
        steps += n
        tau = world.feedback_torques()
        forces = world.finger_contact_forces() if world.spec is not None else np.zeros((4, 3))
        max_force = max(max_force, float(np.linalg.norm(forces, axis=1).max()))
        human_tau = mapping.to_human_torques(tau).reshape(-1)
        source.send_feedback(GloveFeedback(world.time_s, human_tau))
        if on_sample is not None:
            on_sample(world)
        # One row at a time, after everything that could raise: the log's columns never differ in length.
        log.t_s.append(sample.t_s)
        log.world_t_s.append(t_command)
        log.world_step.append(first_step)
        log.psi_rad.append(sample.psi_rad)
        log.theta_rad.append(theta)
        log.q_cmd.append(q)
        log.finger_force_n.append(forces)
        log.feedback_allegro_nm.append(tau)
        log.feedback_glove_nm.append(human_tau)
        log.loop_s.append(time.perf_counter() - start)
    moved_m = float(np.linalg.norm(world.object_pose()[0] - start_m)) if start_m is not None else 0.0
    return AcquisitionResult(
        ended_by=ended_by,
        n_samples=len(log),
        n_world_steps=steps,
        duration_s=world.time_s,
        object_dropped=world.object_dropped() if world.spec is not None else False,
        max_finger_force_n=max_force,
        mean_loop_s=float(np.mean(log.loop_s)) if log.loop_s else 0.0,
        error=error,
        object_moved_m=moved_m,
    )


def default_mapping(hand: HandModel, user: UserProfile | None = None) -> HumanMapping | RetargetMapping:
    """The glove-to-hand mapping acquisition uses for a hand.

    Args:
        hand: the hand in the world.
        user: the operator (the retargeting's scale); the shipped ``default-user`` when None.

    Returns:
        θ straight into a human hand's joints, or the retargeter pinned on the tripod for the Allegro.
    """
    if hand.kind is HandKind.HUMAN:
        return HumanMapping(hand)
    return RetargetMapping.tripod(default_user() if user is None else user)


def _require_every_finger(calibration: GloveCalibration) -> None:
    """Fail before the world moves, not at the first sample: the loop needs all three chains."""
    for finger in GLOVE_FINGERS:
        calibration.finger(finger)


GLOVE_GROUP = "glove"
GLOVE_SCHEMA = "glove/1"


def _support_attrs(world: World, task: Task) -> dict[str, str | int | float | bool]:
    """When the object's support (the hold weld) carries it, for skill extraction's rest contacts.

    The weld is a constraint, not a contact: the recorded steps do not show it, so the
    episode says it. ``support_held`` at the start; ``support_release_s`` when the task lets
    go (the weld then softens for ``support_release_ramp_s``); ``support_hold_again_s`` when
    it takes the object back. Times from the take's first sample [s].
    """
    if world.spec is None:
        return {}
    attrs: dict[str, str | int | float | bool] = {"support_held": True}
    if task.release_at_s is not None:
        attrs["support_release_s"] = float(task.release_at_s)
        attrs["support_release_ramp_s"] = float(RELEASE_RAMP_S)
    if task.hold_again_at_s is not None:
        attrs["support_hold_again_s"] = float(task.hold_again_at_s)
    return attrs


def write_glove_group(
    path: str | Path,
    episode: str,
    log: GloveLog,
    calibration: GloveCalibration,
    *,
    source: str,
    attrs: dict[str, str | int | float | bool] | None = None,
) -> None:
    """Add the ``<episode>/glove`` group (docs/glove.md) to a closed recording.

    Args:
        path: the HDF5 recording.
        episode: the episode to add the group to; it must exist.
        log: the per-sample values.
        calibration: the calibration used, stored as JSON.
        source: the glove source's description.
        attrs: further attributes of the group.

    Raises:
        StoreError: the file cannot be written or has no such episode.
    """
    try:
        with h5py.File(path, "a") as f:
            if episode not in f:
                raise StoreError(f"{path} has no episode {episode!r} to add the glove data to")
            group = f[episode].require_group(GLOVE_GROUP)
            for name, values in log.arrays().items():
                if name in group:
                    del group[name]
                group.create_dataset(name, data=values)
            group.attrs["schema"] = GLOVE_SCHEMA
            group.attrs["calibration_json"] = calibration.to_json()
            group.attrs["user"] = calibration.user
            group.attrs["source"] = source
            group.attrs["channels"] = ",".join(c.value for c in CHANNELS)
            group.attrs["feedback_joints"] = ",".join(FEEDBACK_JOINTS)
            group.attrs["theta_fingers"] = ",".join(f.value for f in GLOVE_FINGERS)
            for key, value in (attrs or {}).items():
                group.attrs[key] = value
    except OSError as exc:
        raise StoreError(f"cannot write the glove data to {path}: {exc}") from exc


def record_acquisition(
    source: GloveSource,
    calibration: GloveCalibration,
    world: World,
    *,
    task: Task,
    path: str | Path,
    episode: str,
    mapping: AllegroMapping | HumanMapping | RetargetMapping | None = None,
    user: UserProfile | None = None,
    on_sample: Callable[[World], None] | None = None,
    log: GloveLog | None = None,
    overwrite: bool = False,
    steer: Steer | None = None,
    glove_filter: GloveFilter | None = None,
) -> AcquisitionResult:
    """:func:`acquire` with everything recorded to ``path``; the glove group is written even after a stall.

    The episode gets the task, user, source and hand (``hand``, and for a human hand
    ``hand_json``: the user's name and link lengths), ``ended_by`` and, on a stall, the error; its world steps
    are written by the recorder as they come, so nothing before a stall is lost.

    Args:
        source: the glove (or its emulator or a replayed file).
        calibration: the user's calibration; it must hold every glove finger.
        world: the world to drive; the recorder is attached for the run only.
        task: the task, named in the episode's attributes.
        path: the HDF5 recording, opened for appending.
        episode: the new episode's name.
        mapping: the glove-to-hand mapping; :func:`default_mapping` of the world's hand by default.
        user: the operator, for the default mapping's scale (:func:`acquire`).
        on_sample: called with the world after each sample.
        log: where the per-sample values go; a new one by default.
        overwrite: replace a recording its writer did not close instead of refusing it.
        steer: what drives the hand instead of the operator (:func:`acquire`).
        glove_filter: the low-pass of the calibrated angles (:func:`acquire`); None for none.

    Returns:
        How the run ended and what it measured.

    Raises:
        CalibrationError: the calibration lacks a glove finger (checked before the world moves).
        StoreError: the recording cannot be written.
    """
    _require_every_finger(calibration)
    log = GloveLog() if log is None else log
    result: AcquisitionResult | None = None
    begun = False
    try:
        with Recorder(path, mode="a", overwrite=overwrite) as recorder:
            recorder.begin_episode(
                episode,
                attrs={
                    "task": task.name,
                    "user": calibration.user,
                    "source": source.description,
                    **world.episode_attrs(),  # the hand's (World.hand) and the object's
                    **({} if glove_filter is None else {"glove_filter_hz": glove_filter.cutoff_hz}),
                    **({"glove_filter_zero_phase": True} if glove_filter and glove_filter.zero_phase else {}),
                    **_support_attrs(world, task),
                },
            )
            begun = True
            world.attach_recorder(recorder)
            try:
                result = acquire(
                    source,
                    calibration,
                    world,
                    task=task,
                    mapping=mapping,
                    user=user,
                    log=log,
                    on_sample=on_sample,
                    steer=steer,
                    glove_filter=glove_filter,
                )
            finally:
                world.attach_recorder(None)
            recorder.end_episode(
                attrs={
                    "ended_by": result.ended_by.value,
                    "error": result.error,
                    "dropped": result.object_dropped,
                }
            )
    finally:
        if begun:  # the episode exists: add what the glove did, also when the loop raised
            write_glove_group(path, episode, log, calibration, source=source.description)
    return result


def stalled_error(result: AcquisitionResult, path: str | Path | None) -> DeviceError:
    """The error to raise for a run that ended in a stall, saying where its samples are kept.

    Args:
        result: a run whose ``ended_by`` is :attr:`EndedBy.STALLED`.
        path: the recording, or None when nothing was recorded.

    Returns:
        A :class:`GloveStalled` with the stall's message.
    """
    where = f"; the {result.n_samples} samples before it are saved in {path}" if path is not None else ""
    return GloveStalled(f"{result.error}{where}")
