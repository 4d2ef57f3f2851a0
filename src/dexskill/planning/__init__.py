"""The initial-grasp planner: where the user puts an unknown object in the hand, and the open tripod.

`plan_grasp` returns a `GraspPlan` (its `GraspSetup`, the contacts and their
figures) for any object description; docs/planning.md explains how it chooses.
"""

from dexskill.planning.plan import Acceptance, GraspPlan, cache_dir, plan_key
from dexskill.planning.planner import plan_grasp
from dexskill.planning.setup import GraspSetup
from dexskill.planning.trial import TrialResult, hold_trial
from dexskill.planning.tripod import PADS, PadPlacement, Tripod, TripodParams, design_tripod

__all__ = [
    "PADS",
    "Acceptance",
    "GraspPlan",
    "GraspSetup",
    "PadPlacement",
    "TrialResult",
    "Tripod",
    "TripodParams",
    "cache_dir",
    "design_tripod",
    "hold_trial",
    "plan_grasp",
    "plan_key",
]
