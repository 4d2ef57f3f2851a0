"""``dexskill glove`` and ``dexskill acquire`` as a user runs them."""

import json
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
import pytest

from dexskill.cli.app import main
from dexskill.devices.glove import write_samples_csv
from dexskill.devices.glove_calibration import GloveCalibration
from dexskill.devices.glove_emulator import EmulatedUser
from dexskill.devices.glove_fit import fit_linear, fit_network
from dexskill.devices.glove_patterns import table1_patterns
from dexskill.experiments.acquisition import get_task
from dexskill.hands.human import GLOVE_FINGERS, GloveFinger
from dexskill.sim import load_episode

TABLE1 = str(Path(__file__).parents[2] / "src/dexskill/data/glove/table1_index.csv")


def _quick_calibration(user: EmulatedUser, rng: np.random.Generator) -> GloveCalibration:
    """Affine calibrations (microseconds to fit): these tests are about the stream, not the network."""
    fingers = {f: fit_linear(user.measure_patterns(f, 12, rng), offset=True) for f in GLOVE_FINGERS}
    return GloveCalibration(user.profile.name, fingers)


@dataclass
class Result:
    returncode: int
    stdout: str
    stderr: str


@pytest.fixture
def run(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> Callable[..., Result]:
    """The ``dexskill`` entry point in-process (a subprocess, as tests/cli uses, costs 1.5 s a call)."""

    def invoke(*args: str) -> Result:
        capsys.readouterr()
        monkeypatch.setattr(sys, "argv", ["dexskill", *args])
        with pytest.raises(SystemExit) as exit_info:
            main()
        captured = capsys.readouterr()
        return Result(int(exit_info.value.code or 0), captured.out, captured.err)

    return invoke


def test_calibrate_table1_reports_training_error_per_joint(
    tmp_path: Path, run: Callable[..., Result], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The README's command: the shipped patterns by bare name, the default USER.glove.json."""
    monkeypatch.chdir(tmp_path)
    proc = run(
        "glove", "calibrate", "--patterns", "table1_index.csv", "--user", "paper", "--alpha", "1e-2", "--json"
    )
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    out = tmp_path / "paper.glove.json"
    assert doc["out"] == "paper.glove.json" and out.is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["paper.glove.json"]  # no temporary left
    # The command and the library, same seed: the same network, to the last bit.
    t1 = table1_patterns()
    expected = fit_network(t1, alpha=1e-2, seed=0)
    assert list(doc["training_rmse_deg"].values()) == np.rad2deg(expected.training_rmse_rad).tolist()
    saved = GloveCalibration.load(out).finger(GloveFinger.INDEX)
    for name, value in expected.params.items():
        assert np.array_equal(saved.params[name], value), name

    readings = tmp_path / "readings.csv"
    readings.write_text(
        "psi1_deg,psi2_deg\n" + "\n".join(f"{a:.4f},{b:.4f}" for a, b in np.rad2deg(t1.psi_rad))
    )
    angles = tmp_path / "angles.csv"
    proc = run("glove", "apply", "--calibration", str(out), "--input", str(readings), "--output", str(angles))
    assert proc.returncode == 0, proc.stderr
    lines = angles.read_text().splitlines()
    assert lines[0] == "theta1_deg,theta2_deg,theta3_deg" and len(lines) == 21
    got = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    assert np.allclose(got, np.rad2deg(expected.apply(t1.psi_rad)), atol=2e-4)

    proc = run(
        "glove",
        "apply",
        "--calibration",
        str(out),
        "--finger",
        "thumb",
        "--input",
        str(readings),
        "--output",
        str(angles),
    )
    assert proc.returncode == 2 and "has no thumb calibration" in proc.stderr


def test_two_calibrations_with_the_same_seed_write_the_same_file(
    tmp_path: Path, run: Callable[..., Result]
) -> None:
    texts = []
    for name in ("a.json", "b.json"):
        proc = run(
            "glove", "calibrate", "--patterns", TABLE1, "--user", "paper", "--seed", "4",
            "--alpha", "1e-2", "--out", str(tmp_path / name), "--json",
        )  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        texts.append((tmp_path / name).read_text())
    assert texts[0] == texts[1]


def _one_error_line(proc: Result) -> str:
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    return lines[0]


@pytest.mark.parametrize("user", ["../x", "a/b", ".hidden", "", "x" * 65])
def test_a_user_name_that_is_not_one_file_name_exits_2(
    tmp_path: Path, run: Callable[..., Result], monkeypatch: pytest.MonkeyPatch, user: str
) -> None:
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    line = _one_error_line(run("glove", "calibrate", "--patterns", TABLE1, "--user", user))
    assert f"--user {user!r} is not allowed: use 1-64 letters" in line
    assert list(tmp_path.rglob("*.json")) == []


@pytest.mark.parametrize(
    ("row", "message"),
    [
        ("0,0,720,0,0", "row 21, theta1_deg = 720 is outside the joint range of theta1, -30…100 deg"),
        ("500,0,0,0,0", "row 21, psi1_deg = 500 is outside the sensor's range, -180…180 deg"),
    ],
)
def test_out_of_range_patterns_exit_2_naming_the_row_and_column(
    tmp_path: Path, run: Callable[..., Result], row: str, message: str
) -> None:
    path = tmp_path / "p.csv"
    path.write_text(Path(TABLE1).read_text() + row + "\n")
    line = _one_error_line(
        run("glove", "calibrate", "--patterns", str(path), "--user", "x", "--out", str(tmp_path / "c.json"))
    )
    assert line == f"error: {path}: {message}"
    assert not (tmp_path / "c.json").exists()


def test_non_utf8_and_bom_patterns(tmp_path: Path, run: Callable[..., Result]) -> None:
    latin = tmp_path / "latin.csv"
    latin.write_bytes(Path(TABLE1).read_text().replace("Table 1", "Tabl\xe9 1").encode("latin-1"))
    line = _one_error_line(run("glove", "compare", "--patterns", str(latin), "--folds", "5"))
    assert f"{latin}: not UTF-8 text" in line
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + b"psi1_deg,psi2_deg\n10,20\n")
    cal = tmp_path / "c.json"
    GloveCalibration("u", {GloveFinger.INDEX: fit_linear(table1_patterns())}).save(cal)
    proc = run(
        "glove", "apply", "--calibration", str(cal), "--input", str(bom), "--output", str(tmp_path / "o.csv")
    )
    assert proc.returncode == 0, proc.stderr


def test_output_paths_that_cannot_be_written_exit_2(tmp_path: Path, run: Callable[..., Result]) -> None:
    cal = tmp_path / "c.json"
    GloveCalibration("u", {GloveFinger.INDEX: fit_linear(table1_patterns())}).save(cal)
    readings = tmp_path / "r.csv"
    readings.write_text("psi1_deg,psi2_deg\n10,20\n")
    line = _one_error_line(
        run("glove", "apply", "--calibration", str(cal), "--input", str(readings), "--output", str(tmp_path))
    )
    assert f"{tmp_path}: is a directory; the --output must be a file path" in line
    line = _one_error_line(
        run(
            "glove",
            "apply",
            "--calibration",
            str(cal),
            "--input",
            str(readings),
            "--output",
            str(cal / "o.csv"),
        )
    )
    assert f"{cal}: exists and is not a folder; the --output needs a folder there" in line
    line = _one_error_line(
        run("glove", "compare", "--patterns", TABLE1, "--folds", "5", "--plot", str(readings))
    )
    assert f"{readings}: exists and is not a folder; the --plot needs a folder there" in line
    line = _one_error_line(
        run("glove", "calibrate", "--patterns", TABLE1, "--user", "u", "--out", str(tmp_path))
    )
    assert "is a directory; the calibration file must be a file path" in line
    readings.write_text("psi1_deg,psi2_deg\n10,720\n")
    line = _one_error_line(
        run(
            "glove",
            "apply",
            "--calibration",
            str(cal),
            "--input",
            str(readings),
            "--output",
            str(tmp_path / "o.csv"),
        )
    )
    assert line == f"error: {readings}: row 1, psi2_deg: must be <= 180 deg, got 720"


def test_units_show_in_help(run: Callable[..., Result]) -> None:
    proc = run("glove", "calibrate", "--help")
    assert proc.returncode == 0
    assert "[deg]" in " ".join(proc.stdout.split())
    proc = run("glove", "apply", "--help")
    assert "theta1_deg,theta2_deg,theta3_deg [deg]" in " ".join(proc.stdout.split())


def test_compare_leave_one_out_with_plots(tmp_path: Path, run: Callable[..., Result]) -> None:
    proc = run("glove", "compare", "--patterns", TABLE1, "--json", "--plot", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    models = doc["models"]
    assert doc["validation"] == "leave-one-out"
    assert models["network-2-10-3"]["rmse_deg"] < models["linear"]["rmse_deg"]
    assert models["network-2-10-3"]["tip_error_mean_m"] < models["linear"]["tip_error_mean_m"]
    assert doc["network_vs_linear"] > 1.25
    for key in ("fig8", "fig11"):
        assert Path(doc["plots"][key]).stat().st_size > 10_000


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("psi1_deg,psi2_deg,theta1_deg\n1,2,3\n", "missing columns theta2_deg, theta3_deg"),
        ("psi1_deg,psi2_deg,theta1_deg,theta2_deg,theta3_deg\n" + "1,2,3,4,5\n" * 3, "needs at least 10"),
    ],
)
def test_bad_patterns_exit_2_with_a_message(
    tmp_path: Path, run: Callable[..., Result], body: str, message: str
) -> None:
    path = tmp_path / "p.csv"
    path.write_text(body)
    proc = run(
        "glove", "calibrate", "--patterns", str(path), "--user", "x", "--out", str(tmp_path / "c.json")
    )
    assert proc.returncode == 2
    assert message in proc.stderr and "Traceback" not in proc.stderr


def test_acquire_with_the_emulator_records_a_grasp_and_lift(
    tmp_path: Path, run: Callable[..., Result]
) -> None:
    user = tmp_path / "bob.toml"
    user.write_text('name = "bob"\nhand_length_m = 0.2\n')
    record = tmp_path / "run.h5"
    proc = run(
        "acquire", "--user", str(user), "--source", "emulator", "--task", "grasp-and-lift",
        "--record", str(record), "--json",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["ended_by"] == "source-end" and not doc["dropped"] and doc["samples"] == 331
    with h5py.File(record) as f:
        episode = f[doc["episode"]]
        for name in ("q", "q_cmd", "tau", "contact_force_n", "object_pos"):
            assert episode[name].shape[0] == doc["world_steps"]
        for name in (
            "t_s",
            "psi_rad",
            "theta_rad",
            "finger_force_n",
            "feedback_allegro_nm",
            "feedback_glove_nm",
        ):
            assert episode["glove"][name].shape[0] == 331
        assert episode["glove"].attrs["user"] == "bob"


def test_acquire_rejects_bad_sources(tmp_path: Path, run: Callable[..., Result]) -> None:
    user = tmp_path / "bob.toml"
    user.write_text('name = "bob"\n')
    proc = run(
        "acquire",
        "--user",
        str(user),
        "--source",
        "bluetooth",
        "--task",
        "grasp-and-lift",
        "--record",
        str(tmp_path / "r.h5"),
    )
    assert proc.returncode == 2 and "use emulator, csv:FILE or serial:PORT" in proc.stderr
    proc = run(
        "acquire",
        "--user",
        str(user),
        "--source",
        "emulator",
        "--task",
        "juggle",
        "--record",
        str(tmp_path / "r.h5"),
    )
    assert proc.returncode == 2 and "known tasks: grasp-and-lift, free-motion" in proc.stderr
    glove_csv = tmp_path / "g.csv"
    glove_csv.write_text("t_s\n")
    proc = run(
        "acquire",
        "--user",
        str(user),
        "--source",
        f"csv:{glove_csv}",
        "--task",
        "free-motion",
        "--record",
        str(tmp_path / "r.h5"),
    )
    assert proc.returncode == 2 and "missing columns" in proc.stderr


def test_acquire_from_a_csv_stream_with_a_saved_calibration(
    tmp_path: Path, run: Callable[..., Result]
) -> None:
    """The hardware path without hardware: a recorded glove stream and the user's calibration file."""
    rng = np.random.default_rng(4)
    user = EmulatedUser.random(rng, name="carol")
    cal = _quick_calibration(user, rng)
    cal_path = tmp_path / "carol.glove.json"
    cal.save(cal_path)
    motion = get_task("free-motion").motion
    samples = [user.sample(0.01 * k, motion.at(0.01 * k), rng) for k in range(100)]
    stream = tmp_path / "stream.csv"
    write_samples_csv(stream, samples)
    profile = tmp_path / "carol.toml"
    profile.write_text('name = "carol"\n')
    record = tmp_path / "r.h5"
    proc = run(
        "acquire", "--user", str(profile), "--source", f"csv:{stream}", "--calibration", str(cal_path),
        "--task", "free-motion", "--record", str(record), "--json",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["samples"] == 100 and doc["ended_by"] == "source-end"
    with h5py.File(record) as f:
        psi = f[doc["episode"]]["glove/psi_rad"][()]
    assert np.allclose(psi, [s.psi_rad for s in samples], atol=np.deg2rad(1e-4))
    proc = run(
        "acquire", "--user", str(profile), "--source", f"csv:{stream}", "--task", "free-motion",
        "--record", str(record),
    )  # fmt: skip
    assert proc.returncode == 2 and "--calibration is required" in proc.stderr


def test_acquire_from_a_silent_serial_glove_exits_2_and_keeps_the_file(
    tmp_path: Path, run: Callable[..., Result]
) -> None:
    master, slave = os.openpty()
    try:
        rng = np.random.default_rng(5)
        cal_path = tmp_path / "dan.glove.json"
        _quick_calibration(EmulatedUser.random(rng, name="dan"), rng).save(cal_path)
        profile = tmp_path / "dan.toml"
        profile.write_text('name = "dan"\n')
        record = tmp_path / "r.h5"
        proc = run(
            "acquire", "--user", str(profile), "--source", f"serial:{os.ttyname(slave)}",
            "--calibration", str(cal_path), "--task", "grasp-and-lift", "--record", str(record),
        )  # fmt: skip
    finally:
        os.close(master)
        os.close(slave)
    assert proc.returncode == 2
    assert "sent no complete line" in proc.stderr and f"saved in {record}" in proc.stderr
    episode = load_episode(record)
    assert episode.attrs["ended_by"] == "glove-stalled" and episode.n_steps == 0


def test_acquire_refuses_a_profile_name_that_is_not_a_file_name_and_odd_outputs(
    tmp_path: Path, run: Callable[..., Result]
) -> None:
    user = tmp_path / "evil.toml"
    user.write_text('name = "../x"\n')
    args = ("acquire", "--source", "emulator", "--task", "free-motion")
    line = _one_error_line(run(*args, "--user", str(user), "--record", str(tmp_path / "r.h5")))
    assert f"{user}: name: user name '../x' is not allowed" in line
    assert not (tmp_path / "r.h5").exists()
    user.write_text('name = "eve"\n')
    line = _one_error_line(run(*args, "--user", str(user), "--record", str(tmp_path)))
    assert "is a directory; the --record must be a file path" in line
    line = _one_error_line(
        run(*args, "--user", str(user), "--record", str(tmp_path / "r.h5"), "--seed", "-1")
    )
    assert line == "error: --seed: must be >= 0, got -1"


def test_more_folds_than_patterns_exit_2_naming_both(run: Callable[..., Result]) -> None:
    n = len(table1_patterns())
    # It ran leave-one-out and reported the folds asked for.
    line = _one_error_line(run("glove", "compare", "--patterns", TABLE1, "--folds", str(n + 1)))
    assert f"--folds {n + 1} exceeds the {n} patterns of {TABLE1}" in line
