"""Manipulation skills: the pen (seed 000 §3.2), in-hand rotation (seed 001), glove acquisition (flow 1)."""

from dexskill.skills.acquisition import AcquisitionResult, AllegroMapping, acquire, record_acquisition
from dexskill.skills.grasp_setups import SHIPPED_SETUPS, GraspSetup, grasp_setup
from dexskill.skills.inhand_rotation import RotationOptions, RotationRun, run_rotation
from dexskill.skills.pen import PenResult, PenScenario, infeasible_samples, solve_pen
from dexskill.skills.rotation_plot import plot_forces, plot_joints, plot_rotation

__all__ = [
    "SHIPPED_SETUPS",
    "AcquisitionResult",
    "AllegroMapping",
    "GraspSetup",
    "PenResult",
    "PenScenario",
    "RotationOptions",
    "RotationRun",
    "acquire",
    "grasp_setup",
    "infeasible_samples",
    "plot_forces",
    "plot_joints",
    "plot_rotation",
    "record_acquisition",
    "run_rotation",
    "solve_pen",
]
