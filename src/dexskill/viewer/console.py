"""The operator console of seed 001's application: direction buttons, per-joint sliders, the grip force.

The buttons (cw, ccw, stop, release) feed :meth:`OperatorConsole.directions`,
the same stream of commands the terminal keyboard gives ``run_rotation``:
the last button pressed stays in force, release ends the stream and the run
lets go. A slider commands its joint, within the hand's limits, when the
simulation thread calls :meth:`OperatorConsole.apply`; a controller's own next
command takes over again. The grip-force target sets F_d of index and middle
of the controller bound with :meth:`OperatorConsole.bind`, at the same call.
The page's widgets (:class:`~dexskill.viewer.console_panel.ConsolePanel`, in the
page's process) send :class:`ConsoleEvent` values; this side holds the state.
"""

from __future__ import annotations

import dataclasses
import enum
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from dexskill.control.direction import Direction
from dexskill.control.virtual_contact import VirtualContactController
from dexskill.control.virtual_contact_config import VirtualContactConfig
from dexskill.core.errors import ConfigError
from dexskill.hands.hand_model import HandModel
from dexskill.sim import World

BUTTONS = (("ccw", Direction.CCW), ("stop", Direction.STOP), ("cw", Direction.CW))
"""The direction buttons, left to right, and the command each gives."""
FORCE_LABEL = "grip F_d [N]"
"""The grip-force target's label on the page."""
DEFAULT_FORCE_N = 5.0
"""The grip-force target shown before a controller is bound [N]."""


@dataclass(frozen=True)
class ConsoleNotice:
    """What the simulation's side tells the page's console.

    Attributes:
        force_n: the grip force to show (a bound controller's F_d) [N]; NaN: none.
        text: a line for the console's readout; empty: none.
    """

    force_n: float = float("nan")
    text: str = ""


def with_leading_target(config: VirtualContactConfig, force_n: float) -> VirtualContactConfig:
    """The controller's parameters with F_d of index and middle set to ``force_n``, the thumb's kept.

    Args:
        config: the controller's parameters.
        force_n: the new F_d of index and middle [N], within :data:`FORCE_RANGE_N`.

    Returns:
        The parameters with the new targets, checked as any others.

    Raises:
        ConfigError: ``force_n`` out of range, or out of the controller's bounds (its force
            ceiling, contact floor, deadband).
    """
    regulation = config.regulation
    thumb_n = regulation.targets_n[2]
    new = dataclasses.replace(regulation, target_n=(force_n, force_n, thumb_n))
    return dataclasses.replace(config, regulation=new)


class ConsoleEventKind(enum.Enum):
    """What the operator did on the page."""

    PRESS = "press"
    """A direction button: ``name`` one of :data:`BUTTONS`."""
    RELEASE = "release"
    """The release button."""
    SLIDE = "slide"
    """A joint's slider: ``joint`` and ``value`` [rad]."""
    FORCE = "force"
    """The grip-force target: ``value`` [N]."""


@dataclass(frozen=True)
class ConsoleEvent:
    """One input of the page's console, sent from the page's process.

    Attributes:
        kind: what was done.
        at_s: when (``time.monotonic``, the same clock in every process of the machine) [s].
        name: the button pressed (:data:`BUTTONS`), for a press.
        joint: the joint slid, for a slide.
        value: the slider's [rad] or the grip force's [N] new value.
    """

    kind: ConsoleEventKind
    at_s: float
    name: str = ""
    joint: int = -1
    value: float = float("nan")


class OperatorConsole:
    """The console's commands, set from the page and read by the simulation thread.

    Args:
        hand: the hand, for the number of its joints.
        show: where messages for the page go (the grip force shown, a refusal); they are dropped
            without one.
    """

    def __init__(self, hand: HandModel, *, show: Callable[[ConsoleNotice], None] | None = None) -> None:
        self._lock = threading.Lock()
        self._direction = Direction.STOP
        self._released = threading.Event()
        self._n_joints = len(hand.lower_limits)
        self._show = show
        self.pressed_at_s: dict[str, float] = {}
        """When each button was last pressed (``time.monotonic``), for latency checks."""
        self._pending: dict[int, float] = {}
        self._controller: VirtualContactController | None = None
        self._pending_force_n: float | None = None

    def handle(self, event: ConsoleEvent) -> None:
        """Take one input of the page.

        Args:
            event: what the operator did.
        """
        with self._lock:
            if event.kind is ConsoleEventKind.PRESS:
                self._direction = dict(BUTTONS)[event.name]
                self.pressed_at_s[event.name] = event.at_s
            elif event.kind is ConsoleEventKind.SLIDE and 0 <= event.joint < self._n_joints:
                self._pending[event.joint] = event.value
            elif event.kind is ConsoleEventKind.FORCE:
                self._pending_force_n = event.value
        if event.kind is ConsoleEventKind.RELEASE:
            self.pressed_at_s["release"] = event.at_s
            self._released.set()

    def _notify(self, notice: ConsoleNotice) -> None:
        if self._show is not None:
            self._show(notice)

    def bind(self, controller: VirtualContactController) -> None:
        """Let the grip-force target drive ``controller``; the page's slider shows its F_d of index.

        Args:
            controller: the running rotation controller.
        """
        with self._lock:
            self._controller = controller
            self._pending_force_n = None
        self._notify(ConsoleNotice(force_n=controller.config.regulation.targets_n[0]))

    @property
    def controller(self) -> VirtualContactController | None:
        """The controller bound, if any."""
        return self._controller

    @property
    def direction(self) -> Direction:
        """The command in force: the last button pressed, stop before any."""
        with self._lock:
            return self._direction

    @property
    def released(self) -> bool:
        """Release was pressed."""
        return self._released.is_set()

    def directions(self) -> Iterator[Direction]:
        """The command in force, once per call of ``next``, until release is pressed.

        Yields:
            The current direction.
        """
        while not self._released.is_set():
            yield self.direction

    def apply(self, world: World) -> bool:
        """Send the joints the sliders moved and the grip force set since the last call.

        Call from the simulation thread: the bound controller's next iteration aims at the
        new F_d.

        Args:
            world: the running world.

        Returns:
            Whether a joint command was sent.
        """
        with self._lock:
            pending, self._pending = self._pending, {}
            force_n, self._pending_force_n = self._pending_force_n, None
            controller = self._controller
        if force_n is not None and controller is not None:
            try:
                controller.config = with_leading_target(controller.config, force_n)
            except ConfigError as error:  # a target this controller's bounds refuse: it keeps its own
                self._notify(ConsoleNotice(text=f"grip force refused: {error}"))
        if not pending:
            return False
        q = world.q_target
        for joint, value in pending.items():
            q[joint] = value
        world.command_joints(q)
        return True
