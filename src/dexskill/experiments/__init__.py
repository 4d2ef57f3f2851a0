"""The runs that produce results.

The pen (seed 000 §3.2), the hold and in-hand rotation (seed 001), glove
acquisition (IAS flow 1) and the hand-searched grasp setups they start from;
sweeps of the rotation run over objects, physics, controller settings and seeds.

Each experiment is a library function that returns a result object; the CLI
only turns options into its arguments and its result into output. Names are
imported on first use (PEP 562): a sweep worker that needs only the rotation
run does not pay for the glove, the plots and the pen.
"""

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from dexskill.experiments.acquisition import AcquisitionResult, acquire, record_acquisition
    from dexskill.experiments.allegro_mapping import AllegroMapping
    from dexskill.experiments.grasp_setups import SHIPPED_SETUPS, GraspSetup, grasp_setup
    from dexskill.experiments.hold import FingerHold, HoldResult, hold_grasp
    from dexskill.experiments.inhand_rotation import RotationOptions, run_rotation
    from dexskill.experiments.pen import PenResult, PenScenario, infeasible_samples, solve_pen
    from dexskill.experiments.rotation_plot import plot_forces, plot_joints, plot_rotation
    from dexskill.experiments.rotation_run import RotationRun
    from dexskill.experiments.sweep import SweepResult, run_sweep
    from dexskill.experiments.sweep_episode import EpisodeStatus
    from dexskill.experiments.sweep_report import report_sweep
    from dexskill.experiments.sweep_spec import SweepSpec, load_sweep_spec

_HOMES = {
    "AcquisitionResult": "dexskill.experiments.acquisition",
    "AllegroMapping": "dexskill.experiments.allegro_mapping",
    "EpisodeStatus": "dexskill.experiments.sweep_episode",
    "FingerHold": "dexskill.experiments.hold",
    "GraspSetup": "dexskill.experiments.grasp_setups",
    "HoldResult": "dexskill.experiments.hold",
    "PenResult": "dexskill.experiments.pen",
    "PenScenario": "dexskill.experiments.pen",
    "RotationOptions": "dexskill.experiments.inhand_rotation",
    "RotationRun": "dexskill.experiments.rotation_run",
    "SHIPPED_SETUPS": "dexskill.experiments.grasp_setups",
    "SweepResult": "dexskill.experiments.sweep",
    "SweepSpec": "dexskill.experiments.sweep_spec",
    "acquire": "dexskill.experiments.acquisition",
    "grasp_setup": "dexskill.experiments.grasp_setups",
    "hold_grasp": "dexskill.experiments.hold",
    "infeasible_samples": "dexskill.experiments.pen",
    "load_sweep_spec": "dexskill.experiments.sweep_spec",
    "plot_forces": "dexskill.experiments.rotation_plot",
    "plot_joints": "dexskill.experiments.rotation_plot",
    "plot_rotation": "dexskill.experiments.rotation_plot",
    "record_acquisition": "dexskill.experiments.acquisition",
    "report_sweep": "dexskill.experiments.sweep_report",
    "run_rotation": "dexskill.experiments.inhand_rotation",
    "run_sweep": "dexskill.experiments.sweep",
    "solve_pen": "dexskill.experiments.pen",
}

__all__ = [
    "SHIPPED_SETUPS",
    "AcquisitionResult",
    "AllegroMapping",
    "EpisodeStatus",
    "FingerHold",
    "GraspSetup",
    "HoldResult",
    "PenResult",
    "PenScenario",
    "RotationOptions",
    "RotationRun",
    "SweepResult",
    "SweepSpec",
    "acquire",
    "grasp_setup",
    "hold_grasp",
    "infeasible_samples",
    "load_sweep_spec",
    "plot_forces",
    "plot_joints",
    "plot_rotation",
    "record_acquisition",
    "report_sweep",
    "run_rotation",
    "run_sweep",
    "solve_pen",
]


def __getattr__(name: str) -> Any:
    """Import a public name from its module on first use.

    Args:
        name: The attribute asked for.

    Returns:
        The public object of that name.

    Raises:
        AttributeError: ``name`` is not one of the package's public names.
    """
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'dexskill.experiments' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
