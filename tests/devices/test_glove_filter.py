"""The glove filter: a Butterworth low-pass of θ, causal (sample by sample) or zero-phase (a whole take)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from dexskill.core.errors import ConfigError
from dexskill.devices.glove_calibration import GloveCalibration
from dexskill.devices.glove_emulator import EmulatedUser, GloveEmulator, calibrate
from dexskill.devices.glove_filter import GloveFilter
from dexskill.experiments.acquisition import EndedBy, GloveLog, acquire, acquisition_world, get_task
from dexskill.experiments.human_mapping import HumanMapping
from dexskill.hands import human_hand

RATE_HZ = 100.0


def _run(
    glove_filter: GloveFilter, theta: np.ndarray, abduction: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    out = [glove_filter(t, a) for t, a in zip(theta, abduction, strict=True)]
    return np.array([o[0] for o in out]), np.array([o[1] for o in out])


def test_a_held_pose_passes_unchanged_from_the_first_sample() -> None:
    theta = np.deg2rad(np.array([[20.0, 70.0, 45.0], [10.0, 80.0, 55.0], [30.0, 25.0, 15.0]]))
    smoothed, abduction = _run(GloveFilter(6.0), np.repeat(theta[None], 50, axis=0), np.full(50, 0.1))
    np.testing.assert_allclose(smoothed, np.repeat(theta[None], 50, axis=0), atol=1e-12)
    np.testing.assert_allclose(abduction, 0.1, atol=1e-12)


def test_the_gain_at_each_frequency_is_the_butterworth_response() -> None:
    # A second path: the analytic |H| of an order-2 Butterworth, |H(f)|² = 1 / (1 + (f / fc)⁴).
    cutoff_hz, t_s = 6.0, np.arange(0.0, 4.0, 1.0 / RATE_HZ)
    for f_hz in (1.0, 6.0, 20.0):
        x = np.sin(2 * np.pi * f_hz * t_s)
        theta = np.repeat(x[:, None, None], 3, axis=1).repeat(3, axis=2)
        smoothed, _ = _run(GloveFilter(cutoff_hz, order=2), theta, x)
        steady = smoothed[200:, 1, 2]  # after 2 s
        gain = np.sqrt(2.0) * np.std(steady)
        _, h = signal.freqz(*signal.butter(2, cutoff_hz, fs=RATE_HZ), worN=[f_hz], fs=RATE_HZ)
        assert gain == pytest.approx(abs(h[0]), rel=0.02), f_hz
        if f_hz <= cutoff_hz:  # the bilinear transform bends the analogue response towards Nyquist
            assert gain == pytest.approx(1 / np.sqrt(1 + (f_hz / cutoff_hz) ** 4), rel=0.08), f_hz


def test_white_jitter_shrinks_and_reset_forgets_the_state() -> None:
    rng = np.random.default_rng(0)
    noise = rng.normal(0.0, np.deg2rad(2.0), (2000, 3, 3))
    glove_filter = GloveFilter(6.0)
    smoothed, _ = _run(glove_filter, noise, np.zeros(2000))
    # Noise bandwidth of an order-2 Butterworth: 1.11 fc of the 50-Hz band, so σ × √(6.7 / 50).
    assert np.std(smoothed[100:]) / np.std(noise) == pytest.approx(np.sqrt(1.11 * 6.0 / 50.0), rel=0.1)
    glove_filter.reset()
    first, _ = glove_filter(noise[0] + 1.0, 0.0)
    np.testing.assert_allclose(first, noise[0] + 1.0, atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"cutoff_hz": 50.0}, "cutoff_hz"),
        ({"cutoff_hz": 0.0}, "cutoff_hz"),
        ({"order": 5}, "order"),
        ({"sample_period_s": 0.0}, "sample_period_s"),
    ],
)
def test_values_out_of_range_are_refused_naming_the_field(kwargs: dict[str, float], field: str) -> None:
    with pytest.raises(ConfigError, match=f"glove filter: {field} is"):
        GloveFilter(**kwargs)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def operator() -> tuple[EmulatedUser, GloveCalibration]:
    """A user and their calibration (most of an acquisition test's time), shared by this module's."""
    rng = np.random.default_rng(3)
    user = EmulatedUser.random(rng, hand_length_m=0.18)
    return user, calibrate(user, rng, n_patterns=12)


def test_acquisition_drives_the_hand_with_the_filtered_angles_and_logs_the_operators_own(
    operator: tuple[EmulatedUser, GloveCalibration],
) -> None:
    user, calibration = operator
    hand = human_hand(user.profile)
    task = get_task("free-motion")
    runs = {}
    for cutoff_hz in (None, 4.0):
        world = acquisition_world(None, np.random.default_rng(0), hand=hand)
        glove = GloveEmulator(user, task.motion_for(hand), np.random.default_rng(1))
        glove_filter = None if cutoff_hz is None else GloveFilter(cutoff_hz)
        log = GloveLog()
        assert acquire(glove, calibration, world, task=task, log=log, glove_filter=glove_filter)
        runs[cutoff_hz] = log
    raw, smooth = runs[None], runs[4.0]
    np.testing.assert_array_equal(np.array(raw.theta_rad), np.array(smooth.theta_rad))  # the operator's own
    # A second path: the filter run offline over the logged θ, then the mapping, gives the commands.
    offline = GloveFilter(4.0)
    psi = np.array(smooth.psi_rad)
    want = [
        HumanMapping(hand).to_joints(*offline(t, p[5])) for t, p in zip(smooth.theta_rad, psi, strict=True)
    ]
    np.testing.assert_allclose(np.array(smooth.q_cmd), np.array(want), atol=1e-12)
    jitter = [np.std(np.diff(np.array(log.q_cmd)[:, 6], n=2)) for log in (raw, smooth)]
    assert jitter[1] < 0.5 * jitter[0]


def _blend(t_s: np.ndarray, t0_s: float, t1_s: float) -> np.ndarray:
    """The emulator's cosine blend from 0 to 1 between t0 and t1."""
    s = np.clip((t_s - t0_s) / (t1_s - t0_s), 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * s)


def test_zero_phase_keeps_a_motions_timing_where_the_causal_filter_delays_it() -> None:
    t_s = np.arange(0.0, 3.0, 1.0 / RATE_HZ)
    x = _blend(t_s, 1.0, 1.5)
    theta = np.repeat(x[:, None, None], 3, axis=1).repeat(3, axis=2)
    zero, abduction = GloveFilter(3.0, zero_phase=True).filter_take(theta, x)
    causal, _ = _run(GloveFilter(3.0), theta, x)
    half = 1.25  # the blend passes 0.5 here
    t_zero = np.interp(0.5, zero[:, 0, 0], t_s)
    t_causal = np.interp(0.5, causal[:, 0, 0], t_s)
    # Symmetric about its middle, the blend keeps it under a zero-phase filter; an order-2
    # Butterworth at 3 Hz delays a slow motion by its group delay at DC, √2 / (2π fc) = 75 ms.
    assert t_zero == pytest.approx(half, abs=0.002)
    assert t_causal - half == pytest.approx(np.sqrt(2.0) / (2 * np.pi * 3.0), abs=0.01)
    np.testing.assert_allclose(abduction, zero[:, 0, 0], atol=1e-12)
    # The holds at the take's ends pass unchanged, to the filter's decay over a second.
    np.testing.assert_allclose(zero[:10], 0.0, atol=1e-6)
    np.testing.assert_allclose(zero[-10:], 1.0, atol=1e-6)


def test_zero_phase_gain_is_the_square_of_the_butterworth_response() -> None:
    cutoff_hz, t_s = 6.0, np.arange(0.0, 6.0, 1.0 / RATE_HZ)
    for f_hz in (2.0, 6.0, 12.0):
        x = np.sin(2 * np.pi * f_hz * t_s)
        theta = np.repeat(x[:, None, None], 3, axis=1).repeat(3, axis=2)
        smoothed, _ = GloveFilter(cutoff_hz, zero_phase=True).filter_take(theta, x)
        middle = slice(200, 400)  # away from the take's ends
        gain = float(np.dot(smoothed[middle, 2, 1], x[middle]) / np.dot(x[middle], x[middle]))
        _, h = signal.freqz(*signal.butter(2, cutoff_hz, fs=RATE_HZ), worN=[f_hz], fs=RATE_HZ)
        assert gain == pytest.approx(abs(h[0]) ** 2, rel=0.02), f_hz


def test_a_zero_phase_filter_refuses_one_sample_at_a_time() -> None:
    with pytest.raises(ConfigError, match="glove filter: a zero_phase filter filters a whole take"):
        GloveFilter(3.0, zero_phase=True)(np.zeros((3, 3)), 0.0)


def test_a_zero_phase_acquisition_drives_the_hand_with_the_whole_take_filtered(
    operator: tuple[EmulatedUser, GloveCalibration],
) -> None:
    user, calibration = operator
    hand = human_hand(user.profile)
    task = get_task("free-motion")
    world = acquisition_world(None, np.random.default_rng(0), hand=hand)
    glove = GloveEmulator(user, task.motion_for(hand), np.random.default_rng(1), stall_after_s=1.0)
    log = GloveLog()
    result = acquire(
        glove, calibration, world, task=task, log=log, glove_filter=GloveFilter(3.0, zero_phase=True)
    )
    # The take is read to its stall first; the replay stops there with the same error.
    assert result.ended_by is EndedBy.STALLED and "t = 1.00 s" in result.error
    assert len(log) == 100
    # The operator's own θ is logged; the commands are the mapping of the whole take, filtered
    # forwards and backwards (a second path: scipy's sosfiltfilt over the logged θ).
    theta, psi = np.array(log.theta_rad), np.array(log.psi_rad)
    x = np.column_stack([theta.reshape(-1, 9), psi[:, 5]])
    y = signal.sosfiltfilt(signal.butter(2, 3.0, fs=RATE_HZ, output="sos"), x, axis=0)
    want = [HumanMapping(hand).to_joints(row[:9].reshape(3, 3), row[9]) for row in y]
    np.testing.assert_allclose(np.array(log.q_cmd), np.array(want), atol=1e-12)
    # Every torque of the force display still reaches the glove.
    assert len(glove.feedback) == len(log)
