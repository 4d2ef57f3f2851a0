"""The viewer in a real browser (headless Chromium): replay scrubbed to a pose, the console driving a run.

Few and fast: one replay page and one live page. Screenshots go to out/viewer-tests/.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest

from dexskill.cli.view import LiveHook
from dexskill.control import Direction
from dexskill.control.force_regulation import REGULATED_FINGERS
from dexskill.control.virtual_contact import VirtualContactConfig, VirtualContactController
from dexskill.core.errors import ConfigError
from dexskill.experiments.acquisition import acquisition_world
from dexskill.hands import human_hand
from dexskill.hands.allegro import FINGERS, Finger, forward_kinematics
from dexskill.hands.human import UserProfile
from dexskill.sim import World, WorldConfig, load_object
from dexskill.viewer import BindAddress, LiveView, open_replay
from dexskill.viewer.console import FORCE_LABEL
from dexskill.viewer.frame_slot import MAX_VALUES
from dexskill.viewer.plots import GRASP_QUALITY_PLOT, ROTATION_PLOT, PlotSpec
from tests.viewer.browser import ARTIFACTS, canvas_contrast, open_page, scene_box, set_number, wait_for
from tests.viewer.conftest import SERIES_EVERY, recorded_virtual

PORT = 8931


def test_the_replay_renders_and_a_scrubbed_time_shows_the_recorded_pose(
    browser: Any, recording: Path
) -> None:
    with open_replay(recording, address=BindAddress(port=PORT)) as replay:
        page = open_page(browser, replay.url)
        page.get_by_role("button", name="play").wait_for()
        page.wait_for_timeout(1500)  # three.js draws the first frames
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        # A clip of the page: an element's own screenshot waits seconds for three.js to stop animating.
        box = scene_box(page)
        shot = page.screenshot(path=str(ARTIFACTS / "replay-canvas.png"), clip=box)
        spread, colours = canvas_contrast(shot)
        assert spread > 10.0 and colours > 50, (
            f"the 3-D canvas looks blank: std {spread:.1f}, {colours} colours"
        )

        step = 25
        set_number(page, "t [s]", float(replay.stream.t_s[step]))
        wait_for(lambda: replay.shown_index == step, 10.0, f"the page's scrub to step {step}")
        recorded = replay.stream.step(step)
        fk = forward_kinematics(recorded.q)
        for finger in FINGERS:
            position, _ = replay.scene.body_pose(f"/world/{finger.label}_link3")
            np.testing.assert_allclose(position, fk.p_palm_link[finger.value, 3], atol=1e-6)
        position, wxyz = replay.scene.body_pose("/world/object")
        np.testing.assert_allclose(position, recorded.object_pos, atol=1e-6)
        np.testing.assert_allclose(np.abs(wxyz @ recorded.object_quat), 1.0, atol=1e-6)
        # The recorded P_i of the series' last row before the step, not the commanded joints' pads.
        row = (step // SERIES_EVERY) * SERIES_EVERY
        expected = recorded_virtual(row, replay.stream.step(row).q_cmd)
        shown = replay.scene.virtual_shown
        assert shown is not None
        np.testing.assert_array_equal(shown.points_palm, expected.points_palm)
        # The page holds points as float16: within 0.1 mm, where the rows lie 4 mm apart.
        np.testing.assert_allclose(replay.scene.virtual_points_drawn, expected.points_palm, atol=1e-4)
        # The page's turn plot holds the recorded truth and estimate.
        assert replay.rotation_plot is not None and replay.stream.rotation is not None
        np.testing.assert_array_equal(replay.rotation_plot.values, replay.stream.rotation[1])
        page.screenshot(path=str(ARTIFACTS / "replay-page.png"))
        page.close()


def _run_values(k: int) -> tuple[float, ...]:
    """What the stand-in run plots at its iteration ``k``: ε, margin, truth, estimate (a rotation's order)."""
    return (0.001 * k, 0.002 * k, 0.003 * k, 0.004 * k)


class _Run:
    """A stand-in for a run's loop: steps the world and takes the console's commands, as run_rotation does."""

    def __init__(self, view: LiveView, world: World) -> None:
        self.view, self.world = view, world
        self.seen: list[tuple[float, Direction]] = []
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def _loop(self) -> None:
        for k, direction in enumerate(self.view.console.directions()):
            self.seen.append((time.time(), direction))  # the wall clock the page's Date.now() reads
            self.world.step(1)
            self.view.offer(self.world, values=_run_values(k))
            time.sleep(0.002)  # a run's iteration; the pause leaves the page's threads the interpreter

    def first_after(self, t0: float, direction: Direction) -> float | None:
        return next((t for t, d in list(self.seen) if t >= t0 and d is direction), None)


@pytest.fixture(scope="module")
def live(browser: Any) -> Iterator[tuple[LiveView, World, _Run, Any]]:
    world = World(None, config=WorldConfig(compiled=False))
    view = LiveView(world, address=BindAddress(port=PORT + 1), plots=(GRASP_QUALITY_PLOT, ROTATION_PLOT))
    # A rotation controller on the open hand: bound, never iterated (there is nothing to turn).
    view.bind(VirtualContactController(world, world.q_target, VirtualContactConfig()))
    run = _Run(view, world)
    page = open_page(browser, view.url)
    page.get_by_role("button", name="cw", exact=True).wait_for()
    yield view, world, run, page
    page.screenshot(path=str(ARTIFACTS / "live-page.png"))
    page.get_by_role("button", name="release").click()
    run.thread.join(timeout=10)
    page.close()
    view.close()


def test_pressing_cw_reverses_the_running_direction_within_0_2_s(
    live: tuple[LiveView, World, _Run, Any],
) -> None:
    view, _world, run, page = live
    page.get_by_role("button", name="ccw", exact=True).click()
    wait_for(lambda: view.console.direction is Direction.CCW, 5.0, "ccw")
    cw = page.get_by_role("button", name="cw", exact=True)
    # The click's time is taken in the page, so that Playwright's own dispatch is not counted.
    cw.evaluate(
        "b => b.addEventListener('click', () => { window.cwClickedMs = Date.now(); }, {capture: true})"
    )
    cw.click()
    clicked = page.evaluate("window.cwClickedMs") / 1000.0
    wait_for(lambda: run.first_after(clicked, Direction.CW) is not None, 2.0, "the run turning cw")
    latency_s = run.first_after(clicked, Direction.CW) - clicked  # type: ignore[operator]
    assert latency_s < 0.2, f"cw reached the run {latency_s:.3f} s after the click"


def test_a_slider_moves_its_joint(live: tuple[LiveView, World, _Run, Any]) -> None:
    _view, world, _run, page = live
    joint, target_rad = 1, 1.0
    start_rad = float(world.joint_positions()[joint])
    page.get_by_text("Joints [rad]", exact=True).click()
    set_number(page, "index 1", target_rad)
    wait_for(lambda: world.q_target[joint] == pytest.approx(target_rad), 5.0, "the slider's command")
    wait_for(
        lambda: abs(world.joint_positions()[joint] - target_rad) < 0.5 * abs(start_rad - target_rad),
        10.0,
        "the joint moving halfway to the slider's value",
    )
    others = np.delete(world.q_target, joint)
    np.testing.assert_array_equal(others, np.delete(world.hand.home_pose, joint))


def test_the_grip_force_target_sets_the_controller_s_f_d_of_index_and_middle(
    live: tuple[LiveView, World, _Run, Any],
) -> None:
    view, _world, _run, page = live
    controller = view.console.controller
    assert controller is not None
    thumb_n = controller.config.regulation.targets_n[2]
    set_number(page, FORCE_LABEL, 7.0)
    wait_for(lambda: controller.config.regulation.targets_n[0] == pytest.approx(7.0), 5.0, "the new F_d")
    assert controller.config.regulation.targets_n == pytest.approx((7.0, 7.0, thumb_n))
    # What the controller's next iteration aims at, read through its own decision.
    forces = dict.fromkeys(REGULATED_FINGERS, 0.0)
    assert controller.leading_target_n(forces, Finger.MIDDLE) == pytest.approx(7.0)


def test_the_virtual_contacts_drawn_are_the_controller_s(live: tuple[LiveView, World, _Run, Any]) -> None:
    """Two paths: the controller's own P_i and the pads of its commanded joints; Π_i from the kinematics."""
    view, _world, _run, _page = live
    controller = view.console.controller
    assert controller is not None
    wait_for(lambda: view.scene.virtual_shown is not None, 5.0, "the virtual contacts drawn")
    expected = np.array([controller.virtual_points[f] for f in REGULATED_FINGERS])
    shown = view.scene.virtual_shown
    assert shown is not None
    np.testing.assert_allclose(shown.points_palm, expected, atol=1e-12)
    np.testing.assert_allclose(view.scene.virtual_points_drawn, expected, atol=1e-4)  # float16 on the page
    kin = forward_kinematics(controller.q_command)
    for k, finger in enumerate(REGULATED_FINGERS):
        centre, wxyz = view.scene.plane_pose(k)
        T = kin.T_palm_plane(finger)
        # The square lies in Π_i: its centre has no component along the plane's normal (y).
        assert abs((T[:3, :3].T @ (centre - T[:3, 3]))[1]) < 1e-9
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, wxyz)
        np.testing.assert_allclose(R.reshape(3, 3), T[:3, :3], atol=1e-6)


def test_the_assistant_s_world_is_shown_live_and_its_next_world_replaces_it(browser: Any) -> None:
    """``assist --view``: the hook sees each demonstration's world (a human hand) and is fed each step."""
    hand = human_hand(UserProfile(name="viewer-test", hand_length_m=0.19))
    first = acquisition_world(load_object("bottle"), np.random.default_rng(0), hand=hand)
    hook = LiveHook(BindAddress(port=PORT + 2))
    try:
        hook.attach(first)
        assert hook.view is not None
        page = open_page(browser, hook.view.url)
        second = acquisition_world(None, np.random.default_rng(1), hand=hand)
        hook.attach(second)  # the next demonstration, on the same page
        second.step(1)
        view = hook.view

        def drawn() -> bool:
            hook.offer_attached()
            return view.drawn > 0

        wait_for(drawn, 5.0, "a frame drawn")
        assert view.model is second.model and view.scene.nbody == second.model.nbody
        position, _ = view.scene.body_pose("/world/index_link3")
        np.testing.assert_allclose(position, second.data.xpos[second.model.body("index_link3").id], atol=1e-9)
        assert view.scene.virtual_shown is None  # no P_i for a human hand without a controller
        wait_for(lambda: view.n_clients() == 1, 10.0, "the page connected across the switch")
        page.close()
    finally:
        hook.close()


def test_the_run_s_plots_take_their_own_values_of_a_frame(live: tuple[LiveView, World, _Run, Any]) -> None:
    """ε and the margin, then the turn: each plot gets its labels' share of the values, in order."""
    view, _world, _run, _page = live
    wait_for(lambda: len(view.scene.plot_values(ROTATION_PLOT.title)) >= 3, 10.0, "three plotted frames")
    quality = view.scene.plot_values(GRASP_QUALITY_PLOT.title)
    turn = view.scene.plot_values(ROTATION_PLOT.title)
    n = min(len(quality), len(turn))
    k = np.rint(quality[:n, 0] / 0.001)
    np.testing.assert_allclose(quality[:n], np.array([_run_values(int(i))[:2] for i in k]), atol=1e-12)
    np.testing.assert_allclose(turn[:n], np.array([_run_values(int(i))[2:] for i in k]), atol=1e-12)


def test_more_plotted_series_than_a_frame_carries_are_refused_before_a_page_starts() -> None:
    world = World(None, config=WorldConfig(compiled=False))
    many = PlotSpec("many", tuple(f"s{i}" for i in range(MAX_VALUES + 1)))
    with pytest.raises(ConfigError, match=f"9 series, at most {MAX_VALUES}"):
        LiveView(world, plots=(many,))
