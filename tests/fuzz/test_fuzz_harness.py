"""The harness itself: it tells a result, a project error, a bug and a hang apart; its writers are exact."""

from __future__ import annotations

import time
import tomllib

import pytest

from dexskill.core.errors import ConfigError
from dexskill.grasp import shipped_scenarios
from tests.fuzz.harness import LoaderTally, Outcome, guarded
from tests.fuzz.mutations import csv_rows, csv_text, toml_document

pytestmark = pytest.mark.fuzz


def test_guarded_classifies_each_way_a_call_can_end() -> None:
    assert guarded(lambda: 1).outcome is Outcome.RESULT
    assert guarded(lambda: (_ for _ in ()).throw(ConfigError("a.toml: mass: allowed 1 g–10 kg"))).outcome is (
        Outcome.REJECTED
    )
    two_lines = guarded(lambda: (_ for _ in ()).throw(ConfigError("a.toml:\nmass")))
    assert two_lines.outcome is Outcome.BAD_MESSAGE
    assert guarded(lambda: (_ for _ in ()).throw(ConfigError(""))).outcome is Outcome.BAD_MESSAGE
    bug = guarded(lambda: {}["missing"])
    assert bug.outcome is Outcome.UNCAUGHT and bug.error == "KeyError"
    start = time.perf_counter()
    hang = guarded(lambda: time.sleep(5), timeout_s=0.2)
    assert hang.outcome is Outcome.HANG and time.perf_counter() - start < 2


def test_a_tally_keeps_the_shortest_input_of_each_failure() -> None:
    tally = LoaderTally()
    bug = guarded(lambda: {}["missing"])
    for example in ("a long input", "short", "a medium one"):
        tally.add(bug, example)
    tally.add(guarded(lambda: 1), "fine")
    (finding,) = tally.findings.values()
    assert (finding.count, finding.example, tally.failures, tally.inputs) == (3, "short", 3, 4)
    assert "3 x uncaught KeyError" in tally.report("demo")


def test_the_toml_writer_round_trips_every_shipped_scenario() -> None:
    # Unmutated, the writer must give the loader the very document the shipped file holds.
    for path in shipped_scenarios().values():
        tree = tomllib.loads(path.read_text(encoding="utf-8"))
        assert tomllib.loads(toml_document(tree)) == tree


def test_the_csv_writer_round_trips_a_table_with_comments() -> None:
    text = '# a comment, with a comma\npsi1_deg,psi2_deg\n1,2\n3,"4,5"\n'
    comments, rows = csv_rows(text)
    assert csv_text(rows, comments) == text
