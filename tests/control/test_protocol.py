"""Scripted direction commands: the paper's protocol, protocol files; dexskill.control off a terminal."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from dexskill.control import PAPER_PROTOCOL, Direction, Phase, load_protocol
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
        (
            '[[phase]]\ndirection = "stop"\nuntil = "iterations"\niterations = 100000000000000000000\n',
            "at most 100000",
        ),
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


def test_the_controllers_import_without_a_unix_terminal() -> None:
    """Off Unix there is no termios or tty: dexskill.control must not need them (the keyboard is in cli)."""
    code = (
        "import sys\n"
        "sys.modules['termios'] = sys.modules['tty'] = None  # importing either now raises ImportError\n"
        "import dexskill.control, dexskill.control.protocol\n"
        "print(dexskill.control.Direction.parse('cw').name)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "CW"
