"""Session-wide counts of the fuzz run: a terminal summary, and JSON in ``$DEXSKILL_FUZZ_REPORT``."""

from __future__ import annotations

import datetime
import json
import os
from pathlib import Path

import hypothesis
import pytest

from tests.fuzz.harness import EXAMPLES, SEED, TALLY, TIMEOUT_S, Outcome

REPORT_ENV = "DEXSKILL_FUZZ_REPORT"


def _document() -> dict[str, object]:
    totals = {o.value: sum(t.outcomes[o] for t in TALLY.values()) for o in Outcome}
    return {
        "date": datetime.date.today().isoformat(),
        "examples_per_loader": EXAMPLES,
        "timeout_s": TIMEOUT_S,
        "seed": "derandomized" if SEED is None else int(SEED),
        "hypothesis": hypothesis.__version__,
        "totals": {"inputs": sum(t.inputs for t in TALLY.values()), **totals},
        "loaders": {name: TALLY[name].as_dict() for name in sorted(TALLY)},
    }


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    target = os.environ.get(REPORT_ENV)
    if not target or not TALLY:
        return
    path = Path(target)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_document(), indent=2) + "\n", encoding="utf-8")


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    if not TALLY:
        return
    columns = [o.value for o in Outcome]
    terminalreporter.section("fuzz counts")
    terminalreporter.write_line(f"{'loader':<26}{'inputs':>8}" + "".join(f"{c:>12}" for c in columns))
    for name in sorted(TALLY):
        tally = TALLY[name]
        counts = "".join(f"{tally.outcomes[o]:>12}" for o in Outcome)
        terminalreporter.write_line(f"{name:<26}{tally.inputs:>8}{counts}")
    if os.environ.get(REPORT_ENV):
        terminalreporter.write_line(f"counts written to {os.environ[REPORT_ENV]}")
