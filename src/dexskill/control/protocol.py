"""Scripted direction commands: a protocol of rotation phases, from code or a TOML file.

A :class:`Phase` turns one way for a number of iterations or until the
workspace limit; a protocol is a tuple of phases, seed 001 §IV's is
:data:`PAPER_PROTOCOL`; :func:`load_protocol` reads one from TOML (the format
is in docs/rotation.md). Live commands come from any iterable of
:class:`~dexskill.control.Direction` instead.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dexskill.control.direction import Direction
from dexskill.core.config import load_toml
from dexskill.core.errors import ConfigError

MAX_PHASE_ITERATIONS = 100_000
"""The most iterations one phase may have: 100 minutes at 60 ms an iteration (a phase of
10^20 would run a ``stop`` or ``until = "iterations"`` phase for ever)."""


@dataclass(frozen=True)
class Phase:
    """One rotation phase: a direction, until the workspace limit or for a number of iterations.

    Attributes:
        direction: which way it turns.
        until_limit: end at the workspace limit (with ``iterations`` as a cap), or after ``iterations``.
        iterations: the count, or the cap.

    Raises:
        ConfigError: fewer than one iteration or more than :data:`MAX_PHASE_ITERATIONS`, or a stop
            phase until the limit.
    """

    direction: Direction
    until_limit: bool = True
    iterations: int = 200

    def __post_init__(self) -> None:
        if self.iterations < 1:
            raise ConfigError(f"a phase needs at least one iteration, got {self.iterations}")
        if self.iterations > MAX_PHASE_ITERATIONS:
            raise ConfigError(
                f"a phase has at most {MAX_PHASE_ITERATIONS} iterations "
                f"(100 min at 60 ms each), got {self.iterations}"
            )
        if self.direction is Direction.STOP and self.until_limit:
            raise ConfigError("a stop phase cannot run until the workspace limit; give iterations")


PAPER_PROTOCOL = (Phase(Direction.CW), Phase(Direction.CCW, iterations=400))
"""Seed 001 §IV: clockwise until the limit, then counter-clockwise until the limit."""


def protocol_from_dict(data: dict[str, Any], *, source: str = "protocol") -> tuple[Phase, ...]:
    """The phases of a protocol read from TOML.

    Args:
        data: the parsed TOML, with a ``phase`` list of tables (direction, until, iterations).
        source: what heads every message (the file's path).

    Returns:
        The phases, in order.

    Raises:
        ConfigError: no phase, an unknown key, or an invalid value; the message names the phase.
    """
    phases = data.get("phase")
    if not isinstance(phases, list) or not phases:
        raise ConfigError(f"{source}: needs at least one [[phase]] table")
    out = []
    for i, entry in enumerate(phases):
        where = f"{source}: phase {i + 1}"
        if not isinstance(entry, dict):
            raise ConfigError(f"{where}: must be a table")
        unknown = set(entry) - {"direction", "until", "iterations"}
        if unknown:
            raise ConfigError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}")
        if "direction" not in entry or not isinstance(entry["direction"], str):
            raise ConfigError(f"{where}: direction must be one of cw, ccw, stop")
        direction = Direction.parse(entry["direction"])
        until = entry.get("until", "limit" if direction is not Direction.STOP else "iterations")
        if until not in ("limit", "iterations"):
            raise ConfigError(f"{where}: until must be 'limit' or 'iterations', got {until!r}")
        iterations = entry.get("iterations", 200)
        if not isinstance(iterations, int) or isinstance(iterations, bool):
            raise ConfigError(f"{where}: iterations must be an integer, got {iterations!r}")
        try:
            out.append(Phase(direction, until == "limit", iterations))
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
    return tuple(out)


def load_protocol(path: Path) -> tuple[Phase, ...]:
    """The phases of a direction-protocol TOML file (``[[phase]]`` tables: direction, until, iterations).

    Args:
        path: the TOML file.

    Returns:
        The phases, in order.

    Raises:
        ConfigError: the file is unreadable or malformed, or a phase is invalid; the message names it.
    """
    return protocol_from_dict(load_toml(path), source=str(path))
