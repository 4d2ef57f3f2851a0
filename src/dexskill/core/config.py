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
    """Read a TOML file.

    Args:
        path: the file.

    Returns:
        The parsed top-level table.

    Raises:
        ConfigError: the file is missing, unreadable, not UTF-8 or malformed.
    """
    text = read_text(path, what="TOML file")
    return parse_toml(text, source=str(path))


def parse_toml(text: str, *, source: str) -> dict[str, Any]:
    """Parse TOML text.

    Args:
        text: the TOML source.
        source: where the text came from, named in error messages.

    Returns:
        The parsed top-level table.

    Raises:
        ConfigError: a syntax error, or nesting too deep; the message names ``source``.
    """
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: malformed TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{source}: malformed TOML: nested too deeply") from None


def require(table: Mapping[str, Any], key: str, where: str) -> Any:
    """Look up a key that must be present.

    Args:
        table: the table read from TOML.
        key: the key wanted.
        where: the table's place in the file, for the message.

    Returns:
        ``table[key]``.

    Raises:
        ConfigError: the key is missing.
    """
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

    Args:
        value: the value read from TOML.
        where: the field's place in the file, for the message.
        minimum: the smallest allowed value, or None for no bound.
        maximum: the largest allowed value, or None for no bound.
        unit: the unit printed after numbers in the message (``"m"``, ``"N"``).

    Returns:
        The value as a float.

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
    """An integer within ``[minimum, maximum]`` (inclusive).

    Args:
        value: the value read from TOML (a bool is refused).
        where: the field's place in the file, for the message.
        minimum: the smallest allowed value, or None for no bound.
        maximum: the largest allowed value, or None for no bound.

    Returns:
        The value as an int.

    Raises:
        ConfigError: not an integer, or out of range.
    """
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
    """A finite real vector of the given length.

    Args:
        value: the list read from TOML.
        where: the field's place in the file, for the message.
        length: the number of entries required.

    Returns:
        The vector, shape ``(length,)``.

    Raises:
        ConfigError: not a list, the wrong length, or an entry that is not a
            finite number.
    """
    if not isinstance(value, Sequence | np.ndarray) or isinstance(value, str):
        raise ConfigError(f"{where}: expected a list of {length} numbers, got {_short(value)}")
    if len(value) != length:
        raise ConfigError(f"{where}: expected {length} numbers, got {len(value)}")
    return np.array([as_float(v, f"{where}[{i}]") for i, v in enumerate(value)], dtype=float)


def as_enum(enum_type: type[E], value: Any, where: str) -> E:
    """An enum member chosen by its value.

    Args:
        enum_type: the enum class.
        value: the value read from TOML.
        where: the field's place in the file, for the message.

    Returns:
        The member whose value equals ``value``.

    Raises:
        ConfigError: no member has that value; the message lists the allowed ones.
    """
    allowed = [member.value for member in enum_type]
    for member in enum_type:
        if member.value == value:
            return member
    listed = ", ".join(repr(a) for a in allowed)
    raise ConfigError(f"{where}: unknown value {_short(value)}; allowed: {listed}")


def reject_unknown(table: Mapping[str, Any], allowed: Sequence[str], where: str) -> None:
    """Refuse keys that the loader does not know (a typo would otherwise be ignored).

    Args:
        table: the table read from TOML.
        allowed: the keys the loader reads.
        where: the table's place in the file, for the message.

    Raises:
        ConfigError: a key outside ``allowed``; the message lists the allowed keys.
    """
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        listed = ", ".join(sorted(allowed))
        raise ConfigError(f"{where}: unknown key {_short(unknown[0])}; allowed: {listed}")
