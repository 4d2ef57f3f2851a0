"""The glove-to-Allegro joint mapping of skill acquisition (:mod:`dexskill.experiments.acquisition`).

The Allegro is larger than a human hand (reference §1.2: about 131 mm from
MCP to tip against 88 mm) and its thumb is built differently, so no
joint-by-joint identity makes it grasp. The mapping is affine per Allegro
joint, each driven by one human angle:
q_j = q_open,j + s_j (θ_k − θ_open,k), clipped to the joint's limits. It is
pinned by two postures: the operator's open hand gives the Allegro's open
tripod (:data:`dexskill.control.TRIPOD_PRESHAPE`), and the operator's grasp
posture gives the tripod closed on the shipped bottle at 3 N per finger
(found by :class:`dexskill.control.ForceGrasp`, constants below). Index and
middle (the glove's "others" chain) drive Allegro joints 1 and 3 from the
operator's MCP θ1 and PIP θ2 (the Allegro's PIP, joint 2, already sits at its
limit in the tripod); the thumb's θ1 and θ2 drive Allegro joints 14 and 15;
the index abduction sensor drives joint 0; the ring finger (the glove shares
one chain for middle, ring and little) stays folded out of the way, and the
thumb's rotation joints 12–13 stay at the tripod's. The wrist is recorded but
not applied: the world's palm is fixed. Since q = a + S θ, the torques that
the operator should feel are τ_θ = Sᵀ τ_q.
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
    """Human angles → Allegro joints: q_j = q_open,j + s_j (θ[f_j, k_j] − θ_open[f_j, k_j]).

    ``source_finger`` (16,) is the glove finger index (0 index, 1 others, 2
    thumb), :data:`ABDUCTION` for the abduction sensor, or −1 for a joint
    held at ``q_open``; ``source_joint`` (16,) the human joint (0–2);
    ``scale`` (16,) s_j [rad/rad].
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
        """The default (module doc): open hand → open tripod, grasp posture → tripod closed on the bottle."""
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
        """Allegro joint targets (16,) [rad] for human angles (3, 3) [rad], clipped to the joint limits."""
        q = self.q_open.copy()
        d = self._driven
        q[d] += self.scale[d] * (
            theta_rad[self.source_finger[d], self.source_joint[d]]
            - self.theta_open[self.source_finger[d], self.source_joint[d]]
        )
        q[0] = self.q_open[0] + self.scale[0] * abduction_rad
        return np.clip(q, LOWER_LIMITS, UPPER_LIMITS)

    def to_human_torques(self, tau_allegro_nm: FloatArray) -> FloatArray:
        """Force-display torques (3, 3) [N m] on the operator's joints: τ_θ = Sᵀ τ_q."""
        out = np.zeros((3, 3))
        d = self._driven
        np.add.at(out, (self.source_finger[d], self.source_joint[d]), self.scale[d] * tau_allegro_nm[d])
        return out

    def describe(self) -> list[dict[str, Any]]:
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
