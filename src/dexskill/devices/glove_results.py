"""What ``dexskill glove calibrate`` and ``compare`` report: a finger's fit, and the models side by side.

Angles in the documents are in degrees, fingertip distances in metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dexskill.core.config import as_int
from dexskill.devices.glove_calibration import CalibrationModel, FingerCalibration
from dexskill.devices.glove_fit import CrossValidation, cross_validate
from dexskill.devices.glove_patterns import TrainingPatterns
from dexskill.hands.human import FingerChain, GloveFinger

JOINTS = ("theta1", "theta2", "theta3")
"""The names of a finger chain's joints θ1, θ2, θ3 in reports and CSV headers."""


def per_joint_deg(values_rad: NDArray[np.float64]) -> dict[str, float]:
    """Three per-joint values as a ``{"theta1": …}`` table in degrees.

    Args:
        values_rad: the values θ1, θ2, θ3 [rad], shape (3,).

    Returns:
        The values [deg] keyed by `JOINTS`.
    """
    return {j: float(v) for j, v in zip(JOINTS, np.rad2deg(values_rad), strict=True)}


@dataclass(frozen=True, eq=False)
class CalibrationFit:
    """One finger's calibration, trained for ``user`` with ``seed`` and saved to ``path``."""

    user: str
    calibration: FingerCalibration
    seed: int
    path: Path

    def to_json(self) -> dict[str, Any]:
        """The document printed by ``dexskill glove calibrate --json``."""
        cal = self.calibration
        return {
            "user": self.user,
            "finger": cal.finger.value,
            "model": cal.model.value,
            "n_patterns": cal.n_patterns,
            "alpha": cal.alpha,
            "seed": self.seed,
            "converged": cal.converged,
            "training_rmse_deg": per_joint_deg(cal.training_rmse_rad),
            "training_rmse_all_deg": float(np.rad2deg(np.sqrt(np.mean(cal.training_rmse_rad**2)))),
            "cv_rmse_deg": {f"{a:g}": float(np.rad2deg(v)) for a, v in cal.cv_rmse_rad.items()},
            "out": str(self.path),
        }


@dataclass(frozen=True, eq=False)
class ModelComparison:
    """Every :class:`CalibrationModel` cross-validated on one finger's patterns.

    ``folds`` None is leave-one-out; ``chain`` gives the fingertip errors.
    """

    finger: GloveFinger
    n_patterns: int
    folds: int | None
    chain: FingerChain
    results: dict[CalibrationModel, CrossValidation]

    @property
    def validation(self) -> str:
        """``"leave-one-out"`` or ``"k-fold"``."""
        return "leave-one-out" if self.folds is None else f"{self.folds}-fold"

    def _model_json(self, cv: CrossValidation) -> dict[str, Any]:
        tip = cv.tip_error_m(self.chain)
        return {
            "joint_rmse_deg": per_joint_deg(cv.joint_rmse_rad),
            "rmse_deg": float(np.rad2deg(cv.rmse_rad)),
            "tip_error_mean_m": float(tip.mean()),
            "tip_error_max_m": float(tip.max()),
            "alpha": cv.alpha,
        }

    def to_json(self) -> dict[str, Any]:
        """The document printed by ``dexskill glove compare --json`` (without its plots)."""
        models = {m.value: self._model_json(cv) for m, cv in self.results.items()}
        net = models[CalibrationModel.NETWORK.value]["rmse_deg"]
        return {
            "finger": self.finger.value,
            "n_patterns": self.n_patterns,
            "validation": self.validation,
            "phalanges_m": self.chain.lengths_m.tolist(),
            "models": models,
            "network_vs_linear": models[CalibrationModel.LINEAR.value]["rmse_deg"] / net,
            "network_vs_affine": models[CalibrationModel.AFFINE.value]["rmse_deg"] / net,
        }


def compare_models(
    patterns: TrainingPatterns,
    chain: FingerChain,
    *,
    folds: int | None = None,
    seed: int = 0,
    alpha: float | None = None,
) -> ModelComparison:
    """Cross-validate the network against the linear calibrations on ``patterns``.

    Args:
        patterns: one finger's training patterns.
        chain: that finger's chain of the user, for the fingertip errors.
        folds: folds of the cross-validation (2…1000); None is leave-one-out.
        seed: seed of the network's initial weights and of the folds.
        alpha: the network's weight decay; None chooses it by 5-fold cross-validation.

    Returns:
        The held-out predictions of every model.

    Raises:
        ConfigError: ``folds`` outside 2…1000.
    """
    if folds is not None:
        folds = as_int(folds, "folds", minimum=2, maximum=1000)
    options = {} if alpha is None else {"alpha": alpha}
    results = {
        model: cross_validate(patterns, model, folds=folds, seed=seed, **options)
        for model in CalibrationModel
    }
    return ModelComparison(patterns.finger, len(patterns), folds, chain, results)
