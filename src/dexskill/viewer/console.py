"""The operator console of seed 001's application: direction buttons, per-joint sliders, the grip force.

The buttons (cw, ccw, stop, release) feed :meth:`OperatorConsole.directions`,
the same stream of commands the terminal keyboard gives ``run_rotation``:
the last button pressed stays in force, release ends the stream and the run
lets go. A slider commands its joint, within the hand's limits, when the
simulation thread calls :meth:`OperatorConsole.apply`; a controller's own next
command takes over again. The grip-force target sets F_d of index and middle
of the controller bound with :meth:`OperatorConsole.bind`, at the same call.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable, Iterator

import numpy as np
import viser

from dexskill.control.direction import Direction
from dexskill.control.force_regulation import FORCE_RANGE_N
from dexskill.control.virtual_contact import VirtualContactController
from dexskill.control.virtual_contact_config import VirtualContactConfig
from dexskill.core.errors import ConfigError
from dexskill.hands.allegro import FINGERS
from dexskill.hands.hand_model import HandModel
from dexskill.sim import World

BUTTONS = (("ccw", Direction.CCW), ("stop", Direction.STOP), ("cw", Direction.CW))
"""The direction buttons, left to right, and the command each gives."""
FORCE_LABEL = "grip F_d [N]"
"""The grip-force target's label on the page."""
DEFAULT_FORCE_N = 5.0
"""The grip-force target shown before a controller is bound [N]."""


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


class OperatorConsole:
    """Buttons and sliders on the page, read by the simulation thread.

    Args:
        gui: the page's GUI.
        hand: the hand, for the joints' limits and names.
    """

    def __init__(self, gui: viser.GuiApi, hand: HandModel) -> None:
        self._lock = threading.Lock()
        self._direction = Direction.STOP
        self._released = threading.Event()
        self.pressed_at_s: dict[str, float] = {}
        """When each button was last pressed (``time.monotonic``), for latency checks."""
        self._pending: dict[int, float] = {}
        with gui.add_folder("Console"):
            group = gui.add_button_group("Direction", options=tuple(name for name, _ in BUTTONS))
            group.on_click(lambda event: self._press(str(event.target.value)))
            release = gui.add_button("release", color="red")
            release.on_click(lambda _event: self._release())
            self.readout = gui.add_markdown("direction: **stop**")
            self.force_target = gui.add_slider(
                FORCE_LABEL,
                min=FORCE_RANGE_N[0],
                max=FORCE_RANGE_N[1],
                step=0.1,
                initial_value=DEFAULT_FORCE_N,
            )
            self.force_target.on_update(lambda _event: self._on_force())
        self._controller: VirtualContactController | None = None
        self._pending_force_n: float | None = None
        self._sliders: list[viser.GuiSliderHandle[float]] = []
        with gui.add_folder("Joints [rad]", expand_by_default=False):
            lower, upper = hand.lower_limits, hand.upper_limits
            for j in range(len(lower)):
                finger = FINGERS[j // 4].label if j < 4 * len(FINGERS) else "joint"
                slider = gui.add_slider(
                    f"{finger} {j % 4}",
                    min=float(lower[j]),
                    max=float(upper[j]),
                    step=0.01,
                    initial_value=float(np.clip(hand.home_pose[j], lower[j], upper[j])),
                )
                slider.on_update(self._on_slide(j, slider))
                self._sliders.append(slider)
            self.joint_readout = gui.add_markdown("")

    def _press(self, name: str) -> None:
        direction = dict(BUTTONS)[name]
        with self._lock:
            self._direction = direction
            self.pressed_at_s[name] = time.monotonic()
        self.readout.content = f"direction: **{name}**"

    def _release(self) -> None:
        self.pressed_at_s["release"] = time.monotonic()
        self._released.set()
        self.readout.content = "direction: **release**: the hand lets go"

    def _on_force(self) -> None:
        with self._lock:
            self._pending_force_n = float(self.force_target.value)

    def bind(self, controller: VirtualContactController) -> None:
        """Let the grip-force target drive ``controller``; the slider shows its F_d of index.

        Args:
            controller: the running rotation controller.
        """
        with self._lock:
            self._controller = controller
            self._pending_force_n = None
        self.force_target.value = controller.config.regulation.targets_n[0]  # type: ignore[misc]
        with self._lock:
            self._pending_force_n = None  # showing the controller's own value is no command

    @property
    def controller(self) -> VirtualContactController | None:
        """The controller bound, if any."""
        return self._controller

    def _on_slide(self, joint: int, slider: viser.GuiSliderHandle[float]) -> Callable[[object], None]:
        def slid(_event: object) -> None:
            with self._lock:
                self._pending[joint] = float(slider.value)

        return slid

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
                self.readout.content = f"grip force refused: {error}"
        if not pending:
            return False
        q = world.q_target
        for joint, value in pending.items():
            q[joint] = value
        world.command_joints(q)
        return True

    def show_joints(self, q_cmd: np.ndarray, q: np.ndarray) -> None:
        """The commanded-against-reached readout under the sliders.

        Args:
            q_cmd: commanded joints [rad] (16,).
            q: measured joints [rad] (16,).
        """
        rows = [
            f"| {s.label} | {c:+.2f} | {m:+.2f} |" for s, c, m in zip(self._sliders, q_cmd, q, strict=False)
        ]
        self.joint_readout.content = "| joint | cmd | reached |\n|---|---|---|\n" + "\n".join(rows)
