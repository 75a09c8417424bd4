"""One step of the global method's SCP (:mod:`rrr_pin.redundancy.scp`): the subproblem at
an iterate (:class:`_Iterate`) solved until a solution passes every check
(:func:`_verified_step`: the solver's attempts and retries, :func:`_attempts`), or the
loop's end proved by the subproblem's dual bound (:func:`_dual_certificate`)."""

from __future__ import annotations

import time
from typing import Dict, List, NamedTuple, Optional

import numpy as np
import qpsolvers

from ..errors import SolverError
from . import scp_settings
from .riccati import SolverCache, WarmStart, dual_bound
from .scp_objectives import Curvature, _positive, model_value
from .scp_problem import _feasible, _Layout, _plan_from_solution, build_problem, iterate_variables
from .scp_samples import PathLinearisation, PlatformMotion, SliderPlan
from .scp_settings import GlobalSettings
from .scp_solve import PiqpSession, _solve
from .scp_verify import SubproblemSolution, verify_solution
from .scp_workspace import ScpWorkspace

__all__: List[str] = []

#: Largest negative predicted decrease (relative) of a verified step after the clean-up:
#: the clean-up moves the accelerations by ~1e-9 at most, the model by less.
PREDICTED_TOL = 1e-8


#: The ``solver`` of an iteration that stopped the loop on the dual bound.
DUAL_BOUND = "dual bound"


class _Iterate(NamedTuple):
    """The plan a subproblem is built around, with what building it takes
    (:func:`build_problem`): ``J`` is :func:`plan_objective` at ``plan``, ``layout`` the
    plan's index structure, ``curv`` the second-order term (None: first-order),
    ``workspace`` the plan's :class:`~rrr_pin.redundancy.scp_workspace.ScpWorkspace`."""

    settings: GlobalSettings
    motion: PlatformMotion
    plan: SliderPlan
    lin: PathLinearisation
    J: float
    layout: _Layout
    curv: Optional[Curvature]
    workspace: ScpWorkspace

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
            self.workspace,
        )


class _Attempt(NamedTuple):
    """One way of solving a subproblem (:func:`_attempts`)."""

    solver: str
    options: Dict
    radius_factor: float
    label: str


def _attempts(solver: str, early: bool = False) -> List[_Attempt]:
    """The retries of a failed subproblem, in order: the configured solver (with
    :data:`~rrr_pin.redundancy.scp_settings.EARLY_OPTIONS` if ``early``); the same with
    tighter options; the same on a 4x smaller trust region; every other installed sparse
    solver that reaches the limits' accuracy (PIQP, Clarabel)."""
    first = scp_settings.SOLVER_OPTIONS[solver]
    if early and solver in scp_settings.EARLY_OPTIONS:
        first = {**first, **scp_settings.EARLY_OPTIONS[solver]}
    out = [
        _Attempt(solver, first, 1.0, solver),
        _Attempt(
            solver,
            scp_settings.TIGHT_OPTIONS.get(solver, scp_settings.SOLVER_OPTIONS[solver]),
            1.0,
            f"{solver} (tight)",
        ),
        _Attempt(solver, scp_settings.SOLVER_OPTIONS[solver], 0.25, f"{solver} (radius / 4)"),
    ]
    for other in scp_settings.FALLBACK_SOLVERS:
        if other != solver and other in qpsolvers.available_solvers:
            out.append(_Attempt(other, scp_settings.SOLVER_OPTIONS[other], 1.0, other))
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
    :data:`~rrr_pin.redundancy.scp_settings.EARLY_OPTIONS` (the step's ``gap`` is then its
    gap tolerance)."""
    settings, motion, plan, lin, J, curv, ws = (
        at.settings,
        at.motion,
        at.plan,
        at.lin,
        at.J,
        at.curv,
        at.workspace,
    )
    n = plan.s.shape[0]
    z0 = iterate_variables(settings, plan, lin, motion, J, ws)
    qp_time, failures, infeasible = 0.0, [], 0
    for k, att in enumerate(_attempts(solver or settings.solver, early)):
        rad = radius * att.radius_factor
        problem = at.problem(rad)
        t0 = time.perf_counter()
        w = warm if k == 0 else None
        if w is not None and certify:
            bound = _dual_certificate(settings, problem, w, z0, J, ws.riccati)
            if bound is not None:
                qp_time += time.perf_counter() - t0
                return _Step(
                    True, None, bound, rad, None, qp_time, 0, 0, False, "", None, DUAL_BOUND, True
                )
        try:
            sol = _solve(
                problem, working, att.solver, iteration, att.options, session, z0, w, ws.riccati
            )
        except SolverError as e:
            qp_time += time.perf_counter() - t0
            failures.append(f"{att.label}: {e}")
            continue
        qp_time += time.perf_counter() - t0
        check = verify_solution(problem, sol, z0, ws.riccati)
        if not check.ok:
            failures.append(f"{att.label}: {check.message}")
            continue
        trial = _plan_from_solution(sol.z, n, settings)
        if not _feasible(trial, settings):
            infeasible += 1
            failures.append(f"{att.label}: a limit broken after the clean-up")
            continue
        predicted = J - model_value(settings, motion, plan, lin, trial, curv, workspace=ws)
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
    cache: Optional[SolverCache] = None,
) -> Optional[float]:
    """The dual bound of the subproblem's predicted decrease at the multipliers of
    ``warm`` (in the objective's units, round-off included) where it is at most the
    stopping tolerance's decrease, else None (no bound, or a larger one: the subproblem
    is then solved). Weak duality makes it a bound of every step's prediction, the
    subproblem's optimum included, so the loop may stop on it as on a solved step's.
    ``cache``: the run's :class:`~rrr_pin.redundancy.riccati.SolverCache`, if any."""
    try:
        db = dual_bound(problem, warm, z0, cache)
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
