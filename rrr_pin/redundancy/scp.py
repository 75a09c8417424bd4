"""Whole-trajectory optimisation of the sliding masses by sequential convex programming.

The per-step methods choose the slider accelerations one row at a time; this module
chooses all of them at once (``method = "global"``), so the masses can anticipate each
corner and no return-to-home rule is needed.

Decision variables: per row k = 0..n-1 of the time grid the slider state
``x_k = (s_k, sd_k, u_k)`` (9 numbers; u = sddot, constant over the step). The rows are
tied by the exact integration of constant accelerations,

    s_{k+1} = s_k + dt sd_k + dt^2 / 2 u_k,    sd_{k+1} = sd_k + dt u_k,

so s and sd are linear in the u's. Every limit holds at every row: ``|u_k| <= sddot_max``,
``|sd_k| <= sdot_max``, ``|s_k| <= l2``. The masses start at rest at s = 0
(``s_0 = sd_0 = 0``) and, with ``terminal = "rest"``, end there (``s = sd = sdd = 0`` on the
last row); ``terminal = "free"`` drops the end condition.

The efforts jump wherever the acceleration does: row k's acceleration acts until t_k+1,
so just before row k+1 the efforts are row k+1's state's with u_k
(:func:`efforts_before_rows`). The objectives count both one-sided values of every row
(:func:`objective_value`): a plan can no more hide a torque in the value before a row
than at the row (counting the rows alone, the optimum alternates the accelerations from
row to row and uses them as a torque source: on the paper run the peak plan held 2.74
N m at the rows but needed 20.3 N m just before them). Over every row of the grid:

- ``tracking``: the paper's ``sum_k sum_i (tau_ik - lambda taubar_ik)^2``, each row's
  term the mean of its two sides (+ ``force_weight`` ``sum f^2`` likewise),
- ``peak``: the largest ``|tau_ik|`` over the run at and just before the rows, and on
  both sides of the trajectory's breakpoints inside the steps, where the platform's
  acceleration jumps (:attr:`PlatformMotion.extra`, :func:`breakpoint_samples`), in
  epigraph form (``min t`` with ``-t <= tau <= t`` on each), plus
  :data:`PEAK_EFFORT_WEIGHT` times the mean of ``sum_i tau_ik^2`` (both sides), which
  picks the least-effort plan among the many with the same peak,
- ``effort``: ``sum_k sum_i tau_ik^2`` (both sides) + ``force_weight`` ``sum f^2``.

The efforts are exact polynomials in each row's slider state (quadratic in (s, sd),
affine in sdd with a diagonal d tau / d sdd; :mod:`rrr_pin.redundancy.scp_model`), with
coefficients computed once per path (:func:`rrr_pin.batch.effort_polynomials`), so each
iteration linearises all rows at once with a few array operations. The subproblem
(:func:`build_problem`, a sparse ``qpsolvers.Problem``) is the objective of the
linearised efforts (each effort depends on one row's state: the value just before row
k+1 through row k's law, so P is block diagonal) plus, for ``tracking`` and ``effort``,
the positive part of the torques' exact curvature weighted by the residuals (an SQP step
with a convexified Hessian, :func:`curvature`), and for ``peak`` the same weighted by
the previous subproblem's multipliers; a trust region ``|s_k - s̄_k| <= rho`` bounds the
model error (every nonlinear term contains s). Its objective is divided by the objective
at the iterate, so it is 1 there whatever the path's length or torque scale (with the
old 1/n scaling PIQP failed on the long slow paths). The default solver is the
structured interior-point method of :mod:`rrr_pin.redundancy.riccati`: the subproblem is
an optimal-control QP (block-diagonal objective, the exact integration as dynamics), so
its Newton systems are solved by a Riccati recursion in O(n), from the current plan
(:class:`StagedProblem` carries the stage form beside the matrices). PIQP is kept
between the iterations (:class:`PiqpSession`: one symbolic factorisation per run, then
value updates); Clarabel, OSQP and ProxQP go through qpsolvers.

From the second ``peak`` subproblem on, the epigraph rows start from a working set (the
torques within half the peak and the previously active ones, :func:`working_components`);
rows left out are checked at the solution and the violated ones added
(:func:`solve_working_set`), so the solution is the whole subproblem's, and it is
verified on the whole subproblem.

Every solution is verified before it is used (:func:`verify_solution`): primal
residual, dual residual, multiplier signs and complementarity of the subproblem, its
objective no worse than at the current plan (a feasible point), and after the clean-up
below, the exact limits and a predicted decrease no more negative than
:data:`PREDICTED_TOL`. A solution that fails is retried with tighter options, then on a
4x smaller trust region, then with the other installed solver (:func:`_attempts`); if
every attempt fails the loop stops with ``converged = False`` and the reason, keeping
the last accepted plan. The step is accepted when the true objective drops by at least
:data:`ACCEPT_RATIO` of the predicted decrease; the radius doubles after a good step
that reached it and shrinks after a poor one. A rejected ``peak`` step first gets one
second-order correction (:func:`_corrected_trial`: the subproblem again with each torque
sample's linear model shifted by its exact error at the rejected trial), taken on the
same test against the rejected step's prediction.

Convergence: only when a verified subproblem's step predicts a relative decrease of at
most ``tolerance`` (default 1e-5; the model has the exact value and gradient at the
iterate, so this is a first-order stationarity measure); otherwise the loop stops
unconverged at ``max_iterations`` or when the radius falls below :data:`MIN_RADIUS`.
The plan with the masses held at s = 0 is feasible, so the result is compared with it
on every run (:func:`held_objective`): a plan worse than it is reported and never
called converged.

The limits are linear in the variables, so every iterate is feasible up to the QP
solver's accuracy. A clean-up makes that exact: the QP's speed and position bounds are
tightened by :data:`LIMIT_MARGIN` (relative), the accelerations of the solution are
clipped into ``[-sddot_max, sddot_max]``, a minimum-norm correction of the accelerations
(per slider, 2 equations) puts the end state exactly at rest (``terminal = "rest"``), and
s, sd are re-integrated exactly from the accelerations; :func:`violations` measures what
is left (measured ~1e-15 with PIQP and Clarabel).
"""

from __future__ import annotations

import functools
import time
import warnings
from dataclasses import dataclass
from typing import Any, Callable, Dict, Iterable, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np
import qpsolvers
import scipy.sparse as sp

from ..errors import ConfigError, InfeasibleLimitsError, SolverError, format_value
from ..params import OBJECTIVES, TERMINALS
from ..signals import interrupts_deferred
from . import solvers
from .riccati import WarmStart, _dot, dual_bound
from .scp_model import PathPolynomials, path_polynomials, positive_part, quadratic_form

#: Options of the first attempt at the subproblems far from the solution (the first,
#: and those after a step that predicted a relative decrease of at least
#: :data:`EARLY_ABOVE`), for the solvers that take them: there only the step's direction
#: matters, and a duality gap of 2.5e-7 (the subproblem's objective is 1 at the plan) is
#: 4x inside the checks' 1e-6 (:data:`DUAL_TOL`). A step solved so may end the loop only
#: if its prediction plus that gap is within the tolerance. Measured on the paper run:
#: interior-point iterations 30 -> 27 (tracking), 60 -> 56 (peak), 27 -> 25 (effort),
#: 1,356 rows 30 -> 28, 77 -> 71, 27 -> 26, objectives within 8e-9 relative.
EARLY_OPTIONS: Dict[str, Dict[str, Any]] = {"riccati": {"eps_dual": 2.5e-7, "eps_gap": 2.5e-7}}
EARLY_ABOVE = 3e-2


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
#: Solvers tried, in this order, after the configured one failed (those installed).
FALLBACK_SOLVERS = ("clarabel", "piqp")
#: Regularisation of the accelerations' block, relative to max b^2 (b = d tau / d sdd):
#: keeps the subproblem strictly convex in u where some b_k vanishes; its share of the
#: objective is ~1e-12 (b u / (tau - target))^2, far below the stopping tolerance.
REGULARISATION_REL = 1e-12
#: A final plan counts as worse than the held-mass plan above this relative margin.
HELD_TOL = 1e-9
#: Weight [1 / (N m)] of the mean of sum_i tau_i^2 in the ``peak`` objective. Lowering the
#: peak by 1 N m is worth 1e4 (N m)^2 of mean squared torque: the peak dominates.
PEAK_EFFORT_WEIGHT = 1e-4
#: Relative tightening of the speed and position bounds in the QP, larger than the solvers'
#: feasibility error (PIQP, Clarabel ~1e-12; OSQP / ProxQP ~1e-8 at the options below), so that
#: the re-integrated plan keeps the true limits.
LIMIT_MARGIN = 1e-7
#: Initial trust radius on the slider positions [m]. (Measured with the whole track, 1 m,
#: instead: the same tracking and effort runs; peak 6 -> 5 SCP iterations on the paper run
#: and on the 8,696-row path but 5 -> 7 on the 1,356-row grid: the peak plans converge
#: linearly, so their count moves by a step or two either way.)
INITIAL_RADIUS = 0.4
#: Smallest trust radius [m] before giving up on further progress.
MIN_RADIUS = 1e-7
#: Accept a step when the actual decrease is at least this fraction of the predicted one.
ACCEPT_RATIO = 0.1
#: Grow the radius after a step with ratio above this that reached the radius.
GOOD_RATIO = 0.75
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
            l2=config.robot.l2,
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


class PlatformMotion(NamedTuple):
    """The platform motion on the time grid, with what the optimisation needs of it.

    Attributes:
        pose: (n, 3) poses [m, m, rad].
        twist: (n, 3) velocities.
        acc: (n, 3) accelerations.
        kin: Inverse kinematics per row.
        taubar: (n, 3) baseline torques [N m].
    """

    pose: np.ndarray
    twist: np.ndarray
    acc: np.ndarray
    kin: Sequence
    taubar: np.ndarray
    extra: Optional[StepSamples] = None


class StepSamples(NamedTuple):
    """Instants inside the steps where the ``peak`` objective also bounds the torques:
    sample j lies ``offset_j`` into step ``step_j`` (after row step_j's time), where the
    platform's state is the one ``poly`` row j was computed from and the sliders follow
    row step_j's law (s = s_k + o sd_k + o^2/2 u_k, sd = sd_k + o u_k, sdd = u_k).
    Used for the one-sided limits at the trajectory's breakpoints, where the platform's
    acceleration jumps (:func:`breakpoint_samples`); they carry no weight in the sums.

    Attributes:
        step: (m,) step index k (0 <= k < n - 1).
        offset: (m,) time into the step [s], in (0, dt].
        poly: Effort polynomials (m rows) at the platform's state there.
    """

    step: np.ndarray
    offset: np.ndarray
    poly: PathPolynomials


class SliderPlan(NamedTuple):
    """Slider motion on the grid: (n, 3) arrays of s [m], sd [m/s], u = sdd [m/s^2]."""

    s: np.ndarray
    sd: np.ndarray
    u: np.ndarray


class PathLinearisation(NamedTuple):
    """Efforts along the grid and their derivatives in each row's (s, sd, u).

    Attributes:
        tau: (n, 3) base torques [N m].
        f: (n, 3) slider forces [N].
        dtau: (n, 3, 9) d tau_k / d(s_k, sd_k, u_k).
        df: (n, 3, 9) d f_k / d(s_k, sd_k, u_k).
        tau_before: (n - 1, 3) torques just before rows 1..n-1 [N m] (row k's state with
            row k-1's acceleration, :func:`efforts_before_rows`; None: not computed).
        f_before: (n - 1, 3) slider forces just before rows 1..n-1 [N].
    """

    tau: np.ndarray
    f: np.ndarray
    dtau: np.ndarray
    df: np.ndarray
    tau_before: Optional[np.ndarray] = None
    f_before: Optional[np.ndarray] = None


class Iteration(NamedTuple):
    """One SCP iteration (reported in summary.json).

    Attributes:
        objective: True objective at the iterate after this iteration.
        predicted: Decrease the convex model predicted for the trial step (None: the
            trial broke a limit after the clean-up and was not evaluated).
        actual: Decrease of the true objective at the trial step (None: not evaluated,
            the trial broke a limit or the model predicted no decrease).
        radius: Trust radius used [m].
        accepted: Whether the trial step was taken.
        qp_time_s: Time in the QP solver [s].
        retries: Subproblem solves after the first that this iteration needed (a solution
            failed the checks: tighter options, smaller radius, another solver).
        solver: The attempt whose solution passed the checks (None: none did;
            :data:`DUAL_BOUND`: none was solved, the loop stopped on the dual bound).
        dual_bound: The iteration ended the loop by the dual bound of the subproblem
            (:func:`rrr_pin.redundancy.riccati.dual_bound`): ``predicted`` is that bound
            of every step's predicted decrease, and no subproblem was solved.
        corrected: The step taken is the second-order correction of a rejected one
            (:func:`_corrected_trial`; ``actual`` is its decrease, ``predicted`` the
            rejected step's, ``qp_time_s`` counts both solves).
    """

    objective: float
    predicted: Optional[float]
    actual: Optional[float]
    radius: float
    accepted: bool
    qp_time_s: float
    retries: int = 0
    solver: Optional[str] = None
    dual_bound: bool = False
    corrected: bool = False


class GlobalResult(NamedTuple):
    """Outcome of :func:`optimise`.

    Attributes:
        plan: The slider motion.
        lin: Efforts (and derivatives) at the plan.
        objective: Objective value (sums over all rows; ``peak`` in N m).
        iterations: The iterations, in order.
        converged: Whether the convergence test (module docstring) was met.
        violations: :func:`violations` of the plan, per limit and end condition.
        reason: Why the loop stopped.
        inexact_solves: Subproblems the solver did not report as solved whose solution
            was used (see :func:`solve_problem`).
        infeasible_trials: Trial steps rejected because they broke a limit after the
            clean-up.
        held_objective: Objective of the plan with the masses held at s = 0 (feasible,
            so never beaten by an optimum: a bug check on every run).
        worse_than_held: Whether the plan's objective is above ``held_objective``
            (relative margin :data:`HELD_TOL`); then ``converged`` is False.
        retries: Extra subproblem solves over all iterations.
    """

    plan: SliderPlan
    lin: PathLinearisation
    objective: float
    iterations: List[Iteration]
    converged: bool
    violations: Dict[str, float]
    reason: str
    inexact_solves: int = 0
    infeasible_trials: int = 0
    held_objective: float = float("nan")
    worse_than_held: bool = False
    retries: int = 0

    @property
    def max_violation(self) -> float:
        """Worst violation of any limit, the start and the end condition [m, m/s or
        m/s^2]."""
        return max(self.violations.values())


class Curvature(NamedTuple):
    """Second-order term of the SQP model (:func:`curvature`): (n, 3, 3, 3) blocks in
    (s_j, sd_j, sdd_j) of row k per row and slider, the exact ones and their positive
    parts."""

    exact: np.ndarray
    convex: np.ndarray


def integrate_plan(u: np.ndarray, dt: float) -> SliderPlan:
    """Exact rows (s, sd) of piecewise-constant accelerations ``u`` (n, 3) from rest at 0
    (compiled: :func:`rrr_pin.redundancy._compiled.integrate_rows`, which the clean-up of
    a solution uses too)."""
    from ._compiled import integrate_rows

    u = np.ascontiguousarray(u, dtype=float)
    s, sd = np.zeros_like(u), np.zeros_like(u)
    if u.shape[0]:
        with interrupts_deferred():
            integrate_rows(u, float(dt), s, sd)
    return SliderPlan(s, sd, u)


def effort_maps(dynamics, motion: PlatformMotion) -> List[np.ndarray]:
    """:meth:`~rrr_pin.dynamics.RRRDynamics.effort_map` of every row (slider-independent)."""
    return [
        dynamics.effort_map(motion.pose[k], motion.twist[k], motion.acc[k], kin=motion.kin[k])
        for k in range(motion.pose.shape[0])
    ]


def linearise_path(
    dynamics, motion: PlatformMotion, plan: SliderPlan, maps: Optional[Sequence[np.ndarray]] = None
) -> PathLinearisation:
    """:meth:`~rrr_pin.dynamics.RRRDynamics.linearise` at every row of the plan.

    Args:
        dynamics: The robot's dynamics.
        motion: Platform motion on the grid.
        plan: Slider motion on the grid.
        maps: :func:`effort_maps` of ``motion``, if computed (faster).
    """
    n = plan.s.shape[0]
    tau, f = np.empty((n, 3)), np.empty((n, 3))
    dtau, df = np.empty((n, 3, 9)), np.empty((n, 3, 9))
    lin = dynamics.linearise
    for k in range(n):
        r = lin(
            motion.pose[k],
            motion.twist[k],
            motion.acc[k],
            plan.s[k],
            plan.sd[k],
            plan.u[k],
            kin=motion.kin[k],
            effort_map=None if maps is None else maps[k],
        )
        tau[k], f[k], dtau[k], df[k] = r.tau, r.f, r.dtau, r.df
    tau_before, f_before = efforts_before_rows(tau, f, dtau, df, plan.u)
    return PathLinearisation(tau, f, dtau, df, tau_before, f_before)


def efforts_before_rows(
    tau: np.ndarray, f: np.ndarray, dtau: np.ndarray, df: np.ndarray, u: np.ndarray
) -> Tuple[np.ndarray, np.ndarray]:
    """Efforts just before rows 1..n-1 from the rows' own efforts and derivatives.

    Row k-1's acceleration is held until t_k, so just before row k the state is row k's
    with the acceleration u_{k-1}; the efforts are affine in the acceleration, so
    ``tau(t_k^-) = tau_k + (d tau_k / d u_k) (u_{k-1} - u_k)`` exactly (likewise f).

    Args:
        tau, f: (n, 3) efforts at the rows [N m], [N].
        dtau, df: (n, 3, 9) their derivatives in (s_k, sd_k, u_k).
        u: (n, 3) accelerations [m/s^2].

    Returns:
        ``(tau_before, f_before)``, each (n - 1, 3).
    """
    i = np.arange(3)
    du = u[:-1] - u[1:]
    return (
        tau[1:] + dtau[1:, i, 6 + i] * du,
        f[1:] + df[1:, i, 6 + i] * du,
    )


def sample_weights(n: int) -> np.ndarray:
    """Weights of the rows' effort samples in the sums (:func:`objective_value`): rows
    0..n-1, then the values just before rows 1..n-1. Every row counts its two one-sided
    values half each (row 0 has one: weight 1), so the weights sum to n and a plan whose
    accelerations do not jump has the rows-only sums of squares."""
    w = np.full(2 * n - 1, 0.5)
    w[0] = 1.0
    return w


def _stack_samples(rows: np.ndarray, before: Optional[np.ndarray]) -> np.ndarray:
    """Rows' values, then the values before rows 1..n-1 (the rows' own when None)."""
    return np.concatenate([rows, rows[1:] if before is None else before], axis=0)


def _sample_objective(
    settings: GlobalSettings,
    tau: np.ndarray,
    f: np.ndarray,
    target: np.ndarray,
    weight: np.ndarray,
    n: int,
) -> float:
    """The objective of effort samples (M, 3) with weights (M,) in the sums (every sample
    counts in the peak); ``n`` rows."""
    w = weight[:, None]
    if settings.objective == "peak":
        return float(np.max(np.abs(tau))) + PEAK_EFFORT_WEIGHT * float(np.sum(w * tau**2)) / n
    r = tau - target
    val = float(np.sum(w * r**2))
    if settings.force_weight:
        val += settings.force_weight * float(np.sum(w * f**2))
    return val


def objective_value(
    settings: GlobalSettings,
    tau: np.ndarray,
    f: np.ndarray,
    taubar: np.ndarray,
    tau_before: Optional[np.ndarray] = None,
    f_before: Optional[np.ndarray] = None,
) -> float:
    """The configured objective of efforts ``tau``, ``f`` (n, 3) (without regularisation).

    The accelerations are piecewise constant, so the efforts jump at the rows where the
    acceleration does; the objective counts both one-sided values of every row: the
    row's own and the one just before it (``tau_before``, ``f_before``: (n - 1, 3), for
    rows 1..n-1; None: equal to the rows', a plan without jumps). ``tracking`` and
    ``effort`` sum the squares of both, half each (:func:`sample_weights`; (N m)^2);
    ``peak`` is the largest |tau| of either side (N m) plus its small effort term
    (:data:`PEAK_EFFORT_WEIGHT`). (:func:`plan_objective` adds the samples of
    :attr:`PlatformMotion.extra` to the peak.)
    """
    n = tau.shape[0]
    taus, fs = _stack_samples(tau, tau_before), _stack_samples(f, f_before)
    target = (
        settings.lambda_ * _stack_samples(taubar, None)
        if settings.objective == "tracking"
        else np.zeros_like(taus)
    )
    return _sample_objective(settings, taus, fs, target, sample_weights(n), n)


def _chain(d: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Derivatives (m, 3, 9) in the sliders' state (s, sd, sdd) at ``offset`` [s] into a
    step as derivatives in the state of the step's row (s_k, sd_k, u_k)."""
    tau = offset[:, None, None]
    out = d.copy()
    out[:, :, 3:6] += tau * d[:, :, 0:3]
    out[:, :, 6:9] += 0.5 * tau * tau * d[:, :, 0:3] + tau * d[:, :, 3:6]
    return out


class _Samples(NamedTuple):
    """Every effort the objective counts, linearised around the plan: rows 0..n-1, the
    values just before rows 1..n-1, then :attr:`PlatformMotion.extra`. Sample j depends
    on its step's row state x = (s, sd, u) only: ``tau_j ~ c_tau_j + J_tau_j x_step_j``.

    Attributes:
        step: (M,) row whose state the sample depends on.
        offset: (M,) time after that row [s].
        weight: (M,) weight in the sums (0 for the extra samples).
        tau, f: (M, 3) efforts at the plan.
        J_tau, J_f: (M, 3, 9) their derivatives in (s_step, sd_step, u_step).
        c_tau, c_f: (M, 3) constants of the linear model. (``J_f`` and ``c_f`` are
            read-only zeros where the objective does not count the forces,
            ``force_weight = 0``.)
    """

    step: np.ndarray
    offset: np.ndarray
    weight: np.ndarray
    tau: np.ndarray
    f: np.ndarray
    J_tau: np.ndarray
    J_f: np.ndarray
    c_tau: np.ndarray
    c_f: np.ndarray


#: The last :func:`_samples` call's arguments and result: an SCP iteration asks for the
#: samples of one iterate several times (model, scale, subproblem, curvature). Compared
#: by identity; the arguments are immutable NamedTuples and frozen settings, and the
#: entry keeps them alive, so an identity cannot be reused by another object.
_SAMPLES_MEMO: List[Tuple[object, ...]] = []


def _samples(
    settings: GlobalSettings, motion: PlatformMotion, plan: SliderPlan, lin: PathLinearisation
) -> _Samples:
    if _SAMPLES_MEMO:
        a, b, c, d, out = _SAMPLES_MEMO[0]
        if a is settings and b is motion and c is plan and d is lin:
            return out  # type: ignore[return-value]
    out = _compute_samples(settings, motion, plan, lin)
    _SAMPLES_MEMO[:] = [(settings, motion, plan, lin, out)]
    return out


def _compute_samples(
    settings: GlobalSettings, motion: PlatformMotion, plan: SliderPlan, lin: PathLinearisation
) -> _Samples:
    from ._compiled import row_samples

    n = plan.s.shape[0]
    dt = settings.dt
    if lin.tau_before is None or lin.f_before is None:
        tb, fb = efforts_before_rows(lin.tau, lin.f, lin.dtau, lin.df, plan.u)
    else:
        tb, fb = lin.tau_before, lin.f_before
    k = np.arange(n)
    # just before row k+1: row k+1's state and Jacobian (evaluated there) with u_k,
    # through row k's law over a whole step
    ex = motion.extra
    m_ex = ex.step.size if ex is not None else 0
    nr = 2 * n - 1
    M = nr + m_ex
    step = np.empty(M, np.int64)
    step[:n], step[n:nr] = k, k[:-1]
    offset = np.zeros(M)
    offset[n:nr] = dt
    weight = np.zeros(M)
    weight[:nr] = sample_weights(n)
    tau, f = np.empty((M, 3)), np.empty((M, 3))
    tau[:n], tau[n:nr] = lin.tau, tb
    f[:n], f[n:nr] = lin.f, fb
    J_tau, c_tau = np.empty((M, 3, 9)), np.empty((M, 3))
    # the rows' samples compiled (their derivatives carried through the step and the
    # models' constants in one pass: 1.4 -> 0.1 ms per iterate on the paper run)
    with interrupts_deferred():
        row_samples(
            np.ascontiguousarray(lin.tau, dtype=float),
            np.ascontiguousarray(tb, dtype=float),
            np.ascontiguousarray(lin.dtau, dtype=float),
            np.ascontiguousarray(plan.s, dtype=float),
            np.ascontiguousarray(plan.sd, dtype=float),
            np.ascontiguousarray(plan.u, dtype=float),
            float(dt),
            J_tau,
            c_tau,
        )
    # the forces' linear model only where the objective counts them (force_weight > 0)
    forces = bool(settings.force_weight)
    J_fs = [lin.df, _chain(lin.df[1:], offset[n:nr])] if forces else []
    if ex is not None and m_ex:
        from ._compiled import point_samples

        step[nr:], offset[nr:] = ex.step, ex.offset
        s_, sd_, u_ = step_sample_states(ex, plan)
        lin_ex = linearise_poly(ex.poly, SliderPlan(s_, sd_, u_))
        tau[nr:], f[nr:] = lin_ex.tau, lin_ex.f
        # (compiled, as the rows' samples)
        with interrupts_deferred():
            point_samples(
                lin_ex.tau,
                lin_ex.dtau,
                np.ascontiguousarray(offset[nr:]),
                np.ascontiguousarray(step[nr:]),
                *(np.ascontiguousarray(a, dtype=float) for a in (plan.s, plan.sd, plan.u)),
                J_tau[nr:],
                c_tau[nr:],
            )
        if forces:
            J_fs.append(_chain(lin_ex.df, offset[nr:]))
    if forces:
        J_f = np.concatenate(J_fs)
        x = np.concatenate([plan.s, plan.sd, plan.u], axis=1)  # (n, 9)
        c_f = f - _sample_products(J_f, x, step)
    else:  # (read-only zeros: nothing uses them)
        J_f = np.broadcast_to(0.0, J_tau.shape)
        c_f = np.broadcast_to(0.0, tau.shape)
    return _Samples(step, offset, weight, tau, f, J_tau, J_f, c_tau, c_f)


def _sample_products(J: np.ndarray, x: np.ndarray, step: np.ndarray) -> np.ndarray:
    """(M, 3): ``J[m] @ x[step[m]]`` for derivatives J (M, 3, 9) and rows' states x (n, 9)
    (compiled: :func:`rrr_pin.redundancy._compiled.sample_products`)."""
    from ._compiled import sample_products

    out = np.empty(J.shape[:2])
    with interrupts_deferred():
        sample_products(
            np.ascontiguousarray(J), np.ascontiguousarray(x), np.ascontiguousarray(step), out
        )
    return out


def _targets(settings: GlobalSettings, motion: PlatformMotion, smp: _Samples) -> np.ndarray:
    """Target torque of every sample: ``lambda taubar`` for ``tracking`` (a row's, and
    the next row's for the value just before it: the platform's state is continuous
    there), else 0; 0 for the extra samples (no weight in the sums). Read-only: the same
    for every iterate of a run, so the last one is kept (compared by identity, as
    :func:`_samples`' arguments)."""
    if _TARGETS_MEMO:
        a, b, shape, out = _TARGETS_MEMO[0]
        if a is settings and b is motion and shape == smp.tau.shape:
            return out  # type: ignore[return-value]
    out = np.zeros_like(smp.tau)
    if settings.objective == "tracking":
        n = motion.taubar.shape[0]
        out[: 2 * n - 1] = settings.lambda_ * _stack_samples(motion.taubar, None)
    out.flags.writeable = False
    _TARGETS_MEMO[:] = [(settings, motion, smp.tau.shape, out)]
    return out


#: :func:`_targets`' last arguments and result.
_TARGETS_MEMO: List[Tuple[object, ...]] = []


def plan_objective(
    settings: GlobalSettings, motion: PlatformMotion, plan: SliderPlan, lin: PathLinearisation
) -> float:
    """The objective the optimisation minimises, at a plan with efforts ``lin``: the
    rows and the values just before them (:func:`objective_value`), and for ``peak``
    also the samples of :attr:`PlatformMotion.extra`."""
    smp = _samples(settings, motion, plan, lin)
    return _sample_objective(
        settings, smp.tau, smp.f, _targets(settings, motion, smp), smp.weight, plan.s.shape[0]
    )


class _Layout:
    """Index structure of the sparse QP, fixed for a given grid (values change per
    iteration).

    Variables z = [x_0, ..., x_{n-1}, t] with x_k = (s_k, sd_k, u_k) at 9k..9k+8 and the
    epigraph variable t (peak objective only) at 9n. (Per-row copies of t tied by
    t_{k+1} = t_k make the KKT matrix banded, but PIQP then takes 6x longer per
    iteration on the paper run: measured 13 vs 2 ms.)

    Every effort sample depends on the state of one row (:class:`_Samples`: the value
    just before row k+1 through row k's law), so P is block diagonal (one 9x9 block per
    row, the sum of its samples' terms) and each peak row has 10 entries.
    """

    def __init__(self, n: int, dt: float, terminal: str, peak: bool, steps: np.ndarray):
        self.n, self.peak = n, peak
        w = 9
        self.nz = w * n + (1 if peak else 0)
        self.x_index = w * np.arange(n)[:, None] + np.arange(9)[None, :]  # (n, 9)
        m = steps.shape[0]
        # Equalities A z = 0: integration between rows, start, end.
        k = np.arange(n - 1)
        a, b = (w * k)[:, None], (w * (k + 1))[:, None]
        i = np.arange(3)[None, :]
        me = 3 * (n - 1)
        r_s = (2 * (3 * k[:, None] + i)).ravel()  # s_{k+1} - s_k - dt sd_k - dt^2/2 u_k
        r_v = r_s + 1  # sd_{k+1} - sd_k - dt u_k
        rows = [np.repeat(r_s, 4), np.repeat(r_v, 3)]
        cols = [
            np.stack([b + i, a + i, a + 3 + i, a + 6 + i], axis=-1).ravel(),
            np.stack([b + 3 + i, a + 3 + i, a + 6 + i], axis=-1).ravel(),
        ]
        vals = [np.tile([1.0, -1.0, -dt, -0.5 * dt * dt], me), np.tile([1.0, -1.0, -dt], me)]
        r = 2 * me
        fixed = list(range(6))  # s_0, sd_0
        if terminal == "rest":
            fixed += [w * (n - 1) + j for j in range(9)]
        rows.append(r + np.arange(len(fixed)))
        cols.append(np.array(fixed))
        vals.append(np.ones(len(fixed)))
        r += len(fixed)
        self.A = sp.csc_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(r, self.nz)
        )
        self.b = np.zeros(r)
        # Block-diagonal 9x9 pattern of P (row-major within each block).
        kk = np.arange(n)[:, None, None]
        ii = np.arange(9)[None, :, None]
        jj = np.arange(9)[None, None, :]
        P_rows = np.broadcast_to(w * kk + ii, (n, 9, 9)).ravel()
        P_cols = np.broadcast_to(w * kk + jj, (n, 9, 9)).ravel()
        self.P_pattern = _CscPattern(P_rows, P_cols, (self.nz, self.nz))
        if peak:
            self.t_index = w * n
            # Rows 2 (3j + i) and 2 (3j + i) + 1: +-(dtau_ji . x_step_j) - t <= -+c_ji.
            base = np.repeat(self.x_index[steps], 3, axis=0)  # (3m, 9)
            tcol = np.full(3 * m, self.t_index)
            G_rows = np.concatenate(
                [
                    np.repeat(2 * np.arange(3 * m), 9),
                    np.repeat(2 * np.arange(3 * m) + 1, 9),
                    2 * np.arange(3 * m),
                    2 * np.arange(3 * m) + 1,
                ]
            )
            G_cols = np.concatenate([base.ravel(), base.ravel(), tcol, tcol])
            self.G_pattern = _CscPattern(G_rows, G_cols, (6 * m, self.nz))


@functools.lru_cache(maxsize=8)
def _cached_layout(n: int, dt: float, terminal: str, peak: bool, steps: bytes) -> _Layout:
    return _Layout(n, dt, terminal, peak, np.frombuffer(steps, dtype=np.int64))


def _layout(settings: GlobalSettings, motion: PlatformMotion, n: int) -> _Layout:
    """The :class:`_Layout` of a grid and its samples, built once per process (its arrays
    are only read; building one takes a few ms on the paper run's 679 rows)."""
    k = np.arange(n, dtype=np.int64)
    parts = [k, k[:-1]]
    if motion.extra is not None:
        parts.append(np.asarray(motion.extra.step, dtype=np.int64))
    steps = np.concatenate(parts)
    return _cached_layout(
        n, settings.dt, settings.terminal, settings.objective == "peak", steps.tobytes()
    )


class _CscPattern:
    """A fixed sparsity pattern in CSC form, filled with new values in coordinate order
    (the order of ``rows``, ``cols``) without re-sorting them every iteration. The pairs
    must be distinct. Every matrix it fills has the same ``nnz`` (explicit zeros kept),
    so :class:`PiqpSession` always reuses its factorisation's symbolic part."""

    def __init__(self, rows: np.ndarray, cols: np.ndarray, shape: Tuple[int, int]):
        order = np.lexsort((rows, cols))  # column-major, rows ascending within a column
        self.order, self.shape = order, shape
        self.indices = np.asarray(rows[order], dtype=np.int32)
        self.indptr = np.zeros(shape[1] + 1, dtype=np.int32)
        np.cumsum(np.bincount(cols, minlength=shape[1]), out=self.indptr[1:])

    def fill(self, values: np.ndarray) -> sp.csc_matrix:
        """The matrix with ``values`` (in coordinate order) at the pattern's entries."""
        return sp.csc_matrix(
            (values[self.order], self.indices.copy(), self.indptr.copy()), shape=self.shape
        )


def _weights(settings: GlobalSettings, n: int) -> Tuple[float, float]:
    """(w_tau, w_f): the objective is sum_j weight_j (w_tau ||tau_j - target_j||^2 +
    w_f ||f_j||^2) over the samples (+ the peak for ``peak``)."""
    if settings.objective == "peak":
        return PEAK_EFFORT_WEIGHT / n, 0.0
    return 1.0, settings.force_weight


def curvature(
    settings: GlobalSettings,
    motion: PlatformMotion,
    poly: PathPolynomials,
    lin: PathLinearisation,
    plan: SliderPlan,
    multipliers: Optional[np.ndarray] = None,
    stacked: Optional[PathPolynomials] = None,
) -> Curvature:
    """Second-order term of the SQP model at the iterate ``lin`` was taken at.

    The first-order model (:func:`model_value`) linearises the torques; what it leaves
    out is the torques' own curvature weighted by the objective's sensitivity to them:
    ``2 w_tau weight_j (tau_j - target_j)`` for the sums of squares, plus the epigraph
    constraints' multipliers (signed, from the previous subproblem) for ``peak``. Each
    sample's torque is quadratic in the sliders' (s, sd) at its instant, an affine map
    of its row's (s_k, sd_k, u_k): one 3x3 block per row and slider. That term is exact
    but may be indefinite; its positive part per block keeps every subproblem convex.

    Args:
        settings: Objective.
        motion: Platform motion (the baseline torques of ``tracking``, the extra samples).
        poly: Effort polynomials of the path's rows.
        lin: Efforts at the iterate.
        plan: The iterate.
        multipliers: (M, 3) multipliers of the ``peak`` constraints ``|tau_j| <= t`` (in
            the order of the samples: rows, before-rows, extra) in the objective's units
            (None: first iteration, none known yet).
        stacked: :func:`sample_polynomials` of ``poly`` and ``motion``, if computed
            (the same for every iteration of a run).
    """
    n = lin.tau.shape[0]
    smp = _samples(settings, motion, plan, lin)
    w_tau, _ = _weights(settings, n)
    weights = 2.0 * w_tau * smp.weight[:, None] * (smp.tau - _targets(settings, motion, smp))
    if multipliers is not None:
        weights = weights + multipliers
    if stacked is None:
        stacked = sample_polynomials(poly, motion)
    # each sample's curvature in its own (s_j, sd_j) (stacked.curvature(weights)), then
    # through s = s_k + o sd_k + o^2/2 u_k, sd = sd_k + o u_k: M^T H M, M = [[1, o, o^2/2],
    # [0, 1, o]], in the row's (s_j, sd_j, u_j), summed into the rows (compiled: 0.1
    # against 0.9 ms in NumPy on the paper run)
    from ._compiled import sample_curvature_rows

    exact = np.zeros((n, 3, 3, 3))
    with interrupts_deferred():
        sample_curvature_rows(
            np.ascontiguousarray(weights, dtype=float),
            np.ascontiguousarray(stacked.Tss, dtype=float),
            np.ascontiguousarray(stacked.Tssd, dtype=float),
            np.ascontiguousarray(smp.offset, dtype=float),
            np.ascontiguousarray(smp.step),
            exact,
        )
    return Curvature(exact, positive_part(exact))


def sample_polynomials(poly: PathPolynomials, motion: PlatformMotion) -> PathPolynomials:
    """The effort polynomials of every sample the objective counts, in the samples'
    order: the rows', the next rows' (the values just before them) and those of
    :attr:`PlatformMotion.extra`."""
    parts = [poly, PathPolynomials(*(a[1:] for a in poly))]
    if motion.extra is not None and motion.extra.step.size:
        parts.append(motion.extra.poly)
    return PathPolynomials(*(np.concatenate(arrays) for arrays in zip(*parts, strict=True)))


def build_problem(
    settings: GlobalSettings,
    motion: PlatformMotion,
    plan: SliderPlan,
    lin: PathLinearisation,
    radius: float,
    layout: Optional[_Layout] = None,
    curv: Optional[Curvature] = None,
    objective: Optional[float] = None,
    tau_shift: Optional[np.ndarray] = None,
) -> qpsolvers.Problem:
    """The convex subproblem around ``plan`` as a sparse ``qpsolvers.Problem``.

    Args:
        settings: Objective, limits, end condition.
        motion: Platform motion (for the baseline torques of ``tracking``, the extra
            samples of ``peak``).
        plan: Current iterate (feasible).
        lin: Efforts and derivatives at ``plan``.
        radius: Trust radius on the slider positions [m].
        layout: Index structure (built if omitted).
        curv: Second-order term (:func:`curvature`; its convex part is used), or None
            for the first-order model.
        objective: :func:`plan_objective` at ``plan``, if the caller has it (it sets
            the scale; computed if omitted).
        tau_shift: ``peak`` only: (M, 3) added to the torque samples' linear models
            in the epigraph rows (a second-order correction, :func:`_corrected_trial`)
            [N m].

    Returns:
        The QP in z (see :class:`_Layout`). Its objective is the model divided by the
        objective at ``plan`` (:func:`problem_scale`), so that the subproblem is
        normalised whatever the path's length and torque scale.
    """
    from ._compiled import stage_blocks, weighted_normal_rows

    n = plan.s.shape[0]
    peak = settings.objective == "peak"
    if layout is None:
        layout = _layout(settings, motion, n)
    smp = _samples(settings, motion, plan, lin)
    w_tau, w_f = _weights(settings, n)
    target = _targets(settings, motion, smp)
    if objective is None:
        objective = _sample_objective(settings, smp.tau, smp.f, target, smp.weight, n)
    scale = 1.0 / _positive(objective)
    # sum_j weight_j (w_tau ||c_j - target_j + J_j x_j||^2 + w_f ||d_j + D_j x_j||^2),
    # summed into the rows' blocks
    J, D = smp.J_tau, smp.J_f
    live = slice(0, 2 * n - 1)  # the samples with a weight in the sums
    wl, steps = smp.weight[live], np.ascontiguousarray(smp.step[live])
    # d tau / d sdd is diagonal (b): eps relative to its scale makes the u-block definite
    # even where a b_k vanishes, without moving the optimum (module docstring)
    j3 = np.arange(3)
    bscale = float(np.max(np.abs(lin.dtau[:, j3, 6 + j3]))) ** 2
    reg = REGULARISATION_REL * w_tau * max(bscale, 1e-300)
    Hc = np.zeros((0, 3, 3, 3)) if curv is None else np.ascontiguousarray(curv.convex)
    H, g = np.zeros((n, 9, 9)), np.zeros((n, 9))
    # (compiled: 0.2 against 1.4 ms in NumPy for the paper run's 1,357 samples)
    with interrupts_deferred():
        weighted_normal_rows(
            np.ascontiguousarray(J[live]),
            np.ascontiguousarray(smp.c_tau[live] - target[live]),
            w_tau * wl,
            steps,
            H,
            g,
        )
        if w_f:
            weighted_normal_rows(
                np.ascontiguousarray(D[live]),
                np.ascontiguousarray(smp.c_f[live]),
                w_f * wl,
                steps,
                H,
                g,
            )
        # + 1/2 (x - x̄)^T Hc (x - x̄) on each row and slider's (s_j, sd_j, u_j) (the
        # curvature's convex part), then everything times scale: H and g become the
        # stage form's blocks
        stage_blocks(
            H,
            g,
            reg,
            Hc,
            np.ascontiguousarray(plan.s, dtype=float),
            np.ascontiguousarray(plan.sd, dtype=float),
            np.ascontiguousarray(plan.u, dtype=float),
            scale,
        )
    Q_st, q_st = H, g
    pattern = layout.P_pattern
    q = np.zeros(layout.nz)
    q[layout.x_index] = q_st
    # Bounds: limits, trust region on s.
    l2, v, a_ = settings.l2, settings.sdot_max, settings.sddot_max
    from ._compiled import stage_bounds

    lb = np.empty((n, 9))
    ub = np.empty((n, 9))
    l2m, vm = l2 * (1.0 - LIMIT_MARGIN), v * (1.0 - LIMIT_MARGIN)
    # (the current iterate stays inside its box even if it sits in the margin band)
    with interrupts_deferred():
        stage_bounds(
            np.ascontiguousarray(plan.s, dtype=float),
            np.ascontiguousarray(plan.sd, dtype=float),
            float(radius),
            float(l2m),
            float(vm),
            float(a_),
            lb,
            ub,
        )
    G_ineq: Optional[Callable[[], sp.csc_matrix]] = None
    h: Optional[np.ndarray] = None
    lb_z, ub_z = np.zeros(layout.nz), np.full(layout.nz, np.inf)  # t >= 0 for peak
    lb_z[layout.x_index], ub_z[layout.x_index] = lb, ub
    if peak:
        q[layout.t_index] = 1.0
        # in the subproblem's units: t' = scale t (1 at the iterate), rows times scale;
        # the stage form's rows 2r and 2r + 1 are the two sides of torque sample r
        # (compiled: one pass instead of NumPy's eight, 0.6 -> 0.1 ms on the paper run)
        from ._compiled import epigraph_rows

        m = J.shape[0]
        g_st, g_row, h = np.empty((6 * m, 9)), np.empty(6 * m, np.int64), np.empty(6 * m)
        with interrupts_deferred():
            epigraph_rows(
                np.ascontiguousarray(J, dtype=float),
                np.ascontiguousarray(
                    smp.c_tau if tau_shift is None else smp.c_tau + tau_shift, dtype=float
                ),
                np.ascontiguousarray(smp.step, dtype=np.int64),
                float(scale),
                g_st,
                g_row,
                h,
            )
        G_pattern = layout.G_pattern

        def G_ineq() -> sp.csc_matrix:  # (built on demand: StagedProblem)
            ones = -np.ones(3 * m)
            return G_pattern.fill(
                np.concatenate([g_st[0::2].ravel(), g_st[1::2].ravel(), ones, ones])
            )

        c_st, h_st = -np.ones(6 * m), h
    else:
        g_st, g_row, c_st, h_st = np.zeros((0, 9)), np.zeros(0, np.int64), np.zeros(0), np.zeros(0)
    # the same problem in stage form for the structured solver (it reads these arrays
    # instead of taking the sparse matrices apart)
    from .riccati import StageProblem

    stages = StageProblem(
        Q_st,
        q_st,
        lb,
        ub,
        settings.dt,
        settings.terminal == "rest",
        peak,
        1.0 if peak else 0.0,
        0.0,
        np.inf,
        g_st,
        np.asarray(g_row, np.int64),
        c_st,
        np.asarray(h_st, float),
    )
    # (copies: the layout is shared by every subproblem of the grid, :func:`_layout`, and
    # the solver interfaces need writeable arrays)
    return StagedProblem(
        lambda: pattern.fill(Q_st.ravel()),
        q,
        G_ineq,
        h,
        layout.A.copy,
        layout.b.copy(),
        lb_z,
        ub_z,
        stages=stages,
    )


class _BuiltOnDemand:
    """An attribute that may be set to a function of no arguments: the first read calls
    it and keeps what it returns (:class:`StagedProblem`'s P and G)."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.slot = "_" + name

    def __get__(self, obj: Any, objtype: Any = None) -> Any:
        if obj is None:
            return self
        value = getattr(obj, self.slot)
        if callable(value):
            value = value()
            setattr(obj, self.slot, value)
        return value

    def __set__(self, obj: Any, value: Any) -> None:
        setattr(obj, self.slot, value)


class StagedProblem(qpsolvers.Problem):
    """A ``qpsolvers.Problem`` that also carries its stage form
    (:class:`~rrr_pin.redundancy.riccati.StageProblem`, the same numbers) for the
    structured solver, which reads nothing else; the other solvers use the matrices.

    ``P``, ``G`` and ``A`` may be given as functions of no arguments that build them:
    they are then built on first access. The structured solver, :func:`verify_solution`
    and :func:`solve_working_set` never ask for them where the stage form is there (their
    products by the stage form's blocks, rows and dynamics instead:
    :func:`_hessian_product`, :func:`_row_products`, :func:`_equality_products`), which
    saves filling ~55,000 entries of P per subproblem on the paper run, ~80,000 of G for
    ``peak``, and a copy of A. Whether there are inequalities is ``h is not None``."""

    P = _BuiltOnDemand()
    G = _BuiltOnDemand()
    A = _BuiltOnDemand()

    def __init__(self, P: Any, q: Any, G: Any = None, *args: Any, stages: Any = None) -> None:
        super().__init__(P, q, G, *args)
        self.stages = stages


def _positive(J: float) -> float:
    return J if J > 0.0 else 1.0


def problem_scale(
    settings: GlobalSettings,
    lin: PathLinearisation,
    motion: PlatformMotion,
    plan: SliderPlan,
    objective: Optional[float] = None,
) -> float:
    """Factor of the subproblem's objective: 1 / (objective at the iterate ``plan``), so
    that the QP's objective is 1 at the current plan (for a zero objective: 1).
    ``objective``: that objective where the caller has it (:func:`plan_objective`'s
    value; computed if None)."""
    if objective is None:
        objective = plan_objective(settings, motion, plan, lin)
    return 1.0 / _positive(objective)


def iterate_variables(
    settings: GlobalSettings,
    plan: SliderPlan,
    lin: PathLinearisation,
    motion: PlatformMotion,
    objective: Optional[float] = None,
) -> np.ndarray:
    """The current plan as the subproblem's variables z (with ``t' = scale max |tau|``
    over every sample for ``peak``, :func:`problem_scale`; ``objective`` as there): a
    feasible point of every subproblem built around it."""
    z = np.concatenate([plan.s, plan.sd, plan.u], axis=1).ravel()
    if settings.objective == "peak":
        scale = problem_scale(settings, lin, motion, plan, objective)
        smp = _samples(settings, motion, plan, lin)
        z = np.append(z, scale * float(np.max(np.abs(smp.tau))))
    return z


def model_value(
    settings: GlobalSettings,
    motion: PlatformMotion,
    plan: SliderPlan,
    lin: PathLinearisation,
    new: SliderPlan,
    curv: Optional[Curvature] = None,
    exact: bool = False,
) -> float:
    """The model's value at ``new`` (same units as :func:`plan_objective`).

    Without ``curv``: the objective of the linearised efforts (first-order model, exact
    value and gradient at ``plan``). With ``curv``: plus its second-order term, the
    convex part (what the subproblem minimises) or, with ``exact``, the whole of it (then
    the model is the objective's second-order Taylor expansion for the sums of squares).
    """
    n = plan.s.shape[0]
    smp = _samples(settings, motion, plan, lin)
    xn = np.concatenate([new.s, new.sd, new.u], axis=1)
    tau = smp.c_tau + _sample_products(smp.J_tau, xn, smp.step)
    f = smp.c_f + _sample_products(smp.J_f, xn, smp.step) if settings.force_weight else smp.c_f
    val = _sample_objective(settings, tau, f, _targets(settings, motion, smp), smp.weight, n)
    if curv is not None:
        blocks = curv.exact if exact else curv.convex
        val += 0.5 * quadratic_form(blocks, new.s - plan.s, new.sd - plan.sd, new.u - plan.u)
    return val


def linearise_poly(poly: PathPolynomials, plan: SliderPlan) -> PathLinearisation:
    """Efforts and first derivatives at every row of the plan, and the efforts just
    before the rows, from the effort polynomials (all rows at once; same result as
    :func:`linearise_path`)."""
    from ._compiled import linearise_rows

    n = plan.s.shape[0]
    tau, f = np.empty((n, 3)), np.empty((n, 3))
    dtau, df = np.empty((n, 3, 9)), np.empty((n, 3, 9))
    tau_before, f_before = np.empty((max(n - 1, 0), 3)), np.empty((max(n - 1, 0), 3))
    # (compiled: one pass instead of NumPy's ~30 temporaries, 1.0 -> 0.05 ms per call on
    # the paper run; the same numbers as poly.efforts, poly.jacobians and
    # efforts_before_rows to round-off, tested)
    with interrupts_deferred():
        linearise_rows(
            *(np.ascontiguousarray(a, dtype=float) for a in poly),
            np.ascontiguousarray(plan.s, dtype=float),
            np.ascontiguousarray(plan.sd, dtype=float),
            np.ascontiguousarray(plan.u, dtype=float),
            tau,
            f,
            dtau,
            df,
            tau_before,
            f_before,
        )
    return PathLinearisation(tau, f, dtau, df, tau_before, f_before)


def step_sample_states(
    samples: StepSamples, plan: SliderPlan
) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sliders' (s, sd, sdd), each (m, 3), at :class:`StepSamples`, on their step's
    law: s = s_k + o sd_k + o^2/2 u_k, sd = sd_k + o u_k, sdd = u_k."""
    from ._compiled import step_states

    m = samples.step.shape[0]
    s_, sd_, u_ = np.empty((m, 3)), np.empty((m, 3)), np.empty((m, 3))
    with interrupts_deferred():
        step_states(
            np.ascontiguousarray(samples.step, dtype=np.int64),
            np.ascontiguousarray(samples.offset, dtype=float),
            *(np.ascontiguousarray(a, dtype=float) for a in (plan.s, plan.sd, plan.u)),
            s_,
            sd_,
            u_,
        )
    return s_, sd_, u_


def step_sample_efforts(samples: StepSamples, plan: SliderPlan) -> Tuple[np.ndarray, np.ndarray]:
    """The efforts (tau, f), each (m, 3), at :class:`StepSamples` with the sliders on
    their step's law (:func:`step_sample_states`)."""
    return samples.poly.efforts(*step_sample_states(samples, plan))


def breakpoint_samples(
    dynamics, trajectory, t: np.ndarray, nudge: float = 1e-10
) -> Optional[StepSamples]:
    """:class:`StepSamples` at the trajectory's breakpoints where the platform's
    acceleration jumps (its ``breakpoints``: ramp ends, path joins; kept where the
    one-sided accelerations differ by more than 1e-9 m/s^2, rad/s^2): inside a step,
    the one-sided limits from both sides; on a row, the limit from before it (the row's
    own sample is the one after). Evaluated ``nudge`` [s] inside each piece. None when
    there is none.

    Args:
        dynamics: The robot's dynamics.
        trajectory: The platform trajectory (``breakpoints``, ``sample_many``).
        t: (n,) row times [s] (uniform step).
        nudge: Distance of the one-sided evaluations from the breakpoint [s].
    """
    t = np.asarray(t, float)
    n = t.shape[0]
    if n < 2:
        return None
    dt = float(t[1] - t[0])
    snap = 1e-8 * dt
    bp = np.asarray(trajectory.breakpoints, float)
    bp = bp[(bp > t[0] + snap) & (bp <= t[-1] + snap)]
    if bp.size == 0:
        return None
    left, right = trajectory.sample_many(bp - nudge), trajectory.sample_many(bp + nudge)
    jumps = np.max(np.abs(left.acc - right.acc), axis=1) > 1e-9
    steps, times = [], []
    for b in bp[jumps]:
        k = int(np.clip(np.searchsorted(t, b, side="right") - 1, 0, n - 2))
        if abs(b - t[k]) <= snap:  # on row k (k > 0): the limit from before it
            steps.append(k - 1)
            times.append(t[k] - nudge)
        elif abs(b - t[k + 1]) <= snap:  # on row k + 1
            steps.append(k)
            times.append(t[k + 1] - nudge)
        else:
            steps += [k, k]
            times += [b - nudge, b + nudge]
    if not steps:
        return None
    st = np.asarray(steps, dtype=np.int64)
    tt = np.asarray(times, float)
    smp = trajectory.sample_many(tt)
    poly = path_polynomials(dynamics, smp.pose, smp.twist, smp.acc)
    return StepSamples(st, tt - t[st], poly)


class SubproblemSolution(NamedTuple):
    """A subproblem's solution: the variables, whether the solver reported success
    (``False``: a solution the solver did not call solved, usable only if it passes
    :func:`verify_solution`), and the multipliers (None when the solver gave none).

    Attributes:
        z: Primal solution.
        exact: Whether the solver reported it solved.
        y: Multipliers of the equalities.
        z_ineq: Multipliers of the inequalities ``G z <= h`` (>= 0).
        z_box: Multipliers of the bounds (< 0 at a lower, > 0 at an upper bound).
    """

    z: np.ndarray
    exact: bool
    y: Optional[np.ndarray] = None
    z_ineq: Optional[np.ndarray] = None
    z_box: Optional[np.ndarray] = None


#: Tolerances of :func:`verify_solution`, for the normalised subproblem (objective 1 at
#: the current plan, variables in m, m/s, m/s^2). The solvers reach ~1e-12 (primal) and
#: ~1e-10 (dual) at :data:`SOLVER_OPTIONS`; the primal bound is 10x below the limit margin,
#: so that the clean-up has only round-off to remove.
PRIMAL_TOL = 1e-8
#: Dual residual and complementarity, relative to the size of the gradient terms.
DUAL_TOL = 1e-6
#: The subproblem's objective at the solution may exceed its value at the current plan
#: (a feasible point) by this much only (the objective is 1 there).
OBJECTIVE_TOL = 1e-9
#: Largest negative predicted decrease (relative) of a verified step after the clean-up:
#: the clean-up moves the accelerations by ~1e-9 at most, the model by less.
PREDICTED_TOL = 1e-8


class Verification(NamedTuple):
    """Checks of a subproblem's solution (:func:`verify_solution`).

    Attributes:
        ok: All checks passed.
        primal: Largest violation of an equality, inequality or bound.
        dual: Dual residual ``||P z + q + A^T y + G^T z_ineq + z_box||_inf`` (relative).
        complementarity: Largest |multiplier x slack| and wrong-sign multiplier
            (relative).
        objective_excess: Subproblem objective at the solution minus at the current plan.
        message: What failed ('' if ok).
    """

    ok: bool
    primal: float
    dual: float
    complementarity: float
    objective_excess: float
    message: str


def verify_solution(
    problem: qpsolvers.Problem, sol: SubproblemSolution, z0: np.ndarray
) -> Verification:
    """Accept a subproblem's solution only if it is one: primal feasible, a KKT point
    (dual residual, multiplier signs, complementarity) and no worse than the current
    plan ``z0`` (a feasible point) on the subproblem's own objective, within
    :data:`PRIMAL_TOL`, :data:`DUAL_TOL`, :data:`OBJECTIVE_TOL`."""
    # (one block for the compiled products inside, which would each swap the handlers)
    with interrupts_deferred():
        return _verify(problem, sol, z0)


def _verify(problem: qpsolvers.Problem, sol: SubproblemSolution, z0: np.ndarray) -> Verification:
    z = sol.z
    q = problem.q
    if problem.b is None:
        raise ValueError(
            "verify_solution: the subproblem has no equalities (not one of build_problem's)"
        )
    nan = float("nan")
    if z.shape != q.shape or not np.all(np.isfinite(z)):
        return Verification(False, nan, nan, nan, nan, "no finite solution")
    rows = problem.h is not None
    Gz: Optional[np.ndarray] = None  # (once: the primal residual and the complementarity)
    if rows:
        Gmul, GTmul = _row_products(problem)
        Gz = Gmul(z)
    primal = max(_primal_residual(problem, z, Gz), 0.0)

    Pmul = _hessian_product(problem)

    def obj(x: np.ndarray, Px: np.ndarray) -> float:
        # einsum, not `@`: a 1-D `@` goes to BLAS, whose threads on a busy 2-core machine
        # took ~8 ms per dot product above ~10^4 entries (measured; 3 us in one thread)
        return 0.5 * _dot(x, Px) + _dot(q, x)

    Pz = Pmul(z)  # (once: the objective and the dual residual both use it)
    obj0 = obj(z0, Pmul(z0))
    excess = obj(z, Pz) - obj0
    if any(m is None for m in (sol.y, sol.z_box)) or (rows and sol.z_ineq is None):
        return Verification(False, primal, nan, nan, excess, "no multipliers")
    y, zb = np.asarray(sol.y, float), np.asarray(sol.z_box, float)
    grad = Pz + q + _equality_products(problem)[1](y) + zb
    ref = max(1.0, float(np.max(np.abs(q))), float(np.max(np.abs(Pz))))
    from ._compiled import bound_complementarity

    comp = [
        bound_complementarity(
            z, *(np.ascontiguousarray(a, dtype=float) for a in (problem.lb, problem.ub, zb))
        )
    ]
    if Gz is not None:
        zi = np.asarray(sol.z_ineq, float)
        grad = grad + GTmul(zi)
        comp.append(float(np.max(np.abs(zi * (problem.h - Gz)))))
        comp.append(float(max(0.0, -np.min(zi))))
    dual = float(np.max(np.abs(grad))) / ref
    compl = max(comp) / ref
    fails = []
    if not np.isfinite(primal) or primal > PRIMAL_TOL:
        fails.append(f"primal residual {primal:.2e} > {PRIMAL_TOL:g}")
    if not np.isfinite(dual) or dual > DUAL_TOL:
        fails.append(f"dual residual {dual:.2e} > {DUAL_TOL:g}")
    if not np.isfinite(compl) or compl > DUAL_TOL:
        fails.append(f"complementarity {compl:.2e} > {DUAL_TOL:g}")
    if not np.isfinite(excess) or excess > OBJECTIVE_TOL * max(1.0, abs(obj0)):
        fails.append(f"objective {excess:.2e} above the current plan's")
    return Verification(not fails, primal, dual, compl, excess, "; ".join(fails))


def _hessian_product(problem: qpsolvers.Problem) -> Callable[[np.ndarray], np.ndarray]:
    """x -> P x: by the stage form's blocks where the problem carries one (the same
    numbers as P, :class:`StagedProblem`, without building the sparse matrix), else by
    the matrix."""
    st = getattr(problem, "stages", None)
    if st is None:
        return lambda x: problem.P @ x
    Q = np.ascontiguousarray(st.Q)
    n = Q.shape[0]

    def product(x: np.ndarray) -> np.ndarray:
        from ._compiled import block_matvec

        out = np.zeros_like(x)  # (t, if any, has no quadratic term)
        with interrupts_deferred():
            block_matvec(Q, _rows_view(x, n), out[: 9 * n].reshape(n, 9))
        return out

    return product


def _row_products(
    problem: qpsolvers.Problem,
) -> Tuple[Callable[[np.ndarray], np.ndarray], Callable[[np.ndarray], np.ndarray]]:
    """(x -> G x, v -> G' v): by the stage form's rows ``g_r . x_k(r) + c_r t`` where the
    problem carries one (the same numbers as G, :class:`StagedProblem`), else by the
    matrix."""
    st = getattr(problem, "stages", None)
    if st is None:
        G: Any = problem.G
        return (lambda x: G @ x), (lambda v: G.T @ v)
    from ._compiled import row_products, row_transpose
    from .riccati import _paired

    n = st.Q.shape[0]
    nz = 9 * n
    # (compiled, each pair of rows g, -g formed once: G x in 0.13 against 0.71 ms by
    # NumPy's einsum, G' v in 0.18 ms, on the paper run's peak subproblem, 8,250 rows)
    paired = _paired(st)

    def rows(x: np.ndarray) -> np.ndarray:
        out = np.empty(st.h.shape[0])
        t = float(x[nz]) if st.peak else 0.0
        with interrupts_deferred():
            row_products(st.g, st.g_row, st.c, _rows_view(x, n), t, paired, out)
        return out

    def transpose(v: np.ndarray) -> np.ndarray:
        out = np.zeros(nz + (1 if st.peak else 0))
        with interrupts_deferred():
            vt = row_transpose(
                st.g, st.g_row, st.c, np.ascontiguousarray(v, float), paired, out[:nz].reshape(n, 9)
            )
        if st.peak:
            out[nz] = vt
        return out

    return rows, transpose


def _rows_view(x: np.ndarray, n: int) -> np.ndarray:
    """The rows' variables of z as a contiguous (n, 9) array (a view where possible)."""
    return np.ascontiguousarray(x[: 9 * n], dtype=float).reshape(n, 9)


def _equality_products(
    problem: qpsolvers.Problem,
) -> Tuple[Callable[[np.ndarray], np.ndarray], Callable[[np.ndarray], np.ndarray]]:
    """(x -> A x, v -> A' v): by the stage form's dynamics where the problem carries one
    (the same numbers as A, :class:`_Layout`: rows 2 (3k + i) and 2 (3k + i) + 1 are the
    integration of slider i's s and sd from row k to k + 1, then the first row's state and,
    at rest, the last row fixed), else by the matrix."""
    st = getattr(problem, "stages", None)
    if st is None:
        A: Any = problem.A
        return (lambda x: A @ x), (lambda v: A.T @ v)
    n, dt, rest = st.Q.shape[0], float(st.dt), bool(st.rest)
    nz, me = 9 * n, 3 * (n - 1)
    from ._compiled import dynamics_rows, dynamics_transpose

    # (compiled: one pass each instead of NumPy's ~12 temporaries)
    def rows(x: np.ndarray) -> np.ndarray:
        out = np.empty(2 * me + 6 + (9 if rest else 0))
        with interrupts_deferred():
            dynamics_rows(_rows_view(x, n), dt, rest, out)
        return out

    def transpose(v: np.ndarray) -> np.ndarray:
        out = np.zeros(problem.q.shape[0])
        with interrupts_deferred():
            dynamics_transpose(
                np.ascontiguousarray(v, dtype=float), dt, rest, out[:nz].reshape(n, 9)
            )
        return out

    return rows, transpose


def _primal_residual(
    problem: qpsolvers.Problem, x: np.ndarray, Gx: Optional[np.ndarray] = None
) -> float:
    """The largest violation of the equalities, the bounds and the rows at ``x``
    (``Gx``: G x, if formed)."""
    res = [
        0.0,
        float(np.max(np.abs(_equality_products(problem)[0](x) - problem.b))),
        float(np.max(problem.lb - x)),
        float(np.max(x - problem.ub)),
    ]
    if problem.h is not None:
        if Gx is None:
            Gx = _row_products(problem)[0](x)
        res.append(float(np.max(Gx - problem.h)))
    return max(res)


class PiqpSession:
    """Solver state kept between the SCP iterations of a run.

    PIQP: every subproblem of a run has the same sparsity pattern (:class:`_Layout`), so
    after the first ``setup`` (symbolic factorisation, ordering, preconditioner) each
    next subproblem is an ``update`` of the values only (measured ~12 ms saved per
    iteration on the paper run).

    The structured solver: ``eliminate_end`` turns False once its eliminated end at rest
    has broken down on a subproblem of the run; the next ones (alike) then go straight
    to the carried form (:func:`~rrr_pin.redundancy.riccati.solve`). On the long slow
    paths every ``peak`` subproblem's eliminated form broke down after 3-5 iterations."""

    def __init__(self) -> None:
        self._solver: Any = None
        self._key: Optional[Tuple[Any, ...]] = None
        self.eliminate_end = True

    def solve(self, problem: qpsolvers.Problem, options: Dict) -> SubproblemSolution:
        """Solve ``problem`` with PIQP's options ``options``."""
        import piqp

        P_, q, G_, h, A_, b, lb, ub = problem.unpack()
        P, A = sp.csc_matrix(P_), sp.csc_matrix(A_)
        G = None if G_ is None else sp.csc_matrix(G_)
        key = (
            tuple(sorted((k, repr(v)) for k, v in options.items())),
            P.shape,
            None if G is None else G.shape,
            A.shape,
            P.nnz,
            A.nnz,
            None if G is None else G.nnz,
        )
        if self._solver is None or key != self._key:
            solver = piqp.SparseSolver()
            for k, v in options.items():
                setattr(solver.settings, k, v)
            solver.setup(P, q, A, b, G, None, h, lb, ub)
            self._solver, self._key = solver, key
        else:
            solver = self._solver
            solver.update(P=P, c=q, A=A, b=b, G=G, h_u=h, x_l=lb, x_u=ub)
        status = solver.solve()
        r = solver.result
        x = np.array(r.x, float)
        if x.shape != q.shape or not np.all(np.isfinite(x)):
            raise SolverError(
                f"PIQP returned no finite solution (status {status})",
                problem=problem,
                solver="piqp",
            )
        return SubproblemSolution(
            x,
            status == piqp.PIQP_SOLVED,
            np.array(r.y, float),
            None if G is None else np.array(r.z_u, float),
            np.array(r.z_bu, float) - np.array(r.z_bl, float),
        )


#: Working-set rounds of :func:`solve_working_set` before it solves the whole problem.
#: One: where a round breaks left-out rows, the next rounds broke others again (measured
#: on the CAD drawing with a free end: 781 -> 897 -> 989 -> 1,035 components in its
#: second subproblem, 4 rounds and the whole, 161 interior-point iterations; 66 for one
#: round and the whole; 222 -> 125 in the run). The paper grids, the long paths and the
#: examples at rest need no second round.
WORKING_SET_ROUNDS = 1


def solve_working_set(
    problem: qpsolvers.Problem,
    working: np.ndarray,
    solver: str,
    iteration: int,
    options: Optional[Dict] = None,
    session: Optional[PiqpSession] = None,
    start: Optional[np.ndarray] = None,
    warm: Optional[WarmStart] = None,
) -> SubproblemSolution:
    """Solve a ``peak`` subproblem on a subset of its epigraph constraints.

    Its inequalities come in pairs, ``+-(tau_c model) - t <= -+c`` for each torque
    component c (rows 2c, 2c + 1). Most are far from the peak, so the subproblem is
    solved with the components of ``working`` only; every row left out is then checked
    at the solution, the violated ones are added and the solve repeated, at most
    :data:`WORKING_SET_ROUNDS` times, then on the whole problem. The solution of a
    restriction that satisfies every row is the whole problem's (its optimum over a
    larger feasible set, feasible for the smaller): its multipliers are the
    restriction's, zero on the rows left out (which hold strictly or with zero
    multiplier), and :func:`verify_solution` checks them on the whole problem.

    Args:
        problem: The whole subproblem (:func:`build_problem`).
        working: Boolean mask over the components (``G.shape[0] / 2``) to start with.
        solver, iteration, options, session, start: As :func:`solve_problem`.
        warm: As :func:`solve_problem`, over all the rows; each round after the first
            starts from the previous round's solution.
    """
    h = problem.h
    if h is None:
        return solve_problem(problem, solver, iteration, options, session, start, warm)
    keep = np.asarray(working, bool).copy()
    st = getattr(problem, "stages", None)
    Gmul = _row_products(problem)[0]
    csr: List[sp.csr_matrix] = []  # G by rows, built if a solver asks for a restriction

    def restricted(rows: np.ndarray) -> sp.csc_matrix:
        if not csr:
            csr.append(sp.csr_matrix(problem.G))
        return csr[0][rows].tocsc()

    for _ in range(WORKING_SET_ROUNDS):
        if keep.all():
            break
        rows = (2 * np.nonzero(keep)[0][:, None] + np.arange(2)[None, :]).ravel()
        sub = StagedProblem(
            lambda: problem.P,
            problem.q,
            functools.partial(restricted, rows),
            h[rows],
            lambda: problem.A,
            problem.b,
            problem.lb,
            problem.ub,
            stages=None
            if st is None
            else st._replace(g=st.g[rows], g_row=st.g_row[rows], c=st.c[rows], h=st.h[rows]),
        )
        sub_warm = None
        if warm is not None and warm.z_ineq is not None:
            sub_warm = warm._replace(z_ineq=np.asarray(warm.z_ineq, float)[rows])
        sol = solve_problem(sub, solver, iteration, options, session, start, sub_warm)
        full = sol
        if sol.z_ineq is not None:
            z_ineq = np.zeros(h.shape[0])
            z_ineq[rows] = np.asarray(sol.z_ineq, float)
            full = sol._replace(z_ineq=z_ineq)
        slack = Gmul(sol.z) - h
        bad = np.unique(np.nonzero(slack > 0.1 * PRIMAL_TOL)[0] // 2)
        bad = bad[~keep[bad]]
        if bad.size == 0:
            return full
        keep[bad] = True
        if warm is not None:
            warm = warm_start(full, warm.floor) or warm
    return solve_problem(problem, solver, iteration, options, session, start, warm)


#: A ``peak`` subproblem starts from the torque components within this fraction of the
#: iterate's peak (and those active in the previous subproblem); measured on the paper
#: run's last subproblem: 509 of 4,125 components, one round, 42 against 81 ms.
WORKING_SET_FRACTION = 0.5

#: A ``peak`` subproblem is solved whole where its working set would hold more than this
#: share of the components: the restriction then saves less per interior-point
#: iteration than its extra rounds cost (measured: on a CAD drawing, 30-34 % of the
#: components kept, 103 iterations in 8 solves against 64 in 4 whole, 149 against
#: 128 ms; the waypoint example, 42-51 %, 443 in 28 against 208 in 13, 550 against
#: 372 ms; the paper run keeps 11-12 %).
WORKING_SET_MAX_SHARE = 0.25


#: The loop tries the dual bound of a subproblem (:func:`_dual_certificate`) where the
#: previous step predicted at most this relative decrease: near the solution the SCP
#: converges about quadratically, so the bound, about the next step's prediction, can
#: then be below the tolerance (measured on the paper run, predicted relative decreases
#: of the last two steps: ``tracking`` 1.5e-4 then 2.2e-8, ``peak`` 1.3e-4 then 6.4e-8,
#: ``effort`` 5.8e-3 then 2.6e-6); each try costs one Riccati solve, ~1 ms there.
CERTIFY_BELOW = 1e-2

#: The ``solver`` of an iteration that stopped the loop on the dual bound.
DUAL_BOUND = "dual bound"


#: Floors of a warm start (:func:`warm_start`): the square of the previous step's
#: predicted relative decrease, clipped to [WARM_FLOOR_MIN, WARM_FLOOR_MAX]. Near the
#: solution the subproblems differ by about the previous step, so the start's
#: complementarity is set at the size of the next decrease (quadratic convergence);
#: measured on the paper run (floors 1e-2 .. 1e-8 tried): a fixed floor of 1e-4 saved
#: iterations late and cost them on the second subproblem, this rule did neither. The
#: cap, 1e-3 before the bounds' working set (``bound_screen``), is 3e-4 since (caps 1e-2
#: .. 1e-4 tried; interior-point iterations, 1e-3 -> 3e-4: the paper run 26 -> 25
#: ``tracking``, 55 -> 44 ``peak``, 24 ``effort``; 1,356 rows 27 -> 26, 59 -> 58, 25; the
#: 8,696- and 12,943-row paths 32 -> 29 and 32 -> 30 ``tracking``, ``peak`` alike, 31 ->
#: 30 and 36 -> 35 ``effort``; 5e-4 and 2e-4 were between, 1e-4 cost ``effort`` 2).
WARM_FLOOR_MIN = 1e-8
WARM_FLOOR_MAX = 3e-4


def warm_start(
    sol: Optional[SubproblemSolution], floor: float, scale: float = 1.0
) -> Optional[WarmStart]:
    """A warm start for the structured solver from a previous subproblem's solution
    ``sol`` (None if it has no multipliers).

    Args:
        sol: The previous solution (any solver's: the conventions are qpsolvers').
        floor: The start's floor of the slacks and multipliers [-].
        scale: Factor on the multipliers: the ratio of the new subproblem's objective
            scale to the old one's (:func:`problem_scale`).
    """
    if sol is None or sol.y is None or sol.z_box is None:
        return None
    zi = None if sol.z_ineq is None else scale * np.asarray(sol.z_ineq, float)
    return WarmStart(
        scale * np.asarray(sol.y, float), zi, scale * np.asarray(sol.z_box, float), floor
    )


def working_components(
    settings: GlobalSettings,
    motion: PlatformMotion,
    plan: SliderPlan,
    lin: PathLinearisation,
    sol: Optional[SubproblemSolution] = None,
) -> np.ndarray:
    """The epigraph components a ``peak`` subproblem around ``plan`` starts from
    (:func:`solve_working_set`): the torques within :data:`WORKING_SET_FRACTION` of the
    peak, those at the steps of the trajectory's breakpoints and the steps after them
    (:attr:`PlatformMotion.extra`), and those whose constraint was active (multiplier
    above 1e-6 of the largest) in the previous subproblem's solution ``sol``.

    At a breakpoint the platform's acceleration jumps, and so do the torques; one
    slider law per step has to keep both sides under the peak, so those samples can
    reach it from far below (measured on the paper square at dt 0.0025 s: two
    components at a breakpoint's step, at 2 % of the peak, went to twice the
    subproblem's peak in the second subproblem's first round, left out of it: a second
    round, 58 against 47 interior-point iterations in all)."""
    smp = _samples(settings, motion, plan, lin)
    mag = np.abs(smp.tau).ravel()
    keep = mag >= WORKING_SET_FRACTION * float(np.max(mag))
    ex = motion.extra
    if ex is not None and ex.step.size:
        n = plan.s.shape[0]
        at = np.zeros(n, bool)
        at[ex.step] = True
        at[np.minimum(ex.step + 1, n - 1)] = True
        keep |= np.repeat(at[smp.step], smp.tau.shape[1])
    if sol is not None and sol.z_ineq is not None and sol.z_ineq.shape[0] == 2 * mag.shape[0]:
        zi = np.asarray(sol.z_ineq, float)
        act = zi[0::2] + zi[1::2]
        keep |= act > 1e-6 * max(float(np.max(act)), 1e-300)
    return keep


def solve_problem(
    problem: qpsolvers.Problem,
    solver: str,
    iteration: int,
    options: Optional[Dict] = None,
    session: Optional[PiqpSession] = None,
    start: Optional[np.ndarray] = None,
    warm: Optional[WarmStart] = None,
) -> SubproblemSolution:
    """Solve the subproblem (the caller verifies the answer, :func:`verify_solution`).

    Args:
        problem: The subproblem.
        solver: qpsolvers name of the solver.
        iteration: SCP iteration (1-based, for messages).
        options: Solver options (default :data:`SOLVER_OPTIONS`).
        session: For ``piqp``: a :class:`PiqpSession` to reuse between subproblems
            (else through qpsolvers).
        start: For ``riccati``: the point to start from (the current plan,
            :func:`iterate_variables`).
        warm: For ``riccati``: multipliers to start from (:func:`warm_start`; a cold
            start if omitted). The other solvers start cold.

    Raises:
        SolverError: The solver raised or returned no finite solution; the problem is
            attached for inspection.
    """
    opts = SOLVER_OPTIONS.get(solver, {}) if options is None else options
    # the solvers with an interface here (the structured one; PIQP kept between
    # iterations), their failures wrapped alike
    own: Optional[Callable[[], SubproblemSolution]] = None
    if solver == solvers.STRUCTURED:

        def own() -> SubproblemSolution:
            from . import riccati

            eliminate = session.eliminate_end if session is not None else True
            r = riccati.solve(problem, riccati.IpmSettings(**opts), start, warm, eliminate)
            if session is not None and not r.eliminated:
                session.eliminate_end = False
            return SubproblemSolution(r.z, r.converged, r.y, r.z_ineq, r.z_box)

    elif solver == "piqp" and session is not None:
        own = functools.partial(session.solve, problem, opts)
    if own is not None:
        try:
            return own()
        except SolverError as e:
            raise SolverError(
                f"global SCP iteration {iteration}: QP solver found no solution ({e})",
                problem=problem,
                solver=solver,
            ) from e
        except Exception as e:  # the backend's own types
            raise SolverError(
                f"global SCP iteration {iteration}: QP solver raised {type(e).__name__}: {e}",
                problem=problem,
                solver=solver,
            ) from e
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the answer is verified by the caller
            sol = qpsolvers.solve_problem(problem, solver=solver, **opts)
    except Exception as e:  # solver backends raise their own types
        raise SolverError(
            f"global SCP iteration {iteration}: QP solver raised {type(e).__name__}: {e}",
            problem=problem,
            solver=solver,
        ) from e
    x = None if sol.x is None else np.asarray(sol.x, float)
    if x is not None and x.shape == (problem.P.shape[0],) and np.all(np.isfinite(x)):
        return SubproblemSolution(x, bool(sol.found), sol.y, sol.z, sol.z_box)
    status = sol.extras.get("status") if isinstance(sol.extras, dict) else None
    raise SolverError(
        f"global SCP iteration {iteration}: QP solver found no solution "
        f"({problem.P.shape[0]} variables"
        f"{', status ' + str(status) if status is not None else ''})",
        problem=problem,
        solver=solver,
    )


def violations(plan: SliderPlan, settings: GlobalSettings) -> Dict[str, float]:
    """Worst violation of each limit and end condition by a plan (0 when satisfied).

    Keys: ``sddot_max`` [m/s^2], ``sdot_max`` [m/s], ``position`` [m], ``start`` (|s_0|,
    |sd_0|), ``end`` (|s|, |sd|, |sdd| on the last row; 0 for a free end) and
    ``integration`` (rows not exactly integrated from the accelerations) [m, m/s].
    """
    s, sd, u = plan.s, plan.sd, plan.u
    ref = integrate_plan(u, settings.dt)
    out = {
        "sddot_max": float(max(0.0, np.max(np.abs(u)) - settings.sddot_max)),
        "sdot_max": float(max(0.0, np.max(np.abs(sd)) - settings.sdot_max)),
        "position": float(max(0.0, np.max(np.abs(s)) - settings.l2)),
        "start": float(max(np.max(np.abs(s[0])), np.max(np.abs(sd[0])))),
        "end": (
            float(max(np.max(np.abs(s[-1])), np.max(np.abs(sd[-1])), np.max(np.abs(u[-1]))))
            if settings.terminal == "rest"
            else 0.0
        ),
        "integration": float(max(np.max(np.abs(ref.s - s)), np.max(np.abs(ref.sd - sd)))),
    }
    return out


#: Largest end-state residual [m, m/s] of a trial plan with ``terminal = "rest"``; the
#: correction leaves round-off only (~1e-16).
END_TOL = 1e-12


def _feasible(plan: SliderPlan, settings: GlobalSettings) -> bool:
    """Exact check of the limits (and the end condition to :data:`END_TOL`)."""
    ok = (
        np.max(np.abs(plan.u)) <= settings.sddot_max
        and np.max(np.abs(plan.sd)) <= settings.sdot_max
        and np.max(np.abs(plan.s)) <= settings.l2
    )
    if ok and settings.terminal == "rest":
        ok = (
            max(np.max(np.abs(plan.s[-1])), np.max(np.abs(plan.sd[-1])), np.max(np.abs(plan.u[-1])))
            <= END_TOL
        )
    return bool(ok)


def _plan_from_solution(z: np.ndarray, n: int, settings: GlobalSettings) -> SliderPlan:
    """The clean-up of the module docstring: clip, correct the end state, re-integrate."""
    from ._compiled import clean_up

    s, sd, u = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    # (compiled: 0.83 -> 0.02 ms per call on the paper run; the minimum-norm correction
    # on the rows not at a bound solves its 2x2 normal equations)
    with interrupts_deferred():
        clean_up(
            np.ascontiguousarray(z, dtype=float),
            n,
            float(settings.sddot_max),
            LIMIT_MARGIN,
            settings.terminal == "rest",
            float(settings.dt),
            s,
            sd,
            u,
        )
    return SliderPlan(s, sd, u)


class _Iterate(NamedTuple):
    """The plan a subproblem is built around, with what building it takes
    (:func:`build_problem`): ``J`` is :func:`plan_objective` at ``plan``, ``curv`` the
    second-order term (None: first-order)."""

    settings: GlobalSettings
    motion: PlatformMotion
    plan: SliderPlan
    lin: PathLinearisation
    J: float
    layout: _Layout
    curv: Optional[Curvature]

    def problem(self, radius: float, tau_shift: Optional[np.ndarray] = None) -> qpsolvers.Problem:
        """The subproblem on trust radius ``radius`` [m] (:func:`build_problem`)."""
        return build_problem(
            self.settings,
            self.motion,
            self.plan,
            self.lin,
            radius,
            self.layout,
            self.curv,
            self.J,
            tau_shift,
        )


def _solve(
    problem: qpsolvers.Problem,
    working: Optional[np.ndarray],
    solver: str,
    iteration: int,
    options: Dict,
    session: Optional[PiqpSession],
    start: np.ndarray,
    warm: Optional[WarmStart],
) -> SubproblemSolution:
    """:func:`solve_working_set` from ``working`` where the problem has epigraph rows and
    a working set is given, else :func:`solve_problem`."""
    if problem.h is not None and working is not None:
        return solve_working_set(problem, working, solver, iteration, options, session, start, warm)
    return solve_problem(problem, solver, iteration, options, session, start, warm)


#: A rejected ``peak`` step gets one second-order correction before the trust radius
#: shrinks (:func:`_corrected_trial`). The efforts are exact quadratics in the sliders'
#: state, so the linear model's error at the trial is known exactly; the peak's
#: curvature in the model comes only from the rows active in the previous subproblem,
#: and a long step can raise another row past the peak (measured on the waypoint
#: example: 23 SCP iterations with 11 rejected steps, 583 interior-point iterations,
#: against 7 iterations and 146 with the correction, ``terminal = "free"``; 9 against 7
#: at rest).
SECOND_ORDER_CORRECTION = True


class _Correction(NamedTuple):
    """A corrected trial step (:func:`_corrected_trial`).

    Attributes:
        trial: The corrected plan.
        lin: Efforts and derivatives at it.
        objective: Its true objective.
        sol: The corrected subproblem's solution.
        qp_time_s: Time in the QP solver [s].
    """

    trial: SliderPlan
    lin: PathLinearisation
    objective: float
    sol: SubproblemSolution
    qp_time_s: float


def model_error(
    settings: GlobalSettings,
    motion: PlatformMotion,
    plan: SliderPlan,
    lin: PathLinearisation,
    trial: SliderPlan,
    lin_trial: PathLinearisation,
) -> np.ndarray:
    """(M, 3) the torque samples at ``trial`` minus their linear model around ``plan``
    (:class:`_Samples`: the same samples, the same order) [N m]. The efforts are
    quadratic in the sliders' state, so this is the model's whole second-order term
    at the trial step."""
    smp = _samples(settings, motion, plan, lin)
    x = np.concatenate([trial.s, trial.sd, trial.u], axis=1)
    return _samples(settings, motion, trial, lin_trial).tau - (
        smp.c_tau + _sample_products(smp.J_tau, x, smp.step)
    )


def _corrected_trial(
    at: _Iterate,
    poly: PathPolynomials,
    radius: float,
    trial: SliderPlan,
    lin_trial: PathLinearisation,
    rejected: SubproblemSolution,
    iteration: int,
    solver: str,
    working: Optional[np.ndarray] = None,
    session: Optional[PiqpSession] = None,
) -> Optional[_Correction]:
    """A second-order correction of a rejected ``peak`` step: the same subproblem with
    each torque sample's linear model shifted by its error at the rejected trial
    (:func:`model_error`), solved from the rejected solution's multipliers. Returns
    None where the solve fails, its solution fails :func:`verify_solution` or the
    clean-up breaks a limit (the caller then shrinks the radius as without it).

    Args:
        at: The iterate of the rejected step's subproblem.
        poly: Effort polynomials of the path (to linearise the corrected plan).
        radius: The rejected step's trust radius [m].
        trial, lin_trial: The rejected trial and its efforts.
        rejected: The rejected subproblem's solution.
        iteration, solver, working, session: As :func:`solve_working_set`.
    """
    settings, plan = at.settings, at.plan
    shift = model_error(settings, at.motion, plan, at.lin, trial, lin_trial)
    problem = at.problem(radius, shift)
    z0 = iterate_variables(settings, plan, at.lin, at.motion, at.J)
    warm = warm_start(rejected, WARM_FLOOR_MAX)
    t0 = time.perf_counter()
    try:
        sol = _solve(problem, working, solver, iteration, SOLVER_OPTIONS[solver], session, z0, warm)
    except SolverError:
        return None
    qp_time = time.perf_counter() - t0
    if not verify_solution(problem, sol, z0).ok:
        return None
    fixed = _plan_from_solution(sol.z, plan.s.shape[0], settings)
    if not _feasible(fixed, settings):
        return None
    lin_fixed = linearise_poly(poly, fixed)
    return _Correction(
        fixed, lin_fixed, plan_objective(settings, at.motion, fixed, lin_fixed), sol, qp_time
    )


class _Attempt(NamedTuple):
    """One way of solving a subproblem (:func:`_attempts`)."""

    solver: str
    options: Dict
    radius_factor: float
    label: str


def _attempts(solver: str, early: bool = False) -> List[_Attempt]:
    """The retries of a failed subproblem, in order: the configured solver (with
    :data:`EARLY_OPTIONS` if ``early``); the same with tighter options; the same on a
    4x smaller trust region; every other installed sparse solver that reaches the
    limits' accuracy (PIQP, Clarabel)."""
    first = SOLVER_OPTIONS[solver]
    if early and solver in EARLY_OPTIONS:
        first = {**first, **EARLY_OPTIONS[solver]}
    out = [
        _Attempt(solver, first, 1.0, solver),
        _Attempt(
            solver, TIGHT_OPTIONS.get(solver, SOLVER_OPTIONS[solver]), 1.0, f"{solver} (tight)"
        ),
        _Attempt(solver, SOLVER_OPTIONS[solver], 0.25, f"{solver} (radius / 4)"),
    ]
    for other in FALLBACK_SOLVERS:
        if other != solver and other in qpsolvers.available_solvers:
            out.append(_Attempt(other, SOLVER_OPTIONS[other], 1.0, other))
    return out


class _Step(NamedTuple):
    """Outcome of :func:`_verified_step`."""

    ok: bool
    trial: Optional[SliderPlan]
    predicted: Optional[float]
    radius: float
    sol: Optional[SubproblemSolution]
    qp_time_s: float
    retries: int
    infeasible: int
    inexact: bool
    message: str
    solver: Optional[str] = None
    label: Optional[str] = None
    bound: bool = False
    gap: float = 0.0  # (relative: the solve's duality gap tolerance, for early ones)


def _verified_step(
    at: _Iterate,
    radius: float,
    iteration: int,
    session: Optional[PiqpSession] = None,
    solver: Optional[str] = None,
    working: Optional[np.ndarray] = None,
    warm: Optional[WarmStart] = None,
    certify: bool = False,
    early: bool = False,
) -> _Step:
    """Solve the subproblem until a solution passes every check (:func:`_attempts`):
    :func:`verify_solution`, the exact limits after the clean-up, and a predicted
    decrease no more negative than :data:`PREDICTED_TOL` (relative). ``solver``: the
    first solver to try (default the configured one). ``working``: for ``peak``, the
    epigraph components to start from (:func:`solve_working_set`; None: all).
    ``warm``: the first attempt's warm start (the retries start cold). ``certify``:
    first try the dual bound at its multipliers
    (:func:`~rrr_pin.redundancy.riccati.dual_bound`); where that proves that no step
    predicts more than the tolerance's decrease, the step returned has no trial and
    ``bound`` set, its ``predicted`` that bound. ``early``: the first attempt with
    :data:`EARLY_OPTIONS` (the step's ``gap`` is then its gap tolerance)."""
    settings, motion, plan, lin, J, _, curv = at
    n = plan.s.shape[0]
    z0 = iterate_variables(settings, plan, lin, motion, J)
    qp_time, failures, infeasible = 0.0, [], 0
    for k, att in enumerate(_attempts(solver or settings.solver, early)):
        rad = radius * att.radius_factor
        problem = at.problem(rad)
        t0 = time.perf_counter()
        w = warm if k == 0 else None
        if w is not None and certify:
            bound = _dual_certificate(settings, problem, w, z0, J)
            if bound is not None:
                qp_time += time.perf_counter() - t0
                return _Step(
                    True, None, bound, rad, None, qp_time, 0, 0, False, "", None, DUAL_BOUND, True
                )
        try:
            sol = _solve(problem, working, att.solver, iteration, att.options, session, z0, w)
        except SolverError as e:
            qp_time += time.perf_counter() - t0
            failures.append(f"{att.label}: {e}")
            continue
        qp_time += time.perf_counter() - t0
        check = verify_solution(problem, sol, z0)
        if not check.ok:
            failures.append(f"{att.label}: {check.message}")
            continue
        trial = _plan_from_solution(sol.z, n, settings)
        if not _feasible(trial, settings):
            infeasible += 1
            failures.append(f"{att.label}: a limit broken after the clean-up")
            continue
        predicted = J - model_value(settings, motion, plan, lin, trial, curv)
        if predicted < -PREDICTED_TOL * max(abs(J), 1e-300):
            failures.append(
                f"{att.label}: predicted decrease {predicted / abs(J):.2e} (relative) < 0"
            )
            continue
        return _Step(
            True,
            trial,
            predicted,
            rad,
            sol,
            qp_time,
            k,
            infeasible,
            not sol.exact,
            "",
            att.solver,
            att.label,
            False,
            float(att.options.get("eps_gap", 0.0)) if early and k == 0 else 0.0,
        )
    return _Step(
        False,
        None,
        None,
        radius,
        None,
        qp_time,
        len(failures),
        infeasible,
        False,
        "; ".join(failures),
    )


def _dual_certificate(
    settings: GlobalSettings,
    problem: qpsolvers.Problem,
    warm: WarmStart,
    z0: np.ndarray,
    J: float,
) -> Optional[float]:
    """The dual bound of the subproblem's predicted decrease at the multipliers of
    ``warm`` (in the objective's units, round-off included) where it is at most the
    stopping tolerance's decrease, else None (no bound, or a larger one: the subproblem
    is then solved). Weak duality makes it a bound of every step's prediction, the
    subproblem's optimum included, so the loop may stop on it as on a solved step's."""
    try:
        db = dual_bound(problem, warm, z0)
    except SolverError:
        return None
    if db is None:
        return None
    bound = float((max(db.decrease, 0.0) + db.error) * _positive(J))
    return bound if _within_tolerance(settings, J, bound) else None


def _within_tolerance(settings: GlobalSettings, J: float, predicted: float) -> bool:
    """The stopping rule: a predicted decrease (or a bound of every step's) at most
    ``tolerance`` relative to the objective ``J``."""
    return predicted <= settings.tolerance * max(abs(J), 1e-12)


def held_objective(
    settings: GlobalSettings, motion: PlatformMotion, poly: PathPolynomials
) -> float:
    """The objective with the masses held at s = 0 (always feasible)."""
    z = np.zeros((poly.n, 3))
    held = SliderPlan(z, z, z)
    return plan_objective(settings, motion, held, linearise_poly(poly, held))


def optimise(
    dynamics,
    motion: PlatformMotion,
    settings: GlobalSettings,
    progress: Optional[Callable[[Iterable, int], Iterable]] = None,
    initial: Optional[SliderPlan] = None,
    poly: Optional[PathPolynomials] = None,
) -> GlobalResult:
    """Sequential convex programming over the whole grid (module docstring).

    Args:
        dynamics: :class:`~rrr_pin.dynamics.RRRDynamics` of the robot.
        motion: The platform motion on the grid and its baseline torques.
        settings: Objective, limits, solver and stopping rule.
        progress: Optional wrapper ``progress(iterable, total)`` over the iterations.
        initial: Starting plan: its accelerations, re-integrated from rest, must keep every
            limit and the end condition; the masses at rest at s = 0 if omitted.
        poly: Effort polynomials of the path (:func:`~.scp_model.path_polynomials`),
            if computed.

    Returns:
        The plan and its efforts, objective, iterations and constraint violation. A
        subproblem that no attempt solves to the checks ends the loop with
        ``converged = False`` and the reason (the plan is the last accepted iterate).

    Raises:
        ConfigError: The solver is not a usable subproblem solver.
        InfeasibleLimitsError: ``initial`` breaks a limit or the end condition.
    """
    check_solver(settings.solver)
    n = motion.pose.shape[0]
    layout = _layout(settings, motion, n)
    if initial is None:
        plan = integrate_plan(np.zeros((n, 3)), settings.dt)
    else:
        plan = integrate_plan(np.asarray(initial.u, float), settings.dt)
        viol = violations(plan, settings)
        if not _feasible(plan, settings):
            worst = max(viol, key=lambda name: viol[name])
            raise InfeasibleLimitsError(
                f"the initial plan of the global method breaks {worst} by {viol[worst]:.3g}"
            )
    if poly is None:
        poly = path_polynomials(dynamics, motion.pose, motion.twist, motion.acc, motion.kin)
    stacked = sample_polynomials(poly, motion)
    session = PiqpSession()
    lin = linearise_poly(poly, plan)
    J = plan_objective(settings, motion, plan, lin)
    # (the default start is the held-mass plan itself)
    J_held = J if initial is None else held_objective(settings, motion, poly)
    radius = INITIAL_RADIUS
    history: List[Iteration] = []
    inexact = infeasible = retries = 0
    mult: Optional[np.ndarray] = None
    last_sol: Optional[SubproblemSolution] = None
    J_sol = J  # the objective at the plan last_sol's subproblem was built around
    solver = settings.solver
    converged, reason = False, f"iteration cap ({settings.max_iterations}) reached"
    its: Iterable[int] = range(settings.max_iterations)
    if progress is not None:
        its = progress(its, settings.max_iterations)
    for it in its:
        # one deferred-signal block per iteration: the compiled kernels inside then
        # swap no handlers each (~90 swaps of ~30 us per paper run otherwise); a signal
        # takes effect at the end of the iteration
        with interrupts_deferred():
            # peak: the curvature needs the multipliers of a previous subproblem (the first
            # step is first-order: the effort term's curvature alone made PIQP retry)
            curv = (
                curvature(settings, motion, poly, lin, plan, mult, stacked)
                if settings.second_order and (settings.objective != "peak" or mult is not None)
                else None
            )
            # peak: from the second subproblem on, start from a working set of its epigraph
            # rows (the first moves the plan too far for one to pay: measured 108 against
            # 90 ms on the paper run)
            working = (
                working_components(settings, motion, plan, lin, last_sol)
                if settings.objective == "peak" and it > 0
                else None
            )
            if working is not None and np.mean(working) > WORKING_SET_MAX_SHARE:
                working = None
            # from the second subproblem on, the structured solver starts from the last
            # solution's multipliers (WARM_FLOOR_MIN)
            warm, certify, early = None, False, not history
            if history and history[-1].predicted is not None:
                rel = history[-1].predicted / max(abs(J_sol), 1e-300)
                floor = min(max(rel * rel, WARM_FLOOR_MIN), WARM_FLOOR_MAX)
                warm = warm_start(last_sol, floor, J_sol / J if J > 0 else 1.0)
                certify = rel <= CERTIFY_BELOW
                early = rel >= EARLY_ABOVE
            at = _Iterate(settings, motion, plan, lin, J, layout, curv)
            step = _verified_step(
                at, radius, it + 1, session, solver, working, warm, certify, early
            )
            if step.sol is not None:
                last_sol, J_sol = step.sol, J
            retries += step.retries
            if step.ok and step.solver is not None:
                # a solver that had to take over keeps the next subproblems (they are alike)
                solver = step.solver
            infeasible += step.infeasible
            if not step.ok:
                history.append(
                    Iteration(J, None, None, radius, False, step.qp_time_s, step.retries)
                )
                reason = (
                    f"iteration {it + 1}: no subproblem solution passed the checks ({step.message})"
                )
                break
            inexact += step.inexact
            radius, trial, predicted, sol = step.radius, step.trial, step.predicted, step.sol
            if predicted is not None and _within_tolerance(
                settings, J, predicted + step.gap * abs(J)
            ):
                # converged: a verified step's prediction, or the dual bound of every
                # step's (then no subproblem was solved)
                history.append(
                    Iteration(
                        J,
                        predicted,
                        None,
                        radius,
                        False,
                        step.qp_time_s,
                        step.retries,
                        step.label,
                        step.bound,
                    )
                )
                rel = predicted / max(abs(J), 1e-300)
                tol = f"tolerance {settings.tolerance:g}"
                converged, reason = (
                    True,
                    f"predicted relative decrease <= {rel:.2e} (dual bound) <= {tol}"
                    if step.bound
                    else f"predicted relative decrease {rel:.2e} <= {tol}",
                )
                break
            if trial is None or predicted is None or sol is None:  # (not for a verified step)
                raise SolverError(f"global SCP iteration {it + 1}: a verified step without a plan")
            lin_trial = linearise_poly(poly, trial)
            J_trial = plan_objective(settings, motion, trial, lin_trial)
            accepted = (J - J_trial) / predicted >= ACCEPT_RATIO
            corrected = False
            if not accepted and SECOND_ORDER_CORRECTION and settings.objective == "peak":
                fix = _corrected_trial(
                    at,
                    poly,
                    step.radius,
                    trial,
                    lin_trial,
                    sol,
                    it + 1,
                    step.solver or solver,
                    working,
                    session,
                )
                if fix is not None:
                    step = step._replace(qp_time_s=step.qp_time_s + fix.qp_time_s)
                    # judged against the rejected step's prediction (the model at plan)
                    if (J - fix.objective) / predicted >= ACCEPT_RATIO:
                        trial, lin_trial, J_trial, sol = fix.trial, fix.lin, fix.objective, fix.sol
                        accepted = corrected = True
                        last_sol = sol
            # (of the step taken: the corrected trial where it was)
            actual = J - J_trial
            ratio = actual / predicted
            dist = float(np.max(np.abs(trial.s - plan.s)))
            if accepted:
                plan, lin, J = trial, lin_trial, J_trial
                if settings.objective == "peak" and sol.z_ineq is not None:
                    zi = np.asarray(sol.z_ineq, float)  # rows scaled as the objective
                    mult = (zi[0::2] - zi[1::2]).reshape(-1, 3)  # (2n - 1, 3) samples
                if ratio >= GOOD_RATIO and dist >= 0.9 * radius:
                    radius = min(2.0 * radius, 2.0 * settings.l2)
            if ratio < 0.25:
                radius = 0.5 * dist if dist > 0 else 0.5 * radius
            history.append(
                Iteration(
                    J,
                    predicted,
                    actual,
                    radius,
                    accepted,
                    step.qp_time_s,
                    step.retries,
                    step.label,
                    corrected=corrected,
                )
            )
            if radius < MIN_RADIUS:
                reason = f"trust radius below {MIN_RADIUS:g} m"
                break

    worse = J > J_held * (1.0 + HELD_TOL)
    if worse:
        converged = False
        reason = (
            f"the plan's objective {J:.9g} is above the held-mass plan's "
            f"{J_held:.9g} (a bug); {reason}"
        )
    return GlobalResult(
        plan,
        lin,
        J,
        history,
        converged,
        violations(plan, settings),
        reason,
        inexact,
        infeasible,
        J_held,
        worse,
        retries,
    )


__all__ = [
    "Curvature",
    "GlobalResult",
    "GlobalSettings",
    "Iteration",
    "OBJECTIVES",
    "PathLinearisation",
    "PathPolynomials",
    "PiqpSession",
    "PlatformMotion",
    "SliderPlan",
    "StagedProblem",
    "StepSamples",
    "SubproblemSolution",
    "TERMINALS",
    "Verification",
    "breakpoint_samples",
    "build_problem",
    "check_solver",
    "curvature",
    "effort_maps",
    "efforts_before_rows",
    "held_objective",
    "integrate_plan",
    "iterate_variables",
    "linearise_path",
    "linearise_poly",
    "model_error",
    "model_value",
    "objective_value",
    "optimise",
    "path_polynomials",
    "plan_objective",
    "problem_scale",
    "sample_polynomials",
    "sample_weights",
    "solve_problem",
    "solve_working_set",
    "step_sample_efforts",
    "step_sample_states",
    "verify_solution",
    "violations",
    "warm_start",
    "working_components",
]
