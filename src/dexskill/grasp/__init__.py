"""Grasp mechanics: contacts, the wrench matrix W, the grip transform G,
internal-force optimisation under friction, time-varying grasps and quality.

Sign convention everywhere (seed 000 eq. 2): ``W c = -f``, with f the
external wrench on the object besides the contacts.
"""

from dexskill.grasp.backends import BACKENDS, Backend, RawSolution, SolveStatus, backend_for, register_backend
from dexskill.grasp.contact import Contact, ContactModel, default_tangent
from dexskill.grasp.forces import ForceOptimizer, ForceSolution, optimize_forces
from dexskill.grasp.grip_transform import GripTransform, grip_transform, null_space_basis, wrench_rank
from dexskill.grasp.limits import ContactLimits, friction_margin
from dexskill.grasp.problem import Method, Objective
from dexskill.grasp.quality import (
    GraspQuality,
    ferrari_canny_l1,
    is_force_closure,
    primitive_wrenches,
)
from dexskill.grasp.scenario import GraspScenario, load_scenario, scenario_from_dict, shipped_scenarios
from dexskill.grasp.target_forces import TargetForces, nearest_to_targets
from dexskill.grasp.trajectory import GraspTrajectory, grip_transforms, solve_trajectory
from dexskill.grasp.wrench import column_slices, wrench_matrix, wrench_matrix_batch

__all__ = [
    "BACKENDS",
    "Backend",
    "Contact",
    "ContactLimits",
    "ContactModel",
    "ForceOptimizer",
    "ForceSolution",
    "GraspQuality",
    "GraspScenario",
    "GraspTrajectory",
    "GripTransform",
    "Method",
    "Objective",
    "RawSolution",
    "SolveStatus",
    "TargetForces",
    "backend_for",
    "column_slices",
    "default_tangent",
    "ferrari_canny_l1",
    "friction_margin",
    "grip_transform",
    "grip_transforms",
    "is_force_closure",
    "load_scenario",
    "nearest_to_targets",
    "null_space_basis",
    "optimize_forces",
    "primitive_wrenches",
    "register_backend",
    "scenario_from_dict",
    "shipped_scenarios",
    "solve_trajectory",
    "wrench_matrix",
    "wrench_matrix_batch",
    "wrench_rank",
]
