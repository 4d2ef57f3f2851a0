"""Direction commands from the keyboard of a Unix terminal (``dexskill rotate --keyboard``).

It needs ``termios`` and ``tty``, so it lives with the command line: the
controllers in :mod:`dexskill.control` import on any platform.
"""

from __future__ import annotations

import os
import select
import sys
import termios
import tty
from collections.abc import Iterator
from types import TracebackType
from typing import Any

from dexskill.control.direction import Direction
from dexskill.core.errors import ConfigError

_KEYS = {
    b"\x1b[D": Direction.CCW,  # left arrow
    b"\x1b[C": Direction.CW,  # right arrow
    b"c": Direction.CW,
    b"w": Direction.CCW,
    b"s": Direction.STOP,
    b" ": Direction.STOP,
}
QUIT_KEYS = (b"q", b"\x03", b"\x04")


class KeyboardDirections:
    """Direction commands from a terminal: ← / w counter-clockwise, → / c clockwise, s / space stop, q quit.

    The last key pressed stays in force until another one is. Use as a
    context manager: it puts the terminal in cbreak mode and restores it.
    """

    def __init__(self, fd: int | None = None) -> None:
        self.fd = sys.stdin.fileno() if fd is None else fd
        if not os.isatty(self.fd):
            raise ConfigError("keyboard directions need a terminal (stdin is not a tty)")
        self.current = Direction.STOP
        self.quit = False
        self._saved: list[Any] | None = None

    def __enter__(self) -> KeyboardDirections:
        self._saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd)
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._saved is not None:
            termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)

    def poll(self) -> Direction | None:
        """The direction in force after reading pending keys; None once the user quits."""
        while not self.quit and select.select([self.fd], [], [], 0)[0]:
            data = os.read(self.fd, 64)
            if not data:
                self.quit = True
            while data and not self.quit:
                key = data[:3] if data.startswith(b"\x1b[") else data[:1]
                data = data[len(key) :]
                if key in QUIT_KEYS:
                    self.quit = True
                elif key in _KEYS:
                    self.current = _KEYS[key]
        return None if self.quit else self.current

    def __iter__(self) -> Iterator[Direction]:
        while (direction := self.poll()) is not None:
            yield direction
