"""Grasp scenarios from TOML: contacts on an object and the load it carries.

`load_scenario` reads a file or a shipped scenario by name,
`scenario_from_dict` builds a `GraspScenario` from parsed TOML. The format,
the sign convention and the allowed values are in docs/scenario.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dexskill.core.config import (
    as_enum,
    as_float,
    as_vector,
    load_toml,
    reject_unknown,
    require,
)
from dexskill.core.errors import ConfigError
from dexskill.data import locate, shipped
from dexskill.grasp.contact import MAX_TORSION_MU_M, Contact, ContactModel, check_mu

STANDARD_GRAVITY = (0.0, 0.0, -9.81)
MIN_CONTACTS = 2
MAX_CONTACTS = 64
"""The most [[contact]] tables a scenario may hold."""
MAX_NAME_LENGTH = 200
"""The longest [object] name (it is printed, verbatim, on one line)."""
MAX_MASS_KG = 1000.0
"""The heaviest object a scenario may name [kg]."""
MAX_GRAVITY_M_S2 = 1000.0
"""The largest |gravity| component [m/s²] (about 100 g)."""

_OBJECT_KEYS = ("wrench", "mass", "gravity", "name")
_CONTACT_KEYS = (
    "position",
    "normal",
    "model",
    "mu",
    "torsion_mu",
    "tangent",
    "tangents",
    "min_normal",
    "max_normal",
    "slip",
)


@dataclass(frozen=True, eq=False)
class GraspScenario:
    """Contacts and the external wrench f on the object [N, N·m], shape (6,)."""

    contacts: tuple[Contact, ...]
    wrench: NDArray[np.float64]
    name: str = "grasp"


def _contact(table: Any, where: str) -> Contact:
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: expected a table")
    reject_unknown(table, _CONTACT_KEYS, where)
    model = as_enum(ContactModel, table.get("model", ContactModel.POINT_FRICTION.value), f"{where}.model")
    kwargs: dict[str, Any] = {
        "position": as_vector(require(table, "position", where), f"{where}.position", 3),
        "normal": _direction(require(table, "normal", where), f"{where}.normal"),
        "model": model,
        "min_normal": as_float(table.get("min_normal", 0.0), f"{where}.min_normal", minimum=0.0, unit="N"),
    }
    if model.has_friction:
        kwargs["mu"] = check_mu(require(table, "mu", where), f"{where}.mu")
    if model is ContactModel.SOFT_FINGER:
        kwargs["torsion_mu"] = as_float(
            require(table, "torsion_mu", where),
            f"{where}.torsion_mu",
            minimum=0.0,
            maximum=MAX_TORSION_MU_M,
            unit="m",
        )
    if "max_normal" in table:
        kwargs["max_normal"] = as_float(table["max_normal"], f"{where}.max_normal", minimum=0.0, unit="N")
    if "tangent" in table:
        kwargs["tangent"] = _direction(table["tangent"], f"{where}.tangent")
    if "tangents" in table:
        pair = table["tangents"]
        if not isinstance(pair, list) or len(pair) != 2:
            raise ConfigError(f"{where}.tangents: expected two 3-vectors [[..], [..]]")
        kwargs["tangents"] = tuple(_direction(v, f"{where}.tangents[{i}]") for i, v in enumerate(pair))
    if "slip" in table:
        kwargs["slip"] = _direction(table["slip"], f"{where}.slip")
    try:
        return Contact(**kwargs)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _direction(value: Any, where: str) -> NDArray[np.float64]:
    """Three finite numbers of any magnitude: a direction, which `Contact` normalises.

    Not `as_vector`: its ±`MAX_MAGNITUDE` bound is for quantities in SI units,
    and ``[-1e200, 0, 1e200]`` is as good a direction as ``[-1, 0, 1]``.
    """
    if not isinstance(value, list) or len(value) != 3:
        raise ConfigError(f"{where}: expected a list of 3 numbers, got {value!r:.60}")
    out = np.empty(3)
    for i, entry in enumerate(value):
        if isinstance(entry, bool) or not isinstance(entry, int | float):
            raise ConfigError(f"{where}[{i}]: expected a number, got {entry!r:.60}")
        try:
            out[i] = float(entry)
        except OverflowError:  # an integer beyond float range
            out[i] = np.inf
        if not np.isfinite(out[i]):
            raise ConfigError(f"{where}[{i}]: expected a finite number, got {entry!r:.60}")
    return out


def _wrench(table: Any, where: str) -> NDArray[np.float64]:
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: expected a table")
    reject_unknown(table, _OBJECT_KEYS, where)
    if "wrench" in table:
        if "mass" in table:
            raise ConfigError(f"{where}: give 'wrench' or 'mass', not both")
        return as_vector(table["wrench"], f"{where}.wrench", 6)
    if "mass" in table:
        mass = as_float(table["mass"], f"{where}.mass", minimum=0.0, maximum=MAX_MASS_KG, unit="kg")
        gravity = as_vector(table.get("gravity", list(STANDARD_GRAVITY)), f"{where}.gravity", 3)
        for i, g in enumerate(gravity):
            as_float(
                g, f"{where}.gravity[{i}]", minimum=-MAX_GRAVITY_M_S2, maximum=MAX_GRAVITY_M_S2, unit="m/s²"
            )
        return np.concatenate([mass * gravity, np.zeros(3)])
    raise ConfigError(f"{where}: missing key 'wrench' (or 'mass')")


def scenario_from_dict(data: dict[str, Any], *, where: str = "scenario") -> GraspScenario:
    """Build a scenario from parsed TOML; every error names the field.

    Args:
        data: the parsed file, with an ``[object]`` table and ``[[contact]]`` tables.
        where: the source named in error messages (the file name).

    Returns:
        The contacts, the external wrench f [N, N·m] and the name.

    Raises:
        ConfigError: a missing or unknown key, too few or too many contacts, a
            bad name, or any field out of range.
    """
    reject_unknown(data, ("object", "contact"), where)
    wrench = _wrench(require(data, "object", where), f"{where}: [object]")
    tables = require(data, "contact", where)
    if not isinstance(tables, list):
        raise ConfigError(f"{where}: 'contact' must be an array of tables [[contact]]")
    if len(tables) < MIN_CONTACTS:
        raise ConfigError(
            f"{where}: too few contacts: need at least {MIN_CONTACTS} [[contact]] tables, got {len(tables)}"
        )
    if len(tables) > MAX_CONTACTS:
        raise ConfigError(
            f"{where}: too many contacts: at most {MAX_CONTACTS} [[contact]] tables, got {len(tables)}"
        )
    contacts = tuple(_contact(t, f"{where}: contact[{i}]") for i, t in enumerate(tables))
    name = data["object"].get("name", "grasp")
    if not isinstance(name, str) or not 1 <= len(name) <= MAX_NAME_LENGTH or not name.isprintable():
        raise ConfigError(
            f"{where}: [object] name: expected 1 to {MAX_NAME_LENGTH} printable characters, got {name!r:.60}"
        )
    return GraspScenario(contacts=contacts, wrench=wrench, name=name)


def shipped_scenarios() -> dict[str, Path]:
    """Scenarios shipped with dexskill, by name (file stem)."""
    return shipped("scenarios", ".toml")


def load_scenario(path_or_name: str | Path) -> GraspScenario:
    """Load a scenario TOML file, or a shipped one by its bare name (``sphere-four-fingers``).

    Args:
        path_or_name: a TOML file, or a shipped scenario's name.

    Returns:
        The scenario.

    Raises:
        ConfigError: no such file nor shipped scenario (the message lists the
            shipped names), a file that is unreadable, not UTF-8 or malformed
            TOML, or any field out of range; every message names the file.
    """
    path = locate(path_or_name, folder="scenarios", suffix=".toml", what="scenario")
    return scenario_from_dict(load_toml(path), where=str(path))
