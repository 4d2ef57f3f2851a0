"""Human hand pose → Allegro joints: fingertip and pinch vectors matched by a bounded least squares.

A human pose is the glove's 10 degrees of freedom (:data:`HUMAN_POSE_COLUMNS`): θ1–θ3 of
the index, others and thumb chains and the index abduction, placed in the human hand's
layout (:mod:`dexskill.hands.human_mjcf`). :class:`Retargeter` finds Allegro joints whose
4 tip centres (palm frame) and 3 finger-to-thumb vectors equal the human ones scaled by
s = :data:`ALLEGRO_HAND_LENGTH_M` / hand length, within the joint limits, by damped
Gauss-Newton with analytic Jacobians, N poses at once. docs/retargeting.md has the objective.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dexskill.core.config import as_float, as_int
from dexskill.core.errors import ConfigError
from dexskill.hands import retarget_kernels as kernels
from dexskill.hands.allegro import (
    BASE_POS_PALM,
    BASE_ROT_PALM,
    HOME_POSE,
    JOINT_AXES,
    JOINT_OFFSETS,
    LOWER_LIMITS,
    N_JOINTS,
    TIP_CENTRE_DISTAL,
    UPPER_LIMITS,
    Finger,
)
from dexskill.hands.human import GLOVE_FINGERS, PHALANX_FRACTIONS, GloveFinger, UserProfile
from dexskill.hands.human_mjcf import GLOVE_CHAIN, finger_base

FloatArray = NDArray[np.float64]

_GEOMETRY = tuple(
    np.ascontiguousarray(a, dtype=float)
    for a in (BASE_POS_PALM, BASE_ROT_PALM, JOINT_OFFSETS, JOINT_AXES, TIP_CENTRE_DISTAL)
)
"""The Allegro's chain as the compiled solver takes it."""

HUMAN_POSE_COLUMNS = tuple(
    [f"{finger.value}_theta{k}_rad" for finger in GLOVE_FINGERS for k in (1, 2, 3)] + ["index_abduction_rad"]
)
"""The 10 human angles of a pose [rad], in order: θ1–θ3 of index, others, thumb; the index abduction."""

N_HUMAN = len(HUMAN_POSE_COLUMNS)

ALLEGRO_JOINT_COLUMNS = tuple(f"{finger.label}_q{j}_rad" for finger in Finger for j in range(4))
"""The 16 Allegro joints [rad] by name, in the hand's order (index 0–3, middle, ring, thumb)."""

N_VECTORS = 7
"""Vectors matched per pose: the 4 tip centres from the palm origin, then index, middle, ring − thumb tip."""

ALLEGRO_HAND_LENGTH_M = float(
    (JOINT_OFFSETS[0, 1:, 2].sum() + TIP_CENTRE_DISTAL[0, 2]) / sum(PHALANX_FRACTIONS[GloveFinger.INDEX])
)
"""The hand length [m] of a human whose index would be as long as the Allegro's (≈ 0.279 m).

The Allegro's index from its flexion axis to the tip centre (0.1355 m) over the index
chain's fraction of the hand length; a 0.19-m hand gets s ≈ 1.47 (dex-retargeting: 1.6).
"""

_THUMB_ROTATION_PREFERRED_RAD = float(HOME_POSE[12])
"""The thumb's rotation joint (12) the posture term pulls to: the human chain has none."""


def human_pose(theta_rad: FloatArray, abduction_rad: float | FloatArray = 0.0) -> FloatArray:
    """The 10-angle pose vector from the calibrated glove angles.

    Args:
        theta_rad: θ [rad], shape (..., 3, 3): rows index, others, thumb; columns θ1, θ2, θ3.
        abduction_rad: the index abduction [rad], scalar or shape (...).

    Returns:
        The pose [rad], shape (..., 10), in :data:`HUMAN_POSE_COLUMNS` order.

    Raises:
        ConfigError: θ's last two axes are not (3, 3).
    """
    theta = np.asarray(theta_rad, dtype=float)
    if theta.shape[-2:] != (3, 3):
        raise ConfigError(f"theta_rad must end in (3 fingers, 3 joints), got {theta.shape}")
    abduction = np.broadcast_to(np.asarray(abduction_rad, dtype=float), theta.shape[:-2])
    return np.concatenate([theta.reshape(*theta.shape[:-2], 9), abduction[..., None]], axis=-1)


def fingertip_vectors(tips_palm: FloatArray) -> FloatArray:
    """The matched vectors of a hand from its 4 tip centres (index, middle, ring, thumb).

    Args:
        tips_palm: tip centres in the palm frame [m], shape (..., 4, 3).

    Returns:
        The vectors [m], shape (..., 7, 3): the 4 tips, then index, middle, ring minus thumb.
    """
    tips = np.asarray(tips_palm, dtype=float)
    return np.concatenate([tips, tips[..., :3, :] - tips[..., 3:4, :]], axis=-2)


# ---------------------------------------------------------------- the human hand


@dataclass(frozen=True, eq=False)
class HumanHandKinematics:
    """Tip centres of a user's human hand (the layout of :func:`dexskill.hands.human_mjcf.human_mjcf`).

    Args:
        user: the operator.
    """

    user: UserProfile

    def tips(self, poses_rad: FloatArray) -> FloatArray:
        """Tip centres of index, middle, ring, thumb in the palm frame.

        Middle and ring follow the ``others`` chain; only the index spreads (about its
        base x, the palm normal), as the human hand's MJCF does.

        Args:
            poses_rad: poses [rad], shape (N, 10) (:data:`HUMAN_POSE_COLUMNS`).

        Returns:
            The tips [m], shape (N, 4, 3).

        Raises:
            ConfigError: the poses are not (N, 10).
        """
        poses = _check_poses(poses_rad)
        out = np.empty((poses.shape[0], 4, 3))
        for finger in Finger:
            chain = GLOVE_CHAIN[finger]
            k = GLOVE_FINGERS.index(chain)
            phi = np.cumsum(poses[:, 3 * k : 3 * k + 3], axis=1)
            lengths = self.user.chain(chain).lengths_m
            palmar = (lengths * np.sin(phi)).sum(axis=1)
            along = (lengths * np.cos(phi)).sum(axis=1)
            spread = poses[:, 9] if finger is Finger.INDEX else np.zeros(poses.shape[0])
            c, s = np.cos(spread), np.sin(spread)
            # Rx(spread) @ (palmar, 0, along) in the finger's base frame.
            local = np.stack([palmar, -s * along, c * along], axis=1)
            pos, rot = finger_base(finger, self.user)
            out[:, finger.value] = pos + local @ rot.T
        return out


# ---------------------------------------------------------------- the Allegro, batched

_K = np.zeros((4, 4, 3, 3))
_K[..., 0, 1], _K[..., 0, 2], _K[..., 1, 2] = -JOINT_AXES[..., 2], JOINT_AXES[..., 1], -JOINT_AXES[..., 0]
_K[..., 1, 0], _K[..., 2, 0], _K[..., 2, 1] = JOINT_AXES[..., 2], -JOINT_AXES[..., 1], JOINT_AXES[..., 0]
_K2 = _K @ _K


def allegro_tips(q_rad: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Tip centres of the Allegro at N configurations, and their Jacobians.

    Column j of finger f's block is a_j × (p_tip − p_j): the joint's axis crossed
    with the lever from its anchor, all in the palm frame.

    Args:
        q_rad: joint positions [rad], shape (N, 16).

    Returns:
        The tips [m], shape (N, 4, 3) (index, middle, ring, thumb), and each tip's
        Jacobian w.r.t. its own finger's 4 joints [m/rad], shape (N, 4, 3, 4).
    """
    tips, p, axes = _allegro_chain(np.asarray(q_rad, dtype=float))
    jac = np.cross(axes, tips[:, :, None, :] - p).transpose(0, 1, 3, 2)
    return tips, jac


def _allegro_chain(q_rad: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Tips (N, 4, 3), joint anchors (N, 4, 4, 3) and joint axes (N, 4, 4, 3), palm frame."""
    q = q_rad.reshape(-1, 4, 4)
    n = q.shape[0]
    angles = q[..., None, None]
    R_joint = np.eye(3) + np.sin(angles) * _K + (1.0 - np.cos(angles)) * _K2  # (N, 4, 4, 3, 3)
    p = np.empty((n, 4, 4, 3))
    axes = np.empty((n, 4, 4, 3))
    R = np.broadcast_to(BASE_ROT_PALM, (n, 4, 3, 3))
    p[:, :, 0] = BASE_POS_PALM
    for j in range(4):
        if j:
            p[:, :, j] = p[:, :, j - 1] + np.einsum("nfab,fb->nfa", R, JOINT_OFFSETS[:, j])
        # A joint's axis is fixed in its parent frame and unchanged by its own rotation.
        axes[:, :, j] = np.einsum("nfab,fb->nfa", R, JOINT_AXES[:, j])
        R = R @ R_joint[:, :, j]
    tips = p[:, :, 3] + np.einsum("nfab,fb->nfa", R, TIP_CENTRE_DISTAL)
    return tips, p, axes


# ---------------------------------------------------------------- the solver


@dataclass(frozen=True)
class RetargetWeights:
    """Weights of the retargeting objective.

    Attributes:
        tip: on each tip centre's miss [1/m-ish: residual = weight × metres].
        pinch: on each finger-to-thumb vector's miss; raise it above ``tip`` to favour pinches.
        posture: on q − q_pref [per rad]: the joint-by-joint image of the human angles,
            which picks one posture on each finger's self-motion.
        huber_m: the Huber width δ on each vector's miss [m]: a miss d costs d²/2 up to δ
            and δ(d − δ/2) beyond (dex-retargeting's loss), so a vector the Allegro cannot
            meet pulls no harder than one it misses by δ; 0 is plain least squares.
    """

    tip: float = 1.0
    pinch: float = 1.0
    posture: float = 0.003
    huber_m: float = 0.01

    def __post_init__(self) -> None:
        for name in ("tip", "pinch", "posture", "huber_m"):
            as_float(getattr(self, name), f"retarget weight {name}", minimum=0.0)
        if self.tip == 0.0 and self.pinch == 0.0:
            raise ConfigError("retarget weights tip and pinch cannot both be 0: nothing would be matched")


@dataclass(frozen=True)
class RetargetResult:
    """Allegro joints for N human poses.

    Attributes:
        q_rad: joint positions [rad], shape (N, 16), inside the limits.
        vector_error_m: per pose, the mean over the 7 matched vectors of
            ‖v_robot − s v_human‖ [m], shape (N,).
        tip_error_m: per pose, the largest tip-centre miss ‖p_robot − s p_human‖ [m], shape (N,).
        iterations: Gauss-Newton iterations per pose, shape (N,).
        converged: whether each pose met the step tolerance, shape (N,).
        scale: s, the human-to-Allegro length ratio [-].
    """

    q_rad: FloatArray
    vector_error_m: FloatArray
    tip_error_m: FloatArray
    iterations: NDArray[np.int64]
    converged: NDArray[np.bool_]
    scale: float

    def __len__(self) -> int:
        return int(self.q_rad.shape[0])

    def __bool__(self) -> bool:
        return bool(self.converged.all())

    def to_json(self) -> dict[str, Any]:
        """Summary for ``dexskill retarget --json``: counts, errors [mm] and iterations."""
        err_mm = self.vector_error_m * 1e3
        return {
            "poses": len(self),
            "scale": self.scale,
            "converged": int(self.converged.sum()),
            "vector_error_mean_mm": float(err_mm.mean()) if len(self) else None,
            "vector_error_p95_mm": float(np.percentile(err_mm, 95)) if len(self) else None,
            "tip_error_max_mm": float(self.tip_error_m.max() * 1e3) if len(self) else None,
            "iterations_mean": float(self.iterations.mean()) if len(self) else None,
            "iterations_max": int(self.iterations.max()) if len(self) else None,
        }


@dataclass(frozen=True)
class RetargetStep:
    """One retargeted frame: ``q_rad`` (16,) [rad], the solver's iterations, and whether it converged."""

    q_rad: FloatArray
    iterations: int
    converged: bool

    def __bool__(self) -> bool:
        return self.converged


def scale_for(user: UserProfile) -> float:
    """The human-to-Allegro length ratio s for a user.

    Args:
        user: the operator.

    Returns:
        :data:`ALLEGRO_HAND_LENGTH_M` over the user's hand length [-].
    """
    return ALLEGRO_HAND_LENGTH_M / user.hand_length_m


@dataclass(frozen=True, eq=False)
class Retargeter:
    r"""Human poses → Allegro joints that match the scaled fingertip vectors.

    Per pose it minimises, over q inside the joint limits,

    .. math::

        \tfrac12 \sum_{i=1}^{4} w_t^2 \|p_i(q) - s\,h_i\|^2
        + \tfrac12 \sum_{f=1}^{3} w_p^2 \|(p_f - p_T)(q) - s\,(h_f - h_T)\|^2
        + \tfrac12 w_q^2 \|q - q_{\mathrm{pref}}\|^2

    with p the Allegro's tip centres, h the human ones (:class:`HumanHandKinematics`),
    T the thumb. Damped Gauss-Newton (Levenberg-Marquardt), a step accepted only when
    the cost falls; joints on a bound that the gradient pushes outwards are held.

    Args:
        user: the operator whose hand the poses are of.
        weights: the objective's weights.
        scale: s [-]; :func:`scale_for` the user by default.
        max_iterations: iterations per pose at most.
        tolerance_rad: a pose has converged when an accepted step moves no joint further [rad].
        tip_offset_m: o, where each finger's scaled tip is measured from [m], shape (4, 3),
            palm frame: the tip targets are s·h_f + o_f and the pinches follow them,
            s·(h_f − h_T) + o_f − o_T. Zero (the palm origin) by default;
            :func:`tip_offsets_onto` pins a human posture onto an Allegro one.

    Raises:
        ConfigError: a scale, iteration count, tolerance or offset out of range.
    """

    user: UserProfile
    weights: RetargetWeights = RetargetWeights()
    scale: float | None = None
    max_iterations: int = 100
    tolerance_rad: float = 1e-6
    tip_offset_m: FloatArray | None = None

    def __post_init__(self) -> None:
        offset = np.zeros((4, 3)) if self.tip_offset_m is None else np.asarray(self.tip_offset_m, dtype=float)
        if offset.shape != (4, 3) or not np.isfinite(offset).all() or np.abs(offset).max() > 0.5:
            raise ConfigError(
                f"retarget tip_offset_m must be (4, 3) finite offsets within 0.5 m, got {offset!r}"
            )
        object.__setattr__(self, "_tip_offset", np.ascontiguousarray(offset))
        s = scale_for(self.user) if self.scale is None else self.scale
        object.__setattr__(self, "scale", as_float(s, "retarget scale", minimum=0.1, maximum=10.0))
        as_int(self.max_iterations, "retarget max_iterations", minimum=1)
        as_float(self.tolerance_rad, "retarget tolerance_rad", minimum=0.0)
        object.__setattr__(self, "_human", HumanHandKinematics(self.user))
        bases = [finger_base(finger, self.user) for finger in Finger]
        human = (
            np.array([self.user.chain(chain).lengths_m for chain in GLOVE_FINGERS]),
            np.array([GLOVE_FINGERS.index(GLOVE_CHAIN[finger]) for finger in Finger], dtype=np.int64),
            np.array([pos for pos, _ in bases]),
            np.ascontiguousarray([rot for _, rot in bases]),
        )
        object.__setattr__(self, "_human_geometry", human)
        w = self.weights
        object.__setattr__(self, "_weights", np.array([w.tip, w.pinch, w.posture, w.huber_m], dtype=float))

    def _solve_args(self) -> tuple[Any, ...]:
        return (
            self._weights,  # type: ignore[attr-defined]
            _GEOMETRY,
            LOWER_LIMITS,
            UPPER_LIMITS,
            int(self.max_iterations),
            float(self.tolerance_rad),
        )

    @property
    def s(self) -> float:
        """The scale s [-] in force."""
        assert self.scale is not None  # set in __post_init__
        return self.scale

    def targets(self, poses_rad: FloatArray) -> FloatArray:
        """The scaled human vectors s·v_human the Allegro is to match.

        Args:
            poses_rad: poses [rad], shape (N, 10).

        Returns:
            The targets [m], shape (N, 7, 3) (:func:`fingertip_vectors` order).
        """
        human: HumanHandKinematics = self._human  # type: ignore[attr-defined]
        offset: FloatArray = self._tip_offset  # type: ignore[attr-defined]
        return self.s * fingertip_vectors(human.tips(poses_rad)) + fingertip_vectors(offset)

    @staticmethod
    def preferred(poses_rad: FloatArray) -> FloatArray:
        """q_pref: the human angles joint by joint, clipped to the Allegro's limits.

        Fingers take (spread, θ1, θ2, θ3) of their chain (middle and ring: ``others``;
        only the index spreads); the thumb (rotation at the home pose's, θ1, θ2, θ3).
        It is also the cold start.

        Args:
            poses_rad: poses [rad], shape (N, 10).

        Returns:
            q_pref [rad], shape (N, 16).
        """
        poses = _check_poses(poses_rad)
        q = np.zeros((poses.shape[0], N_JOINTS))
        for finger in Finger:
            k = GLOVE_FINGERS.index(GLOVE_CHAIN[finger])
            q[:, 4 * finger.value + 1 : 4 * finger.value + 4] = poses[:, 3 * k : 3 * k + 3]
        q[:, 0] = poses[:, 9]
        q[:, 12] = _THUMB_ROTATION_PREFERRED_RAD
        return np.clip(q, LOWER_LIMITS, UPPER_LIMITS)

    def residuals(
        self, q_rad: FloatArray, targets_m: FloatArray, q_pref_rad: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """The objective's residuals and their Jacobian.

        Args:
            q_rad: joint positions [rad], shape (N, 16).
            targets_m: s·v_human [m], shape (N, 7, 3).
            q_pref_rad: the posture term's target [rad], shape (N, 16).

        Returns:
            r, shape (N, 37): 21 weighted vector misses [m], then 16 posture terms; and
            J = ∂r/∂q, shape (N, 37, 16).
        """
        q = np.asarray(q_rad, dtype=float)
        n = q.shape[0]
        w = self.weights
        tips, jac = allegro_tips(q)
        r = np.empty((n, 37))
        r[:, :21] = (fingertip_vectors(tips) - targets_m).reshape(n, 21)
        r[:, :12] *= w.tip
        r[:, 12:21] *= w.pinch
        r[:, 21:] = w.posture * (q - q_pref_rad)
        J = np.zeros((n, 37, N_JOINTS))
        for f in range(4):
            J[:, 3 * f : 3 * f + 3, 4 * f : 4 * f + 4] = w.tip * jac[:, f]
        for f in range(3):
            rows = slice(12 + 3 * f, 15 + 3 * f)
            J[:, rows, 4 * f : 4 * f + 4] = w.pinch * jac[:, f]
            J[:, rows, 12:16] = -w.pinch * jac[:, 3]
        J[:, np.arange(21, 37), np.arange(16)] = w.posture
        return r, J

    def solve(self, poses_rad: FloatArray, q_start_rad: FloatArray | None = None) -> RetargetResult:
        """Retarget N poses at once, each from its own start.

        Args:
            poses_rad: poses [rad], shape (N, 10) (:data:`HUMAN_POSE_COLUMNS`).
            q_start_rad: starts [rad], shape (N, 16) or (16,) for all; q_pref by default
                (:meth:`preferred`). Clipped to the limits.

        Returns:
            The joints, errors and iteration counts.

        Raises:
            ConfigError: poses not (N, 10) finite angles, or a start of the wrong shape.
        """
        poses = _check_poses(poses_rad)
        return self.match(self.targets(poses), self.preferred(poses), q_start_rad)

    def match(
        self,
        targets_m: FloatArray,
        q_pref_rad: FloatArray,
        q_start_rad: FloatArray | None = None,
        *,
        stream_lengths: Sequence[int] | None = None,
    ) -> RetargetResult:
        """Allegro joints whose matched vectors meet given targets (any source, not only a human pose).

        Without ``stream_lengths`` every row is solved on its own, from its own start. With
        them, the rows are the frames of streams in time order, one stream after another:
        each frame starts from its stream's last answer (warm, as :meth:`step` in a loop),
        the streams spread over the cores and each solved in order, so the answers do not
        depend on the number of cores.

        Args:
            targets_m: the vectors to meet [m], shape (N, 7, 3) (:func:`fingertip_vectors` order,
                already scaled).
            q_pref_rad: the posture term's target [rad], shape (N, 16) or (16,); also the start.
            q_start_rad: starts [rad], shape (N, 16) or (16,); ``q_pref_rad`` by default. With
                ``stream_lengths``: each stream's first start, shape (S, 16) or (16,), by
                default its first frame's q_pref.
            stream_lengths: the S streams' frame counts, each ≥ 1, summing to N.

        Returns:
            The joints, errors and iteration counts.

        Raises:
            ConfigError: arrays of the wrong shape or not finite, or stream lengths that are
                not positive or do not sum to N.
        """
        targets = np.ascontiguousarray(targets_m, dtype=float)
        if targets.ndim != 3 or targets.shape[1:] != (N_VECTORS, 3) or not np.isfinite(targets).all():
            raise ConfigError(f"targets_m must be finite, shape (N, 7, 3), got {targets.shape}")
        n = targets.shape[0]
        q_pref = _joints(q_pref_rad, n, "q_pref_rad")
        if stream_lengths is not None:
            firsts = _stream_starts(stream_lengths, n)
            n_streams = len(firsts) - 1
            if q_start_rad is None:
                q0 = q_pref[firsts[:-1]]
            else:
                q0 = _joints(q_start_rad, n_streams, "q_start_rad")
            q0 = np.ascontiguousarray(np.clip(q0, LOWER_LIMITS, UPPER_LIMITS))
            q, iterations, converged = kernels.solve_streams(q0, firsts, targets, q_pref, *self._solve_args())
            return self._result(q, targets, iterations, converged)
        q = q_pref.copy() if q_start_rad is None else _joints(q_start_rad, n, "q_start_rad")
        q = np.ascontiguousarray(np.clip(q, LOWER_LIMITS, UPPER_LIMITS))
        iterations, converged = kernels.solve_batch(q, targets, q_pref, *self._solve_args())
        return self._result(q, targets, iterations, converged)

    def sequence(self, poses_rad: FloatArray, q_start_rad: FloatArray | None = None) -> RetargetResult:
        """Retarget a stream frame by frame, each solve warm-started from the last frame's answer.

        This is the teleoperation path: one pose in, one q out, as at the glove's rate.

        Args:
            poses_rad: poses in time order [rad], shape (N, 10).
            q_start_rad: the start of the first frame [rad], shape (16,); q_pref by default.

        Returns:
            The joints, errors and iteration counts of every frame.

        Raises:
            ConfigError: poses not (N, 10) finite angles, or a start of the wrong shape.
        """
        poses = _check_poses(poses_rad)
        if q_start_rad is not None:
            start = np.asarray(q_start_rad, dtype=float)
            if start.shape != (N_JOINTS,) or not np.all(np.isfinite(start)):
                raise ConfigError(f"q_start_rad must be 16 finite numbers, got shape {start.shape}")
        if poses.shape[0] == 0:
            return self.match(np.zeros((0, N_VECTORS, 3)), np.zeros((0, N_JOINTS)))
        return self.match(
            self.targets(poses), self.preferred(poses), q_start_rad, stream_lengths=[poses.shape[0]]
        )

    def step(self, pose_rad: FloatArray, q_last_rad: FloatArray | None = None) -> RetargetStep:
        """One frame of a stream: the pose's joints, warm-started from the last frame's.

        The lean path for a control loop: no error measures, the checks a 1-kHz loop can afford.

        Args:
            pose_rad: the pose [rad], shape (10,) (:data:`HUMAN_POSE_COLUMNS`).
            q_last_rad: the last frame's joints [rad], shape (16,); q_pref when None.

        Returns:
            The joints, the iterations and whether the solve converged.

        Raises:
            ConfigError: a pose that is not 10 finite angles.
        """
        pose = np.asarray(pose_rad, dtype=float)
        if pose.shape != (N_HUMAN,) or not np.isfinite(pose).all():
            raise ConfigError(f"a human pose must be {N_HUMAN} finite angles [rad], got {pose_rad!r}")
        lengths, chain_of, base_pos, base_rot = self._human_geometry  # type: ignore[attr-defined]
        offset = self._tip_offset  # type: ignore[attr-defined]
        targets = kernels.human_targets(pose, lengths, chain_of, base_pos, base_rot, self.s, offset)
        q_pref = self.preferred(pose[None])[0]
        q = q_pref.copy() if q_last_rad is None else np.array(q_last_rad, dtype=float)
        iterations, converged = kernels.solve_one(q, targets, q_pref, *self._solve_args())
        return RetargetStep(q, int(iterations), bool(converged))

    def joint_jacobian(
        self,
        q_rad: FloatArray,
        pose_rad: FloatArray,
        *,
        preferred: Callable[[FloatArray], FloatArray] | None = None,
    ) -> FloatArray:
        r"""S = ∂q*/∂pose of the retargeted joints at a solution, by the implicit function theorem.

        At the optimum ∇_q C(q, pose) = 0, so over the free joints F (those off their
        bounds) S_F = −(∇²_qq C)_FF⁻¹ ∂(∇_q C)_F/∂pose with the exact Hessian; joints on a
        bound do not move. The force display maps the Allegro's joint torques onto the
        operator's by τ_pose = Sᵀ τ_q (virtual work).

        Args:
            q_rad: the solution for ``pose_rad`` [rad], shape (16,).
            pose_rad: the human pose [rad], shape (10,).
            preferred: q_pref of poses (N, 10) → (N, 16) [rad], where the solve pulled to
                another posture than :meth:`preferred` (the last frame's, say).

        Returns:
            S [rad/rad], shape (16, 10).

        Raises:
            ConfigError: a pose that is not 10 finite angles.
        """
        pose = _check_poses(np.asarray(pose_rad, dtype=float)[None])
        q = np.asarray(q_rad, dtype=float)[None]
        q_pref_of = self.preferred if preferred is None else preferred
        _, _, H = self.model(q, self.targets(pose), q_pref_of(pose))
        eps = 1e-6
        nudged = pose + np.concatenate([np.eye(N_HUMAN), -np.eye(N_HUMAN)]) * eps
        # ∂(∇_q C)/∂pose by central differences on the human side, which is cheap and smooth.
        _, g, _ = self.model(np.repeat(q, 2 * N_HUMAN, axis=0), self.targets(nudged), q_pref_of(nudged))
        dg_dpose = ((g[:N_HUMAN] - g[N_HUMAN:]) / (2 * eps)).T
        free = ~((q[0] <= LOWER_LIMITS + 1e-9) | (q[0] >= UPPER_LIMITS - 1e-9))
        S = np.zeros((N_JOINTS, N_HUMAN))
        S[free] = -np.linalg.solve(H[0][np.ix_(free, free)], dg_dpose[free])
        return S

    def model(
        self, q_rad: FloatArray, targets_m: FloatArray, q_pref_rad: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        r"""The objective C, its gradient and its exact Hessian, in numpy: the compiled solver's reference.

        The second-order term of a tip p of one finger is e · ∂²p/∂q_j∂q_k with
        ∂²p/∂q_j∂q_k = a_j × (a_k × (p − p_k)) for j ≤ k along the chain; it couples
        only joints of one finger.

        Args:
            q_rad: joint positions [rad], shape (N, 16).
            targets_m: s·v_human [m], shape (N, 7, 3).
            q_pref_rad: the posture term's target [rad], shape (N, 16).

        Returns:
            C [m²], shape (N,); ∇C, shape (N, 16); ∇²C, shape (N, 16, 16).
        """
        q = np.asarray(q_rad, dtype=float)
        n = q.shape[0]
        wt2, wp2, wq2 = self.weights.tip**2, self.weights.pinch**2, self.weights.posture**2
        delta = self.weights.huber_m
        tips, p, axes = _allegro_chain(q)
        B = np.cross(axes, tips[:, :, None, :] - p)  # (N, finger, joint, 3): J's columns
        r_tip = tips - targets_m[:, :4]
        r_pinch = tips[:, :3] - tips[:, 3:4] - targets_m[:, 4:]
        miss = np.concatenate([r_tip, r_pinch], axis=1)  # (N, 7, 3)
        d = np.linalg.norm(miss, axis=-1)
        w2 = np.array([wt2] * 4 + [wp2] * 3)
        # Huber: ρ(d) = d²/2 up to δ, δ(d − δ/2) beyond; ω = ρ'(d)/d.
        linear = d > delta if delta > 0 else np.zeros(d.shape, dtype=bool)
        rho = np.where(linear, delta * (d - 0.5 * delta), 0.5 * d**2)
        omega = np.where(linear, delta / np.where(linear, d, 1.0), 1.0)
        dq = q - q_pref_rad
        cost = (w2 * rho).sum(axis=1) + 0.5 * wq2 * (dq**2).sum(1)
        # e_f: what each finger's tip carries into the gradient (the thumb's opposes the pinches).
        e = wt2 * omega[:, :4, None] * r_tip
        pull = wp2 * omega[:, 4:, None] * r_pinch
        e[:, :3] += pull
        e[:, 3] -= pull.sum(axis=1)
        g = np.einsum("nfjc,nfc->nfj", B, e).reshape(n, N_JOINTS) + wq2 * dq
        BtB = np.einsum("nfjc,nhkc->nfhjk", B, B)
        H = np.zeros((n, 4, 4, 4, 4))  # (N, finger, finger, joint, joint)
        wt_o, wp_o = wt2 * omega[:, :4, None, None], wp2 * omega[:, 4:, None, None]
        for f in range(3):
            H[:, f, f] = (wt_o[:, f] + wp_o[:, f]) * BtB[:, f, f]
            H[:, f, 3] = -wp_o[:, f] * BtB[:, f, 3]
            H[:, 3, f] = -wp_o[:, f] * BtB[:, 3, f]
        H[:, 3, 3] = (wt_o[:, 3] + wp_o.sum(axis=1)) * BtB[:, 3, 3]
        # e · (a_j × B_k) for j ≤ k, mirrored: the second-order part, finger by finger.
        second = np.einsum("nfjkc,nfc->nfjk", np.cross(axes[:, :, :, None, :], B[:, :, None, :, :]), e)
        upper = np.triu(second)
        second = upper + np.swapaxes(np.triu(second, 1), -1, -2)
        for f in range(4):
            H[:, f, f] += second[:, f]
        hessian = H.transpose(0, 1, 3, 2, 4).reshape(n, N_JOINTS, N_JOINTS)
        # Beyond δ, ∇²ρ(r) = ω (I − r̂ r̂ᵀ): no curvature along the miss itself.
        unit = miss / np.where(d > 0, d, 1.0)[..., None]
        u = np.zeros((n, 7, N_JOINTS))
        for v in range(7):
            f = v % 4 if v < 4 else v - 4
            u[:, v, 4 * f : 4 * f + 4] = np.einsum("njc,nc->nj", B[:, f], unit[:, v])
            if v >= 4:
                u[:, v, 12:16] = -np.einsum("njc,nc->nj", B[:, 3], unit[:, v])
        drop = np.where(linear, w2 * omega, 0.0)
        hessian -= np.einsum("nv,nva,nvb->nab", drop, u, u)
        hessian[:, np.arange(N_JOINTS), np.arange(N_JOINTS)] += wq2
        return cost, g, hessian

    def _result(
        self, q: FloatArray, targets: FloatArray, iterations: NDArray[np.int64], converged: NDArray[np.bool_]
    ) -> RetargetResult:
        tips, _ = allegro_tips(q)
        miss = np.linalg.norm(fingertip_vectors(tips) - targets, axis=-1)
        return RetargetResult(
            q_rad=q,
            vector_error_m=miss.mean(axis=1),
            tip_error_m=miss[:, :4].max(axis=1),
            iterations=iterations,
            converged=converged,
            scale=self.s,
        )


def tip_offsets_onto(user: UserProfile, pose_rad: FloatArray, q_rad: FloatArray) -> FloatArray:
    """The tip offsets o under which a human pose's scaled tips land on an Allegro posture's tips.

    With these, :class:`Retargeter` (``tip_offset_m=o``, the user's own scale) takes
    ``pose_rad`` to ``q_rad``'s tips and pinches exactly, and every other pose to the tips
    it reaches relative to them: the operator's grasp pinned onto a grasp the Allegro closes.

    Args:
        user: the operator (the scale follows their hand length).
        pose_rad: the human pose [rad], shape (10,) (:data:`HUMAN_POSE_COLUMNS`).
        q_rad: the Allegro posture [rad], shape (16,).

    Returns:
        o [m], shape (4, 3), palm frame.

    Raises:
        ConfigError: a pose that is not 10 finite angles, or joints not 16.
    """
    pose = _check_poses(np.asarray(pose_rad, dtype=float)[None])
    q = np.asarray(q_rad, dtype=float)
    if q.shape != (N_JOINTS,) or not np.isfinite(q).all():
        raise ConfigError(f"q_rad must be 16 finite joint angles [rad], got shape {q.shape}")
    tips, _ = allegro_tips(q[None])
    return np.asarray(tips[0] - scale_for(user) * HumanHandKinematics(user).tips(pose)[0])


def vector_error_m(q_rad: FloatArray, targets_m: FloatArray) -> FloatArray:
    """Per pose, the mean over the 7 matched vectors of ‖v_robot(q) − s v_human‖, through the Allegro's FK.

    The one measure the benchmark applies to every retargeter's output.

    Args:
        q_rad: Allegro joints [rad], shape (N, 16).
        targets_m: s·v_human [m], shape (N, 7, 3) (:meth:`Retargeter.targets`).

    Returns:
        The errors [m], shape (N,).
    """
    tips, _ = allegro_tips(np.asarray(q_rad, dtype=float))
    return np.asarray(np.linalg.norm(fingertip_vectors(tips) - targets_m, axis=-1).mean(axis=1))


def _joints(q_rad: FloatArray, n: int, name: str) -> FloatArray:
    q = np.asarray(q_rad, dtype=float)
    if q.shape not in ((N_JOINTS,), (n, N_JOINTS)) or not np.all(np.isfinite(q)):
        raise ConfigError(f"{name} must be finite, shape (16,) or ({n}, 16), got {q.shape}")
    return np.ascontiguousarray(np.broadcast_to(q, (n, N_JOINTS)), dtype=float)


def _stream_starts(stream_lengths: Sequence[int], n: int) -> NDArray[np.int64]:
    lengths = [as_int(length, "retarget stream_lengths", minimum=1) for length in stream_lengths]
    if not lengths or sum(lengths) != n:
        raise ConfigError(
            f"retarget stream_lengths must sum to the {n} rows of targets_m, got {sum(lengths)}"
        )
    return np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)


def _check_poses(poses_rad: FloatArray) -> FloatArray:
    poses = np.asarray(poses_rad, dtype=float)
    if poses.ndim != 2 or poses.shape[1] != N_HUMAN:
        raise ConfigError(f"human poses must have shape (N, {N_HUMAN}) ({', '.join(HUMAN_POSE_COLUMNS)})")
    if not np.all(np.isfinite(poses)):
        row = int(np.flatnonzero(~np.isfinite(poses).all(axis=1))[0])
        raise ConfigError(f"human poses must be finite; pose {row} is {poses[row].tolist()}")
    return poses
