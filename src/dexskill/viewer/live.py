"""A run shown live: :class:`LiveView` takes frames from the simulation thread and drops what it cannot draw.

The simulation calls :meth:`LiveView.offer` as often as it likes. At most
``rate_hz`` times a second the world is copied into a one-frame slot (a few
arrays, no drawing) and the simulation goes on; a drawing thread sends the
newest frame to the browsers and skips any it was too slow for. Physics never
waits for the page. A rotation controller bound with :meth:`LiveView.bind`
gets the console's grip-force target and shows its virtual contact points.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from types import TracebackType

import numpy as np

from dexskill.control.virtual_contact import VirtualContactController
from dexskill.core.config import as_float
from dexskill.hands.allegro import FINGERS
from dexskill.hands.hand_model import HandKind
from dexskill.sim import World
from dexskill.viewer.address import LOOPBACK, BindAddress
from dexskill.viewer.console import OperatorConsole
from dexskill.viewer.plots import TimePlot
from dexskill.viewer.scene import SceneView
from dexskill.viewer.server import ViewerServer
from dexskill.viewer.snapshot import Snapshot
from dexskill.viewer.tactile_panel import tactile_panel
from dexskill.viewer.virtual_contacts import VirtualContacts

DEFAULT_RATE_HZ = 25.0
"""Frames a second the live view takes from the simulation."""
PLOT_EVERY = 3
"""The plots, the joints' readout and the tactile panel are redrawn every this many frames."""


class LiveView:
    """A page that follows a running world, with the operator console.

    Args:
        world: the world to show; its model's geoms are drawn.
        address: where to serve.
        rate_hz: most frames a second taken from the simulation (1 … 120).
        extra_plot: labels of a third plot fed by :meth:`offer`'s ``values`` (ε, the friction
            margin); none when empty.

    Raises:
        ConfigError: ``rate_hz`` out of range.
    """

    def __init__(
        self,
        world: World,
        *,
        address: BindAddress = LOOPBACK,
        rate_hz: float = DEFAULT_RATE_HZ,
        extra_plot: Sequence[str] = (),
    ) -> None:
        self.period_s = 1.0 / as_float(rate_hz, "rate_hz", minimum=1.0, maximum=120.0, unit="Hz")
        self.server = ViewerServer(address, label="dexskill: live")
        gui = self.server.viser.gui
        self.scene = SceneView(self.server.viser, world.model, allegro=world.hand.kind is HandKind.ALLEGRO)
        self.console = OperatorConsole(gui, world.hand)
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
            self.extra_plot = (
                TimePlot(gui, "ε [-] and friction margin [N]", extra_plot) if extra_plot else None
            )
        self._panel = gui.add_image(tactile_panel(np.zeros((4, 8, 4))), label="tactile maps")
        self._panel_counts: np.ndarray | None = None
        """The tactile counts the panel shows: an unchanged map is not encoded again."""
        self._slot: tuple[Snapshot, tuple[float, ...], float] | None = None
        self._cond = threading.Condition()
        self._next_s = 0.0
        self._stop = False
        self.offered = 0
        """Frames offered by the simulation."""
        self.taken = 0
        """Frames copied into the slot (at most ``rate_hz`` a second)."""
        self.drawn = 0
        """Frames sent to the browsers; ``taken − drawn`` were dropped."""
        self._thread = threading.Thread(target=self._draw_loop, name="dexskill-live", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        """The page's address."""
        return self.server.url

    def show_world(self, world: World) -> None:
        """Draw another world from now on (an assistant session's next demonstration).

        Args:
            world: the world; frames offered from now on come from it.
        """
        if world.model is not self.scene.model:
            self.scene.set_model(world.model, allegro=world.hand.kind is HandKind.ALLEGRO)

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
            values: the extra plot's values, one per label.

        Returns:
            Whether the frame was taken.
        """
        self.offered += 1
        self.console.apply(world)
        now = time.monotonic()
        if now < self._next_s:
            return False
        self._next_s = now + self.period_s
        controller = self.console.controller
        virtual = VirtualContacts.of_controller(controller) if controller is not None else None
        snap = Snapshot.of_world(world, virtual=virtual)
        with self._cond:
            self._slot = (snap, (target_n, *values), now)  # a frame not drawn yet is replaced: dropped
            self.taken += 1
            self._cond.notify()
        return True

    def _draw_loop(self) -> None:
        while True:
            with self._cond:
                while self._slot is None and not self._stop:
                    self._cond.wait()
                if self._stop:
                    return
                slot, self._slot = self._slot, None
            assert slot is not None
            snap, (target_n, *values), _ = slot
            step = snap.step
            self.scene.show(snap)
            t = step.t_s
            self.force_plot.append(t, [*step.contact_force_n, target_n])
            self.joint_plot.append(t, [*step.q_cmd[:4], *step.q[:4]])
            if self.extra_plot is not None and values and np.all(np.isfinite(values)):
                self.extra_plot.append(t, values)
            if self.drawn % PLOT_EVERY == 0:
                for plot in (self.force_plot, self.joint_plot, self.extra_plot):
                    if plot is not None:
                        plot.show_until(t)
                self.console.show_joints(step.q_cmd, step.q)
                counts = step.tactile_counts
                if self._panel_counts is None or not np.array_equal(counts, self._panel_counts):
                    self._panel.image = tactile_panel(counts)  # a PNG to encode, about 1 ms
                    self._panel_counts = counts
            self.drawn += 1

    def __enter__(self) -> LiveView:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        """Stop drawing and serving. Safe to call more than once."""
        with self._cond:
            self._stop = True
            self._cond.notify()
        self._thread.join(timeout=2.0)
        self.server.stop()
