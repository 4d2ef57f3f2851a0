"""Offscreen rendering of the world beside its tactile maps.

:meth:`SceneRenderer.render` returns one composite RGB image (H, W, 3) uint8: the
3-D view from a free camera (:class:`CameraView`) on the left, one tactile map per pad
on the right (:mod:`dexskill.sim.tactile_maps`), a caption strip across the bottom.
:class:`~dexskill.sim.tactile_maps.CompositeLayout` holds the pixel geometry. The
renderer reads the model and data and changes neither; the rendering guide gives the
layout and the speed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from types import TracebackType

import mujoco
import numpy as np
from PIL import Image, ImageDraw

from dexskill.core.errors import ConfigError
from dexskill.devices import TactileFrame
from dexskill.hands.allegro import FINGERS
from dexskill.sim.tactile_maps import TEXT_COLOUR, CompositeLayout, TactileMapPainter

DEFAULT_PAD_NAMES = tuple(f.label for f in FINGERS)
"""The pads' names over the maps: the fingers' labels, in hand order."""
MIN_VIEW_PX = 64
"""Smallest 3-D view width or height [px] the layout supports."""


def _as_float_tuple3(name: str, value: Sequence[float]) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be 3 finite numbers [m], got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


UP_AXES: dict[str, tuple[int, int, int]] = {"+z": (0, 1, 2), "+x": (1, 2, 0), "+y": (2, 0, 1)}
"""For each up axis, the world axes that play x, y and z of MuJoCo's z-up free camera."""


@dataclass(frozen=True)
class CameraView:
    """A free camera: it looks at ``lookat`` [m, world frame] from ``distance_m``.

    ``azimuth_deg`` turns the camera about the ``up`` axis and ``elevation_deg`` in
    [−90, 90] tilts it (negative looks down). With ``up = "+z"``, MuJoCo's own
    free camera: azimuth 0 looks along +x, 90 along +y. With ``"+x"`` (the
    world's, whose gravity is along −x) the axes turn round: azimuth 0 looks
    along +y, 90 along +z, and the floor is horizontal in the image.
    """

    lookat: tuple[float, float, float] = (0.0, 0.0, 0.1)
    distance_m: float = 0.6
    azimuth_deg: float = 135.0
    elevation_deg: float = -30.0
    up: str = "+z"

    def __post_init__(self) -> None:
        object.__setattr__(self, "lookat", _as_float_tuple3("lookat", self.lookat))
        if self.up not in UP_AXES:
            raise ConfigError(f"up must be one of {', '.join(UP_AXES)}, got {self.up!r}")
        if not (math.isfinite(self.distance_m) and self.distance_m > 0):
            raise ConfigError(f"distance_m must be a finite number > 0 [m], got {self.distance_m}")
        if not math.isfinite(self.azimuth_deg):
            raise ConfigError(f"azimuth_deg must be finite, got {self.azimuth_deg}")
        if not (math.isfinite(self.elevation_deg) and -90.0 <= self.elevation_deg <= 90.0):
            raise ConfigError(f"elevation_deg must lie in −90…90, got {self.elevation_deg}")

    def eye_frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The camera's eye [m], its unit forward and up axes, world frame.

        Returns:
            (eye, forward, up), each (3,): MuJoCo's free-camera formulas with the axes of ``up``.
        """
        az, el = math.radians(self.azimuth_deg), math.radians(self.elevation_deg)
        forward_cam = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        up_cam = np.array([-math.sin(el) * math.cos(az), -math.sin(el) * math.sin(az), math.cos(el)])
        forward, up = np.zeros(3), np.zeros(3)
        forward[list(UP_AXES[self.up])] = forward_cam
        up[list(UP_AXES[self.up])] = up_cam
        return np.asarray(self.lookat) - self.distance_m * forward, forward, up

    def to_mjv_camera(self) -> mujoco.MjvCamera:
        """A new free `mujoco.MjvCamera` with this view."""
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        camera.lookat[:] = self.lookat
        camera.distance = self.distance_m
        camera.azimuth = self.azimuth_deg
        camera.elevation = self.elevation_deg
        return camera


class SceneRenderer:
    """Renders composite frames (3-D view + tactile maps) of a MuJoCo model.

    The composite is larger than the 3-D view: see `layout`. Use as a context manager,
    or call `close`.

    Args:
        model: the model to render; only read.
        width: the 3-D view's width [px], MIN_VIEW_PX … the model's
            ``<visual><global offwidth>``.
        height: its height [px], MIN_VIEW_PX … ``offheight``.
        view: the camera; None uses MuJoCo's default free camera for the model.
        pad_names: one distinct name per tactile map, in the order of the frames.

    Raises:
        ConfigError: a size outside those bounds, or pad names that are not distinct
            non-empty strings.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        *,
        width: int = 640,
        height: int = 480,
        view: CameraView | None = None,
        pad_names: Sequence[str] = DEFAULT_PAD_NAMES,
    ) -> None:
        off_w, off_h = int(model.vis.global_.offwidth), int(model.vis.global_.offheight)
        for name, value, limit, attr in (
            ("width", width, off_w, "offwidth"),
            ("height", height, off_h, "offheight"),
        ):
            if isinstance(value, bool) or not isinstance(value, int) or not MIN_VIEW_PX <= value <= limit:
                raise ConfigError(
                    f"{name} must be an integer in {MIN_VIEW_PX}…{limit} px (the upper limit is the model's "
                    f'<visual><global {attr}="…"/>), got {value!r}'
                )
        if isinstance(pad_names, str):
            raise ConfigError(f"pad_names must be a sequence of names, got the string {pad_names!r}")
        names = tuple(pad_names)
        if not names or not all(isinstance(n, str) and n for n in names) or len(set(names)) != len(names):
            raise ConfigError(f"pad_names must be one or more distinct non-empty strings, got {names!r}")

        self._model = model
        self._pad_names = names
        self._view = view
        if view is None:
            self._camera = mujoco.MjvCamera()
            mujoco.mjv_defaultFreeCamera(model, self._camera)
        else:
            self._camera = view.to_mjv_camera()
        self._layout = CompositeLayout.for_view(width, height, len(names))
        self._maps = TactileMapPainter(self._layout, names)
        self._view_buffer = np.empty((height, width, 3), dtype=np.uint8)
        self._renderer: mujoco.Renderer | None = mujoco.Renderer(model, height, width)

    @property
    def layout(self) -> CompositeLayout:
        """Pixel geometry of the composite."""
        return self._layout

    @property
    def pad_names(self) -> tuple[str, ...]:
        """The maps' names, in the order of the frames."""
        return self._pad_names

    @property
    def view(self) -> CameraView | None:
        """The camera; None for MuJoCo's default free camera."""
        return self._view

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        """Release the OpenGL context. Safe to call more than once."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def render(
        self, data: mujoco.MjData, frames: Sequence[TactileFrame | None], *, caption: str = ""
    ) -> np.ndarray:
        """One composite image of the scene and the pads' frames.

        Args:
            data: the model's data, holding current kinematics (after ``mj_forward`` or
                ``mj_step``); it is only read.
            frames: one frame per pad, in the order of ``pad_names``; None for no reading.
            caption: the text of the caption strip.

        Returns:
            The image (layout.height, layout.width, 3) uint8.

        Raises:
            ConfigError: after `close`, or frames that are not one TactileFrame or None per pad.
        """
        if self._renderer is None:
            raise ConfigError("render() called after close(); make a new SceneRenderer")
        frames = tuple(frames)
        if len(frames) != len(self._pad_names):
            raise ConfigError(
                f"frames must hold one TactileFrame or None per pad {self._pad_names}, "
                f"got {len(frames)} for {len(self._pad_names)} pads"
            )
        for name, frame in zip(self._pad_names, frames, strict=True):
            if frame is not None and not isinstance(frame, TactileFrame):
                raise ConfigError(
                    f"frame for pad {name!r} must be a TactileFrame or None, got {type(frame).__name__}"
                )

        lay = self._layout
        self._renderer.update_scene(data, camera=self._camera)
        if self._view is not None and self._view.up != "+z":
            _aim(self._renderer.scene, self._view, self._model)
        _extend_planes(self._renderer.scene, self._model, data)
        self._renderer.render(out=self._view_buffer)
        image = self._maps.base.copy()
        image[: lay.view_height, : lay.view_width] = self._view_buffer
        for pad, frame in enumerate(frames):
            x0, y0, x1, y1 = lay.map_box(pad)
            image[y0:y1, x0:x1] = self._maps.map_pixels(frame)

        canvas = Image.fromarray(image)
        draw = ImageDraw.Draw(canvas)
        for pad, frame in enumerate(frames):
            self._maps.draw_overlay(draw, pad, frame)
        cx0, cy0, _, cy1 = lay.caption_box_px
        draw.text(
            (cx0 + lay.cell_px // 2 + 4, (cy0 + cy1) // 2),
            caption,
            font=self._maps.font,
            fill=TEXT_COLOUR,
            anchor="lm",
        )
        return np.asarray(canvas, dtype=np.uint8).copy()


GROUND_HALF_M = 20.0
"""Half the width of the ground drawn under each plane [m]: far enough that no view shows its edge."""


def _aim(scene: mujoco.MjvScene, view: CameraView, model: mujoco.MjModel) -> None:
    """Point the scene's cameras (and the headlight) as ``view`` says; MuJoCo's own free camera is z-up."""
    eye, forward, up = view.eye_frame()
    for camera in scene.camera:
        camera.pos[:], camera.forward[:], camera.up[:] = eye, forward, up
    if model.vis.headlight.active and scene.nlight:
        scene.lights[0].pos[:], scene.lights[0].dir[:] = eye, forward


def _extend_planes(scene: mujoco.MjvScene, model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Draw a wide ground just under each plane, so that no view looks past a floor into the void.

    MuJoCo collides with a plane as infinite but draws only its ``size``; the extra geom is
    added to the drawn scene alone, never to the model.
    """
    planes = np.flatnonzero(model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)
    for geom in planes:
        if scene.ngeom >= scene.maxgeom:
            return
        R = data.geom_xmat[geom].reshape(3, 3)
        mujoco.mjv_initGeom(
            scene.geoms[scene.ngeom],
            mujoco.mjtGeom.mjGEOM_BOX,
            np.array([GROUND_HALF_M, GROUND_HALF_M, 1e-4]),
            data.geom_xpos[geom] - 1e-3 * R[:, 2],
            data.geom_xmat[geom],
            (model.geom_rgba[geom] * [0.9, 0.9, 0.9, 1.0]).astype(np.float32),
        )
        scene.ngeom += 1
