"""The tactile maps of the composite image: its pixel layout, the force colours, and their drawing.

One map per pad, each ROWS × COLUMNS square cells coloured by texel force on a
fixed scale 0 … FULL_SCALE_FORCE_N; above each map the pad's name and summed
force; saturated texels outlined in `SATURATION_COLOUR`; the contact
barycentre a `BARYCENTRE_COLOUR` dot; below the maps a colour bar in N and a
legend. A map shows the pad as seen from the object, looking at the sensing
surface along the pad's −z: pad x (across, column 0 at −x) points right and
pad y (along the finger, towards the tip) points up, so row 0 (proximal) is
the bottom row.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import matplotlib
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from dexskill.core.errors import ConfigError
from dexskill.devices import COLUMNS, FULL_SCALE_FORCE_N, ROWS, TEXEL_PITCH_M, TactileFrame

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
        """The layout of a composite: a 3-D view of the given size and ``n_pads`` maps beside it.

        Args:
            view_width: the 3-D view's width [px].
            view_height: its height [px]; the cells scale with it.
            n_pads: how many tactile maps.

        Returns:
            The layout, its width and height rounded up to multiples of 16.
        """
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
        """Box of pad ``pad``'s cell grid.

        Args:
            pad: the map's index.

        Returns:
            (x0, y0, x1, y1) [px], x1 and y1 exclusive.
        """
        x0, y0 = self.map_origins_px[pad]
        w, h = self.map_size_px
        return (x0, y0, x0 + w, y0 + h)

    def cell_box(self, pad: int, row: int, column: int) -> tuple[int, int, int, int]:
        """Box of texel ``[row, column]`` of pad ``pad`` (row 0 is drawn at the bottom).

        Args:
            pad: the map's index.
            row: the texel's row, 0 proximal.
            column: its column.

        Returns:
            (x0, y0, x1, y1) [px], x1 and y1 exclusive.

        Raises:
            ConfigError: a pad, row or column outside the layout.
        """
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
        """Pixel (x, y) at the centre of a cell's fill.

        Args:
            pad: the map's index.
            row: the texel's row.
            column: its column.

        Returns:
            (x, y) [px].

        Raises:
            ConfigError: a pad, row or column outside the layout.
        """
        x0, y0, _, _ = self.cell_box(pad, row, column)
        half = (self.cell_px - 1) // 2
        return (x0 + half, y0 + half)

    def pad_point_px(self, pad: int, point_pad: np.ndarray) -> tuple[float, float]:
        """Pixel (x, y) of a point in the pad frame.

        Args:
            pad: the map's index.
            point_pad: the point, pad frame [m]; only x and y are used.

        Returns:
            (x, y) [px], not rounded.
        """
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
    """Colours of forces on the fixed scale 0 … FULL_SCALE_FORCE_N (clipped).

    Args:
        forces_n: forces [N], any shape.

    Returns:
        Colours (..., 3) uint8.
    """
    idx = np.clip(np.rint(np.asarray(forces_n) / FULL_SCALE_FORCE_N * (LUT_SIZE - 1)), 0, LUT_SIZE - 1)
    return np.asarray(force_lut()[idx.astype(np.intp)])


class TactileMapPainter:
    """Draws the tactile maps of one :class:`CompositeLayout` with the given pad names over them.

    `base` holds the parts that never change (background, names, frames,
    colour bar, legend); `map_pixels` and `draw_overlay` the per-frame parts.

    Args:
        layout: the composite's pixel geometry.
        pad_names: one name per map, drawn above it.
    """

    def __init__(self, layout: CompositeLayout, pad_names: Sequence[str]) -> None:
        self._layout = layout
        self._pad_names = tuple(pad_names)
        self.font = _font(layout.font_px, False)
        """The regular font of the layout's size (the caption uses it too)."""
        self._bold = _font(layout.font_px, True)
        self._grid_mask = self._make_grid_mask()
        self.base = self._draw_static()
        """The composite's static parts, (layout.height, layout.width, 3) uint8; copy before drawing."""

    def _make_grid_mask(self) -> np.ndarray:
        cell = self._layout.cell_px
        w, h = self._layout.map_size_px
        mask = np.zeros((h, w), dtype=bool)
        mask[cell - 1 :: cell, :] = True
        mask[:, cell - 1 :: cell] = True
        return mask

    def map_pixels(self, frame: TactileFrame | None) -> np.ndarray:
        """The cell grid of one map.

        Args:
            frame: the pad's reading; None draws "no data".

        Returns:
            The pixels (map height, map width, 3) uint8.
        """
        cell = self._layout.cell_px
        if frame is None:
            colours = np.broadcast_to(np.array(NO_DATA_COLOUR, dtype=np.uint8), (ROWS, COLUMNS, 3))
        else:
            colours = force_colours(frame.forces_n)
        # Row 0 is proximal: flip so that it is drawn at the bottom.
        block = np.repeat(np.repeat(colours[::-1], cell, axis=0), cell, axis=1)
        block[self._grid_mask] = GRID_COLOUR
        return block

    def draw_overlay(self, draw: ImageDraw.ImageDraw, pad: int, frame: TactileFrame | None) -> None:
        """Draw pad ``pad``'s summed force, saturated texels and contact barycentre.

        Args:
            draw: the composite's drawing context.
            pad: the map's index.
            frame: the pad's reading; None labels it "no data".
        """
        lay = self._layout
        x0, _, x1, _ = lay.map_box(pad)
        centre_x = (x0 + x1) / 2
        if frame is None:
            label = "no data"
        else:
            label = f"{'≥ ' if frame.saturated else ''}{frame.total_force_n:.2f} N"
        draw.text((centre_x, lay.force_y_px), label, font=self.font, fill=TEXT_COLOUR, anchor="mt")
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
            draw.text((x, lay.tick_y_px + 2), text, font=self.font, fill=TEXT_COLOUR, anchor=anchor)

        # Legend: saturated texel, contact barycentre, no data.
        s = lay.font_px
        x = bx0
        y = lay.legend_y_px
        draw.rectangle((x, y, x + s, y + s), outline=SATURATION_COLOUR, width=max(2, s // 8))
        x += s + 6
        draw.text((x, y + s / 2), "saturated", font=self.font, fill=TEXT_COLOUR, anchor="lm")
        x += int(draw.textlength("saturated", font=self.font)) + 2 * s
        r = s // 2
        draw.ellipse((x, y, x + 2 * r, y + 2 * r), fill=BARYCENTRE_COLOUR, outline=BARYCENTRE_EDGE_COLOUR)
        x += 2 * r + 6
        draw.text((x, y + s / 2), "contact point", font=self.font, fill=TEXT_COLOUR, anchor="lm")
        x += int(draw.textlength("contact point", font=self.font)) + 2 * s
        draw.rectangle((x, y, x + s, y + s), fill=NO_DATA_COLOUR, outline=GRID_COLOUR)
        x += s + 6
        draw.text((x, y + s / 2), "no data", font=self.font, fill=TEXT_COLOUR, anchor="lm")
        return np.asarray(canvas, dtype=np.uint8).copy()
