"""The viewer's tests share a short recording of the hand beside the bottle, and one headless Chromium."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dexskill.sim import Recorder, World, WorldConfig, load_object
from tests.viewer.browser import chromium_path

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


@pytest.fixture(scope="package")
def browser() -> Iterator[Any]:
    """One headless Chromium for the package's browser tests; skipped where none is installed."""
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    path = chromium_path()
    if path is None:
        pytest.skip("no chromium on PATH: `make sysdeps` installs it with apt where it runs as root")
    with sync_api.sync_playwright() as pw:
        instance = pw.chromium.launch(executable_path=path, headless=True, args=["--no-sandbox"])
        yield instance
        instance.close()
