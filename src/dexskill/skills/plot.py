"""The plots of ``dexskill skill show --plot DIR``: c(t), the contact schedule, the object's path.

:func:`plot_skill` writes three PNGs: ``intensities.png`` (one panel per contact, normal and
tangential intensities with the friction bound, in the style of seed 000 fig. 12),
``schedule.png`` (a Gantt chart of phases and contact states) and ``trajectory.png``
(the object's position and rotation relative to its start).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from scipy.spatial.transform import Rotation

from dexskill.core.io import atomic_write, output_dir
from dexskill.skills.model import Skill
from dexskill.skills.phases import ContactState

STATE_COLOURS = {ContactState.FIXED: "C0", ContactState.ROLLING: "C2", ContactState.SLIDING: "C3"}
PLOT_FILES = ("intensities.png", "schedule.png", "trajectory.png")


def plot_skill(skill: Skill, folder: str | Path) -> list[Path]:
    """Write the skill's three figures into ``folder`` (created if needed).

    Args:
        skill: the skill.
        folder: where the PNGs go; files of an earlier call are replaced.

    Returns:
        The paths written, in :data:`PLOT_FILES` order.

    Raises:
        ConfigError: the folder cannot be created or written.
    """
    figures = (_intensities(skill), _schedule(skill), _trajectory(skill))
    return save_figures(figures, PLOT_FILES, folder, option="--plot")


def save_figures(
    figures: tuple[Figure, ...], names: tuple[str, ...], folder: str | Path, *, option: str
) -> list[Path]:
    """Write each figure as a PNG into ``folder`` (created if needed), atomically, and close it.

    Args:
        figures: the figures.
        names: their file names, in the same order.
        folder: where they go; files of an earlier call are replaced.
        option: the command-line option that named the folder, for messages.

    Returns:
        The paths written, in order.

    Raises:
        ConfigError: the folder cannot be created or written.
    """
    out = output_dir(folder, overwrite=True, what=option)
    paths = []
    for name, fig in zip(names, figures, strict=True):
        path = out / name
        try:
            with atomic_write(path, what="plot") as tmp:
                fig.savefig(tmp, dpi=110, format="png")
        finally:
            plt.close(fig)
        paths.append(path)
    return paths


def _title(skill: Skill) -> str:
    name = skill.name or "skill"
    source = skill.provenance.get("object", "")
    return f"{name}" + (f" — {source}" if source else "") + f", {skill.duration_s:.2f} s"


def _shade_states(ax: plt.Axes, skill: Skill, index: int) -> None:
    for phase in skill.phases:
        state = phase.state_of(index)
        if state is not None and state is not ContactState.FIXED:
            ax.axvspan(phase.t0_s, phase.t1_s, color=STATE_COLOURS[state], alpha=0.12, lw=0)


def _intensities(skill: Skill) -> Figure:
    k = len(skill.contacts)
    fig, axes = plt.subplots(
        k, 1, figsize=(11.0, 2.2 * k + 1.0), sharex=True, constrained_layout=True, squeeze=False
    )
    t = skill.t_s
    for j, ax in enumerate(axes[:, 0]):
        contact = skill.contacts[j]
        _shade_states(ax, skill, j)
        ax.plot(t, skill.c[:, j, 0], color="C0", lw=2, label="normal")
        ax.plot(t, skill.c[:, j, 1], color="C1", lw=1.4, label="tangential t1")
        ax.plot(t, skill.c[:, j, 2], color="C2", lw=1.4, ls="--", label="tangential t2")
        bound = contact.mu * skill.c[:, j, 0]
        ax.plot(t, bound, color="0.4", lw=0.8, ls=":", label="±μ·normal")
        ax.plot(t, -bound, color="0.4", lw=0.8, ls=":")
        ax.axhline(0.0, color="0.6", lw=0.5)
        ax.set_ylabel("intensity [N]")
        ax.set_title(
            f"{contact.finger} ({contact.role.value}, μ = {contact.mu:.2g})", loc="left", fontsize=10
        )
        ax.grid(alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    handles += [
        Patch(color=STATE_COLOURS[s], alpha=0.3) for s in (ContactState.ROLLING, ContactState.SLIDING)
    ]
    labels += ["rolling", "sliding"]
    axes[0, 0].legend(
        handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False
    )
    axes[-1, 0].set_xlabel("time t [s]")
    total = skill.total_normal_n
    finite = total[np.isfinite(total)]
    span = f"; total normal force {finite.min():.3g}–{finite.max():.3g} N" if finite.size else ""
    fig.suptitle(f"Internal force intensities c(t): {_title(skill)}{span}", fontsize=10)
    return fig


def _schedule(skill: Skill) -> Figure:
    k = len(skill.contacts)
    fig, ax = plt.subplots(figsize=(11.0, 0.6 * k + 1.8), constrained_layout=True)
    for phase in skill.phases:
        for pc in phase.contacts:
            ax.barh(
                pc.index,
                phase.t1_s - phase.t0_s,
                left=phase.t0_s,
                height=0.6,
                color=STATE_COLOURS[pc.state],
                edgecolor="white",
            )
        ax.axvline(phase.t0_s, color="0.5", lw=0.6, ls=":")
    ax.set_yticks(range(k), [f"{c.finger} ({c.role.value})" for c in skill.contacts])
    ax.invert_yaxis()
    ax.set_xlim(0.0, skill.duration_s)
    ax.set_xlabel("time t [s]")
    ax.legend(
        [Patch(color=STATE_COLOURS[s]) for s in ContactState],
        [s.value for s in ContactState],
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        frameon=False,
    )
    ax.set_title(f"Contact schedule, {len(skill.phases)} phases: {_title(skill)}", loc="left", fontsize=10)
    return fig


def _trajectory(skill: Skill) -> Figure:
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(11.0, 6.0), sharex=True, constrained_layout=True)
    t = skill.t_s
    for d, axis in enumerate("xyz"):
        top.plot(t, skill.object_pos_m[:, d] * 1000, label=axis)
    top.set_ylabel("position [mm]")
    top.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    top.grid(alpha=0.3)
    rotvec = Rotation.from_quat(skill.object_quat, scalar_first=True).as_rotvec()
    for d, axis in enumerate("xyz"):
        bottom.plot(t, np.degrees(rotvec[:, d]), label=f"about {axis}")
    bottom.set_ylabel("rotation vector [deg]")
    bottom.set_xlabel("time t [s]")
    bottom.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    bottom.grid(alpha=0.3)
    for phase in skill.phases[1:]:
        for ax in (top, bottom):
            ax.axvline(phase.t0_s, color="0.5", lw=0.6, ls=":")
    top.set_title(f"Object relative to its start: {_title(skill)}", loc="left", fontsize=10)
    return fig
