"""The recogniser: early top-1 and phase on varied performances, "unknown", adding a skill, its kernel."""

from __future__ import annotations

import numpy as np
import pytest

from dexskill.core.errors import ConfigError
from dexskill.skills.motion_model import N_FEATURES
from dexskill.skills.recognise import Recogniser, RecogniserConfig
from tests.skills.motion_streams import keyframes, perform, trained

SKILLS = {f"skill-{k}": keyframes(100 + k) for k in range(5)}
MODELS = {name: trained(frames, seed=k) for k, (name, frames) in enumerate(SKILLS.items())}


def run(recogniser: Recogniser, t: np.ndarray, x: np.ndarray) -> list:
    recogniser.reset()
    return [recogniser.update(float(ti), xi) for ti, xi in zip(t, x, strict=True)]


@pytest.mark.parametrize("speed, amplitude, pause", [(0.7, 1.0, None), (1.45, 1.05, None), (1.0, 0.95, 0.8)])
def test_held_out_performances_are_recognised_at_40_percent_with_their_phase(speed, amplitude, pause):
    rng = np.random.default_rng(7)
    for name, frames in SKILLS.items():
        t, x = perform(
            frames, rng, speed=speed, amplitude=amplitude, pause_at_s=pause, pause_s=0.3, hand_length_m=0.2
        )
        estimates = run(Recogniser(MODELS, hand_length_m=0.2), t, x)
        at_40 = estimates[int(0.4 * len(estimates))]
        assert at_40.top == name, (name, at_40.ranked(3))
        final = estimates[-1]
        assert final.top == name and final.top_probability > 0.99
        phases = np.array([e.phase_of(name) for e in estimates])
        assert phases[-1] > 0.9  # it reached the end of the skill
        assert phases[int(0.5 * len(phases))] == pytest.approx(0.5, abs=0.2)
        assert np.all(np.diff(phases) > -0.05)  # the phase goes forward (a knot's width of jitter)
        assert abs(final.posterior.sum() - 1.0) < 1e-12


def test_a_motion_no_skill_makes_is_unknown_and_a_known_one_is_not():
    rng = np.random.default_rng(3)
    t, x = perform(keyframes(999), rng)
    estimates = run(Recogniser(MODELS), t, x)
    assert estimates[int(0.6 * len(estimates))].unknown > 0.9
    t, x = perform(SKILLS["skill-2"], rng, speed=1.2)
    assert max(e.unknown for e in run(Recogniser(MODELS), t, x)) < 0.5


def test_an_empty_recogniser_says_unknown():
    estimate = Recogniser({}).update(0.0, np.zeros(N_FEATURES))
    assert estimate.top is None and estimate.unknown == 1.0


def test_adding_a_skill_at_the_start_equals_knowing_it_from_the_start():
    """Two paths: a bank built with three skills, and one built with two plus one added."""
    names = list(MODELS)[:3]
    whole = Recogniser({n: MODELS[n] for n in names}, hand_length_m=0.18)
    grown = Recogniser({n: MODELS[n] for n in names[:2]}, hand_length_m=0.18)
    grown.add(names[2], MODELS[names[2]])
    grown.reset()
    t, x = perform(SKILLS[names[2]], np.random.default_rng(1))
    for a, b in zip(run(whole, t, x), run(grown, t, x), strict=True):
        np.testing.assert_allclose(a.posterior, b.posterior, atol=1e-12)
        np.testing.assert_allclose(a.phase, b.phase, atol=1e-12)
    grown.remove(names[0])
    assert grown.names == tuple(names[1:])


def _numpy_step(r: Recogniser, x: np.ndarray, dt: float, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The forward step written as plain array algebra, for the compiled one to agree with.

    ``x0`` is the performance's first sample: each skill's start moves towards it by
    τ² / (τ² + the start's spread²).
    """
    bank, cfg = r._bank, r.config
    tau2, spread2 = cfg.start_offset_rad**2, 1.0 / bank.inv_sigma[:, :1, :] ** 2
    start = bank.start + tau2 / (tau2 + spread2) * (x0 - bank.start)
    mean = start[:, None] + bank.amplitudes[None, :, None, None] * (bank.shape / bank.inv_sigma)[:, None]
    z = (x - mean) * bank.inv_sigma[:, None]
    quad = np.minimum((z**2).sum(axis=3), N_FEATURES * cfg.z_clip**2)
    log_b = np.repeat(bank.log_norm[:, None] - 0.5 * quad, len(cfg.speeds), axis=1)
    one, two = r._rates(dt)
    a = r._alpha
    pred = (1 - one - two)[..., None] * a
    pred[..., 1:] += one[..., None] * a[..., :-1]
    pred[..., 2:] += two[..., None] * a[..., :-2]
    pred[..., -1] += one * a[..., -1] + two * (a[..., -2] + a[..., -1])
    top = log_b.max(axis=(1, 2), keepdims=True)
    joint = pred * np.exp(log_b - top)
    c = joint.sum(axis=2)
    return joint / c[..., None], top[..., 0] + np.log(c)


def test_the_compiled_step_matches_the_array_algebra():
    r = Recogniser(MODELS, hand_length_m=0.21)
    t, x = perform(SKILLS["skill-1"], np.random.default_rng(5))
    for k in range(60):
        if k % 20 == 19:
            alpha, increment = _numpy_step(r, x[k], 0.01, x[0])
            before = r._log_evidence.copy()
            r.update(float(t[k]), x[k])
            np.testing.assert_allclose(r._alpha, alpha, rtol=1e-10, atol=1e-14)
            weight = 0.01 / r.config.correlation_s
            np.testing.assert_allclose(r._log_evidence - before, weight * increment, rtol=1e-10)
        else:
            r.update(float(t[k]), x[k])


def test_bad_samples_and_settings_are_refused_with_what_is_wrong():
    r = Recogniser(MODELS)
    with pytest.raises(ConfigError, match="finite features"):
        r.update(0.0, np.full(N_FEATURES, np.nan))
    r.update(0.5, np.zeros(N_FEATURES))
    with pytest.raises(ConfigError, match="forward in time"):
        r.update(0.4, np.zeros(N_FEATURES))
    with pytest.raises(ConfigError, match="prior_unknown"):
        RecogniserConfig(prior_unknown=1.5)
    with pytest.raises(ConfigError, match="speeds"):
        RecogniserConfig(speeds=())


def test_an_operator_s_own_offset_from_the_skills_postures_is_carried_not_held_against_them():
    """Every posture 0.12 rad off (a calibration's bias): unknown without the offset model, known with it."""
    rng = np.random.default_rng(11)
    t, x = perform(SKILLS["skill-3"], rng)
    biased = x + 0.12 * np.where(np.arange(N_FEATURES) % 2 == 0, 1.0, -1.0)
    plain = run(Recogniser(MODELS, RecogniserConfig(start_offset_rad=0.0)), t, biased)
    carried = run(Recogniser(MODELS), t, biased)
    assert max(e.unknown for e in plain) > 0.8
    assert max(e.unknown for e in carried) < 0.5 and carried[-1].top == "skill-3"
    # without a bias the offset model changes nothing that matters
    assert run(Recogniser(MODELS), t, x)[-1].top == "skill-3"
