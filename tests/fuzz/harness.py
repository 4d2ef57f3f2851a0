"""The fuzz harness: one loader call under a wall-clock guard, classified and tallied.

The property every loader must keep (docs/fuzzing.md): any input ends in a
result or in a `DexskillError` whose message is one non-empty line, within
`TIMEOUT_S`. Anything else (a ``KeyError``, a MuJoCo ``ValueError``, a
``MemoryError``, a warning turned into an error by the suite's
``filterwarnings = error``, a crash of the worker process) is a failure.

Hypothesis draws the inputs, but a failure does not stop the run: every input
is classified and counted, so that a run of 10,000 inputs reports how many of
each outcome it saw (`TALLY`, written as JSON by ``conftest.py``). Each
distinct failure (outcome, exception type, the innermost dexskill frame) keeps
the shortest input that caused it, and the test fails at the end, listing them.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import os
import signal
import time
import traceback
import warnings
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from importlib import import_module
from pathlib import Path
from types import FrameType
from typing import Any, TypeVar

from hypothesis import HealthCheck, Phase, given, seed, settings
from hypothesis import strategies as st

from dexskill.core.errors import DexskillError

T = TypeVar("T")

EXAMPLES = int(os.environ.get("DEXSKILL_FUZZ_EXAMPLES", "50"))
"""Inputs per loader: 50 in the suite's bounded run, 10,000 under ``make fuzz``."""
TIMEOUT_S = float(os.environ.get("DEXSKILL_FUZZ_TIMEOUT_S", "10"))
"""Wall-clock limit of one loader call [s]; a call that runs longer is a hang."""
SEED = os.environ.get("DEXSKILL_FUZZ_SEED")
"""Unset: the same inputs on every run (derandomised); an integer: a different, reproducible stream."""
SHOWN_CHARS = 300
"""How much of a failing input a report shows (its full length is given beside it)."""

_SOURCE_ROOT = str(Path(__file__).resolve().parents[2] / "src")


class Outcome(Enum):
    """What one loader call ended in."""

    RESULT = "result"
    REJECTED = "rejected"
    """A `DexskillError` of one non-empty line: the documented exit 2 (or 1)."""
    BAD_MESSAGE = "bad_message"
    """A `DexskillError` whose message is empty or spans several lines."""
    UNCAUGHT = "uncaught"
    """Any other exception, or the death of the isolated worker process."""
    HANG = "hang"
    """The call ran past `TIMEOUT_S`."""


FAILURES = (Outcome.BAD_MESSAGE, Outcome.UNCAUGHT, Outcome.HANG)


@dataclass(frozen=True)
class Verdict:
    """One call's outcome; for an exception its type, first line and innermost dexskill frame."""

    outcome: Outcome
    seconds: float
    error: str = ""
    message: str = ""
    where: str = ""


class Hang(BaseException):
    """Raised by the SIGALRM handler; a BaseException so that no ``except Exception`` swallows it."""


def _where(exc: BaseException) -> str:
    """The innermost traceback frame inside ``src/dexskill`` (else the innermost frame), as file:line."""
    frames = traceback.extract_tb(exc.__traceback__)
    ours = [f for f in frames if f.filename.startswith(_SOURCE_ROOT)]
    frame = (ours or frames or [None])[-1]
    if frame is None:
        return "?"
    name = os.path.relpath(frame.filename, _SOURCE_ROOT) if ours else frame.filename
    return f"{name}:{frame.lineno} ({frame.name})"


def _first_line(text: str) -> str:
    line = text.strip().splitlines()[0] if text.strip() else ""
    return line if len(line) <= 200 else line[:197] + "..."


def classify(exc: BaseException | None, seconds: float, timeout_s: float = TIMEOUT_S) -> Verdict:
    """The verdict on a call that took ``seconds`` and raised ``exc`` (None: it returned)."""
    if isinstance(exc, Hang) or seconds > timeout_s:
        where = _where(exc) if exc is not None else ""
        return Verdict(Outcome.HANG, seconds, "Hang", f"ran past {timeout_s:g} s", where)
    if exc is None:
        return Verdict(Outcome.RESULT, seconds)
    message = str(exc)
    error = type(exc).__name__
    if isinstance(exc, DexskillError):
        one_line = bool(message.strip()) and "\n" not in message and "\r" not in message
        outcome = Outcome.REJECTED if one_line else Outcome.BAD_MESSAGE
        return Verdict(outcome, seconds, error, _first_line(message) or "(empty)", _where(exc))
    return Verdict(Outcome.UNCAUGHT, seconds, error, _first_line(message), _where(exc))


def _on_alarm(_signum: int, _frame: FrameType | None) -> None:
    raise Hang


def guarded(call: Callable[[], object], timeout_s: float = TIMEOUT_S) -> Verdict:
    """Run ``call`` in this process with a SIGALRM after ``timeout_s`` (main thread only).

    Code inside a C extension sees the alarm only when it returns to Python,
    so the elapsed time is checked as well: a call that took too long is a
    hang even if it finished.
    """
    previous = signal.signal(signal.SIGALRM, _on_alarm)
    signal.setitimer(signal.ITIMER_REAL, timeout_s)
    start = time.perf_counter()
    exc: BaseException | None = None
    try:
        call()
    except (Exception, Hang, SystemExit) as caught:  # classified, never re-raised: the run goes on
        exc = caught
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    return classify(exc, time.perf_counter() - start, timeout_s)


# ---------------------------------------------------------------- a worker process for C code that may crash


def _worker(conn: multiprocessing.connection.Connection, target: str) -> None:
    """Run ``module:function`` on every case received; send back the verdict's fields."""
    warnings.simplefilter("error")  # as the suite's filterwarnings = error
    module, _, name = target.partition(":")
    function = getattr(import_module(module), name)
    conn.send("ready")
    while True:
        try:
            case = conn.recv()
        except EOFError:
            return
        start = time.perf_counter()
        exc: BaseException | None = None
        try:
            function(case)
        except (Exception, SystemExit) as caught:
            exc = caught
        verdict = classify(exc, time.perf_counter() - start, float("inf"))
        conn.send((verdict.outcome.value, verdict.error, verdict.message, verdict.where))


class IsolatedCall:
    """Calls ``module:function`` in a separate process, so a segfault or a hang in C is a verdict.

    The worker is started on first use and again after it died or was killed
    for running past the timeout.
    """

    def __init__(self, target: str, timeout_s: float = TIMEOUT_S) -> None:
        self._target = target
        self._timeout_s = timeout_s
        self._context = multiprocessing.get_context("spawn")
        self._process: Any = None
        self._conn: multiprocessing.connection.Connection | None = None

    def _start(self) -> multiprocessing.connection.Connection:
        parent, child = self._context.Pipe()
        self._process = self._context.Process(target=_worker, args=(child, self._target), daemon=True)
        self._process.start()
        child.close()
        self._conn = parent
        # Wait for the worker's imports, so that they do not count against the first input.
        if not parent.poll(120) or parent.recv() != "ready":
            raise RuntimeError(f"fuzz worker for {self._target} did not start")
        return parent

    def __call__(self, case: Any) -> Verdict:
        conn = self._conn if self._conn is not None else self._start()
        start = time.perf_counter()
        conn.send(case)
        if not conn.poll(self._timeout_s):
            self.close()
            return Verdict(
                Outcome.HANG, time.perf_counter() - start, "Hang", f"ran past {self._timeout_s:g} s"
            )
        try:
            outcome, error, message, where = conn.recv()
        except EOFError:
            self._process.join(5)
            code = self._process.exitcode
            self.close()
            reason = f"signal {-code}" if code is not None and code < 0 else f"exit code {code}"
            return Verdict(Outcome.UNCAUGHT, time.perf_counter() - start, "WorkerDied", reason, self._target)
        return Verdict(Outcome(outcome), time.perf_counter() - start, error, message, where)

    def close(self) -> None:
        if self._process is not None:
            self._process.kill()
            self._process.join(5)
        if self._conn is not None:
            self._conn.close()
        self._process = None
        self._conn = None


# ---------------------------------------------------------------- counting


@dataclass
class Finding:
    """One distinct failure and the shortest input seen to cause it."""

    outcome: Outcome
    error: str
    where: str
    message: str
    example: str
    length: int
    count: int = 0


@dataclass
class LoaderTally:
    """How the inputs fed to one loader ended."""

    inputs: int = 0
    outcomes: Counter[Outcome] = field(default_factory=Counter)
    rejected_by: Counter[str] = field(default_factory=Counter)
    findings: dict[tuple[Outcome, str, str], Finding] = field(default_factory=dict)
    slowest_s: float = 0.0
    seconds: float = 0.0

    def add(self, verdict: Verdict, example: str) -> None:
        self.inputs += 1
        self.outcomes[verdict.outcome] += 1
        self.slowest_s = max(self.slowest_s, verdict.seconds)
        self.seconds += verdict.seconds
        if verdict.outcome is Outcome.REJECTED:
            self.rejected_by[verdict.error] += 1
        if verdict.outcome not in FAILURES:
            return
        key = (verdict.outcome, verdict.error, verdict.where)
        shown = example if len(example) <= SHOWN_CHARS else example[: SHOWN_CHARS - 3] + "..."
        found = self.findings.get(key)
        if found is None or len(example) < found.length:
            count = found.count if found is not None else 0
            found = Finding(
                verdict.outcome, verdict.error, verdict.where, verdict.message, shown, len(example)
            )
            found.count = count
            self.findings[key] = found
        found.count += 1

    @property
    def failures(self) -> int:
        return sum(self.outcomes[o] for o in FAILURES)

    def report(self, loader: str) -> str:
        lines = [f"{loader}: {self.failures} of {self.inputs} inputs failed the property"]
        for f in sorted(self.findings.values(), key=lambda f: -f.count):
            lines.append(
                f"- {f.count} x {f.outcome.value} {f.error} at {f.where}: {f.message}\n"
                f"    shortest input ({f.length} chars): {f.example}"
            )
        return "\n".join(lines)

    def as_dict(self) -> dict[str, Any]:
        return {
            "inputs": self.inputs,
            **{o.value: self.outcomes[o] for o in Outcome},
            "rejected_by": dict(self.rejected_by.most_common()),
            "slowest_call_s": round(self.slowest_s, 4),
            "loader_time_s": round(self.seconds, 2),
            "findings": [
                {
                    "outcome": f.outcome.value,
                    "error": f.error,
                    "where": f.where,
                    "message": f.message,
                    "count": f.count,
                    "shortest_input": f.example,
                    "shortest_input_length": f.length,
                }
                for f in sorted(self.findings.values(), key=lambda f: -f.count)
            ],
        }


TALLY: dict[str, LoaderTally] = {}
"""Per loader, every input this session fed it (written to ``$DEXSKILL_FUZZ_REPORT`` at the end)."""


def fuzz(
    loader: str,
    strategy: st.SearchStrategy[T],
    target: Callable[[T], object] | IsolatedCall,
    *,
    describe: Callable[[T], str] = repr,
    examples: int = EXAMPLES,
) -> LoaderTally:
    """Feed ``examples`` inputs from ``strategy`` to ``target``; fail listing every distinct failure.

    ``target`` is a function of one input run here under `guarded`, or an
    `IsolatedCall` that runs it in a worker process.
    """
    tally = TALLY.setdefault(loader, LoaderTally())

    @settings(
        max_examples=examples,
        deadline=None,
        database=None,
        derandomize=SEED is None,
        phases=(Phase.generate,),
        suppress_health_check=list(HealthCheck),
    )
    @given(strategy)
    def feed(case: T) -> None:
        verdict = target(case) if isinstance(target, IsolatedCall) else guarded(lambda: target(case))
        tally.add(verdict, describe(case))

    if SEED is not None:
        feed = seed(int(SEED))(feed)
    try:
        feed()
    finally:
        if isinstance(target, IsolatedCall):
            target.close()
    assert tally.failures == 0, tally.report(loader)
    return tally
