"""A run shown live: :class:`LiveView` takes frames from the simulation thread and drops what it cannot draw.

The page runs in its own process (:mod:`dexskill.viewer.live_page`, spawned),
so its drawing and viser's server never hold the simulation's interpreter lock.
The simulation calls :meth:`LiveView.offer` as often as it likes; at most
``rate_hz`` times a second the world is copied into shared memory (a few arrays,
a seqlock, no waiting) and the page draws the newest frame, skipping any it was
too slow for. A rotation controller bound with :meth:`LiveView.bind` gets the
console's grip-force target and shows its virtual contact points. The page's
process ends with :meth:`LiveView.close`, and by itself when the run's process goes.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import queue
import threading
import time
from collections.abc import Callable, Sequence
from types import TracebackType
from typing import Any

import mujoco
import numpy as np

from dexskill.control.virtual_contact import VirtualContactController
from dexskill.core.config import as_float
from dexskill.core.errors import ConfigError, SimulationError
from dexskill.hands.hand_model import HandKind
from dexskill.sim import World
from dexskill.viewer.address import LOOPBACK, BindAddress, url
from dexskill.viewer.console import ConsoleEvent, OperatorConsole
from dexskill.viewer.frame_slot import CLIENTS, DRAWN, MAX_VALUES, FrameSlot
from dexskill.viewer.live_page import (
    PageAnswer,
    PageCommand,
    PageFailed,
    PageReady,
    PageSetup,
    SceneQuery,
    serve_page,
)
from dexskill.viewer.plots import PlotSpec
from dexskill.viewer.virtual_contacts import VirtualContacts

DEFAULT_RATE_HZ = 25.0
"""Frames a second the live view takes from the simulation."""
START_TIMEOUT_S = 60.0
"""How long the page's process may take to serve (it imports viser and builds the scene) [s]."""
STOP_TIMEOUT_S = 5.0
"""How long the page's process is given to stop before it is terminated [s]."""
ANSWER_TIMEOUT_S = 10.0
"""How long a question about the scene drawn may take to be answered [s]."""


class PageScene:
    """The scene drawn in the page's process, read across the pipe (tests, tools).

    Args:
        ask: sends a question and returns the answer.
    """

    def __init__(self, ask: Callable[..., Any]) -> None:
        self._ask = ask

    def body_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Where a drawn body is now: (position [m], w x y z), world frame.

        Args:
            name: a scene name of :attr:`body_names`.

        Returns:
            Its position (3,) and orientation (4,).
        """
        pose: tuple[np.ndarray, np.ndarray] = self._ask(SceneQuery.BODY_POSE, name)
        return pose

    @property
    def body_names(self) -> tuple[str, ...]:
        """The scene names of the body frames drawn, in body order."""
        names: tuple[str, ...] = self._ask(SceneQuery.BODY_NAMES)
        return names

    def plane_pose(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Where the square of finger ``k``'s working plane is drawn: (centre [m], w x y z), world frame.

        Args:
            k: index, middle or thumb: 0, 1 or 2.

        Returns:
            Its centre (3,) and orientation (4,).
        """
        pose: tuple[np.ndarray, np.ndarray] = self._ask(SceneQuery.PLANE_POSE, k)
        return pose

    @property
    def virtual_points_drawn(self) -> np.ndarray:
        """The P_i drawn now [m], world frame, (3, 3)."""
        points: np.ndarray = self._ask(SceneQuery.VIRTUAL_POINTS_DRAWN)
        return points

    @property
    def virtual_shown(self) -> VirtualContacts | None:
        """The virtual contacts drawn last."""
        shown: VirtualContacts | None = self._ask(SceneQuery.VIRTUAL_SHOWN)
        return shown

    @property
    def nbody(self) -> int:
        """The number of bodies of the model drawn."""
        return int(self._ask(SceneQuery.NBODY))

    def plot_values(self, title: str) -> np.ndarray:
        """The values one of the run's own plots holds so far.

        Args:
            title: the plot's title (:attr:`PlotSpec.title`).

        Returns:
            One column per label, one row per frame plotted, (k, len(labels)).
        """
        values: np.ndarray = self._ask(SceneQuery.PLOT_VALUES, title)
        return values


class LiveView:
    """A page that follows a running world, with the operator console; served by its own process.

    Args:
        world: the world to show; its model's geoms are drawn.
        address: where to serve.
        rate_hz: most frames a second taken from the simulation (1 … 120).
        plots: the run's own plots, fed in order by :meth:`offer`'s ``values`` (ε and the
            friction margin, the object's turn); at most :data:`MAX_VALUES` labels in all.

    Raises:
        ConfigError: ``rate_hz`` out of range, or more than :data:`MAX_VALUES` plotted series.
        SimulationError: the page's process did not start serving within :data:`START_TIMEOUT_S`.
    """

    def __init__(
        self,
        world: World,
        *,
        address: BindAddress = LOOPBACK,
        rate_hz: float = DEFAULT_RATE_HZ,
        plots: Sequence[PlotSpec] = (),
    ) -> None:
        self.period_s = 1.0 / as_float(rate_hz, "rate_hz", minimum=1.0, maximum=120.0, unit="Hz")
        n_labels = sum(len(p.labels) for p in plots)
        if n_labels > MAX_VALUES:
            raise ConfigError(f"live view: the run's plots have {n_labels} series, at most {MAX_VALUES}")
        self.address = address
        self.model: mujoco.MjModel = world.model
        """The model of the world shown now."""
        self._generation = 0
        self._slot = FrameSlot()
        self._send_lock = threading.Lock()
        self._ask_lock = threading.Lock()
        self._answers: queue.Queue[Any] = queue.Queue()
        self._closed = False
        self._final_counts = (0, 0)
        context = multiprocessing.get_context("spawn")
        self._conn, child_conn = context.Pipe()
        setup = PageSetup(
            slot_name=self._slot.name,
            address=address,
            model=world.model,
            allegro=world.hand.kind is HandKind.ALLEGRO,
            hand=world.hand,
            plots=tuple(plots),
            poll_s=0.25 * self.period_s,
        )
        self.process = context.Process(
            target=serve_page, args=(child_conn, setup), name="dexskill-live-page", daemon=True
        )
        """The page's process."""
        self.process.start()
        child_conn.close()
        try:
            self.port = self._wait_ready()
            """The port the page bound (the first free one from ``address.port``)."""
        except BaseException:
            self._end_process()
            self._conn.close()
            self._slot.close()
            raise
        self.console = OperatorConsole(
            world.hand, show=lambda notice: self._command(PageCommand.NOTICE, notice)
        )
        self.scene = PageScene(self._ask)
        """The scene drawn, as the page's process holds it."""
        self.offered = 0
        """Frames offered by the simulation."""
        self.taken = 0
        """Frames copied into the slot (at most ``rate_hz`` a second)."""
        self._next_s = 0.0
        self._receiver = threading.Thread(target=self._receive, name="dexskill-live-events", daemon=True)
        self._receiver.start()

    def _wait_ready(self) -> int:
        if not self._conn.poll(START_TIMEOUT_S):
            raise SimulationError(f"live view: the page's process did not serve within {START_TIMEOUT_S:g} s")
        try:
            message = self._conn.recv()
        except EOFError:
            raise SimulationError(
                f"live view: the page's process ended before serving (exit code {self.process.exitcode})"
            ) from None
        if isinstance(message, PageFailed):
            raise message.error
        assert isinstance(message, PageReady)
        return message.port

    def _receive(self) -> None:
        while True:
            try:
                message = self._conn.recv()
            except (EOFError, OSError):  # the page's process has ended
                return
            if isinstance(message, ConsoleEvent):
                self.console.handle(message)
            elif isinstance(message, PageAnswer):
                self._answers.put(message.value)

    def _command(self, kind: PageCommand, payload: object = None) -> None:
        # A page that has gone takes nothing: the run goes on without it.
        with self._send_lock, contextlib.suppress(OSError, ValueError):
            self._conn.send((kind, payload))

    def _ask(self, query: SceneQuery, *args: object) -> Any:
        with self._ask_lock:
            self._command(PageCommand.ASK, (query, args))
            try:
                return self._answers.get(timeout=ANSWER_TIMEOUT_S)
            except queue.Empty:
                raise SimulationError(
                    f"live view: the page's process did not answer {query.value} "
                    f"within {ANSWER_TIMEOUT_S:g} s"
                ) from None

    @property
    def url(self) -> str:
        """The page's address."""
        return url(self.address.host, self.port)

    @property
    def drawn(self) -> int:
        """Frames the page's process sent to the browsers; ``taken − drawn`` were dropped."""
        return self._final_counts[0] if self._closed else self._slot.count(DRAWN)

    def n_clients(self) -> int:
        """Browsers connected now.

        Returns:
            Their number, as the page's process last saw it.
        """
        return self._final_counts[1] if self._closed else self._slot.count(CLIENTS)

    def show_world(self, world: World) -> None:
        """Draw another world from now on (an assistant session's next demonstration).

        Args:
            world: the world; frames offered from now on come from it.
        """
        if world.model is not self.model:
            self._generation += 1
            self.model = world.model
            self._command(
                PageCommand.WORLD, (self._generation, world.model, world.hand.kind is HandKind.ALLEGRO)
            )

    def bind(self, controller: VirtualContactController) -> None:
        """Show ``controller``'s virtual contacts and let the console's grip force set its F_d.

        Args:
            controller: the run's rotation controller, once it exists.
        """
        self.console.bind(controller)

    def offer(self, world: World, *, target_n: float = float("nan"), values: Sequence[float] = ()) -> bool:
        """A frame from the simulation thread, taken if one is due; never waits for the page.

        Also sends the joints the console's sliders moved.

        Args:
            world: the running world.
            target_n: the force target to plot [N].
            values: the run's own plots' values, one per label, the plots in order.

        Returns:
            Whether the frame was taken.
        """
        self.offered += 1
        self.console.apply(world)
        now = time.monotonic()
        if now < self._next_s or self._closed:
            return False
        # The next is due a period after this one was due, not after this offer: a run that offers
        # 36 frames a second still gives 25, not every other one (18). Never closer than half a period.
        self._next_s = max(self._next_s + self.period_s, now + 0.5 * self.period_s)
        controller = self.console.controller
        virtual = VirtualContacts.of_controller(controller) if controller is not None else None
        # A frame the page has not read yet is written over: dropped.
        self._slot.write(
            world, generation=self._generation, virtual=virtual, target_n=target_n, values=values
        )
        self.taken += 1
        return True

    def __enter__(self) -> LiveView:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def _end_process(self) -> None:
        self._command(PageCommand.STOP)
        self.process.join(timeout=STOP_TIMEOUT_S)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(timeout=STOP_TIMEOUT_S)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()

    def close(self) -> None:
        """Stop the page's process and let go of the frame slot. Safe to call more than once."""
        if self._closed:
            return
        self._final_counts = (self._slot.count(DRAWN), self._slot.count(CLIENTS))
        self._closed = True
        self._end_process()
        self._receiver.join(timeout=STOP_TIMEOUT_S)  # it reads the pipe's end once the process has gone
        self._conn.close()
        self._slot.close()
