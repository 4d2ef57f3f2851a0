"""The 3-D scene on the page: the world's geoms, contact force arrows and the pads' tactile maps.

:class:`SceneView` adds one mesh per geom of the world's model under its body's
frame once, then moves the bodies, redraws the arrows and recolours the pads for
every :class:`~dexskill.viewer.snapshot.Snapshot`. The palm frame is the world
frame with gravity along −x, so the page's up is +x.
"""

from __future__ import annotations

import mujoco
import numpy as np
import viser

from dexskill.devices.tactile import COLUMNS, NEWTONS_PER_COUNT, ROWS, TEXEL_PITCH_M, texel_centres_pad
from dexskill.hands.allegro import FINGERS
from dexskill.sim.scene import FLOOR_X_M
from dexskill.sim.tactile_maps import force_colours
from dexskill.sim.world_config import GRASP_SITE_PALM
from dexskill.viewer.model_geoms import geom_meshes
from dexskill.viewer.snapshot import Snapshot

ARROW_M_PER_N = 0.005
"""Length of a contact force arrow per newton [m/N]: 5 mm per N."""
CAMERA_OFFSET_M = np.array([0.16, 0.2, 0.14])
"""The page's first camera, from the grasp site [m], world frame: above the palm, to its side."""
_PAD_LIFT_M = 0.0008  # the map floats just outside the pad's surface, so it is not hidden in it


def _rgb(rgba: np.ndarray) -> tuple[int, int, int]:
    r, g, b = (round(255 * float(c)) for c in rgba[:3])
    return r, g, b


class SceneView:
    """The world drawn in a viser scene, moved by snapshots.

    Args:
        server: the viser server (its scene is shared by every client).
        model: the world's model; its geoms are drawn.
    """

    def __init__(self, server: viser.ViserServer, model: mujoco.MjModel) -> None:
        self._server = server
        scene = server.scene
        scene.set_up_direction("+x")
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
        with self._server.atomic():
            for body, frame in self._bodies.items():
                frame.position = snap.xpos_world[body]
                frame.wxyz = snap.xquat_world[body]
            self._texels.points = self.texel_points_world(snap)
            self._texels.colors = force_colours(
                step.tactile_counts.reshape(len(FINGERS), -1).astype(float) * NEWTONS_PER_COUNT
            ).reshape(-1, 3)
            self._draw_arrows(step.truth_point_world, step.truth_normal_world, step.truth_force_n)
            self._draw_sensed(step.contact_point_palm)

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
