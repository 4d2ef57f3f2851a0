"""Time plots on the page: :class:`TimePlot`, a uPlot chart whose series grow or follow a cursor.

A plot keeps its whole series; :meth:`TimePlot.show_until` draws them up to a
time, which is how a live run grows and a replay follows its timeline. uPlot
cannot draw NaN: an unknown value is drawn as the last known one (0 before any).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import viser
import viser.uplot as uplot


@dataclass(frozen=True)
class PlotSpec:
    """A run's own plot on the live page: its title and its series' labels.

    Attributes:
        title: the chart's title, with its unit.
        labels: one label per series; a frame's values feed the plots in order.
    """

    title: str
    labels: tuple[str, ...]


GRASP_QUALITY_PLOT = PlotSpec("ε [-] and friction margin [N]", ("ε", "friction margin [N]"))
"""The rotation run's grasp quality: Ferrari–Canny ε and the smallest friction margin."""
ROTATION_PLOT = PlotSpec("object rotation [deg]: truth and touch estimate", ("truth", "touch estimate"))
"""The object's turn since the rotation began: the simulator's truth and the controller's tactile estimate."""

PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f")


class TimePlot:
    """A chart of named series against time [s].

    Args:
        gui: where the chart goes (a folder's or the page's GUI).
        title: the chart's title, with its unit.
        labels: one label per series.
        dashed: labels drawn dashed (targets, commands).
    """

    def __init__(
        self, gui: viser.GuiApi, title: str, labels: Sequence[str], *, dashed: Sequence[str] = ()
    ) -> None:
        self.labels = tuple(labels)
        series: list[uplot.Series] = [uplot.Series(label="t [s]")]
        for k, label in enumerate(self.labels):
            colour = PALETTE[k % len(PALETTE)] if label not in dashed else PALETTE[(k - 1) % len(PALETTE)]
            series.append(
                uplot.Series(
                    label=label, stroke=colour, width=1.5, **({"dash": (6.0, 4.0)} if label in dashed else {})
                )
            )
        empty = tuple(np.zeros(1) for _ in range(len(self.labels) + 1))
        self._handle = gui.add_uplot(
            data=empty, series=tuple(series), title=title, aspect=2.0, scales={"x": uplot.Scale(time=False)}
        )
        self._t = np.zeros(0)
        self._values = np.zeros((0, len(self.labels)))
        self.shown_until_s = float("nan")

    @property
    def values(self) -> np.ndarray:
        """Every series' values, one column per label, (k, len(labels)); NaN where unknown."""
        return self._values.copy()

    def set_series(self, t_s: np.ndarray, values: np.ndarray) -> None:
        """Replace every series.

        Args:
            t_s: times [s] (k,), increasing.
            values: one column per label, (k, len(labels)).
        """
        self._t = np.asarray(t_s, dtype=float)
        self._values = np.asarray(values, dtype=float).reshape(len(self._t), len(self.labels))

    def append(self, t_s: float, values: Sequence[float]) -> None:
        """Add one point to every series.

        Args:
            t_s: its time [s].
            values: one value per label.
        """
        self._t = np.append(self._t, t_s)
        self._values = np.vstack([self._values, np.asarray(values, dtype=float).reshape(1, -1)])

    def show_until(self, t_s: float) -> None:
        """Draw the series up to ``t_s``.

        Args:
            t_s: the cursor [s].
        """
        n = int(np.searchsorted(self._t, t_s, side="right"))
        if n == 0:
            return
        self._handle.data = (self._t[:n], *(_filled(c) for c in self._values[:n].T))
        self.shown_until_s = float(self._t[n - 1])


def _filled(column: np.ndarray) -> np.ndarray:
    """``column`` with each NaN replaced by the last finite value before it, 0 before the first."""
    finite = np.isfinite(column)
    if finite.all():
        return column
    last = np.maximum.accumulate(np.where(finite, np.arange(len(column)), -1))
    return np.where(last >= 0, column[np.maximum(last, 0)], 0.0)
