"""Table 1 as shipped, the patterns CSV and its errors, and §2.4's pattern procedure."""

import numpy as np
import pytest

from dexskill.core.errors import CalibrationError
from dexskill.devices.glove_patterns import (
    MIN_PATTERNS,
    PATTERN_COLUMNS,
    parse_patterns_csv,
    patterns_from_measurements,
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
    return [f"{-20 + 3 * k},{5 * k},{2 * k},{4 * k},{3 * k}" for k in range(n)]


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
    from dexskill.devices.glove_calibration import CalibrationModel, cross_validate

    t1 = table1_patterns()
    small = t1.subset(np.arange(MIN_PATTERNS))
    assert len(small.subset(np.arange(5))) == 5
    cv = cross_validate(small, CalibrationModel.AFFINE, folds=5)
    assert cv.predicted_rad.shape == (MIN_PATTERNS, 3) and np.all(np.isfinite(cv.predicted_rad))
