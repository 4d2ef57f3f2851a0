"""The runs that produce results.

The pen (seed 000 §3.2), the hold and in-hand rotation (seed 001), glove
acquisition (IAS flow 1) and the hand-searched grasp setups they start from;
sweeps of the rotation run over objects, physics, controller settings and seeds.

Each experiment is a library function that returns a result object; the CLI
only turns options into its arguments and its result into output.
"""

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
