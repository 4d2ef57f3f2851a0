"""The grip of a completion: a rolling skill's fingers press on its object as hard as the skill did.

A completion replays a skill's hand motion for the operator's hand length, but two hands
of one length need different postures to reach the same object: replayed on a hand it
was not recorded with, a grip can stop short of the object and the skill's roll never
happens (docs/assistant.md). The skill model of seed 000 is the object's motion *and* the
internal grasp forces, so a completion of a skill that rolls its object applies both:
where the skill's contact tracks say a finger touches (:class:`GripSchedule`), :class:`GripKeeper`
closes that finger along the way it closed in until its force in the world reaches the
skill's, and opens it back to the skill's posture where the skill lets go. A grasp that
holds its object fixed in the hand is left to the postures: the object goes where the
hand goes once it is held at all, and pressing to another hand's forces twists it.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dexskill.core.errors import ConfigError
from dexskill.skills.model import ContactState, Skill
from dexskill.skills.motion_model import N_FEATURES
from dexskill.skills.store import SkillStore

FloatArray = NDArray[np.float64]

FINGERS = ("index", "middle", "ring", "thumb")
"""The fingers a schedule covers, in the order of the world's finger forces."""

ROWS = (0, 1, 1, 2)
"""Each finger's row of flexion features: the index, the other fingers (one sensor row), the thumb."""


@dataclass(frozen=True)
class GripSchedule:
    """When each finger of a skill touches its object, on the skill's normalised time, and how hard.

    Attributes:
        phase: sample phases, 0 to 1 (n,).
        touching: whether each finger (:data:`FINGERS`) touches (n, 4).
        force_n: the normal force each applies where it touches [N] (n, 4); 0 elsewhere.
    """

    phase: FloatArray
    touching: NDArray[np.bool_]
    force_n: FloatArray

    @classmethod
    def from_skill(cls, skill: Skill, *, default_force_n: float, min_force_n: float = 1.0) -> GripSchedule:
        """The schedule of a stored skill.

        Args:
            skill: the skill; its contact tracks name their fingers.
            default_force_n: the force where a touching contact has no intensity (a supported
                object's, which statics does not fix) [N].
            min_force_n: the least force of a touching finger [N]: a light touch is still a touch.

        Returns:
            The schedule.
        """
        # Its forces as the fingertips alone showed them, as before rest contacts were recorded:
        # where they did not balance the load the default stands in, and the completion was tuned so.
        skill = skill.without_rests()
        n = len(skill.t_s)
        touching = np.zeros((n, len(FINGERS)), dtype=bool)
        force = np.zeros((n, len(FINGERS)))
        for k, contact in enumerate(skill.contacts):
            if contact.finger not in FINGERS:
                continue
            f = FINGERS.index(contact.finger)
            on = skill.active[:, k]
            normal = skill.c[:, k, 0]
            touching[:, f] |= on
            value = np.where(np.isfinite(normal), np.maximum(normal, min_force_n), default_force_n)
            force[:, f] = np.where(on, np.maximum(force[:, f], value), force[:, f])
        span = skill.t_s[-1] - skill.t_s[0]
        phase = (skill.t_s - skill.t_s[0]) / span if span > 0 else np.zeros(n)
        return cls(phase, touching, force)

    def targets(self, phase: float, margin: float) -> FloatArray:
        """Each finger's force target at a phase: 0 unless it touches throughout ``phase ± margin``.

        The margin keeps a finger from pressing before the replayed posture has brought it
        to the object, or after the skill has let go.

        Args:
            phase: the completion's phase [-].
            margin: the phase either side that must touch too [-].

        Returns:
            The targets [N] (4,).
        """
        near = np.abs(self.phase - phase) <= margin
        near[int(np.argmin(np.abs(self.phase - phase)))] = True
        on = self.touching[near].all(axis=0)
        return np.where(on, self.force_n[near].min(axis=0), 0.0)


def rolls(skill: Skill) -> bool:
    """Whether a skill rolls its object under a finger (its grip force is then part of its motion).

    Args:
        skill: the skill.

    Returns:
        True when a contact of some phase is rolling.
    """
    return any(c.state is ContactState.ROLLING for phase in skill.phases for c in phase.contacts)


def grip_schedules(
    store: SkillStore, names: Iterable[str], *, default_force_n: float
) -> dict[str, GripSchedule]:
    """The schedules of the stored skills that roll their object (:func:`rolls`), by name.

    Args:
        store: the skill store.
        names: the skills (their latest versions).
        default_force_n: as :meth:`GripSchedule.from_skill`.

    Returns:
        Name → schedule.

    Raises:
        StoreError: a name is not stored, or its skill is damaged.
    """
    out = {}
    for name in names:
        stored = store.get(name)
        skill = Skill.from_parts(stored.meta, stored.arrays, name=name)
        if rolls(skill):
            out[name] = GripSchedule.from_skill(skill, default_force_n=default_force_n)
    return out


@dataclass
class GripKeeper:
    """How far past a completion's posture each finger row closes to keep the skill's forces.

    Args:
        schedule: the skill's contacts.
        trajectory: the completion's features over the skill's phase [rad] (knots, N_FEATURES).
        gain: closing rate per newton short of the target [rad/(N s)].
        max_rad: the most a row closes past the skill's posture [rad].
        release_s: the time constant of opening back where the skill lets go [s].
        margin: as :meth:`GripSchedule.targets`.
    """

    schedule: GripSchedule
    trajectory: FloatArray
    gain: float
    max_rad: float
    release_s: float = 0.1
    margin: float = 0.03
    closure_rad: FloatArray = field(default_factory=lambda: np.zeros(3))
    directions: FloatArray = field(init=False)

    def __post_init__(self) -> None:
        if self.trajectory.ndim != 2 or self.trajectory.shape[1] != N_FEATURES:
            raise ConfigError(
                f"a grip keeper needs a trajectory (knots, {N_FEATURES}), got {self.trajectory.shape}"
            )
        grid = np.linspace(0.0, 1.0, len(self.trajectory))
        directions = np.zeros((3, 3))
        for row in range(3):
            fingers = [f for f in range(len(FINGERS)) if ROWS[f] == row]
            touched = self.schedule.touching[:, fingers].any(axis=1)
            if not touched.any():
                continue
            # The way the row closed from the skill's start to its first touch.
            first = float(self.schedule.phase[int(np.argmax(touched))])
            k = int(np.argmin(np.abs(grid - first)))
            step = self.trajectory[k, 3 * row : 3 * row + 3] - self.trajectory[0, 3 * row : 3 * row + 3]
            norm = float(np.linalg.norm(step))
            if norm > 1e-6:
                directions[row] = step / norm
        self.directions = directions

    def command(self, base: FloatArray, phase: float, finger_forces_n: FloatArray, dt_s: float) -> FloatArray:
        """The completion's command with each row closed as far as its forces need.

        Args:
            base: the completion's features at ``phase`` [rad] (N_FEATURES,).
            phase: its phase [-].
            finger_forces_n: the force each finger (:data:`FINGERS`) applies to the object now [N] (4,).
            dt_s: the time since the last command [s].

        Returns:
            The features to follow [rad] (N_FEATURES,).
        """
        targets = self.schedule.targets(phase, self.margin)
        forces = np.asarray(finger_forces_n, dtype=float)
        for row in range(3):
            fingers = [f for f in range(len(FINGERS)) if ROWS[f] == row and targets[f] > 0]
            if fingers:
                short = float(np.mean(targets[fingers] - forces[fingers]))
                closed = self.closure_rad[row] + dt_s * self.gain * short
                self.closure_rad[row] = np.clip(closed, 0.0, self.max_rad)
            else:
                self.closure_rad[row] *= float(np.exp(-dt_s / self.release_s))
        out = np.array(base, dtype=float)
        for row in range(3):
            out[3 * row : 3 * row + 3] += self.closure_rad[row] * self.directions[row]
        return out
