"""The pen starter script: postures fitted to the user's hand; the demonstration slides the units in turn."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from dexskill.hands import human_hand
from dexskill.hands.allegro import PAD_RADIUS_M, Finger
from dexskill.hands.human import UserProfile
from dexskill.skills.model import ContactState
from dexskill.skills.scripts.pen import (
    APPROACH_GAP_M,
    PEN_RADIUS_M,
    SQUEEZE_M,
    STROKE_RAD,
    UNITS,
    _angle_about,
    _pad_palm,
    pen_postures,
)
from dexskill.skills.starter import emulated_user, starter_scripts

_CHAIN = {Finger.INDEX: 0, Finger.MIDDLE: 1, Finger.RING: 1, Finger.THUMB: 2}


def _distance_m(finger: Finger, user: UserProfile, site: np.ndarray, posture: np.ndarray) -> float:
    d = _pad_palm(finger, user, posture[_CHAIN[finger], :2]) - site
    d[1] = 0.0
    return float(np.linalg.norm(d))


@pytest.mark.parametrize("index", [0, 1])
def test_postures_put_each_pad_at_the_pens_surface_and_strokes_move_one_unit(index: int) -> None:
    user = emulated_user(index, users=2).profile
    site = human_hand(user).grasp_site_palm
    p = pen_postures(user, site)
    contact_m = PEN_RADIUS_M + PAD_RADIUS_M
    for finger in (Finger.INDEX, Finger.MIDDLE, Finger.THUMB):
        squeeze_m = SQUEEZE_M[_CHAIN[finger]]
        assert _distance_m(finger, user, site, p.grip) == pytest.approx(contact_m - squeeze_m, abs=2e-4)
        assert _distance_m(finger, user, site, p.approach) == pytest.approx(
            contact_m + APPROACH_GAP_M, abs=2e-4
        )
    before = p.grip
    for k, stroke in enumerate(p.strokes):
        moved = np.abs(stroke - before).max(axis=1) > 1e-6
        assert moved.tolist() == [j == k for j in range(3)]
        lead = UNITS[k][0]
        turn = _angle_about(site, _pad_palm(lead, user, stroke[k, :2])) - _angle_about(
            site, _pad_palm(lead, user, before[k, :2])
        )
        assert abs(turn) == pytest.approx(STROKE_RAD, abs=0.01)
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
