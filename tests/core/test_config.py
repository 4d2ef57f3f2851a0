from enum import Enum
from pathlib import Path

import numpy as np
import pytest

from dexskill.core import ConfigError, as_enum, as_float, as_vector, load_toml, reject_unknown


class Colour(Enum):
    RED = "red"
    BLUE = "blue"


def test_malformed_toml_names_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[object\nwrench = 1")
    with pytest.raises(ConfigError, match=r"bad\.toml: malformed TOML"):
        load_toml(bad)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="file not found"):
        load_toml(tmp_path / "nope.toml")


def test_vector_checks_length_and_finiteness() -> None:
    assert np.array_equal(as_vector([1, 2, 3], "v", 3), [1.0, 2.0, 3.0])
    with pytest.raises(ConfigError, match="v: expected 3 numbers, got 2"):
        as_vector([1, 2], "v", 3)
    with pytest.raises(ConfigError, match=r"v\[1\]: expected a finite number"):
        as_vector([1, float("nan"), 3], "v", 3)
    with pytest.raises(ConfigError, match="expected a number"):
        as_vector([1, "x", 3], "v", 3)


def test_float_bounds_and_bool_rejected() -> None:
    with pytest.raises(ConfigError, match="must be >= 0"):
        as_float(-0.5, "mu", minimum=0.0)
    with pytest.raises(ConfigError, match="expected a number"):
        as_float(True, "mu")


def test_enum_lists_the_allowed_values() -> None:
    assert as_enum(Colour, "blue", "colour") is Colour.BLUE
    with pytest.raises(ConfigError, match="allowed: 'red', 'blue'"):
        as_enum(Colour, "green", "colour")


def test_unknown_key_is_named() -> None:
    with pytest.raises(ConfigError, match="unknown key 'nromal'"):
        reject_unknown({"nromal": 1}, ["normal", "position"], "contact[0]")
