"""A synthetic glove user: hand size, a nonlinear cross-coupled sensor response, noise, scripted motion.

The emulator stands in for a person wearing the glove, for tests, benchmarks
and ``dexskill acquire --source emulator``. Per-user sensor offsets, gains,
curvatures and cross-coupling, and the DIP habit two sensors cannot see, are
drawn from the user's seed; :meth:`EmulatedUser.redonned` puts the glove on
again. Training patterns are made as §2.4 describes. docs/glove.md gives the
sensor model and its ranges.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from dexskill.core.errors import ConfigError
from dexskill.devices.glove import (
    FLEX_CHANNELS,
    Channel,
    GloveFeedback,
    GloveSample,
    GloveSource,
    GloveStalled,
)
from dexskill.devices.glove_calibration import GloveCalibration, ReferencePoses
from dexskill.devices.glove_fit import fit_network
from dexskill.devices.glove_patterns import TrainingPatterns, patterns_from_measurements
from dexskill.hands.human import GLOVE_FINGERS, GloveFinger, UserProfile

FloatArray = NDArray[np.float64]

FULL_SCALE_RAD = np.deg2rad(120.0)
"""Sensor full scale [rad]; offsets and noise are quoted as fractions of it."""

POSTURE_RANGES_DEG: dict[GloveFinger, tuple[tuple[float, float], tuple[float, float]]] = {
    GloveFinger.INDEX: ((-5.0, 80.0), (0.0, 95.0)),
    GloveFinger.OTHERS: ((-5.0, 80.0), (0.0, 95.0)),
    GloveFinger.THUMB: ((0.0, 60.0), (0.0, 70.0)),
}
"""(θ1, θ2) ranges [deg] of the postures a user makes with each finger."""

FLAT_DEG = np.array([0.0, 0.0, 0.0])
FIST_DEG = {
    GloveFinger.INDEX: np.array([75.0, 90.0, 60.0]),
    GloveFinger.OTHERS: np.array([75.0, 90.0, 60.0]),
    GloveFinger.THUMB: np.array([55.0, 65.0, 45.0]),
}
"""The two re-donning reference postures: the flat hand and the fist [deg]."""


@dataclass(frozen=True, eq=False)
class SensorResponse:
    """One finger's two flex sensors (the model is in docs/glove.md); angles in rad."""

    offset_rad: FloatArray
    gain: FloatArray
    curvature: FloatArray
    cross: float
    noise_rad: float = 0.005 * FULL_SCALE_RAD

    def read(self, theta_rad: FloatArray, rng: np.random.Generator | None = None) -> FloatArray:
        r"""Readings for true angles, by the sensor model of docs/glove.md.

        .. math::

            u = (\theta_1 + 0.15\,\theta_2, \; \theta_2 + 0.6\,\theta_3 - 0.1\,\theta_1), \qquad
            \psi = o + g \odot (u + b \odot u^2) + e\,\theta_1 \theta_2 \, (1, -1)

        Args:
            theta_rad: true angles (θ1, θ2, θ3) [rad], shape (n, 3) or (3,).
            rng: noise source; None for noise-free readings.

        Returns:
            ψ [rad], shape (n, 2).
        """
        th = np.atleast_2d(np.asarray(theta_rad, dtype=float))
        u = np.stack([th[:, 0] + 0.15 * th[:, 1], th[:, 1] + 0.6 * th[:, 2] - 0.1 * th[:, 0]], axis=1)
        product = self.cross * th[:, 0] * th[:, 1]
        psi = (
            self.offset_rad + self.gain * (u + self.curvature * u**2) + np.stack([product, -product], axis=1)
        )
        if rng is not None and self.noise_rad > 0:
            psi = psi + rng.normal(0.0, self.noise_rad, psi.shape)
        return psi

    @classmethod
    def random(cls, rng: np.random.Generator) -> SensorResponse:
        """A sensor pair drawn from ``rng`` (offsets, gains, curvature, cross-talk).

        Args:
            rng: the random source.

        Returns:
            The response.
        """
        return cls(
            offset_rad=np.deg2rad(rng.uniform(-20.0, 5.0, 2)),
            gain=rng.uniform(0.9, 1.1, 2),
            curvature=rng.uniform(-0.2, -0.12, 2),
            cross=float(rng.uniform(0.05, 0.1)),
        )


@dataclass(frozen=True, eq=False)
class EmulatedUser:
    """A synthetic operator: a profile (hand size), sensor responses and the DIP habit."""

    profile: UserProfile
    sensors: dict[GloveFinger, SensorResponse]
    dip_ratio: float = 0.7
    dip_spread_rad: float = np.deg2rad(3.0)

    @classmethod
    def random(
        cls, rng: np.random.Generator, *, hand_length_m: float | None = None, name: str = "emulated"
    ) -> EmulatedUser:
        """A user drawn from ``rng``.

        Args:
            rng: the random source.
            hand_length_m: hand length [m]; default uniform in 0.16…0.22 m.
            name: the user's name.

        Returns:
            The user, with default finger chains for the hand length.
        """
        length = float(rng.uniform(0.16, 0.22)) if hand_length_m is None else hand_length_m
        profile = UserProfile(name=name, hand_length_m=length)
        sensors = {f: SensorResponse.random(rng) for f in GLOVE_FINGERS}
        return cls(profile, sensors, dip_ratio=float(rng.uniform(0.6, 0.8)))

    def postures(self, finger: GloveFinger, n: int, rng: np.random.Generator) -> FloatArray:
        """True postures spread over the finger's working range (stratified in θ1 and θ2).

        Args:
            finger: index, others or thumb.
            n: number of postures.
            rng: the random source.

        Returns:
            θ [rad], shape (n, 3).
        """
        (a0, a1), (b0, b1) = POSTURE_RANGES_DEG[finger]
        # Stratified in θ1 and θ2 so that even 20 postures cover the range.
        u = (rng.permutation(n) + rng.uniform(0, 1, n)) / n
        v = (rng.permutation(n) + rng.uniform(0, 1, n)) / n
        theta1 = np.deg2rad(a0 + (a1 - a0) * u)
        theta2 = np.deg2rad(b0 + (b1 - b0) * v)
        return np.stack([theta1, theta2, self.dip(theta2, rng)], axis=1)

    def dip(self, theta2_rad: FloatArray, rng: np.random.Generator | None) -> FloatArray:
        """The user's DIP angle θ3 for a PIP angle θ2, clipped to 0…95°.

        Args:
            theta2_rad: θ2 [rad], any shape.
            rng: the random source of the habit's spread; None for none.

        Returns:
            θ3 [rad], the shape of ``theta2_rad``.
        """
        spread = 0.0 if rng is None else rng.normal(0.0, self.dip_spread_rad, np.shape(theta2_rad))
        return np.asarray(np.clip(self.dip_ratio * np.asarray(theta2_rad) + spread, 0.0, np.deg2rad(95.0)))

    def readings(
        self, finger: GloveFinger, theta_rad: FloatArray, rng: np.random.Generator | None
    ) -> FloatArray:
        """One finger's sensor readings for true angles.

        Args:
            finger: index, others or thumb.
            theta_rad: true angles [rad], shape (n, 3).
            rng: noise source; None for noise-free readings.

        Returns:
            ψ [rad], shape (n, 2).
        """
        return self.sensors[finger].read(theta_rad, rng)

    def redonned(self, rng: np.random.Generator, *, offset_fraction: float = 0.03) -> EmulatedUser:
        """The same user after putting the glove on again.

        Args:
            rng: the random source.
            offset_fraction: how far each sensor offset moves, ± this fraction of full scale.

        Returns:
            The user with shifted offsets.
        """
        sensors = {}
        for finger, s in self.sensors.items():
            shift = rng.choice([-1.0, 1.0], 2) * offset_fraction * FULL_SCALE_RAD
            sensors[finger] = replace(s, offset_rad=s.offset_rad + shift)
        return replace(self, sensors=sensors)

    def measure_patterns(
        self,
        finger: GloveFinger,
        n: int,
        rng: np.random.Generator,
        *,
        tip_noise_m: float = 0.5e-3,
        theta1_error_rad: float = np.deg2rad(5.0),
    ) -> TrainingPatterns:
        """§2.4's session: postures, their readings, measured tips and rough θ1, as training patterns.

        Args:
            finger: index, others or thumb.
            n: number of postures.
            rng: the random source.
            tip_noise_m: standard deviation of the tip measurement [m].
            theta1_error_rad: standard deviation of the rough θ1 estimate [rad].

        Returns:
            The patterns.

        Raises:
            CalibrationError: a measured tip lies out of the finger's reach.
        """
        theta = self.postures(finger, n, rng)
        psi = self.readings(finger, theta, rng)
        chain = self.profile.chain(finger)
        tips = chain.fk(theta) + rng.normal(0.0, tip_noise_m, (n, 2))
        estimate = theta[:, 0] + rng.normal(0.0, theta1_error_rad, n)
        return patterns_from_measurements(finger, chain, psi, tips, estimate)

    def reference_readings(
        self,
        finger: GloveFinger,
        rng: np.random.Generator,
        *,
        repeats: int = 5,
        pose_spread_rad: float = np.deg2rad(2.0),
    ) -> ReferencePoses:
        """Mean readings of a flat hand and a fist, the re-donning reference poses.

        Args:
            finger: index, others or thumb.
            rng: the random source.
            repeats: how many times each pose is made.
            pose_spread_rad: standard deviation of each repeat's posture [rad].

        Returns:
            The mean flat and fist readings.
        """
        out = []
        for pose in (FLAT_DEG, FIST_DEG[finger]):
            theta = np.deg2rad(pose) + rng.normal(0.0, pose_spread_rad, (repeats, 3))
            out.append(self.readings(finger, theta, rng).mean(axis=0))
        return ReferencePoses(out[0], out[1])

    def sample(
        self,
        t_s: float,
        theta_rad: FloatArray,
        rng: np.random.Generator | None,
        *,
        wrist_rad: FloatArray | None = None,
        abduction_rad: float = 0.0,
    ) -> GloveSample:
        """The glove's 10 readings for a hand posture.

        The same model as :meth:`SensorResponse.read`, for the three fingers at
        once: this runs once per glove sample inside the acquisition loop.

        Args:
            t_s: the sample's time [s].
            theta_rad: the posture [rad], shape (3 fingers, 3).
            rng: noise source; None for noise-free readings.
            wrist_rad: the three wrist channels [rad], shape (3,); default zero.
            abduction_rad: the abduction channel [rad].

        Returns:
            The sample.
        """
        o, g, b, e, sigma = self._stacked
        th = np.asarray(theta_rad, dtype=float)
        u = np.empty((3, 2))
        u[:, 0] = th[:, 0] + 0.15 * th[:, 1]
        u[:, 1] = th[:, 1] + 0.6 * th[:, 2] - 0.1 * th[:, 0]
        product = e * th[:, 0] * th[:, 1]
        flex = o + g * (u + b * u * u)
        flex[:, 0] += product
        flex[:, 1] -= product
        psi = np.empty(len(Channel))
        psi[0:3] = np.zeros(3) if wrist_rad is None else wrist_rad
        psi[5] = abduction_rad
        psi[_FLEX_INDEX] = flex
        if rng is not None:
            noise = rng.normal(0.0, 1.0, len(Channel))
            noise[_FLEX_INDEX] *= sigma[:, None]
            noise[_OTHER_INDEX] *= 0.003
            psi += noise
        return GloveSample(t_s, psi)

    @property
    def _stacked(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        cached = self.__dict__.get("_stack_cache")
        if cached is None:
            sensors = [self.sensors[f] for f in GLOVE_FINGERS]
            cached = (
                np.stack([s.offset_rad for s in sensors]),
                np.stack([s.gain for s in sensors]),
                np.stack([s.curvature for s in sensors]),
                np.array([s.cross for s in sensors]),
                np.array([s.noise_rad for s in sensors]),
            )
            object.__setattr__(self, "_stack_cache", cached)
        return cached


_FLEX_INDEX = np.array([FLEX_CHANNELS[f] for f in GLOVE_FINGERS])
"""(3, 2) sample indices of each glove finger's ψ1, ψ2."""
_OTHER_INDEX = np.array([0, 1, 2, 5])
"""Wrist and abduction channels."""


def calibrate(
    user: EmulatedUser,
    rng: np.random.Generator,
    *,
    n_patterns: int = 30,
    seed: int = 0,
    alpha: float | None = None,
) -> GloveCalibration:
    """A full calibration session of an emulated user: patterns and reference poses for every finger.

    Args:
        user: the emulated user.
        rng: the random source of the session.
        n_patterns: postures per finger.
        seed: seed of the network fit's restarts.
        alpha: the networks' weight decay; None chooses it per finger by cross-validation
            (:func:`~dexskill.devices.glove_fit.fit_network`; most of the session's time).

    Returns:
        The user's calibrations, each with its reference poses.

    Raises:
        ConfigError: ``alpha`` negative or not finite.
    """
    fingers = {}
    for finger in GLOVE_FINGERS:
        patterns = user.measure_patterns(finger, n_patterns, rng)
        cal = fit_network(patterns, seed=seed, alpha=alpha)
        fingers[finger] = cal.with_reference(user.reference_readings(finger, rng))
    return GloveCalibration(user.profile.name, fingers)


# ---------------------------------------------------------------------- scripted motion


@dataclass(frozen=True, eq=False)
class Motion:
    """A scripted hand motion: keyframe times (k,) [s] and postures (k, 3 fingers, 3) [rad].

    Between keyframes the posture moves with a smooth (cosine) blend; each
    finger's DIP follows the user's own θ3 = k θ2 habit when ``natural_dip``.
    """

    times_s: FloatArray
    postures_rad: FloatArray
    natural_dip: bool = True

    def __post_init__(self) -> None:
        t = np.asarray(self.times_s, dtype=float)
        p = np.asarray(self.postures_rad, dtype=float)
        if t.ndim != 1 or t.size < 1 or p.shape != (t.size, 3, 3):
            raise ConfigError(f"a motion needs times (k,) and postures (k, 3, 3), got {t.shape}, {p.shape}")
        if np.any(np.diff(t) <= 0) or t[0] != 0.0:
            raise ConfigError("motion keyframe times must start at 0 s and increase")
        object.__setattr__(self, "times_s", t)
        object.__setattr__(self, "postures_rad", p)

    @property
    def duration_s(self) -> float:
        """Time of the last keyframe [s]."""
        return float(self.times_s[-1])

    def at(self, t_s: float) -> FloatArray:
        """The posture at a time (held after the last keyframe).

        Args:
            t_s: the time [s], from 0.

        Returns:
            θ [rad], shape (3 fingers, 3).
        """
        t = self.times_s
        if t_s >= t[-1]:
            return np.array(self.postures_rad[-1])
        k = int(np.searchsorted(t, t_s, side="right")) - 1
        s = (t_s - t[k]) / (t[k + 1] - t[k])
        w = 0.5 - 0.5 * np.cos(np.pi * s)
        return np.asarray((1 - w) * self.postures_rad[k] + w * self.postures_rad[k + 1])


@dataclass
class GloveEmulator(GloveSource):
    """A glove worn by an :class:`EmulatedUser` performing a :class:`Motion`, sampled at ``rate_hz``.

    ``realtime`` paces the samples on the wall clock, like hardware; otherwise
    they come as fast as they are read. ``stall_after_s`` makes the glove go
    quiet at that time (raising :class:`GloveStalled`), for tests of the
    acquisition's safe stop. Feedback torques sent back are kept in
    ``feedback``.
    """

    user: EmulatedUser
    motion: Motion
    rng: np.random.Generator
    rate_hz: float = 100.0
    realtime: bool = False
    stall_after_s: float | None = None
    feedback: list[GloveFeedback] = field(default_factory=list)
    _k: int = 0
    _t0: float | None = None

    def __post_init__(self) -> None:
        if not (np.isfinite(self.rate_hz) and 1.0 <= self.rate_hz <= 2000.0):
            raise ConfigError(f"rate_hz must lie in 1…2000 Hz, got {self.rate_hz}")

    @property
    def description(self) -> str:
        """Which user and rate the samples come from."""
        return f"emulator:{self.user.profile.name}@{self.rate_hz:g}Hz"

    def read(self) -> GloveSample | None:
        """The next sample of the motion, paced on the wall clock when ``realtime``.

        Returns:
            The sample, or None after the end of the motion.

        Raises:
            GloveStalled: the time has reached ``stall_after_s``.
        """
        t = self._k / self.rate_hz
        if t > self.motion.duration_s + 1e-9:
            return None
        if self.stall_after_s is not None and t >= self.stall_after_s:
            raise GloveStalled(f"emulated glove went quiet at t = {t:.2f} s (stall_after_s)")
        if self.realtime:
            now = time.monotonic()
            if self._t0 is None:
                self._t0 = now
            delay = self._t0 + t - now
            if delay > 0:
                time.sleep(delay)
        self._k += 1
        posture = self.motion.at(t)
        if self.motion.natural_dip:
            posture[:, 2] = self.user.dip(posture[:, 1], None)
        return self.user.sample(t, posture, self.rng)

    def send_feedback(self, feedback: GloveFeedback) -> None:
        """Keep the torques in ``feedback``.

        Args:
            feedback: the torques for the feedback joints.
        """
        self.feedback.append(feedback)
