"""The 3-D scene on the page: the world's geoms, contact forces, tactile maps, virtual contacts.

:class:`SceneView` adds one mesh per geom of the world's model under its body's
frame once, then moves the bodies, redraws the arrows, recolours the pads and
moves P_I, P_M, P_T and their working planes (togglable) for every
:class:`~dexskill.viewer.snapshot.Snapshot`. The palm frame is the world frame
with gravity along −x, so the page's up is +x. The page is lit by viser's
default lights without shadows, and a hemisphere and an ambient light instead of
an environment map: a browser without a GPU renders a frame in a third of the CPU.
"""

from __future__ import annotations

import mujoco
import numpy as np
import viser
import viser.transforms as vtf

from dexskill.control.force_regulation import REGULATED_FINGERS
from dexskill.devices.tactile import COLUMNS, NEWTONS_PER_COUNT, ROWS, TEXEL_PITCH_M, texel_centres_pad
from dexskill.hands.allegro import FINGERS
from dexskill.sim.scene import FLOOR_X_M
from dexskill.sim.tactile_maps import force_colours
from dexskill.sim.world_config import GRASP_SITE_PALM
from dexskill.viewer.model_geoms import geom_meshes
from dexskill.viewer.snapshot import Snapshot
from dexskill.viewer.virtual_contacts import VirtualContacts

ARROW_M_PER_N = 0.005
"""Length of a contact force arrow per newton [m/N]: 5 mm per N."""
CAMERA_OFFSET_M = np.array([0.16, 0.2, 0.14])
"""The page's first camera, from the grasp site [m], world frame: above the palm, to its side."""
PLANE_HALF_M = 0.03
"""Half the side of the square drawn of each working plane, centred under its finger's P_i [m]."""
VIRTUAL_POINT_M = 0.012
"""The size of a drawn P_i [m]: it lies at the pad's centre, so it must stand out of the fingertip."""
VIRTUAL_COLOURS = ((240, 180, 0), (200, 60, 220), (40, 200, 90))
"""P_I, P_M, P_T and their planes: amber, violet, green."""
HEMISPHERE_INTENSITY = 3.0
"""The hemisphere light, white from above, grey from below [-]."""
AMBIENT_INTENSITY = 8.0
"""With the hemisphere light, what stands in for viser's environment map [-]: the dark links stay grey."""
_PAD_LIFT_M = 0.0008  # the map floats just outside the pad's surface, so it is not hidden in it


def _rgb(rgba: np.ndarray) -> tuple[int, int, int]:
    r, g, b = (round(255 * float(c)) for c in rgba[:3])
    return r, g, b


class SceneView:
    """The world drawn in a viser scene, moved by snapshots.

    Args:
        server: the viser server (its scene is shared by every client).
        model: the world's model; its geoms are drawn.
        allegro: its hand is the Allegro: without a controller's own, the P_i and planes
            drawn are those of its commanded joints (none are drawn for another hand).
        min_move_m: a body or the pads moved by no more than this since last sent are not sent
            again [m]; 0 sends every change.
        min_turn_rad: nor a body turned by no more than this [rad].
    """

    def __init__(
        self,
        server: viser.ViserServer,
        model: mujoco.MjModel,
        *,
        allegro: bool = True,
        min_move_m: float = 0.0,
        min_turn_rad: float = 0.0,
    ) -> None:
        self._server = server
        self.min_move_m = min_move_m
        self.min_turn_rad = min_turn_rad
        scene = server.scene
        scene.set_up_direction("+x")
        # Shadow maps and image-based lighting cost a software-WebGL page 3x the CPU a frame:
        # the default lights without shadows, and a hemisphere and an ambient light for the map.
        scene.configure_default_lights(enabled=True, cast_shadow=False)
        scene.configure_environment_map(None)
        scene.add_light_hemisphere(
            "/light", sky_color=(255, 255, 255), ground_color=(160, 160, 170), intensity=HEMISPHERE_INTENSITY
        )
        scene.add_light_ambient("/light_ambient", intensity=AMBIENT_INTENSITY)
        # A 3/4 view from above the palm, the hand filling the page.
        look_at = np.array(GRASP_SITE_PALM, dtype=float)
        server.initial_camera.look_at = tuple(look_at)
        server.initial_camera.position = tuple(look_at + CAMERA_OFFSET_M)
        server.initial_camera.up = (1.0, 0.0, 0.0)
        scene.add_grid(
            "/floor",
            width=0.6,
            height=0.6,
            plane="yz",
            cell_size=0.02,
            section_size=0.1,
            position=(FLOOR_X_M, 0, 0),
        )
        self._bodies: dict[int, viser.FrameHandle] = {}
        self.set_model(model, allegro=allegro)
        # The pads' texels as one cloud of squares, recoloured each frame: no image to encode.
        self._texels_pad = texel_centres_pad().reshape(-1, 3) + np.array([0.0, 0.0, _PAD_LIFT_M])
        self._texels = scene.add_point_cloud(
            "/pads/texels",
            points=np.zeros((len(FINGERS) * ROWS * COLUMNS, 3), np.float32),
            colors=np.zeros((len(FINGERS) * ROWS * COLUMNS, 3), np.uint8),
            point_size=0.9 * TEXEL_PITCH_M,
            point_shape="square",
        )
        self._arrows: viser.ArrowsHandle | None = None
        self.show_arrows = True
        self.show_sensed = True
        self._sensed: viser.PointCloudHandle | None = None
        with server.gui.add_folder("Scene"):
            self.points_toggle = server.gui.add_checkbox("virtual contacts P_i", initial_value=True)
            self.planes_toggle = server.gui.add_checkbox("working planes", initial_value=True)
        self._virtual_points = scene.add_point_cloud(
            "/virtual/points",
            points=np.zeros((len(REGULATED_FINGERS), 3), np.float32),
            colors=np.array(VIRTUAL_COLOURS, np.uint8),
            point_size=VIRTUAL_POINT_M,
            point_shape="circle",
        )
        h = PLANE_HALF_M
        square = np.array([[-h, 0, -h], [h, 0, -h], [h, 0, h], [-h, 0, h]], np.float32)
        self._planes: list[viser.FrameHandle] = []
        for finger, colour in zip(REGULATED_FINGERS, VIRTUAL_COLOURS, strict=True):
            frame = scene.add_frame(f"/virtual/plane_{finger.label}", show_axes=False)
            scene.add_mesh_simple(
                f"{frame.name}/square",
                vertices=square,
                faces=np.array([[0, 1, 2], [0, 2, 3], [0, 2, 1], [0, 3, 2]]),
                color=colour,
                opacity=0.35,
            )
            self._planes.append(frame)
        self.points_toggle.on_update(lambda _e: self._set_visible())
        self.planes_toggle.on_update(lambda _e: self._set_visible())
        self.virtual_shown: VirtualContacts | None = None
        """The virtual contacts drawn last."""

    def set_model(self, model: mujoco.MjModel, *, allegro: bool = True) -> None:
        """Draw another world's geoms instead of those drawn (a session's next demonstration).

        Args:
            model: the world's model; its geoms are drawn.
            allegro: its hand is the Allegro (whose commanded joints give P_i).
        """
        scene = self._server.scene
        for frame in self._bodies.values():
            frame.remove()
        self._bodies = {}
        self._sent_pos = np.full((model.nbody, 3), np.nan)
        self._sent_quat = np.full((model.nbody, 4), np.nan)
        self._sent_pads: np.ndarray | None = None
        self._sent_counts: np.ndarray | None = None
        for geom in geom_meshes(model):
            if geom.body not in self._bodies:
                self._bodies[geom.body] = scene.add_frame(
                    f"/world/{model.body(geom.body).name or geom.body}", show_axes=False
                )
            body = self._bodies[geom.body]
            scene.add_mesh_simple(
                f"{body.name}/{geom.name}",
                vertices=geom.vertices_body,
                faces=geom.faces,
                color=_rgb(geom.rgba),
                opacity=float(geom.rgba[3]) if geom.rgba[3] < 1.0 else None,
            )
        self.model = model
        """The model whose geoms are drawn."""
        self.allegro = allegro
        """The model's hand is the Allegro: its commanded joints give P_i when no controller does."""

    def _set_visible(self) -> None:
        shown = self.virtual_shown is not None
        self._virtual_points.visible = shown and bool(self.points_toggle.value)
        for frame in self._planes:
            frame.visible = shown and bool(self.planes_toggle.value)

    def plane_pose(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Where the square of finger ``k``'s working plane is drawn: (centre [m], w x y z), world frame.

        Args:
            k: index, middle or thumb: 0, 1 or 2.

        Returns:
            Its centre (3,) and orientation (4,).
        """
        return np.array(self._planes[k].position), np.array(self._planes[k].wxyz)

    @property
    def virtual_points_drawn(self) -> np.ndarray:
        """The P_i drawn now [m], world frame, (3, 3)."""
        return np.array(self._virtual_points.points, dtype=float)

    @property
    def body_names(self) -> tuple[str, ...]:
        """The scene names of the body frames drawn, in body order."""
        return tuple(handle.name for _, handle in sorted(self._bodies.items()))

    def body_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Where a drawn body is now: (position [m], w x y z), world frame.

        Args:
            name: a scene name of :attr:`body_names`.

        Returns:
            Its position (3,) and orientation (4,).
        """
        handle = next(h for h in self._bodies.values() if h.name == name)
        return np.array(handle.position), np.array(handle.wxyz)

    def texel_points_world(self, snap: Snapshot) -> np.ndarray:
        """Every pad's texel centres, just outside its surface, world frame [m], (4·ROWS·COLUMNS, 3).

        Args:
            snap: the frame, for the pads' poses.

        Returns:
            The points, pad by pad, each pad row-major as its counts.
        """
        points = (
            np.einsum("pij,kj->pki", snap.pad_rot_world, self._texels_pad) + snap.pad_pos_world[:, None, :]
        )
        return points.reshape(-1, 3).astype(np.float32)

    def show(self, snap: Snapshot) -> None:
        """Move the bodies and redraw the contacts and maps of one frame.

        Args:
            snap: the frame.
        """
        step = snap.step
        if len(snap.xpos_world) != self.model.nbody:
            return  # a frame of the world before the one drawn now
        with self._server.atomic():
            for body in self._moved_bodies(snap):
                frame = self._bodies[body]
                frame.position = snap.xpos_world[body]
                frame.wxyz = snap.xquat_world[body]
            pads = np.concatenate([snap.pad_pos_world.ravel(), snap.pad_rot_world.ravel()])
            if self._sent_pads is None or np.abs(pads - self._sent_pads).max() > self.min_move_m:
                self._texels.points = self.texel_points_world(snap)
                self._sent_pads = pads
            counts = step.tactile_counts
            if self._sent_counts is None or not np.array_equal(counts, self._sent_counts):
                self._texels.colors = force_colours(
                    counts.reshape(len(FINGERS), -1).astype(float) * NEWTONS_PER_COUNT
                ).reshape(-1, 3)
                self._sent_counts = counts
            self._draw_arrows(step.truth_point_world, step.truth_normal_world, step.truth_force_n)
            self._draw_sensed(step.contact_point_palm)
            self._draw_virtual(snap)

    def _moved_bodies(self, snap: Snapshot) -> list[int]:
        """The drawn bodies moved or turned by more than the thresholds since last sent; marked sent."""
        ids = np.fromiter(self._bodies, int, len(self._bodies))
        moved = np.abs(snap.xpos_world[ids] - self._sent_pos[ids]).max(axis=1) > self.min_move_m
        # |Δq| ≈ half the angle turned, for small turns; q and −q are the same turn.
        dq = np.minimum(
            np.abs(snap.xquat_world[ids] - self._sent_quat[ids]).max(axis=1),
            np.abs(snap.xquat_world[ids] + self._sent_quat[ids]).max(axis=1),
        )
        moved |= ~(dq <= 0.5 * self.min_turn_rad) | ~np.isfinite(self._sent_pos[ids]).all(axis=1)
        sent = ids[moved]
        self._sent_pos[sent] = snap.xpos_world[sent]
        self._sent_quat[sent] = snap.xquat_world[sent]
        return [int(b) for b in sent]

    def _draw_virtual(self, snap: Snapshot) -> None:
        # Only the Allegro's commanded joints give P_i; another hand shows a controller's own or none.
        virtual = snap.virtual_contacts if snap.virtual is not None or self.allegro else None
        shown = virtual is not None and bool(np.isfinite(virtual.points_palm).all())
        self._virtual_points.visible = shown and bool(self.points_toggle.value)
        for frame in self._planes:
            frame.visible = shown and bool(self.planes_toggle.value)
        if virtual is None or not shown:
            self.virtual_shown = None
            return
        points = virtual.points_palm
        self._virtual_points.points = points.astype(np.float32)
        for frame, point, T in zip(self._planes, points, virtual.planes_palm, strict=True):
            R, origin = T[:3, :3], T[:3, 3]
            # The square lies in the plane, under the point: P_i projected along the plane's normal y.
            local = R.T @ (point - origin)
            frame.position = origin + R @ np.array([local[0], 0.0, local[2]])
            frame.wxyz = vtf.SO3.from_matrix(R).wxyz
        self.virtual_shown = virtual

    def _draw_arrows(self, points: np.ndarray, normals: np.ndarray, forces_n: np.ndarray) -> None:
        ok = np.isfinite(points).all(axis=1) & np.isfinite(normals).all(axis=1) & (forces_n > 0)
        if not (self.show_arrows and ok.any()):
            if self._arrows is not None:
                self._arrows.visible = False
            return
        # The arrow ends at the contact and points along the push, into the object.
        tips = points[ok]
        tails = tips - normals[ok] * (forces_n[ok, None] * ARROW_M_PER_N)
        segments = np.stack([tails, tips], axis=1).astype(np.float32)
        if self._arrows is None or self._arrows.points.shape != segments.shape:
            if self._arrows is not None:
                self._arrows.remove()
            self._arrows = self._server.scene.add_arrows(
                "/contacts/forces",
                points=segments,
                colors=(230, 60, 40),
                shaft_radius=0.0012,
                head_radius=0.003,
                head_length=0.005,
            )
        else:
            self._arrows.points = segments
            self._arrows.visible = True

    def _draw_sensed(self, points_palm: np.ndarray) -> None:
        ok = np.isfinite(points_palm).all(axis=1)
        if not (self.show_sensed and ok.any()):
            if self._sensed is not None:
                self._sensed.visible = False
            return
        points = points_palm[ok].astype(np.float32)
        if self._sensed is None or self._sensed.points.shape != points.shape:
            if self._sensed is not None:
                self._sensed.remove()
            self._sensed = self._server.scene.add_point_cloud(
                "/contacts/sensed", points=points, colors=(0, 220, 220), point_size=0.004
            )
        else:
            self._sensed.points = points
            self._sensed.visible = True
