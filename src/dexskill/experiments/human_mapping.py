"""The glove → human hand mapping of skill acquisition: calibrated θ straight into the hand's joints.

The human hand in the world (:func:`dexskill.hands.human_hand`) has the glove's own
chains, so :class:`HumanMapping` copies θ into the joint slots (middle and ring both
take ``others``; the index's spread takes the abduction sensor) and clips to the
limits. The force display is the transpose: the torques of each chain's joints,
middle and ring summed for ``others``. :class:`AllegroMapping` stays the baseline.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dexskill.core.errors import ConfigError
from dexskill.hands.allegro import N_JOINTS
from dexskill.hands.hand_model import HandKind, HandModel

FloatArray = NDArray[np.float64]

CHAIN_SLOTS = ((0, (1, 2, 3)), (1, (5, 6, 7)), (1, (9, 10, 11)), (2, (13, 14, 15)))
"""Per finger of the hand (index, middle, ring, thumb): its glove chain (0 index, 1 others,
2 thumb) and the joint slots its θ1, θ2, θ3 drive."""

SPREAD_SLOT = 0
"""The joint the index abduction sensor drives."""


@dataclass(frozen=True, eq=False)
class HumanMapping:
    """Human angles → the human hand's joints, one to one, clipped to ``hand``'s limits.

    Args:
        hand: the human hand in the world.

    Raises:
        ConfigError: for a hand that is not a human one.
    """

    hand: HandModel

    def __post_init__(self) -> None:
        if self.hand.kind is not HandKind.HUMAN:
            raise ConfigError(f"HumanMapping drives a human hand, got the {self.hand.name} hand")

    def to_joints(self, theta_rad: FloatArray, abduction_rad: float = 0.0) -> FloatArray:
        """Joint targets of the human hand for the operator's angles.

        Args:
            theta_rad: the operator's joint angles θ, shape (3, 3) [rad]: rows index, others,
                thumb; columns θ1, θ2, θ3.
            abduction_rad: the index abduction sensor's angle [rad].

        Returns:
            Joint targets q, shape (16,) [rad], inside the hand's limits.

        Raises:
            ConfigError: θ not of shape (3, 3).
        """
        theta = np.asarray(theta_rad, dtype=float)
        if theta.shape != (3, 3):
            raise ConfigError(f"theta_rad must have shape (3 fingers, 3 joints), got {theta.shape}")
        q = np.zeros(N_JOINTS)
        for chain, slots in CHAIN_SLOTS:
            q[list(slots)] = theta[chain]
        q[SPREAD_SLOT] = abduction_rad
        return np.clip(q, self.hand.lower_limits, self.hand.upper_limits)

    def to_human_torques(self, tau_hand_nm: FloatArray) -> FloatArray:
        r"""Force-display torques on the operator's joints: the hand's own, per glove chain.

        .. math::

            \tau_{\theta,\mathrm{others}} = \tau_{\mathrm{middle}} + \tau_{\mathrm{ring}}

        (both fingers follow one chain), the index and thumb one to one.

        Args:
            tau_hand_nm: the hand's joint torques τ = Jᵀ f, shape (16,) [N m].

        Returns:
            τ_θ, shape (3, 3) [N m], rows index, others, thumb.
        """
        out = np.zeros((3, 3))
        for chain, slots in CHAIN_SLOTS:
            out[chain] += tau_hand_nm[list(slots)]
        return out
