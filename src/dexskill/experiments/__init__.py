"""The runs that produce results.

The pen (seed 000 §3.2), the hold and in-hand rotation (seed 001), glove
acquisition (IAS flow 1) and the hand-searched grasp setups they start from.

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

__all__ = [
    "SHIPPED_SETUPS",
    "AcquisitionResult",
    "AllegroMapping",
    "FingerHold",
    "GraspSetup",
    "HoldResult",
    "PenResult",
    "PenScenario",
    "RotationOptions",
    "RotationRun",
    "acquire",
    "grasp_setup",
    "hold_grasp",
    "infeasible_samples",
    "plot_forces",
    "plot_joints",
    "plot_rotation",
    "record_acquisition",
    "run_rotation",
    "solve_pen",
]
