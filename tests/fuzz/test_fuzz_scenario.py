"""Fuzz the grasp scenario loader and what ``grasp solve`` and ``grasp quality`` do with its result."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest
from hypothesis import strategies as st

from dexskill.grasp import (
    Method,
    Objective,
    ferrari_canny_l1,
    load_scenario,
    optimize_forces,
    shipped_scenarios,
)
from dexskill.grasp.scenario import _CONTACT_KEYS, _OBJECT_KEYS
from tests.fuzz.harness import fuzz
from tests.fuzz.mutations import encoded, mutated_tree, toml_document

pytestmark = pytest.mark.fuzz

SHIPPED = {
    name: tomllib.loads(path.read_text(encoding="utf-8")) for name, path in shipped_scenarios().items()
}
VOCABULARY = ("object", "contact", *_OBJECT_KEYS, *_CONTACT_KEYS)
"""The keys a mutation may add: the two tables and the keys the loader accepts in each."""


def scenario_files() -> st.SearchStrategy[bytes]:
    """A shipped scenario, mutated and encoded."""
    trees = st.sampled_from(sorted(SHIPPED)).flatmap(lambda name: mutated_tree(SHIPPED[name], VOCABULARY))
    return trees.flatmap(lambda tree: encoded(toml_document(tree)))


def test_scenario_loader_and_solvers_end_in_a_result_or_one_error_line(tmp_path: Path) -> None:
    path = tmp_path / "scenario.toml"

    def solve(data: bytes) -> None:
        path.write_bytes(data)
        scenario = load_scenario(path)
        for method in Method:
            for objective in Objective:
                optimize_forces(scenario.contacts, scenario.wrench, method=method, objective=objective)
        ferrari_canny_l1(scenario.contacts)

    fuzz("grasp scenario", scenario_files(), solve)
