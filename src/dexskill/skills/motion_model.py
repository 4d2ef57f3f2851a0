"""A skill's hand motion as the recogniser and the completion need it, kept beside the skill.

The skill itself is object-centric (:mod:`dexskill.skills.model`); the assistant watches the
operator's hand. :class:`MotionModel` is the operator's calibrated glove angles over the
demonstration, on :data:`N_KNOTS` knots of normalised time: the mean, the spread and each
demonstration aligned onto the mean's time axis (by DTW, so a pause or a slower start
does not smear it), with the demonstrator's hand length, from which the completion
interpolates a trajectory for another hand. It is built from one demonstration and merged
with each further one, so a skill learned from one demonstration sharpens as it is seen again.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np
from dtaidistance import dtw_ndim
from numpy.typing import NDArray

from dexskill.core.errors import ConfigError, StoreError
from dexskill.devices.glove import CHANNELS, Channel
from dexskill.experiments.acquisition import GLOVE_GROUP

ABDUCTION_CHANNEL = CHANNELS.index(Channel.INDEX_ABDUCTION)
"""The abduction sensor's index in a glove sample."""

DEFAULT_HAND_LENGTH_M = 0.19
"""The hand length taken for an episode that does not say [m]: the middle of the glove's users."""

FloatArray = NDArray[np.float64]

N_KNOTS = 50
"""Knots of normalised time a motion is kept on [-]."""

N_FEATURES = 10
"""Features per sample: θ1, θ2, θ3 of index, others and thumb [rad], then the index abduction [rad]."""

SIGMA_FLOOR_RAD = np.deg2rad(3.0)
"""The spread a motion keeps however alike its demonstrations were [rad]: the calibration's own
error (a few degrees, docs/glove.md) and the users' differences one demonstration cannot show."""

MIN_DURATION_S = 0.3
"""The shortest demonstration a motion is made from [s]."""

_ARRAYS = ("demos", "hand_length_m", "durations_s")


def features(theta_rad: FloatArray, abduction_rad: float) -> FloatArray:
    """One sample's features from the calibrated angles.

    Args:
        theta_rad: θ [rad], shape (3 fingers, 3): rows index, others, thumb.
        abduction_rad: the index abduction sensor [rad].

    Returns:
        The features, shape (:data:`N_FEATURES`,).
    """
    return np.append(np.asarray(theta_rad, dtype=float).reshape(9), float(abduction_rad))


def resample(t_s: FloatArray, values: FloatArray, n: int = N_KNOTS) -> FloatArray:
    """Values over a demonstration, linearly resampled onto ``n`` knots of normalised time.

    Args:
        t_s: sample times [s], shape (m,), increasing.
        values: shape (m, d).
        n: knots.

    Returns:
        Shape (n, d).
    """
    s = (t_s - t_s[0]) / (t_s[-1] - t_s[0])
    grid = np.linspace(0.0, 1.0, n)
    return np.stack([np.interp(grid, s, values[:, j]) for j in range(values.shape[1])], axis=1)


def _warp(reference: FloatArray, demo: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``demo`` (n, d) warped onto ``reference``'s knots by DTW, and where each knot fell in it.

    Returns:
        The warped demo (n, d), each knot the mean of its matches, and the mean matched
        knot of ``demo`` per knot of ``reference`` (n,).
    """
    path = np.asarray(dtw_ndim.warping_path(reference, demo, use_c=True))
    count = np.bincount(path[:, 0], minlength=len(reference)).astype(float)
    out = np.zeros_like(reference)
    np.add.at(out, path[:, 0], demo[path[:, 1]])
    where = np.bincount(path[:, 0], weights=path[:, 1], minlength=len(reference))
    return out / count[:, None], where / count


def consensus(demos: FloatArray) -> FloatArray:
    """The demonstrations on one time axis: their average timing, not any one's.

    The medoid demonstration (least total DTW distance to the others) is the reference;
    every demonstration is warped onto it; the reference's knots are then moved to the
    demonstrations' mean timing, so that a pause or a slow start of the reference is not
    in the consensus.

    Args:
        demos: each demonstration on its own normalised time [rad], (m, knots, features).

    Returns:
        Each warped onto the consensus time axis, (m, knots, features).
    """
    m, n = demos.shape[:2]
    if m == 1:
        return np.array(demos)
    cost = np.array([[dtw_ndim.distance(a, b, use_c=True) for b in demos] for a in demos])
    reference = demos[int(np.argmin(cost.sum(axis=1)))]
    warped, timing = zip(*(_warp(reference, d) for d in demos), strict=True)
    mean_timing = np.mean(timing, axis=0) / (n - 1)
    mean_timing = np.maximum.accumulate(mean_timing)
    mean_timing = (mean_timing - mean_timing[0]) / max(mean_timing[-1] - mean_timing[0], 1e-9)
    grid = np.linspace(0.0, 1.0, n)
    # Knots where the timing stands still (a pause) are merged before the inverse warp.
    keep = np.append(True, np.diff(mean_timing) > 1e-9)
    out = np.empty_like(demos)
    for k, w in enumerate(warped):
        for j in range(demos.shape[2]):
            out[k, :, j] = np.interp(grid, mean_timing[keep], w[keep, j])
    return out


@dataclass(frozen=True, eq=False)
class MotionModel:
    """A skill's hand motion over normalised time s ∈ [0, 1].

    The demonstrations are kept as recorded (each on its own normalised time); their
    :func:`consensus` gives the aligned set, its mean and its variance.

    Attributes:
        demos: each demonstration on its own normalised time [rad], (m, knots, :data:`N_FEATURES`).
        hand_length_m: each demonstrator's hand length [m], (m,).
        durations_s: each demonstration's duration [s], (m,).
    """

    demos: FloatArray
    hand_length_m: FloatArray
    durations_s: FloatArray

    def __post_init__(self) -> None:
        m = self.demos.shape[0] if self.demos.ndim == 3 else -1
        ok = (
            m >= 1
            and self.demos.shape[1] >= 2
            and self.demos.shape[2] == N_FEATURES
            and self.hand_length_m.shape == (m,)
            and self.durations_s.shape == (m,)
        )
        if not ok:
            raise ConfigError(
                f"a motion model needs demos (m, knots, {N_FEATURES}) and m hand lengths and "
                f"durations; got {self.demos.shape}, {self.hand_length_m.shape}, {self.durations_s.shape}"
            )
        values = (self.demos, self.hand_length_m, self.durations_s)
        if not all(np.all(np.isfinite(v)) for v in values):
            raise ConfigError("a motion model's arrays must be finite")
        if np.any(self.durations_s < MIN_DURATION_S):
            raise ConfigError(f"a motion model's demonstrations must last ≥ {MIN_DURATION_S} s")
        aligned = consensus(self.demos)
        object.__setattr__(self, "aligned", aligned)
        object.__setattr__(self, "mean", aligned.mean(axis=0))
        object.__setattr__(self, "var", aligned.var(axis=0))

    aligned: FloatArray = field(init=False, repr=False)
    """The demonstrations on the consensus time axis [rad], (m, knots, features)."""
    mean: FloatArray = field(init=False, repr=False)
    """Their mean [rad], (knots, features)."""
    var: FloatArray = field(init=False, repr=False)
    """Their variance [rad²], (knots, features); zero for one demonstration."""

    @property
    def n_demos(self) -> int:
        """How many demonstrations the model holds."""
        return int(self.demos.shape[0])

    @property
    def duration_s(self) -> float:
        """The mean duration of the demonstrations [s]."""
        return float(np.mean(self.durations_s))

    def trajectory_for(self, hand_length_m: float) -> FloatArray:
        """The motion as a demonstrator of this hand length would make it (:meth:`for_hand`'s mean).

        Args:
            hand_length_m: the operator's hand length [m].

        Returns:
            Features [rad], (knots, features).
        """
        return self.for_hand(hand_length_m)[0]

    def for_hand(self, hand_length_m: float) -> tuple[FloatArray, FloatArray]:
        """The mean and variance of the motion for a hand of this length.

        A least-squares line in hand length per knot and feature through the demonstrations,
        when at least three span 1 cm of hand length or more, with the residuals' variance
        (over m − 2 degrees of freedom); the mean and variance otherwise. The line is kept
        within the demonstrations' own range at every knot, widened by their spread: it
        does not extrapolate far past them.

        Args:
            hand_length_m: the operator's hand length [m].

        Returns:
            The mean [rad] and the variance [rad²], each (knots, features).
        """
        lengths = self.hand_length_m
        if self.n_demos < 3 or lengths.max() - lengths.min() < 0.01:
            return np.array(self.mean), np.array(self.var)
        design = np.stack([np.ones_like(lengths), lengths - lengths.mean()], axis=1)
        flat = self.aligned.reshape(self.n_demos, -1)
        coef, *_ = np.linalg.lstsq(design, flat, rcond=None)
        residual = flat - design @ coef
        var = (residual**2).sum(axis=0) / (self.n_demos - 2)
        fit = (coef[0] + coef[1] * (hand_length_m - lengths.mean())).reshape(self.mean.shape)
        spread = np.sqrt(self.var)
        fit = np.clip(fit, self.aligned.min(axis=0) - spread, self.aligned.max(axis=0) + spread)
        return fit, var.reshape(self.mean.shape)

    def merged(self, other: MotionModel) -> MotionModel:
        """This model with ``other``'s demonstrations added.

        Args:
            other: another model of the same skill, on as many knots.

        Returns:
            The merged model.

        Raises:
            ConfigError: the two are on different numbers of knots.
        """
        if other.demos.shape[1] != self.demos.shape[1]:
            raise ConfigError(
                f"cannot merge motion models on {self.demos.shape[1]} and {other.demos.shape[1]} knots"
            )
        return MotionModel(
            np.concatenate([self.demos, other.demos]),
            np.concatenate([self.hand_length_m, other.hand_length_m]),
            np.concatenate([self.durations_s, other.durations_s]),
        )

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The model's arrays, for the skill store.

        Returns:
            Name → array.
        """
        return {name: np.array(getattr(self, name)) for name in _ARRAYS}

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray], *, where: str = "motion model") -> MotionModel:
        """A model from its stored arrays.

        Args:
            arrays: as :meth:`to_arrays` gives them.
            where: names the source in errors.

        Returns:
            The model.

        Raises:
            StoreError: an array is missing or the arrays do not make a model.
        """
        missing = [name for name in _ARRAYS if name not in arrays]
        if missing:
            raise StoreError(f"{where}: the motion model lacks {', '.join(missing)}")
        try:
            return cls(*(np.asarray(arrays[name], dtype=float) for name in _ARRAYS))
        except ConfigError as exc:
            raise StoreError(f"{where}: {exc}") from None


def motion_from_stream(t_s: FloatArray, values: FloatArray, *, hand_length_m: float) -> MotionModel:
    """A model from one demonstration's feature stream.

    Args:
        t_s: sample times [s], (n,).
        values: features [rad], (n, :data:`N_FEATURES`).
        hand_length_m: the demonstrator's hand length [m].

    Returns:
        The model of one demonstration.

    Raises:
        ConfigError: too short, not increasing in time, the wrong shape or not finite.
    """
    t = np.asarray(t_s, dtype=float)
    x = np.asarray(values, dtype=float)
    if t.ndim != 1 or x.shape != (t.size, N_FEATURES):
        raise ConfigError(
            f"a motion needs times (n,) and features (n, {N_FEATURES}), got {t.shape}, {x.shape}"
        )
    if t.size < 10 or not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
        raise ConfigError("a motion needs at least 10 finite samples")
    if np.any(np.diff(t) <= 0):
        raise ConfigError("a motion's sample times must increase")
    duration = float(t[-1] - t[0])
    if duration < MIN_DURATION_S:
        raise ConfigError(f"a motion of {duration:.3g} s is too short (≥ {MIN_DURATION_S} s)")
    return MotionModel(resample(t, x)[None], np.array([hand_length_m]), np.array([duration]))


def motion_from_recording(path: str | Path, episode: str) -> MotionModel:
    """A model from a recorded acquisition: the episode's glove group (calibrated θ and the abduction sensor).

    Args:
        path: the HDF5 recording.
        episode: the episode.

    Returns:
        The model of that demonstration.

    Raises:
        StoreError: the file cannot be read, or the episode has no glove data.
        ConfigError: the glove data do not make a motion.
    """
    try:
        with h5py.File(path, "r") as f:
            if episode not in f or GLOVE_GROUP not in f[episode]:
                raise StoreError(f"{path}: episode {episode!r} has no glove data to learn a motion from")
            group = f[episode][GLOVE_GROUP]
            t = np.asarray(group["t_s"], dtype=float)
            theta = np.asarray(group["theta_rad"], dtype=float).reshape(len(t), 9)
            abduction = np.asarray(group["psi_rad"], dtype=float)[:, ABDUCTION_CHANNEL]
            length = episode_hand_length_m(dict(f[episode].attrs))
    except OSError as exc:
        raise StoreError(f"cannot read the glove data of {path}: {exc}") from None
    return motion_from_stream(t, np.column_stack([theta, abduction]), hand_length_m=length)


def episode_hand_length_m(attrs: Mapping[str, object]) -> float:
    """The demonstrator's hand length [m] from an episode's ``hand_json`` (else the default).

    Args:
        attrs: the episode's attributes.

    Returns:
        The hand length [m].
    """
    try:
        return float(json.loads(str(attrs["hand_json"]))["hand_length_m"])
    except (KeyError, TypeError, ValueError):
        return DEFAULT_HAND_LENGTH_M
