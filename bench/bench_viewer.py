"""Speed of a run with the live web viewer attached, against the same run without it; replay's opening.

1. ``run_rotation`` on a shipped object (the paper's protocol, same seed) in one
   process, alternately: the baseline with no viewer, and with
   :class:`dexskill.viewer.LiveView` fed every sample while one headless Chromium
   (Playwright, software WebGL) shows the page. Each is repeated (``--repeats``)
   and the best run reported: on a shared machine noise only adds time. Reports
   simulated over wall time (× real time), the ratio of the two, and the frames
   the viewer sent a second, against the issue's targets (≥ 5× real time with the
   viewer, ≥ 20 Hz). The page's software WebGL shares the cores with the physics,
   so a live run also reports Chromium's and the viewer's CPU [cores] (psutil; the
   page's own process and this one's threads but the simulation's), the frames
   the page rendered a second, and the simulation thread's wall split (Linux's
   schedstat): on a core, waiting for one, blocked (the GIL).
   Chromium runs as root, as a user (no CAP_SYS_NICE) and at ``--browser-nice``.
2. Opening the replay of a synthetic 10-minute recording (200,000 steps at
   333 Hz): ``open_replay`` until the page can be served, against reading the
   episode whole with ``load_episode`` (target ≤ 3 s).

    python bench/bench_viewer.py [--object bottle] [--repeats 3] [--viewport 1280x800] [--browser-nice 10]
        [--skip-replay]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import shutil
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import psutil
from playwright.sync_api import Browser, Page, Playwright, sync_playwright

from dexskill.control.virtual_contact import VirtualContactController
from dexskill.experiments.inhand_rotation import RotationOptions, run_rotation
from dexskill.experiments.rotation_run import Sample
from dexskill.sim import Recorder, World, WorldConfig, load_episode, load_object
from dexskill.sim.step_schema import FIELD_NAMES
from dexskill.viewer import BindAddress, LiveView, open_replay

REAL_TIME_TARGET = 5.0
RATE_TARGET_HZ = 20.0
OPEN_TARGET_S = 3.0


FRAME_COUNTER_JS = """(() => { const raf = window.requestAnimationFrame.bind(window); const period_ms = %f;
let next = 0; window.__frames = 0;
window.requestAnimationFrame = (cb) => raf(function tick(t) {
  if (t < next) { raf(tick); return; }
  next = Math.max(next + period_ms, t); window.__frames++; cb(t); }); })();"""
"""Counts the page's animation frames (three.js renders the scene once a frame), at most one per period."""


@dataclass(frozen=True)
class Run:
    """One run: simulated and wall time [s] (the page's loading not counted), and, live, CPU shares."""

    sim_s: float
    wall_s: float
    physics_s: tuple[float, float] = (float("nan"), float("nan"))
    """The simulation thread's time on a core and waiting for one [s] (Linux's schedstat)."""
    view: LiveView | None = None
    chromium_cores: float = float("nan")
    viewer_cores: float = float("nan")
    """The viewer: the page's process (drawing, viser's server), this process's other threads."""
    page_hz: float = float("nan")
    """Frames the page rendered a second."""

    @property
    def real_time(self) -> float:
        """× real time."""
        return self.sim_s / self.wall_s

    @property
    def split(self) -> str:
        """The simulation thread's wall: on a core, waiting for a core, and blocked (the GIL) [s]."""
        on_s, queued_s = self.physics_s
        return f"{on_s:.2f} / {queued_s:.2f} / {self.wall_s - on_s - queued_s:.2f}"


def cpu_s(processes: list[psutil.Process]) -> float:
    """User and system CPU of ``processes`` and their children, those ended and reaped included [s]."""
    total = 0.0
    for process in processes:
        for p in [process, *process.children(recursive=True)]:
            try:
                times = p.cpu_times()
            except psutil.Error:  # a renderer that has just ended
                continue
            total += times.user + times.system + times.children_user + times.children_system
    return total


def sched_s() -> tuple[float, float]:
    """The calling thread's time on a core and runnable, waiting for one, so far [s]; NaN off Linux."""
    path = Path(f"/proc/self/task/{threading.get_native_id()}/schedstat")
    if not path.exists():
        return float("nan"), float("nan")
    on_ns, queued_ns, _ = path.read_text().split()
    return int(on_ns) / 1e9, int(queued_ns) / 1e9


def other_threads_s() -> float:
    """CPU of every thread of this process but the calling one [s]."""
    me = threading.get_native_id()
    return sum(t.user_time + t.system_time for t in psutil.Process().threads() if t.id != me)


def page_cpu_s(view: LiveView) -> float:
    """User and system CPU of the live page's own process so far [s]."""
    times = psutil.Process(view.process.pid).cpu_times()
    return times.user + times.system


def rotation(name: str, page: Page | None, port: int, chromium: list[psutil.Process]) -> Run:
    """One run of the rotation, with the live view on ``page`` or without one."""
    spec, options = load_object(name), RotationOptions(seed=0)
    views: list[LiveView] = []
    marks: dict[str, float] = {}

    def prepare(world: World) -> None:
        if page is not None:
            view = LiveView(world, address=BindAddress(port=port))
            views.append(view)
            page.goto(view.url)
            page.wait_for_selector("canvas >> visible=true", timeout=60_000)
            deadline = time.monotonic() + 30
            while view.n_clients() == 0 and time.monotonic() < deadline:
                time.sleep(0.05)
            marks["frames"] = float(page.evaluate("window.__frames"))
        on_s, queued_s = sched_s()
        viewer_s = other_threads_s() + (page_cpu_s(views[0]) if views else 0.0)
        marks.update(chromium=cpu_s(chromium), viewer=viewer_s, on=on_s, queued=queued_s)
        marks["wall"] = time.perf_counter()

    def on_sample(world: World, sample: Sample) -> None:
        if views:
            views[0].offer(world, values=(sample.epsilon, sample.friction_margin_n))

    def on_controller(controller: VirtualContactController) -> None:
        if views:  # the page shows its virtual contacts and takes its grip force, as rotate --view
            views[0].bind(controller)

    run = run_rotation(spec, options, prepare=prepare, on_sample=on_sample, on_controller=on_controller)
    wall_s = time.perf_counter() - marks["wall"]
    on_s, queued_s = sched_s()
    physics_s = (on_s - marks["on"], queued_s - marks["queued"])
    sim_s = run.samples[-1].time_s
    if page is None:
        return Run(sim_s, wall_s, physics_s)
    view = views[0]
    chromium_s = cpu_s(chromium) - marks["chromium"]
    viewer_s = other_threads_s() + page_cpu_s(view) - marks["viewer"]
    frames = float(page.evaluate("window.__frames")) - marks["frames"]
    view.close()
    page.goto("about:blank")
    return Run(sim_s, wall_s, physics_s, view, chromium_s / wall_s, viewer_s / wall_s, frames / wall_s)


def launch(
    pw: Playwright, executable: str, nice: int, *, as_user: bool
) -> tuple[Browser, list[psutil.Process]]:
    """Headless Chromium at ``nice`` and its processes; ``as_user``: unable to raise its own priority.

    Run as root, Chromium gives its GPU process (which renders the page's WebGL in
    software here) and its browser process nice -8, ahead of the physics; a user's
    browser cannot. ``as_user`` runs it without CAP_SYS_NICE (``setpriv``), as a user's.
    """
    before = {p.pid for p in psutil.Process().children(recursive=True)}
    drop = "setpriv --bounding-set -sys_nice --inh-caps -sys_nice " if as_user and os.geteuid() == 0 else ""
    wrapper = Path(tempfile.mkdtemp()) / "chromium"
    wrapper.write_text(f'#!/bin/sh\nexec {drop}nice -n {nice} "{executable}" "$@"\n')
    wrapper.chmod(0o755)
    browser = pw.chromium.launch(executable_path=str(wrapper), headless=True, args=["--no-sandbox"])
    # Playwright's driver starts it, a grandchild; its helpers (GPU, zygotes, renderers: "--type=...")
    # are its children, some started later.
    new = [p for p in psutil.Process().children(recursive=True) if p.pid not in before]
    return browser, [p for p in new if not any(a.startswith("--type=") for a in p.cmdline())]


def nices(processes: list[psutil.Process]) -> list[int]:
    """The nice of ``processes`` and of their children, sorted."""
    found = set()
    for process in processes:
        for p in [process, *process.children(recursive=True)]:
            with contextlib.suppress(psutil.Error):
                found.add(p.nice())
    return sorted(found)


def ten_minute_recording(path: Path) -> None:
    """A recording of 200,000 steps of the hand and the bottle, each step a copy of one real step."""
    world = World(load_object("bottle"), config=WorldConfig(compiled=False))
    world.step(5)
    record = world.step_record()
    values = [getattr(record, name) for name in FIELD_NAMES]
    with Recorder(path, mode="w", chunk_steps=1000) as recorder:
        recorder.begin_episode("ten-minutes", attrs=world.episode_attrs())
        for i in range(200_000):
            values[0] = i * 0.003
            recorder.append_values(values)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--object", default="bottle")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--viewport", default="1280x800", help="the browser's page size, WxH [px]")
    parser.add_argument("--chromium", default=shutil.which("chromium") or "/usr/bin/chromium")
    parser.add_argument("--port", type=int, default=8811)
    parser.add_argument(
        "--browser-nice", type=int, default=10, help="also run with Chromium under this nice (0: not)"
    )
    parser.add_argument(
        "--page-fps",
        type=float,
        default=0.0,
        help="at most this many frames a second rendered (0: as many as it can)",
    )
    parser.add_argument("--skip-replay", action="store_true")
    args = parser.parse_args()
    width, height = (int(v) for v in args.viewport.split("x"))
    run_rotation(load_object(args.object), RotationOptions(seed=0))  # warm-up: kernels, plan cache
    load_before = os.getloadavg()
    # (what the row says, nice, as a user): root's unrestricted Chromium only where this runs as root.
    levels = [("as root", 0, False)] if os.geteuid() == 0 else []
    levels += [("nice 0", 0, True)] + (
        [(f"nice {args.browser_nice}", args.browser_nice, True)] if args.browser_nice > 0 else []
    )
    base: list[Run] = []
    live: dict[str, list[Run]] = {n: [] for n, _, _ in levels}
    with sync_playwright() as pw:
        browsers = {n: launch(pw, args.chromium, nice, as_user=user) for n, nice, user in levels}
        pages: dict[str, Page] = {}
        for n, (browser, _) in browsers.items():
            pages[n] = browser.new_page(viewport={"width": width, "height": height})
            pages[n].add_init_script(
                FRAME_COUNTER_JS % (1000.0 / args.page_fps if args.page_fps > 0 else 0.0)
            )
        for _ in range(args.repeats):
            base.append(rotation(args.object, None, args.port, []))
            for n, _, _ in levels:
                live[n].append(rotation(args.object, pages[n], args.port, browsers[n][1]))
        niced = {n: nices(browsers[n][1]) for n, _, _ in levels}
        for browser, _ in browsers.values():
            browser.close()
    load_after = os.getloadavg()
    b = min(base, key=lambda r: r.wall_s)
    print(f"# Live viewer against no viewer ({args.object}; {platform.machine()}, {os.cpu_count()} cores; ")
    cap = f", the page's frames capped at {args.page_fps:g} a second" if args.page_fps > 0 else ""
    print(f"headless Chromium {width}×{height}, software WebGL{cap}; best of {args.repeats})\n")
    print(
        f"load average before {load_before[0]:.2f}, after {load_after[0]:.2f}; Chromium's nice values: ",
        end="",
    )
    print("; ".join(f"{n}: {niced[n]}" for n, _, _ in levels) + "\n")
    print(
        "| run | simulated [s] | wall [s] | × real time | viewer frames | viewer [Hz] "
        "| page frames [Hz] | Chromium [cores] | viewer [cores] |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    print(
        f"| no viewer (baseline) | {b.sim_s:.2f} | {b.wall_s:.2f} | {b.real_time:.1f} | – | – | – | – | – |"
    )
    rows = []
    for n, _, _ in levels:
        r = min(live[n], key=lambda run: run.wall_s)
        assert r.view is not None
        rate_hz = r.view.drawn / r.wall_s
        rows.append((n, r, rate_hz))
        print(
            f"| live viewer, 1 client, Chromium {n} | {r.sim_s:.2f} | {r.wall_s:.2f} "
            f"| {r.real_time:.1f} | "
            f"{r.view.drawn} sent of {r.view.offered} offered | {rate_hz:.1f} | {r.page_hz:.1f} | "
            f"{r.chromium_cores:.2f} | {r.viewer_cores:.2f} |"
        )
    print(f"\nall walls [s]: baseline {[round(r.wall_s, 2) for r in base]}", end="")
    for n, _, _ in levels:
        print(f"; Chromium {n} {[round(r.wall_s, 2) for r in live[n]]}", end="")
    print()
    print(
        "simulation thread's wall, on a core / waiting for a core / blocked (the GIL) [s]: "
        f"baseline {b.split}; " + "; ".join(f"Chromium {n} {r.split}" for n, r, _ in rows)
    )
    for n, r, rate_hz in rows:
        print(
            f"Chromium {n}: ratio (viewer / baseline, × real time) {r.real_time / b.real_time:.3f}; "
            f"targets: ≥ {REAL_TIME_TARGET:g}× real time "
            f"{'met' if r.real_time >= REAL_TIME_TARGET else 'MISSED'}; "
            f"≥ {RATE_TARGET_HZ:g} Hz {'met' if rate_hz >= RATE_TARGET_HZ else 'MISSED'}"
        )
    if args.skip_replay:
        return
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "ten-minutes.h5"
        ten_minute_recording(path)
        size_mb = path.stat().st_size / 1e6
        start = time.perf_counter()
        replay = open_replay(path, address=BindAddress(port=args.port))
        open_s = time.perf_counter() - start
        replay.close()
        start = time.perf_counter()
        load_episode(path)
        whole_s = time.perf_counter() - start
    print(f"\n# Replay of a 10-minute recording (200,000 steps, {size_mb:.0f} MB)\n")
    print("| what | wall [s] |\n|---|---|")
    print(f"| open_replay (streamed) | {open_s:.2f} |\n| load_episode (whole, baseline) | {whole_s:.2f} |")
    print(
        f"\nratio (streamed / whole): {open_s / whole_s:.3f}; target ≤ {OPEN_TARGET_S:g} s "
        f"{'met' if open_s <= OPEN_TARGET_S else 'MISSED'}"
    )


if __name__ == "__main__":
    main()
