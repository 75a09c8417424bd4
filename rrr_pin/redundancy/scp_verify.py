"""Checks of a subproblem's solution before the global method uses it
(:mod:`rrr_pin.redundancy.scp`): :func:`verify_solution` (primal and dual residuals,
multiplier signs, complementarity, the objective against the current plan's), with the
products by the subproblem's matrices taken from its stage form where it carries one."""

from __future__ import annotations

from typing import Any, Callable, NamedTuple, Optional, Tuple

import numpy as np
import qpsolvers

from ..signals import interrupts_deferred
from .riccati import SolverCache, _dot

__all__ = [
    "SubproblemSolution",
    "Verification",
    "verify_solution",
]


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
    problem: qpsolvers.Problem,
    sol: SubproblemSolution,
    z0: np.ndarray,
    cache: Optional[SolverCache] = None,
) -> Verification:
    """Accept a subproblem's solution only if it is one: primal feasible, a KKT point
    (dual residual, multiplier signs, complementarity) and no worse than the current
    plan ``z0`` (a feasible point) on the subproblem's own objective, within
    :data:`PRIMAL_TOL`, :data:`DUAL_TOL`, :data:`OBJECTIVE_TOL`. ``cache``: the run's
    :class:`~rrr_pin.redundancy.riccati.SolverCache` (the rows' pairing), if any."""
    # (one block for the compiled products inside, which would each swap the handlers)
    with interrupts_deferred():
        return _verify(problem, sol, z0, cache)


def _verify(
    problem: qpsolvers.Problem,
    sol: SubproblemSolution,
    z0: np.ndarray,
    cache: Optional[SolverCache] = None,
) -> Verification:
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
        Gmul, GTmul = _row_products(problem, cache)
        Gz = Gmul(z)
    primal = max(_primal_residual(problem, z, Gz, cache), 0.0)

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
    n, nw = Q.shape[0], Q.shape[1]

    def product(x: np.ndarray) -> np.ndarray:
        from ._compiled import block_matvec

        out = np.zeros_like(x)  # (t, if any, has no quadratic term)
        with interrupts_deferred():
            block_matvec(Q, _rows_view(x, n, nw), out[: nw * n].reshape(n, nw))
        return out

    return product


def _row_products(
    problem: qpsolvers.Problem,
    cache: Optional[SolverCache] = None,
) -> Tuple[Callable[[np.ndarray], np.ndarray], Callable[[np.ndarray], np.ndarray]]:
    """(x -> G x, v -> G' v): by the stage form's rows ``g_r . x_k(r) + c_r t`` where the
    problem carries one (the same numbers as G, :class:`StagedProblem`), else by the
    matrix. ``cache``: the run's :class:`~rrr_pin.redundancy.riccati.SolverCache` (the
    rows' pairing), if any."""
    st = getattr(problem, "stages", None)
    if st is None:
        G: Any = problem.G
        return (lambda x: G @ x), (lambda v: G.T @ v)
    from ._compiled import row_products, row_transpose
    from .riccati import _paired

    n, nw = st.Q.shape[0], st.Q.shape[1]
    nz = nw * n
    # (compiled, each pair of rows g, -g formed once: G x in 0.13 against 0.71 ms by
    # NumPy's einsum, G' v in 0.18 ms, on the paper run's peak subproblem, 8,250 rows)
    paired = _paired(st, cache)

    def rows(x: np.ndarray) -> np.ndarray:
        out = np.empty(st.h.shape[0])
        t = float(x[nz]) if st.peak else 0.0
        with interrupts_deferred():
            row_products(st.g, st.g_row, st.c, _rows_view(x, n, nw), t, paired, out)
        return out

    def transpose(v: np.ndarray) -> np.ndarray:
        out = np.zeros(nz + (1 if st.peak else 0))
        with interrupts_deferred():
            vt = row_transpose(
                st.g,
                st.g_row,
                st.c,
                np.ascontiguousarray(v, float),
                paired,
                out[:nz].reshape(n, nw),
            )
        if st.peak:
            out[nz] = vt
        return out

    return rows, transpose


def _rows_view(x: np.ndarray, n: int, width: int = 9) -> np.ndarray:
    """The rows' variables of z as a contiguous (n, width) array (a view where possible;
    ``width`` = 3 ns for ns sliders)."""
    return np.ascontiguousarray(x[: width * n], dtype=float).reshape(n, width)


def _equality_products(
    problem: qpsolvers.Problem,
) -> Tuple[Callable[[np.ndarray], np.ndarray], Callable[[np.ndarray], np.ndarray]]:
    """(x -> A x, v -> A' v): by the stage form's dynamics where the problem carries one
    (the same numbers as A, :class:`_Layout`: rows 2 (ns k + i) and 2 (ns k + i) + 1 are the
    integration of slider i's s and sd from row k to k + 1, then the first row's state and,
    at rest, the last row fixed), else by the matrix."""
    st = getattr(problem, "stages", None)
    if st is None:
        A: Any = problem.A
        return (lambda x: A @ x), (lambda v: A.T @ v)
    n, dt, rest = st.Q.shape[0], float(st.dt), bool(st.rest)
    nw = st.Q.shape[1]
    ns = nw // 3
    nz, me = nw * n, ns * (n - 1)
    from ._compiled import dynamics_rows, dynamics_transpose

    # (compiled: one pass each instead of NumPy's ~12 temporaries)
    def rows(x: np.ndarray) -> np.ndarray:
        out = np.empty(2 * me + 2 * ns + (nw if rest else 0))
        with interrupts_deferred():
            dynamics_rows(_rows_view(x, n, nw), dt, rest, out)
        return out

    def transpose(v: np.ndarray) -> np.ndarray:
        out = np.zeros(problem.q.shape[0])
        with interrupts_deferred():
            dynamics_transpose(
                np.ascontiguousarray(v, dtype=float), dt, rest, out[:nz].reshape(n, nw)
            )
        return out

    return rows, transpose


def _primal_residual(
    problem: qpsolvers.Problem,
    x: np.ndarray,
    Gx: Optional[np.ndarray] = None,
    cache: Optional[SolverCache] = None,
) -> float:
    """The largest violation of the equalities, the bounds and the rows at ``x``
    (``Gx``: G x, if formed; ``cache`` as :func:`_row_products`')."""
    res = [
        0.0,
        float(np.max(np.abs(_equality_products(problem)[0](x) - problem.b))),
        float(np.max(problem.lb - x)),
        float(np.max(x - problem.ub)),
    ]
    if problem.h is not None:
        if Gx is None:
            Gx = _row_products(problem, cache)[0](x)
        res.append(float(np.max(Gx - problem.h)))
    return max(res)
