"""Algorithm 1 (seed 001 §III-B) against a stand-in hand that offers only HandInterface."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from dexskill.control import TRIPOD_PRESHAPE, Direction, ForceRegulation
from dexskill.control.support import SupportMode
from dexskill.control.virtual_contact import (
    DeltaLaw,
    StepStatus,
    VirtualContactConfig,
    VirtualContactController,
    delta_d,
)
from dexskill.core.errors import ConfigError
from dexskill.hands import Finger, forward_kinematics
from dexskill.hands.allegro import LOWER_LIMITS, UPPER_LIMITS
from dexskill.hands.working_plane import plane_pose, to_plane
from tests.control.stand_in import STIFFNESS_N_PER_M, CarryingThumbHand, WallHand

F_D = 5.0
PRESSED_M = -F_D / STIFFNESS_N_PER_M  # walls this far inside the pads: every finger feels F_d
FINE = ForceRegulation(F_D, deadband_n=0.02)


def _pressed_hand() -> WallHand:
    return WallHand(TRIPOD_PRESHAPE, gap_m=PRESSED_M)


def test_the_controller_module_never_loads_the_simulator() -> None:
    code = (
        "import sys, dexskill.control.virtual_contact, dexskill.control.rotation_estimate, "
        "dexskill.control.grasp_monitor, dexskill.control.protocol, dexskill.control.delta_law, "
        "dexskill.control.virtual_contact_config, dexskill.control.pad_edge, "
        "dexskill.control.iteration_report, dexskill.control.rigid_motion, "
        "dexskill.control.contact_line_turn, dexskill.control.gibbs\n"
        "bad = sorted(m for m in sys.modules if m.startswith(('dexskill.sim', 'mujoco')))\n"
        "print(','.join(bad))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


# ---------------------------------------------------------------- the Δd law


def test_intended_law_moves_away_when_too_hard_and_closes_faster_when_too_soft() -> None:
    cfg = VirtualContactConfig(max_step_m=1.0)
    for e in (0.3, 0.8, 2.0):
        too_hard, too_soft = delta_d(e, cfg), delta_d(-e, cfg)
        assert too_hard == pytest.approx(-cfg.lambda_m_per_n * e)
        assert too_soft > 0 and too_soft > abs(too_hard)


def test_printed_law_changes_sign_at_minus_one_newton() -> None:
    cfg = VirtualContactConfig(law=DeltaLaw.PRINTED, max_step_m=1.0)
    assert delta_d(-0.5, cfg) < 0  # literally: a slightly-too-soft finger opens
    assert delta_d(-2.0, cfg) > 0
    assert delta_d(-1.0, cfg) == pytest.approx(0.0)


def test_every_step_is_bounded_and_the_deadband_holds_still() -> None:
    cfg = VirtualContactConfig()
    assert delta_d(-5.0, cfg) == pytest.approx(cfg.max_step_m)  # 2λ(5 + 25) = 60 mm unbounded
    assert delta_d(0.05, cfg) == 0.0


# ---------------------------------------------------------------- one iteration


def _plane_points(controller: VirtualContactController, finger: Finger) -> tuple[np.ndarray, np.ndarray]:
    T = plane_pose(finger, controller.q_command[finger.joints])
    p, _ = to_plane(T, controller.virtual_points[finger])
    thumb, _ = to_plane(T, controller.virtual_points[Finger.THUMB])
    return p, thumb


@pytest.mark.parametrize("direction", [Direction.CCW, Direction.CW])
def test_leading_fingers_step_zeta_perpendicular_to_the_thumb_in_the_commanded_sense(
    direction: Direction,
) -> None:
    hand = _pressed_hand()
    controller = VirtualContactController(hand, TRIPOD_PRESHAPE)
    before = controller.virtual_points
    seg = {f: _plane_points(controller, f) for f in (Finger.INDEX, Finger.MIDDLE)}
    report = controller.iterate(direction)
    assert report.status is StepStatus.MOVED
    after = controller.virtual_points
    zeta = controller.config.zeta_m
    for finger in (Finger.INDEX, Finger.MIDDLE):
        p0, thumb = seg[finger]
        p1, _ = _plane_points(controller, finger)
        step = p1 - p0
        assert np.linalg.norm(step) == pytest.approx(zeta, rel=1e-6)
        assert abs(step @ (thumb - p0)) < 1e-9  # perpendicular to the segment to the thumb
        # The finger turns about the thumb in the commanded sense about the palm's +y.
        r = before[finger] - before[Finger.THUMB]
        turn = np.cross(r, after[finger] - before[finger])[1]
        assert np.sign(turn) == direction.value
    # Within the deadband the thumb keeps its point, the supporting finger.
    np.testing.assert_allclose(after[Finger.THUMB], before[Finger.THUMB], atol=1e-12)
    # The hand really was commanded to those points.
    kin = forward_kinematics(hand.joint_positions())
    from dexskill.hands.working_plane import default_tool_point

    for finger in (Finger.INDEX, Finger.MIDDLE, Finger.THUMB):
        np.testing.assert_allclose(kin.point(finger, default_tool_point(finger)), after[finger], atol=1e-9)


def test_stop_holds_the_points_and_only_regulates_force() -> None:
    hand = _pressed_hand()
    controller = VirtualContactController(hand, TRIPOD_PRESHAPE)
    before = controller.virtual_points
    report = controller.iterate(Direction.STOP)
    assert report.status is StepStatus.HELD
    for finger, point in controller.virtual_points.items():
        np.testing.assert_allclose(point, before[finger], atol=1e-12)


def test_force_errors_are_regulated_away_and_a_weak_grip_waits_before_turning() -> None:
    hand = WallHand(TRIPOD_PRESHAPE, gap_m=-2.0 / STIFFNESS_N_PER_M)  # every finger starts at 2 N
    controller = VirtualContactController(hand, TRIPOD_PRESHAPE)
    history = [controller.iterate(Direction.CCW) for _ in range(40)]
    assert history[0].status is StepStatus.WEAK_GRIP  # 2 N < weak_grip_n: no turn yet, only closing
    assert "too weak" in history[0].reason
    assert history[-1].status is StepStatus.MOVED
    for finger in (Finger.INDEX, Finger.MIDDLE):
        assert hand.force(finger) == pytest.approx(F_D, abs=0.25), finger
    # The supporting thumb regulates only outside its wider deadband.
    band = controller.config.support_deadband_n
    assert band is not None
    assert abs(hand.force(Finger.THUMB) - F_D) <= band + 0.25


def test_turning_ends_at_the_workspace_limit_and_never_commands_beyond_a_joint_limit() -> None:
    hand = _pressed_hand()
    controller = VirtualContactController(hand, TRIPOD_PRESHAPE)
    statuses = []
    for _ in range(400):
        report = controller.iterate(Direction.CW)
        statuses.append(report.status)
        q = hand.joint_positions()
        assert np.all(q >= LOWER_LIMITS - 1e-9) and np.all(q <= UPPER_LIMITS + 1e-9)
        if report.status is StepStatus.WORKSPACE_LIMIT:
            break
    assert statuses[-1] is StepStatus.WORKSPACE_LIMIT, "400 mm of turning never met a limit"
    assert report.blocked and "workspace" in report.reason
    commands = hand.commands
    assert controller.iterate(Direction.CW).status is StepStatus.WORKSPACE_LIMIT
    assert hand.commands == commands  # a blocked step sends nothing


def test_a_force_above_the_ceiling_backs_that_finger_off_without_turning() -> None:
    hand = _pressed_hand()
    point, normal = hand.walls[Finger.INDEX]
    hand.walls[Finger.INDEX] = (point - 0.025 * normal, normal)  # 15 N on the index
    controller = VirtualContactController(hand, TRIPOD_PRESHAPE)
    before = controller.virtual_points
    report = controller.iterate(Direction.CCW)
    assert report.status is StepStatus.FORCE_CEILING
    assert report.blocked == (Finger.INDEX,)
    after = controller.virtual_points
    d_before = np.linalg.norm(before[Finger.INDEX] - before[Finger.THUMB])
    d_after = np.linalg.norm(after[Finger.INDEX] - after[Finger.THUMB])
    assert d_after - d_before == pytest.approx(controller.config.backoff_m, rel=0.05)
    np.testing.assert_allclose(after[Finger.MIDDLE], before[Finger.MIDDLE], atol=1e-12)
    assert hand.force(Finger.INDEX) < 15.0


def test_one_lost_touch_holds_the_grip_without_turning_and_two_stop_the_controller() -> None:
    hand = _pressed_hand()
    controller = VirtualContactController(hand, TRIPOD_PRESHAPE)
    assert controller.iterate(Direction.CCW).status is StepStatus.MOVED
    del hand.walls[Finger.MIDDLE]  # the object left the middle finger
    reports = [controller.iterate(Direction.CCW) for _ in range(controller.config.lost_iterations + 2)]
    lost_at = next(i for i, r in enumerate(reports) if r.status is StepStatus.TOUCH_LOST)
    assert lost_at == controller.config.lost_iterations - 1
    assert reports[lost_at].blocked == (Finger.MIDDLE,)
    assert not controller.stopped
    # From then on nothing turns: the middle keeps its point, index and thumb only regulate.
    before = controller.virtual_points
    report = controller.iterate(Direction.CCW)
    assert report.status is StepStatus.TOUCH_LOST
    after = controller.virtual_points
    np.testing.assert_allclose(after[Finger.MIDDLE], before[Finger.MIDDLE], atol=1e-12)
    d_before = np.linalg.norm(before[Finger.INDEX] - before[Finger.THUMB])
    d_after = np.linalg.norm(after[Finger.INDEX] - after[Finger.THUMB])
    shift = np.linalg.norm(after[Finger.INDEX] - before[Finger.INDEX])
    assert shift == pytest.approx(abs(d_before - d_after), abs=1e-9)  # along the line to the thumb: no ζ
    del hand.walls[Finger.INDEX]  # then the index too: no grip is left to hold
    reports = [controller.iterate(Direction.STOP) for _ in range(controller.config.lost_iterations + 1)]
    assert reports[-1].status is StepStatus.CONTACT_LOST and controller.stopped
    commands = hand.commands
    assert controller.iterate(Direction.CCW).status is StepStatus.CONTACT_LOST
    assert hand.commands == commands


def test_bad_configuration_and_commands_are_refused() -> None:
    with pytest.raises(ConfigError, match="force_ceiling_n"):
        VirtualContactConfig(force_ceiling_n=4.0)
    with pytest.raises(ConfigError, match="zeta_m"):
        VirtualContactConfig(zeta_m=0.0)
    beyond = TRIPOD_PRESHAPE.copy()
    beyond[1] = UPPER_LIMITS[1] + 0.1
    with pytest.raises(ConfigError, match="limit"):
        VirtualContactController(_pressed_hand(), beyond)
    with pytest.raises(ConfigError, match="direction"):
        Direction.parse("sideways")


# ---------------------------------------------------------------- the supporting thumb


def test_balance_of_parallel_fingers_is_their_sum_and_of_spread_ones_less() -> None:
    from dexskill.control.support import balance_force
    from dexskill.control.touch import SensedContact

    def contact(finger: Finger, normal: list[float], force: float) -> SensedContact:
        n = np.array(normal, dtype=float) / np.linalg.norm(normal)
        return SensedContact(finger, np.zeros(3), n, np.zeros(3), force, False)

    down, up = [0.0, 0.0, -1.0], [0.0, 0.0, 1.0]
    parallel = {Finger.INDEX: contact(Finger.INDEX, down, 5), Finger.MIDDLE: contact(Finger.MIDDLE, down, 4)}
    assert balance_force({**parallel, Finger.THUMB: contact(Finger.THUMB, up, 5)}) == pytest.approx(9.0)
    s, c = np.sin(np.radians(60)), np.cos(np.radians(60))
    spread = {
        Finger.INDEX: contact(Finger.INDEX, [0, s, -c], 5),
        Finger.MIDDLE: contact(Finger.MIDDLE, [0, -s, -c], 5),
        Finger.THUMB: contact(Finger.THUMB, up, 5),
    }
    assert balance_force(spread) == pytest.approx(5.0)  # three normals 120° apart
    assert balance_force({**spread, Finger.MIDDLE: None}) is None


def test_a_balancing_thumb_settles_where_the_fingers_push_it() -> None:
    from dexskill.control.support import SupportMode

    hand = _pressed_hand()
    cfg = VirtualContactConfig(support=SupportMode.BALANCE, support_deadband_n=None)
    controller = VirtualContactController(hand, TRIPOD_PRESHAPE, cfg)
    for _ in range(60):
        controller.iterate(Direction.STOP)
    # The balance computed here from the pads' own normals, independently of the controller's touch model.
    kin = forward_kinematics(hand.joint_positions())
    n = {f: kin.T_palm_pad(f)[:3, 2] for f in (Finger.INDEX, Finger.MIDDLE, Finger.THUMB)}
    push = hand.force(Finger.INDEX) * n[Finger.INDEX] + hand.force(Finger.MIDDLE) * n[Finger.MIDDLE]
    expected = float(-(push @ n[Finger.THUMB]))
    assert expected > 6.0  # these fingers push the thumb harder than F_d
    assert hand.force(Finger.THUMB) == pytest.approx(expected, abs=0.3)
    assert hand.force(Finger.INDEX) == pytest.approx(F_D, abs=0.2)


def test_a_holding_thumb_keeps_its_point_whatever_it_feels() -> None:
    from dexskill.control.support import SupportMode

    hand = WallHand(TRIPOD_PRESHAPE, gap_m=-2.0 / STIFFNESS_N_PER_M)  # every finger at 2 N
    controller = VirtualContactController(
        hand, TRIPOD_PRESHAPE, VirtualContactConfig(support=SupportMode.HOLD)
    )
    start = controller.virtual_points[Finger.THUMB]
    for _ in range(10):
        controller.iterate(Direction.CCW)
    np.testing.assert_allclose(controller.virtual_points[Finger.THUMB], start, atol=1e-12)
    assert hand.force(Finger.INDEX) > 2.5  # the others did close


def test_a_contact_rolling_off_its_pad_ends_the_turn_but_not_the_reverse() -> None:
    hand = _pressed_hand()
    controller = VirtualContactController(hand, TRIPOD_PRESHAPE)
    statuses = []
    # The index contact rolls towards the tip end of its pad while the hand turns clockwise.
    for rows in [slice(3, 7)] * 6 + [slice(4, 8)] * 2 + [slice(6, 8)] * 2 + [slice(7, 8)] * 2:
        hand.lit_rows[Finger.INDEX] = rows
        statuses.append(controller.iterate(Direction.CW).status)
    assert StepStatus.SENSOR_EDGE in statuses
    first = statuses.index(StepStatus.SENSOR_EDGE)
    assert all(s is StepStatus.MOVED for s in statuses[:first])
    report = controller.iterate(Direction.CW)
    assert report.status is StepStatus.SENSOR_EDGE and report.blocked == (Finger.INDEX,)
    # Turning back rolls the contact inwards: allowed.
    hand.lit_rows[Finger.INDEX] = slice(5, 8)
    assert controller.iterate(Direction.CCW).status is StepStatus.MOVED


@pytest.mark.parametrize(("base", "share"), [(1.0, 1.0), (0.5, 1.4)])
def test_shared_load_leaves_every_finger_equally_far_from_f_d(base: float, share: float) -> None:
    """A thumb that carries base + share × the leading push: with share_load all three miss F_d alike."""
    hand = CarryingThumbHand(base, share, gap_m=PRESSED_M, held=True)
    config = VirtualContactConfig(share_load=True, support=SupportMode.HOLD, regulation=FINE)
    controller = VirtualContactController(hand, TRIPOD_PRESHAPE, config)
    for _ in range(80):
        controller.iterate(Direction.STOP)
    lead = (2 * F_D - base) / (1.0 + share)  # the fixed point of 2 F_d / (1 + F_T / F_lead)
    for finger in (Finger.INDEX, Finger.MIDDLE):
        assert hand.force(finger) == pytest.approx(lead, abs=0.1), finger
    assert hand.force(Finger.THUMB) - F_D == pytest.approx(F_D - lead, abs=0.15)
    unshared = VirtualContactController(
        CarryingThumbHand(base, share, gap_m=PRESSED_M, held=True),
        TRIPOD_PRESHAPE,
        VirtualContactConfig(support=SupportMode.HOLD, regulation=FINE),
    )
    assert all(unshared.leading_target_n(unshared.forces(), f) == F_D for f in (Finger.INDEX, Finger.MIDDLE))


def test_the_one_load_sharing_guard_serves_both_controllers() -> None:
    """load_shared_targets: 2 F_d / (1 + c) on the mean target, or each caller's fallback without touch."""
    from dexskill.control.support import load_shared_targets, shared_leading_target

    regulation = ForceRegulation((4.0, 6.0, 5.0))
    forces = {Finger.INDEX: 4.0, Finger.MIDDLE: 5.0, Finger.THUMB: 9.0}
    shared = load_shared_targets(forces, regulation, contact_floor_n=0.3, otherwise_n={})
    assert list(shared) == [Finger.INDEX, Finger.MIDDLE]
    assert shared[Finger.INDEX] == shared_leading_target(9.0, [4.0, 5.0], 4.5)
    assert shared[Finger.MIDDLE] == shared_leading_target(9.0, [4.0, 5.0], 5.5)
    # Without touch on one finger each caller's fallback stands: the closing routine's last targets,
    # the rotation controller's F_d.
    kept = {Finger.INDEX: 3.3, Finger.MIDDLE: 4.4}
    lifted = forces | {Finger.MIDDLE: 0.25}
    assert load_shared_targets(lifted, regulation, contact_floor_n=0.3, otherwise_n=kept) == kept
    assert load_shared_targets(lifted, regulation, contact_floor_n=0.2, otherwise_n=kept) != kept


def test_the_weak_grip_limit_follows_each_finger_s_target_unless_given() -> None:
    assert VirtualContactConfig().weak_grip_threshold_n(F_D) == pytest.approx(F_D - 1.5)
    assert VirtualContactConfig().weak_grip_threshold_n(3.0) == pytest.approx(1.5)
    assert VirtualContactConfig().weak_grip_threshold_n(1.0) == pytest.approx(0.3)  # the contact floor
    assert VirtualContactConfig(weak_grip_n=2.0).weak_grip_threshold_n(F_D) == 2.0
    with pytest.raises(ConfigError, match="weak_grip_n"):
        VirtualContactConfig(weak_grip_n=5.0)
    # A finger 1.6 N below F_d stops the turn; 1.4 N below does not.
    for below, status in ((1.6, StepStatus.WEAK_GRIP), (1.4, StepStatus.MOVED)):
        hand = WallHand(TRIPOD_PRESHAPE, gap_m=-(F_D - below) / STIFFNESS_N_PER_M)
        assert VirtualContactController(hand, TRIPOD_PRESHAPE).iterate(Direction.CW).status is status


def test_a_shared_load_or_a_low_thumb_target_does_not_stop_every_turn() -> None:
    """The leading fingers aiming at 2 F_d / (1 + c) well below F_d − 1.5 N still turn."""
    hand = CarryingThumbHand(0.0, 2.0, gap_m=PRESSED_M, held=True)  # c = 2: they aim at 3.33 N
    config = VirtualContactConfig(share_load=True, support=SupportMode.HOLD, regulation=FINE)
    controller = VirtualContactController(hand, TRIPOD_PRESHAPE, config)
    for _ in range(80):
        controller.iterate(Direction.STOP)  # settle at the shared target first
    for finger in (Finger.INDEX, Finger.MIDDLE):
        assert hand.force(finger) == pytest.approx(2 * F_D / 3, abs=0.1)  # below F_d − 1.5 N
    history = [controller.iterate(Direction.CW) for _ in range(3)]
    assert all(r.status is StepStatus.MOVED for r in history), [r.reason for r in history]
    low_thumb = VirtualContactConfig(regulation=ForceRegulation((F_D, F_D, 3.0)))
    hand = WallHand(TRIPOD_PRESHAPE, gap_m=PRESSED_M)
    hand.walls[Finger.THUMB] = (
        hand.walls[Finger.THUMB][0] + (2.0 / STIFFNESS_N_PER_M) * hand.walls[Finger.THUMB][1],
        hand.walls[Finger.THUMB][1],
    )  # the thumb reads 3 N: on its own target
    assert hand.force(Finger.THUMB) == pytest.approx(3.0)
    assert VirtualContactController(hand, TRIPOD_PRESHAPE, low_thumb).iterate(Direction.CW).status is (
        StepStatus.MOVED
    )


def test_a_finger_whose_point_reached_the_thumbs_holds_it_instead_of_failing() -> None:
    # A finger that closed all the way onto the thumb's point without feeling the object has no
    # direction to move along; the controller keeps its point rather than raising.
    hand = _pressed_hand()
    controller = VirtualContactController(hand, TRIPOD_PRESHAPE)
    controller._points[Finger.INDEX] = controller._points[Finger.THUMB].copy()
    middle_before, _ = _plane_points(controller, Finger.MIDDLE)
    report = controller.iterate(Direction.CW)  # raised ConfigError ("coincides") before
    assert report.status is StepStatus.MOVED
    assert all(np.all(np.isfinite(p)) for p in controller.virtual_points.values())
    middle_after, _ = _plane_points(controller, Finger.MIDDLE)  # the other finger turns as ever
    assert np.linalg.norm(middle_after - middle_before) == pytest.approx(controller.config.zeta_m, rel=1e-6)


def test_a_settle_holds_until_every_finger_clears_its_weak_grip_then_turns() -> None:
    hand = WallHand(TRIPOD_PRESHAPE, gap_m=-2.0 / STIFFNESS_N_PER_M)  # every finger starts at 2 N
    controller = VirtualContactController(hand, TRIPOD_PRESHAPE, VirtualContactConfig(settle_iterations=10))
    history = [controller.iterate(Direction.CCW) for _ in range(12)]
    first_turn = next(i for i, r in enumerate(history) if r.status is StepStatus.MOVED)
    assert 0 < first_turn <= 10
    for report in history[:first_turn]:
        assert report.status is StepStatus.HELD and "settling" in report.reason
        assert min(report.forces_n.values()) < 5.0 - 1.5  # each held iteration had a weak finger
    assert min(history[first_turn].forces_n.values()) >= 5.0 - 1.5  # and the first turn none
    assert all(r.status is not StepStatus.WEAK_GRIP for r in history)


def test_a_settle_that_runs_out_ends_on_the_weak_grip_and_a_reversal_settles_again() -> None:
    hand = WallHand(TRIPOD_PRESHAPE, gap_m=-1.0 / STIFFNESS_N_PER_M)  # 1 N: two settle iterations do not do
    controller = VirtualContactController(hand, TRIPOD_PRESHAPE, VirtualContactConfig(settle_iterations=2))
    statuses = [controller.iterate(Direction.CW).status for _ in range(3)]
    assert statuses == [StepStatus.HELD, StepStatus.HELD, StepStatus.WEAK_GRIP]
    assert controller.iterate(Direction.CCW).status is StepStatus.HELD  # a new direction settles anew
    with pytest.raises(ConfigError, match="settle_iterations"):
        VirtualContactConfig(settle_iterations=-1)


def test_a_statics_thumb_under_a_shared_load_balances_what_the_leading_fingers_aim_at() -> None:
    """With ``share_load`` the leading fingers aim below F_d; a statics thumb pressing for their F_d
    would ask a grip the three cannot reach together. Its target scales with their aims."""
    from dexskill.control.force_regulation import ThumbTarget

    statics = ForceRegulation(F_D, deadband_n=0.02, thumb=ThumbTarget.STATICS)
    hand = CarryingThumbHand(0.0, 2.0, gap_m=PRESSED_M, held=True)  # c = 2: they aim at 3.33 N
    shared = VirtualContactController(
        hand, TRIPOD_PRESHAPE, VirtualContactConfig(share_load=True, regulation=statics)
    )
    alone = VirtualContactController(
        CarryingThumbHand(0.0, 2.0, gap_m=PRESSED_M, held=True),
        TRIPOD_PRESHAPE,
        VirtualContactConfig(regulation=statics),
    )
    report, own = shared.iterate(Direction.STOP), alone.iterate(Direction.STOP)
    aims = [report.targets_n[f] for f in (Finger.INDEX, Finger.MIDDLE)]
    assert aims == pytest.approx([2 * F_D / 3] * 2, abs=1e-9)
    assert [own.targets_n[f] for f in (Finger.INDEX, Finger.MIDDLE)] == [F_D, F_D]
    # Both read the same normals (the same hand, the same first step); the balance is linear in
    # the leading forces, so the thumb's target shrinks by their ratio.
    assert report.targets_n[Finger.THUMB] == pytest.approx(
        own.targets_n[Finger.THUMB] * aims[0] / F_D, rel=1e-9
    )
