"""Staggering a setup's fingers round the object, checked by forward kinematics."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dexskill.core.errors import ConfigError, UnreachableTarget
from dexskill.experiments.grasp_setups import SHIPPED_SETUPS, GraspSetup, staggered
from dexskill.hands import Finger, forward_kinematics

BOTTLE = SHIPPED_SETUPS["bottle"]


def _axis(setup: GraspSetup) -> np.ndarray:
    return Rotation.from_quat(np.roll(setup.object_quat, -1)).as_matrix()[:, 2]


def _pad(setup: GraspSetup, finger: Finger) -> tuple[np.ndarray, np.ndarray]:
    """Pad crest and pad normal in the palm frame."""
    T = forward_kinematics(setup.q_preshape).T_palm_pad(finger)
    return T[:3, 3], T[:3, 2]


def _signed_angle_about(axis: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    a = a - (a @ axis) * axis
    b = b - (b @ axis) * axis
    return float(np.arctan2(axis @ np.cross(a, b), a @ b))


def test_no_turn_keeps_the_preshape() -> None:
    same = staggered(BOTTLE, {Finger.INDEX: 0.0, Finger.MIDDLE: 0.0})
    np.testing.assert_allclose(same.q_preshape, BOTTLE.q_preshape, atol=1e-9)


@pytest.mark.parametrize(
    ("finger", "turn", "facing_exact"),
    [
        (Finger.INDEX, 0.4, True),
        (Finger.MIDDLE, 0.3, True),
        (Finger.INDEX, 0.7, False),
        (Finger.MIDDLE, -0.2, False),
    ],
)
def test_pad_turns_round_the_axis_keeping_its_gap(finger: Finger, turn: float, facing_exact: bool) -> None:
    """Within the joint limits the pad normal turns as far as the pad; past them within 0.6 rad of it."""
    moved = staggered(BOTTLE, {finger: turn})
    before, n_before = _pad(BOTTLE, finger)
    after, n_after = _pad(moved, finger)
    kin = forward_kinematics(BOTTLE.q_preshape)
    plane_normal = kin.T_palm_plane(finger)[:3, 1]
    axis = _axis(BOTTLE)
    # Where the axis crosses the finger's (unchanged) plane.
    centre = (
        BOTTLE.object_pos
        + ((kin.T_palm_plane(finger)[:3, 3] - BOTTLE.object_pos) @ plane_normal)
        / (axis @ plane_normal)
        * axis
    )
    y = plane_normal * np.sign(plane_normal[1])  # the plane's normal on the palm's +y side
    assert np.linalg.norm(after - centre) == pytest.approx(np.linalg.norm(before - centre), abs=1e-9)
    assert _signed_angle_about(y, before - centre, after - centre) == pytest.approx(turn, abs=1e-9)
    normal_turn = _signed_angle_about(y, n_before, n_after)
    if facing_exact:
        assert normal_turn == pytest.approx(turn, abs=1e-9)
    else:
        assert 1e-6 < abs(normal_turn - turn) <= 0.6 + 1e-9
    # The other fingers and the object stay put.
    others = np.ones(16, dtype=bool)
    others[finger.joints] = False
    np.testing.assert_array_equal(moved.q_preshape[others], BOTTLE.q_preshape[others])
    np.testing.assert_array_equal(moved.object_pos, BOTTLE.object_pos)


def test_bad_requests_name_the_problem() -> None:
    with pytest.raises(ConfigError, match="thumb"):
        staggered(BOTTLE, {Finger.THUMB: 0.1})
    with pytest.raises(ConfigError, match="finite"):
        staggered(BOTTLE, {Finger.INDEX: float("nan")})
    with pytest.raises(UnreachableTarget, match="face"):
        staggered(BOTTLE, {Finger.MIDDLE: -0.6})
    far = GraspSetup(BOTTLE.q_preshape, BOTTLE.object_pos + np.array([0.1, 0.0, 0.0]), BOTTLE.object_quat)
    with pytest.raises(UnreachableTarget, match="out-of-reach"):
        staggered(far, {Finger.INDEX: 0.5})


def _peak_contact_force_n(setup: GraspSetup, name: str = "bottle", duration_s: float = 0.05) -> float:
    """The largest true normal force [N] of any hand–object contact over each 3-ms step of the start."""
    from dexskill.sim import load_object

    world = setup.world(load_object(name))
    peak = 0.0
    for _ in range(round(duration_s / world.control_period_s)):
        world.step(1)
        peak = max([peak, *(c.normal_force_n for c in world.object_contacts())])
    return peak


@pytest.mark.parametrize("name", ["bottle", "curvy-bottle", "flat-jar"])
def test_each_shipped_object_starts_clear_of_every_link_and_the_first_50_ms_press_nothing(name: str) -> None:
    """Issue 15: no start-up impact. Each starts where its shipped plan puts it."""
    from dexskill.experiments.grasp_setups import planned_setup
    from dexskill.sim import load_object

    setup, plan = planned_setup(load_object(name))
    assert plan is not None
    assert _peak_contact_force_n(setup, name) <= 0.5


def test_where_the_search_put_the_bottle_it_overlapped_the_thumb() -> None:
    """The comparison: the hand-searched bottle, unshifted, pressed the thumb's pad at once."""
    import dataclasses

    from dexskill.experiments.grasp_setups import BOTTLE_CLEARANCE_M

    setup = SHIPPED_SETUPS["bottle"]
    assert _peak_contact_force_n(setup) <= 0.5
    thumb_normal = forward_kinematics(setup.q_preshape).T_palm_pad(Finger.THUMB)[:3, 2]
    searched = dataclasses.replace(setup, object_pos=setup.object_pos - BOTTLE_CLEARANCE_M * thumb_normal)
    assert _peak_contact_force_n(searched) > 10.0  # the impact the clearance removed
