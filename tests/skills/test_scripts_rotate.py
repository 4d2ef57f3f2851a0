"""The rotation scripts: their rolling fit, and what two users' demonstrations show."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dexskill.core.errors import ConfigError
from dexskill.hands import ALLEGRO, HandModel, human_hand
from dexskill.hands.allegro import FINGERS, PAD_RADIUS_M, Finger
from dexskill.hands.human_mjcf import TRIPOD_OBJECT_RADIUS_M, TRIPOD_SQUEEZE_M
from dexskill.sim import World, WorldConfig
from dexskill.sim.recording_reader import load_episode
from dexskill.skills.extract import extract
from dexskill.skills.model import ContactState, Skill
from dexskill.skills.phases import RestSource
from dexskill.skills.scripts import rotate
from dexskill.skills.starter import demonstrate, emulated_user, score_phases, starter_scripts

USERS = 2


def _angles(
    hand: HandModel, posture: np.ndarray, centre: np.ndarray
) -> list[tuple[float, float, float, float]]:
    """Per chain: the pad's angle about the axis, its distance from it, the distal angle, and z."""
    out = []
    for k, finger in enumerate(rotate.CHAINS):
        assert hand.user is not None
        d = rotate.pad_centre_palm(finger, hand.user, posture[k, :2]) - centre
        psi = rotate.distal_angle_rad(finger, hand.user, posture[k, :2])
        out.append((float(np.arctan2(d[2], d[0])), float(np.hypot(d[0], d[2])), psi, float(d[2] + centre[2])))
    return out


@pytest.mark.parametrize("index", [0, 4])
def test_rolled_posture_at_no_turn_is_the_users_tripod(index: int) -> None:
    hand = human_hand(emulated_user(index, users=5).profile)
    posture = rotate.rolled_posture(hand, turn_rad=0.0)
    assert hand.grasp_theta_rad is not None
    # The tripod's own fit misses its aim by up to 0.3 mm (Tripod.residual_m), some 0.3°; this one is exact.
    np.testing.assert_allclose(posture[:2], hand.grasp_theta_rad[:2], atol=np.deg2rad(0.5))
    assert not np.allclose(rotate.rolled_posture(hand, turn_rad=0.2)[:2], posture[:2], atol=np.deg2rad(3.0))


@pytest.mark.parametrize("turn_deg", [-12.0, 12.0])
def test_rolled_posture_rolls_the_pads_without_slipping(turn_deg: float) -> None:
    hand = human_hand(emulated_user(1, users=3).profile)
    beta = np.deg2rad(turn_deg)
    r = TRIPOD_OBJECT_RADIUS_M
    before = _angles(hand, rotate.rolled_posture(hand, turn_rad=0.0), hand.grasp_site_palm)
    moved = hand.grasp_site_palm + np.array([0.0, 0.0, r * beta])
    after = _angles(hand, rotate.rolled_posture(hand, turn_rad=beta), moved)
    reach0 = r + PAD_RADIUS_M - TRIPOD_SQUEEZE_M
    for finger, (a0, _, psi0, z0), (a1, reach1, psi1, z1) in zip(rotate.CHAINS, before, after, strict=True):
        extra = rotate.THUMB_EXTRA_SQUEEZE_M if finger is Finger.THUMB else 0.0
        assert reach1 == pytest.approx(reach0 - extra, abs=1e-6)
        # The arcs on the cylinder and the pad agree: the contact rolls.
        assert reach0 * (a1 - a0) - PAD_RADIUS_M * (psi1 - psi0) == pytest.approx(r * beta, abs=1e-6)
        # A clockwise turn takes every pad towards the fingertips, a counter-clockwise one towards the wrist.
        assert np.sign(z1 - z0) == np.sign(beta)


def test_rolled_posture_refuses_the_allegro() -> None:
    with pytest.raises(ConfigError, match="human hand"):
        rotate.rolled_posture(ALLEGRO, turn_rad=0.1)


def test_both_directions_are_registered_on_their_own_object() -> None:
    scripts = starter_scripts()
    for name in ("rotate-cw", "rotate-ccw"):
        assert scripts[name].object_spec is rotate.roller
        assert scripts[name].tags["direction"] == name.removeprefix("rotate-")


def _turn_deg(skill: Skill) -> float:
    """The object's turn at the end about its own axis (its local z) [deg]."""
    return float(np.degrees(Rotation.from_quat(skill.object_quat[-1], scalar_first=True).as_rotvec()[2]))


def _state(skill: Skill, finger: str, t_s: float) -> ContactState | None:
    index = [c.finger for c in skill.contacts].index(finger)
    return skill.phase_at(t_s).state_of(index)


@pytest.fixture(scope="module")
def demos(
    tmp_path_factory: pytest.TempPathFactory, shared_calibrations: None
) -> dict[tuple[str, int], tuple[bool, Skill]]:
    path = Path(tmp_path_factory.mktemp("rotate")) / "demos.h5"
    out = {}
    for name in ("rotate-cw", "rotate-ccw"):
        for i in range(USERS):
            demo = demonstrate(starter_scripts()[name], emulated_user(i, users=USERS), path)
            out[name, i] = (demo.result.object_dropped, extract(path, demo.episode, name=name))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name, sign", [("rotate-cw", -1.0), ("rotate-ccw", 1.0)])
@pytest.mark.parametrize("user", range(USERS))
def test_the_cylinder_turns_its_way_and_stays_in_the_hand(
    demos: dict[tuple[str, int], tuple[bool, Skill]], name: str, sign: float, user: int
) -> None:
    dropped, skill = demos[name, user]
    assert not dropped
    assert sign * _turn_deg(skill) > 3.0
    assert skill.phases[0].contacts == ()
    before_turn = rotate.T_TURN_START_S - 0.1
    for finger in ("index", "middle", "ring"):
        assert _state(skill, finger, before_turn) is ContactState.FIXED
    # The thumb's pad, off the planar rolling fit, slides while the cylinder turns.
    thumb = [c.finger for c in skill.contacts].index("thumb")
    turning = [p for p in skill.phases if p.t1_s > rotate.TURN_SEEN_FROM_S and p.t0_s < rotate.TURN_SEEN_TO_S]
    assert any(p.state_of(thumb) is ContactState.SLIDING for p in turning)
    assert all(p.state_of(thumb) is not ContactState.ROLLING for p in turning)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["rotate-cw", "rotate-ccw"])
@pytest.mark.parametrize("user", range(USERS))
def test_the_rolls_forces_are_solved_at_every_sample_over_the_palm_and_the_support(
    demos: dict[tuple[str, int], tuple[bool, Skill]], name: str, user: int
) -> None:
    # The roller lies on its support until the roll, then on the palm: the pads alone could not
    # hold it (c(t) was NaN at 66-100 % of the touching samples, docs/skills.md).
    _, skill = demos[name, user]
    assert {r.source for r in skill.rests} == {RestSource.PALM, RestSource.SUPPORT}
    assert skill.rest_active[:, [r.source for r in skill.rests].index(RestSource.PALM)][-1]
    assert np.all(np.isfinite(skill.c[:, :, 0][skill.active]))
    weight_n = float(np.linalg.norm(skill.wrench_obj[:, :3], axis=1).max())
    for i in np.flatnonzero(skill.active.sum(axis=1) >= 3)[::5]:
        c = np.concatenate([skill.c[i][skill.active[i]], skill.rest_c[i][skill.rest_active[i]]])
        assert np.all(np.isfinite(c))
        # Equilibrium, W c = -f, over the pads and the rests alike.
        np.testing.assert_allclose(skill.wrench_matrix(i) @ c.reshape(-1), -skill.wrench_obj[i], atol=1e-6)
        mu = [ct.mu for ct in np.array(skill.contacts)[skill.active[i]]] + [
            rt.mu for rt in np.array(skill.rests)[skill.rest_active[i]]
        ]
        # Inside the LP's friction box (each tangent within μ c_n).
        assert np.all(np.abs(c[:, 1:]) <= np.array(mu)[:, None] * c[:, :1] + 1e-6)
    # With the load on the palm or the support, no pad squeezes beyond the object's weight.
    assert np.nanmax(np.where(skill.active, skill.c[:, :, 0], np.nan)) <= weight_n


def _thumb_hold(path: Path, episode: str) -> tuple[float, float]:
    """The thumb through the hold: the share of samples under 0.02 N, and its mean normal force [N]."""
    recorded = load_episode(path, episode)
    t_s, force_n = np.asarray(recorded.t_s), np.asarray(recorded.truth_force_n)
    thumb = [f.label for f in FINGERS].index("thumb")
    hold = t_s >= rotate.TURN_SEEN_TO_S - 0.05
    return float(np.mean(force_n[hold, thumb] < 0.02)), float(np.mean(force_n[hold, thumb]))


@pytest.mark.slow
def test_user_9_of_20_who_puts_each_pad_where_it_is_fitted_keeps_the_thumb_on_through_the_hold(
    tmp_path: Path, shared_calibrations: None
) -> None:
    # Driving the glove with the fitted postures themselves, this user's calibration put the
    # thumb's pad off the roller as the turn ended: its normal force was under 0.02 N in 72 %
    # of the hold's samples, 0.37 N on average (docs/skills.md). Placing each pad through
    # their own calibration (the script's user_task), the user keeps it on.
    script = starter_scripts()["rotate-cw"]
    demo = demonstrate(script, emulated_user(9, users=20), tmp_path / "demo.h5")
    assert demo.result
    off_share, mean_n = _thumb_hold(tmp_path / "demo.h5", demo.episode)
    assert off_share < 0.3
    assert mean_n > 1.0
    skill = extract(tmp_path / "demo.h5", demo.episode, name="rotate-cw")
    assert _state(skill, "thumb", skill.duration_s) is ContactState.FIXED
    score = score_phases(skill, script.expected(demo.hand))
    assert score.count_matches
    assert max(score.boundary_errors_s) <= 0.1


def _palm_distal_edge_z(world: World) -> float:
    """Where the palm's collision box ends towards the fingertips, palm frame z [m], from MuJoCo's model."""
    palm = world.model.geom("palm_col").id
    extent = np.abs(world.data.geom_xmat[palm].reshape(3, 3)) @ world.model.geom_size[palm]
    return float(world.data.geom_xpos[palm][2] + extent[2])


@pytest.mark.parametrize("seed, index", [(0, 0), (1, 1), (1, 5), (0, 19), (2, 10)])
def test_the_clockwise_roll_starts_and_ends_with_the_axis_over_the_palm(seed: int, index: int) -> None:
    # Rolled from the tripod, 4 mm inside the edge, the axis ended r β = 8.4 mm further on: past
    # the palm's edge, where the roller rests on the box's edge (docs/skills.md).
    hand = human_hand(emulated_user(index, seed=seed, users=20).profile)
    script = starter_scripts()["rotate-cw"]
    assert script.object_start_palm is not None
    edge_z = _palm_distal_edge_z(World(rotate.roller(), config=WorldConfig(hand=hand)))
    start = script.object_start_palm(hand)
    end = rotate.roller_start_palm(hand, rotate.CW_START_RAD + rotate.TURN_RAD)
    assert end[2] - start[2] == pytest.approx(TRIPOD_OBJECT_RADIUS_M * rotate.TURN_RAD)
    assert end[2] < edge_z - 0.003
    # The grip is the tripod rolled back, so the roll ends on the user's own tripod.
    np.testing.assert_allclose(end, hand.grasp_site_palm)
    grip = rotate.rolled_posture(hand, turn_rad=rotate.CW_START_RAD + rotate.TURN_RAD)
    assert hand.grasp_theta_rad is not None
    np.testing.assert_allclose(grip[:2], hand.grasp_theta_rad[:2], atol=np.deg2rad(0.5))


@pytest.mark.slow
def test_a_clockwise_roll_that_used_to_end_on_the_palms_edge_rests_on_its_face_and_matches_its_phases(
    tmp_path: Path, shared_calibrations: None
) -> None:
    # Seed 1's user 1: rolled from the tripod, the roller's axis passed the palm's edge at 2.20 s;
    # the palm's contacts there tilted 6.5° off its normal, pushed up to 0.87 μ N along the surface
    # and the middle slid at the end of the roll, a phase too many (docs/skills.md).
    script = starter_scripts()["rotate-cw"]
    palm_contacts: list[tuple[float, float, float]] = []
    axis_z: list[float] = []
    edge: list[float] = []

    def on_sample(world: World) -> None:
        if not edge:
            edge.append(_palm_distal_edge_z(world))
        axis_z.append(float(world.object_pose()[0][2]))
        palm = world.model.geom("palm_col").id
        for i in range(world.data.ncon):
            contact = world.data.contact[i]
            if palm not in (contact.geom1, contact.geom2):
                continue
            wrench = np.zeros(6)
            mujoco.mj_contactForce(world.model, world.data, i, wrench)
            normal = contact.frame[:3] * (1.0 if contact.geom1 == palm else -1.0)
            palm_contacts.append((float(normal[0]), wrench[0], float(np.hypot(wrench[1], wrench[2]))))

    demo = demonstrate(
        script, emulated_user(1, seed=1, users=20), tmp_path / "demo.h5", seed=1, on_sample=on_sample
    )
    assert demo.result
    assert max(axis_z) < edge[0] - 0.001
    contacts = np.array(palm_contacts)
    assert len(contacts) > 50  # the roller rests on the palm from its release to the end
    # Every palm contact pushes along the palm's normal (+x), within 1°, and inside its cone by 20 %.
    assert np.all(contacts[:, 0] > np.cos(np.deg2rad(1.0)))
    mu = rotate.roller().friction
    assert np.all(contacts[:, 2] <= 0.8 * mu * contacts[:, 1])
    skill = extract(tmp_path / "demo.h5", demo.episode, name="rotate-cw")
    score = score_phases(skill, script.expected(demo.hand))
    assert score.count_matches
    assert score.state_matches == score.contact_phases
    assert max(score.boundary_errors_s) <= 0.1
