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
from dexskill.devices.glove_calibration import GloveCalibration, fit_linear
from dexskill.devices.glove_emulator import EmulatedUser
from dexskill.devices.glove_patterns import table1_patterns
from dexskill.hands.human import GLOVE_FINGERS
from dexskill.sim import load_episode
from dexskill.skills.acquisition import get_task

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
    tmp_path: Path, run: Callable[..., Result]
) -> None:
    out = tmp_path / "paper.json"
    proc = run(
        "glove",
        "calibrate",
        "--patterns",
        TABLE1,
        "--user",
        "paper",
        "--alpha",
        "1e-4",
        "--out",
        str(out),
        "--json",
    )
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert set(doc["training_rmse_deg"]) == {"theta1", "theta2", "theta3"}
    assert doc["training_rmse_all_deg"] < 1.0
    assert out.is_file()

    readings = tmp_path / "readings.csv"
    t1 = table1_patterns()
    readings.write_text(
        "psi1_deg,psi2_deg\n" + "\n".join(f"{a:.2f},{b:.2f}" for a, b in np.rad2deg(t1.psi_rad))
    )
    angles = tmp_path / "angles.csv"
    proc = run("glove", "apply", "--calibration", str(out), "--input", str(readings), "--output", str(angles))
    assert proc.returncode == 0, proc.stderr
    lines = angles.read_text().splitlines()
    assert lines[0] == "theta1_deg,theta2_deg,theta3_deg" and len(lines) == 21
    got = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    assert np.sqrt(np.mean((got - np.rad2deg(t1.theta_rad)) ** 2)) < 1.0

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
