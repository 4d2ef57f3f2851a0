"""Which hand the world holds: :class:`HandModel`, the Allegro (:data:`ALLEGRO`), the LEAP (:data:`LEAP`)
or a user's own hand.

A hand model is what the world needs of a hand besides the shared names and 16
joint slots: its MJCF (defaults, palm body, actuators), joint limits, home pose
and where an object is put. :func:`human_hand` builds the glove's human hand
(:mod:`dexskill.hands.human_mjcf`) for one user.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from enum import Enum

import numpy as np
from numpy.typing import NDArray

from dexskill.core.errors import ConfigError, SafetyStop
from dexskill.hands import allegro_mjcf, human_mjcf, leap, leap_mjcf
from dexskill.hands.allegro import HOME_POSE, LOWER_LIMITS, N_JOINTS, UPPER_LIMITS
from dexskill.hands.allegro_mjcf import ServoGains
from dexskill.hands.human import GLOVE_FINGERS, UserProfile

FloatArray = NDArray[np.float64]

ALLEGRO_GRASP_SITE_PALM = np.array([0.0859, 0.025, 0.0233])
"""Where the object's centre is put in the Allegro's palm frame [m]: between thumb, index and middle.

It is where a 32-mm-radius object rests on the thumb's tip in
:data:`dexskill.control.initial_grasp.TRIPOD_PRESHAPE`, centred between the
index and middle working planes.
"""


class HandKind(Enum):
    """The hands the world can hold."""

    ALLEGRO = "allegro"
    HUMAN = "human"
    LEAP = "leap"


@dataclass(frozen=True, eq=False)
class HandModel:
    """A hand for the world: its kind, limits [rad] (16,), home pose [rad] (16,) and object site [m] (3,).

    ``user`` is the operator whose hand it is and ``grasp_theta_rad`` (3, 3) the posture
    of their glove chains that closes the hand on an object at the site (both None for
    the robot hands). ``servo_gains`` is a hand's own servo, used instead of the scene's
    gains (None: the scene's, :attr:`dexskill.sim.SceneOptions.gains`).

    Raises:
        ConfigError: limits or pose of the wrong shape, a home pose outside the limits,
            or a human hand without a user.
    """

    kind: HandKind
    lower_limits: FloatArray
    upper_limits: FloatArray
    home_pose: FloatArray
    grasp_site_palm: FloatArray
    user: UserProfile | None = None
    grasp_theta_rad: FloatArray | None = None
    servo_gains: ServoGains | None = None

    def __post_init__(self) -> None:
        for name in ("lower_limits", "upper_limits", "home_pose"):
            if np.shape(getattr(self, name)) != (N_JOINTS,):
                raise ConfigError(f"hand {self.kind.value}: {name} must have shape (16,)")
        if np.any(self.home_pose < self.lower_limits) or np.any(self.home_pose > self.upper_limits):
            raise ConfigError(f"hand {self.kind.value}: home_pose lies outside the joint limits")
        if (self.kind is HandKind.HUMAN) != (self.user is not None):
            raise ConfigError("a human hand needs its user; the robot hands take none")

    @property
    def name(self) -> str:
        """``allegro``, ``leap`` or ``human``."""
        return self.kind.value

    def checked_command(self, q_target: FloatArray) -> FloatArray:
        """A joint command as floats, checked: the shape, finite, within the joint limits.

        Args:
            q_target: the command [rad] (16,).

        Returns:
            The command as a float array (a copy).

        Raises:
            SafetyStop: the wrong shape, not finite, or beyond a joint limit.
        """
        q = np.array(q_target, dtype=float)
        if q.shape != (N_JOINTS,):
            raise SafetyStop(f"joint command must have shape (16,), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise SafetyStop(f"joint command contains NaN or infinite values: {q}")
        lower, upper = self.lower_limits, self.upper_limits
        bad = np.flatnonzero((q < lower - 1e-9) | (q > upper + 1e-9))
        if bad.size:
            j = int(bad[0])
            raise SafetyStop(
                f"joint {j} command {q[j]:.4f} rad is outside its limits "
                f"[{lower[j]:.3f}, {upper[j]:.3f}] rad ({self.name} hand)"
            )
        return q

    def defaults_xml(self, gains: ServoGains) -> str:
        """The MJCF ``<default>`` classes of the hand.

        Args:
            gains: the scene's joint servo and damping parameters (a hand with its own
                ``servo_gains`` uses those instead).

        Returns:
            The ``<default>`` element.
        """
        gains = self.servo_gains if self.servo_gains is not None else gains
        if self.kind is HandKind.LEAP:
            return leap_mjcf.leap_defaults_xml(gains)
        if self.user is None:
            return allegro_mjcf.hand_defaults_xml(gains)
        return human_mjcf.human_defaults_xml(gains)

    def body_xml(self, gains: ServoGains, *, gravity_compensation: bool) -> str:
        """The palm body with the four fingers, for a ``<worldbody>``.

        Args:
            gains: the scene's joint servo and damping parameters (a hand with its own
                ``servo_gains`` uses those instead).
            gravity_compensation: MuJoCo cancels the links' weight through their actuators.

        Returns:
            The ``<body>`` element.
        """
        gains = self.servo_gains if self.servo_gains is not None else gains
        if self.kind is HandKind.LEAP:
            return leap_mjcf.leap_body_xml(gravity_compensation=gravity_compensation)
        if self.user is None:
            return allegro_mjcf.hand_body_xml(gains, gravity_compensation=gravity_compensation)
        return human_mjcf.human_body_xml(self.user, gravity_compensation=gravity_compensation)

    def actuators_xml(self) -> str:
        """The 16 position actuators, for an ``<actuator>`` section."""
        if self.kind is HandKind.LEAP:
            return allegro_mjcf.hand_actuators_xml(default_class="leap")
        if self.user is None:
            return allegro_mjcf.hand_actuators_xml()
        return allegro_mjcf.hand_actuators_xml(default_class="human")

    def episode_attrs(self) -> dict[str, str]:
        """What a recording's episode says of the hand: ``hand``, and ``hand_json`` for a user's hand.

        ``hand_json`` holds the user's name, hand length [m] and each glove chain's phalanges [m].
        """
        attrs = {"hand": self.name}
        if self.user is not None:
            attrs["hand_json"] = json.dumps(
                {
                    "user": self.user.name,
                    "hand_length_m": self.user.hand_length_m,
                    "phalanges_m": {f.value: self.user.chain(f).lengths_m.tolist() for f in GLOVE_FINGERS},
                }
            )
        return attrs


ALLEGRO = HandModel(HandKind.ALLEGRO, LOWER_LIMITS, UPPER_LIMITS, HOME_POSE, ALLEGRO_GRASP_SITE_PALM)
"""The right Allegro hand with WTS-FT tips, the world's default."""

LEAP = HandModel(
    HandKind.LEAP,
    leap.LOWER_LIMITS,
    leap.UPPER_LIMITS,
    leap.HOME_POSE,
    leap.GRASP_SITE_PALM,
    servo_gains=leap_mjcf.LEAP_GAINS,
)
"""The right LEAP Hand (:mod:`dexskill.hands.leap`) with the Allegro's WTS-FT pads on its tips; its
object site is that of its tripod on a 60-mm cylinder (:func:`dexskill.hands.leap.tripod`)."""


def human_hand(user: UserProfile) -> HandModel:
    """The glove's human hand of one operator (:mod:`dexskill.hands.human_mjcf`).

    Args:
        user: the operator: phalanges from the profile, the palm and the object site
            scaled with the hand length.

    Returns:
        The hand model; its home pose is every joint at 0 (the flat hand), its object
        site and grasp posture those of the user's tripod on a 60-mm cylinder
        (:func:`dexskill.hands.human_mjcf.tripod`).
    """
    lower, upper = human_mjcf.joint_limits()
    grip = human_mjcf.tripod(user)
    return HandModel(
        HandKind.HUMAN,
        lower,
        upper,
        np.zeros(N_JOINTS),
        grip.site_palm,
        user=user,
        grasp_theta_rad=grip.theta_rad,
    )
