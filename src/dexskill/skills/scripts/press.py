"""How an emulated user presses a finger pad on a cylinder along its normal, as a person squeezes.

The human hand's joints are position servos: a target q* inside the object makes the finger
push with τ = kp (q* − q) + τ_I, the integral τ_I building up to its clamp. A target fitted
only to a depth along the normal pushes off the normal wherever the finger's stiffness is
not round, and at μ = 0.25 a push more than 14° off makes the pad slide (docs/skills.md).
:func:`pressing_posture` solves for the glove posture whose servo equilibrium presses the pad
at a chosen place on the surface with a chosen force along the normal (and a chosen push along
it): kp (q* − q) + τ_I = J_cᵀ (F n + f_t t), the pad resting there in q. The glove posture
reaches the hand through a user's DIP habit, sensors and calibration (:func:`user_command_maps`);
:func:`through_glove` places pads of fitted postures through them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from dexskill.devices.glove_calibration import GloveCalibration
from dexskill.devices.glove_emulator import EmulatedUser
from dexskill.hands.allegro import PAD_RADIUS_M, Finger
from dexskill.hands.allegro_mjcf import ServoGains
from dexskill.hands.human import DIP_PIP_COUPLING, GLOVE_FINGERS, GloveFinger, UserProfile
from dexskill.hands.human_mjcf import GLOVE_CHAIN, finger_base
from dexskill.hands.servo import ServoConfig

FloatArray = NDArray[np.float64]

CommandMap = Callable[[FloatArray], FloatArray]
"""``command_map(glove_rad) -> q_rad``: the hand's joint targets (3,) for a glove posture θ1, θ2 (2,)."""

CONTACT_DEPTH_M = 0.0005
"""How far the pad sphere overlaps the surface where it rests on it [m] (MuJoCo's soft contact)."""

_KP = ServoGains().kp
_SERVO = ServoConfig()


def pad_centre_palm(finger: Finger, user: UserProfile, theta_rad: FloatArray) -> FloatArray:
    """The centre of a finger's pad sphere, palm frame [m] (3,), spread 0.

    Args:
        finger: the finger.
        user: the operator.
        theta_rad: θ1, θ2, θ3 of its glove chain [rad] (3,).

    Returns:
        The pad's centre [m] (3,).
    """
    along, palmar = user.chain(GLOVE_CHAIN[finger]).fk(np.asarray(theta_rad, dtype=float))
    base, rot = finger_base(finger, user)
    return np.asarray(base + rot @ np.array([palmar, 0.0, along]))


def scripted_dip(glove_rad: FloatArray) -> FloatArray:
    """The hand's targets when they are the glove posture with θ3 = ⅔ θ2 (the scripts' coupling).

    Args:
        glove_rad: θ1, θ2 [rad] (2,).

    Returns:
        θ1, θ2, θ3 [rad] (3,).
    """
    return np.array([glove_rad[0], glove_rad[1], DIP_PIP_COUPLING * glove_rad[1]])


def pad_jacobian(finger: Finger, user: UserProfile, theta_rad: FloatArray) -> FloatArray:
    """∂(pad centre, palm frame)/∂(θ1, θ2, θ3) [m/rad] (3, 3), by central differences.

    Args:
        finger: the finger.
        user: the operator.
        theta_rad: θ1, θ2, θ3 [rad] (3,).

    Returns:
        The Jacobian (3, 3), column j for θ_j.
    """
    h = 1e-6
    out = np.empty((3, 3))
    for j in range(3):
        step = np.zeros(3)
        step[j] = h
        out[:, j] = (
            pad_centre_palm(finger, user, theta_rad + step) - pad_centre_palm(finger, user, theta_rad - step)
        ) / (2 * h)
    return out


def contact_jacobian(
    finger: Finger, user: UserProfile, theta_rad: FloatArray, offset_palm: FloatArray
) -> FloatArray:
    """∂(the pad's material point at ``offset_palm`` from its centre)/∂(θ1, θ2, θ3) [m/rad] (3, 3).

    Every joint turns the distal phalanx about the finger's flexion axis (its base frame's y),
    so the point moves with the centre plus ω × offset: a push along the surface, applied at
    the contact and not at the centre, also turns the pad.

    Args:
        finger: the finger.
        user: the operator.
        theta_rad: θ1, θ2, θ3 [rad] (3,).
        offset_palm: the point from the pad's centre, palm frame [m] (3,).

    Returns:
        The Jacobian (3, 3), column j for θ_j.
    """
    _, rot = finger_base(finger, user)
    turn = rot @ np.cross(np.array([0.0, 1.0, 0.0]), rot.T @ np.asarray(offset_palm, dtype=float))
    return pad_jacobian(finger, user, theta_rad) + np.outer(turn, np.ones(3))


def servo_torque_nm(tau_needed_nm: FloatArray, integral_share: float) -> FloatArray:
    """What the servo's integral adds at steady state: it grows towards the torque the press needs.

    Args:
        tau_needed_nm: the joint torques the press needs [N m] (3,).
        integral_share: how far the integral has grown, 0 (just touched) … 1 (settled) [-].

    Returns:
        τ_I [N m] (3,), within the servo's clamp.
    """
    limit = _SERVO.integral_limit_nm
    return np.asarray(np.clip(integral_share * tau_needed_nm, -limit, limit))


@dataclass(frozen=True)
class Press:
    """A press: the glove posture θ1, θ2 (2,), the hand's targets and where the finger rests (3,) [rad]."""

    glove_rad: FloatArray
    command_rad: FloatArray
    reached_rad: FloatArray


def pressing_posture(
    finger: Finger,
    user: UserProfile,
    axis_palm: FloatArray,
    radius_m: float,
    angle_rad: float,
    force_n: float,
    start_rad: FloatArray,
    *,
    tangential_n: float = 0.0,
    integral_share: float = 0.0,
    command_map: CommandMap = scripted_dip,
) -> Press:
    """The glove posture whose servo presses the pad on a cylinder at ``angle_rad`` with ``force_n``.

    The cylinder's axis runs along the palm's y through ``axis_palm``; angles are about it in
    the palm's x–z plane, from +x towards +z. Unknowns: the glove's θ1, θ2, which make the
    hand's targets q* (``command_map``), and the reached q; equations: the servo balances the pad's force,
    kp (q* − q) + τ_I = Jᵀ(q) (F n + f_t t) (3), and the pad rests on the surface at the
    angle (2). The pad's force on the cylinder is F along the inward normal n and f_t along
    t, the surface's direction of increasing angle (the push of a stroke).

    Args:
        finger: the finger whose pad presses.
        user: the operator.
        axis_palm: a point of the cylinder's axis, palm frame [m] (3,).
        radius_m: the cylinder's radius [m].
        angle_rad: where on the surface the pad's centre lies [rad].
        force_n: the normal force F [N], > 0.
        start_rad: an initial guess, θ1, θ2 [rad] (2,) or (3,).
        tangential_n: the tangential push f_t [N]; 0 presses along the normal only.
        integral_share: how far the servo's integral has grown (:func:`servo_torque_nm`).
        command_map: the hand's targets for a glove posture; θ3 = ⅔ θ2 by default, or the
            user's own sensors and calibration (the hand's θ3 is then what the calibration makes).

    Returns:
        The glove posture, the hand's targets and the posture the finger rests in.
    """
    axis = np.asarray(axis_palm, dtype=float)
    resting_m = radius_m + PAD_RADIUS_M - CONTACT_DEPTH_M
    scale_m = 0.03  # a finger's lever: puts metres and radians on one footing

    def residuals(v: FloatArray) -> FloatArray:
        command = command_map(v[:2])
        q = v[2:5]
        d = pad_centre_palm(finger, user, q) - axis
        d[1] = 0.0
        r = float(np.linalg.norm(d))
        normal = -d / r
        along = np.array([normal[2], 0.0, -normal[0]])  # d/dφ of the surface point, unit
        tau = contact_jacobian(finger, user, q, PAD_RADIUS_M * normal).T @ (
            force_n * normal + tangential_n * along
        )
        balance = (_KP * (command - q) + servo_torque_nm(tau, integral_share) - tau) / _KP
        miss = float(np.arctan2(d[2], d[0])) - angle_rad
        miss = float(np.arctan2(np.sin(miss), np.cos(miss)))
        return np.array([*balance, (r - resting_m) / scale_m, miss * resting_m / scale_m])

    start = np.asarray(start_rad, dtype=float)[:2]
    guess = free_posture(finger, user, axis, resting_m, angle_rad, start, command_map=command_map)
    v0 = np.array([guess[0], guess[1], *command_map(guess[:2])])
    v = least_squares(residuals, v0, xtol=1e-12, ftol=1e-12).x
    return Press(np.array(v[:2]), command_map(v[:2]), np.array(v[2:5]))


def free_posture(
    finger: Finger,
    user: UserProfile,
    axis_palm: FloatArray,
    distance_m: float,
    angle_rad: float,
    start_rad: FloatArray,
    *,
    command_map: CommandMap = scripted_dip,
) -> FloatArray:
    """The glove posture whose pad centre lies ``distance_m`` from the axis at ``angle_rad``, with no force.

    Args:
        finger: the finger.
        user: the operator.
        axis_palm: a point of the axis (along the palm's y), palm frame [m] (3,).
        distance_m: the pad centre's distance from the axis [m].
        angle_rad: its angle about the axis [rad].
        start_rad: an initial guess θ1, θ2 [rad] (2,) or (3,).
        command_map: the hand's targets for a glove posture (:func:`pressing_posture`).

    Returns:
        The glove's θ1, θ2 [rad] (2,).
    """
    axis = np.asarray(axis_palm, dtype=float)

    def residuals(v: FloatArray) -> FloatArray:
        d = pad_centre_palm(finger, user, command_map(v)) - axis
        return np.array([d[0] - distance_m * np.cos(angle_rad), d[2] - distance_m * np.sin(angle_rad)])

    return np.asarray(
        least_squares(residuals, np.asarray(start_rad, dtype=float)[:2], xtol=1e-12, ftol=1e-12).x
    )


def user_command_maps(user: EmulatedUser, calibration: GloveCalibration) -> tuple[CommandMap, ...]:
    """Per glove chain, the hand's targets an emulated user's glove posture makes, through their glove.

    The user's DIP habit fills θ3, their sensors read the posture (noise-free) and their
    calibration turns the readings into the hand's targets. A person who watches their own
    hand in the world presses it where they mean it; the emulated user fits their glove
    posture through this map.

    Args:
        user: the emulated user.
        calibration: their glove's calibration.

    Returns:
        Maps for index, others, thumb (:data:`GLOVE_FINGERS` order).
    """

    def chain_map(finger: GloveFinger) -> CommandMap:
        sensors, fitted = user.sensors[finger], calibration.finger(finger)

        def command(glove_rad: FloatArray) -> FloatArray:
            theta = np.array([glove_rad[0], glove_rad[1], float(user.dip(np.asarray(glove_rad[1]), None))])
            return np.asarray(fitted.apply(sensors.read(theta)[0]))

        return command

    return tuple(chain_map(f) for f in GLOVE_FINGERS)


_CHAIN_FINGERS = (Finger.INDEX, Finger.MIDDLE, Finger.THUMB)


def through_glove(
    postures_rad: FloatArray, user: UserProfile, command_maps: tuple[CommandMap, ...]
) -> FloatArray:
    """Glove postures that put each chain's pad where ``postures_rad`` (the hand's, θ3 = ⅔ θ2) put it.

    The user watches their hand: per glove chain they move until the pad of its finger (index,
    middle, thumb) is where the script means it, whatever DIP angle their calibration makes.

    Args:
        postures_rad: the hand's postures [rad] (k, 3 chains, 3).
        user: the operator.
        command_maps: per chain, the hand's targets for a glove posture (:func:`user_command_maps`).

    Returns:
        The glove postures [rad] (k, 3, 3), θ3 = ⅔ θ2 (the emulator's DIP habit replaces it).
    """
    out = np.array(postures_rad, dtype=float)
    for i, posture in enumerate(out):
        for k, finger in enumerate(_CHAIN_FINGERS):
            target = pad_centre_palm(finger, user, posture[k])
            command = command_maps[k]

            def residuals(
                v: FloatArray,
                finger: Finger = finger,
                target: FloatArray = target,
                command: CommandMap = command,
            ) -> FloatArray:
                return (pad_centre_palm(finger, user, command(v)) - target)[[0, 2]]

            v = least_squares(residuals, posture[k, :2], xtol=1e-12, ftol=1e-12).x
            out[i, k] = [v[0], v[1], DIP_PIP_COUPLING * v[1]]
    return out
