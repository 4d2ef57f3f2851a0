"""The plots of ``dexskill skill run --out DIR``: trajectory, forces and schedule of a transferred skill.

:func:`plot_run` writes ``run_trajectory.png`` (the object's motion, demonstrated against
achieved, from where the grasp took it), ``run_forces.png`` (each contact's tactile force
against its target) and ``run_schedule.png`` (which finger touches when).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from dexskill.skills.execute import ExecutionResult
from dexskill.skills.plot import save_figures

RUN_PLOT_FILES = ("run_trajectory.png", "run_forces.png", "run_schedule.png")


def plot_run(result: ExecutionResult, folder: str | Path) -> list[Path]:
    """Write the run's three figures into ``folder`` (created if needed).

    Args:
        result: the run.
        folder: where the PNGs go; files of an earlier call are replaced.

    Returns:
        The paths written, in :data:`RUN_PLOT_FILES` order.

    Raises:
        ConfigError: the folder cannot be created or written.
    """
    figures = (_trajectory(result), _forces(result), _schedule(result))
    return save_figures(figures, RUN_PLOT_FILES, folder, option="--out")


def _title(result: ExecutionResult) -> str:
    verdict = "completed" if result.completed else f"ended: {result.reason}"
    return f"{result.skill} on {result.hand}, {result.object} — {verdict}"


def _shade_carried(ax: plt.Axes, result: ExecutionResult) -> None:
    carried = np.flatnonzero(result.carried)
    if carried.size:
        ax.axvspan(result.t_s[carried[0]], result.t_s[carried[-1]], color="0.93", zorder=0)


def _trajectory(result: ExecutionResult) -> Figure:
    fig, (ax_pos, ax_rot) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    anchor = int(np.flatnonzero(result.carried)[0]) if result.carried.any() else 0
    moved = (result.object_pos_palm - result.object_pos_palm[anchor]) * 1000
    planned = (result.planned_pos_palm - result.planned_pos_palm[anchor]) * 1000
    for axis, label in enumerate("xyz"):
        ax_pos.plot(result.t_s, planned[:, axis], color=f"C{axis}", ls="--", label=f"{label} demonstrated")
        ax_pos.plot(result.t_s, moved[:, axis], color=f"C{axis}", label=f"{label} achieved")
    ax_pos.set_ylabel("position from the take [mm]")
    ax_pos.legend(ncol=3, fontsize=8)
    ax_rot.plot(result.t_s, result.planned_rotation_deg, "k--", label="demonstrated")
    ax_rot.plot(result.t_s, result.rotation_deg, "k", label="achieved")
    ax_rot.set_ylabel("rotation from the start [deg]")
    ax_rot.set_xlabel("time [s] (grey: the hand carries the object)")
    ax_rot.legend(fontsize=8)
    for ax in (ax_pos, ax_rot):
        _shade_carried(ax, result)
        ax.grid(alpha=0.3)
    fig.suptitle(_title(result), fontsize=10)
    fig.tight_layout()
    return fig


def _forces(result: ExecutionResult) -> Figure:
    cols = len(result.fingers)
    fig, axes = plt.subplots(cols, 1, figsize=(8, 1.8 + 1.6 * cols), sharex=True, squeeze=False)
    for col, ax in enumerate(axes[:, 0]):
        touching = result.active[:, col]
        target = np.where(touching, result.target_n[:, col], np.nan)
        ax.plot(result.t_s, target, "k--", label="target")
        ax.plot(result.t_s, result.force_n[:, col], color="C3", label="tactile")
        ax.set_ylabel(f"{result.fingers[col]} [N]")
        _shade_carried(ax, result)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(_title(result), fontsize=10)
    fig.tight_layout()
    return fig


def _schedule(result: ExecutionResult) -> Figure:
    cols = len(result.fingers)
    fig, ax = plt.subplots(figsize=(8, 1.2 + 0.5 * cols))
    dt = float(np.median(np.diff(result.t_s))) if result.t_s.size > 1 else 0.003
    for col in range(cols):
        on = result.active[:, col]
        edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(int), [0]])))
        for start, stop in zip(edges[::2], edges[1::2], strict=True):
            ax.broken_barh([(result.t_s[start], (stop - start) * dt)], (col - 0.35, 0.7), color="C0")
    ax.set_yticks(range(cols), result.fingers)
    ax.set_xlabel("time [s]")
    ax.set_xlim(0.0, float(result.t_s[-1]) if result.t_s.size else 1.0)
    fig.suptitle(_title(result), fontsize=10)
    fig.tight_layout()
    return fig
