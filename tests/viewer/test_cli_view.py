"""``dexskill view`` and ``--view``: bad input ends in exit 2 with one line naming the option or file."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.cli.runner import run


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["view", "missing.h5"], "missing.h5"),
        (["view", "{rec}", "--episode", "nope"], "no episode 'nope'"),
        (["view", "{rec}", "--host", "a b"], "--host"),
        (["view", "{rec}", "--port", "80"], "--port"),
        (["rotate", "--all", "--view"], "--view"),
        # Without --view the port went unchecked: rotate ran on with --port -1.
        (["rotate", "--object", "bottle", "--port", "-1"], "--port"),
        (["sim", "grasp", "--object", "bottle", "--port", "70000"], "--port"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    args: list[str], named: str, recording: Path, tmp_path: Path
) -> None:
    args = [a.replace("{rec}", str(recording)) for a in args]
    if args[1] == "missing.h5":
        args[1] = str(tmp_path / "missing.h5")
    result = run(*args)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and named in lines[0], lines


def test_a_host_off_loopback_is_warned_about_on_stderr(capsys: pytest.CaptureFixture[str]) -> None:
    from dexskill.cli.view import bind_address

    bind_address("0.0.0.0", 8080)
    bind_address("127.0.0.1", 8080)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "0.0.0.0 is not loopback" in err[0]


def test_assist_view_checks_its_port_before_anything_runs(tmp_path: Path) -> None:
    result = run("assist", "--view", "--port", "80", "--db", str(tmp_path / "skills.sqlite"))
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "--port" in lines[0], lines
