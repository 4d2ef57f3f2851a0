"""The glove-to-Allegro joint mapping of skill acquisition (:mod:`dexskill.experiments.acquisition`).

:class:`AllegroMapping` is affine per Allegro joint, each driven by one human
angle and clipped to the joint's limits; :meth:`AllegroMapping.tripod` pins it
by two postures (the operator's open hand → :data:`TRIPOD_OPEN`, the grasp
posture → :data:`TRIPOD_CLOSED_BOTTLE`). Its transpose takes the Allegro's
joint torques back to the operator's. Which joint follows which, and why, is in
docs/experiments.md ("The glove-to-Allegro mapping").
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dexskill.control import TRIPOD_PRESHAPE
from dexskill.core.errors import ConfigError
from dexskill.hands.allegro import LOWER_LIMITS, N_JOINTS, UPPER_LIMITS

FloatArray = NDArray[np.float64]

TRIPOD_OPEN = TRIPOD_PRESHAPE
"""The open tripod [rad] the glove's open hand maps to (dexskill.control.TRIPOD_PRESHAPE)."""

TRIPOD_CLOSED_BOTTLE = np.array(
    [
        0.0,
        0.0415,
        1.709,
        0.3855,
        0.0,
        0.0553,
        1.709,
        0.504,
        0.0,
        -0.19,
        -0.17,
        -0.22,
        1.2966,
        0.3177,
        0.9012,
        -0.149,
    ]
)
"""Servo targets [rad] of ForceGrasp closed on the shipped bottle at 3 N per finger."""

HUMAN_OPEN_DEG = np.array([[5.0, 10.0, 7.0], [5.0, 10.0, 7.0], [5.0, 5.0, 3.5]])
HUMAN_GRASP_DEG = np.array([[45.0, 55.0, 38.5], [45.0, 55.0, 38.5], [35.0, 35.0, 24.5]])
"""The operator's open hand and grasp posture [deg], rows index, others, thumb; columns θ1, θ2, θ3."""

ABDUCTION = 3
"""Source code for "the index abduction sensor" in :attr:`AllegroMapping.source_finger`."""


@dataclass(frozen=True, eq=False)
class AllegroMapping:
    r"""Human angles → Allegro joints, one human angle per driven joint.

    .. math::

        q_j = q_{\mathrm{open},j} + s_j \, (\theta_{f_j k_j} - \theta_{\mathrm{open}, f_j k_j})

    Args:
        q_open: the Allegro's open posture q_open, shape (16,) [rad].
        theta_open: the operator's open hand θ_open, shape (3, 3) [rad].
        source_finger: f_j, shape (16,): the glove finger (0 index, 1 others, 2 thumb),
            :data:`ABDUCTION` for the abduction sensor, or −1 for a joint held at ``q_open``.
        source_joint: k_j, shape (16,): the human joint (0–2).
        scale: s_j, shape (16,) [rad/rad].

    Raises:
        ConfigError: ``q_open``, ``scale`` or ``theta_open`` of the wrong shape.
    """

    q_open: FloatArray
    theta_open: FloatArray
    source_finger: NDArray[np.intp]
    source_joint: NDArray[np.intp]
    scale: FloatArray
    _driven: NDArray[np.intp] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if np.shape(self.q_open) != (N_JOINTS,) or np.shape(self.scale) != (N_JOINTS,):
            raise ConfigError("an Allegro mapping needs q_open and scale of shape (16,)")
        if np.shape(self.theta_open) != (3, 3):
            raise ConfigError("theta_open must be (3 fingers, 3 joints)")
        driven = np.flatnonzero((self.source_finger >= 0) & (self.source_finger < 3))
        object.__setattr__(self, "_driven", driven)

    @classmethod
    def tripod(cls) -> AllegroMapping:
        """The default: open hand → open tripod, grasp posture → tripod closed on the bottle."""
        src_f = np.full(N_JOINTS, -1, dtype=np.intp)
        src_k = np.zeros(N_JOINTS, dtype=np.intp)
        for allegro_joint, finger, joint in (
            (1, 0, 0),
            (3, 0, 1),
            (5, 1, 0),
            (7, 1, 1),
            (14, 2, 0),
            (15, 2, 1),
        ):
            src_f[allegro_joint], src_k[allegro_joint] = finger, joint
        src_f[0] = ABDUCTION
        theta_open = np.deg2rad(HUMAN_OPEN_DEG)
        span = np.deg2rad(HUMAN_GRASP_DEG) - theta_open
        scale = np.zeros(N_JOINTS)
        for j in range(N_JOINTS):
            if 0 <= src_f[j] < 3:
                scale[j] = (TRIPOD_CLOSED_BOTTLE[j] - TRIPOD_OPEN[j]) / span[src_f[j], src_k[j]]
        scale[0] = 1.0
        return cls(TRIPOD_OPEN.copy(), theta_open, src_f, src_k, scale)

    def to_allegro(self, theta_rad: FloatArray, abduction_rad: float = 0.0) -> FloatArray:
        """Allegro joint targets for the operator's angles, clipped to the joint limits.

        Args:
            theta_rad: the operator's joint angles θ, shape (3, 3) [rad]: rows index, others,
                thumb; columns θ1, θ2, θ3.
            abduction_rad: the index abduction sensor's angle [rad].

        Returns:
            Joint targets q, shape (16,) [rad].
        """
        q = self.q_open.copy()
        d = self._driven
        q[d] += self.scale[d] * (
            theta_rad[self.source_finger[d], self.source_joint[d]]
            - self.theta_open[self.source_finger[d], self.source_joint[d]]
        )
        q[0] = self.q_open[0] + self.scale[0] * abduction_rad
        return np.clip(q, LOWER_LIMITS, UPPER_LIMITS)

    def to_human_torques(self, tau_allegro_nm: FloatArray) -> FloatArray:
        r"""Force-display torques on the operator's joints, through the mapping's transpose.

        .. math::

            \tau_\theta = S^\top \tau_q

        Args:
            tau_allegro_nm: the Allegro's joint torques τ_q, shape (16,) [N m].

        Returns:
            τ_θ, shape (3, 3) [N m], rows index, others, thumb.
        """
        out = np.zeros((3, 3))
        d = self._driven
        np.add.at(out, (self.source_finger[d], self.source_joint[d]), self.scale[d] * tau_allegro_nm[d])
        return out

    def describe(self) -> list[dict[str, Any]]:
        """One row per Allegro joint: its source angle (or ``fixed``), ``q_open_rad`` and scale."""
        names = ("index", "others", "thumb")
        rows = []
        for j in range(N_JOINTS):
            f = int(self.source_finger[j])
            source = (
                "fixed"
                if f < 0
                else "index_abduction"
                if f == ABDUCTION
                else f"{names[f]}_theta{self.source_joint[j] + 1}"
            )
            rows.append(
                {
                    "allegro_joint": j,
                    "source": source,
                    "q_open_rad": float(self.q_open[j]),
                    "scale": float(self.scale[j]),
                }
            )
        return rows
