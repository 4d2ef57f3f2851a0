"""Table 1 as shipped, the patterns CSV and its errors, and §2.4's pattern procedure."""

import re

import numpy as np
import pytest

from dexskill.core.errors import CalibrationError, ConfigError
from dexskill.devices.glove_patterns import (
    MAX_PATTERNS,
    MIN_PATTERNS,
    MIN_SPREAD_DEG,
    PATTERN_COLUMNS,
    TrainingPatterns,
    parse_patterns_csv,
    patterns_from_measurements,
    read_patterns_csv,
    shipped_patterns,
    table1_patterns,
)
from dexskill.hands.human import LOWER_LIMITS_RAD, UPPER_LIMITS_RAD, GloveFinger, default_user

TABLE1_HEADER = ",".join(PATTERN_COLUMNS)


def test_table1_is_the_papers_20_patterns_read_as_documented() -> None:
    t1 = table1_patterns()
    assert len(t1) == 20
    deg = np.rad2deg(np.hstack([t1.psi_rad, t1.theta_rad]))
    assert np.allclose(deg[0], [-20.5, -8.2, 0, 0, 0])
    # The OCR readings the CSV header documents.
    assert np.allclose(deg[5, 0], 4.50) and np.allclose(deg[9, 0], 35.45) and np.allclose(deg[13, 2], 3.44)
    assert np.allclose(deg[10, 3], 5.24) and np.allclose(deg[18, :2], [32.40, 15.60])
    # The plausibility checks the header states.
    offset = deg[:, 2] - deg[:, 0]
    assert offset.min() >= 15 - 0.05 and offset.max() <= 36
    ratio = deg[1:, 4] / deg[1:, 3]
    assert ratio.min() > 0.45 and ratio.max() < 1.15 and abs(ratio.mean() - 0.73) < 0.02
    assert np.all(t1.theta_rad >= LOWER_LIMITS_RAD) and np.all(t1.theta_rad <= UPPER_LIMITS_RAD)
    chain = default_user().chain(GloveFinger.INDEX)
    assert np.all(np.linalg.norm(chain.fk(t1.theta_rad), axis=1) <= chain.reach_m)


def test_table1_targets_survive_an_ik_round_trip() -> None:
    """Each posture's tip, solved back with its θ1, gives the printed θ2 and θ3."""
    t1 = table1_patterns()
    chain = default_user().chain(GloveFinger.INDEX)
    for theta in t1.theta_rad:
        assert np.allclose(chain.ik(chain.fk(theta), theta[0]).theta_rad, theta, atol=1e-9)


def _csv(rows: list[str]) -> str:
    return "\n".join([TABLE1_HEADER, *rows]) + "\n"


def _rows(n: int) -> list[str]:
    return [f"{-20 + 3 * k},{5 * k + 7 * (k % 3)},{2 * k},{4 * k},{3 * k}" for k in range(n)]


def test_pattern_csv_errors_are_clear() -> None:
    with pytest.raises(CalibrationError, match="missing columns theta3_deg"):
        parse_patterns_csv("psi1_deg,psi2_deg,theta1_deg,theta2_deg\n1,2,3,4\n")
    rows = _rows(20)
    rows[4] = "1,2,nan,4,5"
    with pytest.raises(CalibrationError, match="row 5 holds NaN"):
        parse_patterns_csv(_csv(rows))
    with pytest.raises(CalibrationError, match=f"needs at least {MIN_PATTERNS}"):
        parse_patterns_csv(_csv(_rows(MIN_PATTERNS - 1)))
    rows = _rows(20)
    rows[11] = rows[3]
    with pytest.raises(CalibrationError, match="rows 4 and 12 have the same sensor readings"):
        parse_patterns_csv(_csv(rows))
    with pytest.raises(CalibrationError, match="not 5 numbers"):
        parse_patterns_csv(_csv([*_rows(19), "1,2,x,4,5"]))


def test_patterns_from_measurements_put_the_model_tip_on_the_measured_point() -> None:
    rng = np.random.default_rng(3)
    chain = default_user().chain(GloveFinger.INDEX)
    theta = np.deg2rad(np.c_[rng.uniform(0, 70, 20), rng.uniform(5, 90, 20), np.zeros(20)])
    theta[:, 2] = 0.7 * theta[:, 1]
    tips = chain.fk(theta)
    psi = rng.uniform(-0.5, 1.5, (20, 2))
    patterns = patterns_from_measurements(
        GloveFinger.INDEX, chain, psi, tips, theta[:, 0] + rng.normal(0, 0.1, 20)
    )
    assert np.allclose(chain.fk(patterns.theta_rad), tips, atol=1e-9)
    # The natural look pulls θ3 / θ2 towards 2/3 from the true 0.7.
    assert np.all(np.abs(patterns.theta_rad[:, 2] / patterns.theta_rad[:, 1] - 0.7) < 0.08)
    with pytest.raises(CalibrationError, match="row 1: fingertip"):
        patterns_from_measurements(GloveFinger.INDEX, chain, psi[:1], np.array([[0.0, 0.0]]), np.zeros(1))


def test_cross_validation_folds_of_a_minimal_set_still_train() -> None:
    """MIN_PATTERNS guards the user's file; the folds cut from it may be smaller."""
    from dexskill.devices.glove_calibration import CalibrationModel
    from dexskill.devices.glove_fit import cross_validate

    t1 = table1_patterns()
    small = t1.subset(np.arange(MIN_PATTERNS))
    assert len(small.subset(np.arange(5))) == 5
    cv = cross_validate(small, CalibrationModel.AFFINE, folds=5)
    assert cv.predicted_rad.shape == (MIN_PATTERNS, 3) and np.all(np.isfinite(cv.predicted_rad))


def _write(tmp_path, rows: list[str], *, name: str = "p.csv", prefix: bytes = b"") -> str:
    path = tmp_path / name
    path.write_bytes(prefix + _csv(rows).encode())
    return str(path)


@pytest.mark.parametrize(
    ("row", "column", "message"),
    [
        (3, 2, r"row 4, theta1_deg = 720 is outside the joint range of theta1, -30…100 deg"),
        (0, 4, r"row 1, theta3_deg = -45 is outside the joint range of theta3, -10…100 deg"),
        (7, 0, r"row 8, psi1_deg = 400 is outside the sensor's range, -180…180 deg"),
    ],
)
def test_out_of_range_angles_name_the_file_row_column_and_range(
    tmp_path, row: int, column: int, message: str
) -> None:
    rows = [r.split(",") for r in _rows(20)]
    rows[row][column] = {2: "720", 4: "-45", 0: "400"}[column]
    path = _write(tmp_path, [",".join(r) for r in rows])
    with pytest.raises(ConfigError, match=f"^{re.escape(path)}: {message}$"):
        read_patterns_csv(path)


def test_degenerate_patterns_are_refused(tmp_path) -> None:
    rows = [r.split(",") for r in _rows(20)]
    constant = [",".join([*r[:3], "30", r[4]]) for r in rows]
    with pytest.raises(
        ConfigError, match=r"p\.csv: column theta2_deg is constant \(it spans 0.00 deg, at least 1 deg"
    ):
        read_patterns_csv(_write(tmp_path, constant))
    # ψ2 = 2 ψ1 + 10: every reading on one line, though both columns move.
    line = [",".join([str(k), str(2 * k + 10), *r[2:]]) for k, r in enumerate(rows)]
    with pytest.raises(
        ConfigError, match=r"columns psi1_deg, psi2_deg lie on one line \(RMS distance 0.00 deg"
    ):
        read_patterns_csv(_write(tmp_path, line))
    # A line with 0.2° of scatter is still a line; Table 1 spreads 18.8° across its own.
    jitter = np.random.default_rng(0).normal(0, 0.2, 20)
    near = [
        ",".join([str(k), f"{2 * k + 10 + j:.4f}", *r[2:]])
        for k, (r, j) in enumerate(zip(rows, jitter, strict=True))
    ]
    with pytest.raises(ConfigError, match="lie on one line"):
        read_patterns_csv(_write(tmp_path, near))


def test_table1_spreads_far_beyond_the_degeneracy_limits() -> None:
    t1 = table1_patterns()
    psi = np.rad2deg(t1.psi_rad - t1.psi_rad.mean(0))
    across = np.linalg.svd(psi, compute_uv=False)[-1] / np.sqrt(len(t1))
    assert across > 10 * MIN_SPREAD_DEG
    assert np.ptp(np.rad2deg(t1.theta_rad), axis=0).min() > 10 * MIN_SPREAD_DEG


def test_a_byte_order_mark_is_not_a_missing_column_and_other_encodings_are_refused(tmp_path) -> None:
    with_bom = read_patterns_csv(_write(tmp_path, _rows(20), name="bom.csv", prefix=b"\xef\xbb\xbf"))
    plain = read_patterns_csv(_write(tmp_path, _rows(20)))
    assert np.array_equal(with_bom.psi_rad, plain.psi_rad)
    assert np.array_equal(parse_patterns_csv("\ufeff" + _csv(_rows(20))).theta_rad, plain.theta_rad)
    latin = tmp_path / "latin.csv"
    latin.write_bytes(("# patterns of Jos\xe9\n" + _csv(_rows(20))).encode("latin-1"))
    with pytest.raises(ConfigError, match=r"latin\.csv: not UTF-8 text \(byte 17 is b'\\xe9'\)"):
        read_patterns_csv(latin)


def test_shipped_patterns_are_found_by_bare_name(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # nowhere near the package's data folder
    assert shipped_patterns() == ["table1_index.csv"]
    for name in ("table1_index.csv", "table1_index"):
        assert np.array_equal(read_patterns_csv(name).theta_rad, table1_patterns().theta_rad)
    with pytest.raises(
        ConfigError,
        match=r"^nope\.csv: no such file, nor a shipped patterns file \(shipped: table1_index\)$",
    ):
        read_patterns_csv("nope.csv")
    # A file of the user's own wins over the shipped name.
    (tmp_path / "table1_index.csv").write_text(_csv(_rows(20)))
    assert len(read_patterns_csv("table1_index.csv")) == 20
    assert not np.array_equal(read_patterns_csv("table1_index.csv").psi_rad, table1_patterns().psi_rad)


def test_a_duplicate_among_the_most_patterns_accepted_is_found_and_more_are_refused() -> None:
    rng = np.random.default_rng(3)
    psi = rng.uniform(-1.0, 1.0, (MAX_PATTERNS, 2))
    theta = rng.uniform(0.1, 0.9, (MAX_PATTERNS, 3))
    psi[-1] = psi[17] + np.deg2rad(1e-4)  # within the duplicate tolerance, far apart in the file
    with pytest.raises(CalibrationError, match=f"rows 18 and {MAX_PATTERNS} have the same sensor readings"):
        TrainingPatterns(GloveFinger.INDEX, psi, theta)
    with pytest.raises(CalibrationError, match=f"at most {MAX_PATTERNS}"):
        TrainingPatterns(GloveFinger.INDEX, np.vstack([psi, psi[:1]]), np.vstack([theta, theta[:1]]))
