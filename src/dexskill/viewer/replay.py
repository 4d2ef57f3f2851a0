"""Replay of a recording on the page: the scene, a timeline (play, pause, scrub, speed) and plots.

:func:`open_replay` rebuilds the recorded world's model from the episode's
attributes (hand, object TOML), streams steps from the file as the timeline
moves (:class:`~dexskill.viewer.recording_stream.RecordingStream`) and draws
each in the :class:`~dexskill.viewer.scene.SceneView`. Only the given file is
opened; a mesh object's TOML names its mesh by path, which must still exist.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from types import TracebackType

import numpy as np

from dexskill.core.config import parse_toml
from dexskill.core.errors import StoreError
from dexskill.hands.allegro import FINGERS
from dexskill.hands.hand_model import HandKind
from dexskill.sim import World, WorldConfig, object_from_dict
from dexskill.sim.step_record import StepRecord
from dexskill.skills.demonstration import episode_hand
from dexskill.viewer.address import LOOPBACK, BindAddress
from dexskill.viewer.plots import ROTATION_PLOT, TimePlot
from dexskill.viewer.recording_stream import RecordingStream
from dexskill.viewer.scene import SceneView
from dexskill.viewer.server import ViewerServer
from dexskill.viewer.snapshot import Kinematics, Snapshot
from dexskill.viewer.tactile_panel import tactile_panel

SPEEDS = ("0.1", "0.25", "0.5", "1", "2", "5")
"""The timeline's speeds, × real time."""
FRAME_PERIOD_S = 1.0 / 30.0
"""Wall time between drawn frames while playing [s]."""
SLIDER_STEP_S = 0.003
"""The timeline's step [s]: one control period of the Allegro."""


def recorded_world(stream: RecordingStream) -> World:
    """The world the episode was recorded in, rebuilt from its attributes, hand and object.

    Args:
        stream: the open episode.

    Returns:
        A world with the episode's hand and object (uncompiled: it is only posed, never stepped).

    Raises:
        StoreError: the episode's hand or object attributes are damaged.
    """
    where = f"episode {stream.episode!r} of {stream.path}"
    hand = episode_hand(stream.attrs, where)
    text = stream.attrs.get("object_toml")
    spec = None
    if isinstance(text, str):
        try:
            spec = object_from_dict(parse_toml(text, source=f"{where}: object_toml"), source=where)
        except ValueError as exc:
            raise StoreError(f"{where}: attribute object_toml is not a valid object ({exc})") from None
    return World(spec, config=WorldConfig(hand=hand, compiled=False))


class ReplayViewer:
    """A recording served on a page until :meth:`close`.

    Args:
        path: the recording.
        episode: its episode; None for the first.
        address: where to serve.

    Raises:
        StoreError: the recording cannot be read or its world rebuilt.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        episode: str | None = None,
        address: BindAddress = LOOPBACK,
    ) -> None:
        self.stream = RecordingStream(path, episode)
        try:
            world = recorded_world(self.stream)
            self._kinematics = Kinematics(world.model, has_object=world.spec is not None)
            self.server = ViewerServer(address, label=f"dexskill: {Path(path).name}")
        except BaseException:
            self.stream.close()
            raise
        gui = self.server.viser.gui
        self.scene = SceneView(self.server.viser, world.model, allegro=world.hand.kind is HandKind.ALLEGRO)
        t0, t1 = float(self.stream.t_s[0]), float(self.stream.t_s[-1])
        with gui.add_folder("Timeline"):
            self.time_slider = gui.add_slider(
                "t [s]", min=t0, max=max(t1, t0 + 1e-3), step=SLIDER_STEP_S, initial_value=t0
            )
            self.play_button = gui.add_button("play")
            self.speed = gui.add_dropdown("speed ×", options=SPEEDS, initial_value="1")
            self.status = gui.add_markdown(self._status_text(0))
        self._lock = threading.RLock()
        self._playing = False
        self._shown = -1
        self.time_slider.on_update(lambda _e: self._seek(float(self.time_slider.value)))
        self.play_button.on_click(lambda _e: self.toggle())
        with gui.add_folder("Plots"):
            # F_d where the episode names it (dexskill sim grasp's force_n).
            self._target_n = self.stream.attrs.get("force_n")
            target = ["F_d"] if isinstance(self._target_n, int | float) else []
            self.force_plot = TimePlot(
                gui, "tactile force [N]", [f.label for f in FINGERS] + target, dashed=target
            )
            self.joint_plot = TimePlot(
                gui,
                "index joints [rad]: commanded (dashed) and reached",
                [f"cmd {j}" for j in range(4)] + [f"q {j}" for j in range(4)],
                dashed=[f"cmd {j}" for j in range(4)],
            )
            turn = self.stream.rotation is not None
            self.rotation_plot = TimePlot(gui, ROTATION_PLOT.title, ROTATION_PLOT.labels) if turn else None
        self._fill_plots()
        self._tactile_panel = gui.add_image(
            np.zeros((8, 8, 3), np.uint8), label="tactile maps (index, middle, ring, thumb)"
        )
        self._stop = threading.Event()
        self.show_index(0)
        self._thread = threading.Thread(target=self._play_loop, name="dexskill-replay", daemon=True)
        self._thread.start()

    def _status_text(self, i: int) -> str:
        return f"step {i + 1} of {self.stream.n_steps}, episode `{self.stream.episode}`"

    def _fill_plots(self) -> None:
        t, forces = self.stream.series("contact_force_n")
        if isinstance(self._target_n, int | float):
            forces = np.column_stack([forces, np.full(len(t), float(self._target_n))])
        self.force_plot.set_series(t, forces)
        _, q_cmd = self.stream.series("q_cmd")
        _, q = self.stream.series("q")
        self.joint_plot.set_series(t, np.column_stack([q_cmd[:, :4], q[:, :4]]))
        if self.rotation_plot is not None and self.stream.rotation is not None:
            self.rotation_plot.set_series(*self.stream.rotation)

    @property
    def url(self) -> str:
        """The page's address."""
        return self.server.url

    @property
    def shown_index(self) -> int:
        """The step drawn last."""
        return self._shown

    def snapshot(self, i: int) -> Snapshot:
        """Step ``i`` of the recording with every body's pose (what the page draws for it).

        Args:
            i: the step, 0 … n_steps − 1.

        Returns:
            The frame.
        """
        return self._kinematics.snapshot(self.stream.step(i), virtual=self.stream.virtual_contacts(i))

    def show_index(self, i: int) -> None:
        """Draw step ``i`` and move the plots' cursor to it.

        Args:
            i: the step, 0 … n_steps − 1.
        """
        with self._lock:
            snap = self.snapshot(i)
            self.scene.show(snap)
            self._show_panel(snap.step)
            self._shown = i
            self.status.content = self._status_text(i)
            t = float(self.stream.t_s[i])
            if abs(float(self.time_slider.value) - t) > 0.5 * SLIDER_STEP_S:
                self.time_slider.value = t  # type: ignore[misc]  # mypy cannot see viser's setter
            self.force_plot.show_until(t)
            self.joint_plot.show_until(t)
            if self.rotation_plot is not None:
                self.rotation_plot.show_until(t)

    def _show_panel(self, step: StepRecord) -> None:
        self._tactile_panel.image = tactile_panel(step.tactile_counts)

    def _seek(self, t_s: float) -> None:
        i = self.stream.index_at(t_s)
        if i != self._shown:
            self.show_index(i)

    def toggle(self) -> None:
        """Play from the cursor, or pause."""
        self._playing = not self._playing
        self.play_button.label = "pause" if self._playing else "play"

    def _play_loop(self) -> None:
        last = time.monotonic()
        while not self._stop.wait(FRAME_PERIOD_S):
            now = time.monotonic()
            if self._playing:
                t = float(self.time_slider.value) + (now - last) * float(self.speed.value)
                if t >= float(self.stream.t_s[-1]):
                    t = float(self.stream.t_s[-1])
                    self.toggle()
                # Its on_update draws the step; mypy cannot see viser's setter (an asymmetric property).
                self.time_slider.value = t  # type: ignore[misc]
            last = now

    def __enter__(self) -> ReplayViewer:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        """Stop playing and serving, close the file. Safe to call more than once."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self.server.stop()
        self.stream.close()


def open_replay(
    path: str | Path,
    *,
    episode: str | None = None,
    address: BindAddress = LOOPBACK,
) -> ReplayViewer:
    """Serve a recording's replay.

    Args:
        path: the recording (``.h5``).
        episode: the episode; None for the first.
        address: where to serve.

    Returns:
        The running replay; :meth:`ReplayViewer.close` ends it.

    Raises:
        StoreError: the recording cannot be read or its world rebuilt.
    """
    return ReplayViewer(path, episode=episode, address=address)
