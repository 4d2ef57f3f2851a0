"""Acceptance on emulated users of different hand sizes: accuracy, the linear baseline, re-donning."""

import numpy as np
import pytest

from dexskill.devices.glove_emulator import EmulatedUser, Motion
from dexskill.devices.glove_fit import fit_linear, fit_network
from dexskill.hands.human import GloveFinger

HAND_LENGTHS_M = (0.165, 0.19, 0.215)


def _evaluate(hand_length_m: float, seed: int) -> dict[str, float]:
    rng = np.random.default_rng(seed)
    user = EmulatedUser.random(rng, hand_length_m=hand_length_m)
    finger = GloveFinger.INDEX
    chain = user.profile.chain(finger)
    patterns = user.measure_patterns(finger, 30, rng)
    network = fit_network(patterns).with_reference(user.reference_readings(finger, rng))
    affine = fit_linear(patterns, offset=True)
    held_out = user.postures(finger, 400, rng)
    truth = chain.fk(held_out)

    def tip_error_mm(cal, psi) -> float:  # type: ignore[no-untyped-def]
        return float(np.linalg.norm(cal.tip_m(chain, psi) - truth, axis=1).mean() * 1000)

    psi = user.readings(finger, held_out, rng)
    redonned = user.redonned(rng, offset_fraction=0.03)
    psi_redonned = redonned.readings(finger, held_out, rng)
    reference = redonned.reference_readings(finger, rng)
    refit = network.refit_donning(reference.flat_psi_rad, reference.fist_psi_rad)
    return {
        "network": tip_error_mm(network, psi),
        "affine": tip_error_mm(affine, psi),
        "offset": tip_error_mm(network, psi_redonned),
        "refit": tip_error_mm(refit, psi_redonned),
    }


@pytest.fixture(scope="module")
def users() -> list[dict[str, float]]:
    """One emulated user per hand size (seed 0 each); bench/bench_glove.py runs 30."""
    return [_evaluate(length, seed=0) for length in HAND_LENGTHS_M]


def test_network_is_within_2_5_mm_for_every_hand_size(users: list[dict[str, float]]) -> None:
    assert all(e["network"] <= 2.5 for e in users), users


AFFINE_OVER_NETWORK_MIN = 1.3
"""Least ratio of mean fingertip errors, affine over network, for the three users of one seed.

Measured over seeds 0–7 (docs/glove.md): 1.44…2.84, median 2.3; seed 0's
users are the hardest (1.44). The limit is that minimum less 10 %. The
population target, ≥ 1.5× over 20 users, is bench/bench_glove.py's.
"""


def test_network_beats_the_best_linear_calibration(users: list[dict[str, float]]) -> None:
    ratio = np.mean([e["affine"] for e in users]) / np.mean([e["network"] for e in users])
    assert ratio >= AFFINE_OVER_NETWORK_MIN, users
    assert all(e["affine"] > 1.2 * e["network"] for e in users), users


def test_redonning_refit_recovers_at_least_half_the_offset_error(users: list[dict[str, float]]) -> None:
    for e in users:
        added = e["offset"] - e["network"]
        assert added > 1.0, e  # a 3 % offset really hurts …
        assert e["refit"] - e["network"] <= 0.5 * added, e  # … and the refit wins back at least half


def test_emulated_readings_are_nonlinear_and_cross_coupled() -> None:
    user = EmulatedUser.random(np.random.default_rng(5))
    s = user.sensors[GloveFinger.INDEX]
    base = np.array([0.5, 0.5, 0.35])
    psi0 = s.read(base)[0]
    step = 1e-4
    jac = np.stack([(s.read(base + step * e)[0] - psi0) / step for e in np.eye(3)], axis=1)
    assert abs(jac[0, 1]) > 0.1  # the MCP sensor also feels the PIP
    far = np.array([1.2, 1.2, 0.8])
    jac_far = np.stack([(s.read(far + step * e)[0] - s.read(far)[0]) / step for e in np.eye(3)], axis=1)
    assert not np.allclose(jac, jac_far, atol=0.05)  # not linear


def test_motion_interpolates_and_holds() -> None:
    a, b = np.zeros((3, 3)), np.ones((3, 3))
    motion = Motion(np.array([0.0, 1.0]), np.stack([a, b]))
    assert np.allclose(motion.at(0.5), 0.5)
    assert np.allclose(motion.at(2.0), 1.0)


def test_a_glove_sample_matches_the_per_finger_sensor_model() -> None:
    """The emulator's fast three-finger path against SensorResponse.read, finger by finger."""
    user = EmulatedUser.random(np.random.default_rng(9))
    theta = np.deg2rad([[30.0, 40.0, 28.0], [10.0, 70.0, 50.0], [20.0, 30.0, 20.0]])
    sample = user.sample(0.0, theta, None, abduction_rad=0.1)
    for k, finger in enumerate((GloveFinger.INDEX, GloveFinger.OTHERS, GloveFinger.THUMB)):
        assert np.allclose(sample.flex(finger), user.readings(finger, theta[k], None)[0], atol=1e-15)
    assert sample.psi_rad[5] == pytest.approx(0.1)
    noisy = user.sample(0.0, theta, np.random.default_rng(0))
    assert 0 < np.abs(noisy.psi_rad - sample.psi_rad + np.r_[0, 0, 0, 0, 0, 0.1, 0, 0, 0, 0]).max() < 0.05
