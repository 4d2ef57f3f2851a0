"""The grasp-and-lift and pinch-and-place starter scripts, demonstrated by the smallest and largest hands."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from dexskill.skills.extract import extract
from dexskill.skills.model import ContactState, Skill
from dexskill.skills.starter import demonstrate, emulated_user, starter_scripts

USERS = 2  # hand lengths 0.16 and 0.22 m, the ends of the emulator's range
# The recorded demonstration (starter.demonstrate's result; its class is being renamed on main) and its skill.
Demos = dict[tuple[str, int], tuple[Any, Skill]]


@pytest.fixture(scope="module")
def demos(tmp_path_factory: pytest.TempPathFactory, shared_calibrations: None) -> Demos:
    path: Path = tmp_path_factory.mktemp("scripts") / "demos.h5"
    out = {}
    for name in ("grasp-and-lift", "pinch-and-place"):
        for i in range(USERS):
            demo = demonstrate(starter_scripts()[name], emulated_user(i, users=USERS), path)
            out[name, i] = demo, extract(path, demo.episode, name=name)
    return out


def _fingers(skill: Skill, t_s: float) -> set[str]:
    return set(_fingers_at(skill, t_s))


def _fingers_at(skill: Skill, t_s: float) -> dict[str, ContactState]:
    phase = skill.phase_at(t_s)
    return {skill.contacts[pc.index].finger: pc.state for pc in phase.contacts}


@pytest.mark.parametrize("user", range(USERS))
def test_grasp_and_lift_touches_with_all_four_together_and_carries_the_bottle(
    demos: Demos, user: int
) -> None:
    demo, skill = demos["grasp-and-lift", user]
    assert demo.result and not demo.result.object_dropped
    touch = starter_scripts()["grasp-and-lift"].expected(demo.hand)[1]
    # The thumb closes ahead on the larger hand: every pad touches within 0.1 s of the script's time.
    assert skill.phases[0].contacts == ()
    for finger in touch.states:
        first = next(p for p in skill.phases if finger in _fingers(skill, p.t0_s))
        assert abs(first.t0_s - touch.t0_s) <= 0.1, finger
    # Before the support goes (1.8 s) the grip is the script's, and at the end it still holds.
    assert _fingers_at(skill, 1.7) == touch.states
    assert _fingers_at(skill, skill.duration_s - 0.05) == touch.states


@pytest.mark.parametrize("user", range(USERS))
def test_pinch_and_place_pinches_carries_and_lets_go(demos: Demos, user: int) -> None:
    demo, skill = demos["pinch-and-place", user]
    assert demo.result and not demo.result.object_dropped
    expected = starter_scripts()["pinch-and-place"].expected(demo.hand)
    pinch = expected[1].states
    assert set(pinch) == {"index", "thumb"}
    assert skill.phases[0].contacts == () and skill.phases[-1].contacts == ()
    assert abs(skill.phases[1].t0_s - expected[1].t0_s) <= 0.1
    assert abs(skill.phases[-1].t0_s - expected[2].t0_s) <= 0.1
    assert _fingers(skill, expected[1].t0_s + 0.1) == set(pinch)
    # Only the thumb and index touch, fixed while held before and after the support goes.
    for t_s in (1.4, 2.4, 2.6):
        assert _fingers_at(skill, t_s) == pinch


@pytest.mark.parametrize("user", range(USERS))
@pytest.mark.parametrize("name", ["grasp-and-lift", "pinch-and-place"])
def test_both_ends_of_the_hand_range_show_exactly_the_scripts_phases(
    demos: Demos, name: str, user: int
) -> None:
    demo, skill = demos[name, user]
    assert len(skill.phases) == len(starter_scripts()[name].expected(demo.hand))
