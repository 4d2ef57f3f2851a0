"""A causal low-pass of the calibrated glove angles, sample by sample, as a data-glove pipeline runs one.

The glove's readings carry sensor noise that the calibration turns into joint-angle
jitter (about 2° per sample at the pen's flexion); a hand that follows it jitters its
pads on the object. A Butterworth filter (``scipy.signal``) smooths θ before the hand
follows it, at the price of a delay of about √2 / (2π f_c) for an order-2 filter.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from dexskill.core.errors import ConfigError

FloatArray = NDArray[np.float64]

GLOVE_CUTOFF_HZ = 6.0
"""The default corner frequency [Hz]: a delay of about 38 ms, a third of the noise's σ left.
The starter library does not filter (docs/skills.md has the 20-user figures with it)."""


@dataclass
class GloveFilter:
    """A Butterworth low-pass of θ (3, 3) and the abduction angle, with its state between samples.

    The first sample sets the state to steady state at its value, so the filter
    starts without a transient.

    Args:
        cutoff_hz: corner frequency [Hz], below half the sample rate.
        sample_period_s: the glove's sample period [s].
        order: the filter's order (1 to 4).

    Raises:
        ConfigError: a value out of range (the message names it).
    """

    cutoff_hz: float = GLOVE_CUTOFF_HZ
    sample_period_s: float = 0.01
    order: int = 2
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
        """
        x = np.append(np.asarray(theta_rad, dtype=float).reshape(-1), abduction_rad)
        if self._zi is None:
            self._zi = signal.sosfilt_zi(self._sos)[:, :, None] * x  # (sections, 2, channels)
        y, self._zi = signal.sosfilt(self._sos, x[None, :], axis=0, zi=self._zi)
        return y[0, :9].reshape(3, 3), float(y[0, 9])
