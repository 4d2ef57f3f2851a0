"""Scenario TOML: every shipped file loads, bad files say what is wrong."""

from pathlib import Path

import numpy as np
import pytest

from dexskill.core import ConfigError
from dexskill.grasp import ContactModel, load_scenario, optimize_forces, shipped_scenarios
from tests.helpers import TWO_FINGER_SCENARIO

GOOD = TWO_FINGER_SCENARIO


def test_every_shipped_scenario_loads_and_solves() -> None:
    shipped = shipped_scenarios()
    assert "sphere-four-fingers" in shipped
    for name in shipped:
        sc = load_scenario(name)
        assert optimize_forces(sc.contacts, sc.wrench), name


def test_mass_and_gravity_give_the_wrench(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(GOOD.replace("wrench = [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]", "mass = 0.2"))
    sc = load_scenario(path)
    assert np.allclose(sc.wrench, [0, 0, -0.2 * 9.81, 0, 0, 0])
    assert sc.contacts[1].model is ContactModel.POINT_FRICTION


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (
            "normal = [-1.0, 0.0, 0.0]",
            "normal = [0.0, 0.0, 0.0]",
            r"contact\[0\].*normal: must be a non-zero",
        ),
        (
            "normal = [-1.0, 0.0, 0.0]",
            "normal = [nan, 0.0, 0.0]",
            r"contact\[0\].normal\[0\]: expected a finite",
        ),
        ("mu = 0.5\nmin", "mu = -0.5\nmin", r"contact\[0\].mu: must be >= 0"),
        (
            'model = "point_friction"',
            'model = "glue"',
            "allowed: 'frictionless', 'point_friction', 'soft_finger'",
        ),
        ("position = [0.03, 0.0, 0.0]\n", "", r"contact\[0\]: missing key 'position'"),
        ('model = "point_friction"', 'model = "soft_finger"', r"contact\[0\]: missing key 'torsion_mu'"),
        ("[object]", "[thing]", "unknown key 'thing'"),
        ("min_normal = 0.1", "min_nromal = 0.1", "unknown key 'min_nromal'"),
        ("wrench = [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]", "wrench = [0.0, 1.0]", "wrench: expected 6 numbers"),
    ],
)
def test_bad_scenarios_name_the_field(tmp_path: Path, old: str, new: str, message: str) -> None:
    assert old in GOOD
    path = tmp_path / "bad.toml"
    path.write_text(GOOD.replace(old, new, 1))
    with pytest.raises(ConfigError, match=message):
        load_scenario(path)


def test_too_few_contacts(tmp_path: Path) -> None:
    path = tmp_path / "one.toml"
    path.write_text(GOOD[: GOOD.rindex("[[contact]]")])
    with pytest.raises(ConfigError, match="too few contacts: need at least 2"):
        load_scenario(path)


def test_unknown_name_lists_the_shipped_ones() -> None:
    with pytest.raises(ConfigError, match="sphere-four-fingers"):
        load_scenario("no-such-grasp")
