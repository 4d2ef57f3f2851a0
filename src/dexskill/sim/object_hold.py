"""The weld that holds the object where the user put it, and its release like a hand's.

A weld switched off at once hands the grip a step load: whatever the weld
carried (the fingers' push that gravity does not balance) becomes an impulse,
and the object jumps. `ObjectHold.release` softens it instead — its time
constant up from 2 ms to 2 s and its impedance down from 0.999 to 0.001,
geometrically — so the contacts take the load over while the fingers keep
regulating.
"""

from __future__ import annotations

import mujoco
import numpy as np

from dexskill.core.errors import ConfigError

RELEASE_RAMP_S = 0.3
"""How long the user's hand takes to let go of the object [s] (:meth:`World.release_object`)."""


class ObjectHold:
    """The object's hold weld; changes the model's and data's weld entries.

    Args:
        model: the world's MuJoCo model.
        data: its data.
        eq: the weld's equality id in ``model``.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, eq: int) -> None:
        self._model, self._data, self._eq = model, data, eq
        self._solref = model.eq_solref[eq].copy()
        self._solimp = model.eq_solimp[eq].copy()
        self.release_from_s: float | None = None
        """When the release under way began [s]; None when none is."""
        self._ramp_s = RELEASE_RAMP_S

    @property
    def held(self) -> bool:
        """Whether the weld still holds the object (also while it is being released)."""
        return bool(self._data.eq_active[self._eq])

    def hold(self, held: bool = True) -> None:
        """Engage (or release at once) the weld at its full stiffness.

        Args:
            held: True engages the weld, False releases it.
        """
        eq = self._eq
        self.release_from_s = None
        self._model.eq_solref[eq] = self._solref
        self._model.eq_solimp[eq] = self._solimp
        self._data.eq_active[eq] = 1 if held else 0

    def release(self, ramp_s: float) -> None:
        """Soften the weld over ``ramp_s`` from now (:meth:`soften` each period), then let go.

        Args:
            ramp_s: how long the weld softens [s]; 0 lets go at once.

        Raises:
            ConfigError: ``ramp_s`` is not a finite number ≥ 0.
        """
        if not (np.isfinite(ramp_s) and ramp_s >= 0):
            raise ConfigError(f"ramp_s must be a finite number ≥ 0, got {ramp_s}")
        if ramp_s == 0 or not self._data.eq_active[self._eq]:
            self.hold(False)
            return
        self.release_from_s = float(self._data.time)
        self._ramp_s = float(ramp_s)

    def soften(self) -> None:
        """The weld's stiffness for the current time of a release under way; nothing without one."""
        start = self.release_from_s
        if start is None:
            return
        frac = (float(self._data.time) - start) / self._ramp_s
        eq = self._eq
        if frac >= 1.0:
            self.hold(False)
            return
        self._model.eq_solref[eq, 0] = self._solref[0] * 1000.0**frac
        impedance = self._solimp[0] * (1e-3 / self._solimp[0]) ** frac
        self._model.eq_solimp[eq, 0] = impedance
        self._model.eq_solimp[eq, 1] = impedance
