"""The world's configuration: :class:`WorldConfig`, and where the object starts in the hand.

:class:`WorldConfig` holds everything about the world that is not the object: the
control period, the scene, the servo, the pad layer and whether the per-period work
runs compiled. :data:`GRASP_SITE_PALM` and :data:`AXIS_ACROSS_FINGERS` are the
object's default pose, :data:`MAX_OBJECT_WIDTH_M` the widest object the hand takes (:func:`too_wide`).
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

MAX_OBJECT_WIDTH_M = 0.085
"""Widest object across its axis the tripod holds [m]: the thumb cannot reach round a wider one.

The one limit both `World` and the planner (`dexskill.planning.plan_grasp`) refuse by,
with the same words (:func:`too_wide`)."""


def too_wide(width_m: float) -> str | None:
    """Why an object this wide across its axis is refused, or None when the hand takes it.

    Args:
        width_m: the object's largest extent across its axis [m].

    Returns:
        "too large: … mm across its axis; the tripod holds up to 85 mm", or None.
    """
    if width_m <= MAX_OBJECT_WIDTH_M:
        return None
    return (
        f"too large: {width_m * 1000:.0f} mm across its axis; "
        f"the tripod holds up to {MAX_OBJECT_WIDTH_M * 1000:.0f} mm"
    )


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
