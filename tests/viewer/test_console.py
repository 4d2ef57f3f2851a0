"""The grip-force target's change of a controller's parameters: index and middle move, the rest stays."""

from __future__ import annotations

import dataclasses

import pytest

from dexskill.control.force_regulation import ForceRegulation, ThumbTarget
from dexskill.control.virtual_contact import VirtualContactConfig
from dexskill.core.errors import ConfigError
from dexskill.viewer.console import with_leading_target


def test_index_and_middle_take_the_target_and_the_thumb_keeps_its_own() -> None:
    config = VirtualContactConfig(regulation=ForceRegulation((5.0, 4.0, 3.0), thumb=ThumbTarget.STATICS))
    changed = with_leading_target(config, 6.5)
    assert changed.regulation.targets_n == (6.5, 6.5, 3.0)
    assert changed.regulation.thumb is ThumbTarget.STATICS
    assert dataclasses.replace(changed, regulation=config.regulation) == config  # nothing else moved


@pytest.mark.parametrize(("force_n", "field"), [(11.0, "target_n"), (9.0, "force_ceiling_n")])
def test_a_target_beyond_the_controller_s_bounds_is_refused_naming_it(force_n: float, field: str) -> None:
    config = VirtualContactConfig(force_ceiling_n=8.5)
    with pytest.raises(ConfigError, match=field):
        with_leading_target(config, force_n)
