"""Solving the global method's subproblems (:mod:`rrr_pin.redundancy.scp`): the solvers'
interfaces (:func:`solve_problem`: the structured solver, PIQP kept between the
iterations by :class:`PiqpSession`, the others through qpsolvers), the working sets of a
``peak`` subproblem's epigraph rows (:func:`working_components`,
:func:`solve_working_set`) and the structured solver's warm starts (:func:`warm_start`)."""

from __future__ import annotations

import functools
import warnings
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np
import qpsolvers
import scipy.sparse as sp

from ..errors import SolverError
from . import scp_settings, scp_verify, solvers
from .riccati import SolverCache, WarmStart
from .scp_problem import StagedProblem
from .scp_samples import PathLinearisation, PlatformMotion, SliderPlan
from .scp_settings import GlobalSettings
from .scp_verify import SubproblemSolution, _row_products
from .scp_workspace import ScpWorkspace, _samples

__all__ = [
    "PiqpSession",
    "solve_problem",
    "solve_working_set",
    "warm_start",
    "working_components",
]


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
    cache: Optional[SolverCache] = None,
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
        solver, iteration, options, session, start, cache: As :func:`solve_problem`.
        warm: As :func:`solve_problem`, over all the rows; each round after the first
            starts from the previous round's solution.
    """
    h = problem.h
    if h is None:
        return solve_problem(problem, solver, iteration, options, session, start, warm, cache)
    keep = np.asarray(working, bool).copy()
    st = getattr(problem, "stages", None)
    Gmul = _row_products(problem, cache)[0]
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
        sol = solve_problem(sub, solver, iteration, options, session, start, sub_warm, cache)
        full = sol
        if sol.z_ineq is not None:
            z_ineq = np.zeros(h.shape[0])
            z_ineq[rows] = np.asarray(sol.z_ineq, float)
            full = sol._replace(z_ineq=z_ineq)
        slack = Gmul(sol.z) - h
        bad = np.unique(np.nonzero(slack > 0.1 * scp_verify.PRIMAL_TOL)[0] // 2)
        bad = bad[~keep[bad]]
        if bad.size == 0:
            return full
        keep[bad] = True
        if warm is not None:
            warm = warm_start(full, warm.floor) or warm
    return solve_problem(problem, solver, iteration, options, session, start, warm, cache)


#: A ``peak`` subproblem starts from the torque components within this fraction of the
#: iterate's peak (and those active in the previous subproblem); measured on the paper
#: run's last subproblem: 509 of 4,125 components, one round, 42 against 81 ms.
WORKING_SET_FRACTION = 0.5


def working_components(
    settings: GlobalSettings,
    motion: PlatformMotion,
    plan: SliderPlan,
    lin: PathLinearisation,
    sol: Optional[SubproblemSolution] = None,
    workspace: Optional[ScpWorkspace] = None,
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
    round, 58 against 47 interior-point iterations in all). ``workspace``: the plan's
    (:class:`~rrr_pin.redundancy.scp_workspace.ScpWorkspace`), if any."""
    smp = _samples(settings, motion, plan, lin, workspace)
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


def solve_problem(
    problem: qpsolvers.Problem,
    solver: str,
    iteration: int,
    options: Optional[Dict] = None,
    session: Optional[PiqpSession] = None,
    start: Optional[np.ndarray] = None,
    warm: Optional[WarmStart] = None,
    cache: Optional[SolverCache] = None,
) -> SubproblemSolution:
    """Solve the subproblem (the caller verifies the answer, :func:`verify_solution`).

    Args:
        problem: The subproblem.
        solver: qpsolvers name of the solver.
        iteration: SCP iteration (1-based, for messages).
        options: Solver options (default :data:`~rrr_pin.redundancy.scp_settings.SOLVER_OPTIONS`).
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
    opts = scp_settings.SOLVER_OPTIONS.get(solver, {}) if options is None else options
    # the solvers with an interface here (the structured one; PIQP kept between
    # iterations), their failures wrapped alike
    own: Optional[Callable[[], SubproblemSolution]] = None
    if solver == solvers.STRUCTURED:

        def own() -> SubproblemSolution:
            from . import riccati

            eliminate = session.eliminate_end if session is not None else True
            r = riccati.solve(problem, riccati.IpmSettings(**opts), start, warm, eliminate, cache)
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


def _solve(
    problem: qpsolvers.Problem,
    working: Optional[np.ndarray],
    solver: str,
    iteration: int,
    options: Dict,
    session: Optional[PiqpSession],
    start: np.ndarray,
    warm: Optional[WarmStart],
    cache: Optional[SolverCache] = None,
) -> SubproblemSolution:
    """:func:`solve_working_set` from ``working`` where the problem has epigraph rows and
    a working set is given, else :func:`solve_problem` (``cache`` as there)."""
    if problem.h is not None and working is not None:
        return solve_working_set(
            problem, working, solver, iteration, options, session, start, warm, cache
        )
    return solve_problem(problem, solver, iteration, options, session, start, warm, cache)
