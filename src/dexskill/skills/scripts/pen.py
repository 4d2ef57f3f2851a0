"""Starter script: the pen of seed 000 §4.2 on the operator's own hand, fingers sliding one after another.

A 1-cm pen (μ = 0.25) lies across the fingers where the world puts an object; index,
middle, ring and thumb pads press on its top. The glove moves middle and ring together, so
the sliding units are index, "others" and thumb: each slides its pads 25° around the pen
while the rest hold it, with a hold between strokes. Every posture is fitted to the user's
own hand (:func:`pen_postures`). The pen stays on its support: the world puts
it where the 60-mm tripod's object sits, 38 mm above the palm, where the pads face it only
from above (within about ±50° of the palm's normal), so every normal force pushes it down
with gravity and at μ = 0.25 no two pads oppose across it; a free pen would fall.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq, least_squares

from dexskill.core.errors import ConfigError
from dexskill.devices.glove_calibration import GloveCalibration
from dexskill.devices.glove_emulator import EmulatedUser, Motion
from dexskill.experiments.acquisition import Task
from dexskill.experiments.allegro_mapping import HUMAN_OPEN_DEG
from dexskill.hands import HandModel
from dexskill.hands.allegro import PAD_RADIUS_M, Finger
from dexskill.hands.allegro_mjcf import ServoGains
from dexskill.hands.human import DIP_PIP_COUPLING, UserProfile
from dexskill.hands.human_mjcf import GLOVE_CHAIN, TRIPOD_SEED_DEG, finger_base
from dexskill.hands.servo import ServoConfig
from dexskill.sim.objects import ObjectSpec, Shape
from dexskill.skills.phases import ContactState
from dexskill.skills.scripts.press import (
    CommandMap,
    pad_centre_palm,
    pressing_posture,
    scripted_dip,
    user_command_maps,
)
from dexskill.skills.starter import ExpectedPhase, StarterScript, starter_script

FloatArray = NDArray[np.float64]

PEN_RADIUS_M = 0.01
"""The pen's radius [m] (§4.2)."""
PEN_LENGTH_M = 0.10
"""The pen's length [m] (§4.2)."""
PEN_MU = 0.25
"""The pen's friction coefficient [-] (§4.2)."""
PEN_MASS_KG = 0.01
"""The pen's mass [kg]: a light pen (the paper's 1 N would need a firmer squeeze than a tripod of pads)."""
SQUEEZE_M = np.array([0.004, 0.003, 0.006])
"""How far inside the pen's surface the first guess of each unit's grip aims [m] (index, others, thumb)."""
GRIP_FORCE_N = 3.0
"""The normal force each unit's lead pad presses the pen with in the grip and its stroke [N]."""
TOUCH_FORCE_N = 1.0
"""The normal force at the end of the fast close [N]; the slow squeeze presses on to :data:`GRIP_FORCE_N`
(a light touch is where the glove's jitter, about 1 N at the pad per degree, makes a pad slip)."""
APPROACH_GAP_M = 0.003
"""How far outside the surface the pads wait before the squeeze [m]: all close from the same gap."""
GRIP_ANGLES_RAD = np.deg2rad(np.array([35.0, 5.0, -15.0]))
"""Where index, middle (ring beside it) and thumb press, about the pen's axis from the palm's normal [rad]."""
STROKE_RAD = np.deg2rad(25.0)
"""How far each unit's pads slide around the pen's axis [rad] (about 4 mm of the pen's surface)."""

UNITS = ((Finger.INDEX,), (Finger.MIDDLE, Finger.RING), (Finger.THUMB,))
"""The glove's sliding units, in the order they slide: index, others (middle and ring), thumb."""
_STROKE_SIGN = (1.0, 1.0, -1.0)
PUSH_MU = 1.5
"""A stroke's push along its slide line, in units of μ F [-]: above kinetic friction, so the pad keeps up,
and under 2, so that letting the push go at the stroke's end (the pad then ahead of the press by
(PUSH_MU − 1) μ F of the finger's stiffness) pulls it back by less than friction: it stops there."""
TAKE_FILTER_HZ = 3.0
"""The pen's take is filtered forwards and backwards at this corner [Hz] before it drives the hand: the
glove's jitter (about 1 N at a pad per degree) would otherwise rock the holding pads to the friction
cone's edge at μ = 0.25, and the filter delays nothing; it also smooths the slide's keyframes."""
RAMP_STEPS = 7
"""Keyframes of a stroke's slide, after its wind-up (every 50 ms)."""

TOUCH_M = 0.0005
"""Where the script sees the touch: this far inside the surface on the fast close's blend [m]."""

# The script's times [s]: open, approach, touch (fast), squeeze (slow), hold, then per unit
# a stroke of STROKE_S and a hold of HOLD_S, and a last hold.
_T_OPEN, _T_APPROACH, _T_TOUCH, _T_SQUEEZE, _T_FIRST_STROKE = 0.3, 0.9, 1.05, 1.5, 1.8
STROKE_S = 0.5
"""How long each unit's stroke lasts [s] (a cosine blend)."""
HOLD_S = 0.2
"""How long everything holds between strokes and at the end [s]."""
STICK_S = 0.12
"""How long into a stroke the pads start to slide [s]: the finger first winds up μN of friction."""
STOP_S = 0.03
"""How long before a stroke's end the pads stop sliding [s]: the blend's last, slowest part."""


def _stroke_start_s(k: int) -> float:
    """When unit k's stroke begins [s]."""
    return _T_FIRST_STROKE + k * (STROKE_S + HOLD_S)


def pen_spec() -> ObjectSpec:
    """The pen: a light cylinder of radius 1 cm, 10 cm long, μ = 0.25.

    Returns:
        Its object spec.
    """
    return ObjectSpec(
        "pen", Shape.CYLINDER, PEN_MASS_KG, friction=PEN_MU, radius=PEN_RADIUS_M, height=PEN_LENGTH_M
    )


@dataclass(frozen=True)
class PenPostures:
    """A user's glove postures on the pen [rad], each (3 chains, 3): index, others, thumb; θ1, θ2, θ3.

    Attributes:
        approach: every lead pad :data:`APPROACH_GAP_M` outside the pen's surface.
        touch: every lead pad pressing with :data:`TOUCH_FORCE_N`.
        grip: every lead pad pressing with :data:`GRIP_FORCE_N`, along the normal only.
        strokes: after unit k's stroke (k = 0, 1, 2), the earlier units' strokes kept.
        pushes: per unit k, its slide: :data:`RAMP_STEPS` + 1 postures pushing along the stroke
            from the grip's place (the wind-up, at ``STICK_S``) to the stroke's end place (at
            ``STROKE_S − STOP_S``), evenly in time, the other units as held then.
    """

    approach: FloatArray
    touch: FloatArray
    grip: FloatArray
    strokes: tuple[FloatArray, FloatArray, FloatArray]
    pushes: tuple[tuple[FloatArray, ...], ...] = ()


def _pad_palm(finger: Finger, user: UserProfile, theta12_rad: FloatArray) -> FloatArray:
    """The pad sphere's centre, palm frame [m] (3,), spread 0, θ3 = ⅔ θ2."""
    base_palm, rot = finger_base(finger, user)
    theta = np.array([theta12_rad[0], theta12_rad[1], DIP_PIP_COUPLING * theta12_rad[1]])
    along, palmar = user.chain(GLOVE_CHAIN[finger]).fk(theta)
    return np.asarray(base_palm + rot @ np.array([palmar, 0.0, along]))


def _angle_about(site_palm: FloatArray, pad_palm: FloatArray) -> float:
    """The pad's angle about the pen's axis (along the palm's y) in the palm's x–z plane [rad]."""
    d = pad_palm - site_palm
    return float(np.arctan2(d[2], d[0]))


def _fit_unit(
    unit: tuple[Finger, ...],
    user: UserProfile,
    site_palm: FloatArray,
    distance_m: float,
    start_rad: FloatArray,
    angle_rad: float | None,
) -> FloatArray:
    """θ1, θ2 of one glove chain whose pads lie ``distance_m`` from the axis, the first at ``angle_rad``."""

    def residuals(v: FloatArray) -> FloatArray:
        out = []
        for finger in unit:
            d = _pad_palm(finger, user, v) - site_palm
            d[1] = 0.0
            out.append(float(np.linalg.norm(d)) - distance_m)
        if angle_rad is not None:
            miss = _angle_about(site_palm, _pad_palm(unit[0], user, v)) - angle_rad
            out.append(10.0 * distance_m * float(np.arctan2(np.sin(miss), np.cos(miss))))
        out += list(1e-3 * (v - start_rad))
        return np.array(out)

    return np.asarray(least_squares(residuals, start_rad, xtol=1e-12, ftol=1e-12).x)


def pen_postures(
    user: UserProfile, site_palm: FloatArray, command_maps: tuple[CommandMap, ...] | None = None
) -> PenPostures:
    """Fit a user's approach, grip and stroke postures on the pen whose axis passes ``site_palm``.

    Each unit's lead pad (index, middle, thumb) presses the pen where the script says with the
    force it says, along the normal only (:func:`~dexskill.skills.scripts.press.pressing_posture`):
    a holding pad has no tangential push to slide on. A stroke winds up a push of
    :data:`PUSH_MU` μ F along its slide line, carries it to the stroke's end place, and lets it
    go there, so that the pad stops where the stroke ends. The ring follows the middle's chain.

    Args:
        user: the operator.
        site_palm: where the pen's axis passes, palm frame [m] (3,); it runs along the palm's y.
        command_maps: per glove chain, the hand's joint targets for a glove posture θ1, θ2 (an
            emulated user's own sensors and calibration); θ3 = ⅔ θ2 straight through when None.

    Returns:
        The postures.
    """
    site = np.asarray(site_palm, dtype=float)
    maps = command_maps or (scripted_dip,) * 3
    seeds = np.deg2rad(TRIPOD_SEED_DEG)
    contact_m = PEN_RADIUS_M + PAD_RADIUS_M
    approach, touch, grip, ramps, slid = [], [], [], [], []
    for k, unit in enumerate(UNITS):
        lead, angle = unit[0], float(GRIP_ANGLES_RAD[k])
        start = _fit_unit(unit, user, site, contact_m - SQUEEZE_M[k], seeds[k], angle)

        def press(
            at_rad: float,
            force_n: float,
            t_s: float,
            push_n: float = 0.0,
            guess: FloatArray = start,
            lead: Finger = lead,
            k: int = k,
        ) -> FloatArray:
            glove = pressing_posture(
                lead,
                user,
                site,
                PEN_RADIUS_M,
                at_rad,
                force_n,
                guess,
                tangential_n=push_n,
                integral_share=_integral_share(t_s),
                command_map=maps[k],
            ).glove_rad
            return _row(glove)

        grip.append(press(angle, GRIP_FORCE_N, _T_SQUEEZE))
        touch.append(press(angle, TOUCH_FORCE_N, _T_TOUCH))
        approach.append(_row(_backed_off(lead, user, site, touch[k], grip[k], maps[k])))
        t0 = _stroke_start_s(k)
        push = _STROKE_SIGN[k] * PUSH_MU * PEN_MU * GRIP_FORCE_N
        end_at = angle + _STROKE_SIGN[k] * STROKE_RAD
        ramp: list[FloatArray] = []
        for j, (at_s, w) in enumerate(_ramp(t0)):
            ramp.append(
                press(angle + w * (end_at - angle), GRIP_FORCE_N, at_s, push, ramp[-1] if j else grip[k])
            )
        ramps.append(ramp)
        slid.append(press(end_at, GRIP_FORCE_N, t0 + STROKE_S, 0.0, grip[k]))

    def held(k: int, row: FloatArray) -> FloatArray:
        out = np.array([slid[j] if j < k else grip[j] for j in range(3)])
        out[k] = row
        return out

    strokes = tuple(held(k, slid[k]) for k in range(3))
    pushes = tuple(tuple(held(k, row) for row in ramps[k]) for k in range(3))
    return PenPostures(np.array(approach), np.array(touch), np.array(grip), strokes, pushes)  # type: ignore[arg-type]


def _backed_off(
    lead: Finger,
    user: UserProfile,
    site: FloatArray,
    touch: FloatArray,
    grip: FloatArray,
    command_map: CommandMap,
) -> FloatArray:
    """The approach: the squeeze from grip to touch carried on until the pad is :data:`APPROACH_GAP_M` off.

    Closing from it, the finger comes in along the line its press follows, so the pad lands
    where it is to press and only its force grows there (from a gap along the normal, it
    would land off that place and slide onto it).
    """
    away = PEN_RADIUS_M + PAD_RADIUS_M + APPROACH_GAP_M
    back = touch[:2] - grip[:2]

    def gap(k: float) -> float:
        d = pad_centre_palm(lead, user, command_map(touch[:2] + k * back)) - site
        return float(np.hypot(d[0], d[2])) - away

    k = float(brentq(gap, 0.0, 20.0))
    return touch[:2] + k * back


def _row(glove_rad: FloatArray) -> FloatArray:
    """A glove chain's posture row θ1, θ2, θ3 = ⅔ θ2 (the emulator's DIP habit replaces θ3 where it is on)."""
    return np.array([glove_rad[0], glove_rad[1], DIP_PIP_COUPLING * glove_rad[1]])


def _ramp(start_s: float) -> list[tuple[float, float]]:
    """A stroke's slide keyframes from ``start_s``: (time [s], share of the stroke's angle [-]), even.

    Each blend between keyframes is a cosine; short ones, which the glove filter smooths, make
    the slide go at an even speed from ``STICK_S`` to ``STROKE_S − STOP_S`` (the script's α).
    """
    t0, t1 = start_s + STICK_S, start_s + STROKE_S - STOP_S
    return [(t0 + (t1 - t0) * j / RAMP_STEPS, j / RAMP_STEPS) for j in range(RAMP_STEPS + 1)]


def _integral_share(t_s: float) -> float:
    """How far the servo's integral has grown towards the press's torque at ``t_s`` [-] (ki/kp per s)."""
    return max(0.0, (t_s - _T_TOUCH) * ServoConfig().ki / ServoGains().kp)


def _task(hand: HandModel, command_maps: tuple[CommandMap, ...] | None = None) -> Task:
    """The pen task for a user's hand; ``command_maps`` (:func:`pen_postures`): a user who sees their hand."""
    if hand.user is None:
        raise ConfigError("the pen script needs the operator's own hand (a human hand model)")
    p = pen_postures(hand.user, hand.grasp_site_palm, command_maps)
    open_ = np.deg2rad(HUMAN_OPEN_DEG)
    times = [0.0, _T_OPEN, _T_APPROACH, _T_TOUCH, _T_SQUEEZE]
    postures = [open_, open_, p.approach, p.touch, p.grip]
    held = p.grip
    for k, (stroke, ramp) in enumerate(zip(p.strokes, p.pushes, strict=True)):
        start = _stroke_start_s(k)
        times += [start, *(at_s for at_s, _ in _ramp(start)), start + STROKE_S]
        postures += [held, *ramp, stroke]
        held = stroke
    times.append(_stroke_start_s(len(UNITS) - 1) + STROKE_S + HOLD_S)
    postures.append(held)
    return Task(
        "pen",
        "pen",
        None,
        # The user's own DIP habit where the maps are the user's; else θ3 = ⅔ θ2, as the presses are fitted.
        Motion(np.array(times), np.stack(postures), natural_dip=command_maps is not None),
        "close on a 1-cm pen on its support, then slide index, others and thumb around it in turn",
    )


def _user_task(hand: HandModel, user: EmulatedUser, calibration: GloveCalibration) -> Task:
    """The pen task as an emulated user performs it who watches their hand (through their calibration)."""
    return _task(hand, user_command_maps(user, calibration))


def _expected(hand: HandModel) -> tuple[ExpectedPhase, ...]:
    del hand
    fingers = ("index", "middle", "ring", "thumb")
    fixed = dict.fromkeys(fingers, ContactState.FIXED)
    # The pads cross the surface on the fast close's cosine blend.
    crossed = APPROACH_GAP_M / (APPROACH_GAP_M + TOUCH_M)
    touch_s = _T_APPROACH + (_T_TOUCH - _T_APPROACH) * float(np.arccos(1.0 - 2.0 * crossed) / np.pi)
    out = [ExpectedPhase(0.0, {}), ExpectedPhase(touch_s, fixed)]
    for k, unit in enumerate(UNITS):
        names = {f.label for f in unit}
        states = {f: ContactState.SLIDING if f in names else ContactState.FIXED for f in fingers}
        start = _stroke_start_s(k)
        out += [ExpectedPhase(start + STICK_S, states), ExpectedPhase(start + STROKE_S - STOP_S, fixed)]
    return tuple(out)


@starter_script
def pen() -> StarterScript:
    """Squeeze the pen, then slide index, others and thumb around it one after another."""
    return StarterScript(
        "pen",
        _task,
        _expected,
        {"task": "pen"},
        pen_spec,
        user_task=_user_task,
        take_filter_hz=TAKE_FILTER_HZ,
    )
