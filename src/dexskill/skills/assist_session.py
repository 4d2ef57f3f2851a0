"""The assistant in the virtual world: a demonstration watched, completed or learned, and its log.

:func:`run_assisted` runs one demonstration of an operator through the glove into their
own hand in the world (flow 1's loop, :func:`dexskill.experiments.acquisition.record_acquisition`),
with the :class:`~dexskill.skills.assistant.Assistant` steering the hand while it completes
a skill. :func:`learn_demonstration` stores what a learning assistant watched (the skill
extracted from the recording, with its motion) and teaches it to the recogniser.
:class:`SessionLog` keeps, per demonstration, every sample's posterior, phases, mode and
command, and the events, in HDF5 (docs/assistant.md lists the datasets).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from dexskill.core.errors import DeviceError, DexskillError, StoreError
from dexskill.devices.glove import GloveFeedback, GloveSample, GloveSource, GloveStalled
from dexskill.devices.glove_calibration import GloveCalibration
from dexskill.devices.glove_emulator import Motion
from dexskill.experiments.acquisition import AcquisitionResult, Task, acquisition_world, record_acquisition
from dexskill.hands import HandModel
from dexskill.sim.objects import ObjectSpec
from dexskill.sim.world import World
from dexskill.skills.assist_grip import GripSchedule, rolls
from dexskill.skills.assistant import Assistant, Event, EventKind, Mode, Step, learned_name
from dexskill.skills.extract import extract
from dexskill.skills.model import Skill
from dexskill.skills.motion_model import MotionModel, features
from dexskill.skills.operators import EmulatedOperator, Variability
from dexskill.skills.skill_motions import put_demonstration
from dexskill.skills.starter import StarterScript
from dexskill.skills.store import SkillStore

FloatArray = NDArray[np.float64]

MODE_CODES = {mode: i for i, mode in enumerate(Mode)}
"""A mode's code in the session log's ``mode`` dataset."""


@dataclass
class DemoLog:
    """Per sample of one demonstration: what the operator did and what the assistant made of it."""

    names: tuple[str, ...] = ()
    t_s: list[float] = field(default_factory=list)
    operator: list[FloatArray] = field(default_factory=list)
    command: list[FloatArray] = field(default_factory=list)
    mode: list[int] = field(default_factory=list)
    posterior: list[FloatArray] = field(default_factory=list)
    phase: list[FloatArray] = field(default_factory=list)

    def add(self, x: FloatArray, step: Step) -> None:
        """Log one sample.

        Args:
            x: the operator's features [rad].
            step: the assistant's decision for it.
        """
        k = len(self.names)
        estimate = step.estimate
        if estimate is not None and estimate.names[:k] == self.names and len(estimate.names) == k:
            posterior, phase = estimate.posterior, estimate.phase
        else:
            posterior, phase = np.full(k + 1, np.nan), np.full(k, np.nan)
        self.t_s.append(step.t_s)
        self.operator.append(np.asarray(x, dtype=float))
        self.command.append(step.command)
        self.mode.append(MODE_CODES[step.mode])
        self.posterior.append(posterior)
        self.phase.append(phase)


@dataclass(frozen=True)
class AssistedRun:
    """One demonstration with the assistant.

    Attributes:
        operator: who performed it.
        task: the task performed.
        result: how the world run ended.
        events: what the assistant did, in order.
        log: every sample.
        moved_m: the object's final displacement in its start frame [m] (3,); NaN without an object.
        turned_quat: its final rotation against the start (w, x, y, z) (4,).
        path: the recording.
        episode: its episode.
        cancelled_at_s: when the requested cancel was due [s] (None: none was asked for).
    """

    operator: str
    task: Task
    result: AcquisitionResult
    events: tuple[Event, ...]
    log: DemoLog
    moved_m: FloatArray
    turned_quat: FloatArray
    path: Path
    episode: str
    cancelled_at_s: float | None = None

    def first(self, kind: EventKind) -> Event | None:
        """The first event of a kind.

        Args:
            kind: the kind.

        Returns:
            The event, or None.
        """
        return next((e for e in self.events if e.kind is kind), None)

    def error_to(self, skill: Skill) -> tuple[float, float]:
        """How far the object ended from where the skill's own demonstration left it.

        Args:
            skill: the skill (its path is relative to its start, in its start frame).

        Returns:
            The position error [mm] and the rotation error [deg].
        """
        pos = 1000.0 * float(np.linalg.norm(self.moved_m - skill.object_pos_m[-1]))
        mine = Rotation.from_quat(self.turned_quat, scalar_first=True)
        theirs = Rotation.from_quat(skill.object_quat[-1], scalar_first=True)
        return pos, float(np.degrees((theirs.inv() * mine).magnitude()))


def run_assisted(
    assistant: Assistant,
    operator: EmulatedOperator,
    task: Task,
    spec: ObjectSpec | None,
    *,
    path: str | Path,
    episode: str,
    seed: int = 0,
    noise_scale: float = 1.0,
    cancel_after_s: float | None = None,
    hold_s: float = 2.0,
    max_hold_s: float = 8.0,
    on_step: Callable[[Step], None] | None = None,
    on_world: Callable[[World], None] | None = None,
) -> AssistedRun:
    """One demonstration by an emulated operator, the assistant watching (and steering while it completes).

    Args:
        assistant: the assistant; a new demonstration starts on it.
        operator: the operator, performing ``task`` through the glove.
        task: the task as they perform it (:meth:`EmulatedOperator.task`).
        spec: the task's object.
        path: the HDF5 recording (appended to).
        episode: the episode's name.
        seed: seeds the glove's noise and the tactile noise.
        noise_scale: ×, the glove's noise.
        cancel_after_s: the operator cancels a completion this long after it was announced [s]
            (a veto test).
        hold_s: how long the operator holds their last posture after the task's motion [s].
        max_hold_s: how long they wait at most for a completion still under way then [s]
            (the operator waits for the assistant to finish, as a person would).
        on_step: called with every decision (a live display).
        on_world: sees the world once it is built, before it moves (a live view).

    Returns:
        The run.

    Raises:
        StoreError: the recording cannot be written.
    """
    motion = task.motion
    held = Motion(
        np.append(motion.times_s, motion.duration_s + max(hold_s, max_hold_s)),
        np.concatenate([motion.postures_rad, motion.postures_rad[-1:]]),
        motion.natural_dip,
    )
    glove = operator.glove(held, np.random.default_rng([seed, 3]), noise_scale=noise_scale)
    return run_assisted_source(
        assistant,
        _WaitForCompletion(glove, assistant, motion.duration_s + hold_s),
        operator.calibration,
        operator.hand,
        task,
        spec,
        path=path,
        episode=episode,
        seed=seed,
        cancel_after_s=cancel_after_s,
        on_step=on_step,
        on_world=on_world,
        operator=operator.name,
    )


def run_performance(
    assistant: Assistant,
    operator: EmulatedOperator,
    script: StarterScript,
    variability: Variability | None,
    *,
    path: str | Path,
    episode: str,
    seed: int = 0,
    cancel_after_s: float | None = None,
    on_step: Callable[[Step], None] | None = None,
    on_world: Callable[[World], None] | None = None,
) -> AssistedRun:
    """:func:`run_assisted` of an operator performing a script their way, with the script's object.

    Args:
        assistant: the assistant.
        operator: the operator.
        script: the script.
        variability: the performance (None: as scripted).
        path: the HDF5 recording (appended to).
        episode: the episode's name.
        seed: seeds the glove's noise and the tactile noise.
        cancel_after_s: as :func:`run_assisted`.
        on_step: called with every decision.
        on_world: sees the world once it is built, before it moves.

    Returns:
        The run.
    """
    spec = script.object_spec() if script.object_spec is not None else None
    return run_assisted(
        assistant,
        operator,
        operator.task(script, variability),
        spec,
        path=path,
        episode=episode,
        seed=seed,
        noise_scale=1.0 if variability is None else variability.noise_scale,
        cancel_after_s=cancel_after_s,
        on_step=on_step,
        on_world=on_world,
    )


def run_assisted_source(
    assistant: Assistant,
    glove: GloveSource,
    calibration: GloveCalibration,
    hand: HandModel,
    task: Task,
    spec: ObjectSpec | None,
    *,
    path: str | Path,
    episode: str,
    seed: int = 0,
    cancel_after_s: float | None = None,
    on_step: Callable[[Step], None] | None = None,
    on_world: Callable[[World], None] | None = None,
    operator: str = "",
) -> AssistedRun:
    """:func:`run_assisted` for any glove source (a serial glove, a file): its samples drive ``hand``.

    A stall or a bad sample pauses the assistant (:class:`PausingSource`); the hand holds.

    Args:
        assistant: the assistant; a new demonstration starts on it.
        glove: the glove.
        calibration: its wearer's calibration.
        hand: the wearer's hand in the world.
        task: the task (its object and support times).
        spec: the object, or None for free motion.
        path: the HDF5 recording (appended to).
        episode: the episode's name.
        seed: seeds the tactile noise.
        cancel_after_s: as :func:`run_assisted`.
        on_step: called with every decision.
        on_world: sees the world once it is built, before it moves.
        operator: the operator's name, for the run.

    Returns:
        The run.

    Raises:
        StoreError: the recording cannot be written.
    """
    assistant.start_demonstration()
    assistant.recogniser.set_scene(spec)  # the object in the operator's hand
    log = DemoLog(assistant.recogniser.names)
    world = acquisition_world(spec, np.random.default_rng([seed, 2]), hand=hand)
    if on_world is not None:
        on_world(world)
    start = world.object_pose() if spec is not None else None
    cancel: dict[str, float] = {}

    def steer(t_s: float, theta_rad: FloatArray, abduction_rad: float) -> tuple[FloatArray, float]:
        if cancel_after_s is not None and assistant.mode is Mode.COMPLETING and "asked" not in cancel:
            announced = next(e for e in reversed(assistant.events) if e.kind is EventKind.ANNOUNCED)
            due = announced.t_s + cancel_after_s
            if t_s >= due - 1e-9:
                cancel["asked"] = due
                assistant.cancel()
        x = features(theta_rad, abduction_rad)
        forces = None if spec is None else np.linalg.norm(world.finger_contact_forces(), axis=1)
        step = assistant.step(t_s, x, forces)
        log.add(x, step)
        if on_step is not None:
            on_step(step)
        return step.command[:9].reshape(3, 3), float(step.command[9])

    first_event = len(assistant.events)
    source = PausingSource(glove, assistant.pause)
    result = record_acquisition(
        source, calibration, world, task=task, path=path, episode=episode, steer=steer
    )
    moved, turned = np.full(3, np.nan), np.array([1.0, 0.0, 0.0, 0.0])
    if start is not None:
        p, q = world.object_pose()
        r0 = Rotation.from_quat(start[1], scalar_first=True)
        moved = r0.inv().apply(p - start[0])
        turned = (r0.inv() * Rotation.from_quat(q, scalar_first=True)).as_quat(scalar_first=True)
    return AssistedRun(
        operator or calibration.user,
        task,
        result,
        tuple(assistant.events[first_event:]),
        log,
        moved,
        turned,
        Path(path),
        episode,
        cancel.get("asked"),
    )


class _Wrapped(GloveSource):
    """A glove source around another: its description, feedback and close are the wrapped one's."""

    source: GloveSource

    @property
    def description(self) -> str:
        """The wrapped source's."""
        return self.source.description

    def send_feedback(self, feedback: GloveFeedback) -> None:
        """Pass the force display's torques on.

        Args:
            feedback: the torques.
        """
        self.source.send_feedback(feedback)

    def close(self) -> None:
        """Close the wrapped source."""
        self.source.close()


class _WaitForCompletion(_Wrapped):
    """A glove source that ends at ``end_s``, or ``settle_s`` after a completion under way then has ended."""

    def __init__(
        self, source: GloveSource, assistant: Assistant, end_s: float, settle_s: float = 0.5
    ) -> None:
        self.source = source
        self._assistant = assistant
        self._end_s = end_s
        self._settle_s = settle_s

    def read(self) -> GloveSample | None:
        """The next sample, or None once past the end with no completion under way."""
        sample = self.source.read()
        if sample is None:
            return None
        if self._assistant.completion_under_way:
            self._end_s = max(self._end_s, sample.t_s + self._settle_s)  # then the object settles
        return sample if sample.t_s <= self._end_s else None


class PausingSource(_Wrapped):
    """A glove source whose stalls and bad samples pause the assistant instead of ending the run.

    Args:
        source: the glove.
        pause: called with the reason at each stall or bad sample.
        give_up_after: consecutive stalls or bad samples after which the stall is raised (the run ends).
    """

    def __init__(self, source: GloveSource, pause: Callable[[str], None], *, give_up_after: int = 20) -> None:
        self.source = source
        self._pause = pause
        self._give_up_after = give_up_after

    def read(self) -> GloveSample | None:
        """The next good sample, pausing the assistant over stalls and bad samples.

        Returns:
            The sample, or None at the end.

        Raises:
            GloveStalled: ``give_up_after`` stalls or bad samples in a row.
        """
        misses = 0
        while True:
            try:
                return self.source.read()
            except GloveStalled as exc:
                misses += 1
                self._pause(str(exc))
                if misses >= self._give_up_after:
                    raise
            except DeviceError as exc:
                misses += 1
                self._pause(str(exc))
                if misses >= self._give_up_after:
                    raise GloveStalled(f"{misses} bad glove samples in a row, the last: {exc}") from None


@dataclass(frozen=True)
class Learned:
    """What learning a demonstration did: the name it went under, or why it could not be stored."""

    name: str | None
    reason: str = ""

    def to_json(self) -> dict[str, Any]:
        """As plain values."""
        return {"name": self.name, "reason": self.reason}


def learn_demonstration(
    assistant: Assistant,
    store: SkillStore,
    run: AssistedRun,
    motion: MotionModel,
    *,
    tags: dict[str, str] | None = None,
) -> Learned:
    """Extract the skill from a learned demonstration's recording, store it under a new name, teach it.

    Args:
        assistant: the assistant that learned it (its recogniser knows the skill afterwards).
        store: the skill store.
        run: the demonstration.
        motion: its motion (:meth:`Assistant.end_demonstration`).
        tags: further tags.

    Returns:
        The name, or the reason nothing was stored (the recogniser then does not know it either).
    """
    name = learned_name([*assistant.recogniser.names, *(s.name for s in store.find())])
    try:
        skill = extract(run.path, run.episode, name=name)
        stored = put_demonstration(
            store, name, skill, motion, {"source": "assistant", "user": run.operator, **(tags or {})}
        )
    except DexskillError as exc:
        return Learned(None, str(exc))
    force_n = assistant.config.grip_force_n
    grip = GripSchedule.from_skill(skill, default_force_n=force_n) if rolls(skill) else None
    assistant.learn(stored.name, motion, grip=grip)
    return Learned(stored.name)


class SessionLog:
    """The assistant's session in HDF5: one group per demonstration (docs/assistant.md)."""

    def __init__(self) -> None:
        self.demos: list[tuple[str, DemoLog, tuple[Event, ...], dict[str, Any]]] = []

    def add(self, name: str, log: DemoLog, events: tuple[Event, ...], attrs: dict[str, Any]) -> None:
        """Keep one demonstration.

        Args:
            name: its group's name.
            log: its samples.
            events: its events.
            attrs: further attributes (the task, the operator, what was learned).
        """
        self.demos.append((name, log, events, attrs))

    def write(self, path: str | Path) -> Path:
        """Write the session (to a temporary file, then renamed over ``path``).

        Args:
            path: the HDF5 file.

        Returns:
            The path.

        Raises:
            StoreError: it cannot be written.
        """
        out = Path(path)
        tmp = out.with_name(out.name + ".tmp")
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            with h5py.File(tmp, "w") as f:
                f.attrs["modes"] = ",".join(m.value for m in Mode)
                for name, log, events, attrs in self.demos:
                    g = f.create_group(name)
                    k = len(log.names)
                    n = len(log.t_s)
                    g.create_dataset("t_s", data=np.asarray(log.t_s, dtype=float))
                    g.create_dataset(
                        "operator_rad", data=np.asarray(log.operator, dtype=float).reshape(n, -1)
                    )
                    g.create_dataset("command_rad", data=np.asarray(log.command, dtype=float).reshape(n, -1))
                    g.create_dataset("mode", data=np.asarray(log.mode, dtype=np.int64))
                    g.create_dataset(
                        "posterior", data=np.asarray(log.posterior, dtype=float).reshape(n, k + 1)
                    )
                    g.create_dataset("phase", data=np.asarray(log.phase, dtype=float).reshape(n, k))
                    g.attrs["skills"] = json.dumps(list(log.names))
                    g.attrs["events"] = json.dumps([e.to_json() for e in events])
                    for key, value in attrs.items():
                        g.attrs[key] = (
                            value if isinstance(value, (int, float, str, bool)) else json.dumps(value)
                        )
            os.replace(tmp, out)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise StoreError(f"cannot write the assistant's session log {out}: {exc}") from None
        return out
