"""What skill extraction reads from a demonstration, whichever hand or source made it.

A :class:`Demonstration` holds, per sample, the object's pose, each fingertip's true contact
(point, inward normal, normal force) and the pose of the fingertip itself, all in the world
frame, and what else the object rests on (the palm, the world's floor) with its depth.
:func:`demonstration_from_episode` builds one from a recorded world episode, replaying
the recorded joints through the episode's own MuJoCo scene for the fingertip poses and the
rest contacts (a recording holds only the pads' forces, so a rest contact is found by its
geometry: where the palm's collision geoms overlap the object's).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from dexskill.core.errors import ConfigError, StoreError
from dexskill.hands import ALLEGRO, LEAP, HandModel, human_hand
from dexskill.hands.allegro import FINGERS, N_JOINTS
from dexskill.hands.human import UserProfile
from dexskill.sim import World, WorldConfig
from dexskill.sim.recording_reader import Episode, load_episode
from dexskill.skills.phases import RestSource

FloatArray = NDArray[np.float64]

DEFAULT_MU = 0.5
"""The friction estimate of a demonstration that does not say its object's [-]."""


@dataclass(frozen=True, eq=False)
class Demonstration:
    """One demonstration's samples, world frame; p fingertips, n samples.

    Attributes:
        t_s: sample times [s] (n,).
        object_pos_world: the object frame's origin [m] (n, 3).
        object_quat_world: its orientation, w x y z (n, 4).
        fingers: the fingertips' names (p,).
        points_world: each fingertip's force-weighted contact point [m] (n, p, 3); NaN when free.
        normals_world: the inward unit normal there (n, p, 3); NaN when free.
        normal_force_n: each fingertip's normal force [N] (n, p).
        T_world_tip: each fingertip's pose, a frame fixed in the fingertip (n, p, 4, 4).
        mass_kg: the object's mass, None where unknown.
        com_obj: its centre of mass, object frame [m] (3,).
        inertia_obj: its inertia about the centre of mass, object axes [kg m²] (3, 3).
        mu: the object's friction coefficient, None where unknown.
        gravity_world: gravity [m/s²] (3,).
        provenance: where the demonstration came from.
        rest_sources: what else the object may rest on (r,): the palm, the world's support.
        rest_points_world: each rest contact's depth-weighted point [m] (n, r, 3); NaN when free.
        rest_normals_world: the unit normal there, into the object (n, r, 3); NaN when free.
        rest_depth_m: the deepest overlap of the two bodies' geoms [m] (n, r); 0 when free,
            ``inf`` where the object's hold (a constraint, not a contact) carries it.
        T_world_rest: the resting body's pose (n, r, 4, 4); the identity for the world's.
    """

    t_s: FloatArray
    object_pos_world: FloatArray
    object_quat_world: FloatArray
    fingers: tuple[str, ...]
    points_world: FloatArray
    normals_world: FloatArray
    normal_force_n: FloatArray
    T_world_tip: FloatArray
    mass_kg: float | None = None
    com_obj: FloatArray = field(default_factory=lambda: np.zeros(3))
    inertia_obj: FloatArray = field(default_factory=lambda: np.zeros((3, 3)))
    mu: float | None = None
    gravity_world: FloatArray = field(default_factory=lambda: np.array([-9.81, 0.0, 0.0]))
    provenance: dict[str, Any] = field(default_factory=dict)
    rest_sources: tuple[RestSource, ...] = ()
    rest_points_world: FloatArray | None = None
    rest_normals_world: FloatArray | None = None
    rest_depth_m: FloatArray | None = None
    T_world_rest: FloatArray | None = None

    def __post_init__(self) -> None:
        n, p = self.t_s.shape[0], len(self.fingers)
        r = len(self.rest_sources)
        # A demonstration that names no rest contacts holds empty arrays for them.
        empty: tuple[tuple[str, tuple[int, ...], float], ...] = (
            ("rest_points_world", (n, r, 3), np.nan),
            ("rest_normals_world", (n, r, 3), np.nan),
            ("rest_depth_m", (n, r), 0.0),
        )
        for key, rest_shape, fill in empty:
            if getattr(self, key) is None:
                object.__setattr__(self, key, np.full(rest_shape, fill))
        if self.T_world_rest is None:
            object.__setattr__(self, "T_world_rest", np.broadcast_to(np.eye(4), (n, r, 4, 4)).copy())
        expected: dict[str, tuple[int, ...]] = {
            "object_pos_world": (n, 3),
            "object_quat_world": (n, 4),
            "points_world": (n, p, 3),
            "normals_world": (n, p, 3),
            "normal_force_n": (n, p),
            "T_world_tip": (n, p, 4, 4),
            "rest_points_world": (n, r, 3),
            "rest_normals_world": (n, r, 3),
            "rest_depth_m": (n, r),
            "T_world_rest": (n, r, 4, 4),
        }
        for name, shape in expected.items():
            if np.shape(getattr(self, name)) != shape:
                raise ConfigError(
                    f"demonstration {name}: expected shape {shape}, got {np.shape(getattr(self, name))}"
                )


def demonstration_from_episode(path: str | Path, episode: str | None = None) -> Demonstration:
    """A recorded world episode as a demonstration.

    Args:
        path: the recording (HDF5).
        episode: the episode's name; the file's only or last episode when None.

    Returns:
        The demonstration, with the object's mass properties from the episode's own scene.

    Raises:
        StoreError: the file or episode cannot be read, or lacks what extraction needs
            (the object's pose and description, the true contacts); the message names it.
    """
    ep = load_episode(path, episode)
    where = f"{path}: episode {ep.name!r}"
    missing = _missing(ep)
    if missing:
        raise StoreError(f"{where}: cannot extract a skill: {missing}")
    spec = ep.object_spec()
    if spec is None:
        raise StoreError(f"{where}: cannot extract a skill: the episode names no object")
    world = World(spec, config=WorldConfig(hand=episode_hand(ep.attrs, where)))
    model, data = world.model, world.data
    body = model.body("object").id
    joint = model.body_jntadr[body]
    qadr = model.jnt_qposadr[joint]
    sites = [model.site(f"{f.label}_pad").id for f in FINGERS]
    n = ep.n_steps
    T = np.zeros((n, len(sites), 4, 4))
    T[..., 3, 3] = 1.0
    rests = _RestGeoms(model, body)
    r = len(REST_SOURCES)
    rest_points = np.full((n, r, 3), np.nan)
    rest_normals = np.full((n, r, 3), np.nan)
    rest_depth = np.zeros((n, r))
    T_rest = np.broadcast_to(np.eye(4), (n, r, 4, 4)).copy()
    palm = model.body("palm").id
    for i in range(n):
        data.qpos[:N_JOINTS] = ep.q[i]
        data.qpos[qadr : qadr + 3] = ep.object_pos[i]
        data.qpos[qadr + 3 : qadr + 7] = ep.object_quat[i]
        mujoco.mj_kinematics(model, data)
        T[i, :, :3, :3] = data.site_xmat[sites].reshape(-1, 3, 3)
        T[i, :, :3, 3] = data.site_xpos[sites]
        mujoco.mj_collision(model, data)
        rests.read(data, rest_points[i], rest_normals[i], rest_depth[i])
        T_rest[i, 0, :3, :3] = data.xmat[palm].reshape(3, 3)
        T_rest[i, 0, :3, 3] = data.xpos[palm]
    _add_held_support(ep, world, rest_points, rest_normals, rest_depth)
    R_body_inertial = np.zeros(9)
    mujoco.mju_quat2Mat(R_body_inertial, model.body_iquat[body])
    R = R_body_inertial.reshape(3, 3)
    attrs = ep.attrs
    mu = attrs.get("mu")
    return Demonstration(
        t_s=np.asarray(ep.t_s, dtype=np.float64),
        object_pos_world=np.asarray(ep.object_pos, dtype=np.float64),
        object_quat_world=np.asarray(ep.object_quat, dtype=np.float64),
        fingers=tuple(f.label for f in FINGERS),
        points_world=np.asarray(ep.truth_point_world, dtype=np.float64),
        normals_world=np.asarray(ep.truth_normal_world, dtype=np.float64),
        normal_force_n=np.asarray(ep.truth_force_n, dtype=np.float64),
        T_world_tip=T,
        mass_kg=float(model.body_mass[body]),
        com_obj=np.array(model.body_ipos[body], dtype=np.float64),
        inertia_obj=R @ np.diag(model.body_inertia[body]) @ R.T,
        mu=float(mu) if mu is not None else spec.friction,
        gravity_world=np.array(model.opt.gravity, dtype=np.float64),
        provenance={
            "recording": str(Path(path).name),
            "episode": ep.name,
            "object": spec.name,
            "hand": str(attrs.get("hand", "allegro")),
            "user": str(attrs.get("user", "")),
            "calibration": str(attrs.get("calibration_version", "")),
            "object_start_palm": [*map(float, ep.object_pos[0]), *map(float, ep.object_quat[0])],
            **({"hand_json": str(attrs["hand_json"])} if "hand_json" in attrs else {}),
            **({"object_toml": str(attrs["object_toml"])} if "object_toml" in attrs else {}),
        },
        rest_sources=REST_SOURCES,
        rest_points_world=rest_points,
        rest_normals_world=rest_normals,
        rest_depth_m=rest_depth,
        T_world_rest=T_rest,
    )


REST_SOURCES: tuple[RestSource, ...] = (RestSource.PALM, RestSource.SUPPORT)
"""The rest contacts a replayed episode reports, in this order: the palm, the world's floor."""


def _add_held_support(
    ep: Episode, world: World, points: FloatArray, normals: FloatArray, depth: FloatArray
) -> None:
    """The support's rows where the episode says its hold carries the object (n, r, ·), in place.

    The hold is a weld, which carries any wrench; the skill takes it as what it stands for,
    a support the object lies on: a contact at the object's lowest point along gravity,
    its normal against gravity. An episode that does not say (``support_held`` absent)
    adds nothing.
    """
    attrs = ep.attrs
    if not attrs.get("support_held") or world.geometry is None:
        return
    t = np.asarray(ep.t_s, dtype=float) - float(ep.t_s[0])
    release = attrs.get("support_release_s")
    ramp = float(attrs.get("support_release_ramp_s", 0.0))
    again = attrs.get("support_hold_again_s")
    # Softening, the weld still carries load: it holds until the ramp ends.
    held = np.ones(len(t), dtype=bool) if release is None else t < float(release) + ramp
    if again is not None:
        held |= t >= float(again)
    if not held.any():
        return
    gravity = np.array(world.model.opt.gravity, dtype=float)
    down_world = gravity / np.linalg.norm(gravity)
    R = Rotation.from_quat(np.asarray(ep.object_quat, dtype=float)[held], scalar_first=True)
    down = R.inv().apply(down_world)
    entry = world.geometry.ray_distance(down, -down)
    p_obj = down * (1.0 - entry[:, None])
    column = REST_SOURCES.index(RestSource.SUPPORT)
    points[held, column] = R.apply(p_obj) + np.asarray(ep.object_pos, dtype=float)[held]
    normals[held, column] = -down_world
    depth[held, column] = np.inf


class _RestGeoms:
    """Which geoms make each rest contact with the object: the palm body's, the world body's.

    The object's hold weld is not among them: it is a constraint, not a contact, and a
    recording does not say how much of the load it took.
    """

    def __init__(self, model: mujoco.MjModel, object_body: int) -> None:
        bodies = model.geom_bodyid
        self._object = bodies == object_body
        source = np.full(model.ngeom, -1, dtype=np.intp)
        source[bodies == model.body("palm").id] = 0
        source[bodies == 0] = 1
        self._source = source

    def read(self, data: mujoco.MjData, points: FloatArray, normals: FloatArray, depth: FloatArray) -> None:
        """This sample's rest contacts, after ``mj_collision``, into the (r, 3), (r, 3), (r,) rows."""
        ncon = data.ncon
        if ncon == 0:
            return
        con = data.contact
        geom = con.geom[:ncon]
        on_object = self._object[geom]
        other = np.where(on_object[:, 0], geom[:, 1], geom[:, 0])
        src = np.where(on_object[:, 0] ^ on_object[:, 1], self._source[other], -1)
        overlap = np.maximum(-con.dist[:ncon], 0.0)
        # The frame's normal points from geom 0 to geom 1; into the object is towards its side.
        sign = np.where(on_object[:, 1], 1.0, -1.0)
        for j in range(len(REST_SOURCES)):
            hit = np.flatnonzero((src == j) & (overlap > 0))
            if hit.size == 0:
                continue
            w = overlap[hit]
            points[j] = w @ con.pos[hit] / w.sum()
            nrm = (w * sign[hit]) @ con.frame[hit, :3]
            normals[j] = nrm / np.linalg.norm(nrm)
            depth[j] = float(w.max())


def episode_hand(attrs: dict[str, Any], where: str) -> HandModel:
    """The hand an episode was recorded with, from its ``hand`` and ``hand_json`` attributes.

    Args:
        attrs: the episode's attributes.
        where: the episode, for messages.

    Returns:
        The Allegro (also for episodes that do not say), or the user's own hand.

    Raises:
        StoreError: an unknown hand, or a human hand whose ``hand_json`` is damaged.
    """
    kind = str(attrs.get("hand", "allegro"))
    if kind == "allegro":
        return ALLEGRO
    if kind == "leap":
        return LEAP
    if kind != "human":
        raise StoreError(f"{where}: unknown hand {kind!r} (known: allegro, leap, human)")
    try:
        table = json.loads(str(attrs["hand_json"]))
        fingers = {
            "fingers": {finger: {"phalanges_m": lengths} for finger, lengths in table["phalanges_m"].items()}
        }
        user = UserProfile.from_dict(
            {"name": table["user"], "hand_length_m": table["hand_length_m"], **fingers}, where=where
        )
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise StoreError(f"{where}: the human hand's attribute hand_json is damaged ({exc})") from None
    return human_hand(user)


def _missing(ep: Episode) -> str:
    """What the episode lacks for extraction, as a phrase; empty when nothing."""
    lacks = []
    if ep.n_steps < 2:
        lacks.append(f"it holds {ep.n_steps} step(s), at least 2 are needed")
    if "object" not in ep.attrs and "object_toml" not in ep.attrs:
        return "; ".join([*lacks, "no object pose: the world held no object (a free-motion episode)"])
    pos = np.asarray(ep.object_pos)
    if pos.size == 0 or not np.all(np.isfinite(pos)):
        lacks.append("no object pose")
    if not ep.has_truth_contacts:
        lacks.append("no recorded contacts (its true contact fields are absent: recorded before recording/2)")
    if "object_toml" not in ep.attrs:
        lacks.append("no object description (attribute 'object_toml')")
    try:
        if not lacks and ep.object_spec() is None:
            lacks.append("no object description")
    except (ConfigError, StoreError) as exc:
        lacks.append(f"its object description is damaged ({exc})")
    return "; ".join(lacks)
