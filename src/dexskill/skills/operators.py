"""Emulated operators for the assistant: users of their own hand size who perform a script their own way.

An :class:`EmulatedOperator` is an emulated glove user (:mod:`dexskill.devices.glove_emulator`)
with their calibration and their own hand. :class:`Variability` is how one performance
departs from the script: speed ×0.7–1.5, amplitude (the postures' distance from the open
hand) ×0.85–1.15, a start pose off by up to 8° per joint, the sensors' noise ×0.5–2, and
a hesitation of 0.1–0.4 s at a random moment in half the performances.
:meth:`EmulatedOperator.stream` gives what the assistant sees: the calibrated features.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dexskill.core.errors import ConfigError
from dexskill.devices.glove_calibration import GloveCalibration
from dexskill.devices.glove_emulator import EmulatedUser, GloveEmulator, Motion, calibrate
from dexskill.experiments.acquisition import Task
from dexskill.experiments.allegro_mapping import HUMAN_OPEN_DEG
from dexskill.hands import HandModel, human_hand
from dexskill.skills.motion_model import ABDUCTION_CHANNEL, features
from dexskill.skills.starter import StarterScript, emulated_user

FloatArray = NDArray[np.float64]

SPEED_RANGE = (0.7, 1.5)
"""A performance's speed against the script's [-]."""

AMPLITUDE_RANGE = (0.85, 1.15)
"""How far a performance's postures go from the open hand, against the script's [-]."""

START_OFFSET_DEG = 8.0
"""The largest offset of a performance's start pose per joint [deg]."""

NOISE_RANGE = (0.5, 2.0)
"""The sensors' noise against the user's own [-]."""

HESITATION_RANGE_S = (0.1, 0.4)
"""How long a hesitation lasts [s]."""

HESITATION_CHANCE = 0.5
"""The chance that a performance has one [-]."""

RATE_HZ = 100.0
"""The glove's sample rate [Hz]."""


@dataclass(frozen=True)
class Variability:
    """How one performance departs from its script (module docstring).

    Attributes:
        speed: ×, the script's times are divided by it.
        amplitude: ×, of each posture's departure from the open hand.
        start_offset_rad: added to the first posture [rad], (3 fingers, 3).
        noise_scale: ×, the sensors' noise.
        hesitation_at: where in the performance the operator pauses, as a fraction of it (None: no pause).
        hesitation_s: how long [s].
    """

    speed: float = 1.0
    amplitude: float = 1.0
    start_offset_rad: FloatArray = dataclasses.field(default_factory=lambda: np.zeros((3, 3)))
    noise_scale: float = 1.0
    hesitation_at: float | None = None
    hesitation_s: float = 0.0

    def __post_init__(self) -> None:
        if not (self.speed > 0 and self.amplitude > 0 and self.noise_scale >= 0 and self.hesitation_s >= 0):
            raise ConfigError(f"a variability needs speed, amplitude > 0 and noise, hesitation ≥ 0: {self}")
        if np.shape(self.start_offset_rad) != (3, 3):
            raise ConfigError("start_offset_rad must have shape (3 fingers, 3 joints)")

    @classmethod
    def random(cls, rng: np.random.Generator) -> Variability:
        """A performance drawn from the ranges of the module.

        Args:
            rng: the random source.

        Returns:
            The variability.
        """
        hesitate = rng.random() < HESITATION_CHANCE
        return cls(
            speed=float(np.exp(rng.uniform(*np.log(SPEED_RANGE)))),
            amplitude=float(rng.uniform(*AMPLITUDE_RANGE)),
            start_offset_rad=np.deg2rad(rng.uniform(-START_OFFSET_DEG, START_OFFSET_DEG, (3, 3))),
            noise_scale=float(rng.uniform(*NOISE_RANGE)),
            hesitation_at=float(rng.uniform(0.1, 0.6)) if hesitate else None,
            hesitation_s=float(rng.uniform(*HESITATION_RANGE_S)) if hesitate else 0.0,
        )

    def apply(self, motion: Motion) -> Motion:
        """The motion as this performance makes it.

        Args:
            motion: the script's motion on the operator's hand.

        Returns:
            The performed motion.
        """
        open_ = np.deg2rad(HUMAN_OPEN_DEG)
        times = motion.times_s / self.speed
        postures = open_ + self.amplitude * (motion.postures_rad - open_)
        postures[0] = postures[0] + self.start_offset_rad
        if self.hesitation_at is not None and self.hesitation_s > 0:
            at = self.hesitation_at * times[-1]
            held = Motion(times, postures, motion.natural_dip).at(at)
            before = times < at - 1e-6
            after = ~before
            times = np.concatenate(
                [times[before], [at, at + self.hesitation_s], times[after] + self.hesitation_s]
            )
            postures = np.concatenate([postures[before], [held, held], postures[after]])
            keep = np.append(True, np.diff(times) > 1e-6)
            times, postures = times[keep], postures[keep]
        return Motion(times, postures, motion.natural_dip)


@dataclass(frozen=True, eq=False)
class EmulatedOperator:
    """An emulated glove user with their calibration and their own hand.

    Attributes:
        user: the glove user (hand size, sensors).
        calibration: their calibration.
        hand: their hand in the world.
    """

    user: EmulatedUser
    calibration: GloveCalibration
    hand: HandModel

    @classmethod
    def make(cls, user: EmulatedUser, rng: np.random.Generator) -> EmulatedOperator:
        """Calibrate a user (a full session) and take their hand.

        Args:
            user: the glove user.
            rng: the calibration session's random source.

        Returns:
            The operator.
        """
        return cls(user, calibrate(user, rng), human_hand(user.profile))

    @property
    def name(self) -> str:
        """The user's name."""
        return self.user.profile.name

    @property
    def hand_length_m(self) -> float:
        """The user's hand length [m]."""
        return float(self.user.profile.hand_length_m)

    def task(self, script: StarterScript, variability: Variability | None = None) -> Task:
        """The script's task as this operator performs it.

        Args:
            script: the script.
            variability: the performance (None: as scripted).

        Returns:
            The task, its motion the operator's own and its support times scaled with the speed.
        """
        task = script.task(self.hand)
        motion = task.motion_for(self.hand)
        if variability is None:
            return dataclasses.replace(task, motion=motion, grasps=())
        performed = variability.apply(motion)
        stretch = performed.duration_s / motion.duration_s
        release = None if task.release_at_s is None else task.release_at_s * stretch
        again = None if task.hold_again_at_s is None else task.hold_again_at_s * stretch
        return dataclasses.replace(
            task, motion=performed, grasps=(), release_at_s=release, hold_again_at_s=again
        )

    def glove(self, motion: Motion, rng: np.random.Generator, *, noise_scale: float = 1.0) -> GloveEmulator:
        """The glove on this operator performing a motion.

        Args:
            motion: the performed motion.
            rng: the sensor noise's random source.
            noise_scale: ×, the sensors' noise.

        Returns:
            The glove emulator.
        """
        user = self.user
        if noise_scale != 1.0:
            sensors = {
                f: dataclasses.replace(s, noise_rad=s.noise_rad * noise_scale)
                for f, s in user.sensors.items()
            }
            user = dataclasses.replace(user, sensors=sensors)
        return GloveEmulator(user, motion, rng, rate_hz=RATE_HZ)

    def stream(
        self, motion: Motion, rng: np.random.Generator, *, noise_scale: float = 1.0
    ) -> tuple[FloatArray, FloatArray]:
        """What the assistant sees of a performance: the calibrated features per glove sample.

        Args:
            motion: the performed motion.
            rng: the sensor noise's random source.
            noise_scale: ×, the sensors' noise.

        Returns:
            Sample times [s] (n,) and features [rad] (n, 10).
        """
        glove = self.glove(motion, rng, noise_scale=noise_scale)
        times, rows = [], []
        while (sample := glove.read()) is not None:
            times.append(sample.t_s)
            rows.append(features(self.calibration.apply(sample), float(sample.psi_rad[ABDUCTION_CHANNEL])))
        return np.array(times), np.array(rows)


def operators(
    n: int, *, seed: int, progress: Callable[[int, int, str], None] | None = None
) -> list[EmulatedOperator]:
    """``n`` operators, hand sizes spread over the glove's range, each calibrated (a few seconds each).

    Args:
        n: how many.
        seed: the family's seed: different seeds give disjoint users.
        progress: called as ``progress(done, n, name)`` after each calibration.

    Returns:
        The operators, named ``user-<seed>-<i>``.
    """
    out = []
    for i in range(n):
        user = emulated_user(i, seed=seed, users=n)
        out.append(EmulatedOperator.make(user, np.random.default_rng([seed, i, 7])))
        if progress is not None:
            progress(i + 1, n, user.profile.name)
    return out
