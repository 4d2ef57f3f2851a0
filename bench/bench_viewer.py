"""Speed of a run with the live web viewer attached, against the same run without it; replay's opening.

1. ``run_rotation`` on a shipped object (the paper's protocol, same seed) in one
   process, alternately: the baseline with no viewer, and with
   :class:`dexskill.viewer.LiveView` fed every sample while one headless Chromium
   (Playwright, software WebGL) shows the page. Each is repeated (``--repeats``)
   and the best run reported: on a shared machine noise only adds time. Reports
   simulated over wall time (× real time), the ratio of the two, and the frames
   the viewer sent a second, against the issue's targets (≥ 5× real time with the
   viewer, ≥ 20 Hz).
2. Opening the replay of a synthetic 10-minute recording (200,000 steps at
   333 Hz): ``open_replay`` until the page can be served, against reading the
   episode whole with ``load_episode`` (target ≤ 3 s).

    python bench/bench_viewer.py [--object bottle] [--repeats 3] [--viewport 1280x800] [--skip-replay]
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from playwright.sync_api import Page, sync_playwright

from dexskill.control.virtual_contact import VirtualContactController
from dexskill.experiments.inhand_rotation import RotationOptions, run_rotation
from dexskill.experiments.rotation_run import Sample
from dexskill.sim import Recorder, World, WorldConfig, load_episode, load_object
from dexskill.sim.step_schema import FIELD_NAMES
from dexskill.viewer import BindAddress, LiveView, open_replay

REAL_TIME_TARGET = 5.0
RATE_TARGET_HZ = 20.0
OPEN_TARGET_S = 3.0


def rotation(name: str, page: Page | None, port: int) -> tuple[float, float, LiveView | None]:
    """One run: (simulated [s], wall [s] without the page's loading, the view or None)."""
    spec, options = load_object(name), RotationOptions(seed=0)
    views: list[LiveView] = []
    load_s = [0.0]

    def prepare(world: World) -> None:
        if page is None:
            return
        opened = time.perf_counter()
        view = LiveView(world, address=BindAddress(port=port))
        views.append(view)
        page.goto(view.url)
        page.wait_for_selector("canvas >> visible=true", timeout=60_000)
        deadline = time.monotonic() + 30
        while view.server.n_clients() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        load_s[0] = time.perf_counter() - opened

    def on_sample(world: World, sample: Sample) -> None:
        if views:
            views[0].offer(world, values=(sample.epsilon, sample.friction_margin_n))

    start = time.perf_counter()

    def on_controller(controller: VirtualContactController) -> None:
        if views:  # the page shows its virtual contacts and takes its grip force, as rotate --view
            views[0].bind(controller)

    run = run_rotation(spec, options, prepare=prepare, on_sample=on_sample, on_controller=on_controller)
    wall_s = time.perf_counter() - start - load_s[0]
    view = views[0] if views else None
    if view is not None:
        view.close()
    return run.samples[-1].time_s, wall_s, view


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
    parser.add_argument("--skip-replay", action="store_true")
    args = parser.parse_args()
    width, height = (int(v) for v in args.viewport.split("x"))
    run_rotation(load_object(args.object), RotationOptions(seed=0))  # warm-up: kernels, plan cache
    base: list[tuple[float, float]] = []
    live: list[tuple[float, float, LiveView]] = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=args.chromium, headless=True, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": width, "height": height})
        for _ in range(args.repeats):
            sim_s, wall_s, _ = rotation(args.object, None, args.port)
            base.append((sim_s, wall_s))
            sim_s, wall_s, view = rotation(args.object, page, args.port)
            assert view is not None
            live.append((sim_s, wall_s, view))
            page.goto("about:blank")
        browser.close()
    b_sim, b_wall = min(base, key=lambda r: r[1])
    l_sim, l_wall, view = min(live, key=lambda r: r[1])
    b_rt, l_rt, rate_hz = b_sim / b_wall, l_sim / l_wall, view.drawn / l_wall
    print(f"# Live viewer against no viewer ({args.object}; {platform.machine()}, {os.cpu_count()} cores; ")
    print(f"headless Chromium {width}×{height}, software WebGL; best of {args.repeats})\n")
    print("| run | simulated [s] | wall [s] | × real time | viewer frames | viewer [Hz] |")
    print("|---|---|---|---|---|---|")
    print(f"| no viewer (baseline) | {b_sim:.2f} | {b_wall:.2f} | {b_rt:.1f} | – | – |")
    print(
        f"| live viewer, 1 client | {l_sim:.2f} | {l_wall:.2f} | {l_rt:.1f} | "
        f"{view.drawn} sent of {view.offered} offered | {rate_hz:.1f} |"
    )
    print(
        f"\nratio (viewer / baseline, × real time): {l_rt / b_rt:.3f}; all walls [s]: baseline "
        f"{[round(w, 2) for _, w in base]}, viewer {[round(w, 2) for _, w, _ in live]}"
    )
    print(
        f"targets: ≥ {REAL_TIME_TARGET:g}× real time {'met' if l_rt >= REAL_TIME_TARGET else 'MISSED'}; "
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
