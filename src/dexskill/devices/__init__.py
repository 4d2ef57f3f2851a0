"""Devices: the WTS-FT tactile array (frames) and the controller–hand protocol; the glove comes later."""

from dexskill.devices.hand_interface import HandInterface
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
    quantise,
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
    "HandInterface",
    "TactileContact",
    "TactileFrame",
    "quantise",
    "texel_centres_pad",
]
