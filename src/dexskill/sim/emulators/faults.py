"""The faults an emulator can inject: lost, late and bit-flipped frames, a stalled bus, an unplugged sensor.

Each is drawn from the emulator's own ``numpy.random.Generator``, so a faulty
run repeats. Times are the world's [s]. docs/hardware.md lists what the
drivers do about each.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dexskill.core.config import as_float
from dexskill.core.errors import ConfigError


@dataclass(frozen=True)
class BusFaults:
    """Faults on the hand's frames to the PC (positions) and on the tactile ports.

    Attributes:
        drop_probability: each position frame is lost with this probability.
        delay_probability: each position frame is held back one period with this probability.
        bitflip_probability: each position frame has one bit of its high bytes flipped.
        stall_after_s: the hand stops answering altogether from this world time [s].
        tactile_corrupt_probability: each tactile frame has one payload byte flipped (its CRC fails).
        unplug_after_s: the tactile port named by ``unplug_finger`` vanishes at this world time [s].
        unplug_finger: 0 index, 1 middle, 2 ring, 3 thumb.
    """

    drop_probability: float = 0.0
    delay_probability: float = 0.0
    bitflip_probability: float = 0.0
    stall_after_s: float = float("inf")
    tactile_corrupt_probability: float = 0.0
    unplug_after_s: float = float("inf")
    unplug_finger: int = 0

    def __post_init__(self) -> None:
        for name in (
            "drop_probability",
            "delay_probability",
            "bitflip_probability",
            "tactile_corrupt_probability",
        ):
            as_float(getattr(self, name), name, minimum=0.0, maximum=1.0)
        for name in ("stall_after_s", "unplug_after_s"):
            value = getattr(self, name)
            if not (value == np.inf or (np.isfinite(value) and value >= 0)):
                raise ConfigError(f"{name}: must be a time >= 0 s or inf (never), got {value}")
        if self.unplug_finger not in range(4):
            raise ConfigError(f"unplug_finger must be 0…3, got {self.unplug_finger}")


NO_FAULTS = BusFaults()
