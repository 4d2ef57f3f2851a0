"""Extraction against demonstrations whose contacts, states and forces are known."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dexskill.core.errors import ConfigError
from dexskill.experiments.pen import PenScenario, solve_pen
from dexskill.skills.extract import ExtractionSettings, extract_demonstration
from dexskill.skills.model import ContactState, Role
from tests.skills.synthetic import pen_demo, shaken_box_demo, turning_cylinder_demo

PEN = PenScenario()


def _forces(c: np.ndarray, normals: np.ndarray, t1: np.ndarray, t2: np.ndarray) -> np.ndarray:
    """Contact force vectors from intensities, whatever tangents each side used."""
    return c[..., 0:1] * normals + c[..., 1:2] * t1 + c[..., 2:3] * t2


@pytest.fixture(scope="module")
def pen_skill():
    return extract_demonstration(pen_demo(PEN))


@pytest.fixture(scope="module")
def pen_reference():
    return solve_pen(PEN, dt_s=0.01)


def test_pen_phases_follow_the_sliding_schedule(pen_skill) -> None:
    switch = PEN.t_switch_s
    assert len(pen_skill.phases) == 5
    for i, phase in enumerate(pen_skill.phases):
        assert phase.t0_s == pytest.approx(switch[i], abs=0.05)
        states = [phase.state_of(j) for j in range(4)]
        expected = [ContactState.SLIDING if j == i else ContactState.FIXED for j in range(4)]
        assert states == expected, f"phase {i}"
    # The slip of a sliding finger: the pen moves +x relative to a finger sliding towards −x.
    for phase in pen_skill.phases[:4]:
        sliding = [pc for pc in phase.contacts if pc.state is ContactState.SLIDING]
        assert len(sliding) == 1
        assert sliding[0].slip_obj @ PEN.slip() == pytest.approx(1.0, abs=1e-3)


def test_pen_intensities_match_the_analytic_pen(pen_skill, pen_reference) -> None:
    tr = pen_reference.trajectory
    assert np.allclose(tr.t_s, pen_skill.t_s)
    c_ref = tr.c.reshape(-1, 4, 3)
    away = np.min(np.abs(tr.t_s[:, None] - np.array(PEN.t_switch_s)[None]), axis=1) > 0.015
    assert away.sum() > 400
    # The normal intensities are the optimum's unique part: compare them everywhere.
    assert np.max(np.abs(pen_skill.c[away, :, 0] - c_ref[away, :, 0])) < 0.02
    # The sliding finger's friction is fixed too (kinetic, against the slip); the fixed fingers'
    # tangential split is not (any internal tangential force between them is optimal).
    f_ref = _forces(c_ref, PEN.normals()[None], np.array([1.0, 0, 0]), np.array([0, 0, 1.0]))
    t1, t2 = pen_skill.tangents_obj[:, :, 0], pen_skill.tangents_obj[:, :, 1]
    f_skill = _forces(pen_skill.c, pen_skill.normals_obj, t1, t2)
    for i in np.flatnonzero(away):
        finger = PEN.sliding_finger(float(tr.t_s[i]))
        if finger is not None:
            assert np.max(np.abs(f_skill[i, finger - 1] - f_ref[i, finger - 1])) < 0.02
    assert np.allclose(f_skill[away].sum(axis=1), f_ref[away].sum(axis=1), atol=1e-6)


def test_pen_intensities_balance_the_weight_inside_the_friction_cones(pen_skill) -> None:
    # W built by the skill itself (not the grasp core's batch builder) must balance c.
    for i in range(0, len(pen_skill.t_s), 7):
        W = pen_skill.wrench_matrix(i)
        c = pen_skill.c[i][pen_skill.active[i]].reshape(-1)
        assert np.max(np.abs(W @ c + pen_skill.wrench_obj[i])) < 1e-6
        phase = pen_skill.phase_at(float(pen_skill.t_s[i]))
        for pc in phase.contacts:
            cn, ct = pen_skill.c[i, pc.index, 0], pen_skill.c[i, pc.index, 1:]
            assert cn >= pen_skill.f0_n - 1e-9
            # LP: the paper's friction box |c_t,k| <= mu c_n; sliding on its edge against the slip.
            assert np.all(np.abs(ct) <= PEN.mu * cn + 1e-9)
            if pc.state is ContactState.SLIDING:
                tangential = (
                    ct[0] * pen_skill.tangents_obj[i, pc.index, 0]
                    + ct[1] * pen_skill.tangents_obj[i, pc.index, 1]
                )
                assert tangential @ pc.slip_obj < 0


def test_extraction_does_not_depend_on_where_the_pen_is(pen_skill) -> None:
    R = Rotation.from_rotvec([0.4, -1.1, 0.7]).as_matrix()
    moved = extract_demonstration(pen_demo(PEN, R_world_pen=R, x_world_pen=np.array([0.1, -0.2, 0.05])))
    assert [p.t0_s for p in moved.phases] == pytest.approx([p.t0_s for p in pen_skill.phases], abs=1e-9)
    assert np.allclose(moved.points_obj, pen_skill.points_obj, atol=1e-9, equal_nan=True)
    assert np.allclose(moved.c[:, :, 0], pen_skill.c[:, :, 0], atol=1e-6, equal_nan=True)


def test_noisy_pen_keeps_its_phases() -> None:
    noisy = extract_demonstration(pen_demo(PEN, noise_m=1e-4, rng=np.random.default_rng(3)))
    assert len(noisy.phases) == 5
    for phase, t0 in zip(noisy.phases, PEN.t_switch_s, strict=True):
        assert phase.t0_s == pytest.approx(t0, abs=0.05)


@pytest.mark.parametrize(
    ("mode", "first", "second"),
    [
        ("rolling", ContactState.ROLLING, ContactState.SLIDING),
        ("sliding", ContactState.SLIDING, ContactState.SLIDING),
        ("fixed", ContactState.FIXED, ContactState.FIXED),
    ],
)
def test_contact_states_come_from_the_material_points(mode, first, second) -> None:
    skill = extract_demonstration(turning_cylinder_demo(mode))
    assert len(skill.phases) == 1
    assert skill.phases[0].state_of(0) is first
    assert skill.phases[0].state_of(1) is second
    assert skill.contacts[1].role is Role.THUMB
    assert skill.contacts[0].role is Role.OPPOSING
    assert skill.summary()["object_rotation_deg"] == pytest.approx(
        np.degrees(0.5 * skill.duration_s), rel=0.02
    )


def test_sliding_slip_is_the_surface_velocity_under_the_finger() -> None:
    skill = extract_demonstration(turning_cylinder_demo("sliding"))
    slip = skill.phases[0].contacts[0].slip_obj
    # The finger at +x stands still; the surface under it turns about +z, so it moves +y
    # in the world, and in the object frame along the contact's tangent (−sin θ, cos θ) on average.
    assert slip is not None
    assert abs(slip[2]) < 1e-6 and np.linalg.norm(slip) == pytest.approx(1.0)


def test_inertial_wrench_of_a_shaken_box() -> None:
    skill = extract_demonstration(shaken_box_demo())
    t = skill.t_s
    accel = -0.02 * (2 * np.pi) ** 2 * np.sin(2 * np.pi * t)
    inner = slice(10, -10)
    assert np.max(np.abs(skill.wrench_obj[inner, 0] + 0.2 * accel[inner])) < 5e-3
    assert np.allclose(skill.wrench_obj[:, 2], -0.2 * 9.81, atol=1e-6)
    assert skill.summary()["object_path_length_m"] == pytest.approx(4 * 2 * 0.02, rel=0.02)


def test_too_short_and_bad_settings_are_refused() -> None:
    demo = pen_demo(PenScenario(duration_s=0.005, t_switch_s=(0.0, 0.001, 0.002, 0.003, 0.004)))
    with pytest.raises(ConfigError, match="shorter than one skill sample"):
        extract_demonstration(demo, settings=ExtractionSettings(dt_s=0.01))
    with pytest.raises(ConfigError, match="slide_off_m_s"):
        ExtractionSettings(slide_on_m_s=0.001, slide_off_m_s=0.002)
    with pytest.raises(ConfigError, match="touch_off_n"):
        ExtractionSettings(touch_on_n=0.01, touch_off_n=0.05)


def test_hysteresis_agrees_with_a_sample_by_sample_switch() -> None:
    from dexskill.skills.signals import hysteresis

    rng = np.random.default_rng(7)
    signal = rng.uniform(0.0, 1.0, (400, 3))
    for on, off in ((0.7, 0.3), (0.5, 0.5), (0.9, 0.1)):
        state = np.zeros(signal.shape, dtype=bool)
        current = np.zeros(3, dtype=bool)
        for i, row in enumerate(signal):
            current = np.where(current, row >= off, row > on)
            state[i] = current
        assert np.array_equal(hysteresis(signal, on, off), state)


def test_speed_thresholds_rise_above_a_contacts_own_jitter() -> None:
    # 0.2 mm of jitter per 3-ms sample puts about 2 mm/s of noise on the smoothed speeds, near
    # the default thresholds; the noise floor measured from the positions keeps it out.
    noisy = extract_demonstration(pen_demo(PEN, noise_m=2e-4, rng=np.random.default_rng(3)))
    assert len(noisy.phases) == 5
    plain = extract_demonstration(
        pen_demo(PEN, noise_m=2e-4, rng=np.random.default_rng(3)),
        settings=ExtractionSettings(noise_factor=0.0),
    )
    assert len(plain.phases) > 5


def test_a_creep_shorter_than_the_least_travel_is_no_slide() -> None:
    # Finger 1 slips 0.56 mm in 70 ms (8 mm/s, above the speed thresholds), then finger 2 slides.
    creep = PenScenario(alpha_m_s=(0.008, 0.01, 0.01, 0.01), t_switch_s=(0.5, 0.57, 2.0, 3.0, 4.0))
    skill = extract_demonstration(pen_demo(creep))
    assert all(phase.state_of(0) is ContactState.FIXED for phase in skill.phases)
    loose = extract_demonstration(
        pen_demo(creep), settings=ExtractionSettings(min_travel_m=0.0, min_run_s=0.03, merge_s=0.03)
    )
    assert any(phase.state_of(0) is ContactState.SLIDING for phase in loose.phases)


def test_the_fingers_of_one_roll_coming_to_rest_apart_make_one_boundary() -> None:
    # rotate-cw by user 7 of 20: the index stops rolling at 2.33 s, middle and ring (driven
    # together by the glove's "others") at 2.44 s, 110 ms later, the thumb's slide with the index.
    # At the default settings that is one boundary, between the two; a hold of 0.35 s is not merged.
    from dexskill.skills.signals import merge_close_transitions

    s = ExtractionSettings()
    window = round(s.merge_s / s.dt_s)
    fixed, rolling, sliding = (c.code for c in ContactState)
    states = np.full((300, 4), fixed, dtype=np.uint8)
    states[200:233, [0]] = rolling
    states[200:244, [1, 2]] = rolling
    states[200:233, 3] = sliding
    merged = merge_close_transitions(states, window)
    bounds = np.flatnonzero(np.any(np.diff(merged, axis=0) != 0, axis=1)) + 1
    assert bounds.tolist() == [200, 238]
    assert np.all(merged[238:] == fixed) and np.all(merged[200:238, :3] == rolling)
    held = states.copy()
    held[235:, :] = fixed
    held[268:, 0] = sliding  # the next finger starts sliding after a 0.35-s hold
    assert np.flatnonzero(np.any(np.diff(merge_close_transitions(held, window), axis=0), axis=1)).size == 3
