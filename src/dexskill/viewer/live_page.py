"""The live page's own process: :func:`serve_page` runs the viser server and draws the frames of a run.

:class:`~dexskill.viewer.live.LiveView` starts it (multiprocessing, spawn), so
the page's drawing and viser's bookkeeping hold another interpreter's lock, not
the simulation's. Frames come through a :class:`~dexskill.viewer.frame_slot.FrameSlot`
(the newest only); the console's inputs go back, and a new world, a notice for
the console and the tests' questions come in, over one pipe. The process ignores
Ctrl-C (the run ends it) and ends when the pipe closes, so that it never outlives the run.
"""

from __future__ import annotations

import contextlib
import enum
import signal
import sys
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

import mujoco
import numpy as np

from dexskill.hands.allegro import FINGERS
from dexskill.hands.hand_model import HandModel
from dexskill.viewer.address import BindAddress
from dexskill.viewer.console import ConsoleNotice
from dexskill.viewer.console_panel import ConsolePanel
from dexskill.viewer.frame_slot import CLIENTS, DRAWN, FrameSlot, LiveFrame
from dexskill.viewer.plots import PlotSpec, TimePlot
from dexskill.viewer.scene import SceneView
from dexskill.viewer.server import ViewerServer
from dexskill.viewer.tactile_panel import tactile_panel

PLOT_EVERY = 3
"""The plots, the joints' readout and the tactile panel are redrawn every this many frames."""
MIN_MOVE_M = 1e-4
"""A body moved less than this since it was last sent is not sent again [m] (0.1 mm)."""
MIN_TURN_RAD = 1e-3
"""Nor one turned less than this [rad]."""


class PageCommand(enum.Enum):
    """What the simulation's side sends the page's process, with its payload."""

    WORLD = "world"
    """Draw another world: (generation, model, allegro)."""
    NOTICE = "notice"
    """A :class:`~dexskill.viewer.console.ConsoleNotice` for the console."""
    ASK = "ask"
    """A question about the scene drawn: (:class:`SceneQuery`, arguments), answered by :class:`PageAnswer`."""
    STOP = "stop"
    """End the page."""


class SceneQuery(enum.Enum):
    """What may be asked about the scene drawn (:class:`~dexskill.viewer.scene.SceneView`'s readers)."""

    BODY_POSE = "body_pose"
    BODY_NAMES = "body_names"
    PLANE_POSE = "plane_pose"
    VIRTUAL_POINTS_DRAWN = "virtual_points_drawn"
    VIRTUAL_SHOWN = "virtual_shown"
    NBODY = "nbody"
    PLOT_VALUES = "plot_values"


@dataclass(frozen=True)
class PageReady:
    """The page serves: the port it bound."""

    port: int


@dataclass(frozen=True)
class PageFailed:
    """The page could not start: the error, raised again on the simulation's side."""

    error: BaseException


@dataclass(frozen=True)
class PageAnswer:
    """The answer to a :data:`PageCommand.ASK`."""

    value: Any


@dataclass(frozen=True)
class PageSetup:
    """What the page's process is started with.

    Attributes:
        slot_name: the frame slot's shared-memory name.
        address: where to serve.
        model: the world's model, whose geoms are drawn.
        allegro: its hand is the Allegro (its commanded joints give P_i).
        hand: the hand, for the console's sliders.
        plots: the run's own plots, fed in order by a frame's values.
        poll_s: how long the page waits before it looks for a new frame again [s].
    """

    slot_name: str
    address: BindAddress
    model: mujoco.MjModel
    allegro: bool
    hand: HandModel
    plots: Sequence[PlotSpec]
    poll_s: float


class LivePage:
    """The page of a live run, in its own process.

    Args:
        conn: the pipe to the simulation's side.
        setup: what to serve and draw.
    """

    def __init__(self, conn: Connection, setup: PageSetup) -> None:
        self._conn = conn
        self._send_lock = threading.Lock()
        self._lock = threading.Lock()
        """Held while the scene changes: drawing, a new world, a question."""
        self._stop = threading.Event()
        self._poll_s = setup.poll_s
        self._generation = 0
        self._slot = FrameSlot(setup.slot_name)
        self.server = ViewerServer(setup.address, label="dexskill: live")
        gui = self.server.viser.gui
        self.scene = SceneView(
            self.server.viser,
            setup.model,
            allegro=setup.allegro,
            min_move_m=MIN_MOVE_M,
            min_turn_rad=MIN_TURN_RAD,
        )
        self.console = ConsolePanel(gui, setup.hand, self.send)
        with gui.add_folder("Plots"):
            self.force_plot = TimePlot(
                gui,
                "tactile force [N] and targets (dashed)",
                [f.label for f in FINGERS] + ["target"],
                dashed=["target"],
            )
            self.joint_plot = TimePlot(
                gui,
                "index joints [rad]: commanded (dashed) and reached",
                [f"cmd {j}" for j in range(4)] + [f"q {j}" for j in range(4)],
                dashed=[f"cmd {j}" for j in range(4)],
            )
            self.run_plots = [TimePlot(gui, spec.title, spec.labels) for spec in setup.plots]
            """The run's own plots, in the order a frame's values feed them."""
            self._plot_titles = [spec.title for spec in setup.plots]
        self._panel = gui.add_image(tactile_panel(np.zeros((4, 8, 4))), label="tactile maps")
        self._panel_counts: np.ndarray | None = None
        """The tactile counts the panel shows: an unchanged map is not encoded again."""
        self.drawn = 0

    def send(self, message: object) -> None:
        """Send a message to the simulation's side; dropped once it has gone.

        Args:
            message: a console event or an answer.
        """
        with self._send_lock, contextlib.suppress(OSError, EOFError):
            self._conn.send(message)

    def run(self) -> None:
        """Draw the newest frame, again and again, until told to stop or the pipe closes."""
        threading.Thread(target=self._listen, name="dexskill-live-commands", daemon=True).start()
        seq = 0
        while not self._stop.is_set():
            self._slot.set_count(CLIENTS, self.server.n_clients())
            frame = self._slot.read(seq)
            if frame is None or frame.generation > self._generation:  # a world not built yet: later
                self._stop.wait(self._poll_s)
                continue
            seq = frame.seq
            if frame.generation == self._generation:
                # One batch a frame: each message sent outside one wakes viser's event loop
                # through a socket (about 2 ms of CPU a wakeup on a loaded machine).
                with self._lock, self.server.viser.atomic():
                    self._draw(frame)
                self.drawn += 1
                self._slot.set_count(DRAWN, self.drawn)

    def _listen(self) -> None:
        while True:
            try:
                kind, payload = self._conn.recv()
            except (EOFError, OSError):  # the run has gone
                self._stop.set()
                return
            if kind is PageCommand.STOP:
                self._stop.set()
                return
            if kind is PageCommand.WORLD:
                generation, model, allegro = payload
                with self._lock:
                    self.scene.set_model(model, allegro=allegro)
                    self._generation = generation
            elif kind is PageCommand.NOTICE:
                assert isinstance(payload, ConsoleNotice)
                self.console.show(payload)
            elif kind is PageCommand.ASK:
                query, args = payload
                with self._lock:
                    self.send(PageAnswer(self._answer(query, args)))

    def _answer(self, query: SceneQuery, args: tuple[Any, ...]) -> Any:
        scene = self.scene
        if query is SceneQuery.BODY_POSE:
            return scene.body_pose(*args)
        if query is SceneQuery.PLANE_POSE:
            return scene.plane_pose(*args)
        if query is SceneQuery.BODY_NAMES:
            return scene.body_names
        if query is SceneQuery.VIRTUAL_POINTS_DRAWN:
            return scene.virtual_points_drawn
        if query is SceneQuery.VIRTUAL_SHOWN:
            return scene.virtual_shown
        if query is SceneQuery.PLOT_VALUES:
            return self.run_plots[self._plot_titles.index(args[0])].values
        return scene.model.nbody

    def _draw(self, frame: LiveFrame) -> None:
        snap, step = frame.snapshot, frame.snapshot.step
        self.scene.show(snap)
        t = step.t_s
        self.force_plot.append(t, [*step.contact_force_n, frame.target_n])
        self.joint_plot.append(t, [*step.q_cmd[:4], *step.q[:4]])
        start = 0
        for plot in self.run_plots:
            values = frame.values[start : start + len(plot.labels)]
            start += len(plot.labels)
            if len(values) == len(plot.labels) and np.all(np.isfinite(values)):
                plot.append(t, values)
        if self.drawn % PLOT_EVERY == 0:
            for plot in (self.force_plot, self.joint_plot, *self.run_plots):
                plot.show_until(t)
            self.console.show_joints(step.q_cmd, step.q)
            counts = step.tactile_counts
            if self._panel_counts is None or not np.array_equal(counts, self._panel_counts):
                self._panel.image = tactile_panel(counts)  # a PNG to encode, about 1 ms
                self._panel_counts = counts

    def close(self) -> None:
        """Stop serving and let go of the slot."""
        self.server.stop()
        self._slot.close()


def serve_page(conn: Connection, setup: PageSetup) -> None:
    """The page's process: serve, draw until the run stops it or goes, then end.

    Args:
        conn: the pipe to the simulation's side; :class:`PageReady` or :class:`PageFailed` is sent first.
        setup: what to serve and draw.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole group: the run ends the page
    sys.stdout = sys.stderr  # stdout is the run's (its --json document)
    try:
        page = LivePage(conn, setup)
    except BaseException as error:
        with contextlib.suppress(OSError, EOFError):
            conn.send(PageFailed(error))
        return
    page.send(PageReady(page.server.port))
    try:
        page.run()
    finally:
        page.close()
