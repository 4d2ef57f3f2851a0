"""The skill browser: the store's skills listed and filtered, a skill's c(t) and contact schedule shown."""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from dexskill.skills import SkillStore
from dexskill.skills.extract import extract_demonstration
from dexskill.viewer import BindAddress, SkillBrowser, ViewerServer
from dexskill.viewer.skill_browser import PLAY_LABEL
from tests.skills.synthetic import pen_demo, turning_cylinder_demo
from tests.viewer.browser import ARTIFACTS, open_page, wait_for


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Iterator[SkillStore]:
    path = tmp_path_factory.mktemp("skills") / "skills.sqlite"
    with SkillStore(path) as store:
        for name, demo in (("pen", pen_demo()), ("turn", turning_cylinder_demo("fixed"))):
            meta, arrays = extract_demonstration(demo, name=name).to_parts()
            store.put(name, meta, arrays, tags={"task": name})
        yield store


def test_the_browser_lists_filters_and_shows_a_skill(store: SkillStore) -> None:
    with ViewerServer(BindAddress(port=8941)) as server:
        browser = SkillBrowser(server.viser, store)
        browser.close()  # only its lists and plots are read here
        assert browser.refs == ["pen@1", "turn@1"]
        browser.filter.value = "tu"
        assert browser.choice.options == ("turn@1",)
        browser.show("turn@1")
        skill = browser.shown
        assert skill is not None and skill.name == "turn@1"
        # The schedule names every phase of the skill, and c(t) plots each track's normal intensity.
        assert browser.details.content.count("\n| ") == len(skill.phases) + 1
        assert browser.c_plot.shown_until_s == pytest.approx(float(skill.t_s[-1]))
        k = min(skill.c.shape[1], 5)
        np.testing.assert_array_equal(browser.c_plot.values[:, :k], skill.c[:, :k, 0])


def test_the_skill_plays_at_the_chosen_speed(store: SkillStore) -> None:
    with ViewerServer(BindAddress(port=8943)) as server:
        start = time.monotonic()  # before the replay thread's first clock reading
        skills = SkillBrowser(server.viser, store)
        try:
            skills.show("turn@1")
            skills.speed.value = "0.1"
            skills.toggle()
            wait_for(lambda: skills.shown_index > 0, 10.0, "the skill's object moving")
            time.sleep(0.3)
            played_s = skills.play_time_s
            wall_s = time.monotonic() - start
            # Skill time can never run ahead of wall time x speed; at real time it would be ~10x this.
            assert 0.0 < played_s <= 0.1 * wall_s + 1e-9
            assert skills.playing
        finally:
            skills.close()


def test_play_moves_the_object_along_the_skill_s_trajectory_in_the_browser(
    browser: Any, store: SkillStore
) -> None:
    with ViewerServer(BindAddress(port=8942)) as server:
        skills = SkillBrowser(server.viser, store)
        try:
            skills.show("turn@1")
            skill = skills.shown
            assert skill is not None and skills.shown_index == 0
            # At a tenth of real time the 2-s skill plays 20 s: the pause below lands inside it
            # however slow the host (at real time it could end before the click).
            skills.speed.value = "0.1"
            page = open_page(browser, server.url)
            page.get_by_role("button", name=PLAY_LABEL).click()
            wait_for(lambda: skills.shown_index > 0, 10.0, "the skill's object moving")
            page.get_by_role("button", name="pause skill").click()
            wait_for(lambda: not skills.playing, 5.0, "the pause")
            i = skills.shown_index
            assert 0 < i < len(skill.t_s)
            # The object is where the skill has it at the sample drawn, relative to its start.
            np.testing.assert_allclose(skills.object.position, skill.object_pos_m[i], atol=1e-9)
            alignment = np.abs(np.dot(skills.object.wxyz, skill.object_quat[i]))
            np.testing.assert_allclose(alignment, 1.0, atol=1e-9)
            page.screenshot(path=str(ARTIFACTS / "skill-replay-page.png"))
            page.close()
        finally:
            skills.close()
