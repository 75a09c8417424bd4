"""Redundancy resolution of the sliding masses: per-step QP, the paper's SLSQP, limits,
and the whole-trajectory SCP (:mod:`rrr_pin.redundancy.scp`, imported on use)."""

from .limits import LIMIT_NAMES, StepBounds, room_to_brake, step_bounds, stopping_distance
from .qp import build_step_problem, check_solver, solve_step, step_objective
from .returning import ReturnPlan, plan_return

__all__ = [
    "LIMIT_NAMES",
    "ReturnPlan",
    "StepBounds",
    "build_step_problem",
    "check_solver",
    "plan_return",
    "room_to_brake",
    "solve_step",
    "step_bounds",
    "step_objective",
    "stopping_distance",
]
