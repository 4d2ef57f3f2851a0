"""Ctrl-C held back while work that must not be cut runs: :func:`deferred_interrupts`.

numba compiles a kernel the first time it is called and writes it to its disk cache; a
SIGINT in the middle leaves numba with a library it cannot finish, and it raises its own
error instead of the interruption. The world compiles its kernels under this guard, so a
Ctrl-C then arrives a moment later as itself.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType


@contextmanager
def deferred_interrupts() -> Iterator[None]:
    """Hold SIGINT for the block and deliver it to the handler that was there when it ends.

    Outside the main thread (where signal handlers cannot be changed) the block runs as is.

    Yields:
        Nothing; the block runs with SIGINT held.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[tuple[int, FrameType | None]] = []

    def hold(signum: int, frame: FrameType | None) -> None:
        pending.append((signum, frame))

    previous = signal.signal(signal.SIGINT, hold)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if pending:
            if callable(previous):
                previous(*pending[0])
            elif previous == signal.SIG_DFL:
                raise KeyboardInterrupt
