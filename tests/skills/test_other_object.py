"""The judges of a skill run on another object: a roll's turn about the object's axis, a lift's height."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dexskill.core.errors import ConfigError
from dexskill.hands import ALLEGRO
from dexskill.sim.objects import ObjectSpec, Shape
from dexskill.skills.execute import ExecutionResult
from dexskill.skills.other_object import lift_figures, turn_figures
from dexskill.skills.transfer import TransferPlan

N = 101
CYLINDER = ObjectSpec(name="cyl", shape=Shape.CYLINDER, mass_kg=0.1, radius=0.03, height=0.1)
PLAN = TransferPlan("roll", ALLEGRO, CYLINDER, True, None)
START = Rotation.from_rotvec([np.pi / 2, 0.0, 0.0])  # the cylinder's axis (its z) along the palm's −y


def _result(
    achieved: Rotation, planned: Rotation, pos: np.ndarray, planned_pos: np.ndarray, judged_from: int = 20
) -> ExecutionResult:
    zeros = np.zeros(N)
    judged = np.arange(N) >= judged_from
    return ExecutionResult(
        "roll", "allegro", "cyl", True, None, False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
        t_s=np.arange(N) * 0.003, object_pos_palm=pos, planned_pos_palm=planned_pos,
        rotation_deg=zeros, planned_rotation_deg=zeros, force_n=np.zeros((N, 1)), target_n=np.zeros((N, 1)),
        active=np.ones((N, 1), dtype=bool), carried=judged, press_n=np.zeros((N, 1)), judged=judged,
        object_quat_palm=achieved.as_quat(scalar_first=True),
        planned_quat_palm=planned.as_quat(scalar_first=True),
    )  # fmt: skip


def test_the_turn_is_taken_about_the_axis_from_the_take_a_tilt_aside() -> None:
    s = np.linspace(0.0, 1.0, N)
    axis = START.apply([0.0, 0.0, 1.0])
    planned = Rotation.from_rotvec(np.outer(np.radians(12.0) * s, axis)) * START
    # The grasp's take tilts it 4° about the palm's x before the roll is judged, and the roll
    # itself 3° about x more: neither is a turn about the axis, which makes 0.95 of the plan's.
    settle = Rotation.from_rotvec(np.outer(np.radians(4.0) * np.minimum(s / 0.2, 1.0), [1.0, 0.0, 0.0]))
    tilt = Rotation.from_rotvec(np.outer(np.radians(3.0) * s, [1.0, 0.0, 0.0]))
    turn = Rotation.from_rotvec(np.outer(np.radians(0.95 * 12.0) * s, axis))
    short = Rotation.from_rotvec(np.outer(np.radians(0.85 * 12.0) * s, axis))
    still = np.zeros((N, 3))
    figures = turn_figures(PLAN, _result(tilt * turn * settle * START, planned, still, still))
    np.testing.assert_allclose(figures.planned_deg, 12.0 * 0.8, rtol=1e-9)  # from sample 20 of 100
    np.testing.assert_allclose(figures.ratio, 0.95, atol=0.01)
    assert figures.within
    assert not turn_figures(PLAN, _result(tilt * short * settle * START, planned, still, still)).within
    back = turn_figures(PLAN, _result(turn.inv() * START, planned, still, still))
    assert back.ratio == pytest.approx(-0.95, abs=1e-6) and not back.within
    with pytest.raises(ConfigError, match="no roll to judge"):
        turn_figures(PLAN, _result(tilt * START, tilt * START, still, still))


def test_the_lift_is_judged_by_its_end_height_within_a_tenth_of_the_width() -> None:
    rise = np.outer(np.linspace(0.0, 0.0005, N), [1.0, 0.0, 0.0])  # 0.5 mm up, against gravity (−x)
    sag = np.outer(np.minimum(np.arange(N) / 20, 1.0) * 0.003, [1.0, 0.0, 0.0])  # settles 3 mm on the take
    still = Rotation.from_rotvec(np.zeros((N, 3)))
    figures = lift_figures(PLAN, _result(still, still, rise - sag, rise))
    assert figures.bound_mm == pytest.approx(6.0)  # a tenth of 60 mm
    assert figures.end_error_mm == pytest.approx(-3.0) and figures.within
    assert figures.rise_mm == pytest.approx(figures.planned_rise_mm) == pytest.approx(0.4)
    dropped = lift_figures(PLAN, _result(still, still, rise - 2.5 * sag, rise))
    assert dropped.end_error_mm == pytest.approx(-7.5) and not dropped.within
