"""The Allegro's joint position servo: PID with gravity compensation (seed 001 §II).

Seed 001's hand runs "an external control loop based on a PID control,
including gravity compensation". The law, per joint, is

    τ = kp (q* − q) − kv q̇ + ki ∫(q* − q) dt + τ_g(q),

with τ_g from the hand's own model (:func:`dexskill.hands.allegro.gravity_torques`)
and the integral clamped to ±``integral_limit_nm`` / ki so it cannot wind up
when a target lies inside an object — which is exactly how seed 001 makes a
finger push (its *virtual contact points*). The whole command is limited to
the actuator's ±0.7 N m by the model.

In simulation the proportional and derivative terms act inside MuJoCo's
position actuator at every physics step, as the hand's current loop would, and
so does the gravity term: MuJoCo computes τ_g(q) from the model at every step
and adds it through the joint's actuator (body ``gravcomp`` with joint
``actuatorgravcomp``, :func:`dexskill.hands.allegro_mjcf.hand_body_xml`), where
it counts against the ±0.7 N m like the rest. The integral is refreshed at the
control rate and enters as an offset of the actuator's set point
(``ctrl = q* + τ_I / kp``), which adds exactly τ_I to the actuator force.
:func:`dexskill.hands.allegro.gravity_torques` is the same τ_g in numpy, for a
controller that needs it outside the simulator (and a test holds the two equal).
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
        self.integral_nm[:] = 0.0

    def feedforward(self, q_target: np.ndarray, q: np.ndarray, dt_s: float) -> np.ndarray:
        """τ_I = ki ∫e dt (clamped) [N m], shape (16,), advancing the integral by dt_s."""
        if self.config.ki > 0:
            self.integral_nm += self.config.ki * (q_target - q) * dt_s
            np.clip(
                self.integral_nm,
                -self.config.integral_limit_nm,
                self.config.integral_limit_nm,
                out=self.integral_nm,
            )
        return self.integral_nm.copy()
