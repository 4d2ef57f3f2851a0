"""Bad input reaching `grasp solve`, `grasp quality` and `pen`: exit 2 and one line naming the file and field.

The commands run in-process through `dexskill.cli.app.main`, the entry point,
so the exit code and stderr are what a user sees; no traceback, and never the
solver's own errors (HiGHS refuses coefficients >= 1e20 with a RuntimeError).
"""

from __future__ import annotations

import json
import math
import sys
from importlib import import_module
from pathlib import Path

import numpy as np
import pytest

from dexskill.grasp import load_scenario, shipped_scenarios
from tests.helpers import TWO_FINGER_SCENARIO

cli_app = import_module("dexskill.cli.app")  # the module; the package's ``app`` is the Typer object


def dexskill(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], *args: str
) -> tuple[int, str, str]:
    """Run the CLI entry point with ``args``: (exit code, stdout, stderr)."""
    monkeypatch.setattr(sys, "argv", ["dexskill", *args])
    with pytest.raises(SystemExit) as exit_info:
        cli_app.main()
    captured = capsys.readouterr()
    code = exit_info.value.code
    return (0 if code is None else int(code)), captured.out, captured.err


def one_error_line(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert "Traceback" not in stderr
    assert len(lines) == 1, stderr
    assert lines[0].startswith("error: "), lines[0]
    return lines[0]


SOFT_PINCH_MU_ZERO = """
[object]
name = "frictionless twist"
wrench = [0.0, 0.0, 0.0, 0.1, 0.0, 0.0]

[[contact]]
position = [0.03, 0.0, 0.0]
normal = [-1.0, 0.0, 0.0]
model = "soft_finger"
mu = 0.0
torsion_mu = 0.004
min_normal = 0.5

[[contact]]
position = [-0.03, 0.0, 0.0]
normal = [1.0, 0.0, 0.0]
model = "soft_finger"
mu = 0.0
torsion_mu = 0.004
min_normal = 0.5
"""


@pytest.mark.parametrize(
    ("old", "new", "field", "allowed"),
    [
        # huge values: each would reach HiGHS as an "infinite" coefficient or bound
        ("wrench = [0.0, 0.0, -1.0,", "wrench = [0.0, 0.0, -1e20,", "[object].wrench[2]", "1e+06"),
        ("wrench = [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]", "mass = 1e20", "[object].mass", "<= 1000 kg, got 1e+20"),
        ("wrench = [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]", "mass = 5e4", "[object].mass", "<= 1000 kg"),
        (
            "wrench = [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]",
            "mass = 1.0\ngravity = [0.0, 0.0, -1e5]",
            "[object].gravity[2]",
            "1000 m/s²",
        ),
        ("mu = 0.5", "mu = 1e20", "contact[0].mu", "<= 10, got 1e+20"),
        ("mu = 0.5", "mu = 50.0", "contact[0].mu", "<= 10"),
        ("mu = 0.5", "mu = 1e-12", "contact[0].mu", "0 or in [1e-06, 10]"),
        ("position = [0.03, 0.0, 0.0]", "position = [1e20, 0.0, 0.0]", "contact[0].position[0]", "1e+06"),
        ("min_normal = 0.1", "min_normal = 1e20", "contact[0].min_normal", "1e+06 N"),
        ("min_normal = 0.1", "min_normal = 0.1\nmax_normal = 1e300", "contact[0].max_normal", "1e+06 N"),
        (
            'model = "point_friction"',
            'model = "soft_finger"\ntorsion_mu = 5.0',
            "contact[0].torsion_mu",
            "<= 1 m",
        ),
        # NaN and infinity
        ("mu = 0.5", "mu = nan", "contact[0].mu", "finite"),
        ("wrench = [0.0, 0.0, -1.0,", "wrench = [0.0, 0.0, inf,", "[object].wrench[2]", "finite"),
        ("normal = [-1.0, 0.0, 0.0]", "normal = [-inf, 0.0, 0.0]", "contact[0].normal[0]", "finite"),
        ("normal = [-1.0, 0.0, 0.0]", "normal = [-1.0, 0.0, nan]", "contact[0].normal[2]", "finite"),
        # types and names
        ("mu = 0.5", 'mu = "high"', "contact[0].mu", "a number"),
        ("[object]", "[object]\nname = 7", "[object] name", "printable characters"),
    ],
)
def test_a_bad_scenario_value_is_exit_2_naming_file_field_and_range(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    old: str,
    new: str,
    field: str,
    allowed: str,
) -> None:
    assert old in TWO_FINGER_SCENARIO
    path = tmp_path / "bad.toml"
    path.write_text(TWO_FINGER_SCENARIO.replace(old, new, 1), encoding="utf-8")
    for command in (("grasp", "solve", str(path), "--method", "socp"), ("grasp", "quality", str(path))):
        code, out, err = dexskill(monkeypatch, capsys, *command)
        assert code == 2
        assert out == ""
        line = one_error_line(err)
        assert str(path) in line and field in line and allowed in line, line
        assert "HiGHS" not in line and "RuntimeError" not in line


def test_a_non_utf8_scenario_is_exit_2_in_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "latin1.toml"
    path.write_bytes(
        TWO_FINGER_SCENARIO.replace("[object]", '[object]\nname = "pr\xe9hension"').encode("latin-1")
    )
    code, out, err = dexskill(monkeypatch, capsys, "grasp", "solve", str(path))
    assert code == 2 and out == ""
    line = one_error_line(err)
    assert str(path) in line and "not UTF-8" in line


def test_a_byte_order_mark_is_not_part_of_the_first_key(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + TWO_FINGER_SCENARIO.encode("utf-8"))
    code, out, _ = dexskill(monkeypatch, capsys, "grasp", "solve", str(path), "--json")
    assert code == 0
    assert json.loads(out)["residual"] <= 1e-9


def test_markup_in_a_name_and_a_path_prints_verbatim(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # Rich would read "[/x]" as a closing tag and raise MarkupError, or eat "[bold]".
    name = "odd[/x] [bold]grip[/bold] [m]"
    path = tmp_path / "[bold]grasp[m].toml"  # a file name cannot hold "/"
    path.write_text(TWO_FINGER_SCENARIO.replace("[object]", f'[object]\nname = "{name}"'), encoding="utf-8")
    code, _, err = dexskill(monkeypatch, capsys, "grasp", "solve", str(path))
    assert code == 0
    assert err.splitlines()[0].startswith(f"{name}: optimal")
    code, _, err = dexskill(monkeypatch, capsys, "grasp", "quality", str(path))
    assert code == 0 and err.startswith(f"{name}: force closure")
    path.write_text(TWO_FINGER_SCENARIO.replace("mu = 0.5", "mu = -1.0", 1), encoding="utf-8")
    code, _, err = dexskill(monkeypatch, capsys, "grasp", "solve", str(path))
    assert code == 2 and str(path) in one_error_line(err)
    code, _, err = dexskill(monkeypatch, capsys, "grasp", "solve", "[/x]nothing[bold]")
    assert code == 2
    line = one_error_line(err)
    assert "[/x]nothing[bold]" in line and "sphere-four-fingers" in line  # lists the shipped names


def test_shipped_scenarios_are_found_by_bare_name_from_any_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    assert {"sphere-four-fingers", "pinch-box"} <= set(shipped_scenarios())
    for name in shipped_scenarios():
        for spelling in (name, f"{name}.toml"):
            code, out, err = dexskill(monkeypatch, capsys, "grasp", "solve", spelling, "--json")
            assert code == 0, err
            assert json.loads(out)["residual"] <= 1e-8
    assert load_scenario("pinch-box").name == "box pinch"


def test_a_huge_normal_is_a_direction_not_an_overflow(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """[-1e200, 0, 1e200] once overflowed to a zero normal and an 'infeasible' grasp."""
    path = tmp_path / "huge-normal.toml"
    path.write_text(
        TWO_FINGER_SCENARIO.replace("normal = [-1.0, 0.0, 0.0]", "normal = [-1e200, 0.0, 1e200]", 1),
        encoding="utf-8",
    )
    normal = load_scenario(path).contacts[0].normal
    assert np.allclose(normal, [-math.sqrt(0.5), 0.0, math.sqrt(0.5)], atol=1e-15)
    plain = tmp_path / "plain-normal.toml"
    plain.write_text(
        TWO_FINGER_SCENARIO.replace("normal = [-1.0, 0.0, 0.0]", "normal = [-1.0, 0.0, 1.0]", 1),
        encoding="utf-8",
    )
    results = []
    for scenario in (path, plain):
        code, out, err = dexskill(monkeypatch, capsys, "grasp", "solve", str(scenario), "--json")
        assert code in (0, 1), err
        results.append(json.loads(out))
    assert results[0] == results[1]  # the same grasp, whatever the normal's length


def test_mu_zero_soft_fingers_agree_between_lp_and_socp_on_the_command_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The reported bug: SOCP gave 1.0 N in total (the two f0) where the LP, rightly, says 25 N."""
    path = tmp_path / "twist.toml"
    path.write_text(SOFT_PINCH_MU_ZERO, encoding="utf-8")
    totals = {}
    for method in ("lp", "socp"):
        code, out, err = dexskill(
            monkeypatch, capsys, "grasp", "solve", str(path), "--method", method, "--json"
        )
        assert code == 0, err
        doc = json.loads(out)
        assert doc["residual"] <= 1e-8
        c = np.array(doc["c"])
        assert np.all(np.abs(c[[3, 7]]) <= 0.004 * c[[0, 4]] * (1 + 1e-6))
        totals[method] = doc["total_normal"]
    assert totals["lp"] == pytest.approx(25.0, rel=1e-9)
    assert totals["socp"] == pytest.approx(totals["lp"], rel=1e-6)


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (("grasp", "solve", "sphere-four-fingers", "--facets", "100000"), "facets"),
        (("grasp", "quality", "sphere-four-fingers", "--edges", "1000000000"), "edges"),
        (("grasp", "solve", "x" * 5000), "no such file"),
        (("pen", "--mu", "1e20"), "pen mu"),
        (("pen", "--mu", "nan"), "pen mu"),
        (("pen", "--radius", "1e300"), "pen radius_m"),
        (("pen", "--weight", "1e20"), "pen weight_n"),
        (("pen", "--alpha1", "inf"), "pen alpha_m_s[0]"),
        (("pen", "--t4", "1e20"), "pen t_switch_s[4]"),
        (("pen", "--dt", "1e-12"), "pen dt"),
        (("pen", "--duration", "3000", "--dt", "0.001"), "pen dt"),  # 3 million samples
    ],
)
def test_bad_options_are_exit_2_naming_the_option(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], args: tuple[str, ...], field: str
) -> None:
    code, out, err = dexskill(monkeypatch, capsys, *args)
    assert code == 2 and out == ""
    assert field in one_error_line(err)


def test_a_bad_plot_path_is_refused_before_the_work(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for plot, field in (
        (tmp_path / "fig.nosuchformat", "unknown image format"),
        (blocker / "fig.png", str(blocker)),
    ):
        code, _, err = dexskill(monkeypatch, capsys, "pen", "--plot", str(plot))
        assert code == 2
        assert field in one_error_line(err)
    assert blocker.read_text() == "x"


def test_units_show_in_help(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    # Rich markup would swallow "[m]" and "[s]" as tags.
    code, out, _ = dexskill(monkeypatch, capsys, "pen", "--help")
    assert code == 0
    assert "Pen radius r [m]." in out and "Time step [s]." in out and "[m/s]" in out
    code, out, _ = dexskill(monkeypatch, capsys, "grasp", "solve", "--help")
    assert code == 0 and "SCENARIO.toml" in out
