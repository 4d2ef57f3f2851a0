"""The 2-10-3 network and the linear calibrations: Table 1, the file format, re-donning, bad input."""

import json
from pathlib import Path

import numpy as np
import pytest

from dexskill.core.errors import CalibrationError, ConfigError
from dexskill.devices.glove import GloveSample
from dexskill.devices.glove_calibration import (
    CalibrationModel,
    GloveCalibration,
    ReferencePoses,
    load_finger_calibration,
)
from dexskill.devices.glove_fit import (
    ALPHAS,
    RESTARTS_WEAK_DECAY,
    _fit_mlp,
    _restart_seeds,
    cross_validate,
    default_restarts,
    fit_linear,
    fit_network,
)
from dexskill.devices.glove_patterns import table1_patterns
from dexskill.hands.human import GloveFinger

TABLE1_RMS_LIMIT_DEG = 1.25
"""Training RMS [deg] of the α = 1e-4 Table 1 fit that every seed stays under.

docs/glove.md: over seeds 0–23 with the default 20 restarts the RMS over all
joints spans 0.45°…1.12° (median 0.75°), the worst joint (θ2) up to 1.72°.
The limits are the spread's maximum with 10 % margin, not seed 0's value.
"""
TABLE1_JOINT_LIMIT_DEG = 1.9


@pytest.fixture(scope="module")
def table1_fit():
    """The paper's fig. 8 training: no cross-validation, a tiny weight decay."""
    return fit_network(table1_patterns(), alpha=1e-4)


def test_network_reproduces_table1_within_the_spread_over_seeds(table1_fit) -> None:
    t1 = table1_patterns()
    error = np.rad2deg(table1_fit.apply(t1.psi_rad) - t1.theta_rad)
    assert np.sqrt(np.mean(error**2)) < TABLE1_RMS_LIMIT_DEG
    assert np.allclose(np.sqrt(np.mean(error**2, axis=0)), np.rad2deg(table1_fit.training_rmse_rad))
    assert np.all(np.rad2deg(table1_fit.training_rmse_rad) < TABLE1_JOINT_LIMIT_DEG)
    assert table1_fit.converged
    # 20 restarts (the measured default for α < 1e-2) beat the old 3: seed 0's best of 3 was 1.20°.
    assert default_restarts(1e-4) == RESTARTS_WEAK_DECAY == 20


def test_the_same_seed_gives_the_same_calibration_and_another_seed_another() -> None:
    t1 = table1_patterns()
    first, second = (fit_network(t1, seed=7, folds=2) for _ in range(2))
    assert first.alpha == second.alpha and first.cv_rmse_rad == second.cv_rmse_rad
    for name, value in first.params.items():
        assert np.array_equal(value, second.params[name]), name
    assert np.array_equal(first.training_rmse_rad, second.training_rmse_rad)
    other = fit_network(t1, alpha=first.alpha, seed=8)
    assert not np.array_equal(other.params["W1"], first.params["W1"])


def test_restarts_of_neighbouring_seeds_are_independent() -> None:
    """Seed s + 1 must not rerun most of seed s's restarts (as ``seed + k`` did)."""
    seeds = [set(_restart_seeds(s, RESTARTS_WEAK_DECAY)) for s in range(5)]
    assert all(len(group) == RESTARTS_WEAK_DECAY for group in seeds)
    assert all(not (seeds[i] & seeds[j]) for i in range(5) for j in range(i + 1, 5))
    assert _restart_seeds(3, 5) == _restart_seeds(3, 5)


def test_progress_counts_every_fit_and_ends_complete() -> None:
    t1 = table1_patterns()
    calls: list[tuple[int, int]] = []
    cal = fit_network(t1, seed=1, folds=2, progress=lambda done, total: calls.append((done, total)))
    cv_fits = len(ALPHAS) * 2
    assert [done for done, _ in calls] == list(range(1, cv_fits + default_restarts(cal.alpha) + 1))
    assert calls[-1][0] == calls[-1][1]
    assert all(done <= total for done, total in calls)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"alpha": -1.0}, r"alpha \(weight decay\): must be >= 0, got -1"),
        ({"alpha": float("nan")}, r"alpha \(weight decay\): expected a finite number"),
        ({"restarts": 0}, "restarts: must be >= 1, got 0"),
        ({"folds": 1}, "folds: must be >= 2, got 1"),
        ({"seed": -3}, "seed: must be >= 0, got -3"),
    ],
)
def test_bad_fit_options_name_the_option(options: dict[str, float], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        fit_network(table1_patterns(), **options)


def test_leave_one_out_network_beats_the_papers_linear_calibration() -> None:
    t1 = table1_patterns()
    network = cross_validate(t1, CalibrationModel.NETWORK)
    linear = cross_validate(t1, CalibrationModel.LINEAR)
    affine = cross_validate(t1, CalibrationModel.AFFINE)
    assert network.alpha == pytest.approx(0.1)  # chosen by 5-fold CV
    assert network.rmse_rad < 0.8 * linear.rmse_rad
    # Against the affine map (which the paper did not use) Table 1 gives a tie, not a win: ±3 %.
    assert abs(network.rmse_rad / affine.rmse_rad - 1) < 0.03


def test_numpy_forward_pass_matches_scikit_learn() -> None:
    t1 = table1_patterns()
    rng = np.random.default_rng(0)
    x = (t1.psi_rad - t1.psi_rad.mean(0)) / t1.psi_rad.std(0)
    y = (t1.theta_rad - t1.theta_rad.mean(0)) / t1.theta_rad.std(0)
    net, _ = _fit_mlp(x, y, 0.01, restarts=1, seed=0, max_iter=3000)
    cal = fit_network(t1, alpha=0.01, restarts=1)
    probe = rng.uniform(t1.psi_rad.min(0), t1.psi_rad.max(0), (50, 2))
    expected = net.predict((probe - t1.psi_rad.mean(0)) / t1.psi_rad.std(0)) * t1.theta_rad.std(
        0
    ) + t1.theta_rad.mean(0)
    assert np.allclose(cal.apply(probe), expected, atol=1e-12)
    assert np.allclose(cal.apply(probe[0]), expected[0], atol=1e-12)


def test_linear_models_are_least_squares() -> None:
    t1 = table1_patterns()
    lin = fit_linear(t1)
    assert np.allclose(lin.apply(np.zeros(2)), 0.0)  # θ = G ψ has no offset
    aff = fit_linear(t1, offset=True)
    # The residual of a least-squares fit is orthogonal to the regressors.
    residual = aff.apply(t1.psi_rad) - t1.theta_rad
    assert np.allclose(np.hstack([t1.psi_rad, np.ones((20, 1))]).T @ residual, 0.0, atol=1e-9)
    assert np.all(aff.training_rmse_rad <= lin.training_rmse_rad + 1e-12)


def test_file_round_trip_and_version_and_finger_checks(tmp_path: Path, table1_fit) -> None:
    cal = table1_fit.with_reference(ReferencePoses(np.deg2rad([-20.0, -8.0]), np.deg2rad([50.0, 100.0])))
    path = tmp_path / "paper.json"
    GloveCalibration("paper", {GloveFinger.INDEX: cal}).save(path)
    loaded = load_finger_calibration(path, GloveFinger.INDEX)
    probe = np.deg2rad(np.array([[0.0, 40.0], [20.0, 80.0]]))
    assert np.array_equal(loaded.apply(probe), cal.apply(probe))
    assert loaded.reference is not None
    with pytest.raises(CalibrationError, match="has no thumb calibration; it holds: index"):
        load_finger_calibration(path, GloveFinger.THUMB)
    doc = json.loads(path.read_text())
    doc["version"] = 2
    path.write_text(json.dumps(doc))
    with pytest.raises(CalibrationError, match="version 2 calibration; this dexskill reads version 1"):
        GloveCalibration.load(path)
    doc["version"] = 1
    doc["fingers"]["thumb"] = doc["fingers"].pop("index")
    path.write_text(json.dumps(doc))
    with pytest.raises(CalibrationError, match="filed under 'thumb' is a calibration of 'index'"):
        GloveCalibration.load(path)
    path.write_text('{"format": "something-else"}')
    with pytest.raises(CalibrationError, match="not a dexskill glove calibration"):
        GloveCalibration.load(path)
    with pytest.raises(ConfigError, match="calibration file not found"):
        GloveCalibration.load(tmp_path / "missing.json")


def test_donning_refit_undoes_an_offset_and_gain_exactly(table1_fit) -> None:
    flat, fist = np.deg2rad([-20.0, -8.0]), np.deg2rad([40.0, 100.0])
    cal = table1_fit.with_reference(ReferencePoses(flat, fist))
    gain, offset = np.array([1.05, 0.95]), np.deg2rad([3.6, -3.6])
    shifted = lambda psi: gain * psi + offset  # noqa: E731 - the re-donned glove's response
    refit = cal.refit_donning(shifted(flat), shifted(fist))
    probe = np.deg2rad(np.array([[0.0, 40.0], [20.0, 80.0], [-10.0, 10.0]]))
    assert np.allclose(refit.apply(shifted(probe)), cal.apply(probe), atol=1e-12)
    with pytest.raises(CalibrationError, match=r"outside 0\.5…2"):
        cal.refit_donning(flat, flat + 0.1 * (fist - flat) + np.deg2rad(6))
    with pytest.raises(CalibrationError, match="stores no flat-hand/fist reference"):
        table1_fit.refit_donning(flat, fist)
    with pytest.raises(CalibrationError, match="at least 5°"):
        ReferencePoses(flat, flat + np.deg2rad(1.0))


def test_a_users_set_applies_per_finger() -> None:
    t1 = table1_patterns()
    lin = fit_linear(t1)
    thumb = fit_linear(type(t1)(GloveFinger.THUMB, t1.psi_rad, t1.theta_rad))
    others = fit_linear(type(t1)(GloveFinger.OTHERS, t1.psi_rad, t1.theta_rad))
    glove = GloveCalibration(
        "u", {GloveFinger.INDEX: lin, GloveFinger.THUMB: thumb, GloveFinger.OTHERS: others}
    )
    psi = np.zeros(10)
    psi[3:5] = [0.2, 0.4]
    angles = glove.apply(GloveSample(0.0, psi))
    assert np.allclose(angles[0], lin.apply(np.array([0.2, 0.4])))
    assert np.allclose(angles[2], 0.0)  # thumb readings are zero and the linear map has no offset
    with pytest.raises(CalibrationError, match="filed under index is for thumb"):
        GloveCalibration("u", {GloveFinger.INDEX: thumb})
