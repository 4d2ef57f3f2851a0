"""The glove calibration's accuracy on emulated users: held-out fingertip errors [mm].

:func:`user_accuracy` fits one emulated user's index finger (network and
affine), tests both on fresh postures, then re-dons the glove and tests the
network before and after its two-pose refit. The benchmark and the regression
test both run it, so the recipe lives here once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dexskill.core.errors import ConfigError
from dexskill.devices.glove_calibration import FingerCalibration
from dexskill.devices.glove_emulator import EmulatedUser
from dexskill.devices.glove_fit import fit_linear, fit_network
from dexskill.hands.human import FingerChain, GloveFinger

MIN_HAND_M = 0.16
"""The shortest emulated hand [m]."""
HAND_SPREAD_M = 0.06
"""How much longer the last user's hand is than the first's [m]; the others spread evenly."""


@dataclass(frozen=True)
class UserAccuracy:
    """One emulated user's mean held-out tip errors [mm] over 500 postures.

    Attributes:
        hand_length_m: the user's hand length [m].
        alpha: the network fit's chosen regularisation [-].
        network_mm: the network calibration, glove as fitted.
        affine_mm: the affine calibration (with offset), glove as fitted.
        offset_mm: the network calibration after the glove is re-donned.
        refit_mm: the network after its refit to the re-donned reference poses.
    """

    hand_length_m: float
    alpha: float | None
    network_mm: float
    affine_mm: float
    offset_mm: float
    refit_mm: float


def user_accuracy(k: int, n_users: int) -> UserAccuracy:
    """Fit and test user ``k`` of ``n_users`` (seed 1000 + k, hand length spread over 0.16–0.22 m).

    Args:
        k: the user's index, 0 ≤ k < n_users; seeds its random generator.
        n_users: how many users share the hand-length spread.

    Returns:
        The user's tip errors.

    Raises:
        ConfigError: if k is not in [0, n_users).
    """
    if not 0 <= k < n_users:
        raise ConfigError(f"user index: expected 0 <= k < {n_users}, got {k}")
    rng = np.random.default_rng(1000 + k)
    hand_m = MIN_HAND_M + HAND_SPREAD_M * k / max(1, n_users - 1)
    user = EmulatedUser.random(rng, hand_length_m=hand_m)
    finger = GloveFinger.INDEX
    chain = user.profile.chain(finger)
    patterns = user.measure_patterns(finger, 30, rng)
    network = fit_network(patterns).with_reference(user.reference_readings(finger, rng))
    affine = fit_linear(patterns, offset=True)
    theta = user.postures(finger, 500, rng)
    truth = chain.fk(theta)
    psi = user.readings(finger, theta, rng)
    redonned = user.redonned(rng)
    psi_redonned = redonned.readings(finger, theta, rng)
    reference = redonned.reference_readings(finger, rng)
    refit = network.refit_donning(reference.flat_psi_rad, reference.fist_psi_rad)
    return UserAccuracy(
        hand_length_m=user.profile.hand_length_m,
        alpha=network.alpha,
        network_mm=_tip_error_mm(network, chain, psi, truth),
        affine_mm=_tip_error_mm(affine, chain, psi, truth),
        offset_mm=_tip_error_mm(network, chain, psi_redonned, truth),
        refit_mm=_tip_error_mm(refit, chain, psi_redonned, truth),
    )


def _tip_error_mm(
    calibration: FingerCalibration,
    chain: FingerChain,
    psi_rad: NDArray[np.float64],
    truth_m: NDArray[np.float64],
) -> float:
    """Mean distance [mm] between the calibrated and the true fingertips."""
    return float(np.linalg.norm(calibration.tip_m(chain, psi_rad) - truth_m, axis=1).mean() * 1000.0)
