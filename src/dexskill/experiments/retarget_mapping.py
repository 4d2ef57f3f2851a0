"""The glove → Allegro mapping through the retargeter (:class:`dexskill.hands.retarget.Retargeter`).

:class:`RetargetMapping` has :class:`~dexskill.experiments.allegro_mapping.AllegroMapping`'s
two methods, so :func:`~dexskill.experiments.acquisition.acquire` can take it: each sample
is retargeted warm-started from the last, and the force display is the transpose of the
retargeted map's Jacobian, τ_θ = Sᵀ τ_q (virtual work). It is not yet acquisition's
default: on the shipped bottle its grasp posture does not close the tripod (docs/retargeting.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dexskill.hands.human import UserProfile
from dexskill.hands.retarget import Retargeter, human_pose

FloatArray = NDArray[np.float64]


@dataclass(eq=False)
class RetargetMapping:
    """Human angles → Allegro joints by retargeting, frame by frame (it keeps the last frame's answer).

    Args:
        user: the operator (the scale follows their hand length).
    """

    user: UserProfile
    retargeter: Retargeter = field(init=False)
    _q_last: FloatArray | None = field(default=None, init=False)
    _pose_last: FloatArray | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        self.retargeter = Retargeter(self.user)

    def to_allegro(self, theta_rad: FloatArray, abduction_rad: float = 0.0) -> FloatArray:
        """Allegro joint targets for the operator's angles, warm-started from the last call's.

        Args:
            theta_rad: the operator's joint angles θ, shape (3, 3) [rad]: rows index, others,
                thumb; columns θ1, θ2, θ3.
            abduction_rad: the index abduction sensor's angle [rad].

        Returns:
            Joint targets q, shape (16,) [rad], inside the limits.
        """
        pose = human_pose(theta_rad, abduction_rad)
        self._q_last = self.retargeter.step(pose, self._q_last).q_rad
        self._pose_last = pose
        return self._q_last.copy()

    def to_human_torques(self, tau_allegro_nm: FloatArray) -> FloatArray:
        r"""Force-display torques on the operator's joints at the last retargeted frame.

        .. math::

            \tau_\theta = S^\top \tau_q, \qquad S = \partial q^* / \partial \theta

        Args:
            tau_allegro_nm: the Allegro's joint torques τ_q, shape (16,) [N m].

        Returns:
            τ_θ, shape (3, 3) [N m], rows index, others, thumb (zero before the first frame).
        """
        if self._q_last is None or self._pose_last is None:
            return np.zeros((3, 3))
        S = self.retargeter.joint_jacobian(self._q_last, self._pose_last)
        return np.asarray((S.T @ np.asarray(tau_allegro_nm, dtype=float))[:9].reshape(3, 3))
