"""Starter scripts: in-hand rotation of a cylinder, clockwise and counter-clockwise, on the user's hand.

The tripod closes on a cylinder lying across the fingers; the pads roll it along the palm
(the fingers extend while the thumb flexes, or the other way), its support going as the
roll begins, so that it turns about its axis on the palm; then the hand holds it. Every posture is
fitted to the user's own hand (:func:`rolled_posture`). Clockwise and counter-clockwise are
seen from the cylinder's +z end (its axis runs along the palm's +y, towards the index). The
clockwise roll, which carries the cylinder towards the palm's distal edge, grips a turn back
and ends on the user's tripod (:data:`CW_START_RAD`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from dexskill.core.errors import ConfigError
from dexskill.devices.glove_calibration import GloveCalibration
from dexskill.devices.glove_emulator import EmulatedUser, Motion
from dexskill.experiments.acquisition import Task
from dexskill.experiments.allegro_mapping import HUMAN_OPEN_DEG
from dexskill.hands import HandModel
from dexskill.hands.allegro import PAD_RADIUS_M, Finger
from dexskill.hands.human import DIP_PIP_COUPLING, UserProfile
from dexskill.hands.human_mjcf import (
    GLOVE_CHAIN,
    TRIPOD_OBJECT_RADIUS_M,
    TRIPOD_SQUEEZE_M,
    finger_base,
)
from dexskill.sim.objects import ObjectSpec, Shape
from dexskill.skills.phases import ContactState
from dexskill.skills.scripts.press import through_glove, user_command_maps
from dexskill.skills.starter import ExpectedPhase, StarterScript, starter_script

FloatArray = NDArray[np.float64]

CHAINS = (Finger.INDEX, Finger.MIDDLE, Finger.THUMB)
"""The finger that stands for each glove chain, in the order of a posture's rows (middle for ``others``)."""

ROLLER_HEIGHT_M = 0.09
ROLLER_MASS_KG = 0.1

APPROACH_GAP_M = 0.003
"""How far off the cylinder's surface the pads stop before the grip closes [m]: all touch at once."""

THUMB_EXTRA_SQUEEZE_M = 0.004
"""How much deeper than the fingers the thumb's pad aims [m]: its lever is long and its press weak."""

THUMB_GRIP_MARGIN = 1.0
"""How many times the tripod's squeeze the thumb presses in while gripping and turning [-].

People grip with a margin of 1.2-1.6 over the force at which an object slips (Johansson &
Westling 1984). With the tripod's squeeze alone the thumb, whose lever is long, lets go of the
roller as the turn ends (user 9 of seed 0; 5, 9, 15 and 19 of seed 1); at 1.4 it holds, but two
more seed-0 users' thumbs slide on past the turn (docs/skills.md has the figures), so the
library keeps 1.0. Only the thumb: pressed harder, the ring pivots instead of rolling."""

TURN_RAD = np.deg2rad(16.0)
"""How far the script rolls the cylinder [rad] (its centre goes r times that along the palm)."""

CW_START_RAD = -TURN_RAD
"""Where the clockwise roll grips, as a turn from the user's tripod [rad]: a full turn back, so it ends there.

The tripod holds the roller's axis 4 mm inside the palm's distal edge, and a clockwise roll
carries it r β = 8.4 mm towards the fingertips. Rolled from the tripod, the axis went past the
edge at about 2.2 s in every user's demonstration, the roller then rested on the palm box's edge
(the contact normal tilted 6-10°, its axial force rocking by up to ±28 N against the fingers)
and the fingers slipped 0.5-1.6 mm at their cones' edge: seed 0's user 0 and seed 1's users
1, 2 and 5 each had a phase too many (docs/skills.md). Counter-clockwise rolls onto the palm."""

# The script's keyframes [s]: open, pads just off the cylinder, grip, turn, hold. The support goes
# once the turn is under way: released while the grip stands still, the cylinder settles onto
# the palm under the thumb's pad, a slip of its own (~0.1 s) between the grip and the turn.
T_OPEN_S = 0.3
T_APPROACHED_S = 1.1
T_GRIPPED_S = 1.3
T_TURN_START_S = 1.9
RELEASE_AT_S = 2.0
T_TURN_END_S = 2.35
T_END_S = 2.85

# Where the extractor sees each event (measured on 0.16-0.22 m hands): the pads touch before the
# grip keyframe; the turn is seen once the blend's speed has built up past the pads' compliance,
# and until it has died down.
T_TOUCH_S = 1.2
TURN_SEEN_FROM_S = 2.0
TURN_SEEN_TO_S = 2.32


def roller() -> ObjectSpec:
    """The cylinder the hand turns: the tripod's 30-mm radius, 90 mm long, 100 g, skin-on-plastic friction.

    Returns:
        The object.
    """
    return ObjectSpec(
        name="roller",
        shape=Shape.CYLINDER,
        mass_kg=ROLLER_MASS_KG,
        friction=1.0,
        radius=TRIPOD_OBJECT_RADIUS_M,
        height=ROLLER_HEIGHT_M,
    )


def pad_centre_palm(finger: Finger, user: UserProfile, theta12_rad: FloatArray) -> FloatArray:
    """The centre of a finger's pad sphere, palm frame [m] (3,), spread 0, θ3 = ⅔ θ2.

    Args:
        finger: the finger.
        user: the operator.
        theta12_rad: θ1, θ2 of its glove chain [rad] (2,).

    Returns:
        The pad's centre [m] (3,).
    """
    theta = np.array([theta12_rad[0], theta12_rad[1], DIP_PIP_COUPLING * theta12_rad[1]])
    along, palmar = user.chain(GLOVE_CHAIN[finger]).fk(theta)
    pos, rot = finger_base(finger, user)
    return np.asarray(pos + rot @ np.array([palmar, 0.0, along]))


def distal_angle_rad(finger: Finger, user: UserProfile, theta12_rad: FloatArray) -> float:
    """The distal phalanx's direction in the palm's x–z plane [rad], from +x towards +z.

    Args:
        finger: the finger.
        user: the operator.
        theta12_rad: θ1, θ2 of its glove chain [rad] (2,).

    Returns:
        The angle [rad] of the phalanx projected on the palm's x–z plane.
    """
    phi = theta12_rad[0] + (1.0 + DIP_PIP_COUPLING) * theta12_rad[1]
    _, rot = finger_base(finger, user)
    d = rot @ np.array([np.sin(phi), 0.0, np.cos(phi)])
    return float(np.arctan2(d[2], d[0]))


def rolled_posture(hand: HandModel, *, turn_rad: float, gap_m: float = -TRIPOD_SQUEEZE_M) -> FloatArray:
    """The posture whose pads have rolled, without slipping, with the cylinder turned by ``turn_rad``.

    The cylinder rolls on the palm: turned by β (from +x towards +z, so its top goes
    towards the fingertips), its centre has moved r β along the palm's z. A pad whose
    centre lies at angle α about the axis, ``reach`` from it, and whose distal phalanx
    points at ψ rolls without slipping when reach · Δα − ρ · Δψ = r β (the contact's arcs
    on the cylinder and the pad agree); with the pad's place that fixes θ1, θ2 of each
    chain, fitted from the user's tripod. Middle and ring share the middle's posture.

    Args:
        hand: the user's hand (its tripod and object site).
        turn_rad: β [rad]: positive turns the cylinder clockwise about its axis (+y).
        gap_m: the pads' distance from the surface [m]; negative presses in (the tripod's squeeze).

    Returns:
        The posture [rad] (3, 3), rows index, others, thumb, θ3 = ⅔ θ2.

    Raises:
        ConfigError: a hand without a user's tripod (the Allegro).
    """
    if hand.user is None or hand.grasp_theta_rad is None:
        raise ConfigError(f"the rotation scripts need a human hand with its tripod, got the {hand.name}")
    user, grip = hand.user, hand.grasp_theta_rad
    r = TRIPOD_OBJECT_RADIUS_M
    centre0 = hand.grasp_site_palm
    centre = centre0 + np.array([0.0, 0.0, r * turn_rad])
    reach0 = r + PAD_RADIUS_M - TRIPOD_SQUEEZE_M
    out = np.empty((3, 3))
    for k, finger in enumerate(CHAINS):
        extra = THUMB_EXTRA_SQUEEZE_M if finger is Finger.THUMB and gap_m < 0 else 0.0
        reach = r + PAD_RADIUS_M + gap_m - extra
        d0 = pad_centre_palm(finger, user, grip[k, :2]) - centre0
        alpha0 = float(np.arctan2(d0[2], d0[0]))
        psi0 = distal_angle_rad(finger, user, grip[k, :2])

        def residuals(
            v: FloatArray,
            finger: Finger = finger,
            alpha0: float = alpha0,
            psi0: float = psi0,
            reach: float = reach,
        ) -> FloatArray:
            theta12, alpha = v[:2], v[2]
            d = pad_centre_palm(finger, user, theta12) - centre
            psi = distal_angle_rad(finger, user, theta12)
            rolled = reach0 * (alpha - alpha0) - PAD_RADIUS_M * (psi - psi0) - r * turn_rad
            return np.array([d[0] - reach * np.cos(alpha), d[2] - reach * np.sin(alpha), rolled])

        v = least_squares(residuals, np.array([*grip[k, :2], alpha0]), xtol=1e-12, ftol=1e-12).x
        out[k] = [v[0], v[1], DIP_PIP_COUPLING * v[1]]
    return out


def roller_start_palm(hand: HandModel, start_rad: float) -> FloatArray:
    """Where the roller's axis starts when the grip is the tripod rolled by ``start_rad``, palm frame [m].

    Args:
        hand: the user's hand (its object site).
        start_rad: the grip's turn from the tripod [rad] (:func:`rolled_posture`).

    Returns:
        The object site moved r · ``start_rad`` along the palm's z [m] (3,).
    """
    return np.asarray(hand.grasp_site_palm + np.array([0.0, 0.0, TRIPOD_OBJECT_RADIUS_M * start_rad]))


def rotation_task(hand: HandModel, *, name: str, turn_rad: float, start_rad: float = 0.0) -> Task:
    """Grip the roller, roll it by ``turn_rad`` under the pads as its support goes, hold.

    Args:
        hand: the user's hand.
        name: the task's name.
        turn_rad: the turn [rad]: positive clockwise (the pads go towards the fingertips),
            negative counter-clockwise (towards the wrist).
        start_rad: where the grip is, as a turn from the user's tripod [rad]; the roller
            starts there (:func:`roller_start_palm`) and the turn ends at ``start_rad + turn_rad``.

    Returns:
        The task.
    """
    open_ = np.deg2rad(HUMAN_OPEN_DEG)
    end_rad = start_rad + turn_rad
    approached = rolled_posture(hand, turn_rad=start_rad, gap_m=APPROACH_GAP_M)
    grip = rolled_posture(hand, turn_rad=start_rad)
    turned = rolled_posture(hand, turn_rad=end_rad)
    # The thumb, which alone lets go, presses with the margin; the fingers' rolling stays as fitted.
    thumb, squeeze_m = CHAINS.index(Finger.THUMB), THUMB_GRIP_MARGIN * TRIPOD_SQUEEZE_M
    grip[thumb] = rolled_posture(hand, turn_rad=start_rad, gap_m=-squeeze_m)[thumb]
    turned[thumb] = rolled_posture(hand, turn_rad=end_rad, gap_m=-squeeze_m)[thumb]
    times = np.array([0.0, T_OPEN_S, T_APPROACHED_S, T_GRIPPED_S, T_TURN_START_S, T_TURN_END_S, T_END_S])
    # The DIP follows the script, not the user's habit: the fit puts the pads with θ3 = ⅔ θ2.
    postures = np.stack([open_, open_, approached, grip, grip, turned, turned])
    motion = Motion(times, postures, natural_dip=False)
    return Task(
        name,
        "roller",
        RELEASE_AT_S,
        motion,
        f"open {T_OPEN_S} s, pads to the cylinder, grip by {T_GRIPPED_S} s; the pads roll it "
        f"{np.degrees(turn_rad):+.0f}° along the palm from {T_TURN_START_S} s to {T_TURN_END_S} s, "
        f"its support going at {RELEASE_AT_S} s; hold to {T_END_S} s",
        grasps=(3, 4) if start_rad == 0.0 else (),
    )


def rotation_phases() -> tuple[ExpectedPhase, ...]:
    """No contact; the grip (fixed); the turn (the fingers rolling, the thumb sliding); the hold (fixed).

    The thumb slides while the cylinder turns: it flexes in its own, tilted plane, so the
    planar rolling fit of :func:`rolled_posture` only approximates its pad's path.

    Returns:
        The phases, in time order.
    """
    fingers = ("index", "middle", "ring", "thumb")
    fixed = {f: ContactState.FIXED for f in fingers}
    turning = {f: ContactState.ROLLING for f in fingers[:3]} | {"thumb": ContactState.SLIDING}
    return (
        ExpectedPhase(0.0, {}),
        ExpectedPhase(T_TOUCH_S, fixed),
        ExpectedPhase(TURN_SEEN_FROM_S, turning),
        ExpectedPhase(TURN_SEEN_TO_S, fixed),
    )


def user_rotation_task(
    hand: HandModel,
    user: EmulatedUser,
    calibration: GloveCalibration,
    *,
    name: str,
    turn_rad: float,
    start_rad: float = 0.0,
) -> Task:
    """:func:`rotation_task` as an emulated user performs it who watches their hand: pads where fitted.

    Args:
        hand: the user's hand.
        user: the emulated user.
        calibration: their glove's calibration.
        name: the task's name.
        turn_rad: the turn [rad] (:func:`rotation_task`).
        start_rad: where the grip is, as a turn from the tripod [rad] (:func:`rotation_task`).

    Returns:
        The task, its keyframes the user's glove postures (their own DIP habit).
    """
    task = rotation_task(hand, name=name, turn_rad=turn_rad, start_rad=start_rad)
    assert hand.user is not None  # rotation_task refuses a hand without a user
    hand_postures = task.motion_for(hand).postures_rad  # the grip keyframes are the user's tripod
    glove = through_glove(hand_postures, hand.user, user_command_maps(user, calibration))
    return replace(task, motion=Motion(task.motion.times_s, glove), grasps=())


def _rotate_script(name: str, turn_rad: float, start_rad: float = 0.0) -> StarterScript:
    def user_task(hand: HandModel, user: EmulatedUser, calibration: GloveCalibration) -> Task:
        return user_rotation_task(hand, user, calibration, name=name, turn_rad=turn_rad, start_rad=start_rad)

    return StarterScript(
        name,
        lambda hand: rotation_task(hand, name=name, turn_rad=turn_rad, start_rad=start_rad),
        lambda hand: rotation_phases(),
        {"task": "in-hand-rotation", "direction": name.removeprefix("rotate-")},
        object_spec=roller,
        user_task=user_task,
        object_start_palm=None if start_rad == 0.0 else lambda hand: roller_start_palm(hand, start_rad),
    )


@starter_script
def rotate_cw() -> StarterScript:
    """Roll the cylinder clockwise: the pads sweep towards the fingertips, ending on the tripod."""
    return _rotate_script("rotate-cw", TURN_RAD, start_rad=CW_START_RAD)


@starter_script
def rotate_ccw() -> StarterScript:
    """Roll the cylinder counter-clockwise: the pads sweep towards the wrist."""
    return _rotate_script("rotate-ccw", -TURN_RAD)
