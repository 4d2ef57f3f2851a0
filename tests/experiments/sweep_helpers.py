"""Small sweep specifications for the sweep tests, written into a test's folder."""

from __future__ import annotations

import os
from pathlib import Path

from dexskill.experiments.sweep_episode import EpisodeResult, run_episode
from dexskill.experiments.sweep_spec import EpisodeParams

SHORT = """
[[protocols.short.phase]]
direction = "cw"
until = "limit"
iterations = 4

[[protocols.short.phase]]
direction = "ccw"
until = "limit"
iterations = 4
"""

HOLD = """
[[protocols.hold.phase]]
direction = "stop"
until = "iterations"
iterations = 5000
"""


def write_spec(folder: Path, axes: str, *, head: str = "", extra: str = "", name: str = "spec.toml") -> Path:
    """A spec file with the short protocol (4 iterations each way) and a hold far longer than any test waits.

    Args:
        folder: where the file goes.
        axes: the ``[axes]`` table's lines.
        head: lines of the ``[sweep]`` table.
        extra: further tables (``[[variation]]``).
        name: the file's name.

    Returns:
        The file.
    """
    path = folder / name
    path.write_text(f"[sweep]\n{head}\n\n[axes]\n{axes}\n{extra}\n{SHORT}\n{HOLD}\n", encoding="utf-8")
    return path


def dying_episode(params: EpisodeParams, *, timeout_s: float, culprit: int, marker: Path) -> EpisodeResult:
    """`run_episode`, except that episode ``culprit`` kills its worker process (the OOM killer, a crash).

    Every process that dies touches ``marker`` first, once per death, so the test can count them.
    """
    if params.index == culprit:
        with marker.open("a") as f:
            f.write("x")
        os._exit(1)
    return run_episode(params, timeout_s=timeout_s)
