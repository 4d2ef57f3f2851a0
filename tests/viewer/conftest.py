"""A short recording of the hand moving beside the bottle, shared by the viewer's tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dexskill.sim import Recorder, World, WorldConfig, load_object

N_STEPS = 40


@pytest.fixture(scope="package")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """40 steps of the Allegro closing its fingers (uncompiled world, about a second to make)."""
    path = tmp_path_factory.mktemp("viewer") / "recording.h5"
    world = World(load_object("bottle"), config=WorldConfig(compiled=False))
    hand = world.hand
    q_goal = np.clip(hand.home_pose + 0.4, hand.lower_limits, hand.upper_limits)
    with Recorder(path, mode="w") as recorder:
        recorder.begin_episode("close", attrs={**world.episode_attrs(), "force_n": 5.0})
        world.attach_recorder(recorder)
        world.command_joints(q_goal)
        world.step(N_STEPS)
    return path
