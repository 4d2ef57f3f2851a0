"""The skill database on the page: list and filter skills, show one's c(t), contact schedule and path.

:class:`SkillBrowser` reads a :class:`~dexskill.skills.SkillStore` (only the
database file it was given) and draws the chosen skill's object trajectory in
the scene, relative to where it starts.
"""

from __future__ import annotations

import numpy as np
import viser

from dexskill.skills import Skill, SkillStore
from dexskill.viewer.plots import TimePlot

MAX_TRACKS = 5
"""Contact tracks the c(t) plot shows."""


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
        with gui.add_folder("Skills"):
            self.filter = gui.add_text("filter", initial_value="")
            self.choice = gui.add_dropdown("skill", options=tuple(self.refs) or ("(none)",))
            self.details = gui.add_markdown("")
            self.c_plot = TimePlot(
                gui, "c(t): normal intensity per contact [N]", [f"track {k}" for k in range(MAX_TRACKS)]
            )
        self.filter.on_update(lambda _e: self._refilter())
        self.choice.on_update(lambda _e: self.show(str(self.choice.value)))
        self.shown: Skill | None = None
        if self.refs:
            self.show(self.refs[0])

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
        self.shown = skill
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
            "/skill/object_path",
            points=np.asarray(skill.object_pos_m),
            thickness=3.0,
            thickness_units="screen",
            color=(40, 120, 220),
        )
