"""Fingertip inverse kinematics for any hand the world can hold, from the hand's own MJCF.

:class:`HandIK` compiles the hand alone (no object) and solves each finger's tip
centre onto a target by damped least squares on MuJoCo's site Jacobians, within the
joint limits. The same code serves the Allegro, the human hand and any hand built with
the shared names (``{finger}_tip`` sites, 16 joint slots, four per finger).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from dexskill.core.errors import ConfigError
from dexskill.hands import HandModel
from dexskill.hands.allegro import FINGERS, N_JOINTS
from dexskill.hands.hand_model import HandKind
from dexskill.hands.human import DIP_PIP_COUPLING
from dexskill.sim.scene import SceneOptions, scene_mjcf
from dexskill.sim.world_config import AXIS_ACROSS_FINGERS

FloatArray = NDArray[np.float64]

DAMPING_M = 0.004
"""λ of the damped least squares [m]: steps shrink where a finger is near a singularity."""

TOLERANCE_M = 2e-4
"""A tip within this of its target is solved [m]."""

POLISH_ITERATIONS = 10
"""Position-only steps after a facing solve: the tip lands on its target, the pad keeps most of its turn."""

STEP_TO_M = 0.05
"""A facing solve is done when no joint moves more than TOLERANCE_M / STEP_TO_M [rad] in a step."""

ALIGN_WEIGHT = 0.5
"""How much a pad's facing counts against the tip's position [-]: the pad's surface point
off its aimed place by the pad radius weighs as half that distance of tip error."""

COUPLING_WEIGHT_M = 0.1
"""How much a human finger's DIP off :data:`DIP_PIP_COUPLING` times its PIP counts against the
tip's position [m/rad]: a radian off weighs as 0.1 m of tip error, so the coupling holds."""


@dataclass(frozen=True)
class IKSolution:
    """Joint angles that put the tips on their targets, and how far each one stayed off.

    Attributes:
        q: joint angles [rad] (16,).
        error_m: each finger's tip distance to its target [m] (4,); 0 for a finger not asked.
        iterations: the iterations run.
    """

    q: FloatArray
    error_m: FloatArray
    iterations: int


class HandIK:
    """The kinematics of one hand: tip centres, pad radii and tip IK.

    Args:
        hand: the hand (:data:`dexskill.hands.ALLEGRO`, a user's :func:`dexskill.hands.human_hand`, ...).
    """

    def __init__(self, hand: HandModel) -> None:
        self.hand = hand
        xml = scene_mjcf(
            None,
            None,
            object_pos=hand.grasp_site_palm,
            object_quat=AXIS_ACROSS_FINGERS,
            options=SceneOptions(),
            hand=hand,
        )
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        self._tip_sites = [self.model.site(f"{f.label}_tip").id for f in FINGERS]
        self._pad_sites = pad_sites = [self.model.site(f"{f.label}_pad").id for f in FINGERS]
        self.lower = np.asarray(hand.lower_limits, dtype=float)
        self.upper = np.asarray(hand.upper_limits, dtype=float)
        self._jac = np.zeros((3, self.model.nv))
        self.pad_radius_m = np.array(
            [
                float(np.linalg.norm(self.model.site_pos[pad] - self.model.site_pos[tip]))
                for pad, tip in zip(pad_sites, self._tip_sites, strict=True)
            ]
        )
        """The distance from each tip centre to its pad's surface [m] (4,)."""
        by_joint = {
            int(self.model.actuator_trnid[a, 0]): float(self.model.actuator_gainprm[a, 0])
            for a in range(self.model.nu)
        }
        self.coupling = DIP_PIP_COUPLING if hand.kind is HandKind.HUMAN else None
        """θ3 / θ2 of every finger where the hand's DIP follows its PIP (a human hand: the glove
        drives θ1, θ2 and the demonstrator's DIP went with the PIP); None where each joint is free."""
        self.kp = np.array([by_joint.get(j, 1.0) for j in range(N_JOINTS)])
        """Each joint's position-servo stiffness [N m/rad] (16,)."""
        limit_by_joint = {
            int(self.model.actuator_trnid[a, 0]): float(self.model.actuator_forcerange[a, 1])
            for a in range(self.model.nu)
            if self.model.actuator_forcelimited[a]
        }
        self.max_torque_nm = np.array([limit_by_joint.get(j, np.inf) for j in range(N_JOINTS)])
        """The most torque each joint's servo gives [N m] (16,); inf where the model sets no limit."""
        # A position servo τ = kp (q* − q) − kv q̇, with the joint's own damping d, follows a
        # ramp (kv + d) / kp behind its set point: that lag, per joint.
        damping_by_joint = {
            int(self.model.actuator_trnid[a, 0]): -float(self.model.actuator_biasprm[a, 2])
            + float(self.model.dof_damping[self.model.jnt_dofadr[self.model.actuator_trnid[a, 0]]])
            for a in range(self.model.nu)
        }
        self.servo_lag_s = np.array([damping_by_joint.get(j, 0.0) for j in range(N_JOINTS)]) / self.kp
        """How far each joint's position servo trails a ramp of its set point [s] (16,): (kv + d) / kp."""
        mujoco.mj_forward(self.model, self.data)
        palm = self.model.body("palm").id
        geoms = np.flatnonzero(self.model.geom_bodyid == palm)
        signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], dtype=float)
        tops = [0.0]
        for g in geoms:
            centre, half = self.model.geom_aabb[g, :3], self.model.geom_aabb[g, 3:]
            corners = (
                self.data.geom_xpos[g] + (centre + signs * half) @ self.data.geom_xmat[g].reshape(3, 3).T
            )
            tops.append(float(corners[:, 0].max()))
        self.palm_top_m = max(tops)
        """The highest point of the palm's geoms along x, the palm's normal [m] (their bounding boxes)."""

    def _set(self, q: FloatArray) -> None:
        self.data.qpos[:N_JOINTS] = q
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)

    def tips(self, q: FloatArray) -> FloatArray:
        """The tip centres at ``q``, palm frame [m] (4, 3).

        Args:
            q: joint angles [rad] (16,).

        Returns:
            One row per finger: index, middle, ring, thumb.
        """
        self._set(np.asarray(q, dtype=float))
        return np.array(self.data.site_xpos[self._tip_sites])

    def tip_frames(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The tip centres and their sites' orientations at ``q``, palm frame: [m] (4, 3) and (4, 3, 3).

        The orientation turns with the distal link, so a tip's material motion (its roll
        over a contact) is read from it.

        Args:
            q: joint angles [rad] (16,).

        Returns:
            The tip centres (4, 3) [m] and their orientations (4, 3, 3), one per finger.
        """
        self._set(np.asarray(q, dtype=float))
        return (
            np.array(self.data.site_xpos[self._tip_sites]),
            np.array(self.data.site_xmat[self._tip_sites]).reshape(4, 3, 3),
        )

    def pad_frames(self, q: FloatArray) -> FloatArray:
        """Each pad frame's axes at ``q``, palm frame (4, 3, 3): x across, y towards the tip, z outward.

        Args:
            q: joint angles [rad] (16,).

        Returns:
            One rotation (palm from pad) per finger.
        """
        self._set(np.asarray(q, dtype=float))
        return np.array(self.data.site_xmat[self._pad_sites]).reshape(4, 3, 3)

    def pad_directions(self, q: FloatArray) -> FloatArray:
        """Each pad's outward direction at ``q``, tip centre to pad surface, palm frame (4, 3).

        Args:
            q: joint angles [rad] (16,).

        Returns:
            Unit vectors, one row per finger.
        """
        self._set(np.asarray(q, dtype=float))
        d = self.data.site_xpos[self._pad_sites] - self.data.site_xpos[self._tip_sites]
        return np.asarray(d / np.linalg.norm(d, axis=1, keepdims=True))

    def solve(
        self,
        targets_palm: FloatArray,
        q0: FloatArray,
        fingers: NDArray[np.bool_] | None = None,
        *,
        normals_palm: FloatArray | None = None,
        iterations: int = 30,
    ) -> IKSolution:
        """Move the tips of ``fingers`` onto ``targets_palm``, the other joints kept at ``q0``.

        With ``normals_palm`` each pad is also turned to face along its row (the contact's
        inward normal): the pad's direction from tip centre to pad surface is pulled onto
        it with :data:`ALIGN_WEIGHT`, so that the contact falls on the sensing area.

        Args:
            targets_palm: tip-centre targets, palm frame [m] (4, 3); rows of fingers not
                asked are ignored.
            q0: the start (a warm start: the last solution) [rad] (16,).
            fingers: which fingers to move (4,); all when None.
            normals_palm: unit directions each pad should face (4, 3), or None.
            iterations: at most this many damped Gauss-Newton steps.

        Returns:
            The solution; a target out of reach leaves its finger at the nearest posture
            found. ``error_m`` is the tip's position error alone.

        Raises:
            ConfigError: targets or start of the wrong shape, or not finite.
        """
        targets = np.asarray(targets_palm, dtype=float)
        q = np.clip(np.asarray(q0, dtype=float).copy(), self.lower, self.upper)
        if targets.shape != (4, 3) or q.shape != (N_JOINTS,):
            raise ConfigError(f"hand IK: targets must be (4, 3) and q0 (16,), got {targets.shape}, {q.shape}")
        asked = np.ones(4, dtype=bool) if fingers is None else np.asarray(fingers, dtype=bool)
        if not np.all(np.isfinite(targets[asked])) or not np.all(np.isfinite(q)):
            raise ConfigError("hand IK: targets and the start must be finite")
        align = normals_palm is not None
        if align:
            normals = np.asarray(normals_palm, dtype=float)
            if normals.shape != (4, 3) or not np.all(np.isfinite(normals[asked])):
                raise ConfigError("hand IK: normals must be (4, 3) and finite")
        error = np.zeros(4)
        run = 0
        damping = np.eye(4) * DAMPING_M**2
        jac_pad = np.zeros((3, self.model.nv))
        for run in range(1, iterations + 1):  # noqa: B007 (the count is returned)
            self._set(q)
            worst = 0.0
            for i in np.flatnonzero(asked):
                site = self._tip_sites[i]
                tip = self.data.site_xpos[site]
                e = targets[i] - tip
                error[i] = float(np.linalg.norm(e))
                cols = slice(4 * i, 4 * i + 4)
                mujoco.mj_jacSite(self.model, self.data, self._jac, None, site)
                J = self._jac[:, cols]
                if align:
                    w = ALIGN_WEIGHT
                    radius = self.pad_radius_m[i]
                    mujoco.mj_jacSite(self.model, self.data, jac_pad, None, self._pad_sites[i])
                    e_pad = w * (normals[i] * radius - (self.data.site_xpos[self._pad_sites[i]] - tip))
                    e = np.concatenate([e, e_pad])
                    J = np.vstack([J, w * (jac_pad[:, cols] - J)])
                else:
                    worst = max(worst, error[i])
                    if error[i] < TOLERANCE_M:
                        continue
                if self.coupling is not None:  # θ3 − c θ2 → 0 along with the tip
                    w = COUPLING_WEIGHT_M
                    e = np.append(e, w * (self.coupling * q[cols][2] - q[cols][3]))
                    J = np.vstack([J, w * np.array([0.0, 0.0, -self.coupling, 1.0])])
                before = q[cols].copy()
                q[cols] = np.clip(
                    q[cols] + np.linalg.solve(J.T @ J + damping, J.T @ e), self.lower[cols], self.upper[cols]
                )
                if align:  # the two aims compete: done when the posture stops moving
                    worst = max(worst, float(np.abs(q[cols] - before).max()) * STEP_TO_M)
            if worst < TOLERANCE_M:
                break
        if align:  # facing found the posture; the tip's position comes first, so polish it
            polished = self.solve(targets, q, asked, iterations=POLISH_ITERATIONS)
            return IKSolution(polished.q, polished.error_m, run + polished.iterations)
        self._set(q)
        for i in np.flatnonzero(asked):
            error[i] = float(np.linalg.norm(targets[i] - self.data.site_xpos[self._tip_sites[i]]))
        return IKSolution(q, error, run)

    def jacobian(self, q: FloatArray, finger: int) -> FloatArray:
        """The tip centre's position Jacobian over the finger's four joints [m/rad] (3, 4).

        Args:
            q: joint angles [rad] (16,).
            finger: 0 index, 1 middle, 2 ring, 3 thumb.

        Returns:
            d(tip)/d(q of that finger), palm frame.
        """
        self._set(np.asarray(q, dtype=float))
        mujoco.mj_jacSite(self.model, self.data, self._jac, None, self._tip_sites[finger])
        return np.array(self._jac[:, 4 * finger : 4 * finger + 4])

    def material_jacobians(
        self, q: FloatArray, arms_palm: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The tips' frames and the Jacobians of their material points ``arms_palm`` off their centres.

        A rolling tip carries the object with its material at the contact, which moves with
        the centre and with the tip's turn about it: v = v_centre + ω × arm. One forward
        kinematics serves all four fingers.

        Args:
            q: joint angles [rad] (16,).
            arms_palm: each finger's point from its tip centre, palm frame [m] (4, 3).

        Returns:
            The tip centres [m] (4, 3), their orientations (4, 3, 3) and each point's Jacobian
            over its finger's four joints, palm frame [m/rad] (4, 3, 4).
        """
        self._set(np.asarray(q, dtype=float))
        jac_r = np.zeros((3, self.model.nv))
        jacobians = np.zeros((4, 3, 4))
        for finger, site in enumerate(self._tip_sites):
            mujoco.mj_jacSite(self.model, self.data, self._jac, jac_r, site)
            joints = slice(4 * finger, 4 * finger + 4)
            arm = np.asarray(arms_palm[finger], dtype=float)
            jacobians[finger] = self._jac[:, joints] - np.cross(arm, jac_r[:, joints].T).T
        return (
            np.array(self.data.site_xpos[self._tip_sites]),
            np.array(self.data.site_xmat[self._tip_sites]).reshape(4, 3, 3),
            jacobians,
        )
