"""The Allegro's joint position servo: PID with gravity compensation (seed 001 §II).

Per joint, τ = kp (q* − q) − kv q̇ + ki ∫(q* − q) dt + τ_g(q), the integral
clamped to ±``integral_limit_nm`` so it cannot wind up when a target lies
inside an object (how seed 001 makes a finger push). In simulation P, D and
τ_g act inside MuJoCo's actuator at every physics step; the integral enters
at the control rate as an offset of the set point (``ctrl = q* + τ_I / kp``).
docs/world.md explains the split.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dexskill.core.errors import ConfigError
from dexskill.hands.allegro import N_JOINTS


@dataclass(frozen=True)
class ServoConfig:
    """Integral gain ki [N m/(rad s)], its torque clamp [N m], and whether gravity is compensated."""

    ki: float = 0.3
    integral_limit_nm: float = 0.02
    gravity_compensation: bool = True

    def __post_init__(self) -> None:
        if not (np.isfinite(self.ki) and self.ki >= 0):
            raise ConfigError(f"servo ki must be ≥ 0, got {self.ki}")
        if not (np.isfinite(self.integral_limit_nm) and self.integral_limit_nm >= 0):
            raise ConfigError(f"servo integral_limit_nm must be ≥ 0, got {self.integral_limit_nm}")


@dataclass
class JointServo:
    """The integral part of the PID, updated once per control period (gravity is MuJoCo's)."""

    config: ServoConfig
    integral_nm: np.ndarray = field(default_factory=lambda: np.zeros(N_JOINTS))

    def reset(self) -> None:
        """Zero the integral (at the start of an episode)."""
        self.integral_nm[:] = 0.0

    def feedforward(self, q_target: np.ndarray, q: np.ndarray, dt_s: float) -> np.ndarray:
        r"""The integral torque, advancing the integral by ``dt_s``.

        .. math::

            \tau_I = \mathrm{clip}\Big(k_i \int (q_{target} - q) \, dt, \; \pm \tau_{max}\Big)

        Args:
            q_target: commanded joint positions [rad], shape (16,).
            q: measured joint positions [rad], shape (16,).
            dt_s: control period [s].

        Returns:
            τ_I [N·m], shape (16,) (a copy).
        """
        if self.config.ki > 0:
            self.integral_nm += self.config.ki * (q_target - q) * dt_s
            np.clip(
                self.integral_nm,
                -self.config.integral_limit_nm,
                self.config.integral_limit_nm,
                out=self.integral_nm,
            )
        return self.integral_nm.copy()
