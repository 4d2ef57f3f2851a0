"""A low-pass of the calibrated glove angles: causal, sample by sample, or zero-phase over a whole take.

The glove's readings carry sensor noise that the calibration turns into joint-angle
jitter (about 2° per sample at the pen's flexion); a hand that follows it jitters its
pads on the object. A Butterworth filter (``scipy.signal``) smooths θ before the hand
follows it. Causal, it delays the hand by about √2 / (2π f_c) (order 2); run forwards and
backwards over a take recorded first (``zero_phase``), it delays nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from dexskill.core.errors import ConfigError

FloatArray = NDArray[np.float64]

GLOVE_CUTOFF_HZ = 6.0
"""The default corner frequency [Hz]: causal, a delay of about 38 ms, a third of the noise's σ left.
The starter library does not filter (docs/skills.md has the 20-user figures with it)."""


@dataclass
class GloveFilter:
    """A Butterworth low-pass of θ (3, 3) and the abduction angle, with its state between samples.

    Causal (the default), it filters sample by sample (:meth:`__call__`); the first sample
    sets the state to steady state at its value, so the filter starts without a transient.
    Zero-phase, it filters a whole recorded take forwards and backwards
    (:meth:`filter_take`, ``scipy.signal.sosfiltfilt``): no delay, the gain squared.

    Args:
        cutoff_hz: corner frequency [Hz], below half the sample rate.
        sample_period_s: the glove's sample period [s].
        order: the filter's order (1 to 4).
        zero_phase: filter a whole take forwards and backwards instead of sample by sample.

    Raises:
        ConfigError: a value out of range (the message names it).
    """

    cutoff_hz: float = GLOVE_CUTOFF_HZ
    sample_period_s: float = 0.01
    order: int = 2
    zero_phase: bool = False
    _sos: FloatArray = field(init=False, repr=False)
    _zi: FloatArray | None = field(init=False, repr=False, default=None)

    def __post_init__(self) -> None:
        if not self.sample_period_s > 0:
            raise ConfigError(f"glove filter: sample_period_s is {self.sample_period_s}; allowed: > 0 s")
        nyquist_hz = 0.5 / self.sample_period_s
        if not 0 < self.cutoff_hz < nyquist_hz:
            raise ConfigError(
                f"glove filter: cutoff_hz is {self.cutoff_hz}; allowed: 0 < cutoff < {nyquist_hz:g} Hz "
                "(half the sample rate)"
            )
        if self.order not in (1, 2, 3, 4):
            raise ConfigError(f"glove filter: order is {self.order}; allowed: 1, 2, 3 or 4")
        self._sos = signal.butter(self.order, self.cutoff_hz, fs=1.0 / self.sample_period_s, output="sos")

    def reset(self) -> None:
        """Forget the state: the next sample starts the filter again."""
        self._zi = None

    def __call__(self, theta_rad: FloatArray, abduction_rad: float) -> tuple[FloatArray, float]:
        """Filter one sample.

        Args:
            theta_rad: calibrated angles θ, shape (3 fingers, 3 joints) [rad].
            abduction_rad: the index abduction angle [rad].

        Returns:
            The filtered (θ (3, 3) [rad], abduction [rad]).

        Raises:
            ConfigError: a zero-phase filter, which needs the whole take (:meth:`filter_take`).
        """
        if self.zero_phase:
            raise ConfigError(
                "glove filter: a zero_phase filter filters a whole take (filter_take), not one sample"
            )
        x = np.append(np.asarray(theta_rad, dtype=float).reshape(-1), abduction_rad)
        if self._zi is None:
            self._zi = signal.sosfilt_zi(self._sos)[:, :, None] * x  # (sections, 2, channels)
        y, self._zi = signal.sosfilt(self._sos, x[None, :], axis=0, zi=self._zi)
        return y[0, :9].reshape(3, 3), float(y[0, 9])

    def filter_take(self, theta_rad: FloatArray, abduction_rad: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Filter a whole take forwards and backwards: zero phase, no delay.

        The take's ends are extended by odd reflection over 3 (2 · sections + 1) samples
        (``sosfiltfilt``'s default; fewer in a shorter take), so a held pose at either end
        passes unchanged.

        Args:
            theta_rad: calibrated angles θ per sample, shape (n, 3 fingers, 3 joints) [rad].
            abduction_rad: the index abduction angle per sample, shape (n,) [rad].

        Returns:
            The filtered (θ (n, 3, 3) [rad], abduction (n,) [rad]).
        """
        theta = np.asarray(theta_rad, dtype=float).reshape(-1, 9)
        x = np.column_stack([theta, np.asarray(abduction_rad, dtype=float)])
        if x.shape[0] == 0:
            return theta.reshape(-1, 3, 3), x[:, 9]
        padlen = min(3 * (2 * self._sos.shape[0] + 1), x.shape[0] - 1)
        y = signal.sosfiltfilt(self._sos, x, axis=0, padlen=padlen)
        return y[:, :9].reshape(-1, 3, 3), y[:, 9]
