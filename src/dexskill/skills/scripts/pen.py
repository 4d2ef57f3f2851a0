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
from scipy.optimize import least_squares

from dexskill.core.errors import ConfigError
from dexskill.devices.glove_emulator import Motion
from dexskill.experiments.acquisition import Task
from dexskill.experiments.allegro_mapping import HUMAN_OPEN_DEG
from dexskill.hands import HandModel
from dexskill.hands.allegro import PAD_RADIUS_M, Finger
from dexskill.hands.human import DIP_PIP_COUPLING, UserProfile
from dexskill.hands.human_mjcf import GLOVE_CHAIN, TRIPOD_SEED_DEG, finger_base
from dexskill.sim.objects import ObjectSpec, Shape
from dexskill.skills.phases import ContactState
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
"""How far inside the pen's surface each unit's pads aim [m] (index, others, thumb): the thumb, which
presses weakest, deepest; the ring, 4 mm behind the middle on the same chain, presses hardest."""
APPROACH_GAP_M = 0.003
"""How far outside the surface the pads wait before the squeeze [m]: all close from the same gap."""
GRIP_ANGLES_RAD = np.deg2rad(np.array([35.0, 5.0, -15.0]))
"""Where index, middle (ring beside it) and thumb press, about the pen's axis from the palm's normal [rad]."""
STROKE_RAD = np.deg2rad(25.0)
"""How far each unit's pads slide around the pen's axis [rad] (about 4 mm of the pen's surface)."""

UNITS = ((Finger.INDEX,), (Finger.MIDDLE, Finger.RING), (Finger.THUMB,))
"""The glove's sliding units, in the order they slide: index, others (middle and ring), thumb."""
_STROKE_SIGN = (1.0, 1.0, -1.0)

TOUCH_M = 0.0005
"""How far inside the surface the fast close aims [m]; the slow squeeze presses on to :data:`SQUEEZE_M`."""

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
    """A user's postures on the pen [rad], each (3 chains, 3): index, others, thumb; θ1, θ2, θ3.

    Attributes:
        approach: every pad :data:`APPROACH_GAP_M` outside the pen's surface.
        touch: every pad :data:`TOUCH_M` inside it.
        grip: each unit's pads :data:`SQUEEZE_M` inside it.
        strokes: after unit k's stroke (k = 0, 1, 2), the earlier units' strokes kept.
    """

    approach: FloatArray
    touch: FloatArray
    grip: FloatArray
    strokes: tuple[FloatArray, FloatArray, FloatArray]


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


def pen_postures(user: UserProfile, site_palm: FloatArray) -> PenPostures:
    """Fit a user's approach, grip and stroke postures on the pen whose axis passes ``site_palm``.

    Args:
        user: the operator.
        site_palm: where the pen's axis passes, palm frame [m] (3,); it runs along the palm's y.

    Returns:
        The postures.
    """
    site = np.asarray(site_palm, dtype=float)
    seeds = np.deg2rad(TRIPOD_SEED_DEG)

    def posture(theta12: list[FloatArray]) -> FloatArray:
        return np.array([[t[0], t[1], DIP_PIP_COUPLING * t[1]] for t in theta12])

    contact_m = PEN_RADIUS_M + PAD_RADIUS_M
    grip12, approach12, touch12, slid12 = [], [], [], []
    for k, unit in enumerate(UNITS):
        angle = float(GRIP_ANGLES_RAD[k])
        grip12.append(_fit_unit(unit, user, site, contact_m - SQUEEZE_M[k], seeds[k], angle))
        approach12.append(_fit_unit(unit, user, site, contact_m + APPROACH_GAP_M, grip12[k], angle))
        touch12.append(_fit_unit(unit, user, site, contact_m - TOUCH_M, grip12[k], angle))
        slid = angle + _STROKE_SIGN[k] * STROKE_RAD
        slid12.append(_fit_unit(unit, user, site, contact_m - SQUEEZE_M[k], grip12[k], slid))
    strokes = tuple(posture([slid12[j] if j <= k else grip12[j] for j in range(3)]) for k in range(3))
    return PenPostures(posture(approach12), posture(touch12), posture(grip12), strokes)  # type: ignore[arg-type]


def _task(hand: HandModel) -> Task:
    """The pen task for a user's hand."""
    if hand.user is None:
        raise ConfigError("the pen script needs the operator's own hand (a human hand model)")
    p = pen_postures(hand.user, hand.grasp_site_palm)
    open_ = np.deg2rad(HUMAN_OPEN_DEG)
    times = [0.0, _T_OPEN, _T_APPROACH, _T_TOUCH, _T_SQUEEZE]
    postures = [open_, open_, p.approach, p.touch, p.grip]
    held = p.grip
    for k, stroke in enumerate(p.strokes):
        start = _stroke_start_s(k)
        times += [start, start + STROKE_S]
        postures += [held, stroke]
        held = stroke
    times.append(_stroke_start_s(len(UNITS) - 1) + STROKE_S + HOLD_S)
    postures.append(held)
    return Task(
        "pen",
        "pen",
        None,
        Motion(np.array(times), np.stack(postures)),
        "close on a 1-cm pen on its support, then slide index, others and thumb around it in turn",
    )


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
    return StarterScript("pen", _task, _expected, {"task": "pen"}, pen_spec)
