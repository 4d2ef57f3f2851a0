"""The assistant in the world: an unknown skill learned, stored, then recognised and completed; pauses."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dexskill.core.errors import DeviceError
from dexskill.devices.glove import GloveSample, GloveSource
from dexskill.skills.assist_eval import SHOWN_STATES, _shown_demonstration
from dexskill.skills.assist_session import (
    PausingSource,
    SessionLog,
    _WaitForCompletion,
    learn_demonstration,
    run_assisted,
)
from dexskill.skills.assistant import Assistant, AssistantConfig, EventKind, Mode
from dexskill.skills.model import Skill
from dexskill.skills.motion_model import features
from dexskill.skills.operators import EmulatedOperator, Variability
from dexskill.skills.recognise import Recogniser
from dexskill.skills.repertoire import repertoire
from dexskill.skills.skill_motions import load_motions
from dexskill.skills.starter import emulated_user, score_phases
from dexskill.skills.store import SkillStore
from tests.skills.motion_streams import keyframes, perform, trained


@pytest.fixture(scope="module")
def operator() -> EmulatedOperator:
    return EmulatedOperator.make(emulated_user(1, seed=41, users=3), np.random.default_rng(1))


def test_an_unknown_grasp_is_learned_into_the_store_then_recognised_and_completed(
    tmp_path: Path, operator: EmulatedOperator
) -> None:
    script = repertoire()["grasp-and-lift"]
    spec = script.object_spec()
    rec = tmp_path / "world.h5"
    with SkillStore(tmp_path / "skills.sqlite") as store:
        assistant = Assistant(
            Recogniser({}, hand_length_m=operator.hand_length_m), hand_length_m=operator.hand_length_m
        )
        first = run_assisted(assistant, operator, operator.task(script), spec, path=rec, episode="first")
        assert assistant.mode is Mode.LEARNING and first.first(EventKind.ANNOUNCED) is None
        motion = assistant.end_demonstration()
        assert motion is not None
        learned = learn_demonstration(assistant, store, first, motion)
        assert learned.name == "learned-1"
        assert list(load_motions(store)) == ["learned-1"]  # stored with its motion
        assert assistant.recogniser.names == ("learned-1",)
        stored = store.get("learned-1")
        skill = Skill.from_parts(stored.meta, stored.arrays, name="learned-1")
        v = Variability(speed=1.2, amplitude=1.02)
        second = run_assisted(assistant, operator, operator.task(script, v), spec, path=rec, episode="second")
    announced = second.first(EventKind.ANNOUNCED)
    assert announced is not None and announced.skill == "learned-1"
    assert announced.t_s < 0.6 * operator.task(script, v).motion.duration_s
    assert second.first(EventKind.COMPLETED) is not None and not second.result.object_dropped
    mm, deg = second.error_to(skill)
    assert mm < 5.0 and deg < 5.0
    # The completion drove the hand: the commands differ from the operator's own samples.
    log = second.log
    completing = np.array(log.mode) == list(Mode).index(Mode.COMPLETING)
    assert completing.sum() > 50
    drive = np.array(log.command)[completing] - np.array(log.operator)[completing]
    assert np.abs(drive).max() > np.deg2rad(0.5)
    # The session log holds every sample, posteriors that sum to one.
    out = SessionLog()
    out.add(second.episode, second.log, second.events, {"script": "grasp-and-lift"})
    path = out.write(tmp_path / "session.h5")
    with h5py.File(path, "r") as f:
        group = f["second"]
        assert len(group["t_s"]) == len(log.t_s) == group["posterior"].shape[0]
        np.testing.assert_allclose(np.asarray(group["posterior"]).sum(axis=1), 1.0, atol=1e-9)
        assert "announced" in group.attrs["events"]


class _Flaky(GloveSource):
    """A glove that sends a bad sample now and then: a NaN frame the parser refuses."""

    def __init__(self, inner: GloveSource, bad_every: int) -> None:
        self.inner, self.bad_every, self.k = inner, bad_every, 0

    def read(self) -> GloveSample | None:
        self.k += 1
        if self.k % self.bad_every == 0:
            raise DeviceError("glove sample at t = ? s: non-finite sensor angles index_psi1")
        return self.inner.read()


def test_bad_samples_pause_the_assistant_and_the_run_goes_on(operator: EmulatedOperator) -> None:
    script = repertoire()["press"]
    glove = operator.glove(operator.task(script).motion, np.random.default_rng(2))
    assistant = Assistant(Recogniser({}, hand_length_m=0.19), hand_length_m=0.19)
    flaky = _Flaky(glove, 40)
    source = PausingSource(flaky, assistant.pause)
    samples = 0
    while (sample := source.read()) is not None:
        samples += 1
        theta = operator.calibration.apply(sample)
        step = assistant.step(sample.t_s, features(theta, float(sample.psi_rad[5])))
        assert step.mode is Mode.LEARNING  # every good sample resumes at once
    kinds = [e.kind for e in assistant.events]
    bad = flaky.k // 40
    assert bad >= 5 and kinds.count(EventKind.PAUSED) == kinds.count(EventKind.RESUMED) == bad
    assert samples == round(operator.task(script).motion.duration_s * 100) + 1  # no good sample lost
    always_bad = PausingSource(_Flaky(glove, 1), assistant.pause, give_up_after=5)
    with pytest.raises(DeviceError, match="5 bad glove samples in a row"):
        always_bad.read()


class _Clock(GloveSource):
    """A glove at 100 Hz for ``duration_s`` (its angles do not matter here)."""

    def __init__(self, duration_s: float) -> None:
        self.t = np.arange(0.0, duration_s + 1e-9, 0.01)
        self.k = 0

    def read(self) -> GloveSample | None:
        if self.k >= len(self.t):
            return None
        self.k += 1
        return GloveSample(float(self.t[self.k - 1]), np.zeros(10))


def test_the_operator_waits_for_a_completion_slower_than_they_were() -> None:
    frames = keyframes(201)
    models = {"skill": trained(frames, seed=1), "other": trained(keyframes(202), seed=2)}
    t, x = perform(frames, np.random.default_rng(5), speed=1.4)  # faster than the skill was shown
    for complete in (True, False):
        assistant = Assistant(
            Recogniser(models, hand_length_m=0.19),
            hand_length_m=0.19,
            config=AssistantConfig(complete=complete),
        )
        source = _WaitForCompletion(_Clock(8.0), assistant, end_s=float(t[-1]), settle_s=0.5)
        last = 0.0
        while (sample := source.read()) is not None:
            last = sample.t_s
            assistant.step(sample.t_s, x[min(round(100 * sample.t_s), len(x) - 1)])
        done = next((e for e in assistant.events if e.kind is EventKind.COMPLETED), None)
        if complete:
            assert done is not None and done.t_s > t[-1] + 0.2  # it was still under way at the end
            assert done.t_s + 0.5 - 0.011 <= last <= done.t_s + 0.5 + 0.011  # then 0.5 s to settle
        else:
            assert done is None and t[-1] <= last <= t[-1] + 0.011  # nothing to wait for


def test_training_stores_a_demonstration_that_shows_the_script_not_one_that_slipped(tmp_path: Path) -> None:
    # Two of seed 12's six training operators: the first one's roller slips under the fingers.
    trainers = [
        EmulatedOperator.make(emulated_user(i, seed=12, users=6), np.random.default_rng([12, i, 7]))
        for i in (0, 1)
    ]
    script = repertoire()["rotate-cw"]
    j = list(repertoire()).index("rotate-cw")
    rec = tmp_path / "train.h5"

    def turned_deg(skill: Skill) -> float:
        return float(np.degrees(Rotation.from_quat(skill.object_quat[-1], scalar_first=True).magnitude()))

    only_first = _shown_demonstration("rotate-cw", script, trainers[:1], seed=12, index=j, recording=rec)
    chosen = _shown_demonstration("rotate-cw", script, trainers, seed=12, index=j, recording=rec)
    assert not isinstance(only_first, str) and not isinstance(chosen, str)
    first_skill, (k, skill, _) = only_first[1], chosen
    assert turned_deg(first_skill) < 3.0  # the slipped roll, kept only when it is all there is
    assert k == 1 and turned_deg(skill) > 10.0
    first, second = (
        score_phases(s, script.expected(t.hand)) for s, t in zip((first_skill, skill), trainers, strict=True)
    )
    assert first.state_matches < SHOWN_STATES * first.contact_phases  # it did not show the script
    assert second.state_matches > first.state_matches  # the closer of the two to the script is kept
