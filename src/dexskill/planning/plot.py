"""A picture of a grasp plan: the hand's chains, the object's outline and the contacts, two views."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from dexskill.core.io import atomic_write
from dexskill.hands import FINGERS, forward_kinematics
from dexskill.hands.allegro import PAD_RADIUS_M
from dexskill.planning.plan import GraspPlan
from dexskill.sim.object_geometry import ObjectGeometry
from dexskill.sim.objects import ObjectSpec

_VIEWS = (("palm z [mm]", 2, "palm x [mm]", 0), ("palm y [mm]", 1, "palm x [mm]", 0))
_COLOURS = {"index": "tab:blue", "middle": "tab:green", "ring": "0.6", "thumb": "tab:red"}


def _surface_points(spec: ObjectSpec, plan: GraspPlan, count: int = 4000) -> np.ndarray:
    """Points on the object's surface in the palm frame [m], from rays cast at its centre."""
    assert plan.setup is not None
    geometry = ObjectGeometry.from_spec(spec)
    rng = np.random.default_rng(0)
    directions = rng.normal(size=(count, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    origins = directions * 0.5
    t = geometry.ray_distance(origins, -directions)
    hit = np.isfinite(t)
    points = origins[hit] - t[hit, None] * directions[hit]
    from scipy.spatial.transform import Rotation

    R = Rotation.from_quat(np.roll(plan.setup.object_quat, -1)).as_matrix()
    return np.asarray(plan.setup.object_pos + points @ R.T)


def plot_plan(spec: ObjectSpec, plan: GraspPlan, path: str | Path) -> Path:
    """Draw ``plan`` on ``spec``: the object's surface, each finger's chain and tip, and the contacts.

    Args:
        spec: the object planned for.
        plan: a feasible plan.
        path: the PNG (or any format matplotlib knows from the suffix).

    Returns:
        The path written.
    """
    assert plan.setup is not None
    surface = _surface_points(spec, plan) * 1000.0
    kin = forward_kinematics(plan.setup.q_preshape)
    fig, axes = plt.subplots(1, 2, figsize=(11, 5.2))
    for ax, (xlabel, xi, ylabel, yi) in zip(axes, _VIEWS, strict=True):
        ax.scatter(surface[:, xi], surface[:, yi], s=1, c="0.75", label=spec.name)
        for finger in FINGERS:
            chain = np.vstack([kin.p_palm_link[finger.value], kin.tip_centre(finger)]) * 1000.0
            colour = _COLOURS[finger.label]
            ax.plot(chain[:, xi], chain[:, yi], "-o", color=colour, ms=3, lw=2, label=finger.label)
            tip = kin.tip_centre(finger) * 1000.0
            ax.add_patch(plt.Circle((tip[xi], tip[yi]), PAD_RADIUS_M * 1000.0, fill=False, color=colour))
        for c in plan.contacts:
            p, n = c.point_palm * 1000.0, c.normal_palm
            ax.plot(p[xi], p[yi], "k*", ms=9)
            ax.annotate(
                "",
                xy=(p[xi], p[yi]),
                xytext=(p[xi] + 12 * n[xi], p[yi] + 12 * n[yi]),
                arrowprops={"arrowstyle": "->", "color": _COLOURS[c.finger.label]},
            )
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper left", fontsize=8)
    fig.suptitle(
        f"{spec.name}: ε {plan.epsilon:.3f}, statics floor {plan.statics_floor_n:.2f} N, "
        f"thumb {plan.thumb_force_n:.1f} N; contacts ★ with the force each pad applies"
    )
    fig.tight_layout()
    with atomic_write(path, what="plot") as tmp:
        fig.savefig(tmp, format=Path(path).suffix.lstrip(".") or "png", dpi=110)
    plt.close(fig)
    return Path(path)
