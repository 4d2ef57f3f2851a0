"""The keyboard reader of ``dexskill rotate --keyboard``, through a real pseudo-terminal."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from dexskill.cli.keyboard import KeyboardDirections
from dexskill.control import Direction
from dexskill.core.errors import ConfigError


def test_keys_on_a_terminal_become_directions() -> None:
    master, slave = os.openpty()
    try:
        with KeyboardDirections(slave) as keys:
            assert keys.poll() is Direction.STOP  # nothing pressed yet
            os.write(master, b"c")
            assert keys.poll() is Direction.CW
            assert keys.poll() is Direction.CW  # a key stays in force
            os.write(master, b"\x1b[D")  # left arrow
            assert keys.poll() is Direction.CCW
            os.write(master, b" ")
            assert keys.poll() is Direction.STOP
            os.write(master, b"q")
            assert keys.poll() is None
            assert list(keys) == []
    finally:
        os.close(master)
        os.close(slave)


def test_keyboard_needs_a_terminal(tmp_path: Path) -> None:
    with (tmp_path / "f").open("w") as f, pytest.raises(ConfigError, match="terminal"):
        KeyboardDirections(f.fileno())


def test_keys_typed_together_are_each_obeyed() -> None:
    master, slave = os.openpty()
    try:
        with KeyboardDirections(slave) as keys:
            os.write(master, b"w\x1b[Cs")  # ccw, then → (cw), then stop, in one read
            assert keys.poll() is Direction.STOP
            os.write(master, b"cq")
            assert keys.poll() is None
    finally:
        os.close(master)
        os.close(slave)
