"""The assistant on synthetic streams: announce, complete, veto, learn, pause; and its motion model."""

from __future__ import annotations

import numpy as np
import pytest

from dexskill.core.errors import ConfigError, StoreError
from dexskill.skills.assistant import Assistant, AssistantConfig, EventKind, Mode, learned_name
from dexskill.skills.motion_model import N_FEATURES, MotionModel, consensus, motion_from_stream, resample
from dexskill.skills.recognise import Recogniser
from tests.skills.motion_streams import keyframes, perform, trained

SKILLS = {f"skill-{k}": keyframes(200 + k) for k in range(4)}
MODELS = {name: trained(frames, seed=k) for k, (name, frames) in enumerate(SKILLS.items())}


def assistant(models=MODELS, **config) -> Assistant:
    return Assistant(
        Recogniser(models, hand_length_m=0.19), hand_length_m=0.19, config=AssistantConfig(**config)
    )


def feed(a: Assistant, t: np.ndarray, x: np.ndarray, *, cancel_at_s: float | None = None):
    steps = []
    for ti, xi in zip(t, x, strict=True):
        if cancel_at_s is not None and ti >= cancel_at_s and a.mode is Mode.COMPLETING:
            a.cancel()
            cancel_at_s = None
        steps.append(a.step(float(ti), xi))
    return steps


def holding(t: np.ndarray, x: np.ndarray, hold_s: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    """The performance, then the operator holding their last posture (a completion may be slower)."""
    n = round(100 * hold_s)
    return np.append(t, t[-1] + 0.01 * np.arange(1, n + 1)), np.vstack([x, np.tile(x[-1], (n, 1))])


def kinds(steps) -> list[EventKind]:
    return [e.kind for s in steps for e in s.events]


def test_a_known_skill_is_announced_early_and_completed_along_its_motion():
    t, x = perform(SKILLS["skill-1"], np.random.default_rng(2), speed=1.1)
    end_s = t[-1]
    t, x = holding(t, x)
    steps = feed(assistant(), t, x)
    announced = next(e for s in steps for e in s.events if e.kind is EventKind.ANNOUNCED)
    assert announced.skill == "skill-1" and announced.t_s < 0.6 * end_s
    assert EventKind.COMPLETED in kinds(steps) and EventKind.VETOED not in kinds(steps)
    # At the end the command is the skill's own end posture (this operator's offset is their noise).
    trajectory = MODELS["skill-1"].trajectory_for(0.19)
    final = steps[-1].command
    assert np.sqrt(np.mean((final - trajectory[-1]) ** 2)) < np.deg2rad(1.0)
    # At the announcement the command starts from the operator's own posture (no jump).
    k = next(i for i, s in enumerate(steps) if s.mode is Mode.COMPLETING)
    assert np.sqrt(np.mean((steps[k].command - x[k]) ** 2)) < np.deg2rad(0.5)


def test_a_completion_follows_a_slow_operator_but_never_outruns_the_demonstrations():
    model = MODELS["skill-1"]

    def completion_s(speed: float, **config) -> tuple[float, float]:
        t, x = holding(*perform(SKILLS["skill-1"], np.random.default_rng(5), speed=speed))
        steps = feed(assistant(**config), t, x)
        events = [e for s in steps for e in s.events]
        announced = next(e for e in events if e.kind is EventKind.ANNOUNCED)
        done = next(e for e in events if e.kind is EventKind.COMPLETED)
        phase = float(announced.detail.removeprefix("phase "))
        return done.t_s - announced.t_s, (1.0 - phase) * model.duration_s

    fast, at_skill_pace = completion_s(1.4)
    assert fast >= at_skill_pace - 0.02  # the fast operator's completion keeps the skill's pace
    unbounded, at_skill_pace = completion_s(1.4, max_pace=1.5)
    assert unbounded < 0.9 * at_skill_pace  # without the bound it would have run at theirs
    slow, at_skill_pace = completion_s(0.8)
    assert slow > 1.1 * at_skill_pace  # a slow operator's completion is slower than the skill


def test_the_completion_blends_the_operators_offset_out_unless_told_to_carry_it():
    t, x = holding(*perform(SKILLS["skill-1"], np.random.default_rng(6)))
    x = x + np.deg2rad(4.0)  # this operator's hand sits 4° more flexed than the demonstrators'
    end = MODELS["skill-1"].trajectory_for(0.19)[-1]
    carried = feed(assistant(carry_offset=True), t, x)
    blended = feed(assistant(), t, x)
    for steps in (carried, blended):
        assert EventKind.COMPLETED in kinds(steps)
    assert abs(np.mean(carried[-1].command - end) - np.deg2rad(4.0)) < np.deg2rad(1.0)
    assert np.sqrt(np.mean((blended[-1].command - end) ** 2)) < np.deg2rad(1.0)


def test_a_cancel_hands_the_hand_back_at_the_next_sample():
    t, x = perform(SKILLS["skill-2"], np.random.default_rng(3))
    steps = feed(assistant(), t, x, cancel_at_s=1.4)
    vetoed = next(i for i, s in enumerate(steps) if EventKind.VETOED in [e.kind for e in s.events])
    assert 1.4 <= t[vetoed] <= 1.4 + 0.011  # one glove period at most, far inside 50 ms
    np.testing.assert_array_equal(steps[vetoed].command, x[vetoed])
    assert steps[vetoed].mode is Mode.WATCHING
    assert EventKind.ANNOUNCED not in [e.kind for s in steps[vetoed:] for e in s.events]  # not offered again


def test_an_operator_who_leaves_the_skill_takes_over_within_50_ms():
    t, x = perform(SKILLS["skill-0"], np.random.default_rng(4))
    a = assistant()
    steps = feed(a, t[:150], x[:150])
    assert a.mode is Mode.COMPLETING
    # The operator opens the hand at once (a step far from every posture of the skill).
    away = x[149] + np.deg2rad(40.0)
    later = feed(a, t[150:], np.tile(away, (len(t) - 150, 1)))
    k = next(i for i, s in enumerate(later) if s.mode is not Mode.COMPLETING)
    assert t[150 + k] - t[150] <= 0.05
    np.testing.assert_array_equal(later[k].command, away)
    assert steps  # the announcement came before the step


def test_an_unknown_motion_switches_to_learning_and_is_recognised_once_learned():
    new = keyframes(777)
    rng = np.random.default_rng(5)
    a = assistant()
    t, x = perform(new, rng)
    steps = feed(a, t, x)
    learning = next(e for s in steps for e in s.events if e.kind is EventKind.LEARNING)
    assert learning.t_s < 0.6 * t[-1]
    motion = a.end_demonstration()
    assert motion is not None and motion.n_demos == 1
    a.learn(learned_name(a.recogniser.names), motion)
    a.start_demonstration()
    t, x = perform(new, rng, speed=0.8, hand_length_m=0.21)
    steps = feed(a, t, x)
    announced = next(e for s in steps for e in s.events if e.kind is EventKind.ANNOUNCED)
    assert announced.skill == "learned-1"


def test_with_no_skill_the_assistant_learns_from_the_start():
    a = assistant(models={})
    assert a.mode is Mode.LEARNING and a.events[-1].kind is EventKind.LEARNING
    t, x = perform(SKILLS["skill-0"], np.random.default_rng(6))
    feed(a, t, x)
    assert a.end_demonstration() is not None


def test_a_nan_sample_or_a_gap_pauses_and_the_next_good_sample_resumes():
    a = assistant()
    t, x = perform(SKILLS["skill-3"], np.random.default_rng(7))
    feed(a, t[:50], x[:50])
    paused = a.step(float(t[50]), np.full(N_FEATURES, np.nan))
    assert paused.mode is Mode.PAUSED and paused.events[0].kind is EventKind.PAUSED
    assert "not finite" in paused.events[0].detail
    np.testing.assert_array_equal(paused.command, x[49])  # the hand holds its last command
    resumed = a.step(float(t[51]), x[51])
    assert resumed.mode is not Mode.PAUSED and resumed.events[0].kind is EventKind.RESUMED
    gap = a.step(float(t[51]) + 0.5, x[52])  # half a second without samples
    assert [e.kind for e in gap.events][:2] == [EventKind.PAUSED, EventKind.RESUMED]
    assert "no glove sample for 0.50 s" in gap.events[0].detail


def test_thresholds_out_of_range_are_refused():
    with pytest.raises(ConfigError, match="announce_p"):
        AssistantConfig(announce_p=1.2)
    with pytest.raises(ConfigError, match="blend_s"):
        AssistantConfig(blend_s=-1.0)
    with pytest.raises(ConfigError, match="min_pace and max_pace"):
        AssistantConfig(min_pace=1.2, max_pace=1.0)


def test_learned_names_skip_those_taken():
    assert learned_name([]) == "learned-1"
    assert learned_name(["learned-1", "learned-2", "pen"]) == "learned-3"


# ------------------------------------------------------------------ the motion model


def test_the_consensus_removes_a_pause_that_only_one_demonstration_made():
    frames = keyframes(300)
    rng = np.random.default_rng(8)
    plain = [resample(*perform(frames, rng, noise_rad=0.0)) for _ in range(3)]
    paused = resample(*perform(frames, rng, pause_at_s=0.8, pause_s=0.5, noise_rad=0.0))
    aligned = consensus(np.stack([paused, *plain]))
    raw_spread = np.abs(paused - plain[0]).max()
    assert np.abs(aligned[0] - aligned[1]).max() < 0.3 * raw_spread
    # The consensus timing is the plain ones' (3 of 4), not the paused one's.
    assert np.abs(aligned.mean(axis=0) - plain[0]).max() < np.abs(aligned.mean(axis=0) - paused).max()


def test_the_hand_length_line_predicts_a_hand_between_the_demonstrators():
    frames = keyframes(301)
    model = trained(frames, seed=9, users=5)
    t, x = perform(frames, np.random.default_rng(10), hand_length_m=0.175, noise_rad=0.0)
    mine = resample(t, x)
    fitted = model.trajectory_for(0.175)
    rms = lambda a: float(np.sqrt(np.mean(a**2)))  # noqa: E731
    assert rms(fitted - mine) < 0.7 * rms(model.mean - mine)


def test_a_model_round_trips_through_its_arrays_and_refuses_damaged_ones():
    model = MODELS["skill-0"]
    back = MotionModel.from_arrays(model.to_arrays())
    np.testing.assert_array_equal(back.mean, model.mean)
    np.testing.assert_array_equal(back.var, model.var)
    arrays = model.to_arrays()
    del arrays["durations_s"]
    with pytest.raises(StoreError, match="lacks durations_s"):
        MotionModel.from_arrays(arrays, where="x@1")
    with pytest.raises(ConfigError, match="at least 10 finite samples"):
        motion_from_stream(np.arange(5.0), np.zeros((5, N_FEATURES)), hand_length_m=0.19)
    with pytest.raises(ConfigError, match="knots"):
        model.merged(MotionModel(model.demos[:, ::2], model.hand_length_m, model.durations_s))
