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

E = TypeVar("E", bound=Enum)


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file; a missing or malformed file raises `ConfigError`."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a directory, expected a TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: malformed TOML: {exc}") from None


def require(table: Mapping[str, Any], key: str, where: str) -> Any:
    """Return ``table[key]``, or raise naming the missing key."""
    if key not in table:
        raise ConfigError(f"{where}: missing key '{key}'")
    return table[key]


def as_float(value: Any, where: str, *, minimum: float | None = None) -> float:
    """A finite real number, optionally bounded below (inclusive)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{where}: expected a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ConfigError(f"{where}: expected a finite number, got {value!r}")
    if minimum is not None and number < minimum:
        raise ConfigError(f"{where}: must be >= {minimum:g}, got {number:g}")
    return number


def as_vector(value: Any, where: str, length: int) -> NDArray[np.float64]:
    """A finite real vector of the given length."""
    if not isinstance(value, Sequence | np.ndarray) or isinstance(value, str):
        raise ConfigError(f"{where}: expected a list of {length} numbers, got {value!r}")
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
    raise ConfigError(f"{where}: unknown value {value!r}; allowed: {listed}")


def reject_unknown(table: Mapping[str, Any], allowed: Sequence[str], where: str) -> None:
    """Raise on keys that the loader does not know (a typo would otherwise be ignored)."""
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        listed = ", ".join(sorted(allowed))
        raise ConfigError(f"{where}: unknown key '{unknown[0]}'; allowed: {listed}")
