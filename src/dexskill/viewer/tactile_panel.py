"""The four pads' 4×8 maps side by side with a colour bar, as one image for the page's panel."""

from __future__ import annotations

import numpy as np

from dexskill.devices.tactile import FULL_SCALE_FORCE_N, NEWTONS_PER_COUNT
from dexskill.sim.tactile_maps import force_colours

PX_PER_TEXEL = 8
"""Pixels per texel of the panel's maps."""
GAP_PX = 6
BAR_PX = 10


def tactile_image(counts: np.ndarray) -> np.ndarray:
    """One pad's counts as an image, row 0 (proximal) at the bottom, column 0 (−x) on the left.

    Args:
        counts: WTS-FT counts, (ROWS, COLUMNS).

    Returns:
        RGB (ROWS·px, COLUMNS·px, 3) uint8 on the maps' fixed force scale.
    """
    colours = force_colours(np.asarray(counts, dtype=float) * NEWTONS_PER_COUNT)[::-1]
    return np.repeat(np.repeat(colours, PX_PER_TEXEL, axis=0), PX_PER_TEXEL, axis=1)


def tactile_panel(counts: np.ndarray) -> np.ndarray:
    """The pads' maps, index to thumb left to right, and a colour bar 0 … full scale on the right.

    Args:
        counts: WTS-FT counts (4, ROWS, COLUMNS).

    Returns:
        RGB image (ROWS·px, width, 3) uint8; the bar's top is the full scale, 1.23 N.
    """
    maps = [tactile_image(c) for c in np.asarray(counts)]
    height = maps[0].shape[0]
    gap = np.full((height, GAP_PX, 3), 255, np.uint8)
    bar = force_colours(np.linspace(FULL_SCALE_FORCE_N, 0.0, height))[:, None, :].repeat(BAR_PX, axis=1)
    parts: list[np.ndarray] = []
    for m in maps:
        parts += [m, gap]
    return np.concatenate([*parts, bar], axis=1)
