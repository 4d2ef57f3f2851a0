"""The completion's grip: fingers short of the skill's force close until the object pushes back with it."""

from __future__ import annotations

import numpy as np
import pytest

from dexskill.core.errors import ConfigError
from dexskill.skills.assist_grip import FINGERS, GripKeeper, GripSchedule, rolls
from dexskill.skills.assistant import Assistant, AssistantConfig, Mode
from dexskill.skills.extract import extract_demonstration
from dexskill.skills.motion_model import N_FEATURES
from dexskill.skills.recognise import Recogniser
from tests.skills.motion_streams import keyframes, perform, trained
from tests.skills.synthetic import pen_demo, turning_cylinder_demo

STIFFNESS_N_PER_RAD = 75.0
"""The spring object's stiffness against a finger closing past its surface (a fingertip's in the world)."""

GAP_RAD = np.deg2rad(5.0)
"""How far past the skill's posture the spring object's surface lies: the replayed posture stops short."""


def schedule(touch_from: float, force_n: tuple[float, float, float, float]) -> GripSchedule:
    """Every finger with a force touches from ``touch_from`` to the end."""
    phase = np.linspace(0.0, 1.0, 101)
    force = np.array(force_n)
    touching = (phase[:, None] >= touch_from) & (force[None, :] > 0)
    return GripSchedule(phase, touching, np.where(touching, force[None, :], 0.0))


def closing_trajectory() -> np.ndarray:
    """Every feature closes from 0 to 60° over the skill; the thumb's row closes the other way round."""
    knots = np.linspace(0.0, 1.0, 50)[:, None]
    trajectory = np.deg2rad(60.0) * knots * np.ones((1, N_FEATURES))
    trajectory[:, 6:9] *= np.array([-1.0, 0.5, 0.5])
    return trajectory


def spring_forces(keeper: GripKeeper) -> np.ndarray:
    """The force of each finger on a spring object lying GAP_RAD past the skill's posture, rows' closures."""
    closure = keeper.closure_rad[[0, 1, 1, 2]]
    return STIFFNESS_N_PER_RAD * np.maximum(0.0, closure - GAP_RAD)


def keeper(force_n: tuple[float, float, float, float], max_deg: float = 30.0) -> GripKeeper:
    """A keeper for a skill whose fingers with a force touch from phase 0.4 on."""
    return GripKeeper(schedule(0.4, force_n), closing_trajectory(), np.deg2rad(8.0), np.deg2rad(max_deg))


def run(keeper: GripKeeper, phase: float, seconds: float, forces=spring_forces) -> np.ndarray:
    base = closing_trajectory()[round(phase * 49)]
    out = base
    for _ in range(round(seconds * 100)):
        out = keeper.command(base, phase, forces(keeper), 0.01)
    return out - base


def test_a_finger_short_of_its_force_closes_along_its_closing_until_the_object_pushes_back_with_it():
    k = keeper((10.0, 0.0, 0.0, 6.0))
    moved = run(k, 0.8, 2.0)
    forces = spring_forces(k)
    assert forces[0] == pytest.approx(10.0, abs=0.05) and forces[3] == pytest.approx(6.0, abs=0.05)
    # Only the touching rows moved, each along the way it closed in, never past the skill's posture.
    assert np.allclose(moved[3:6], 0.0)
    index_way = closing_trajectory()[20, 0:3] - closing_trajectory()[0, 0:3]
    thumb_way = closing_trajectory()[20, 6:9] - closing_trajectory()[0, 6:9]
    for part, way in ((moved[0:3], index_way), (moved[6:9], thumb_way)):
        cosine = np.dot(part, way) / (np.linalg.norm(part) * np.linalg.norm(way))
        assert cosine == pytest.approx(1.0, abs=1e-9)


def test_a_finger_already_pressing_harder_keeps_the_skills_posture():
    moved = run(keeper((10.0, 0.0, 0.0, 0.0)), 0.8, 1.0, forces=lambda _k: np.array([25.0, 0.0, 0.0, 0.0]))
    assert np.allclose(moved, 0.0)


def test_an_absent_object_closes_the_finger_no_further_than_the_limit():
    k = keeper((10.0, 0.0, 0.0, 0.0), max_deg=12.0)
    moved = run(k, 0.8, 3.0, forces=lambda _k: np.zeros(4))
    assert k.closure_rad[0] == pytest.approx(np.deg2rad(12.0))
    assert np.linalg.norm(moved[0:3]) == pytest.approx(np.deg2rad(12.0))


def test_where_the_skill_lets_go_the_finger_opens_back_with_the_release_time_constant():
    k = keeper((10.0, 0.0, 0.0, 0.0))
    run(k, 0.8, 2.0)
    held = k.closure_rad[0]
    run(k, 0.2, 0.3)  # before the touch: nothing to keep
    assert k.closure_rad[0] == pytest.approx(held * np.exp(-0.3 / k.release_s), rel=1e-9)


def test_a_target_needs_the_touch_on_both_sides_of_the_phase():
    s = schedule(0.5, (10.0, 0.0, 0.0, 4.0))
    assert np.all(s.targets(0.51, 0.03) == 0.0)  # 0.48 and 0.49 do not touch yet
    assert np.allclose(s.targets(0.54, 0.03), [10.0, 0.0, 0.0, 4.0])


def test_a_skills_schedule_takes_its_intensities_and_a_default_where_statics_left_none():
    pen = extract_demonstration(pen_demo())
    grip = GripSchedule.from_skill(pen, default_force_n=99.0, min_force_n=0.5)
    assert grip.touching.all()
    normal = pen.c[:, :, 0]
    for k, contact in enumerate(pen.contacts):
        assert np.allclose(grip.force_n[:, FINGERS.index(contact.finger)], np.maximum(normal[:, k], 0.5))
    roll = extract_demonstration(turning_cylinder_demo("rolling"))
    assert not np.isfinite(roll.c[..., 0]).any()  # a supported cylinder: statics leaves the forces open
    grip = GripSchedule.from_skill(roll, default_force_n=7.0)
    used = [FINGERS.index(c.finger) for c in roll.contacts]
    assert np.all(grip.force_n[:, used] == 7.0) and not grip.touching[:, [1, 2]].any()
    assert grip.phase[0] == 0.0 and grip.phase[-1] == pytest.approx(1.0)


def test_a_keeper_refuses_a_trajectory_of_the_wrong_shape():
    with pytest.raises(ConfigError, match="trajectory"):
        GripKeeper(schedule(0.4, (1.0, 0.0, 0.0, 0.0)), np.zeros((10, 3)), 0.1, 0.5)


def test_the_assistant_keeps_the_grip_only_while_completing_and_only_with_good_forces():
    skills = {f"skill-{k}": keyframes(200 + k) for k in range(3)}
    models = {name: trained(frames, seed=k) for k, (name, frames) in enumerate(skills.items())}
    grips = {name: schedule(0.3, (10.0, 10.0, 10.0, 10.0)) for name in models}
    t, x = perform(skills["skill-1"], np.random.default_rng(2), speed=1.1)

    def commands(forces: np.ndarray | None, grip: bool = True) -> tuple[np.ndarray, list[Mode]]:
        a = Assistant(
            Recogniser(models, hand_length_m=0.19),
            hand_length_m=0.19,
            config=AssistantConfig(grip=grip),
            grips=grips,
        )
        steps = [a.step(float(ti), xi, forces) for ti, xi in zip(t, x, strict=True)]
        return np.array([s.command for s in steps]), [s.mode for s in steps]

    plain, modes = commands(None)
    completing = np.array([m is Mode.COMPLETING for m in modes])
    assert completing.any()
    squeezed, _ = commands(np.zeros(4))  # nothing felt: every finger short of its 10 N
    assert np.allclose(squeezed[~completing], plain[~completing])
    assert np.abs(squeezed[completing] - plain[completing]).max() > np.deg2rad(5.0)
    for bad in (np.full(4, np.nan), np.zeros(3)):
        assert np.allclose(commands(bad)[0], plain)  # a bad reading: the posture alone
    assert np.allclose(commands(np.zeros(4), grip=False)[0], plain)


def test_grip_settings_out_of_range_are_refused():
    for name in ("grip_force_n", "grip_gain", "grip_max_rad"):
        with pytest.raises(ConfigError, match=name):
            AssistantConfig(**{name: -1.0})


def test_only_a_skill_that_rolls_its_object_gets_a_grip():
    assert rolls(extract_demonstration(turning_cylinder_demo("rolling")))
    assert not rolls(extract_demonstration(turning_cylinder_demo("sliding")))
    assert not rolls(extract_demonstration(pen_demo()))  # held fixed, then slid: the postures carry it
