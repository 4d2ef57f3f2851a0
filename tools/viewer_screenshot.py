"""A screenshot of ``dexskill view``'s page, taken with headless Chromium: the README's picture.

    python tools/viewer_screenshot.py out/recording.h5 docs/img/viewer.png [--fraction 0.6]

It serves the replay on loopback, scrubs to ``--fraction`` of the recording,
waits for the page to draw and saves a 1280×800 PNG.
"""

from __future__ import annotations

import argparse
import os
import shutil
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from playwright.sync_api import sync_playwright

from dexskill.viewer import BindAddress, open_replay


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recording", type=Path)
    parser.add_argument("png", type=Path)
    parser.add_argument("--fraction", type=float, default=0.6, help="where on the timeline, 0 … 1")
    parser.add_argument("--chromium", default=shutil.which("chromium") or "/usr/bin/chromium")
    args = parser.parse_args()
    with open_replay(args.recording, address=BindAddress(port=8877)) as replay, sync_playwright() as pw:
        step = round(args.fraction * (replay.stream.n_steps - 1))
        replay.show_index(step)
        browser = pw.chromium.launch(executable_path=args.chromium, headless=True, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        page.goto(replay.url)
        page.wait_for_selector("canvas >> visible=true", timeout=60_000)
        # The software-WebGL notice, hidden by style: clicking it away stalls on a loaded machine.
        page.add_style_tag(content=".mantine-Notification-root { display: none !important; }")
        page.wait_for_timeout(3000)
        args.png.parent.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(args.png), timeout=180_000)  # software WebGL on a busy machine is slow
        browser.close()
    print(f"wrote {args.png} (step {step + 1} of {replay.stream.n_steps})")


if __name__ == "__main__":
    main()
