"""Driving a viser page from headless Chromium (Playwright): the browser, and the page's inputs by label."""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

ARTIFACTS = Path(__file__).resolve().parents[2] / "out" / "viewer-tests"
"""Where the browser tests leave their screenshots."""


HIDE_NOTICES_CSS = ".mantine-Notification-root { display: none !important; }"
"""Hides viser's notices (the software-WebGL one covers part of the canvas)."""


def chromium_path() -> str | None:
    """Debian's chromium (``make sysdeps`` installs it), or ``$DEXSKILL_CHROMIUM``."""
    return os.environ.get("DEXSKILL_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")


def open_page(browser: Any, url: str) -> Any:
    """A 960×640 page at ``url`` once viser's canvas is up, the software-WebGL notice closed."""
    page = browser.new_page(viewport={"width": 960, "height": 640})
    page.goto(url)
    # The plots' canvases come and go with their folders: wait for one that is shown.
    page.wait_for_selector("canvas >> visible=true", timeout=60_000)
    # The software-WebGL notice is hidden by style: clicking it away stalls on a loaded machine.
    page.add_style_tag(content=HIDE_NOTICES_CSS)
    return page


def scene_box(page: Any) -> dict[str, float]:
    """The bounding box of the 3-D canvas: the largest canvas shown (the plots' are smaller)."""
    boxes = [b for c in page.locator("canvas >> visible=true").all() if (b := c.bounding_box())]
    return max(boxes, key=lambda b: b["width"] * b["height"])


def row_input(page: Any, label: str) -> Any:
    """The number box beside the GUI input labelled ``label``."""
    row = page.locator("div.mantine-Flex-root", has=page.get_by_text(label, exact=True))
    return row.last.locator("input:not([type=hidden])").first


def set_number(page: Any, label: str, value: float) -> None:
    """Type ``value`` into the input labelled ``label`` and commit it."""
    box = row_input(page, label)
    box.fill(f"{value:.3f}")
    box.press("Enter")


def wait_for(condition: Callable[[], bool], timeout_s: float, what: str) -> float:
    """Poll until ``condition`` holds; the seconds it took. Fails naming ``what`` after ``timeout_s``."""
    start = time.monotonic()
    while not condition():
        if time.monotonic() - start > timeout_s:
            pytest.fail(f"{what} did not happen within {timeout_s} s")
        time.sleep(0.005)
    return time.monotonic() - start


def canvas_contrast(png: bytes) -> tuple[float, int]:
    """The screenshot's grey-level standard deviation and its number of distinct colours."""
    import io

    from PIL import Image

    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    colours = np.unique(image.reshape(-1, 3)[::7], axis=0)
    return float(image.mean(axis=2).std()), len(colours)
