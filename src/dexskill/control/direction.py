"""The rotation command R_k: clockwise, counter-clockwise or stop about the palm's y axis."""

from __future__ import annotations

from enum import Enum

from dexskill.core.errors import ConfigError


class Direction(Enum):
    """A rotation command about the palm's y axis; the value is the sign of the rotation."""

    CW = -1
    CCW = 1
    STOP = 0

    @classmethod
    def parse(cls, text: str) -> Direction:
        """The direction named by ``text``.

        Args:
            text: cw / clockwise, ccw / counter-clockwise (or counterclockwise), stop / s;
                case and surrounding blanks do not matter.

        Returns:
            The direction.

        Raises:
            ConfigError: any other name; the message lists the valid ones.
        """
        key = text.strip().lower()
        aliases = {"cw": cls.CW, "clockwise": cls.CW, "ccw": cls.CCW, "counterclockwise": cls.CCW}
        aliases |= {"counter-clockwise": cls.CCW, "stop": cls.STOP, "s": cls.STOP}
        if key not in aliases:
            raise ConfigError(f"direction: unknown {text!r}; use cw, ccw or stop")
        return aliases[key]
