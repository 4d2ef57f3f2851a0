"""Inputs the 10,000-example fuzz run found that once escaped as KeyError, IndexError or warnings."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dexskill.core.errors import CalibrationError, ConfigError, DeviceError
from dexskill.devices.glove import CsvGloveSource, GloveFeedback, checksum, csv_header, parse_feedback_line
from dexskill.devices.glove_calibration import CalibrationModel, FingerCalibration, GloveCalibration
from dexskill.devices.glove_fit import fit_linear
from dexskill.devices.glove_patterns import table1_patterns
from dexskill.devices.tactile import TactileFrame
from dexskill.hands.human import GloveFinger


def test_a_feedback_field_that_is_not_a_number_is_a_device_error() -> None:
    body = "F,1," + ",".join(["0.1"] * 8 + [" "])
    with pytest.raises(DeviceError, match="could not convert"):
        parse_feedback_line(f"{body}*{checksum(body)}")


def test_non_finite_feedback_is_named_on_one_line() -> None:
    with pytest.raises(DeviceError) as info:
        GloveFeedback(0.0, np.r_[np.zeros(8), np.inf])
    assert "\n" not in str(info.value) and "inf" in str(info.value)


def test_a_glove_csv_with_a_header_only_holds_no_samples(tmp_path: Path) -> None:
    path = tmp_path / "empty.csv"
    path.write_text(",".join(csv_header()) + "\n")
    assert list(CsvGloveSource(path)) == []


def test_a_threshold_too_big_for_a_float_is_a_config_error() -> None:
    frame = TactileFrame.from_forces(np.zeros((8, 4)), 0.0)
    with pytest.raises(ConfigError, match="threshold_n"):
        frame.contact(threshold_n=2**70)


def test_calibration_files_of_the_wrong_shape_are_calibration_errors() -> None:
    good = json.loads(
        GloveCalibration("u", {fit_linear(table1_patterns()).finger: fit_linear(table1_patterns())}).to_json()
    )
    for mutate in (
        lambda d: d.update(fingers="index"),
        lambda d: d["fingers"].update(index=True),
        lambda d: d["fingers"]["index"].update(params=True),
        lambda d: d["fingers"]["index"].update(x_scale_rad=[0.0, 1.0]),
    ):
        doc = json.loads(json.dumps(good))
        mutate(doc)
        with pytest.raises(CalibrationError):
            GloveCalibration.from_json(json.dumps(doc))


def test_a_network_with_huge_weights_gives_finite_angles_without_a_warning() -> None:
    params = {"W1": np.full((2, 10), 1e5), "b1": np.zeros(10), "W2": np.ones((10, 3)), "b2": np.zeros(3)}
    cal = FingerCalibration(finger=GloveFinger.INDEX, model=CalibrationModel.NETWORK, params=params)
    theta = cal.apply(np.array([[-1e3, -1e3], [1e3, 1e3]]))  # exp(1e8) overflowed before
    assert np.array_equal(theta, [[0.0, 0.0, 0.0], [10.0, 10.0, 10.0]])
