"""Devices: the WTS-FT tactile array (frames); the glove comes later."""

from dexskill.devices.tactile import (
    COLUMNS,
    FULL_SCALE_COUNTS,
    FULL_SCALE_FORCE_N,
    NEWTONS_PER_COUNT,
    PAD_LENGTH_M,
    PAD_WIDTH_M,
    ROWS,
    TEXEL_PITCH_M,
    TactileContact,
    TactileFrame,
    texel_centres_pad,
)

__all__ = [
    "COLUMNS",
    "FULL_SCALE_COUNTS",
    "FULL_SCALE_FORCE_N",
    "NEWTONS_PER_COUNT",
    "PAD_LENGTH_M",
    "PAD_WIDTH_M",
    "ROWS",
    "TEXEL_PITCH_M",
    "TactileContact",
    "TactileFrame",
    "texel_centres_pad",
]
