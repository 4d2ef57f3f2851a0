"""Direction commands: protocol files and the keyboard (through a real pseudo-terminal)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from dexskill.control.directions import PAPER_PROTOCOL, KeyboardDirections, Phase, load_protocol
from dexskill.control.virtual_contact import Direction
from dexskill.core.errors import ConfigError


def test_the_paper_protocol_turns_clockwise_then_counter_clockwise_to_the_limits() -> None:
    assert [p.direction for p in PAPER_PROTOCOL] == [Direction.CW, Direction.CCW]
    assert all(p.until_limit for p in PAPER_PROTOCOL)


def test_a_protocol_file_is_read(tmp_path: Path) -> None:
    path = tmp_path / "p.toml"
    path.write_text(
        '[[phase]]\ndirection = "ccw"\nuntil = "iterations"\niterations = 12\n'
        '[[phase]]\ndirection = "stop"\niterations = 5\n'
        '[[phase]]\ndirection = "cw"\n'
    )
    assert load_protocol(path) == (
        Phase(Direction.CCW, until_limit=False, iterations=12),
        Phase(Direction.STOP, until_limit=False, iterations=5),
        Phase(Direction.CW),
    )


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "at least one"),
        ('[[phase]]\ndirection = "up"\n', "unknown 'up'"),
        ('[[phase]]\ndirection = "cw"\nuntil = "forever"\n', "until"),
        ('[[phase]]\ndirection = "cw"\niterations = 0\n', "at least one iteration"),
        ('[[phase]]\ndirection = "cw"\nspeed = 2\n', "unknown key"),
        ('[[phase]]\ndirection = "stop"\nuntil = "limit"\n', "stop phase"),
        ("[[phase]\n", "malformed TOML"),
    ],
)
def test_bad_protocols_name_the_problem(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_protocol(path)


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
