"""Synthetic hand motions for the recogniser's and the assistant's tests: keyframed features, no glove.

A skill here is a few keyframes of the 10 features; a performance stretches it in time,
scales it about its start, may pause, and adds noise. The hand length shifts the postures a
by up to 12 % of the motion, as a bigger hand closes less on the same object.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dexskill.skills.motion_model import N_FEATURES, MotionModel, motion_from_stream

FloatArray = NDArray[np.float64]

RATE_HZ = 100.0


def keyframes(seed: int, n: int = 5) -> tuple[FloatArray, FloatArray]:
    """A random skill: keyframe times [s] (n,) over 2.6 s and postures [rad] (n, 10) from a common start."""
    rng = np.random.default_rng(seed)
    times = np.concatenate([[0.0, 0.3], np.sort(rng.uniform(0.5, 2.3, n - 3)), [2.6]])
    postures = np.deg2rad(rng.uniform(0.0, 70.0, (n, N_FEATURES)))
    postures[:2] = np.deg2rad(8.0)  # every skill starts from the same open hand
    postures[:, -1] = 0.0  # no abduction
    return times, postures


def perform(
    skill: tuple[FloatArray, FloatArray],
    rng: np.random.Generator,
    *,
    speed: float = 1.0,
    amplitude: float = 1.0,
    pause_at_s: float | None = None,
    pause_s: float = 0.0,
    hand_length_m: float = 0.19,
    noise_rad: float = np.deg2rad(1.0),
) -> tuple[FloatArray, FloatArray]:
    """One performance: times [s] (m,) at 100 Hz and features [rad] (m, 10)."""
    times, postures = skill
    start = postures[0]
    shaped = start + (amplitude - 4.0 * (hand_length_m - 0.19)) * (postures - start)
    t_key = times / speed
    end = t_key[-1] + pause_s
    t = np.arange(0.0, end + 1e-9, 1.0 / RATE_HZ)
    clock = t.copy()
    if pause_at_s is not None:
        clock = np.where(t < pause_at_s, t, np.maximum(pause_at_s, t - pause_s))
    x = np.stack([np.interp(clock, t_key, shaped[:, j]) for j in range(N_FEATURES)], axis=1)
    return t, x + rng.normal(0.0, noise_rad, x.shape)


def trained(skill: tuple[FloatArray, FloatArray], seed: int, users: int = 4) -> MotionModel:
    """A motion model from ``users`` performances spread over hand lengths 0.16–0.22 m."""
    rng = np.random.default_rng(seed)
    model = None
    for length in np.linspace(0.16, 0.22, users):
        t, x = perform(skill, rng, speed=float(rng.uniform(0.8, 1.25)), hand_length_m=float(length))
        m = motion_from_stream(t, x, hand_length_m=float(length))
        model = m if model is None else model.merged(m)
    assert model is not None
    return model
