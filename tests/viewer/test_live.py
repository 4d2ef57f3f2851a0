"""The live page's own process: it drops frames for a slow page, never slowing the run, and ends with it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from types import SimpleNamespace

import pytest

from dexskill.sim import World, WorldConfig, load_object
from dexskill.viewer import BindAddress, LiveView
from dexskill.viewer import live as live_module
from tests.viewer.test_address import _listening_on

PORT = 8951
FRAMES_TAKEN = 10
RATE_HZ = 120.0

pytestmark = pytest.mark.skipif(
    sys.platform != "linux", reason="stops processes and reads /proc and /dev/shm"
)


def _state(pid: int) -> str:
    """The process's state letter (R, S, T: stopped, Z: exited, waiting for its parent); "" when gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return ""


def _ended(pid: int) -> bool:
    return _state(pid) in ("", "Z")


def _wait(condition: Callable[[], bool], timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True


@pytest.fixture(scope="module")
def live() -> Iterator[tuple[LiveView, World]]:
    world = World(load_object("bottle"), config=WorldConfig(compiled=False))
    with LiveView(world, address=BindAddress(port=PORT), rate_hz=RATE_HZ) as view:
        yield view, world


def test_frames_are_taken_at_the_rate_asked_when_offers_come_less_than_twice_as_often(
    live: tuple[LiveView, World], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A slow run offers 1.44 frames a period: every period still gets one, not every other (a fake clock)."""
    view, world = live
    offer_s, n_offers = 1.0 / (1.44 * RATE_HZ), 1000
    clock = [time.monotonic() - 2 * n_offers * offer_s]  # ends in the past: the next test offers at once
    monkeypatch.setattr(live_module, "time", SimpleNamespace(monotonic=lambda: clock[0]))
    taken = view.taken
    for _ in range(n_offers):
        view.offer(world)
        clock[0] += offer_s
    rate_hz = (view.taken - taken) / (n_offers * offer_s)
    assert 0.95 * RATE_HZ <= rate_hz <= RATE_HZ + 1.0 / (n_offers * offer_s)


def test_a_stopped_page_drops_frames_and_the_simulation_steps_on(live: tuple[LiveView, World]) -> None:
    view, world = live

    def step() -> bool:
        world.step(1)
        view.offer(world)
        return view.drawn >= 1

    assert _wait(step, 30.0), "the page drew no frame"
    os.kill(view.process.pid, signal.SIGSTOP)  # the page hangs: a client too slow to take anything
    try:
        assert _wait(lambda: _state(view.process.pid) == "T", 10.0)
        drawn, taken, offered, time_s = view.drawn, view.taken, view.offered, world.time_s
        steps = 0
        while view.taken < taken + FRAMES_TAKEN:
            step()
            steps += 1
        # Every offer came back and the world stepped each time; the page drew nothing.
        assert view.offered == offered + steps
        assert world.time_s == pytest.approx(time_s + steps * world.config.control_period_s, rel=1e-9)
        assert view.drawn == drawn
    finally:
        os.kill(view.process.pid, signal.SIGCONT)
    # Woken, the page finishes the frame it was stopped in, if any, and draws the newest:
    # the others taken meanwhile were dropped.
    assert _wait(lambda: view.drawn > drawn, 10.0), "the page drew nothing once woken"
    time.sleep(0.3)
    assert view.drawn <= drawn + 2
    assert view.taken - view.drawn >= FRAMES_TAKEN - 2


def test_an_error_in_the_run_ends_the_page_s_process_and_frees_its_memory() -> None:
    world = World(None, config=WorldConfig(compiled=False))
    with (
        pytest.raises(RuntimeError, match="the run failed"),
        LiveView(world, address=BindAddress(port=PORT + 2)) as view,
    ):
        slot = Path("/dev/shm") / view._slot.name
        assert slot.exists() and view.process.is_alive()
        listening = _listening_on(view.port)  # the page's process keeps the loopback default
        assert listening and all(ip == "127.0.0.1" for ip in listening), listening
        raise RuntimeError("the run failed")
    assert view.process.exitcode == 0  # it stopped when asked, not terminated
    assert not slot.exists()


RUN = f"""
import time
from dexskill.cli.view import live_view
from dexskill.sim import World, WorldConfig
world = World(None, config=WorldConfig(compiled=False))
with live_view(True, "127.0.0.1", {PORT + 3}) as hook:
    hook.attach(world)
    print(hook.view.process.pid, hook.view._slot.name, flush=True)
    while True:
        world.step(1)
        hook.offer(world)
        time.sleep(0.005)
"""


@pytest.mark.parametrize("how", ["ctrl-c", "killed"])
def test_no_page_process_outlives_a_run_stopped_by_ctrl_c_or_killed(how: str, tmp_path: Path) -> None:
    """Ctrl-C reaches the run and its page (one process group); a killed run cannot close its page."""
    with (
        (tmp_path / "stderr.txt").open("w") as stderr,
        subprocess.Popen(
            [sys.executable, "-c", RUN],
            stdout=subprocess.PIPE,
            stderr=stderr,
            text=True,
            start_new_session=True,
        ) as run,
    ):
        try:
            assert run.stdout is not None
            line = run.stdout.readline()
            assert line, f"the run printed no page: {(tmp_path / 'stderr.txt').read_text()[-2000:]}"
            pid, slot = int(line.split()[0]), Path("/dev/shm") / line.split()[1]
            assert not _ended(pid)
            if how == "ctrl-c":
                os.killpg(run.pid, signal.SIGINT)  # what a terminal's Ctrl-C does
            else:
                run.kill()
            run.wait(timeout=60)
            assert _wait(lambda: _ended(pid), 20.0), f"the page's process {pid} outlived the run ({how})"
            if how == "ctrl-c":
                assert not slot.exists()  # closed by the run itself
        finally:
            if run.poll() is None:
                run.kill()
