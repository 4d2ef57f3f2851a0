"""The fig. 12 plot of the pen skill: intensities per finger over time."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from dexskill.core.errors import ConfigError
from dexskill.core.io import atomic_write, output_file
from dexskill.experiments.pen import N_FINGERS, PenResult

_POSITION = ("top, x = −φ1", "bottom, x = −φ2", "bottom, x = +φ3", "top, x = +φ4")


def check_plot_path(path: str | Path) -> Path:
    """A path the figure can be written to, in a format matplotlib knows from its suffix.

    Args:
        path: the figure's path; no suffix means PNG.

    Returns:
        The path, checked.

    Raises:
        ConfigError: an unknown suffix, or a path that cannot be written.
    """
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    known = plt.figure().canvas.get_supported_filetypes()
    plt.close("all")
    if fmt not in known:
        raise ConfigError(f"--plot {path}: unknown image format {fmt!r}; allowed: {', '.join(sorted(known))}")
    return output_file(path, what="--plot")


def plot_pen(result: PenResult, path: str | Path) -> Path:
    """Write a 4-panel figure like seed 000 fig. 12 and return its path.

    The file is written atomically (a sibling, then a rename); its format
    follows the suffix (PNG when there is none).

    One panel per finger: the normal intensity and the two tangential ones
    (along the pen axis x and across it, z), the interval in which that
    finger slides shaded, and the friction bounds ±μ·c_normal dotted.

    Args:
        result: the solved pen run.
        path: where the figure goes (:func:`check_plot_path`).

    Returns:
        The path written.
    """
    path = check_plot_path(path)
    tr = result.trajectory
    sc = result.scenario
    fig, axes = plt.subplots(N_FINGERS, 1, figsize=(11.0, 9.5), sharex=True, constrained_layout=True)
    for i, ax in enumerate(axes):
        j = 3 * i
        start, stop = sc.t_switch_s[i], sc.t_switch_s[i + 1]
        ax.axvspan(start, stop, color="0.88", label=f"finger {i + 1} sliding")
        ax.plot(tr.t_s, tr.c[:, j], color="C0", lw=2, label=f"c{j + 1}: normal")
        ax.plot(tr.t_s, tr.c[:, j + 1], color="C1", lw=1.6, label=f"c{j + 2}: tangential, x (pen axis)")
        ax.plot(tr.t_s, tr.c[:, j + 2], color="C2", lw=1.6, ls="--", label=f"c{j + 3}: tangential, z")
        bound = sc.mu * tr.c[:, j]
        ax.plot(tr.t_s, bound, color="0.4", lw=0.8, ls=":", label="±μ·normal (friction limit)")
        ax.plot(tr.t_s, -bound, color="0.4", lw=0.8, ls=":")
        ax.axhline(0.0, color="0.6", lw=0.5)
        ax.set_ylabel("intensity [N]")
        ax.set_title(f"finger {i + 1} ({_POSITION[i]})", loc="left", fontsize=10)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time t [s]")
    fig.suptitle(
        f"Pen sliding skill (seed 000 fig. 12): μ = {sc.mu:g}, r = {sc.radius_m * 100:g} cm, "
        f"mg = {sc.weight_n:g} N, f0 = {sc.f0_n:g} N; "
        f"total normal force {tr.total_normal.min():.3g}–{tr.total_normal.max():.3g} N",
        fontsize=10,
    )
    try:
        with atomic_write(path, what="pen plot") as tmp:
            fig.savefig(tmp, dpi=120, format=path.suffix.lstrip(".").lower() or "png")
    finally:
        plt.close(fig)
    return path
