"""Plots of a rotation run like seed 001 figs. 7 and 8, and the rotation the paper could not measure."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from dexskill.control import REGULATED_FINGERS
from dexskill.core.io import atomic_write
from dexskill.experiments.rotation_run import RotationRun

STAGES = ("initial", "grasp", "cw", "ccw", "hold", "release")
_STAGE_TEXT = {
    "initial": "open hand",
    "grasp": "closing to F_d",
    "cw": "clockwise",
    "ccw": "counter-clockwise",
    "hold": "stopped",
    "release": "release",
}


def _save(fig: Figure, path: Path) -> Path:
    try:
        with atomic_write(path, what="plot") as tmp:
            fig.savefig(tmp, dpi=110, format=path.suffix.lstrip(".") or "png")
    finally:
        plt.close(fig)
    return path


def _regions(run: RotationRun) -> list[tuple[str, float, float]]:
    """(stage, start, end) of each stage present, in time order."""
    t = np.array([s.time_s for s in run.samples])
    stages = [s.stage for s in run.samples]
    out: list[tuple[str, float, float]] = []
    for stage in STAGES:
        idx = [i for i, name in enumerate(stages) if name == stage]
        if idx:
            out.append((stage, float(t[idx[0]]), float(t[idx[-1]])))
    return out


def _mark(ax: Axes, regions: list[tuple[str, float, float]], *, label: bool) -> None:
    for k, (_stage, start, _end) in enumerate(regions):
        if k > 0:
            ax.axvline(start, color="0.3", ls="--", lw=0.9)
        if label:
            end = regions[k + 1][1] if k + 1 < len(regions) else regions[-1][2]
            ax.annotate(
                f"{k + 1}",
                # Just inside the top of the axes, clear of the title's region legend.
                xy=(0.5 * (start + end), 0.98),
                xycoords=("data", "axes fraction"),
                ha="center",
                va="top",
                fontsize=9,
                bbox={"boxstyle": "circle,pad=0.2", "fc": "white", "ec": "0.3"},
            )


def _legend_text(regions: list[tuple[str, float, float]]) -> str:
    return "   ".join(f"({k + 1}) {_STAGE_TEXT[s]}" for k, (s, _a, _b) in enumerate(regions))


def plot_joints(run: RotationRun, path: str | Path) -> Path:
    """Fig. 7: commanded (dashed) and reached (solid) joints of index, middle and thumb.

    Args:
        run: the finished run.
        path: the image file; its suffix picks the format (PNG when there is none).

    Returns:
        The path written.
    """
    path = Path(path)
    t = np.array([s.time_s for s in run.samples])
    q_cmd = np.degrees(np.array([s.q_command for s in run.samples]))
    q_meas = np.degrees(np.array([s.q_measured for s in run.samples]))
    regions = _regions(run)
    fig, axes = plt.subplots(len(REGULATED_FINGERS), 1, figsize=(11, 9), sharex=True, constrained_layout=True)
    for ax, finger in zip(axes, REGULATED_FINGERS, strict=True):
        for j, joint in enumerate(range(finger.joints.start, finger.joints.stop)):
            color = f"C{j}"
            ax.plot(t, q_meas[:, joint], color=color, lw=1.6, label=f"joint {joint} reached")
            ax.plot(t, q_cmd[:, joint], color=color, lw=1.2, ls="--", label=f"joint {joint} commanded")
        _mark(ax, regions, label=ax is axes[0])
        ax.set_ylabel(f"{finger.label} [deg]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(
        f"{run.object_name}: commanded (dashed) and reached (solid) joint values\n{_legend_text(regions)}",
        fontsize=10,
    )
    return _save(fig, path)


def plot_forces(run: RotationRun, path: str | Path) -> Path:
    """Fig. 8: each fingertip's measured force, with its target and the ±0.5 N band.

    Beyond the paper: the simulator's true normal force on each pad (thin), a
    target that moves (the thumb's statics estimate) drawn over time, and
    the statics floor while rotating (dashed black, F_d ± floor): no balanced
    set of contact forces brings every finger nearer F_d than that.

    Args:
        run: the finished run.
        path: the image file; its suffix picks the format (PNG when there is none).

    Returns:
        The path written.
    """
    path = Path(path)
    t = np.array([s.time_s for s in run.samples])
    forces = np.array([s.forces_n for s in run.samples])
    true = np.array([s.true_forces_n for s in run.samples])
    floor = np.array([s.force_floor_n for s in run.samples])
    regions = _regions(run)
    fig, ax = plt.subplots(figsize=(11, 4.5), constrained_layout=True)
    for k, finger in enumerate(REGULATED_FINGERS):
        ax.plot(t, forces[:, k], color=f"C{k}", lw=1.5, label=f"{finger.label} (tactile sum)")
        ax.plot(t, true[:, k], color=f"C{k}", lw=0.7, alpha=0.7, label=f"{finger.label} (simulator truth)")
        target = float(run.force_targets_n[k])
        online = np.array([s.force_targets_n[k] for s in run.samples])
        if np.any(np.isfinite(online)) and np.nanmax(np.abs(online - target)) > 1e-9:
            # A target that moves (the thumb's statics estimate): drawn where the controller ran.
            ax.plot(t, online, color=f"C{k}", lw=1.0, ls=":", label=f"{finger.label} target (online)")
        else:
            ax.axhline(target, color=f"C{k}", lw=0.8, ls=":")
    targets = sorted(set(np.round(run.force_targets_n, 3)))
    for target in targets:
        ax.axhspan(target - 0.5, target + 0.5, color="0.9", zorder=0)
    if np.any(np.isfinite(floor)) and np.ptp(run.force_targets_n) == 0:  # one F_d: one band around it
        centre = float(run.force_targets_n[0])
        for sign in (1.0, -1.0):
            ax.plot(
                t,
                centre + sign * floor,
                color="k",
                lw=0.9,
                ls="--",
                label="F_d ± statics floor" if sign > 0 else None,
            )
    _mark(ax, regions, label=True)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("measured force [N]")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    ax.set_title(
        f"{run.object_name}: fingertip forces; dotted: F_d, grey: ±0.5 N, dashed: the closest to F_d "
        f"statics allows\n{_legend_text(regions)}",
        fontsize=10,
    )
    return _save(fig, path)


def plot_rotation(run: RotationRun, path: str | Path) -> Path:
    """The object's turn (truth) against the tactile estimate, and the grasp's ε and friction margin.

    Args:
        run: the finished run.
        path: the image file; its suffix picks the format (PNG when there is none).

    Returns:
        The path written.
    """
    path = Path(path)
    t = np.array([s.time_s for s in run.samples])
    truth = np.degrees([s.true_angle_rad for s in run.samples])
    estimate = np.degrees([s.estimated_angle_rad for s in run.samples])
    eps = np.array([s.epsilon for s in run.samples])
    margin = np.array([s.friction_margin_n for s in run.samples])
    regions = _regions(run)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True, constrained_layout=True)
    ax1.plot(t, truth, color="k", lw=1.8, label="object (simulator truth)")
    ax1.plot(t, estimate, color="C3", lw=1.4, ls="--", label="estimate from touch and joints")
    ax1.set_ylabel("rotation about palm y [deg]")
    _mark(ax1, regions, label=True)
    ax1.grid(alpha=0.3)
    ax1.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    ax2.plot(t, eps, color="C0", lw=1.3, label="Ferrari–Canny ε [N/N]")
    ax2.set_ylabel("ε [N/N]")
    ax2b = ax2.twinx()
    ax2b.plot(t, margin, color="C1", lw=1.3, label="friction margin [N]")
    ax2b.set_ylabel("friction margin [N]")
    _mark(ax2, regions, label=False)
    ax2.grid(alpha=0.3)
    handles = ax2.get_legend_handles_labels()[0] + ax2b.get_legend_handles_labels()[0]
    ax2.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.08, 1.0), fontsize=8, frameon=False)
    ax2.set_xlabel("time [s]")
    fig.suptitle(f"{run.object_name}: how far it turned, and how well it was held", fontsize=10)
    return _save(fig, path)
