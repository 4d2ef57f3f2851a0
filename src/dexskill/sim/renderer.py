"""Offscreen rendering of the world with its tactile maps, and MP4 output.

`SceneRenderer.render` returns one composite RGB image (H, W, 3) uint8:

- left: the 3-D view of the MuJoCo scene from a free camera;
- right: one tactile map per pad, side by side, each ROWS × COLUMNS square
  cells coloured by texel force on a fixed scale 0 … FULL_SCALE_FORCE_N;
  above each map the pad's name and summed force; saturated texels outlined
  in `SATURATION_COLOUR`; the contact barycentre a `BARYCENTRE_COLOUR` dot;
  below the maps a colour bar in N and a legend;
- bottom, across the whole width: a caption strip (e.g. "t = 1.23 s").

A map shows the pad as seen from the object, looking at the sensing surface
along the pad's −z: pad x (across, column 0 at −x) points right and pad y
(along the finger, towards the tip) points up, so row 0 (proximal) is the
bottom row.

Width and height of the composite are multiples of 16 so that H.264 encodes
it without rescaling. `CompositeLayout` holds the pixel geometry, so callers
and tests can find a cell without hard-coding pixels.

The renderer reads the model and data and changes neither: it does not call
``mj_forward`` (the caller's data must already hold the kinematics) and it
does not lower quality settings. Speed comes from the model's ``<visual>``
settings (see docs/rendering.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from types import TracebackType
from typing import Any

import imageio
import matplotlib
import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from dexskill.core.errors import ConfigError
from dexskill.devices import COLUMNS, FULL_SCALE_FORCE_N, ROWS, TEXEL_PITCH_M, TactileFrame
from dexskill.hands.allegro import FINGERS

DEFAULT_PAD_NAMES = tuple(f.label for f in FINGERS)
"""The pads' names over the maps: the fingers' labels, in hand order."""
MIN_VIEW_PX = 64
"""Smallest 3-D view width or height [px] the layout supports."""
MACRO_BLOCK_PX = 16
"""The composite's width and height are multiples of this (H.264 macro blocks)."""
COLORMAP_NAME = "inferno"
"""The matplotlib colour map used as a lookup table for texel force."""
LUT_SIZE = 256

BACKGROUND_COLOUR = (32, 32, 36)
TEXT_COLOUR = (235, 235, 235)
GRID_COLOUR = (96, 96, 104)
NO_DATA_COLOUR = (72, 72, 80)
"""Cell fill of a pad whose frame is None (no reading), distinct from zero force."""
SATURATION_COLOUR = (255, 0, 0)
"""Outline of a texel at full scale (its force is then a lower bound)."""
BARYCENTRE_COLOUR = (0, 255, 255)
"""Fill of the dot at the contact barycentre."""
BARYCENTRE_EDGE_COLOUR = (0, 0, 0)


def _as_float_tuple3(name: str, value: Sequence[float]) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be 3 finite numbers [m], got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class CameraView:
    """A free camera: it looks at ``lookat`` [m, world frame] from ``distance_m``.

    ``azimuth_deg`` turns the camera about world z (0 looks along +x,
    90 along +y); ``elevation_deg`` in [−90, 90] tilts it (negative looks down).
    """

    lookat: tuple[float, float, float] = (0.0, 0.0, 0.1)
    distance_m: float = 0.6
    azimuth_deg: float = 135.0
    elevation_deg: float = -30.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "lookat", _as_float_tuple3("lookat", self.lookat))
        if not (math.isfinite(self.distance_m) and self.distance_m > 0):
            raise ConfigError(f"distance_m must be a finite number > 0 [m], got {self.distance_m}")
        if not math.isfinite(self.azimuth_deg):
            raise ConfigError(f"azimuth_deg must be finite, got {self.azimuth_deg}")
        if not (math.isfinite(self.elevation_deg) and -90.0 <= self.elevation_deg <= 90.0):
            raise ConfigError(f"elevation_deg must lie in −90…90, got {self.elevation_deg}")

    def to_mjv_camera(self) -> mujoco.MjvCamera:
        """A new free `mujoco.MjvCamera` with this view."""
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        camera.lookat[:] = self.lookat
        camera.distance = self.distance_m
        camera.azimuth = self.azimuth_deg
        camera.elevation = self.elevation_deg
        return camera


def _round_up(value: int, multiple: int) -> int:
    return -(-value // multiple) * multiple


@dataclass(frozen=True)
class CompositeLayout:
    """Pixel geometry of the composite image; (x, y) are (column, row) in pixels.

    Boxes are half-open ``(x0, y0, x1, y1)``. A cell's fill covers its box
    less the last pixel row and column, where the grid line runs.
    """

    view_width: int
    view_height: int
    n_pads: int
    cell_px: int
    font_px: int
    line_px: int
    map_origins_px: tuple[tuple[int, int], ...]
    """Top-left corner (x, y) of each pad's cell grid, in pad order."""
    name_y_px: int
    force_y_px: int
    colourbar_box_px: tuple[int, int, int, int]
    tick_y_px: int
    legend_y_px: int
    caption_box_px: tuple[int, int, int, int]
    width: int
    height: int

    @classmethod
    def for_view(cls, view_width: int, view_height: int, n_pads: int) -> CompositeLayout:
        """The layout beside a 3-D view of the given size [px] for ``n_pads`` maps."""
        cell = int(np.clip(view_height // 16, 8, 48))
        font = int(np.clip(round(cell * 0.5), 10, 20))
        line = font + 5
        margin = max(8, cell // 2)
        gap = max(12, cell // 2 + 8)
        map_w, map_h = COLUMNS * cell, ROWS * cell
        bar_h = max(8, cell // 2)

        content_h = 2 * line + 4 + map_h + line + bar_h + line + 4 + line
        body_h = max(view_height, content_h + 2 * margin)
        top = (body_h - content_h) // 2
        name_y = top
        force_y = top + line
        maps_y = top + 2 * line + 4
        bar_y = maps_y + map_h + line
        tick_y = bar_y + bar_h + 2
        legend_y = tick_y + line + 4

        maps_x = view_width + margin
        origins = tuple((maps_x + i * (map_w + gap), maps_y) for i in range(n_pads))
        maps_x1 = origins[-1][0] + map_w
        panel_w = maps_x1 - view_width + margin

        caption_h = line + 8
        width = _round_up(view_width + panel_w, MACRO_BLOCK_PX)
        height = _round_up(body_h + caption_h, MACRO_BLOCK_PX)
        return cls(
            view_width=view_width,
            view_height=view_height,
            n_pads=n_pads,
            cell_px=cell,
            font_px=font,
            line_px=line,
            map_origins_px=origins,
            name_y_px=name_y,
            force_y_px=force_y,
            colourbar_box_px=(maps_x, bar_y, maps_x1, bar_y + bar_h),
            tick_y_px=tick_y,
            legend_y_px=legend_y,
            caption_box_px=(0, body_h, width, height),
            width=width,
            height=height,
        )

    @property
    def map_size_px(self) -> tuple[int, int]:
        """(width, height) of one map's cell grid [px]."""
        return (COLUMNS * self.cell_px, ROWS * self.cell_px)

    def map_box(self, pad: int) -> tuple[int, int, int, int]:
        """Box of pad ``pad``'s cell grid."""
        x0, y0 = self.map_origins_px[pad]
        w, h = self.map_size_px
        return (x0, y0, x0 + w, y0 + h)

    def cell_box(self, pad: int, row: int, column: int) -> tuple[int, int, int, int]:
        """Box of texel ``[row, column]`` of pad ``pad`` (row 0 is drawn at the bottom)."""
        if not (0 <= pad < self.n_pads and 0 <= row < ROWS and 0 <= column < COLUMNS):
            raise ConfigError(
                f"cell (pad {pad}, row {row}, column {column}) is outside "
                f"0…{self.n_pads - 1} × 0…{ROWS - 1} × 0…{COLUMNS - 1}"
            )
        x0, y0 = self.map_origins_px[pad]
        cx = x0 + column * self.cell_px
        cy = y0 + (ROWS - 1 - row) * self.cell_px
        return (cx, cy, cx + self.cell_px, cy + self.cell_px)

    def cell_centre(self, pad: int, row: int, column: int) -> tuple[int, int]:
        """Pixel (x, y) at the centre of a cell's fill."""
        x0, y0, _, _ = self.cell_box(pad, row, column)
        half = (self.cell_px - 1) // 2
        return (x0 + half, y0 + half)

    def pad_point_px(self, pad: int, point_pad: np.ndarray) -> tuple[float, float]:
        """Pixel (x, y) of a point in the pad frame [m] (only x and y are used)."""
        column_f = float(point_pad[0]) / TEXEL_PITCH_M + (COLUMNS - 1) / 2
        row_f = float(point_pad[1]) / TEXEL_PITCH_M + (ROWS - 1) / 2
        x0, y0 = self.map_origins_px[pad]
        return (
            x0 + (column_f + 0.5) * self.cell_px,
            y0 + (ROWS - 1 - row_f + 0.5) * self.cell_px,
        )


@lru_cache(maxsize=8)
def _font(size_px: int, bold: bool) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    # matplotlib ships DejaVu Sans, so the text looks the same on every machine.
    name = "DejaVuSans-Bold.ttf" if bold else "DejaVuSans.ttf"
    path = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / name
    try:
        return ImageFont.truetype(str(path), size_px)
    except OSError:
        return ImageFont.load_default(size_px)


@lru_cache(maxsize=1)
def force_lut() -> np.ndarray:
    """Colour lookup table (LUT_SIZE, 3) uint8; entry i is the colour of force i/(LUT_SIZE−1) · full scale."""
    cmap = matplotlib.colormaps[COLORMAP_NAME]
    lut = np.rint(cmap(np.linspace(0.0, 1.0, LUT_SIZE))[:, :3] * 255).astype(np.uint8)
    lut.setflags(write=False)
    return lut


def force_colours(forces_n: np.ndarray) -> np.ndarray:
    """Colours (..., 3) uint8 of forces [N] on the fixed scale 0 … FULL_SCALE_FORCE_N (clipped)."""
    idx = np.clip(np.rint(np.asarray(forces_n) / FULL_SCALE_FORCE_N * (LUT_SIZE - 1)), 0, LUT_SIZE - 1)
    return np.asarray(force_lut()[idx.astype(np.intp)])


class SceneRenderer:
    """Renders composite frames (3-D view + tactile maps) of a MuJoCo model.

    ``width`` × ``height`` [px] is the size of the 3-D view; it must lie in
    MIN_VIEW_PX … the model's ``<visual><global offwidth offheight>``. The
    composite is larger: see `layout`. ``view`` None uses MuJoCo's default
    free camera for the model. Use as a context manager, or call `close`.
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
        self._font = _font(self._layout.font_px, False)
        self._bold = _font(self._layout.font_px, True)
        self._grid_mask = self._make_grid_mask()
        self._base = self._draw_static()
        self._view_buffer = np.empty((height, width, 3), dtype=np.uint8)
        self._renderer: mujoco.Renderer | None = mujoco.Renderer(model, height, width)

    @property
    def layout(self) -> CompositeLayout:
        """Pixel geometry of the composite."""
        return self._layout

    @property
    def pad_names(self) -> tuple[str, ...]:
        return self._pad_names

    @property
    def view(self) -> CameraView | None:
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
        """One composite image (layout.height, layout.width, 3) uint8.

        ``frames`` holds one frame (or None: no reading) per pad, in the order
        of ``pad_names``. ``data`` must hold current kinematics (after
        ``mj_forward`` or ``mj_step``); it is only read.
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
        self._renderer.render(out=self._view_buffer)
        image = self._base.copy()
        image[: lay.view_height, : lay.view_width] = self._view_buffer
        for pad, frame in enumerate(frames):
            x0, y0, x1, y1 = lay.map_box(pad)
            image[y0:y1, x0:x1] = self._map_pixels(frame)

        canvas = Image.fromarray(image)
        draw = ImageDraw.Draw(canvas)
        for pad, frame in enumerate(frames):
            self._draw_overlay(draw, pad, frame)
        cx0, cy0, _, cy1 = lay.caption_box_px
        draw.text(
            (cx0 + lay.cell_px // 2 + 4, (cy0 + cy1) // 2),
            caption,
            font=self._font,
            fill=TEXT_COLOUR,
            anchor="lm",
        )
        return np.asarray(canvas, dtype=np.uint8).copy()

    # -- drawing -----------------------------------------------------------

    def _make_grid_mask(self) -> np.ndarray:
        cell = self._layout.cell_px
        w, h = self._layout.map_size_px
        mask = np.zeros((h, w), dtype=bool)
        mask[cell - 1 :: cell, :] = True
        mask[:, cell - 1 :: cell] = True
        return mask

    def _map_pixels(self, frame: TactileFrame | None) -> np.ndarray:
        cell = self._layout.cell_px
        if frame is None:
            colours = np.broadcast_to(np.array(NO_DATA_COLOUR, dtype=np.uint8), (ROWS, COLUMNS, 3))
        else:
            colours = force_colours(frame.forces_n)
        # Row 0 is proximal: flip so that it is drawn at the bottom.
        block = np.repeat(np.repeat(colours[::-1], cell, axis=0), cell, axis=1)
        block[self._grid_mask] = GRID_COLOUR
        return block

    def _draw_overlay(self, draw: ImageDraw.ImageDraw, pad: int, frame: TactileFrame | None) -> None:
        lay = self._layout
        x0, _, x1, _ = lay.map_box(pad)
        centre_x = (x0 + x1) / 2
        if frame is None:
            label = "no data"
        else:
            label = f"{'≥ ' if frame.saturated else ''}{frame.total_force_n:.2f} N"
        draw.text((centre_x, lay.force_y_px), label, font=self._font, fill=TEXT_COLOUR, anchor="mt")
        if frame is None:
            return
        line_w = max(2, lay.cell_px // 10)
        for row, column in np.argwhere(frame.saturated_mask):
            bx0, by0, bx1, by1 = lay.cell_box(pad, int(row), int(column))
            draw.rectangle((bx0, by0, bx1 - 2, by1 - 2), outline=SATURATION_COLOUR, width=line_w)
        contact = frame.contact()
        if contact is not None:
            px, py = lay.pad_point_px(pad, contact.point_pad)
            r = max(3, lay.cell_px // 5)
            draw.ellipse(
                (px - r, py - r, px + r, py + r),
                fill=BARYCENTRE_COLOUR,
                outline=BARYCENTRE_EDGE_COLOUR,
                width=max(1, r // 3),
            )

    def _draw_static(self) -> np.ndarray:
        """Background, pad names, map frames, colour bar, ticks and legend: the parts that never change."""
        lay = self._layout
        image = np.empty((lay.height, lay.width, 3), dtype=np.uint8)
        image[:] = BACKGROUND_COLOUR
        bx0, by0, bx1, by1 = lay.colourbar_box_px
        ramp = force_colours(np.linspace(0.0, FULL_SCALE_FORCE_N, bx1 - bx0))
        image[by0:by1, bx0:bx1] = ramp[None, :, :]

        canvas = Image.fromarray(image)
        draw = ImageDraw.Draw(canvas)
        for pad, name in enumerate(self._pad_names):
            x0, y0, x1, y1 = lay.map_box(pad)
            draw.rectangle((x0 - 1, y0 - 1, x1, y1), outline=GRID_COLOUR, width=1)
            draw.text(((x0 + x1) / 2, lay.name_y_px), name, font=self._bold, fill=TEXT_COLOUR, anchor="mt")
        draw.rectangle((bx0 - 1, by0 - 1, bx1, by1), outline=GRID_COLOUR, width=1)
        for k in range(4):
            force = FULL_SCALE_FORCE_N * k / 3
            x = bx0 + (bx1 - 1 - bx0) * k / 3
            draw.line((x, by1, x, by1 + 3), fill=TEXT_COLOUR, width=1)
            anchor = "lt" if k == 0 else ("rt" if k == 3 else "mt")
            text = "0" if k == 0 else (f"{force:.2f} N" if k == 3 else f"{force:.2f}")
            draw.text((x, lay.tick_y_px + 2), text, font=self._font, fill=TEXT_COLOUR, anchor=anchor)

        # Legend: saturated texel, contact barycentre, no data.
        s = lay.font_px
        x = bx0
        y = lay.legend_y_px
        draw.rectangle((x, y, x + s, y + s), outline=SATURATION_COLOUR, width=max(2, s // 8))
        x += s + 6
        draw.text((x, y + s / 2), "saturated", font=self._font, fill=TEXT_COLOUR, anchor="lm")
        x += int(draw.textlength("saturated", font=self._font)) + 2 * s
        r = s // 2
        draw.ellipse((x, y, x + 2 * r, y + 2 * r), fill=BARYCENTRE_COLOUR, outline=BARYCENTRE_EDGE_COLOUR)
        x += 2 * r + 6
        draw.text((x, y + s / 2), "contact point", font=self._font, fill=TEXT_COLOUR, anchor="lm")
        x += int(draw.textlength("contact point", font=self._font)) + 2 * s
        draw.rectangle((x, y, x + s, y + s), fill=NO_DATA_COLOUR, outline=GRID_COLOUR)
        x += s + 6
        draw.text((x, y + s / 2), "no data", font=self._font, fill=TEXT_COLOUR, anchor="lm")
        return np.asarray(canvas, dtype=np.uint8).copy()


class VideoWriter:
    """Streams RGB frames (H, W, 3) uint8 into an H.264 MP4 at ``fps`` [frames/s].

    Frames go to the encoder as they arrive; none are kept. Every frame must
    have the size of the first, and H and W must be multiples of 16 (the
    composite from `SceneRenderer.render` always is). Use as a context manager,
    or call `close` to finish the file.
    """

    def __init__(self, path: str | Path, *, fps: float = 30.0) -> None:
        if not isinstance(path, str | Path) or not str(path):
            raise ConfigError(f"path must be a file path ending in .mp4, got {path!r}")
        path = Path(path)
        if path.suffix.lower() != ".mp4":
            raise ConfigError(f"path must end in .mp4, got {str(path)!r}")
        if not path.parent.is_dir():
            raise ConfigError(f"directory {str(path.parent)!r} of the video path does not exist")
        if path.is_dir():
            raise ConfigError(f"path {str(path)!r} is a directory; give a file name ending in .mp4")
        if isinstance(fps, bool) or not isinstance(fps, int | float) or not (math.isfinite(fps) and fps > 0):
            raise ConfigError(f"fps must be a finite number > 0 [frames/s], got {fps!r}")
        self._path = path
        self._fps = float(fps)
        self._n_frames = 0
        self._shape: tuple[int, ...] | None = None
        self._writer: Any = imageio.get_writer(
            str(path),
            format="FFMPEG",
            mode="I",
            fps=self._fps,
            codec="libx264",
            macro_block_size=MACRO_BLOCK_PX,
        )
        self._closed = False

    @property
    def path(self) -> Path:
        return self._path

    @property
    def fps(self) -> float:
        return self._fps

    @property
    def n_frames(self) -> int:
        """Frames appended so far."""
        return self._n_frames

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def append(self, image: np.ndarray) -> None:
        """Encode one frame (H, W, 3) uint8."""
        if self._closed:
            raise ConfigError(f"append() called after close() on the video {str(self._path)!r}")
        arr = np.asarray(image)
        if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
            raise ConfigError(
                f"a video frame must be (H, W, 3) uint8 RGB, got shape {arr.shape} dtype {arr.dtype}"
            )
        h, w = arr.shape[:2]
        if h % MACRO_BLOCK_PX or w % MACRO_BLOCK_PX or h == 0 or w == 0:
            raise ConfigError(
                f"video frame height and width must be multiples of {MACRO_BLOCK_PX}, got {h}×{w}"
            )
        if self._shape is None:
            self._shape = arr.shape
        elif arr.shape != self._shape:
            raise ConfigError(
                f"every video frame must have the first frame's shape {self._shape}, got {arr.shape}"
            )
        self._writer.append_data(np.ascontiguousarray(arr))
        self._n_frames += 1

    def close(self) -> None:
        """Finish and close the file. Safe to call more than once."""
        if not self._closed:
            self._closed = True
            self._writer.close()
