"""Manipulation skills; for now the pen sliding skill of seed 000 §3.2."""

from dexskill.skills.pen import PenResult, PenScenario, infeasible_samples, solve_pen

__all__ = ["PenResult", "PenScenario", "infeasible_samples", "solve_pen"]
