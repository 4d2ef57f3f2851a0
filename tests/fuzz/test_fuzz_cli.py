"""A few mutated files through the real command: exit 0, 1 or 2 with one line on stderr, never 3."""

from __future__ import annotations

import sys
from collections.abc import Callable
from importlib import import_module, resources
from pathlib import Path

import pytest

from dexskill.hands.retarget import HUMAN_POSE_COLUMNS
from dexskill.skills import SkillStore
from tests.fuzz.harness import TIMEOUT_S, Outcome, guarded
from tests.fuzz.test_fuzz_recording import recording
from tests.skills.sample import sample_arrays, sample_meta, sample_tags

pytestmark = pytest.mark.fuzz

cli_app = import_module("dexskill.cli.app")  # the module; the package's ``app`` is the Typer object
_DATA = resources.files("dexskill.data")
SCENARIO = (_DATA / "scenarios" / "pinch-box.toml").read_text(encoding="utf-8")
PATTERNS = (_DATA / "glove" / "table1_index.csv").read_text(encoding="utf-8")
JAR = (_DATA / "objects" / "flat-jar.toml").read_text(encoding="utf-8")


def _latin1(text: str) -> bytes:
    return text.replace("box pinch", "boîte").encode("latin-1")


def _pattern_column(column: int, value: Callable[[str], str]) -> bytes:
    lines = PATTERNS.splitlines()
    out = []
    header_seen = False
    for line in lines:
        if line.startswith("#") or not line.strip():
            out.append(line)
        elif not header_seen:
            header_seen = True
            out.append(line)
        else:
            cells = line.split(",")
            cells[column] = value(cells[column])
            out.append(",".join(cells))
    return ("\n".join(out) + "\n").encode()


BAD = (2,)
"""Bad input: exit 2 with one line naming the file."""
RAN = (0, 1)
"""The input is valid: the command ran and found a solution (0) or found none (1)."""

SCENARIOS = {
    "valid with a BOM": b"\xef\xbb\xbf" + SCENARIO.encode(),
    "latin-1": _latin1(SCENARIO),
    "utf-16": SCENARIO.encode("utf-16"),
    "huge wrench": SCENARIO.replace("-2.0", "-1e300").encode(),
    "mu of 1e20": SCENARIO.replace("mu = 0.8", "mu = 1e20").encode(),
    "markup name": SCENARIO.replace("box pinch", "[/x]").encode(),
    "normal overflowing": SCENARIO.replace("[-1.0, 0.0, 0.0]", "[-1e200, 0.0, 1e200]").encode(),
    "no object": SCENARIO.replace("[object]", "[objet]").encode(),
}
OBJECTS = {
    "35 nm sphere": b'name = "dust"\nshape = "sphere"\nradius = 35e-9\nmass = 0.1\n',
    "mass 1e-300": JAR.replace("mass = 0.2", "mass = 1e-300").encode(),
    "2**40 sides": JAR.replace("sides = 8", f"sides = {2**40}").encode(),
    "markup name": JAR.replace('name = "flat-jar"', 'name = "[/x]"').encode(),
    "latin-1": JAR.replace("corners", "coins à").encode("latin-1"),
}
PATTERN_FILES = {
    "theta1 of 720 deg": _pattern_column(2, lambda _: "720"),
    "constant theta2": _pattern_column(3, lambda _: "45"),
    "psi2 equal to psi1": _pattern_column(1, lambda cell: cell),  # replaced below: column 1 := column 0
    "latin-1": ("# é\n" + PATTERNS).encode("latin-1"),
    "a BOM on the header": b"\xef\xbb\xbf" + PATTERNS.encode(),
    "no psi2 column": PATTERNS.replace("psi2_deg", "psi_2").encode(),
    # Past the csv module's 128-KiB field limit, which raised its own csv.Error (exit 3).
    "a 200-KB cell": (PATTERNS + "1," + "9" * 200_000 + "\n").encode(),
}


def _collinear() -> bytes:
    out = []
    for line in PATTERNS.splitlines():
        cells = line.split(",")
        if (
            line.startswith("#")
            or len(cells) < 5
            or not cells[0].strip().lstrip("-").replace(".", "").isdigit()
        ):
            out.append(line)
        else:
            out.append(",".join([cells[0], cells[0], *cells[2:]]))
    return ("\n".join(out) + "\n").encode()


PATTERN_FILES["psi2 equal to psi1"] = _collinear()


def run_cli(
    args: list[str], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> tuple[int, str]:
    """Run ``dexskill ARGS`` in this process; its exit code and stderr."""
    monkeypatch.setattr(sys, "argv", ["dexskill", *args])
    codes: list[int] = []

    def call() -> None:
        with pytest.raises(SystemExit) as exit_info:
            cli_app.main()
        code = exit_info.value.code
        codes.append(code if isinstance(code, int) else 1)

    verdict = guarded(call, TIMEOUT_S * 3)
    stderr = capsys.readouterr().err
    assert verdict.outcome is Outcome.RESULT, f"{verdict}; stderr: {stderr}"
    return codes[0], stderr


SCENARIO_EXITS = {"valid with a BOM": RAN, "markup name": RAN, "normal overflowing": RAN}
"""Exit codes allowed per case (BAD for the others). A huge normal is only a direction: it is normalised."""
PATTERN_EXITS = {"a BOM on the header": RAN}


def check_exit(code: int, stderr: str) -> None:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert code in (0, 1, 2), f"exit {code}: {stderr}"
    assert "Traceback" not in stderr and "internal error" not in stderr, stderr
    if code == 2:
        assert len(lines) == 1 and lines[0].startswith("error: "), stderr


@pytest.fixture(autouse=True)
def _log_in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("DEXSKILL_LOG", str(tmp_path / "internal-error.log"))


@pytest.mark.parametrize("case", sorted(SCENARIOS))
def test_grasp_commands_on_a_mutated_scenario_exit_as_documented(
    case: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "scenario.toml"
    path.write_bytes(SCENARIOS[case])
    for command in (["grasp", "solve", str(path), "--json"], ["grasp", "quality", str(path), "--json"]):
        code, stderr = run_cli(command, monkeypatch, capsys)
        check_exit(code, stderr)
        assert code in SCENARIO_EXITS.get(case, BAD), stderr


@pytest.mark.parametrize("case", sorted(OBJECTS))
def test_sim_grasp_on_a_mutated_object_exits_2_in_one_line(
    case: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "object.toml"
    path.write_bytes(OBJECTS[case])
    code, stderr = run_cli(
        ["sim", "grasp", "--object", str(path), "--hold", "0.1", "--json"], monkeypatch, capsys
    )
    check_exit(code, stderr)
    assert code == 2, stderr
    assert str(path) in stderr


@pytest.mark.parametrize("case", ["a 200-KB cell", "a symlink to /dev/zero"])
def test_glove_apply_on_readings_no_reader_can_take_exits_2(
    case: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    calibration = tmp_path / "fuzz.glove.json"
    fit = ["glove", "calibrate", "--patterns", "table1_index.csv", "--user", "fuzz", "--alpha", "0.01"]
    code, stderr = run_cli([*fit, "--finger", "thumb", "--out", str(calibration)], monkeypatch, capsys)
    assert code == 0, stderr
    readings = tmp_path / "readings.csv"
    if case == "a symlink to /dev/zero":  # endless, and stat() says 0 bytes: it was read forever
        readings.symlink_to("/dev/zero")
    else:
        readings.write_text("psi1_deg,psi2_deg\n10,20\n30," + "4" * 200_000 + "\n")
    out = tmp_path / "angles.csv"
    command = ["glove", "apply", "--calibration", str(calibration), "--finger", "thumb"]
    code, stderr = run_cli([*command, "--input", str(readings), "--output", str(out)], monkeypatch, capsys)
    check_exit(code, stderr)
    assert code == 2 and str(readings) in stderr and not out.exists(), stderr


@pytest.mark.parametrize("case", sorted(PATTERN_FILES))
def test_glove_calibrate_on_mutated_patterns_exits_as_documented(
    case: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "patterns.csv"
    path.write_bytes(PATTERN_FILES[case])
    out = tmp_path / "fuzz.glove.json"
    command = ["glove", "calibrate", "--patterns", str(path), "--user", "fuzz", "--out", str(out), "--json"]
    code, stderr = run_cli(command, monkeypatch, capsys)
    check_exit(code, stderr)
    assert code in PATTERN_EXITS.get(case, BAD), stderr


def _same_file_case(
    case: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> tuple[list[str], Callable[[], bool]]:
    """(the command, whether the input it would have overwritten still reads as before)."""
    if case == "skill export over its store":
        db = tmp_path / "skills.sqlite"
        with SkillStore(db) as store:
            store.put("pen", sample_meta(), sample_arrays(), sample_tags())
        link = tmp_path / "link.sqlite"  # the same file under another name
        link.symlink_to(db)

        def kept() -> bool:
            with SkillStore(db) as store:
                return [s.ref for s in store.find()] == ["pen@1"]

        return ["skill", "export", "pen", "--out", str(link), "--db", str(db)], kept
    if case == "export over its recording":
        rec = tmp_path / "run.h5"
        rec.write_bytes(recording())
        command = ["export", str(rec), "--mcap", f"{tmp_path}/sub/../run.h5", "--overwrite"]
        return command, lambda: rec.read_bytes() == recording()
    if case == "retarget over its poses":
        poses = tmp_path / "poses.csv"
        text = ",".join(HUMAN_POSE_COLUMNS) + "\n" + ",".join(["0.2"] * 9 + ["0.0"]) + "\n"
        poses.write_text(text)
        return (
            ["retarget", "--input", str(poses), "--output", str(poses)],
            lambda: poses.read_text() == text,
        )
    calibration = tmp_path / "fuzz.glove.json"
    fit = ["glove", "calibrate", "--patterns", "table1_index.csv", "--user", "fuzz", "--alpha", "0.01"]
    code, stderr = run_cli([*fit, "--finger", "thumb", "--out", str(calibration)], monkeypatch, capsys)
    assert code == 0, stderr
    readings = tmp_path / "readings.csv"
    text = "psi1_deg,psi2_deg\n10,20\n30,40\n"
    readings.write_text(text)
    command = [
        "glove",
        "apply",
        "--calibration",
        str(calibration),
        "--finger",
        "thumb",
        "--input",
        str(readings),
    ]
    return [*command, "--output", str(readings)], lambda: readings.read_text() == text


@pytest.mark.parametrize(
    "case",
    [
        "skill export over its store",
        "export over its recording",
        "retarget over its poses",
        "glove apply over its readings",
    ],
)
def test_an_output_that_is_the_commands_own_input_is_refused_and_the_input_kept(
    case: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # Each of these exited 0 having replaced its input: the whole skill store became one .skill.h5 file.
    command, kept = _same_file_case(case, tmp_path, monkeypatch, capsys)
    code, stderr = run_cli(command, monkeypatch, capsys)
    check_exit(code, stderr)
    assert code == 2 and "this command reads" in stderr, stderr
    assert kept()


@pytest.mark.parametrize("case", ["a --record that is no recording", "--extract into a damaged store"])
def test_acquire_refuses_its_outputs_before_calibrating_and_running(
    case: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # Both were refused only after the emulated user's calibration and the whole run (8-18 s);
    # the damaged store after the run had written the recording.
    acquire_cli = import_module("dexskill.cli.acquire")

    def too_early(*_args: object, **_kwargs: object) -> None:
        raise AssertionError("calibrated before the outputs were checked")

    monkeypatch.setattr(acquire_cli, "calibrate", too_early)
    record, db = tmp_path / "acq.h5", tmp_path / "skills.sqlite"
    garbage = b"not a recording nor a store" * 40
    command = ["acquire", "--user", "default-user", "--source", "emulator", "--record", str(record)]
    if case == "a --record that is no recording":
        record.write_bytes(garbage)
        command += ["--task", "free-motion"]
    else:
        db.write_bytes(garbage)
        command += ["--task", "grasp-and-lift", "--extract", "lift", "--db", str(db)]
    code, stderr = run_cli(command, monkeypatch, capsys)
    check_exit(code, stderr)
    assert code == 2, stderr
    assert str(record if case.startswith("a --record") else db) in stderr
    assert (record.read_bytes() == garbage) if case.startswith("a --record") else not record.exists()
    assert not db.exists() or db.read_bytes() == garbage
