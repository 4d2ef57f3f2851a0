"""Fitting a finger's calibration to its training patterns: fig. 7's network, the linear baselines.

:func:`fit_network` trains the 2-10-3 network (its weight decay chosen by
cross-validation unless given, the best of several seeded restarts kept);
:func:`fit_linear` solves θ = G ψ (+ b) by least squares; :func:`cross_validate`
gives every model's held-out predictions. docs/glove.md gives the choices and
the measurements behind the restart counts.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dexskill.core.config import as_float, as_int
from dexskill.devices.glove_calibration import HIDDEN_UNITS, CalibrationModel, FingerCalibration
from dexskill.devices.glove_patterns import TrainingPatterns
from dexskill.hands.human import FingerChain

FloatArray = NDArray[np.float64]

ALPHAS = (1e-3, 1e-2, 1e-1, 1.0)
"""Weight-decay candidates the cross-validation chooses from (scikit-learn's ``alpha``)."""

MAX_ITER = 3000
SLOW_MAX_ITER = 20000
TOLERANCE = 1e-7

RESTARTS_WEAK_DECAY = 20
"""Restarts of a fit with α < :data:`WEAK_DECAY`, whose loss has many local minima (docs/glove.md)."""

RESTARTS = 5
"""Restarts of a fit with α ≥ :data:`WEAK_DECAY`, where the decay smooths the loss (docs/glove.md)."""

WEAK_DECAY = 1e-3
"""The α below which a fit gets :data:`RESTARTS_WEAK_DECAY` restarts (and 20000 iterations)."""


FitProgress = Callable[[int, int], None]
"""Called after each L-BFGS fit with (fits done, fits in all), for a progress bar."""


def default_restarts(alpha: float) -> int:
    """How many seeded restarts a fit at weight decay ``alpha`` keeps the best of (docs/glove.md).

    Args:
        alpha: the weight decay.

    Returns:
        `RESTARTS_WEAK_DECAY` below `WEAK_DECAY`, else `RESTARTS`.
    """
    return RESTARTS_WEAK_DECAY if alpha < WEAK_DECAY else RESTARTS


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

    Args:
        patterns: the finger's training patterns.
        alpha: the weight decay; None chooses it from ``alphas`` by
            ``folds``-fold cross-validation (joint RMSE over all three outputs,
            one fit per fold; a tie goes to the larger α).
        alphas: the candidates for the cross-validation.
        folds: number of folds, at least 2.
        restarts: seeded restarts of the final fit, the lowest loss kept;
            default `default_restarts`.
        seed: seed of the folds and the initial weights, at least 0.
        max_iter: L-BFGS iterations; default 3000, 20000 for a weight decay
            below 1e-3 (which fits slowly).
        progress: called after every fit as ``progress(done, total)``.

    Returns:
        The calibration, trained on all patterns, with the cross-validation's RMSE per α.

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
    r"""Least-squares linear calibration (fig. 11(a)), or the best affine one with ``offset``.

    .. math::

        \theta = G \psi \quad \text{or} \quad \theta = G \psi + b

    Args:
        patterns: the finger's training patterns.
        offset: fit the offset b too.

    Returns:
        The calibration, with its training RMSE.
    """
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
        """RMSE over all three joints [rad]."""
        return float(np.sqrt(np.mean(np.square(self.predicted_rad - self.target_rad))))

    def tip_error_m(self, chain: FingerChain) -> FloatArray:
        """Distance between the fingertips of the predicted and of the target angles.

        Args:
            chain: the user's finger chain.

        Returns:
            The distance per pattern [m], shape (n,).
        """
        return np.asarray(np.linalg.norm(chain.fk(self.predicted_rad) - chain.fk(self.target_rad), axis=-1))


def cross_validate(
    patterns: TrainingPatterns,
    model: CalibrationModel,
    *,
    folds: int | None = None,
    seed: int = 0,
    **options: Any,
) -> CrossValidation:
    """Held-out predictions of a calibration model, one per pattern.

    The network's α is chosen once on all patterns (5-fold) before each pattern
    is left out, which makes its figure slightly optimistic; nesting the choice
    inside every fold would cost 20 × more fits.

    Args:
        patterns: the finger's training patterns.
        model: network, linear or affine.
        folds: number of folds; None is leave-one-out.
        seed: seed of the folds and the network fits.
        **options: passed to `fit_network` (``alpha`` among them).

    Returns:
        The predictions and targets, with the α used.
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
