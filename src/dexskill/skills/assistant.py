"""The assistant of seed 000 §2.1, flow 3: watch the operator, complete a known skill, learn an unknown one.

:class:`Assistant` takes the calibrated glove stream a sample at a time and keeps a
:class:`~dexskill.skills.recognise.Recogniser` over the database's skills. Its modes:

- **watching**: the operator drives the hand. When one skill's posterior passes
  ``announce_p`` it announces it and, with completion on, **completes** it: from the
  recognised phase the hand follows the skill's motion for this operator's hand length
  (:meth:`~dexskill.skills.motion_model.MotionModel.trajectory_for`), blended from the
  operator's own posture over ``blend_s`` (or carrying their offset from it to the end,
  ``carry_offset``), at their pace within ``min_pace``–``max_pace``. A cancel
  (:meth:`Assistant.cancel`), or the operator's posture leaving the skill (farther than
  ``veto_rad`` from each of its postures within ``veto_window`` of the completion's phase)
  for ``veto_hold_s``, hands the hand back at once. Given the skill's contacts
  (:class:`~dexskill.skills.assist_grip.GripSchedule`) and the forces the fingers apply in
  the world, the completion also keeps the skill's grip (:class:`~dexskill.skills.assist_grip.GripKeeper`).
- **learning**: when "unknown" holds above ``unknown_p`` for ``unknown_hold_s`` (or from the
  start, with no skills at all, or when the operator asks, :meth:`Assistant.teach`) it keeps
  the demonstration; :meth:`Assistant.end_demonstration` returns its motion, to be extracted
  and stored, and the recogniser knows it from then on. Learning that started by itself
  keeps watching: a skill that passes ``announce_p`` later (its start hidden by an odd start
  pose) is still announced and completed.
- **paused**: a sample that is not finite, or a gap in the stream over ``stall_s``; the
  hand holds its last command and the assistant resumes with the next good sample.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dexskill.core.errors import ConfigError
from dexskill.skills.assist_grip import GripKeeper, GripSchedule
from dexskill.skills.motion_model import N_FEATURES, MotionModel, motion_from_stream
from dexskill.skills.recognise import UNKNOWN, Estimate, Recogniser

FloatArray = NDArray[np.float64]


class Mode(Enum):
    """What the assistant is doing."""

    WATCHING = "watching"
    COMPLETING = "completing"
    LEARNING = "learning"
    PAUSED = "paused"


class EventKind(Enum):
    """What happened."""

    ANNOUNCED = "announced"
    COMPLETED = "completed"
    VETOED = "vetoed"
    LEARNING = "learning"
    LEARNED = "learned"
    PAUSED = "paused"
    RESUMED = "resumed"


@dataclass(frozen=True)
class Event:
    """One thing the assistant did or noticed, at stream time ``t_s`` [s]."""

    t_s: float
    kind: EventKind
    skill: str = ""
    detail: str = ""

    def to_json(self) -> dict[str, Any]:
        """The event as plain values."""
        return {"t_s": self.t_s, "kind": self.kind.value, "skill": self.skill, "detail": self.detail}


@dataclass(frozen=True)
class AssistantConfig:
    """The assistant's thresholds (docs/assistant.md).

    Attributes:
        announce_p: a skill's posterior at which it is announced [-].
        announce_hold_s: how long it must stay there [s].
        announce_min_phase: how far into the skill the operator must be before it is announced [-].
        unknown_p: P(unknown) at which learning starts [-].
        unknown_hold_s: how long it must stay there [s].
        complete: complete an announced skill (else only announce it).
        blend_s: the blend from the operator's posture into the completion [s], when the
            offset is not carried.
        carry_offset: the completion keeps the operator's offset from the skill at the
            announcement to the end, adding the skill's motion to the grip their hand set up.
            It helps hands at the edge of the demonstrators' sizes and loses some rolls
            (docs/assistant.md has both), so it is off by default.
        min_pace: the slowest pace of a completion, × the skill's demonstrated pace [-]: the
            completion follows the operator's pace so far within ``min_pace``–``max_pace``.
        max_pace: the fastest [-]. At 1 a completion is never faster than the demonstrations
            were: a roll run faster than it was shown slips (docs/assistant.md).
        veto_rad: the RMS distance per feature from the completion that counts as the
            operator taking over [rad].
        veto_hold_s: how long the operator must be that far away [s].
        veto_window: the distance is to the skill's nearest posture within this much phase of
            the completion's [-]: an operator slower or faster than the completion is still on it.
        stall_s: a gap between samples longer than this is a stall [s].
        grip: keep the skill's grip while completing, where its contacts and the world's forces
            are known (module docstring).
        grip_force_n: the force a finger keeps where the skill touches without a known
            intensity (a supported object) [N].
        grip_gain: how fast a finger short of its force closes [rad/(N s)].
        grip_max_rad: the most a finger closes past the skill's posture [rad].
    """

    announce_p: float = 0.99
    announce_hold_s: float = 0.05
    announce_min_phase: float = 0.3
    unknown_p: float = 0.8
    unknown_hold_s: float = 0.3
    complete: bool = True
    blend_s: float = 0.2
    carry_offset: bool = False
    min_pace: float = 0.7
    max_pace: float = 1.0
    veto_rad: float = np.deg2rad(20.0)
    veto_hold_s: float = 0.02
    veto_window: float = 0.25
    stall_s: float = 0.1
    grip: bool = True
    grip_force_n: float = 20.0
    grip_gain: float = np.deg2rad(8.0)
    grip_max_rad: float = np.deg2rad(30.0)

    def __post_init__(self) -> None:
        for name in ("announce_p", "unknown_p"):
            if not 0.5 <= getattr(self, name) < 1.0:
                raise ConfigError(f"assistant setting {name} must lie in [0.5, 1), got {getattr(self, name)}")
        for name in (
            "announce_hold_s",
            "unknown_hold_s",
            "blend_s",
            "veto_rad",
            "veto_hold_s",
            "stall_s",
            "grip_force_n",
            "grip_gain",
            "grip_max_rad",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ConfigError(f"assistant setting {name} must be finite and ≥ 0, got {value}")
        if not (np.isfinite(self.max_pace) and 0 < self.min_pace <= self.max_pace):
            raise ConfigError(
                f"assistant settings min_pace and max_pace must satisfy 0 < min_pace ≤ max_pace, finite; "
                f"got {self.min_pace}, {self.max_pace}"
            )


@dataclass(frozen=True)
class Step:
    """What the assistant decided for one sample.

    Attributes:
        t_s: the sample's time [s].
        mode: the mode after it.
        estimate: the recogniser's belief (None while paused).
        command: the features the hand is to follow [rad] (N_FEATURES,): the operator's own
            while watching or learning, the completion's while completing, the last one while paused.
        events: what happened at this sample.
    """

    t_s: float
    mode: Mode
    estimate: Estimate | None
    command: FloatArray
    events: tuple[Event, ...] = ()


@dataclass
class _Completion:
    skill: str
    trajectory: FloatArray
    start_t_s: float
    start_phase: float
    duration_s: float
    offset: FloatArray
    carry: bool = False
    grip: GripKeeper | None = None
    far_since_s: float | None = None
    done: bool = False

    def distance(self, x: FloatArray, phase: float, window: float) -> float:
        """The operator's RMS distance per feature from the skill, at its nearest phase within ``window``."""
        grid = np.linspace(0.0, 1.0, len(self.trajectory))
        near = np.abs(grid - phase) <= window
        near[np.argmin(np.abs(grid - phase))] = True
        skill = self.trajectory[near] + (self.offset if self.carry else 0.0)
        return float(np.sqrt(np.mean((skill - x) ** 2, axis=1)).min())

    def command(self, t_s: float, blend_s: float) -> tuple[FloatArray, float]:
        phase = min(1.0, self.start_phase + (t_s - self.start_t_s) / self.duration_s)
        grid = np.linspace(0.0, 1.0, len(self.trajectory))
        target = np.array([np.interp(phase, grid, self.trajectory[:, j]) for j in range(N_FEATURES)])
        if self.carry:
            return target + self.offset, phase
        fade = max(0.0, 1.0 - (t_s - self.start_t_s) / blend_s) if blend_s > 0 else 0.0
        return target + fade * self.offset, phase


@dataclass
class _Demonstration:
    t_s: list[float] = field(default_factory=list)
    x: list[FloatArray] = field(default_factory=list)


class Assistant:
    """Flow 3 on a feature stream (module docstring).

    Args:
        recogniser: the recogniser over the known skills (the assistant adds learned ones to it).
        hand_length_m: the operator's hand length [m], for the completion's trajectory.
        config: the thresholds.
        grips: the skills' contacts by name, for the completion's grip (none: the postures alone).
    """

    def __init__(
        self,
        recogniser: Recogniser,
        *,
        hand_length_m: float,
        config: AssistantConfig | None = None,
        grips: Mapping[str, GripSchedule] | None = None,
    ) -> None:
        self.recogniser = recogniser
        self.hand_length_m = float(hand_length_m)
        self.config = config or AssistantConfig()
        self.grips = dict(grips or {})
        self.events: list[Event] = []
        self.start_demonstration()

    @property
    def mode(self) -> Mode:
        """The current mode."""
        return self._mode

    @property
    def completing(self) -> str | None:
        """The skill being completed, if any."""
        return None if self._completion is None else self._completion.skill

    @property
    def completion_under_way(self) -> bool:
        """Whether a completion is still moving towards the skill's end."""
        return self._completion is not None and not self._completion.done

    def start_demonstration(self) -> None:
        """Watch a new demonstration from its first sample (the recogniser starts afresh)."""
        self.recogniser.reset()
        self._demo = _Demonstration()
        self._completion: _Completion | None = None
        self._announced: str | None = None
        self._vetoed: set[str] = set()
        self._above_since: tuple[str, float] | None = None
        self._unknown_since: float | None = None
        self._cancel = False
        self._last_t_s: float | None = None
        self._last_command = np.zeros(N_FEATURES)
        self._mode = Mode.LEARNING if not self.recogniser.names else Mode.WATCHING
        self._learning_by_itself = False
        self._resume_mode = self._mode
        if self._mode is Mode.LEARNING:
            self.events.append(Event(0.0, EventKind.LEARNING, detail="no skill is known yet"))

    def cancel(self) -> None:
        """The operator's veto: hand control back at the next sample."""
        self._cancel = True

    def pause(self, reason: str) -> None:
        """Pause from outside (the glove stalled, or sent a bad sample); the next good sample resumes.

        Args:
            reason: what happened, for the event.
        """
        events: list[Event] = []
        self._pause(0.0 if self._last_t_s is None else self._last_t_s, reason, events)
        self.events.extend(events)

    def teach(self) -> None:
        """The operator's "learn this": switch to learning now, keeping the demonstration so far.

        For a skill the recogniser takes for a known one (and so would never learn by itself).
        """
        if self._mode in (Mode.WATCHING, Mode.COMPLETING):
            self._completion = None
            self._mode = Mode.LEARNING
            t = 0.0 if self._last_t_s is None else self._last_t_s
            self.events.append(Event(t, EventKind.LEARNING, detail="asked by the operator"))

    def step(self, t_s: float, x: FloatArray, finger_forces_n: FloatArray | None = None) -> Step:
        """Take one sample of the operator's features.

        Args:
            t_s: its time [s].
            x: its features [rad], (N_FEATURES,); a non-finite one pauses the assistant.
            finger_forces_n: the force each finger (index, middle, ring, thumb) applies to the
                object now [N] (4,), for the completion's grip (None: not known).

        Returns:
            The decision.
        """
        x = np.asarray(x, dtype=float)
        forces = None if finger_forces_n is None else np.asarray(finger_forces_n, dtype=float)
        if forces is not None and (forces.shape != (4,) or not np.all(np.isfinite(forces))):
            forces = None  # a bad force reading: the posture alone for this sample
        dt_s = 0.0 if self._last_t_s is None else max(0.0, t_s - self._last_t_s)
        events: list[Event] = []
        if x.shape != (N_FEATURES,) or not np.all(np.isfinite(x)):
            self._pause(t_s, "the glove sample is not finite", events)
            return self._step(t_s, None, events)
        if self._last_t_s is not None and t_s - self._last_t_s > self.config.stall_s:
            self._pause(self._last_t_s, f"no glove sample for {t_s - self._last_t_s:.2f} s", events)
        if self._last_t_s is not None and t_s <= self._last_t_s:
            self._pause(t_s, f"a glove sample went back in time ({t_s:g} s)", events)
            return self._step(t_s, None, events)
        if self._mode is Mode.PAUSED:
            self._mode = self._resume_mode
            events.append(Event(t_s, EventKind.RESUMED, detail=self._mode.value))
        self._last_t_s = t_s
        self._demo.t_s.append(t_s)
        self._demo.x.append(x)
        estimate = self.recogniser.update(t_s, x)
        command = x
        if self._mode is Mode.COMPLETING:
            command = self._follow(t_s, x, events, forces, dt_s)
        elif self._mode is Mode.WATCHING or (self._mode is Mode.LEARNING and self._learning_by_itself):
            # Learning that started by itself still watches: a known skill that the start of the
            # motion hid (a start pose, a calibration offset) is announced once it shows.
            self._watch(t_s, x, estimate, events)
            if self._mode is Mode.COMPLETING:
                command = self._follow(t_s, x, events, forces, dt_s)
        self._last_command = command
        return self._step(t_s, estimate, events, command)

    def _step(
        self, t_s: float, estimate: Estimate | None, events: list[Event], command: FloatArray | None = None
    ) -> Step:
        self.events.extend(events)
        out = self._last_command if command is None else command
        return Step(t_s, self._mode, estimate, np.array(out), tuple(events))

    def _pause(self, t_s: float, reason: str, events: list[Event]) -> None:
        if self._mode is not Mode.PAUSED:
            self._resume_mode = self._mode
            self._mode = Mode.PAUSED
            events.append(Event(t_s, EventKind.PAUSED, detail=reason))

    def _watch(self, t_s: float, x: FloatArray, estimate: Estimate, events: list[Event]) -> None:
        cfg = self.config
        top, p = estimate.top, estimate.top_probability
        if (
            top is not None
            and estimate.phase_of(top) >= cfg.announce_min_phase
            and p >= cfg.announce_p
            and self._announced is None
            and top not in self._vetoed
        ):
            if self._above_since is None or self._above_since[0] != top:
                self._above_since = (top, t_s)
            if t_s - self._above_since[1] >= cfg.announce_hold_s - 1e-9:
                self._announce(t_s, x, top, estimate.phase_of(top), events)
                return
        else:
            self._above_since = None
        if self._mode is Mode.LEARNING:
            return
        if estimate.unknown >= cfg.unknown_p:
            if self._unknown_since is None:
                self._unknown_since = t_s
            if t_s - self._unknown_since >= cfg.unknown_hold_s - 1e-9:
                self._mode = Mode.LEARNING
                self._learning_by_itself = True
                events.append(Event(t_s, EventKind.LEARNING, UNKNOWN, f"P(unknown) = {estimate.unknown:.2f}"))
        else:
            self._unknown_since = None

    def _announce(self, t_s: float, x: FloatArray, skill: str, phase: float, events: list[Event]) -> None:
        self._announced = skill
        events.append(Event(t_s, EventKind.ANNOUNCED, skill, f"phase {phase:.2f}"))
        if not self.config.complete:
            return
        model = self.recogniser.model(skill)
        trajectory = model.trajectory_for(self.hand_length_m)
        elapsed = t_s - self._demo.t_s[0]
        # The operator's own pace so far, within the bounds of the settings.
        pace = phase * model.duration_s / max(elapsed, 1e-3) if phase > 0 else 1.0
        speed = float(np.clip(pace, self.config.min_pace, self.config.max_pace))
        grid = np.linspace(0.0, 1.0, len(trajectory))
        here = np.array([np.interp(phase, grid, trajectory[:, j]) for j in range(N_FEATURES)])
        schedule = self.grips.get(skill) if self.config.grip else None
        keeper = (
            None
            if schedule is None
            else GripKeeper(schedule, trajectory, self.config.grip_gain, self.config.grip_max_rad)
        )
        duration_s = model.duration_s / speed
        self._completion = _Completion(
            skill, trajectory, t_s, phase, duration_s, x - here, self.config.carry_offset, keeper
        )
        self._mode = Mode.COMPLETING

    def _follow(
        self, t_s: float, x: FloatArray, events: list[Event], forces: FloatArray | None, dt_s: float
    ) -> FloatArray:
        completion = self._completion
        assert completion is not None
        command, phase = completion.command(t_s, self.config.blend_s)
        if completion.grip is not None and forces is not None:
            command = completion.grip.command(command, phase, forces, dt_s)
        distance = completion.distance(x, phase, self.config.veto_window)
        if distance > self.config.veto_rad:
            completion.far_since_s = t_s if completion.far_since_s is None else completion.far_since_s
        else:
            completion.far_since_s = None
        far = completion.far_since_s is not None and t_s - completion.far_since_s >= self.config.veto_hold_s
        if self._cancel or far:
            why = (
                "cancelled"
                if self._cancel
                else f"the operator left the skill by {np.degrees(distance):.0f}° RMS"
            )
            events.append(Event(t_s, EventKind.VETOED, completion.skill, why))
            self._cancel = False
            self._completion = None
            self._vetoed.add(completion.skill)  # not offered again in this demonstration
            self._announced = None
            self._mode = Mode.WATCHING
            return x
        if phase >= 1.0 and not completion.done:
            completion.done = True
            events.append(Event(t_s, EventKind.COMPLETED, completion.skill))
        return command

    def end_demonstration(self) -> MotionModel | None:
        """The demonstration is over: its motion if the assistant was learning, else None.

        Returns:
            The motion of the demonstration learned (to be stored and :meth:`learn` ed), or None.
        """
        learning = self._mode is Mode.LEARNING or (
            self._mode is Mode.PAUSED and self._resume_mode is Mode.LEARNING
        )
        if not learning or len(self._demo.t_s) < 10:
            return None
        try:
            return motion_from_stream(
                np.array(self._demo.t_s), np.array(self._demo.x), hand_length_m=self.hand_length_m
            )
        except ConfigError:
            return None

    def learn(
        self, name: str, model: MotionModel, t_s: float | None = None, grip: GripSchedule | None = None
    ) -> None:
        """Know a learned skill from now on.

        Args:
            name: its name in the database.
            model: its motion.
            t_s: when [s] (for the event); the last sample's time by default.
            grip: its contacts, for its completions' grip (None: the postures alone).
        """
        self.recogniser.add(name, model)
        if grip is not None:
            self.grips[name] = grip
        when = self._last_t_s if t_s is None else t_s
        self.events.append(Event(0.0 if when is None else when, EventKind.LEARNED, name))


def learned_name(taken: set[str] | list[str], prefix: str = "learned") -> str:
    """The first free automatic name: ``learned-1``, ``learned-2``, …

    Args:
        taken: names in use.
        prefix: the names' stem.

    Returns:
        The name.
    """
    used = set(taken)
    k = 1
    while f"{prefix}-{k}" in used:
        k += 1
    return f"{prefix}-{k}"
