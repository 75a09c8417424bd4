"""Whole-trajectory optimisation of the sliding masses by sequential convex programming.

The per-step methods choose the slider accelerations one row at a time; this module
chooses all of them at once (``method = "global"``), so the masses can anticipate each
corner and no return-to-home rule is needed.

Decision variables: per row k = 0..n-1 of the time grid the slider state
``x_k = (s_k, sd_k, u_k)`` (3 ns numbers for ns sliders, 9 on the 3-RRR; u = sddot,
constant over the step; the sizes are read from the effort polynomials). The rows are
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

A converged plan keeps the multipliers of its last subproblem, built around it (solved
once more where the loop stopped on the dual bound, which solves none):
:attr:`GlobalResult.multipliers`, the sensitivities of the optimum
(:mod:`rrr_pin.redundancy.scp_sensitivity`).
"""

from __future__ import annotations

import time
from typing import Callable, Dict, Iterable, List, NamedTuple, Optional

import numpy as np
import qpsolvers  # noqa: F401 (a re-export: tests reach it as scp.qpsolvers)

from ..errors import InfeasibleLimitsError, SolverError
from ..params import OBJECTIVES, TERMINALS
from ..signals import interrupts_deferred
from . import scp_settings

# (every name this module held before its split into the scp_* modules stays importable
# from here; those the loop does not use are re-exports)
from .riccati import (  # noqa: F401
    WarmStart,
    _dot,
    dual_bound,
)
from .scp_model import (  # noqa: F401
    PathPolynomials,
    path_polynomials,
    positive_part,
    quadratic_form,
)
from .scp_objectives import (  # noqa: F401
    PEAK_EFFORT_WEIGHT,
    Curvature,
    _positive,
    _sample_objective,
    _targets,
    _weights,
    curvature,
    held_objective,
    model_error,
    model_value,
    objective_value,
    plan_objective,
    problem_scale,
)
from .scp_problem import (  # noqa: F401
    END_TOL,
    LIMIT_MARGIN,
    REGULARISATION_REL,
    StagedProblem,
    _BuiltOnDemand,
    _CscPattern,
    _feasible,
    _Layout,
    _layout,
    _plan_from_solution,
    build_problem,
    iterate_variables,
    violations,
)
from .scp_samples import (  # noqa: F401
    PathLinearisation,
    PlatformMotion,
    SliderPlan,
    StepSamples,
    _chain,
    _compute_samples,
    _compute_targets,
    _sample_products,
    _Samples,
    _stack_samples,
    breakpoint_samples,
    effort_maps,
    efforts_before_rows,
    integrate_plan,
    linearise_path,
    linearise_poly,
    sample_polynomials,
    sample_weights,
    step_sample_efforts,
    step_sample_states,
)
from .scp_sensitivity import OptimumMultipliers, optimum_multipliers
from .scp_settings import (  # noqa: F401
    ACTIVE_TOL,
    EARLY_OPTIONS,
    FALLBACK_SOLVERS,
    SOLVER_OPTIONS,
    TIGHT_OPTIONS,
    GlobalSettings,
    check_solver,
)
from .scp_solve import (  # noqa: F401
    WORKING_SET_FRACTION,
    WORKING_SET_ROUNDS,
    PiqpSession,
    _solve,
    solve_problem,
    solve_working_set,
    warm_start,
    working_components,
)
from .scp_step import (  # noqa: F401
    DUAL_BOUND,
    PREDICTED_TOL,
    _Attempt,
    _attempts,
    _dual_certificate,
    _Iterate,
    _Step,
    _verified_step,
    _within_tolerance,
)
from .scp_verify import (  # noqa: F401
    DUAL_TOL,
    OBJECTIVE_TOL,
    PRIMAL_TOL,
    SubproblemSolution,
    Verification,
    _equality_products,
    _hessian_product,
    _primal_residual,
    _row_products,
    _rows_view,
    _verify,
    verify_solution,
)
from .scp_workspace import ScpWorkspace, _samples  # noqa: F401

#: The first subproblem, and those after a step that predicted a relative decrease of at
#: least this, are solved with :data:`~rrr_pin.redundancy.scp_settings.EARLY_OPTIONS`.
EARLY_ABOVE = 3e-2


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


#: A final plan counts as worse than the held-mass plan above this relative margin.
HELD_TOL = 1e-9


#: A rejected ``peak`` step gets one second-order correction before the trust radius
#: shrinks (:func:`_corrected_trial`). The efforts are exact quadratics in the sliders'
#: state, so the linear model's error at the trial is known exactly; the peak's
#: curvature in the model comes only from the rows active in the previous subproblem,
#: and a long step can raise another row past the peak (measured on the waypoint
#: example: 23 SCP iterations with 11 rejected steps, 583 interior-point iterations,
#: against 7 iterations and 146 with the correction, ``terminal = "free"``; 9 against 7
#: at rest).
SECOND_ORDER_CORRECTION = True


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
        multipliers: The limits' (and ``peak``'s epigraph rows') multipliers of the last
            subproblem around a converged plan, in the objective's units
            (:func:`~rrr_pin.redundancy.scp_sensitivity.optimum_multipliers`); None when
            the loop did not converge or the solver gave no multipliers.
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
    multipliers: Optional[OptimumMultipliers] = None

    @property
    def max_violation(self) -> float:
        """Worst violation of any limit, the start and the end condition [m, m/s or
        m/s^2]."""
        return max(self.violations.values())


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
    settings, plan, ws = at.settings, at.plan, at.workspace
    shift = model_error(settings, at.motion, plan, at.lin, trial, lin_trial, ws)
    problem = at.problem(radius, shift)
    z0 = iterate_variables(settings, plan, at.lin, at.motion, at.J, ws)
    warm = warm_start(rejected, WARM_FLOOR_MAX)
    t0 = time.perf_counter()
    try:
        sol = _solve(
            problem,
            working,
            solver,
            iteration,
            scp_settings.SOLVER_OPTIONS[solver],
            session,
            z0,
            warm,
            ws.riccati,
        )
    except SolverError:
        return None
    qp_time = time.perf_counter() - t0
    if not verify_solution(problem, sol, z0, ws.riccati).ok:
        return None
    fixed = _plan_from_solution(sol.z, plan.s.shape[0], settings)
    if not _feasible(fixed, settings):
        return None
    lin_fixed = linearise_poly(poly, fixed)
    return _Correction(
        fixed, lin_fixed, plan_objective(settings, at.motion, fixed, lin_fixed, ws), sol, qp_time
    )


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
        dynamics: The robot, for the effort polynomials where ``poly`` is None
            (:func:`~.scp_model.path_polynomials`: a mechanism that gives them, or the
            3-RRR's :class:`~rrr_pin.dynamics.RRRDynamics`); unused with ``poly``.
        motion: The task motion on the grid and its baseline torques.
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
    n, ns = motion.taubar.shape
    # what this plan computes once and reuses (its index structure, the last iterate's
    # samples, the solver's cache): the plan's own, dropped with it
    layout = _layout(settings, motion, n)
    workspace = ScpWorkspace()
    if initial is None:
        plan = integrate_plan(np.zeros((n, ns)), settings.dt)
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
    J = plan_objective(settings, motion, plan, lin, workspace)
    # (the default start is the held-mass plan itself)
    J_held = J if initial is None else held_objective(settings, motion, poly, workspace)
    radius = INITIAL_RADIUS
    history: List[Iteration] = []
    inexact = infeasible = retries = 0
    mult: Optional[np.ndarray] = None
    last_sol: Optional[SubproblemSolution] = None
    J_sol = J  # the objective at the plan last_sol's subproblem was built around
    solver = settings.solver
    converged, reason = False, f"iteration cap ({settings.max_iterations}) reached"
    # the converged plan's last subproblem (around it), for the multipliers
    final: Optional[_Step] = None
    final_at: Optional[_Iterate] = None
    final_warm: Optional[WarmStart] = None
    final_working: Optional[np.ndarray] = None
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
                curvature(settings, motion, poly, lin, plan, mult, stacked, workspace)
                if settings.second_order and (settings.objective != "peak" or mult is not None)
                else None
            )
            # peak: from the second subproblem on, start from a working set of its epigraph
            # rows (the first moves the plan too far for one to pay: measured 108 against
            # 90 ms on the paper run)
            working = (
                working_components(settings, motion, plan, lin, last_sol, workspace)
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
            at = _Iterate(settings, motion, plan, lin, J, layout, curv, workspace)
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
                final, final_at, final_warm, final_working = step, at, warm, working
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
            J_trial = plan_objective(settings, motion, trial, lin_trial, workspace)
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
                    mult = (zi[0::2] - zi[1::2]).reshape(-1, ns)  # (samples, ns)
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
    multipliers = None
    if converged and not worse and final is not None and final_at is not None:
        if final.sol is None:
            # stopped on the dual bound: no subproblem was solved around the plan, so
            # solve it once (from the bound's multipliers) for its multipliers
            final = _verified_step(
                final_at,
                final.radius,
                len(history) + 1,
                session,
                solver,
                final_working,
                final_warm,
            )
        if final.ok and final.sol is not None:
            multipliers = optimum_multipliers(settings, plan, J, final.sol, final.radius)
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
        multipliers,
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
    "ScpWorkspace",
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
