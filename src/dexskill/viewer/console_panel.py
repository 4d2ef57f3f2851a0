"""The console's widgets on the page: :class:`ConsolePanel`, in the page's process.

Each button, slider and the grip-force target sends a
:class:`~dexskill.viewer.console.ConsoleEvent` to the simulation's side, which
holds the commands (:class:`~dexskill.viewer.console.OperatorConsole`); the
panel shows the direction pressed, the joints commanded against reached, and
what the simulation's side tells it (:class:`~dexskill.viewer.console.ConsoleNotice`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
import viser

from dexskill.control.force_regulation import FORCE_RANGE_N
from dexskill.hands.allegro import FINGERS
from dexskill.hands.hand_model import HandModel
from dexskill.viewer.console import (
    BUTTONS,
    DEFAULT_FORCE_N,
    FORCE_LABEL,
    ConsoleEvent,
    ConsoleEventKind,
    ConsoleNotice,
)


class ConsolePanel:
    """The console's buttons, sliders and readouts.

    Args:
        gui: the page's GUI.
        hand: the hand, for the joints' limits, names and home pose.
        send: where the operator's inputs go.
    """

    def __init__(self, gui: viser.GuiApi, hand: HandModel, send: Callable[[ConsoleEvent], None]) -> None:
        self._send = send
        self._quiet = False
        """Set while the panel shows a value it was told: that is no input to send."""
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
        self._send(ConsoleEvent(ConsoleEventKind.PRESS, time.monotonic(), name=name))
        self.readout.content = f"direction: **{name}**"

    def _release(self) -> None:
        self._send(ConsoleEvent(ConsoleEventKind.RELEASE, time.monotonic()))
        self.readout.content = "direction: **release**: the hand lets go"

    def _on_force(self) -> None:
        if not self._quiet:
            self._send(
                ConsoleEvent(ConsoleEventKind.FORCE, time.monotonic(), value=float(self.force_target.value))
            )

    def _on_slide(self, joint: int, slider: viser.GuiSliderHandle[float]) -> Callable[[object], None]:
        def slid(_event: object) -> None:
            self._send(
                ConsoleEvent(ConsoleEventKind.SLIDE, time.monotonic(), joint=joint, value=float(slider.value))
            )

        return slid

    def show(self, notice: ConsoleNotice) -> None:
        """Show what the simulation's side says: a controller's F_d, a refused target.

        Args:
            notice: the message.
        """
        if math.isfinite(notice.force_n):
            self._quiet = True  # viser calls the slider's callbacks as the value is set
            try:
                self.force_target.value = notice.force_n  # type: ignore[misc]
            finally:
                self._quiet = False
        if notice.text:
            self.readout.content = notice.text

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
