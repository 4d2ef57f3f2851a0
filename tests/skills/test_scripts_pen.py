"""The pen starter script: postures fitted to the user's hand; the demonstration slides the units in turn."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from dexskill.experiments.acquisition import acquisition_world
from dexskill.experiments.human_mapping import HumanMapping
from dexskill.hands import human_hand
from dexskill.hands.allegro import PAD_RADIUS_M, Finger
from dexskill.hands.human import DIP_PIP_COUPLING
from dexskill.hands.human_mjcf import TRIPOD_SEED_DEG
from dexskill.skills.model import ContactState
from dexskill.skills.scripts.pen import (
    _STROKE_SIGN,
    APPROACH_GAP_M,
    GRIP_ANGLES_RAD,
    GRIP_FORCE_N,
    PEN_MU,
    PEN_RADIUS_M,
    SQUEEZE_M,
    STROKE_RAD,
    UNITS,
    _angle_about,
    _fit_unit,
    _pad_palm,
    pen_postures,
    pen_spec,
)
from dexskill.skills.starter import emulated_user, starter_scripts

_CHAIN = {Finger.INDEX: 0, Finger.MIDDLE: 1, Finger.RING: 1, Finger.THUMB: 2}


def _held_pads(user_index: int, grip: np.ndarray | None) -> list[tuple[float, float, float]]:
    """Close the user's hand on the held pen from the approach to a grip and hold it 0.3 s.

    Returns, per lead pad (index, middle, thumb): its tangential over normal force, its
    normal force [N] and how far its contact point crept on the pen during the hold [m].
    """
    user = emulated_user(user_index, users=2).profile
    hand = human_hand(user)
    postures = pen_postures(user, hand.grasp_site_palm)
    grip = postures.grip if grip is None else grip
    world = acquisition_world(pen_spec(), np.random.default_rng(0), hand=hand)
    mapping = HumanMapping(hand)
    for w in np.linspace(0.0, 1.0, 40):  # 0.4 s from the approach to the grip, then 0.3 s still
        world.command_joints(mapping.to_joints((1 - w) * postures.approach + w * grip))
        world.step(1)
    world.command_joints(mapping.to_joints(grip))
    start: list[np.ndarray | None] = [None] * 4
    for _ in range(30):
        world.step(1)
        for c in world.object_contacts():
            if c.pad is not None and start[c.pad] is None:
                start[c.pad] = c.point.copy()
    out = []
    for pad in (0, 1, 3):
        forces = [c for c in world.object_contacts() if c.pad == pad]
        f = np.sum([c.force for c in forces], axis=0)
        n = forces[0].normal
        normal_n = float(f @ n)
        out.append(
            (
                float(np.linalg.norm(f - normal_n * n)) / normal_n,
                normal_n,
                float(np.linalg.norm(forces[0].point - start[pad])),
            )
        )
    return out


def test_the_grip_presses_each_lead_pad_along_the_pens_normal_and_holds_it_still() -> None:
    # MuJoCo's contact forces, not the fit's model: each press stays well inside the cone.
    for ratio, normal_n, crept_m in _held_pads(0, None):
        assert ratio < 0.7 * PEN_MU
        assert normal_n == pytest.approx(GRIP_FORCE_N, rel=0.25)
        assert crept_m < 2e-4


def test_a_grip_fitted_to_a_depth_alone_pushes_a_pad_to_the_edge_of_the_friction_cone() -> None:
    # The posture fitted by the depth inside the surface (the script before the press) slides.
    user = emulated_user(0, users=2).profile
    site = human_hand(user).grasp_site_palm
    contact_m = PEN_RADIUS_M + PAD_RADIUS_M
    depth_fit = np.array(
        [
            [
                *(
                    v := _fit_unit(
                        unit,
                        user,
                        site,
                        contact_m - SQUEEZE_M[k],
                        np.deg2rad(TRIPOD_SEED_DEG[k]),
                        float(GRIP_ANGLES_RAD[k]),
                    )
                )[:2],
                DIP_PIP_COUPLING * v[1],
            ]
            for k, unit in enumerate(UNITS)
        ]
    )
    ratios = [ratio for ratio, _, _ in _held_pads(0, depth_fit)]
    assert max(ratios) > 0.9 * PEN_MU


@pytest.mark.parametrize("index", [0, 1])
def test_strokes_move_one_unit_each_and_a_slide_pushes_along_its_stroke(index: int) -> None:
    user = emulated_user(index, users=2).profile
    site = human_hand(user).grasp_site_palm
    p = pen_postures(user, site)
    for finger in (Finger.INDEX, Finger.MIDDLE, Finger.THUMB):
        d = _pad_palm(finger, user, p.approach[_CHAIN[finger], :2]) - site
        assert float(np.hypot(d[0], d[2])) == pytest.approx(
            PEN_RADIUS_M + PAD_RADIUS_M + APPROACH_GAP_M, abs=2e-4
        )
    before = p.grip
    for k, (stroke, ramp) in enumerate(zip(p.strokes, p.pushes, strict=True)):
        for posture in (stroke, *ramp):
            moved = np.abs(posture - before).max(axis=1) > 1e-6
            assert moved.tolist() == [j == k for j in range(3)]
        lead = UNITS[k][0]
        # The commanded pad turns the stroke's way, and further: its place leads the pad's by the push.
        turn = _angle_about(site, _pad_palm(lead, user, stroke[k, :2])) - _angle_about(
            site, _pad_palm(lead, user, before[k, :2])
        )
        assert STROKE_RAD < np.sign(_STROKE_SIGN[k]) * turn < 2 * STROKE_RAD
        before = stroke


def test_the_script_means_grip_then_index_others_thumb_sliding_then_hold() -> None:
    script = starter_scripts()["pen"]
    hand = human_hand(emulated_user(0, users=2).profile)
    expected = script.expected(hand)
    sliding = [sorted(f for f, s in p.states.items() if s is ContactState.SLIDING) for p in expected]
    assert sliding == [[], [], ["index"], [], ["middle", "ring"], [], ["thumb"], []]
    assert all(b.t0_s > a.t0_s for a, b in itertools.pairwise(expected))
    assert expected[0].states == {}
    assert script.task(hand).release_at_s is None  # the pen stays on its support


def test_a_small_hands_demonstration_slides_each_unit_in_its_stroke(
    tmp_path: Path, shared_calibrations: None
) -> None:
    from dexskill.skills.extract import extract
    from dexskill.skills.scripts.pen import STROKE_S, _stroke_start_s
    from dexskill.skills.starter import demonstrate

    script = starter_scripts()["pen"]
    demo = demonstrate(script, emulated_user(0, users=2), tmp_path / "pen.h5")
    assert demo.result and not demo.result.object_dropped
    skill = extract(tmp_path / "pen.h5", demo.episode, name="pen")
    fingers = [c.finger for c in skill.contacts]
    for k, unit in enumerate(UNITS):
        phase = skill.phase_at(_stroke_start_s(k) + 0.5 * STROKE_S)
        for finger in unit:
            assert phase.state_of(fingers.index(finger.label)) is ContactState.SLIDING, finger.label
