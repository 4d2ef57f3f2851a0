"""The skill browser: the store's skills listed and filtered, a skill's c(t) and contact schedule shown."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from dexskill.skills import SkillStore
from dexskill.skills.extract import extract_demonstration
from dexskill.viewer import BindAddress, SkillBrowser, ViewerServer
from tests.skills.synthetic import pen_demo, turning_cylinder_demo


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
