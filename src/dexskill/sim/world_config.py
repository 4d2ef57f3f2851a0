"""The world's configuration: :class:`WorldConfig`, and where the object starts in the hand.

:class:`WorldConfig` holds everything about the world that is not the object: the
control period, the scene, the servo, the pad layer and whether the per-period work
runs compiled. :data:`GRASP_SITE_PALM` and :data:`AXIS_ACROSS_FINGERS` are the
object's default pose, :data:`MAX_OBJECT_WIDTH_M` the widest object the hand takes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dexskill.core.errors import ConfigError
from dexskill.hands.hand_model import ALLEGRO, ALLEGRO_GRASP_SITE_PALM, HandModel
from dexskill.hands.servo import ServoConfig
from dexskill.sim.scene import SceneOptions
from dexskill.sim.tactile_synthesis import PadModel

GRASP_SITE_PALM = ALLEGRO_GRASP_SITE_PALM
"""Where the object's centre is put in the Allegro's palm frame [m] (:data:`ALLEGRO_GRASP_SITE_PALM`);
a human hand has its own (:attr:`HandModel.grasp_site_palm`)."""

AXIS_ACROSS_FINGERS = np.array([np.sqrt(0.5), -np.sqrt(0.5), 0.0, 0.0])
"""Object orientation (w, x, y, z) that lays its axis (local z) along the palm's y, across the fingers,
so that it turns about an axis parallel to the palm (seed 001 §III-A)."""

MAX_OBJECT_WIDTH_M = 0.09
"""Widest object the tripod opens around [m]."""


@dataclass(frozen=True)
class WorldConfig:
    """Everything about the world that is not the object.

    Attributes:
        control_period_s: the control period [s], a whole multiple of the physics timestep.
        scene: the MJCF scene's options (timestep, contact settings, gains).
        servo: the joint servo's integral and gravity compensation.
        pad: the tactile pad layer and its noise.
        hand: the hand in the world: the Allegro (the default) or a user's own
            (:func:`dexskill.hands.human_hand`).

    Raises:
        ConfigError: when ``control_period_s`` is not a whole multiple of the timestep.
    """

    control_period_s: float = 0.003
    scene: SceneOptions = field(default_factory=SceneOptions)
    servo: ServoConfig = field(default_factory=ServoConfig)
    pad: PadModel = field(default_factory=PadModel)
    hand: HandModel = ALLEGRO
    compiled: bool = True
    """Run the per-period work through :mod:`dexskill.sim.kernels`; False: the numpy reference."""

    def __post_init__(self) -> None:
        ratio = self.control_period_s / self.scene.timestep_s
        if not (self.control_period_s > 0 and ratio >= 1 and abs(ratio - round(ratio)) < 1e-9):
            raise ConfigError(
                f"control_period_s ({self.control_period_s}) must be a whole multiple of the physics "
                f"timestep ({self.scene.timestep_s})"
            )

    @property
    def substeps(self) -> int:
        """Physics steps per control period."""
        return round(self.control_period_s / self.scene.timestep_s)
