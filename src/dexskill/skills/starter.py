"""The starter library: scripted demonstrations by emulated users on their own hands, extracted and stored.

A :class:`StarterScript` is an acquisition task (object, support release, the glove's
motion for the user's own hand) plus the phases it means to show. :func:`demonstrate`
runs one for one emulated user, through the glove, its calibration and the human hand
in the world, into a recording; :func:`seed_library` extracts and stores every script
for N users; :func:`score_phases` compares an extracted skill with the script's intent.
Scripts register with :func:`starter_script`; docs/skills.md lists them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dexskill.core.config import as_int
from dexskill.core.errors import ConfigError, DexskillError
from dexskill.devices.glove_calibration import GloveCalibration
from dexskill.devices.glove_emulator import EmulatedUser, GloveEmulator, calibrate
from dexskill.devices.glove_filter import GloveFilter
from dexskill.experiments.acquisition import (
    AcquisitionResult,
    Task,
    acquisition_world,
    record_acquisition,
)
from dexskill.hands import HandModel, human_hand
from dexskill.sim import World, load_object
from dexskill.sim.objects import ObjectSpec
from dexskill.skills.extract import extract
from dexskill.skills.model import Skill
from dexskill.skills.motion_model import motion_from_recording
from dexskill.skills.phases import ContactState
from dexskill.skills.skill_motions import put_demonstration
from dexskill.skills.store import SkillStore

USER_HAND_LENGTHS_M = (0.16, 0.22)
"""The emulated users' hand lengths [m]: the glove emulator's range."""


@dataclass(frozen=True)
class ExpectedPhase:
    """A phase a script means to show: from ``t0_s`` [s], which fingers touch and how."""

    t0_s: float
    states: dict[str, ContactState]


@dataclass(frozen=True)
class StarterScript:
    """A scripted demonstration.

    Attributes:
        name: the skill's name in the library.
        task: builds the acquisition task for a user's hand (object, release, motion).
        expected: the phases the script means to show on that hand.
        tags: the skill's tags besides user, hand and object.
        object_spec: the object, for a script whose object is not a shipped one (the task's
            ``object_name`` then only names it).
        user_task: the task as an emulated user performs it who watches their own hand (their
            glove's sensors and calibration fitted through); :func:`demonstrate` uses it where given.
        take_filter_hz: where set, the take is recorded first and filtered forwards and backwards
            at this corner [Hz] before it drives the hand (:class:`GloveFilter`, ``zero_phase``).
        object_start_palm: where the support holds the object at the start on a user's hand,
            palm frame [m] (3,); the hand's object site when None.
    """

    name: str
    task: Callable[[HandModel], Task]
    expected: Callable[[HandModel], tuple[ExpectedPhase, ...]]
    tags: dict[str, str] = field(default_factory=dict)
    object_spec: Callable[[], ObjectSpec] | None = None
    user_task: Callable[[HandModel, EmulatedUser, GloveCalibration], Task] | None = None
    take_filter_hz: float | None = None
    object_start_palm: Callable[[HandModel], np.ndarray] | None = None


STARTER_SCRIPTS: dict[str, StarterScript] = {}
"""The registered scripts, by name (:func:`starter_scripts` loads them)."""


def starter_scripts() -> dict[str, StarterScript]:
    """Every shipped script, by name: those of :mod:`dexskill.skills.scripts`.

    Returns:
        The registry, loaded.
    """
    import dexskill.skills.scripts  # noqa: F401  (its modules register themselves)

    return STARTER_SCRIPTS


def starter_script(script: Callable[[], StarterScript]) -> Callable[[], StarterScript]:
    """Register a script: decorates a function that returns it.

    Args:
        script: a function of no arguments returning the script.

    Returns:
        The function, unchanged.

    Raises:
        ConfigError: a second script of the same name.
    """
    value = script()
    if value.name in STARTER_SCRIPTS:
        raise ConfigError(f"starter script {value.name!r} is registered twice")
    STARTER_SCRIPTS[value.name] = value
    return script


def emulated_user(index: int, *, seed: int = 0, users: int = 1) -> EmulatedUser:
    """User ``index`` of ``users``: hand lengths spread evenly over :data:`USER_HAND_LENGTHS_M`.

    Args:
        index: the user, 0 … users − 1.
        seed: the family's seed; user i's sensors come from ``default_rng([seed, i])``.
        users: how many users share the range.

    Returns:
        The user, named ``user-<seed>-<index>``.
    """
    low, high = USER_HAND_LENGTHS_M
    length = low + (high - low) * (index / (users - 1) if users > 1 else 0.5)
    rng = np.random.default_rng([seed, index])
    return EmulatedUser.random(rng, hand_length_m=length, name=f"user-{seed}-{index}")


@dataclass(frozen=True)
class RecordedDemo:
    """Where one script's demonstration was recorded, by whom, and how the run ended."""

    script: str
    user: str
    hand_length_m: float
    path: Path
    episode: str
    result: AcquisitionResult
    hand: HandModel


def demonstrate(
    script: StarterScript,
    user: EmulatedUser,
    path: str | Path,
    *,
    seed: int = 0,
    calibration: GloveCalibration | None = None,
    task: Task | None = None,
    filter_hz: float | None = None,
    zero_phase: bool = False,
    on_sample: Callable[[World], None] | None = None,
) -> RecordedDemo:
    """Run a script for one emulated user on their own hand and record it.

    The user is calibrated first (the glove's patterns and reference poses, as a real
    operator would be), then drives the human hand through the calibrated glove.

    Args:
        script: the script.
        user: the emulated user.
        path: the recording (HDF5), appended to.
        seed: seeds the calibration session, the glove's noise and the tactile noise.
        calibration: the user's calibration, when they have had one (a new session otherwise).
        task: the task as the user performs it (by default the script's ``user_task`` for this
            user and calibration where it has one, else its task for their hand).
        filter_hz: low-pass the calibrated angles at this corner frequency [Hz]
            (:class:`GloveFilter`) before the hand follows them; None: the script's
            ``take_filter_hz`` (zero-phase) where it has one, else θ as calibrated
            (docs/skills.md has the figures with and without).
        zero_phase: filter the whole take forwards and backwards (recorded first, then
            replayed: no delay) instead of causally, sample by sample.
        on_sample: called with the world after each glove sample (to read its contacts, say).

    Returns:
        Where the episode went and how the run ended.
    """
    if calibration is None:
        calibration = calibrate(user, np.random.default_rng([seed, 1]))
    hand = human_hand(user.profile)
    if task is None:
        task = script.task(hand) if script.user_task is None else script.user_task(hand, user, calibration)
    if script.object_spec is not None:
        spec: ObjectSpec | None = script.object_spec()
    else:
        spec = load_object(task.object_name) if task.object_name else None
    start = None if script.object_start_palm is None else script.object_start_palm(hand)
    world = acquisition_world(spec, np.random.default_rng([seed, 2]), hand=hand, object_pos_palm=start)
    source = GloveEmulator(user, task.motion_for(hand), np.random.default_rng([seed, 3]))
    episode = f"{script.name}-{user.profile.name}"
    if filter_hz is None and script.take_filter_hz is not None:
        filter_hz, zero_phase = script.take_filter_hz, True
    glove_filter = None if filter_hz is None else GloveFilter(filter_hz, zero_phase=zero_phase)
    result = record_acquisition(
        source,
        calibration,
        world,
        task=task,
        path=path,
        episode=episode,
        glove_filter=glove_filter,
        on_sample=on_sample,
    )
    return RecordedDemo(
        script.name, user.profile.name, user.profile.hand_length_m, Path(path), episode, result, hand
    )


@dataclass(frozen=True)
class PhaseScore:
    """How an extracted skill's phases agree with its script's.

    Attributes:
        count_matches: the skill has as many phases as the script.
        boundary_errors_s: per script boundary, the distance to the nearest skill boundary [s].
        contact_phases: contact-phases compared (a finger in a phase of the script).
        state_matches: of those, how many the skill gives the same state (sampled at
            each script phase's middle).
    """

    count_matches: bool
    boundary_errors_s: tuple[float, ...]
    contact_phases: int
    state_matches: int

    def to_json(self) -> dict[str, Any]:
        """The score as plain values."""
        return {
            "count_matches": self.count_matches,
            "boundary_errors_s": list(self.boundary_errors_s),
            "contact_phases": self.contact_phases,
            "state_matches": self.state_matches,
        }


def score_phases(skill: Skill, expected: tuple[ExpectedPhase, ...]) -> PhaseScore:
    """Compare an extracted skill's phases with those its script means.

    Args:
        skill: the extracted skill.
        expected: the script's phases, in time order.

    Returns:
        The score.
    """
    ends = [*(p.t0_s for p in expected[1:]), skill.duration_s]
    starts = np.array([p.t0_s for p in skill.phases[1:]])
    errors = tuple(
        float(np.min(np.abs(starts - p.t0_s))) if starts.size else float("inf") for p in expected[1:]
    )
    fingers = [c.finger for c in skill.contacts]
    compared = matches = 0
    for phase, end in zip(expected, ends, strict=True):
        middle = skill.phase_at(0.5 * (phase.t0_s + end))
        for finger, state in phase.states.items():
            compared += 1
            if finger in fingers and middle.state_of(fingers.index(finger)) is state:
                matches += 1
    return PhaseScore(len(skill.phases) == len(expected), errors, compared, matches)


@dataclass(frozen=True)
class SeedReport:
    """What :func:`seed_library` did: skills added, already there, and demonstrations that failed."""

    added: tuple[str, ...]
    existing: tuple[str, ...]
    failed: tuple[tuple[str, str], ...]
    scores: dict[str, PhaseScore]

    def to_json(self) -> dict[str, Any]:
        """The report as plain values."""
        return {
            "added": list(self.added),
            "existing": list(self.existing),
            "failed": [{"demo": d, "reason": r} for d, r in self.failed],
            "scores": {k: v.to_json() for k, v in self.scores.items()},
        }


def seed_library(
    store: SkillStore,
    recording: str | Path,
    *,
    users: int = 4,
    seed: int = 0,
    scripts: tuple[str, ...] | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> SeedReport:
    """Demonstrate every script for ``users`` emulated users, extract each and store it.

    Everything is seeded, so a second run makes the same skills, whose content hashes
    the store already holds: it adds nothing.

    Args:
        store: the skill store.
        recording: the HDF5 file the demonstrations are recorded to (replaced).
        users: how many users, their hands spread over :data:`USER_HAND_LENGTHS_M`.
        seed: the family's seed.
        scripts: the scripts' names; all registered ones when None.
        progress: called as ``progress(done, total, what)`` after each demonstration.

    Returns:
        What was added, what was there already, and what failed, with each skill's score.

    Raises:
        ConfigError: ``users`` or ``seed`` out of range, or an unknown script.
    """
    n_users = as_int(users, "--users", minimum=1, maximum=1000)
    seed = as_int(seed, "--seed", minimum=0)
    registry = starter_scripts()
    names = tuple(registry) if scripts is None else scripts
    for name in names:
        if name not in registry:
            raise ConfigError(f"unknown starter script {name!r}; known: {', '.join(registry)}")
    path = Path(recording)
    path.unlink(missing_ok=True)
    added: list[str] = []
    existing: list[str] = []
    failed: list[tuple[str, str]] = []
    scores: dict[str, PhaseScore] = {}
    total = n_users * len(names)
    done = 0
    for i in range(n_users):
        user = emulated_user(i, seed=seed, users=n_users)
        for name in names:
            script = registry[name]
            label = f"{name} by {user.profile.name}"
            try:
                demo = demonstrate(script, user, path, seed=seed)
                if not demo.result:
                    raise ConfigError(
                        f"the demonstration ended badly ({demo.result.to_json()['ended_by']}, "
                        f"dropped: {demo.result.object_dropped})"
                    )
                skill = extract(path, demo.episode, name=name)
                scores[f"{name}@{user.profile.name}"] = score_phases(skill, script.expected(demo.hand))
                tags = {
                    **script.tags,
                    "user": user.profile.name,
                    "hand": "human",
                    "object": str(skill.provenance.get("object", "")),
                    "source": "starter",
                }
                motion = motion_from_recording(path, demo.episode)
                stored = put_demonstration(store, name, skill, motion, tags)
                (added if stored.added else existing).append(stored.ref)
            except DexskillError as exc:
                failed.append((label, str(exc)))
            done += 1
            if progress is not None:
                progress(done, total, label)
    return SeedReport(tuple(added), tuple(existing), tuple(failed), scores)
