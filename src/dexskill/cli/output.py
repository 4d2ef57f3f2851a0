"""How commands talk: one JSON document on stdout, everything else on stderr.

The stderr console never interprets Rich markup, so a user's text (an object
called ``[/x]``) prints as typed. Progress bars show only on a terminal and
never under ``--json``.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TaskProgressColumn, TextColumn, TimeElapsedColumn

T = TypeVar("T")

JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON document on stdout.")]
"""The ``--json`` option every command takes: stdout then holds one JSON document and nothing else."""

err = Console(stderr=True, markup=False, highlight=False, emoji=False)

_saved: list[Path] = []


def _clean(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    return value


def clean_json(value: Any) -> Any:
    """``value`` with NaN and inf replaced by ``None`` (JSON has neither).

    Args:
        value: a float, or dicts, lists and tuples of them (tuples become lists); anything else is kept.

    Returns:
        The cleaned value.
    """
    return _clean(value)


def json_text(document: dict[str, Any]) -> str:
    """A JSON document as indented text, NaN and inf as null, ending in a newline.

    Args:
        document: the document.

    Returns:
        Its text.
    """
    return json.dumps(_clean(document), indent=2, allow_nan=False) + "\n"


def print_json(document: dict[str, Any]) -> None:
    """Print one JSON document on stdout; NaN and inf become null.

    Args:
        document: the document, on one line.
    """
    sys.stdout.write(json.dumps(_clean(document), allow_nan=False) + "\n")
    sys.stdout.flush()


def one_line(text: str) -> str:
    """A message folded onto one line (an error must be one line on stderr).

    Args:
        text: the message.

    Returns:
        Its words joined by single spaces.
    """
    return " ".join(text.split())


def note_saved(path: Path) -> None:
    """Remember an output the command has written (or is writing), to name it if interrupted.

    Args:
        path: the output file or folder.
    """
    if path not in _saved:
        _saved.append(path)


def saved_outputs() -> list[Path]:
    """The outputs noted so far that exist on disk."""
    return [p for p in _saved if p.exists()]


def track(items: Sequence[T], description: str, *, quiet: bool = False) -> Iterator[T]:
    """Iterate ``items`` under a `progress` bar (for a loop whose length is known).

    Args:
        items: what to iterate.
        description: the bar's label.
        quiet: no bar (under ``--json``).

    Yields:
        Each item in turn.
    """
    with progress(quiet=quiet) as bar:
        yield from bar.track(items, description=description)


def progress(*, quiet: bool = False) -> Progress:
    """A Rich progress bar on stderr, disabled under ``--json`` (``quiet``) or off a terminal.

    Args:
        quiet: disable the bar (under ``--json``).

    Returns:
        The bar, to use as a context manager.
    """
    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TaskProgressColumn(),
        TimeElapsedColumn(),
        console=err,
        transient=True,
        disable=quiet or not err.is_terminal,
    )
