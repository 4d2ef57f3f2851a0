"""The live view drops frames for a slow page: the simulation's offers never wait for the drawing."""

from __future__ import annotations

import threading
import time

import pytest

from dexskill.sim import World, WorldConfig, load_object
from dexskill.viewer import BindAddress, LiveView
from dexskill.viewer.snapshot import Snapshot

PORT = 8951
FRAMES_TAKEN = 5


def test_a_stuck_page_drops_frames_and_never_stalls_the_simulation(monkeypatch: pytest.MonkeyPatch) -> None:
    world = World(load_object("bottle"), config=WorldConfig(compiled=False))
    view = LiveView(world, address=BindAddress(port=PORT), rate_hz=120.0)
    drawing, release = threading.Event(), threading.Event()
    show = view.scene.show

    def stuck_show(snap: Snapshot) -> None:  # the page hangs in its first frame until released
        drawing.set()
        release.wait(timeout=30.0)
        show(snap)

    monkeypatch.setattr(view.scene, "show", stuck_show)
    try:
        steps = 0
        while view.taken < FRAMES_TAKEN and steps < 20_000:
            world.step(1)
            steps += 1
            view.offer(world)
        # Every offer came back while the drawing thread was stuck in its first frame.
        assert drawing.wait(timeout=10.0)
        assert view.taken == FRAMES_TAKEN and view.drawn == 0
        assert view.offered == steps
        assert world.time_s == pytest.approx(steps * world.config.control_period_s, rel=1e-9)
        release.set()
        deadline = time.monotonic() + 10.0
        while view.drawn < 2 and time.monotonic() < deadline:
            time.sleep(0.01)
        # The stuck frame and then only the newest: the three taken in between were dropped.
        assert view.drawn == 2
    finally:
        release.set()
        view.close()
