"""A task's support can take the object again (placing it): ``Task.hold_again_at_s``."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from dexskill.core.errors import ConfigError
from dexskill.devices.glove_emulator import EmulatedUser, GloveEmulator, Motion, calibrate
from dexskill.experiments.acquisition import acquire, acquisition_world, get_task
from dexskill.experiments.allegro_mapping import HUMAN_OPEN_DEG
from dexskill.sim import World, load_object


def _held_per_sample(release_at_s: float | None, hold_again_at_s: float | None) -> list[tuple[float, bool]]:
    """Run an open hand for 0.6 s by the bottle; when the weld holds it, per sample."""
    rng = np.random.default_rng(3)
    user = EmulatedUser.random(rng)
    open_ = np.deg2rad(HUMAN_OPEN_DEG)
    task = replace(
        get_task("grasp-and-lift"),
        release_at_s=release_at_s,
        hold_again_at_s=hold_again_at_s,
        motion=Motion(np.array([0.0, 0.6]), np.stack([open_, open_])),
    )
    world = acquisition_world(load_object("bottle"), np.random.default_rng(0))
    held: list[tuple[float, bool]] = []

    def on_sample(w: World) -> None:
        held.append((w.time_s, w.object_held))

    glove = GloveEmulator(user, task.motion, np.random.default_rng(1))
    # The weld's timing is the subject, not the calibration's accuracy: one weight decay, no cross-validation.
    calibration = calibrate(user, rng, n_patterns=10, alpha=1e-2)
    acquire(glove, calibration, world, task=task, on_sample=on_sample)
    return held


def test_the_support_takes_the_object_again_at_hold_again() -> None:
    held = _held_per_sample(0.05, 0.45)
    # Released at 0.05 s, the weld softens for 0.3 s, then is gone until 0.45 s.
    assert all(h for t, h in held if t < 0.3)
    assert not any(h for t, h in held if 0.37 < t < 0.45)
    assert all(h for t, h in held if t > 0.47)


def test_hold_again_needs_a_release_before_it() -> None:
    with pytest.raises(ConfigError, match="hold_again_at_s"):
        replace(get_task("grasp-and-lift"), hold_again_at_s=1.0)  # released at 1.8 s
    with pytest.raises(ConfigError, match="hold_again_at_s"):
        replace(get_task("grasp-and-lift"), release_at_s=None, hold_again_at_s=1.0)
