"""The glove → Allegro mapping through the retargeter (:class:`dexskill.hands.retarget.Retargeter`).

:class:`RetargetMapping` has :class:`~dexskill.experiments.allegro_mapping.AllegroMapping`'s
two methods, so :func:`~dexskill.experiments.acquisition.acquire` can take it: each sample
is retargeted warm-started from the last, and the force display is the transpose of the
retargeted map's Jacobian, τ_θ = Sᵀ τ_q (virtual work). :meth:`RetargetMapping.tripod`
measures each tip from where the operator's grasp posture puts it on the Allegro's closed
tripod, so that the grasp lands where it matters (docs/retargeting.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dexskill.experiments.allegro_mapping import HUMAN_GRASP_DEG, TRIPOD_CLOSED_BOTTLE
from dexskill.hands.human import UserProfile
from dexskill.hands.retarget import Retargeter, RetargetWeights, human_pose, tip_offsets_onto

FloatArray = NDArray[np.float64]

FOLLOW_LAST_POSTURE = 0.1
"""The posture weight [per rad] of :meth:`RetargetMapping.tripod`, pulling to the last frame's joints.

On the bottle's grasp-and-lift 0.03 still lets the index lose touch for a sample, 0.3
lags the operator so far that the grasp misses (docs/retargeting.md).
"""


@dataclass(eq=False)
class RetargetMapping:
    """Human angles → Allegro joints by retargeting, frame by frame (it keeps the last frame's answer).

    Args:
        user: the operator (the scale follows their hand length).
        tip_offset_m: where each scaled tip is measured from [m], shape (4, 3)
            (:class:`~dexskill.hands.retarget.Retargeter`); the palm origin by default.
        weights: the retargeting objective's weights.
        follow_last: the posture term pulls to the last frame's joints (dex-retargeting's
            ``norm_delta``) instead of the human angles' image: the self-motion that the
            tips and pinches leave free (one thumb joint) then stays where it was, where the
            glove's noise otherwise tips it from side to side.
    """

    user: UserProfile
    tip_offset_m: FloatArray | None = None
    weights: RetargetWeights = field(default_factory=RetargetWeights)
    follow_last: bool = False
    retargeter: Retargeter = field(init=False)
    _q_pref_last: FloatArray | None = field(default=None, init=False)
    _q_last: FloatArray | None = field(default=None, init=False)
    _pose_last: FloatArray | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        self.retargeter = Retargeter(self.user, weights=self.weights, tip_offset_m=self.tip_offset_m)

    @classmethod
    def tripod(
        cls,
        user: UserProfile,
        *,
        grasp_theta_rad: FloatArray | None = None,
        q_grasp_rad: FloatArray | None = None,
        weights: RetargetWeights | None = None,
    ) -> RetargetMapping:
        """The mapping whose operator's grasp posture puts the Allegro's tips on its closed tripod.

        The tips are measured from per-finger references (:func:`~dexskill.hands.retarget.tip_offsets_onto`):
        the grasp lands on the tripod's contacts, and every other posture moves the tips as
        the operator's move, scaled for hand size, relative to it. The posture term pulls
        to the last frame's joints, with :data:`FOLLOW_LAST_POSTURE` as its weight.

        Args:
            user: the operator.
            grasp_theta_rad: the operator's grasp posture θ [rad], shape (3, 3);
                :data:`~dexskill.experiments.allegro_mapping.HUMAN_GRASP_DEG` by default.
            q_grasp_rad: the Allegro's closed grasp [rad], shape (16,);
                :data:`~dexskill.experiments.allegro_mapping.TRIPOD_CLOSED_BOTTLE` by default.
            weights: the retargeting objective's weights; the defaults with the posture
                weight :data:`FOLLOW_LAST_POSTURE` when None.

        Returns:
            The mapping.
        """
        theta = np.deg2rad(HUMAN_GRASP_DEG) if grasp_theta_rad is None else np.asarray(grasp_theta_rad)
        q = TRIPOD_CLOSED_BOTTLE if q_grasp_rad is None else np.asarray(q_grasp_rad)
        offset = tip_offsets_onto(user, human_pose(theta, 0.0), q)
        weights = RetargetWeights(posture=FOLLOW_LAST_POSTURE) if weights is None else weights
        return cls(user, tip_offset_m=offset, weights=weights, follow_last=True)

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
        rt = self.retargeter
        if not self.follow_last or self._q_last is None:
            self._q_pref_last = None
            self._q_last = rt.step(pose, self._q_last).q_rad
        else:
            self._q_pref_last = self._q_last
            self._q_last = rt.match(rt.targets(pose[None]), self._q_last, self._q_last).q_rad[0]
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
        q_pref = self._q_pref_last
        preferred = None if q_pref is None else (lambda poses: np.repeat(q_pref[None], len(poses), axis=0))
        S = self.retargeter.joint_jacobian(self._q_last, self._pose_last, preferred=preferred)
        return np.asarray((S.T @ np.asarray(tau_allegro_nm, dtype=float))[:9].reshape(3, 3))
