"""Seed 000 §4.2's pen, demonstrated in MuJoCo and extracted, against the analytic pen."""

from __future__ import annotations

import numpy as np
import pytest

from dexskill.core.errors import ConfigError
from dexskill.experiments.pen import PenScenario, solve_pen
from dexskill.skills.extract import extract_demonstration
from dexskill.skills.model import ContactState
from dexskill.skills.pen_rig import PenRig, demonstrate_pen

PEN = PenScenario()  # r = 1 cm, mu = 0.25, alpha = 1 cm/s, four fingers


@pytest.fixture(scope="module")
def round_trip():
    demo = demonstrate_pen(PEN)
    return demo, extract_demonstration(demo, name="pen"), solve_pen(PEN, dt_s=0.01)


def test_the_rig_holds_the_pen_with_all_four_fingers(round_trip) -> None:
    demo, _, _ = round_trip
    assert np.all(demo.normal_force_n > 0.05), "a finger lost the pen"
    drift = np.linalg.norm(demo.object_pos_world[-1] - demo.object_pos_world[0])
    assert drift < 5e-4


def test_phases_match_the_analytic_schedule(round_trip) -> None:
    _, skill, _ = round_trip
    assert len(skill.phases) == 5
    for i, phase in enumerate(skill.phases):
        assert phase.t0_s == pytest.approx(PEN.t_switch_s[i], abs=0.05)
        for j in range(4):
            expected = ContactState.SLIDING if j == i else ContactState.FIXED
            assert phase.state_of(j) is expected, (i, j)


def test_intensities_match_dexskill_pen_within_each_phase(round_trip) -> None:
    _, skill, reference = round_trip
    c_ref = reference.trajectory.c.reshape(-1, 4, 3)
    assert np.allclose(skill.t_s, reference.trajectory.t_s)
    # Within a phase: every sample farther than the boundary tolerance (0.05 s) from a switch.
    inside = np.min(np.abs(skill.t_s[:, None] - np.array(PEN.t_switch_s)[None]), axis=1) > 0.05
    assert inside.sum() > 350
    assert np.nanmax(np.abs(skill.c[inside, :, 0] - c_ref[inside, :, 0])) < 0.02
    assert np.all(np.isfinite(skill.c[inside]))


def test_rig_settings_are_checked() -> None:
    with pytest.raises(ConfigError, match="pen rig squeeze_m"):
        PenRig(squeeze_m=-1.0)
