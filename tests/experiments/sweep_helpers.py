"""Small sweep specifications for the sweep tests, written into a test's folder."""

from __future__ import annotations

from pathlib import Path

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
