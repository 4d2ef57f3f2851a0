"""A wall-clock limit for loops that wait on a hand's clock.

A loop that runs until the hand's time reaches a mark (the closing timeout, a
hold, a rotation protocol) never ends if that time stalls or runs backwards: a
diverging simulation that MuJoCo keeps resetting, a hardware clock that
stopped. Each such loop carries a :class:`LoopGuard` and calls it once per
iteration, so that it ends in :class:`dexskill.core.errors.SimulationError`
within its wall-clock limit whatever the hand's clock does.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

from dexskill.core.config import as_float
from dexskill.core.errors import SimulationError


@dataclass
class LoopGuard:
    """Ends a waiting loop that overruns ``limit_s`` of wall-clock time, or whose hand time stalls.

    Args:
        what: the loop, heading every message (``"the closing routine"``).
        limit_s: wall-clock limit [s] from construction, > 0 and at most 1e6.
        clock: the wall clock [s] (``time.monotonic``; tests inject their own).
    """

    what: str
    limit_s: float
    clock: Callable[[], float] = time.monotonic
    start_s: float = field(init=False)

    def __post_init__(self) -> None:
        self.limit_s = as_float(self.limit_s, f"{self.what}: wall_limit_s", minimum=1e-6, unit="s")
        self.start_s = self.clock()

    @property
    def elapsed_s(self) -> float:
        """Wall-clock time since construction [s]."""
        return self.clock() - self.start_s

    def check(self, time_s: float) -> None:
        """Raise `SimulationError` if the loop has run past its wall-clock limit.

        Args:
            time_s: the hand's time now [s], for the message.

        Raises:
            SimulationError: more than ``limit_s`` of wall-clock time has passed.
        """
        elapsed = self.elapsed_s
        if elapsed > self.limit_s:
            raise SimulationError(
                f"{self.what}: still running after {elapsed:.1f} s of wall-clock time, at t = {time_s:.3f} s "
                f"of the hand's clock; allowed: wall_limit_s = {self.limit_s:g} s"
            )

    def check_advanced(self, before_s: float, after_s: float) -> None:
        """`check`, and raise if the hand's time did not advance over an iteration that stepped it.

        Args:
            before_s: the hand's time before the iteration [s].
            after_s: its time after [s].

        Raises:
            SimulationError: ``after_s`` is not above ``before_s`` (or is NaN), or the
                wall-clock limit has passed.
        """
        if not after_s > before_s:  # also a NaN
            raise SimulationError(
                f"{self.what}: the hand's time went from {before_s:.6g} s to {after_s:.6g} s over one "
                "iteration; it must advance (the simulation diverged or the hand's clock stopped)"
            )
        self.check(after_s)
