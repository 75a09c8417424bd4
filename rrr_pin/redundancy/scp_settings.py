"""Settings of the global method's SCP (:mod:`rrr_pin.redundancy.scp`): the options of
its subproblem solvers (every attempt's, the early subproblems', the tight retries', the
fallbacks), the tolerance of an active limit, and :class:`GlobalSettings`, the method's
configuration."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Dict

from ..errors import ConfigError, format_value
from ..params import OBJECTIVES, TERMINALS
from . import solvers

__all__ = [
    "GlobalSettings",
    "check_solver",
]

#: Solvers for the sparse QP that qpsolvers can hand a sparse problem to, with options
#: tight enough for the 1e-9 limit checks (the solution is then clipped / re-integrated).
SOLVER_OPTIONS: Dict[str, Dict[str, Any]] = {
    "clarabel": {
        "tol_gap_abs": 1e-10,
        "tol_gap_rel": 1e-10,
        "tol_feas": 1e-10,
        "tol_ktratio": 1e-8,
        "max_iter": 200,
        # Refinement doubles the solve time without changing the solution at
        # these tolerances (measured: same objective to 1e-12, residuals 1e-14).
        "iterative_refinement_enable": False,
    },
    "osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 200000, "polishing": True},
    "proxqp": {"eps_abs": 1e-9, "eps_rel": 0.0, "backend": "sparse"},
    # rrr_pin.redundancy.riccati.IpmSettings. The subproblem's objective is 1 at the
    # current plan, so a duality gap of 1e-8 moves a predicted decrease by <= 1e-8, three
    # orders below the stopping tolerance, and the dual residual stays 100x inside the
    # check (DUAL_TOL); against the solver's defaults (1e-9 dual, 1e-10 gap) the paper
    # run takes 30 against 34 interior-point iterations (tracking), 60 against 64
    # (peak), 27 against 31 (effort), at objectives within 4e-10 relative (long paths:
    # 34 against 38-39 for tracking, 37-44 against 42-49 for effort, peak's within 7e-7).
    # The subproblems leave out the bounds farther than a fifth of their range from the
    # start (warm; cold: and from the minimiser over the equalities; ~95 % of them;
    # riccati.IpmSettings.bound_screen): on the paper grids and the long paths no
    # solution broke one; paper run, medians interleaved: tracking 60.6 -> 45.9 ms
    # (warm ones only), peak 129.9 -> 103.0 ms (55 against 56 iterations)
    "riccati": {"eps_dual": 1e-8, "eps_gap": 1e-8, "bound_screen": 0.2},
    "piqp": {
        "eps_abs": 1e-9,
        "eps_rel": 1e-10,
        "eps_duality_gap_abs": 1e-9,
        "eps_duality_gap_rel": 1e-10,
        # the proximal regularisation kept >= 1e-8 (default floor 1e-13): the peak
        # subproblems of long slow paths are nearly linear programs with a large
        # optimal face, on which the smaller floor stalls the dual residual at
        # ~1e-5 (8,696 rows: no solution in 250 iterations; with 1e-8: 104, while
        # the paper run's still takes 25)
        "reg_lower_limit": 1e-8,
        "reg_finetune_lower_limit": 1e-8,
    },
}


#: Tighter options for the retry of a subproblem whose solution failed the checks.
TIGHT_OPTIONS: Dict[str, Dict[str, Any]] = {
    "clarabel": {
        **SOLVER_OPTIONS["clarabel"],
        "tol_gap_abs": 1e-12,
        "tol_gap_rel": 1e-12,
        "tol_feas": 1e-12,
        "max_iter": 500,
        "iterative_refinement_enable": True,
    },
    # iterative refinement: without it the dual residual stalls at ~1e-5 on some peak
    # subproblems of the long paths (8,696 rows: 250 iterations, no solution)
    "piqp": {
        **SOLVER_OPTIONS["piqp"],
        "iterative_refinement_always_enabled": True,
        "max_iter": 400,
    },
    # (its iterate is kept as the best met: a tighter target cannot make it worse)
    "riccati": {"eps_dual": 1e-11, "eps_gap": 1e-12, "max_iter": 120},
}


#: Options of the first attempt at the subproblems far from the solution (the first,
#: and those after a step that predicted a relative decrease of at least
#: :data:`EARLY_ABOVE`), for the solvers that take them: there only the step's direction
#: matters, and a duality gap of 2.5e-7 (the subproblem's objective is 1 at the plan) is
#: 4x inside the checks' 1e-6 (:data:`DUAL_TOL`). A step solved so may end the loop only
#: if its prediction plus that gap is within the tolerance. Measured on the paper run:
#: interior-point iterations 30 -> 27 (tracking), 60 -> 56 (peak), 27 -> 25 (effort),
#: 1,356 rows 30 -> 28, 77 -> 71, 27 -> 26, objectives within 8e-9 relative.
EARLY_OPTIONS: Dict[str, Dict[str, Any]] = {"riccati": {"eps_dual": 2.5e-7, "eps_gap": 2.5e-7}}


#: Solvers tried, in this order, after the configured one failed (those installed).
FALLBACK_SOLVERS = ("clarabel", "piqp")


#: Bound counted as active within this tolerance [relative to the bound]. Interior-point
#: solutions sit ~1e-9 inside an active bound, so the per-step 1e-9 is too tight here.
ACTIVE_TOL = 1e-6


@dataclass(frozen=True)
class GlobalSettings:
    """Settings of the whole-trajectory optimisation.

    Attributes:
        objective: ``"tracking"``, ``"peak"`` or ``"effort"``.
        lambda_: Torque ratio target of ``tracking`` [-].
        force_weight: Weight of the squared slider forces [(N m)^2 / N^2].
        l2: Track half-length [m].
        sdot_max: Slider speed limit [m/s].
        sddot_max: Slider acceleration limit [m/s^2].
        dt: Time step [s].
        terminal: ``"rest"`` (masses at rest at s = 0 on the last row) or ``"free"``.
        solver: Solver of the subproblems (``"riccati"`` or a sparse qpsolvers solver).
        max_iterations: Iteration cap of the SCP loop.
        tolerance: Relative predicted decrease at which the loop stops [-].
        second_order: Add the torques' curvature (its convex part) to the subproblems
            (:func:`curvature`); False: first-order model (Gauss-Newton).
    """

    objective: str = "tracking"
    lambda_: float = 0.5
    force_weight: float = 0.0
    l2: float = 1.0
    sdot_max: float = 1.0
    sddot_max: float = 8.0
    dt: float = 0.005
    terminal: str = "rest"
    solver: str = "riccati"
    max_iterations: int = 50
    tolerance: float = 1e-5
    second_order: bool = True

    @classmethod
    def from_config(cls, config, **overrides) -> GlobalSettings:
        """The settings a :class:`~rrr_pin.params.Config` describes (``[redundancy]``'s
        global keys, the track half-length, the time step), with ``overrides``."""
        red = config.redundancy
        values = dict(
            objective=red.objective,
            lambda_=red.lambda_,
            force_weight=red.force_weight,
            l2=config.stroke,
            sdot_max=red.sdot_max,
            sddot_max=red.sddot_max,
            dt=config.trajectory.dt,
            terminal=red.terminal,
            solver=red.global_solver,
            max_iterations=red.max_iterations,
            tolerance=red.tolerance,
        )
        values.update(overrides)
        return cls(**values)

    def __post_init__(self) -> None:
        if self.objective not in OBJECTIVES:
            raise ConfigError(
                f"must be one of {', '.join(OBJECTIVES)}, got {format_value(self.objective)}",
                key="redundancy.objective",
            )
        if self.terminal not in TERMINALS:
            raise ConfigError(
                f"must be one of {', '.join(TERMINALS)}, got {format_value(self.terminal)}",
                key="redundancy.terminal",
            )


#: Raise a :class:`ConfigError` unless a name is a usable subproblem solver with options
#: here (the registry's check, :func:`rrr_pin.redundancy.solvers.check_global_solver`).
check_solver = solvers.check_global_solver
