"""Typed reading of TOML tables, with errors that name the field.

Every loader in dexskill reads user TOML through these helpers, so that a bad
file gives one line saying which key is wrong and what is allowed.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from enum import Enum
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from dexskill.core.errors import ConfigError
from dexskill.core.io import read_text

E = TypeVar("E", bound=Enum)


MAX_MAGNITUDE = 1e6
"""The largest absolute value any number in user input may have, in SI units.

Nothing this library models (sizes, masses, forces, times) comes near it, and
it keeps every product and square of user numbers far from overflow.
"""


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file; a missing, unreadable, non-UTF-8 or malformed file raises `ConfigError`."""
    text = read_text(path, what="TOML file")
    return parse_toml(text, source=str(path))


def parse_toml(text: str, *, source: str) -> dict[str, Any]:
    """Parse TOML text; a syntax error raises `ConfigError` naming ``source``."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: malformed TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{source}: malformed TOML: nested too deeply") from None


def require(table: Mapping[str, Any], key: str, where: str) -> Any:
    """Return ``table[key]``, or raise naming the missing key."""
    if key not in table:
        raise ConfigError(f"{where}: missing key '{key}'")
    return table[key]


def as_float(
    value: Any,
    where: str,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    unit: str = "",
) -> float:
    """A finite real number within ``[minimum, maximum]`` (inclusive) and ``±MAX_MAGNITUDE``.

    Raises:
        ConfigError: not a number, not finite, or out of range; the message
            names ``where`` and the allowed range.
    """
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ConfigError(f"{where}: expected a number, got {_short(value)}")
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    if not math.isfinite(number):
        raise ConfigError(f"{where}: expected a finite number, got {_short(value)}")
    suffix = f" {unit}" if unit else ""
    # The field's own bounds first: they are the tighter, more telling ones.
    if minimum is not None and number < minimum:
        raise ConfigError(f"{where}: must be >= {minimum:g}{suffix}, got {number:g}")
    if maximum is not None and number > maximum:
        raise ConfigError(f"{where}: must be <= {maximum:g}{suffix}, got {number:g}")
    if abs(number) > MAX_MAGNITUDE:
        raise ConfigError(f"{where}: |value| must be <= {MAX_MAGNITUDE:g}{suffix}, got {number:g}")
    return number


def as_int(value: Any, where: str, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """An integer within ``[minimum, maximum]`` (inclusive)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ConfigError(f"{where}: expected an integer, got {_short(value)}")
    number = int(value)
    if minimum is not None and number < minimum:
        raise ConfigError(f"{where}: must be >= {minimum}, got {number}")
    if maximum is not None and number > maximum:
        raise ConfigError(f"{where}: must be <= {maximum}, got {number}")
    return number


def _short(value: Any) -> str:
    """``repr`` of a user value, cut so that an error stays one short line."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def as_vector(value: Any, where: str, length: int) -> NDArray[np.float64]:
    """A finite real vector of the given length."""
    if not isinstance(value, Sequence | np.ndarray) or isinstance(value, str):
        raise ConfigError(f"{where}: expected a list of {length} numbers, got {_short(value)}")
    if len(value) != length:
        raise ConfigError(f"{where}: expected {length} numbers, got {len(value)}")
    return np.array([as_float(v, f"{where}[{i}]") for i, v in enumerate(value)], dtype=float)


def as_enum(enum_type: type[E], value: Any, where: str) -> E:
    """An enum member chosen by its value; the message lists the allowed ones."""
    allowed = [member.value for member in enum_type]
    for member in enum_type:
        if member.value == value:
            return member
    listed = ", ".join(repr(a) for a in allowed)
    raise ConfigError(f"{where}: unknown value {_short(value)}; allowed: {listed}")


def reject_unknown(table: Mapping[str, Any], allowed: Sequence[str], where: str) -> None:
    """Raise on keys that the loader does not know (a typo would otherwise be ignored)."""
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        listed = ", ".join(sorted(allowed))
        raise ConfigError(f"{where}: unknown key {_short(unknown[0])}; allowed: {listed}")
