"""The MJCF of the virtual world: a hand (the Allegro or a user's own), one object, gravity, a floor.

:func:`scene_mjcf` writes the scene, :class:`SceneOptions` holds its settings (timestep,
contact parameters, gains) and :class:`SceneIds` the MuJoCo ids the world reads. The
palm frame is the world frame, the palm facing up; the object is a free body held by a
weld until :meth:`World.release_object`. The world guide gives the contact settings
and why.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from dexskill.core.errors import ConfigError
from dexskill.hands.allegro import FINGERS
from dexskill.hands.allegro_mjcf import HAND_CONAFFINITY, HAND_CONTYPE, ServoGains, mjcf_numbers
from dexskill.hands.hand_model import ALLEGRO, HandModel
from dexskill.sim.object_geometry import ObjectGeometry
from dexskill.sim.objects import ObjectSpec

OBJECT_CONTYPE = HAND_CONAFFINITY
OBJECT_CONAFFINITY = HAND_CONTYPE
PAD_CONTACT_SLOTS = 12
"""Contacts each pad's ``contact`` sensor reports (a pad meets a few convex pieces, a few points each)."""
FLOOR_X_M = -0.25
"""Height of the floor below the palm (along −x) [m]; an object that reaches it has been dropped."""


@dataclass(frozen=True)
class SceneOptions:
    """Physics options of the world."""

    timestep_s: float = 0.001
    noslip_iterations: int = 2
    impratio: float = 10.0
    gravity: tuple[float, float, float] = (-9.81, 0.0, 0.0)
    gains: ServoGains = field(default_factory=ServoGains)

    def __post_init__(self) -> None:
        if not (0 < self.timestep_s <= 0.005):
            raise ConfigError(f"timestep_s must lie in (0, 0.005] s, got {self.timestep_s}")
        if self.noslip_iterations < 0:
            raise ConfigError(f"noslip_iterations must be ≥ 0, got {self.noslip_iterations}")
        if len(self.gravity) != 3 or not np.all(np.isfinite(self.gravity)):
            raise ConfigError(f"gravity must be three finite numbers [m/s^2], got {self.gravity}")


def scene_mjcf(
    spec: ObjectSpec | None,
    geometry: ObjectGeometry | None,
    *,
    object_pos: np.ndarray,
    object_quat: np.ndarray,
    options: SceneOptions = SceneOptions(),
    gravity_compensation: bool = True,
    hand: HandModel = ALLEGRO,
) -> str:
    """The whole world as an MJCF string.

    Args:
        spec: the object; None for the hand alone.
        geometry: the object's geometry; None for the hand alone.
        object_pos: the object's starting position, palm frame [m] (3,).
        object_quat: its starting orientation (w, x, y, z) (4,).
        options: the physics options.
        gravity_compensation: MuJoCo cancels the hand links' weight through their actuators.
        hand: the hand (the Allegro, or a user's own hand); both use the same names.

    Returns:
        The MJCF document.
    """
    assets = ""
    object_xml = ""
    equality = ""
    sensors = ""
    if spec is not None and geometry is not None:
        assets = geometry.mjcf_assets("object")
        geoms = geometry.mjcf_geoms(
            "object",
            contype=str(OBJECT_CONTYPE),
            conaffinity=str(OBJECT_CONAFFINITY),
            condim="4",
            friction=f"{spec.friction:.9g} 0.005 0.0001",
            solref="0.004 1",
            solimp="0.95 0.99 0.001",
            # MuJoCo takes the larger friction of a pair; with priority the object's own counts,
            # so an object of μ 0.7 is slippery against the 1.0 rubber of the fingertips.
            priority="1",
            rgba="0.25 0.55 0.85 1",
        )
        object_xml = f"""
    <body name="object" pos="{mjcf_numbers(object_pos)}" quat="{mjcf_numbers(object_quat)}">
      <freejoint name="object_free"/>
      {geometry.mjcf_inertial(spec.mass_kg, spec.com_offset)}
      {geoms}
    </body>"""
        equality = """
  <equality>
    <weld name="object_hold" body1="object" solref="0.002 1" solimp="0.99 0.999 0.001"/>
  </equality>"""
        # Each pad's contacts with the object, computed by MuJoCo: the world's tactile synthesis
        # reads their forces and points from sensordata instead of walking the contact list.
        rows = "\n".join(
            f'    <contact name="{f.label}_pad_contacts" geom1="{f.label}_pad" body2="object" '
            f'num="{PAD_CONTACT_SLOTS}" data="found force pos" reduce="none"/>'
            for f in FINGERS
        )
        sensors = f"""
  <sensor>
{rows}
  </sensor>"""
    return f"""<mujoco model="dexskill_world">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{options.timestep_s:.9g}" integrator="implicitfast" cone="elliptic"
          impratio="{options.impratio:.9g}" noslip_iterations="{options.noslip_iterations}"
          gravity="{mjcf_numbers(options.gravity)}">
    <flag multiccd="enable"/>
  </option>
  <visual>
    <quality shadowsize="1024"/>
    <global offwidth="800" offheight="600"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.82 0.82" rgb2="0.7 0.7 0.7"
             width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
    {assets}
  </asset>
{hand.defaults_xml(options.gains)}
  <worldbody>
    <light name="key" pos="0.4 -0.3 0.6" dir="-0.5 0.4 -0.8" diffuse="0.6 0.6 0.6"/>
    <geom name="floor" type="plane" pos="{FLOOR_X_M} 0 0" zaxis="1 0 0" size="0.5 0.5 0.01" material="floor"
          contype="{OBJECT_CONAFFINITY}" conaffinity="{OBJECT_CONTYPE}"/>
{hand.body_xml(options.gains, gravity_compensation=gravity_compensation)}{object_xml}
  </worldbody>{equality}{sensors}
  <actuator>
{hand.actuators_xml()}
  </actuator>
</mujoco>
"""


@dataclass
class SceneIds:
    """MuJoCo ids of the named parts of a `scene_mjcf` model; -1 (or empty) for a world without object.

    Attributes:
        pad_geoms, pad_sites: the pads' geoms and sites, hand order. (4,)
        object_body: the object's body.
        object_geoms: the object's geoms. (pieces,)
        object_qpos, object_qvel: where the object's free joint starts in qpos (7) and qvel (6).
        hold_eq: the equality that holds the object (`dexskill.sim.object_hold`).
    """

    pad_geoms: np.ndarray
    pad_sites: np.ndarray
    object_body: int
    object_geoms: np.ndarray
    object_qpos: int
    object_qvel: int
    hold_eq: int
    finger_bodies: list[np.ndarray] = field(default_factory=list)

    @classmethod
    def lookup(cls, m: mujoco.MjModel, *, has_object: bool) -> SceneIds:
        """The ids in a model built from :func:`scene_mjcf`.

        Args:
            m: the model.
            has_object: False for the hand alone (the object's ids are then -1).

        Returns:
            The ids.
        """
        pad_geoms = np.array([m.geom(f"{f.label}_pad").id for f in FINGERS])
        pad_sites = np.array([m.site(f"{f.label}_pad").id for f in FINGERS])
        if not has_object:
            return cls(pad_geoms, pad_sites, -1, np.zeros(0, dtype=int), -1, -1, -1)
        body = m.body("object").id
        geoms = np.flatnonzero(m.geom_bodyid == body)
        jnt = m.joint("object_free").id
        return cls(
            pad_geoms,
            pad_sites,
            body,
            geoms,
            int(m.jnt_qposadr[jnt]),
            int(m.jnt_dofadr[jnt]),
            m.equality("object_hold").id,
        )
