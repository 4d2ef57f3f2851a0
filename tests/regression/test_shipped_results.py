"""The shipped results do not move: solver optima, the pen's c(t), Table 1, glove users, rotation sweep.

golden.json holds them as computed at the commit in its header; the recipes are
tests/regression/capture.py's, which also re-captures them (docs/regression.md).
On the stack they were captured on every float is held to 1e-9; elsewhere the
neural-network fits get the stated bands of ``OFF_STACK_BANDS``.
"""

from __future__ import annotations

import json
from typing import Any

import pytest

from tests.regression.capture import (
    GOLDEN,
    OFF_STACK_BANDS,
    SECTIONS,
    TOLERANCE,
    Tolerance,
    compute,
    differences,
    environment,
    tolerance_at,
)

SLOW_SECTIONS = {"rotation"}


@pytest.fixture(scope="module")
def golden() -> dict[str, Any]:
    return dict(json.loads(GOLDEN.read_text()))


@pytest.fixture(scope="module")
def same_stack(golden: dict[str, Any]) -> bool:
    return bool(golden["header"]["environment"] == environment())


def _check(section: str, golden: dict[str, Any], same_stack: bool) -> None:
    lines = differences(golden["sections"][section], compute(section), section, same_stack=same_stack)
    if lines:
        header = golden["header"]
        stack = "the capture's stack" if same_stack else "another stack than the capture's (bands apply)"
        shown = "\n".join(f"  {line}" for line in lines[:60])
        more = f"\n  ... and {len(lines) - 60} more" if len(lines) > 60 else ""
        pytest.fail(
            f"{section}: {len(lines)} held results changed since {header['commit'][:12]} "
            f"(on {stack}):\n{shown}{more}\n"
            "A deliberate change is re-captured with `python -m tests.regression.capture` "
            "(docs/regression.md).",
            pytrace=False,
        )


@pytest.mark.parametrize("section", [s for s in SECTIONS if s not in SLOW_SECTIONS])
def test_shipped_results_are_unchanged(section: str, golden: dict[str, Any], same_stack: bool) -> None:
    _check(section, golden, same_stack)


@pytest.mark.slow
def test_rotation_sweep_metrics_are_unchanged(golden: dict[str, Any], same_stack: bool) -> None:
    _check("rotation", golden, same_stack)


def test_golden_holds_every_section_and_names_its_commit(golden: dict[str, Any]) -> None:
    assert set(golden["sections"]) == set(SECTIONS)
    commit = golden["header"]["commit"]
    assert len(commit) == 40 and all(ch in "0123456789abcdef" for ch in commit)
    assert golden["tolerance"] == {"rtol": TOLERANCE.rtol, "atol": TOLERANCE.atol}


def test_every_band_matches_a_held_value(golden: dict[str, Any]) -> None:
    """A band whose pattern matches nothing would silently hold nothing (a renamed key)."""
    from fnmatch import fnmatchcase

    from tests.regression.capture import _leaves

    paths = [p for name, section in golden["sections"].items() for p, _ in _leaves(section, name)]
    unmatched = [pattern for pattern in OFF_STACK_BANDS if not any(fnmatchcase(p, pattern) for p in paths)]
    assert not unmatched
    # On the capture's stack no band applies; off it, only the banded paths loosen.
    assert tolerance_at("glove_users.users[2].network_mm", same_stack=True) == TOLERANCE
    assert tolerance_at("glove_users.users[2].network_mm", same_stack=False) == Tolerance(0.0, 1.0)
    assert tolerance_at("table1.fig8_fit.outputs_deg[3][1]", same_stack=False) is None
    assert tolerance_at("table1.default_fit.outputs_deg[3][1]", same_stack=False) == TOLERANCE


def test_a_changed_value_is_reported_with_its_tolerance() -> None:
    expected = {"c": [1.0, 2.0], "status": "optimal", "n": 3}
    got = {"c": [1.0, 2.0 + 1e-6], "status": "infeasible", "n": 3, "new": 1.0}
    lines = differences(expected, got, "solver.x")
    assert len(lines) == 2
    assert lines[0].startswith("solver.x.c[1]: expected 2.0, got 2.000001")
    assert "> 3e-09 = atol 1e-09 + rtol 1e-09·|expected|" in lines[0]
    assert lines[1] == "solver.x.status: expected 'optimal', got 'infeasible' (must be equal)"
    assert differences(expected, {"c": [1.0], "status": "optimal", "n": 3}, "s") == [
        "s.c.len: expected 2, got 1 (must be equal)",
        "s.c[1]: missing (expected 2.0)",
    ]
    # Within 1e-9 passes; a NaN held as None must stay None.
    assert differences({"v": 1.0}, {"v": 1.0 + 5e-10}, "s") == []
    assert differences({"v": None}, {"v": 0.0}, "s") == ["s.v: expected None, got 0.0 (must be equal)"]
