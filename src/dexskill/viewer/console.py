"""The operator console of seed 001's application: direction buttons and per-joint sliders.

The buttons (cw, ccw, stop, release) feed :meth:`OperatorConsole.directions`,
the same stream of commands the terminal keyboard gives ``run_rotation``:
the last button pressed stays in force, release ends the stream and the run
lets go. A slider commands its joint, within the hand's limits, when the
simulation thread calls :meth:`OperatorConsole.apply`; a controller's own next
command takes over again.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator

import numpy as np
import viser

from dexskill.control.direction import Direction
from dexskill.hands.allegro import FINGERS
from dexskill.hands.hand_model import HandModel
from dexskill.sim import World

BUTTONS = (("ccw", Direction.CCW), ("stop", Direction.STOP), ("cw", Direction.CW))
"""The direction buttons, left to right, and the command each gives."""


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
        """Send the joints the sliders moved since the last call; call from the simulation thread.

        Args:
            world: the running world.

        Returns:
            Whether a command was sent.
        """
        with self._lock:
            pending, self._pending = self._pending, {}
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
