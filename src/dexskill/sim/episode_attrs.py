"""An episode's name and attributes, checked before the recorder writes them.

A name must be a valid HDF5 group name; attributes are str, int, float or bool
under names the recorder does not write itself (:data:`RESERVED_EPISODE_ATTRS`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from dexskill.core.errors import ConfigError

#: Episode attributes the recorder writes itself; user attrs may not use these names.
RESERVED_EPISODE_ATTRS = ("n_steps", "complete")

AttrValue = str | int | float | bool
"""What an episode attribute may hold."""


def check_episode_name(name: object) -> str:
    """An episode's group name, checked.

    Args:
        name: the name the caller gave.

    Returns:
        The name, unchanged.

    Raises:
        ConfigError: not a non-empty string, or not a valid HDF5 group name.
    """
    if not isinstance(name, str) or not name:
        raise ConfigError(f"episode name must be a non-empty string, got {name!r}")
    if "/" in name or "\x00" in name or name in (".", ".."):
        raise ConfigError(
            f"episode name {name!r} is not a valid HDF5 group name: it may not contain '/' or NUL "
            "nor be '.' or '..'"
        )
    return name


def check_attrs(attrs: Mapping[str, Any] | None) -> dict[str, AttrValue]:
    """User attributes as plain Python scalars.

    Args:
        attrs: attribute names to values, or None for none.

    Returns:
        A new dict, numpy scalars turned into Python ones.

    Raises:
        ConfigError: not a mapping, or a key that is empty, not a string or reserved, or a
            value of another type; the message names the key.
    """
    if attrs is None:
        return {}
    if not isinstance(attrs, Mapping):
        raise ConfigError(f"attrs must be a mapping of str to str, int, float or bool, got {type(attrs)}")
    checked: dict[str, AttrValue] = {}
    for key, value in attrs.items():
        if not isinstance(key, str) or not key:
            raise ConfigError(f"attribute names must be non-empty strings, got {key!r}")
        if key in RESERVED_EPISODE_ATTRS:
            raise ConfigError(
                f"attribute {key!r} is written by the recorder; reserved names: {RESERVED_EPISODE_ATTRS}"
            )
        if isinstance(value, np.generic):
            value = value.item()
        if not isinstance(value, str | int | float | bool):
            raise ConfigError(
                f"attribute {key!r} must be a str, int, float or bool, got {type(value).__name__}"
            )
        checked[key] = value
    return checked
