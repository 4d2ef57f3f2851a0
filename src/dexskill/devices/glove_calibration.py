"""Per-user glove calibration: ψ (2 sensor angles) → θ (3 joint angles) per finger (seed 000 §2.4).

Models (:class:`CalibrationModel`):

- ``network-2-10-3`` — fig. 7's network: 2 inputs, 10 sigmoid hidden units,
  3 linear outputs, trained by scikit-learn's ``MLPRegressor`` (L-BFGS) on
  standardised inputs and outputs. Its L2 weight decay α is chosen by k-fold
  cross-validation on the user's patterns unless given; the final fit keeps
  the lowest-loss of several seeded restarts (:func:`default_restarts`), so
  one seed gives one calibration and a bad local minimum is rare.
- ``linear`` — fig. 11(a)'s baseline: "variable gains for linear combinations
  of the measured angles", θ = G ψ, least squares.
- ``affine`` — the best linear calibration, θ = G ψ + b, a stronger baseline.

Applying a calibration is plain numpy on the stored weights (the fitted
estimator is not kept), so a loaded file needs no scikit-learn and one sample
costs microseconds.

Re-donning: the glove sits differently each time it is put on, which shifts
each sensor's offset and gain. A calibration stores the readings of two
reference postures taken when it was trained — flat hand and fist — and
:meth:`FingerCalibration.refit_donning` maps a new donning's readings of the
same two postures back onto them, per sensor ψ' = a ψ + b, without
retraining.

File format (JSON, ``format = "dexskill.glove-calibration"``, ``version = 1``;
docs/glove.md lists every field): one user, one entry per finger.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.special import expit

from dexskill import __version__
from dexskill.core.config import MAX_MAGNITUDE, as_float, as_int
from dexskill.core.errors import CalibrationError, ConfigError
from dexskill.core.io import atomic_write_text, check_name, read_text
from dexskill.devices.glove import FLEX_CHANNELS, GloveSample
from dexskill.devices.glove_patterns import TrainingPatterns
from dexskill.hands.human import GLOVE_FINGERS, FingerChain, GloveFinger

FloatArray = NDArray[np.float64]

FILE_FORMAT = "dexskill.glove-calibration"
FILE_VERSION = 1
HIDDEN_UNITS = 10
ALPHAS = (1e-3, 1e-2, 1e-1, 1.0)
"""Weight-decay candidates the cross-validation chooses from (scikit-learn's ``alpha``)."""

MAX_ITER = 3000
SLOW_MAX_ITER = 20000
TOLERANCE = 1e-7

RESTARTS_WEAK_DECAY = 20
"""Restarts of a fit with α < :data:`WEAK_DECAY`: its loss has many local minima.

Measured on Table 1 at α = 1e-4 (200 single fits, docs/glove.md): one fit
ends anywhere in 0.39°…2.5° training RMS (median 1.1°); the best of 20 ends
in 0.39°…1.2° (median 0.56°). Fewer restarts leave a long tail (best of 10:
up to 1.4°); more cost time for little (a fit takes 0.25–0.45 s).
"""

RESTARTS = 5
"""Restarts of a fit with α ≥ :data:`WEAK_DECAY`, where the decay smooths the loss.

On Table 1, 40 single fits at α = 0.01 and 0.1 end within 0.3° and 0.5° of
each other. At α = 1e-3 (often chosen for 30 emulated patterns) one fit spans
1.4°…3.6°; the best of 5 has a 95th percentile of 2.4° against 1.7° for the
best of 20, a compromise that keeps a whole fit within the 2-s target in docs/benchmarks.md.
"""

WEAK_DECAY = 1e-3
"""The α below which a fit gets :data:`RESTARTS_WEAK_DECAY` restarts (and 20000 iterations)."""


FitProgress = Callable[[int, int], None]
"""Called after each L-BFGS fit with (fits done, fits in all), for a progress bar."""


def default_restarts(alpha: float) -> int:
    """How many seeded restarts a fit at weight decay ``alpha`` keeps the best of (measured, above)."""
    return RESTARTS_WEAK_DECAY if alpha < WEAK_DECAY else RESTARTS


class CalibrationModel(Enum):
    """The map from sensor angles to joint angles: the paper's 2-10-3 network, or a linear/affine baseline."""

    NETWORK = "network-2-10-3"
    LINEAR = "linear"
    AFFINE = "affine"


@dataclass(frozen=True, eq=False)
class ReferencePoses:
    """Readings (ψ1, ψ2) [rad] of the flat hand and the fist, taken when the calibration was trained."""

    flat_psi_rad: FloatArray
    fist_psi_rad: FloatArray

    def __post_init__(self) -> None:
        flat = np.asarray(self.flat_psi_rad, dtype=float)
        fist = np.asarray(self.fist_psi_rad, dtype=float)
        if flat.shape != (2,) or fist.shape != (2,) or not np.all(np.isfinite(np.r_[flat, fist])):
            raise CalibrationError(f"reference poses need 2 finite readings each, got {flat}, {fist}")
        if np.any(np.abs(fist - flat) < np.deg2rad(5.0)):
            raise CalibrationError(
                "flat hand and fist must differ by at least 5° on both sensors "
                f"(got {np.rad2deg(fist - flat)} deg): was the fist really made?"
            )
        object.__setattr__(self, "flat_psi_rad", flat)
        object.__setattr__(self, "fist_psi_rad", fist)


@dataclass(frozen=True, eq=False)
class FingerCalibration:
    """The calibration of one finger. ``apply`` maps ψ (..., 2) [rad] to θ (..., 3) [rad].

    ``params`` holds the model's arrays: ``W1`` (2, 10), ``b1`` (10,), ``W2``
    (10, 3), ``b2`` (3,) for the network (on standardised data, see
    ``x_mean``/``x_scale``/``y_mean``/``y_scale``); ``G`` (2, 3) and ``b``
    (3,) for the linear models. ``donning_gain`` / ``donning_offset_rad`` (2,)
    correct the readings first (identity until :meth:`refit_donning`).
    """

    finger: GloveFinger
    model: CalibrationModel
    params: dict[str, FloatArray]
    x_mean: FloatArray = field(default_factory=lambda: np.zeros(2))
    x_scale: FloatArray = field(default_factory=lambda: np.ones(2))
    y_mean: FloatArray = field(default_factory=lambda: np.zeros(3))
    y_scale: FloatArray = field(default_factory=lambda: np.ones(3))
    alpha: float | None = None
    n_patterns: int = 0
    training_rmse_rad: FloatArray = field(default_factory=lambda: np.full(3, np.nan))
    converged: bool = True
    cv_rmse_rad: dict[float, float] = field(default_factory=dict)
    reference: ReferencePoses | None = None
    donning_gain: FloatArray = field(default_factory=lambda: np.ones(2))
    donning_offset_rad: FloatArray = field(default_factory=lambda: np.zeros(2))
    _xs: FloatArray = field(init=False, repr=False)
    _xo: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        shapes = (
            {"W1": (2, HIDDEN_UNITS), "b1": (HIDDEN_UNITS,), "W2": (HIDDEN_UNITS, 3), "b2": (3,)}
            if self.model is CalibrationModel.NETWORK
            else {"G": (2, 3), "b": (3,)}
        )
        params = {}
        for name, shape in shapes.items():
            value = np.asarray(self.params.get(name), dtype=float)
            if value.shape != shape or not np.all(np.abs(value) <= MAX_MAGNITUDE):
                raise CalibrationError(
                    f"{self.finger.value} calibration ({self.model.value}): {name} must be a finite "
                    f"array of shape {shape}, got {value.shape}"
                )
            params[name] = value
        object.__setattr__(self, "params", params)
        for name, n in (("x_mean", 2), ("x_scale", 2), ("y_mean", 3), ("y_scale", 3)):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (n,) or not np.all(np.abs(value) <= MAX_MAGNITUDE):
                raise CalibrationError(
                    f"{self.finger.value} calibration: {name} must have {n} finite values within "
                    f"±{MAX_MAGNITUDE:g}"
                )
            if name.endswith("scale") and not np.all(value > 0):
                raise CalibrationError(f"{self.finger.value} calibration: {name} must be > 0, got {value}")
            object.__setattr__(self, name, value)
        for name in ("donning_gain", "donning_offset_rad"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float).reshape(2))
        object.__setattr__(self, "training_rmse_rad", np.asarray(self.training_rmse_rad, dtype=float))
        # Everything ``apply`` needs, folded once: readings → standardised input in one multiply-add.
        xs = self.donning_gain / self.x_scale
        xo = (self.donning_offset_rad - self.x_mean) / self.x_scale
        object.__setattr__(self, "_xs", xs)
        object.__setattr__(self, "_xo", xo)

    # ------------------------------------------------------------------ applying

    def apply(self, psi_rad: FloatArray) -> FloatArray:
        """Joint angles θ (..., 3) [rad] for readings ψ (..., 2) [rad]."""
        psi = np.asarray(psi_rad, dtype=float)
        if psi.shape[-1:] != (2,):
            raise ConfigError(
                f"{self.finger.value} readings must have a last axis of 2 (ψ1, ψ2), got {psi.shape}"
            )
        x = psi * self._xs + self._xo
        p = self.params
        if self.model is CalibrationModel.NETWORK:
            h = expit(x @ p["W1"] + p["b1"])  # the logistic unit, without overflow far from 0
            return np.asarray((h @ p["W2"] + p["b2"]) * self.y_scale + self.y_mean)
        return np.asarray(x @ p["G"] + p["b"])

    def tip_m(self, chain: FingerChain, psi_rad: FloatArray) -> FloatArray:
        """Fingertip (..., 2) [m] in the finger plane that the calibrated angles put the finger at."""
        return chain.fk(self.apply(psi_rad))

    # ------------------------------------------------------------------ re-donning

    def with_reference(self, reference: ReferencePoses) -> FingerCalibration:
        """This calibration remembering the flat-hand and fist readings of its training session."""
        return replace(self, reference=reference)

    def refit_donning(self, flat_psi_rad: FloatArray, fist_psi_rad: FloatArray) -> FingerCalibration:
        """Correct each sensor's offset and gain from a new donning's flat-hand and fist readings.

        The corrected reading a ψ + b maps the new flat and fist readings onto
        the stored ones; the network is not retrained. Needs the reference
        poses (:meth:`with_reference`).
        """
        if self.reference is None:
            raise CalibrationError(
                f"the {self.finger.value} calibration stores no flat-hand/fist reference readings; "
                "retrain it with reference poses to allow a re-donning refit"
            )
        new = ReferencePoses(flat_psi_rad, fist_psi_rad)
        ref = self.reference
        gain = (ref.fist_psi_rad - ref.flat_psi_rad) / (new.fist_psi_rad - new.flat_psi_rad)
        if np.any(gain < 0.5) or np.any(gain > 2.0):
            raise CalibrationError(
                f"re-donning refit of {self.finger.value}: sensor gains {gain.round(3).tolist()} are "
                "outside 0.5…2: the poses were not the flat hand and the fist, or the glove is another one"
            )
        offset = ref.flat_psi_rad - gain * new.flat_psi_rad
        return replace(self, donning_gain=gain, donning_offset_rad=offset)

    # ------------------------------------------------------------------ file form

    def to_dict(self) -> dict[str, Any]:
        return {
            "finger": self.finger.value,
            "model": self.model.value,
            "activation": "logistic" if self.model is CalibrationModel.NETWORK else "identity",
            "params": {k: v.tolist() for k, v in self.params.items()},
            "x_mean_rad": self.x_mean.tolist(),
            "x_scale_rad": self.x_scale.tolist(),
            "y_mean_rad": self.y_mean.tolist(),
            "y_scale_rad": self.y_scale.tolist(),
            "alpha": self.alpha,
            "n_patterns": self.n_patterns,
            "training_rmse_deg": np.rad2deg(self.training_rmse_rad).tolist(),
            "converged": self.converged,
            "cv_rmse_deg": {f"{a:g}": float(np.rad2deg(v)) for a, v in self.cv_rmse_rad.items()},
            "reference_psi_rad": None
            if self.reference is None
            else {"flat": self.reference.flat_psi_rad.tolist(), "fist": self.reference.fist_psi_rad.tolist()},
            "donning": {"gain": self.donning_gain.tolist(), "offset_rad": self.donning_offset_rad.tolist()},
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "calibration") -> FingerCalibration:
        if not isinstance(d, Mapping):
            raise CalibrationError(f"{where}: a finger calibration must be a table, got {type(d).__name__}")
        try:
            finger = GloveFinger(d["finger"])
            model = CalibrationModel(d["model"])
            ref = d.get("reference_psi_rad")
            donning = d.get("donning") or {}
            return cls(
                finger=finger,
                model=model,
                params={k: np.asarray(v, dtype=float) for k, v in d["params"].items()},
                x_mean=np.asarray(d["x_mean_rad"], dtype=float),
                x_scale=np.asarray(d["x_scale_rad"], dtype=float),
                y_mean=np.asarray(d["y_mean_rad"], dtype=float),
                y_scale=np.asarray(d["y_scale_rad"], dtype=float),
                alpha=None if d.get("alpha") is None else float(d["alpha"]),
                n_patterns=int(d.get("n_patterns", 0)),
                training_rmse_rad=np.deg2rad(
                    np.asarray(d.get("training_rmse_deg", [np.nan] * 3), dtype=float)
                ),
                converged=bool(d.get("converged", True)),
                cv_rmse_rad={float(a): float(np.deg2rad(v)) for a, v in (d.get("cv_rmse_deg") or {}).items()},
                reference=None
                if ref is None
                else ReferencePoses(np.asarray(ref["flat"]), np.asarray(ref["fist"])),
                donning_gain=np.asarray(donning.get("gain", [1.0, 1.0]), dtype=float),
                donning_offset_rad=np.asarray(donning.get("offset_rad", [0.0, 0.0]), dtype=float),
            )
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise CalibrationError(
                f"{where}: malformed finger calibration ({type(exc).__name__}: {exc})"
            ) from None


# ---------------------------------------------------------------------- fitting


def _standardise(a: FloatArray) -> tuple[FloatArray, FloatArray]:
    mean = a.mean(axis=0)
    scale = a.std(axis=0)
    return mean, np.where(scale > 1e-9, scale, 1.0)


def _restart_seeds(seed: int, restarts: int) -> list[int]:
    """Independent initial-weight seeds of each restart, all drawn from ``seed``.

    Seeds ``seed + k`` would make the restarts of seed 1 mostly those of seed
    0; a `SeedSequence` gives every (seed, restart) its own stream.
    """
    return [int(v) for v in np.random.SeedSequence(seed).generate_state(restarts)]


def _fit_mlp(
    x: FloatArray,
    y: FloatArray,
    alpha: float,
    *,
    restarts: int,
    seed: int,
    max_iter: int,
    after_each: Callable[[], None] | None = None,
) -> tuple[Any, bool]:
    """The best of ``restarts`` L-BFGS fits (lowest training loss), and whether it converged."""
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.neural_network import MLPRegressor
    from threadpoolctl import threadpool_limits

    best: Any = None
    best_converged = True
    for restart_seed in _restart_seeds(seed, restarts):
        net = MLPRegressor(
            hidden_layer_sizes=(HIDDEN_UNITS,),
            activation="logistic",
            solver="lbfgs",
            alpha=alpha,
            max_iter=max_iter,
            tol=TOLERANCE,
            random_state=restart_seed,
        )
        # L-BFGS stopping at max_iter is reported, not fatal: record it in the calibration instead.
        # A 63-weight problem: BLAS threads only add synchronisation (3× slower on a busy 2-core machine).
        with warnings.catch_warnings(record=True) as caught, threadpool_limits(limits=1):
            warnings.simplefilter("always", ConvergenceWarning)
            net.fit(x, y)
        # sklearn also warns when L-BFGS ends on a failed line search (status ABNORMAL): that is the
        # optimum to the precision the loss allows, so only hitting max_iter counts as not converged.
        converged = int(net.n_iter_) < max_iter
        for w in caught:
            if not issubclass(w.category, ConvergenceWarning):
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        if best is None or net.loss_ < best.loss_:
            best, best_converged = net, converged
        if after_each is not None:
            after_each()
    return best, best_converged


def _network_from(
    patterns: TrainingPatterns,
    alpha: float,
    *,
    restarts: int,
    seed: int,
    max_iter: int,
    after_each: Callable[[], None] | None = None,
) -> FingerCalibration:
    x_mean, x_scale = _standardise(patterns.psi_rad)
    y_mean, y_scale = _standardise(patterns.theta_rad)
    x = (patterns.psi_rad - x_mean) / x_scale
    y = (patterns.theta_rad - y_mean) / y_scale
    net, converged = _fit_mlp(
        x, y, alpha, restarts=restarts, seed=seed, max_iter=max_iter, after_each=after_each
    )
    W1, W2 = net.coefs_
    b1, b2 = net.intercepts_
    cal = FingerCalibration(
        finger=patterns.finger,
        model=CalibrationModel.NETWORK,
        params={"W1": W1, "b1": b1, "W2": W2, "b2": b2},
        x_mean=x_mean,
        x_scale=x_scale,
        y_mean=y_mean,
        y_scale=y_scale,
        alpha=alpha,
        n_patterns=len(patterns),
        converged=converged,
    )
    return replace(cal, training_rmse_rad=_rmse(cal.apply(patterns.psi_rad) - patterns.theta_rad))


def _rmse(error: FloatArray) -> FloatArray:
    return np.asarray(np.sqrt(np.mean(np.square(error), axis=0)))


def _folds(n: int, k: int, seed: int) -> list[NDArray[np.intp]]:
    order = np.random.default_rng(seed).permutation(n)
    return [np.sort(part) for part in np.array_split(order, min(k, n))]


def fit_network(
    patterns: TrainingPatterns,
    *,
    alpha: float | None = None,
    alphas: tuple[float, ...] = ALPHAS,
    folds: int = 5,
    restarts: int | None = None,
    seed: int = 0,
    max_iter: int | None = None,
    progress: FitProgress | None = None,
) -> FingerCalibration:
    """Train fig. 7's 2-10-3 network on one finger's patterns; the same ``seed`` gives the same weights.

    ``alpha`` None chooses the weight decay from ``alphas`` by ``folds``-fold
    cross-validation (joint RMSE over all three outputs, one fit per fold; a
    tie goes to the larger α); the chosen network is then trained on all
    patterns, keeping the lowest-loss of ``restarts`` seeded restarts
    (default :func:`default_restarts`). ``max_iter`` defaults to 3000 L-BFGS
    iterations, 20000 for a weight decay below 1e-3 (which fits slowly).
    ``progress`` is called after every fit.

    Raises:
        ConfigError: ``alpha`` negative or not finite, ``restarts`` < 1,
            ``folds`` < 2, ``seed`` negative.
    """
    folds = as_int(folds, "folds", minimum=2)
    seed = as_int(seed, "seed", minimum=0)
    if alpha is not None:
        alpha = as_float(alpha, "alpha (weight decay)", minimum=0.0)
    if restarts is not None:
        restarts = as_int(restarts, "restarts", minimum=1)
    parts = _folds(len(patterns), folds, seed) if alpha is None else []

    def final_restarts(a: float) -> int:
        return restarts if restarts is not None else default_restarts(a)

    # Until cross-validation has chosen α, plan for the most restarts any candidate needs.
    total = len(alphas) * len(parts) + final_restarts(min(alphas) if alpha is None else alpha)
    done = 0

    def tick() -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total)

    cv: dict[float, float] = {}
    iterations = MAX_ITER if max_iter is None else max_iter
    if alpha is None:
        for a in alphas:
            errors = []
            for part in parts:
                train = np.setdiff1d(np.arange(len(patterns)), part)
                model = _network_from(
                    patterns.subset(train), a, restarts=1, seed=seed, max_iter=iterations, after_each=tick
                )
                errors.append(model.apply(patterns.psi_rad[part]) - patterns.theta_rad[part])
            cv[a] = float(np.sqrt(np.mean(np.square(np.concatenate(errors)))))
        best = min(cv.values())
        alpha = max(a for a, v in cv.items() if v <= best * (1 + 1e-9))
        total = done + final_restarts(alpha)
    if max_iter is None and alpha < WEAK_DECAY:
        iterations = SLOW_MAX_ITER
    cal = _network_from(
        patterns, alpha, restarts=final_restarts(alpha), seed=seed, max_iter=iterations, after_each=tick
    )
    return replace(cal, cv_rmse_rad=cv)


def fit_linear(patterns: TrainingPatterns, *, offset: bool = False) -> FingerCalibration:
    """Least-squares θ = G ψ (fig. 11(a)); with ``offset`` θ = G ψ + b (the best linear calibration)."""
    A = np.hstack([patterns.psi_rad, np.ones((len(patterns), 1))]) if offset else patterns.psi_rad
    coef, *_ = np.linalg.lstsq(A, patterns.theta_rad, rcond=None)
    G, b = coef[:2], (coef[2] if offset else np.zeros(3))
    cal = FingerCalibration(
        finger=patterns.finger,
        model=CalibrationModel.AFFINE if offset else CalibrationModel.LINEAR,
        params={"G": np.asarray(G, dtype=float), "b": np.asarray(b, dtype=float)},
        n_patterns=len(patterns),
    )
    return replace(cal, training_rmse_rad=_rmse(cal.apply(patterns.psi_rad) - patterns.theta_rad))


def fit(patterns: TrainingPatterns, model: CalibrationModel, **options: Any) -> FingerCalibration:
    """Fit ``model``; ``options`` go to :func:`fit_network` for the network."""
    if model is CalibrationModel.NETWORK:
        return fit_network(patterns, **options)
    return fit_linear(patterns, offset=model is CalibrationModel.AFFINE)


@dataclass(frozen=True, eq=False)
class CrossValidation:
    """Held-out predictions of a cross-validation: ``predicted_rad`` (n, 3), one row per pattern."""

    model: CalibrationModel
    predicted_rad: FloatArray
    target_rad: FloatArray
    alpha: float | None

    @property
    def joint_rmse_rad(self) -> FloatArray:
        """RMSE per joint θ1, θ2, θ3 [rad] (3,)."""
        return _rmse(self.predicted_rad - self.target_rad)

    @property
    def rmse_rad(self) -> float:
        return float(np.sqrt(np.mean(np.square(self.predicted_rad - self.target_rad))))

    def tip_error_m(self, chain: FingerChain) -> FloatArray:
        """Distance (n,) [m] between the fingertips of the predicted and of the target angles."""
        return np.asarray(np.linalg.norm(chain.fk(self.predicted_rad) - chain.fk(self.target_rad), axis=-1))


def cross_validate(
    patterns: TrainingPatterns,
    model: CalibrationModel,
    *,
    folds: int | None = None,
    seed: int = 0,
    **options: Any,
) -> CrossValidation:
    """Held-out predictions: ``folds`` None is leave-one-out. The network's α is chosen once on all patterns.

    Choosing α on all patterns first (5-fold) and then leaving each pattern
    out makes the network's figure slightly optimistic; nesting the choice
    inside every fold would cost 20 × more fits.
    """
    n = len(patterns)
    parts = [np.array([i]) for i in range(n)] if folds is None else _folds(n, folds, seed)
    alpha = options.pop("alpha", None)
    if model is CalibrationModel.NETWORK and alpha is None:
        alpha = fit_network(patterns, seed=seed, restarts=1, **options).alpha
    predicted = np.empty((n, 3))
    for part in parts:
        train = np.setdiff1d(np.arange(n), part)
        sub = patterns.subset(train)
        fitted = (
            fit_network(sub, alpha=alpha, seed=seed, **options)
            if model is CalibrationModel.NETWORK
            else fit_linear(sub, offset=model is CalibrationModel.AFFINE)
        )
        predicted[part] = fitted.apply(patterns.psi_rad[part])
    return CrossValidation(model, predicted, np.array(patterns.theta_rad), alpha)


# ---------------------------------------------------------------------- a user's set


@dataclass(frozen=True, eq=False)
class GloveCalibration:
    """One user's calibrations, one per glove finger (another person uses another set, §2.4)."""

    user: str
    fingers: dict[GloveFinger, FingerCalibration]

    def __post_init__(self) -> None:
        # The name becomes the default file name and part of the acquisition's HDF5 episode name.
        check_name(self.user, what="user name")
        for finger, cal in self.fingers.items():
            if cal.finger is not finger:
                raise CalibrationError(
                    f"the calibration filed under {finger.value} is for {cal.finger.value}"
                )

    def finger(self, finger: GloveFinger) -> FingerCalibration:
        if finger not in self.fingers:
            held = ", ".join(f.value for f in self.fingers) or "none"
            raise CalibrationError(f"user {self.user!r} has no {finger.value} calibration; it holds: {held}")
        return self.fingers[finger]

    def apply(self, sample: GloveSample) -> FloatArray:
        """Joint angles (3 fingers, 3) [rad] in :data:`GLOVE_FINGERS` order for one sample.

        A finger without a calibration raises; use :meth:`complete` first.
        """
        out = np.empty((3, 3))
        psi = sample.psi_rad
        for k, finger in enumerate(GLOVE_FINGERS):
            i, j = FLEX_CHANNELS[finger]
            out[k] = self.finger(finger).apply(psi[[i, j]])
        return out

    def to_json(self) -> str:
        return json.dumps(
            {
                "format": FILE_FORMAT,
                "version": FILE_VERSION,
                "created_by": f"dexskill {__version__}",
                "user": self.user,
                "fingers": {f.value: c.to_dict() for f, c in self.fingers.items()},
            },
            indent=1,
        )

    def save(self, path: str | Path) -> None:
        """Write the file atomically: a crash leaves the previous file, never half of one."""
        atomic_write_text(path, self.to_json() + "\n", what="calibration file")

    @classmethod
    def from_json(cls, text: str, where: str = "calibration") -> GloveCalibration:
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as exc:
            raise CalibrationError(f"{where} is not JSON: {exc}") from None
        if not isinstance(doc, dict) or doc.get("format") != FILE_FORMAT:
            raise CalibrationError(f"{where} is not a dexskill glove calibration (format != {FILE_FORMAT!r})")
        if doc.get("version") != FILE_VERSION:
            raise CalibrationError(
                f"{where} is a version {doc.get('version')!r} calibration; this dexskill reads version "
                f"{FILE_VERSION} only: retrain it with `dexskill glove calibrate`"
            )
        fingers: dict[GloveFinger, FingerCalibration] = {}
        allowed = [f.value for f in GLOVE_FINGERS]
        table = doc.get("fingers") or {}
        if not isinstance(table, dict):
            raise CalibrationError(f"{where}: 'fingers' must be a table of finger calibrations")
        for key, entry in table.items():
            if key not in allowed:
                raise CalibrationError(f"{where}: unknown finger {key!r}; allowed: {', '.join(allowed)}")
            cal = FingerCalibration.from_dict(entry, where=f"{where} [{key}]")
            if cal.finger.value != key:
                raise CalibrationError(
                    f"{where}: the entry filed under {key!r} is a calibration of {cal.finger.value!r}"
                )
            fingers[GloveFinger(key)] = cal
        user = doc.get("user", "")
        if not isinstance(user, str):
            raise CalibrationError(f"{where}: user must be a name, got {user!r}")
        try:
            return cls(user=user, fingers=fingers)
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None

    @classmethod
    def load(cls, path: str | Path) -> GloveCalibration:
        """Read a calibration file; a missing, unreadable or non-UTF-8 file raises `ConfigError`."""
        return cls.from_json(read_text(path, what="calibration file"), where=str(path))


def load_finger_calibration(path: str | Path, finger: GloveFinger) -> FingerCalibration:
    """One finger's calibration from a user's file; CalibrationError if the file holds another finger only."""
    return GloveCalibration.load(path).finger(finger)
