"""A sweep's summary and plots, made from its results table alone.

:func:`write_report` writes ``summary.md`` (counts by status, success by each
axis that varies, the turn and force-error figures, the failures' reasons) and
``plots/``: success heat-maps over each pair of varying axes, and the
distributions of the turn and of the force error. ``dexskill sweep report DIR``
calls it on a finished or running sweep.
"""

from __future__ import annotations

import itertools
import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pyarrow as pa
from matplotlib.figure import Figure

from dexskill.core.io import atomic_write, atomic_write_text
from dexskill.experiments.sweep_spec import AXES
from dexskill.experiments.sweep_store import read_note, read_results

HEATMAP_PAIRS = 6
"""At most this many heat-maps (the first pairs of varying axes in the grid's order)."""

FORCE_COLUMNS = tuple(f"force_error_vs_target_rms_n.{f}" for f in ("index", "middle", "thumb"))
"""The force errors the distributions show: each finger's true normal force against its own target."""


@dataclass(frozen=True)
class SweepReport:
    """What :func:`write_report` wrote and the headline it found.

    Attributes:
        rows: episodes in the table.
        counts: status → rows.
        success_rate: the share of rows that succeeded (NaN for an empty table).
        summary: the summary file.
        plots: the plot files.
    """

    rows: int
    counts: dict[str, int]
    success_rate: float
    summary: Path
    plots: tuple[Path, ...] = field(default_factory=tuple)

    def to_json(self) -> dict[str, Any]:
        """The document ``dexskill sweep report --json`` prints.

        Returns:
            rows, counts, success_rate, summary and plots (paths as text).
        """
        return {
            "rows": self.rows,
            "counts": dict(self.counts),
            "success_rate": self.success_rate,
            "summary": str(self.summary),
            "plots": [str(p) for p in self.plots],
        }


def _save(fig: Figure, path: Path) -> Path:
    try:
        with atomic_write(path, what="plot") as tmp:
            fig.savefig(tmp, dpi=100, format="png")
    finally:
        plt.close(fig)
    return path


def _column(table: pa.Table, name: str) -> list[Any]:
    return table.column(name).to_pylist() if name in table.column_names else [None] * table.num_rows


def varying_axes(table: pa.Table) -> list[str]:
    """The axes with more than one value in the table, in the grid's order.

    Args:
        table: a results table.

    Returns:
        Their names.
    """
    return [a for a in AXES if a in table.column_names and len(set(_column(table, a))) > 1]


def _numbers(values: list[Any]) -> np.ndarray:
    return np.array([v for v in values if isinstance(v, int | float) and math.isfinite(v)], dtype=float)


def _rate(flags: list[bool]) -> str:
    return f"{sum(flags)}/{len(flags)} ({100.0 * sum(flags) / len(flags):.0f} %)" if flags else "-"


def _ordered(values: list[Any]) -> list[Any]:
    """The distinct values, numbers in numeric order, anything else in text order."""
    distinct = set(values)
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in distinct):
        return sorted(distinct)
    return sorted(distinct, key=str)


def _heatmap(table: pa.Table, x_axis: str, y_axis: str, path: Path) -> Path:
    xs, ys, ok = _column(table, x_axis), _column(table, y_axis), _column(table, "success")
    x_values, y_values = _ordered(xs), _ordered(ys)
    rate = np.full((len(y_values), len(x_values)), np.nan)
    count = np.zeros_like(rate, dtype=int)
    for i, y in enumerate(y_values):
        for j, x in enumerate(x_values):
            cell = [bool(s) for a, b, s in zip(xs, ys, ok, strict=True) if a == x and b == y]
            count[i, j] = len(cell)
            if cell:
                rate[i, j] = sum(cell) / len(cell)
    fig, ax = plt.subplots(
        figsize=(1.2 + 0.9 * len(x_values), 1.2 + 0.5 * len(y_values)), layout="constrained"
    )
    image = ax.imshow(rate, vmin=0.0, vmax=1.0, cmap="viridis", aspect="auto")
    for i, j in itertools.product(range(len(y_values)), range(len(x_values))):
        if count[i, j]:
            ax.text(j, i, f"{rate[i, j]:.0%}\n{count[i, j]}", ha="center", va="center", fontsize=7, color="w")
    ax.set_xticks(range(len(x_values)), [f"{v:g}" if isinstance(v, float) else str(v) for v in x_values])
    ax.set_yticks(range(len(y_values)), [f"{v:g}" if isinstance(v, float) else str(v) for v in y_values])
    ax.tick_params(axis="x", labelrotation=30)
    ax.set_xlabel(x_axis)
    ax.set_ylabel(y_axis)
    ax.set_title("success rate (episodes per cell)")
    fig.colorbar(image, ax=ax, label="success")
    return _save(fig, path)


def _distributions(table: pa.Table, path: Path) -> Path:
    fig, (turn_ax, force_ax) = plt.subplots(1, 2, figsize=(9, 3.4), layout="constrained")
    for column, label in (("rotation_cw_deg", "clockwise"), ("rotation_ccw_deg", "counter-clockwise")):
        values = _numbers(_column(table, column))
        if values.size:
            turn_ax.hist(values, bins=20, alpha=0.6, label=f"{label} ({values.size})")
    turn_ax.set_xlabel("true turn [deg]")
    turn_ax.set_ylabel("episodes")
    turn_ax.set_title("rotation")
    for column in FORCE_COLUMNS:
        values = _numbers(_column(table, column))
        if values.size:
            force_ax.hist(values, bins=20, alpha=0.6, label=column.rsplit(".", 1)[1])
    force_ax.set_xlabel("true force vs own target, RMS while turning [N]")
    force_ax.set_title("force error")
    for ax in (turn_ax, force_ax):
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    return _save(fig, path)


def summary_markdown(table: pa.Table, *, title: str, success_deg: float) -> str:
    """The summary of a results table, as Markdown.

    Args:
        table: the results table.
        title: the sweep's name.
        success_deg: the success rule's turn [deg], for the text.

    Returns:
        The text: counts by status, success overall and by each varying axis, the
        turn and force-error medians, the reasons of failed episodes.
    """
    status = _column(table, "status")
    ok = [bool(s) for s in _column(table, "success")]
    lines = [f"# Sweep {title}", ""]
    lines.append(
        f"{table.num_rows} episodes; success (grasped, not dropped, every turning phase "
        f"≥ {success_deg:g}° its way): {_rate(ok)}."
    )
    lines += ["", "| status | episodes |", "|---|---|"]
    lines += [f"| {s} | {n} |" for s, n in sorted(Counter(status).items())]
    for axis in varying_axes(table):
        values = _column(table, axis)
        lines += [
            "",
            f"## Success by {axis}",
            "",
            f"| {axis} | success | median cw [deg] | median ccw [deg] |",
        ]
        lines.append("|---|---|---|---|")
        cw, ccw = _column(table, "rotation_cw_deg"), _column(table, "rotation_ccw_deg")
        for value in _ordered(values):
            pick = [i for i, v in enumerate(values) if v == value]
            med_cw = _numbers([cw[i] for i in pick])
            med_ccw = _numbers([ccw[i] for i in pick])
            lines.append(
                f"| {value} | {_rate([ok[i] for i in pick])} | "
                f"{np.median(med_cw) if med_cw.size else math.nan:.1f} | "
                f"{np.median(med_ccw) if med_ccw.size else math.nan:.1f} |"
            )
    lines += ["", "## Figures over the episodes that ran", "", "| figure | median | max |", "|---|---|---|"]
    for column in ("rotation_cw_deg", "rotation_ccw_deg", *FORCE_COLUMNS, "max_estimate_error_deg", "wall_s"):
        figures = _numbers(_column(table, column))
        if figures.size:
            lines.append(f"| {column} | {np.median(figures):.3g} | {figures.max():.3g} |")
    failed = [
        (key, s, reason)
        for key, s, reason in zip(_column(table, "key"), status, _column(table, "reason"), strict=True)
        if s != "ok"
    ]
    if failed:
        lines += [
            "",
            "## Episodes that did not run to the end",
            "",
            "| key | status | reason |",
            "|---|---|---|",
        ]
        lines += [f"| {k} | {s} | {str(r).replace('|', '/')[:200]} |" for k, s, r in failed[:50]]
        if len(failed) > 50:
            lines.append(f"| … | | {len(failed) - 50} more in results.parquet |")
    return "\n".join(lines) + "\n"


def write_report(table: pa.Table, folder: Path, *, title: str, success_deg: float) -> SweepReport:
    """Write ``summary.md`` and ``plots/`` for a results table.

    Args:
        table: the results table.
        folder: the sweep's folder.
        title: the sweep's name.
        success_deg: the success rule's turn [deg], for the text.

    Returns:
        What was written, and the counts.
    """
    folder = Path(folder)
    summary = atomic_write_text(
        folder / "summary.md", summary_markdown(table, title=title, success_deg=success_deg), what="summary"
    )
    plots: list[Path] = []
    if table.num_rows:
        axes = varying_axes(table)
        for x_axis, y_axis in list(itertools.combinations(axes, 2))[:HEATMAP_PAIRS]:
            plots.append(_heatmap(table, x_axis, y_axis, folder / "plots" / f"success-{y_axis}-{x_axis}.png"))
        if len(axes) == 1:
            plots.append(_heatmap(table, axes[0], "protocol", folder / "plots" / f"success-{axes[0]}.png"))
        plots.append(_distributions(table, folder / "plots" / "distributions.png"))
    ok = [bool(s) for s in _column(table, "success")]
    return SweepReport(
        rows=table.num_rows,
        counts=dict(Counter(_column(table, "status"))),
        success_rate=sum(ok) / len(ok) if ok else math.nan,
        summary=summary,
        plots=tuple(plots),
    )


def report_sweep(folder: Path) -> SweepReport:
    """Re-make a sweep folder's ``summary.md`` and ``plots/`` from its ``results.parquet``.

    Args:
        folder: the folder ``dexskill sweep --out`` wrote (finished, or still running).

    Returns:
        What was written, and the counts.

    Raises:
        ConfigError: the folder holds no readable results table.
    """
    table = read_results(folder)
    note = read_note(folder)
    success_deg = note.get("success_deg")
    return write_report(
        table,
        folder,
        title=str(note.get("name", Path(folder).name)),
        success_deg=float(success_deg) if isinstance(success_deg, int | float) else math.nan,
    )
