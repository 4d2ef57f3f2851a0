"""The viewer's tests share a short recording of the hand beside the bottle, and one headless Chromium."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dexskill.sim import Recorder, World, WorldConfig, load_object
from dexskill.viewer.rotation_series import record_rotation
from dexskill.viewer.virtual_contacts import PLANE_SERIES, POINT_SERIES, VirtualContacts
from tests.viewer.browser import chromium_path

N_STEPS = 40
SERIES_EVERY = 10
"""The recording's virtual contacts are written every this many steps, from step 10 on."""
SERIES_OFFSET_M = np.array([0.0, 0.004, 0.0])
TURN_RAD_PER_STEP = 0.01
"""The recording's object turn: truth i·0.01 rad at step i, the touch estimate 0.9 of it (NaN at step 10)."""
"""The recorded P_i lie this far from the commanded joints' pads [m], so that a replay tells them apart."""


def recorded_turn_rad(step: int) -> tuple[float, float]:
    """The truth and the touch estimate the recording holds for ``step`` [rad]."""
    truth = TURN_RAD_PER_STEP * step
    return truth, (float("nan") if step == SERIES_EVERY else 0.9 * truth)


def recorded_virtual(step: int, q_cmd: np.ndarray) -> VirtualContacts:
    """The virtual contacts the recording holds for ``step`` (a multiple of :data:`SERIES_EVERY`)."""
    base = VirtualContacts.of_commanded(q_cmd)
    return VirtualContacts(base.points_palm + SERIES_OFFSET_M * (step // SERIES_EVERY), base.planes_palm)


@pytest.fixture(scope="package")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """40 steps of the Allegro closing its fingers (uncompiled world, about a second to make).

    From step 10 on, every 10 steps, it holds the optional virtual contacts (:func:`recorded_virtual`)
    and the object's turn (:func:`recorded_turn_rad`).
    """
    path = tmp_path_factory.mktemp("viewer") / "recording.h5"
    world = World(load_object("bottle"), config=WorldConfig(compiled=False))
    hand = world.hand
    q_goal = np.clip(hand.home_pose + 0.4, hand.lower_limits, hand.upper_limits)
    with Recorder(path, mode="w") as recorder:
        recorder.begin_episode("close", attrs={**world.episode_attrs(), "force_n": 5.0})
        world.attach_recorder(recorder)
        world.command_joints(q_goal)
        for i in range(N_STEPS):
            world.step(1)
            if i >= SERIES_EVERY and i % SERIES_EVERY == 0:
                virtual = recorded_virtual(i, world.q_target)
                for name, value in ((POINT_SERIES, virtual.points_palm), (PLANE_SERIES, virtual.planes_palm)):
                    recorder.append_series(name, world.time_s, value, unit="m", frame="palm", description="-")
                record_rotation(recorder, world.time_s, *recorded_turn_rad(i))
    return path


@pytest.fixture(scope="package")
def old_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """5 steps without the optional series, as every recording before them."""
    path = tmp_path_factory.mktemp("viewer-old") / "old.h5"
    world = World(load_object("bottle"), config=WorldConfig(compiled=False))
    with Recorder(path, mode="w") as recorder:
        recorder.begin_episode("old", attrs=world.episode_attrs())
        world.attach_recorder(recorder)
        world.step(5)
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
