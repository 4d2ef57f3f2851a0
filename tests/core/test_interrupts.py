"""deferred_interrupts: a SIGINT inside the block reaches the old handler once the block ends."""

from __future__ import annotations

import os
import signal
from types import FrameType

import pytest

from dexskill.core.interrupts import deferred_interrupts


class Caught(Exception):
    """What the test's handler raises."""


def _raise(_signum: int, _frame: FrameType | None) -> None:
    raise Caught


def test_a_sigint_in_the_block_is_held_then_delivered() -> None:
    previous = signal.signal(signal.SIGINT, _raise)
    finished = False
    try:
        with pytest.raises(Caught), deferred_interrupts():
            os.kill(os.getpid(), signal.SIGINT)
            finished = True  # the block is not cut short
        assert finished
        assert signal.getsignal(signal.SIGINT) is _raise
    finally:
        signal.signal(signal.SIGINT, previous)


def test_without_a_sigint_nothing_is_delivered() -> None:
    previous = signal.signal(signal.SIGINT, _raise)
    try:
        with deferred_interrupts():
            pass
        assert signal.getsignal(signal.SIGINT) is _raise
    finally:
        signal.signal(signal.SIGINT, previous)


def test_an_error_raised_while_handling_a_ctrl_c_counts_as_the_interruption() -> None:
    from dexskill.cli.app import Interrupted, _interrupted_within

    try:
        try:
            raise Interrupted
        except Interrupted:
            raise RuntimeError("library could not be finished")  # noqa: B904 (as numba does)
    except RuntimeError as exc:
        assert _interrupted_within(exc)
    assert not _interrupted_within(RuntimeError("a bug"))
