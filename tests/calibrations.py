"""Emulated users' calibration sessions, fitted once per test run for the starter's demonstrations.

`starter.demonstrate` calibrates its user first (30 patterns per finger: most of a
demonstration's time), and the grasp, rotation and pen scripts' modules and ``skill
seed`` run twice demonstrate the same users with the same seed. A session is a
deterministic function of the user and the random state, so the `shared_calibrations`
fixture (tests/conftest.py) hands out a copy of the first fit and leaves the random
source where a fresh session would.
"""

from __future__ import annotations

import contextlib
import copy
import pickle
from collections.abc import Iterator
from dataclasses import fields

import numpy as np
import pytest

from dexskill.devices.glove_calibration import GloveCalibration
from dexskill.devices.glove_emulator import EmulatedUser, calibrate
from dexskill.skills import starter

_SESSIONS: dict[bytes, tuple[GloveCalibration, dict[str, object]]] = {}
"""Per (user, random state, options): the calibration and the random state after it."""


def _calibrate_once(
    user: EmulatedUser, rng: np.random.Generator, *, n_patterns: int = 30, seed: int = 0
) -> GloveCalibration:
    """`calibrate`, its result reused for the same user, random state and options."""
    user_fields = {f.name: getattr(user, f.name) for f in fields(user)}
    key = pickle.dumps((user_fields, rng.bit_generator.state, n_patterns, seed))
    if key not in _SESSIONS:
        calibration = calibrate(user, rng, n_patterns=n_patterns, seed=seed)
        _SESSIONS[key] = calibration, rng.bit_generator.state
    calibration, state_after = _SESSIONS[key]
    rng.bit_generator.state = state_after
    return copy.deepcopy(calibration)


@contextlib.contextmanager
def calibrations_shared() -> Iterator[None]:
    """While open, `starter.demonstrate` reuses the sessions fitted before."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(starter, "calibrate", _calibrate_once)
        yield
