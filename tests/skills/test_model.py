"""The skill value: its parts round trip, evaluation between samples, resampling."""

from __future__ import annotations

import numpy as np
import pytest

from dexskill.core.errors import ConfigError, StoreError
from dexskill.skills.extract import extract_demonstration
from dexskill.skills.model import ContactState, Skill
from tests.skills.synthetic import pen_demo, turning_cylinder_demo


@pytest.fixture(scope="module")
def pen_skill() -> Skill:
    return extract_demonstration(pen_demo(), name="pen")


@pytest.fixture(scope="module")
def turning_skill() -> Skill:
    return extract_demonstration(turning_cylinder_demo("fixed"), name="turn")


def test_parts_round_trip(pen_skill: Skill) -> None:
    meta, arrays = pen_skill.to_parts()
    back = Skill.from_parts(meta, arrays, name="pen")
    meta2, arrays2 = back.to_parts()
    assert meta2 == meta
    assert arrays2.keys() == arrays.keys()
    for key, value in arrays.items():
        assert arrays2[key].dtype == value.dtype
        assert np.array_equal(arrays2[key], value, equal_nan=True), key
    assert [(p.t0_s, p.t1_s) for p in back.phases] == [(p.t0_s, p.t1_s) for p in pen_skill.phases]
    # What the parts leave out is rebuilt as it was.
    assert "tangents_obj" not in arrays and "slip_obj" not in arrays and "active" not in arrays
    assert np.array_equal(back.active, pen_skill.active)
    assert np.allclose(back.tangents_obj, pen_skill.tangents_obj, equal_nan=True)
    assert np.array_equal(back.slip_obj, pen_skill.slip_obj, equal_nan=True)


def test_parts_of_another_format_or_damaged_are_refused(pen_skill: Skill) -> None:
    meta, arrays = pen_skill.to_parts()
    with pytest.raises(StoreError, match="skill format"):
        Skill.from_parts({**meta, "format": 99}, arrays)
    broken = dict(arrays)
    del broken["c"]
    with pytest.raises(StoreError, match="malformed"):
        Skill.from_parts(meta, broken, name="pen")


def test_at_samples_gives_the_arrays(pen_skill: Skill) -> None:
    for i in (0, 37, 150, len(pen_skill.t_s) - 1):
        instant = pen_skill.at(float(pen_skill.t_s[i]))
        idx = [pc.index for pc in instant.phase.contacts]
        assert np.allclose(instant.points_obj, pen_skill.points_obj[i, idx], atol=1e-12)
        assert np.allclose(instant.c, pen_skill.c[i, idx], atol=1e-12)
        assert np.allclose(instant.object_pos_m, pen_skill.object_pos_m[i], atol=1e-12)


def test_at_between_samples_follows_the_object_spline(turning_skill: Skill) -> None:
    # The cylinder turns at 0.5 rad/s about z: the spline must give the angle between samples.
    for t in (0.123, 0.777, 1.505):
        q = turning_skill.at(t).object_quat
        angle = 2 * np.arctan2(q[3], q[0])
        assert angle == pytest.approx(0.5 * t, abs=1e-4)
    v = turning_skill.object_velocity(np.array([0.5, 1.0]))
    assert np.allclose(v[:, 5], 0.5, atol=1e-3)
    with pytest.raises(ConfigError, match="skill time"):
        turning_skill.at(turning_skill.duration_s + 1.0)


def test_resample_keeps_phases_and_balances_forces(pen_skill: Skill) -> None:
    fine = pen_skill.resample(0.005)
    assert fine.t_s[1] == pytest.approx(0.005)
    assert fine.t_s[-1] == pytest.approx(pen_skill.duration_s)
    assert fine.phases == pen_skill.phases
    assert fine.state_codes[fine.t_s.searchsorted(0.5)][0] == ContactState.SLIDING.code
    residuals = []
    for i in range(0, len(fine.t_s), 11):
        W = fine.wrench_matrix(i)
        c = fine.c[i][fine.active[i]].reshape(-1)
        residuals.append(np.max(np.abs(W @ c + fine.wrench_obj[i])))
    assert max(residuals) < 1e-6
    # The coarse skill's samples reappear on the fine grid.
    assert np.allclose(fine.c[::2, :, 0], pen_skill.c[:, :, 0], atol=1e-6, equal_nan=True)
    with pytest.raises(ConfigError, match="resample dt_s"):
        pen_skill.resample(0.0)


def test_summary_says_what_the_skill_does(pen_skill: Skill) -> None:
    summary = pen_skill.summary()
    assert summary["duration_s"] == pytest.approx(4.5, abs=0.01)
    assert [len(p["contacts"]) for p in summary["phases"]] == [4] * 5
    assert summary["phases"][0]["contacts"][0]["state"] == "sliding"
    assert summary["object_path_length_m"] == pytest.approx(0.0, abs=1e-12)
    assert 0 < summary["total_normal_n"]["min"] <= summary["total_normal_n"]["max"]


def test_grip_transform_is_w_pseudo_inverse_and_null_space(pen_skill: Skill) -> None:
    W = pen_skill.wrench_matrix(100)
    G = pen_skill.grip_transform(100)
    assert G.shape == (12, 12)
    assert np.allclose(G[:6] @ W.T, np.eye(6), atol=1e-9)
    assert np.allclose(W @ G[6:].T, 0.0, atol=1e-9)
