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
    _fit_mlp,
    cross_validate,
    fit_linear,
    fit_network,
    load_finger_calibration,
)
from dexskill.devices.glove_patterns import table1_patterns
from dexskill.hands.human import GloveFinger


@pytest.fixture(scope="module")
def table1_fit():
    """The paper's fig. 8 training: no cross-validation, a tiny weight decay."""
    return fit_network(table1_patterns(), alpha=1e-4)


def test_network_reproduces_table1_within_one_degree(table1_fit) -> None:
    t1 = table1_patterns()
    error = np.rad2deg(table1_fit.apply(t1.psi_rad) - t1.theta_rad)
    assert np.sqrt(np.mean(error**2)) < 1.0
    assert np.all(np.rad2deg(table1_fit.training_rmse_rad) < 1.0)
    assert table1_fit.converged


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
    with pytest.raises(ConfigError, match="does not exist"):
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
