"""The skill database on the page: list and filter skills, show one's c(t), contact schedule and path.

:class:`SkillBrowser` reads a :class:`~dexskill.skills.SkillStore` (only the
database file it was given) and draws the chosen skill's object trajectory in
the scene, relative to where it starts, put at the hand's grasp site. Its play
button replays the skill: the object moves along the trajectory at the chosen
speed (real time by default).
"""

from __future__ import annotations

import threading
import time

import numpy as np
import viser

from dexskill.sim.world_config import GRASP_SITE_PALM
from dexskill.skills import Skill, SkillStore
from dexskill.viewer.plots import TimePlot

MAX_TRACKS = 5
"""Contact tracks the c(t) plot shows."""
PLAY_LABEL = "play skill"
"""The skill replay's button."""
FRAME_PERIOD_S = 1.0 / 30.0
"""Wall time between drawn frames while a skill plays [s]."""
SPEEDS = ("0.1", "0.25", "0.5", "1", "2", "5")
"""The replay's speeds, x real time."""


class SkillBrowser:
    """A folder on the page with the store's skills.

    Args:
        server: the viser server.
        store: the open skill database.

    Raises:
        StoreError: the database cannot be read.
    """

    def __init__(self, server: viser.ViserServer, store: SkillStore) -> None:
        self._server = server
        self._store = store
        gui = server.gui
        self.refs = [s.ref for s in store.find(latest=True)]
        self._lock = threading.RLock()
        self._playing = False
        self._play_t_s = 0.0
        self.shown_index = -1
        """The skill's sample drawn last as the object's pose."""
        self._anchor = server.scene.add_frame("/skill", position=tuple(GRASP_SITE_PALM), show_axes=False)
        self.object = server.scene.add_frame("/skill/object", axes_length=0.02, axes_radius=0.001)
        server.scene.add_icosphere("/skill/object/marker", radius=0.006, color=(40, 120, 220))
        with gui.add_folder("Skills"):
            self.filter = gui.add_text("filter", initial_value="")
            self.choice = gui.add_dropdown("skill", options=tuple(self.refs) or ("(none)",))
            self.play_button = gui.add_button(PLAY_LABEL)
            self.speed = gui.add_dropdown("skill speed x", options=SPEEDS, initial_value="1")
            self.play_status = gui.add_markdown("")
            self.details = gui.add_markdown("")
            self.c_plot = TimePlot(
                gui, "c(t): normal intensity per contact [N]", [f"track {k}" for k in range(MAX_TRACKS)]
            )
        self.filter.on_update(lambda _e: self._refilter())
        self.choice.on_update(lambda _e: self.show(str(self.choice.value)))
        self.play_button.on_click(lambda _e: self.toggle())
        self.shown: Skill | None = None
        if self.refs:
            self.show(self.refs[0])
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._play_loop, name="dexskill-skill-replay", daemon=True)
        self._thread.start()

    @property
    def playing(self) -> bool:
        """The shown skill is playing."""
        return self._playing

    @property
    def play_time_s(self) -> float:
        """Where in the shown skill the replay is [s]."""
        return self._play_t_s

    def toggle(self) -> None:
        """Play the shown skill from its start (or from where it was paused), or pause it."""
        with self._lock:
            if self.shown is None:
                return
            self._playing = not self._playing
            if self._playing and self._play_t_s >= float(self.shown.t_s[-1]):
                self._play_t_s = 0.0
            self.play_button.label = "pause skill" if self._playing else PLAY_LABEL

    def show_at(self, t_s: float) -> int:
        """Put the object where the shown skill has it at ``t_s`` (the sample at or before it).

        Args:
            t_s: time in the skill [s], clipped to its duration.

        Returns:
            The sample drawn; -1 without a skill.
        """
        with self._lock:
            skill = self.shown
            if skill is None:
                return -1
            i = int(np.clip(np.searchsorted(skill.t_s, t_s, side="right") - 1, 0, len(skill.t_s) - 1))
            with self._server.atomic():
                self.object.position = tuple(skill.object_pos_m[i])
                self.object.wxyz = tuple(skill.object_quat[i])
            self.shown_index = i
            self.play_status.content = f"t = {skill.t_s[i]:.2f} of {skill.t_s[-1]:.2f} s"
            return i

    def _play_loop(self) -> None:
        last = time.monotonic()
        while not self._stop.wait(FRAME_PERIOD_S):
            now = time.monotonic()
            with self._lock:
                if self._playing and self.shown is not None:
                    end_s = float(self.shown.t_s[-1])
                    step_s = (now - last) * float(self.speed.value)
                    self._play_t_s = min(self._play_t_s + step_s, end_s)
                    self.show_at(self._play_t_s)
                    if self._play_t_s >= end_s:
                        self.toggle()
            last = now

    def close(self) -> None:
        """Stop playing. Safe to call more than once."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def _refilter(self) -> None:
        text = str(self.filter.value).strip().lower()
        options = [r for r in self.refs if text in r.lower()] or ["(none)"]
        self.choice.options = tuple(options)

    def show(self, ref: str) -> None:
        """Show a skill: its summary, contact schedule, c(t) and object path.

        Args:
            ref: ``name@version`` from the list.
        """
        if ref not in self.refs:
            return
        data = self._store.get(ref)
        skill = Skill.from_parts(data.meta, data.arrays, name=ref)
        with self._lock:
            self.shown = skill
            self._playing = False
            self._play_t_s = 0.0
            self.play_button.label = PLAY_LABEL
        self.show_at(0.0)
        lines = [
            f"**{ref}**: {skill.t_s[-1]:.2f} s, tags {data.tags}",
            "",
            "| phase | t [s] | contacts |",
            "|---|---|---|",
        ]
        for k, phase in enumerate(skill.phases):
            held = (
                ", ".join(f"{skill.contacts[c.index].finger} {c.state.value}" for c in phase.contacts)
                or "none"
            )
            lines.append(f"| {k} | {phase.t0_s:.2f} … {phase.t1_s:.2f} | {held} |")
        self.details.content = "\n".join(lines)
        normal = np.full((len(skill.t_s), MAX_TRACKS), np.nan)
        k = min(MAX_TRACKS, skill.c.shape[1])
        normal[:, :k] = skill.c[:, :k, 0]
        self.c_plot.set_series(skill.t_s, normal)
        self.c_plot.show_until(float(skill.t_s[-1]))
        self._server.scene.add_spline_catmull_rom(
            "/skill/path",
            points=np.asarray(skill.object_pos_m),
            thickness=3.0,
            thickness_units="screen",
            color=(40, 120, 220),
        )
