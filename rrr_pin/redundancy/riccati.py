"""A structured interior-point solver for the SCP's subproblems (``global_solver = "riccati"``).

Every subproblem of :mod:`rrr_pin.redundancy.scp` is an optimal-control QP over the rows
k = 0..n-1 of the grid: the stage variables are ``z_k = (x_k, u_k)`` with the sliders'
state ``x_k = (s, sd)`` (6) and accelerations ``u_k`` (3), the dynamics are the exact
integration ``x_{k+1} = F z_k`` (``F = [[I, dt I, dt^2/2 I], [0, I, dt I]]``), the
objective is block diagonal (one 9x9 block per row), every variable has box bounds, the
first row's state is fixed (and, with ``terminal = "rest"``, the whole last row), and the
``peak`` objective adds one scalar ``t`` with rows ``g_r . z_k(r) + c_r t <= h_r``, each on
one row's variables.

A general sparse solver factorises the whole KKT matrix each iteration; this one uses a
primal-dual interior-point method (Mehrotra's predictor-corrector) whose Newton systems
are solved by a Riccati recursion: one backward pass of 3x3 Cholesky factorisations and
6x6 updates per row, O(n) work and memory. The scalar ``t`` is carried through the
recursion as a parameter (the value function of row k is quadratic in the row's state
and affine in t), so the recursion ends in one small system for it at the first row.
The end at rest is eliminated: it fixes the last three rows' accelerations as functions
of x_{n-3} (:func:`_rest_maps`), so the recursion starts at row n-4 (0.43 against 0.65
ms per iteration on the paper run). Where that form does not converge (it lost
definiteness to round-off after 11 iterations on the 8,696-row peak path's first
subproblem), the end condition's 6 multipliers are carried as parameters instead, which
keeps definiteness longer, continuing from the eliminated form's best iterate (there: 6
more iterations to the caller's checks, against 16 when started again; the 8,696-row
peak plan in 2.8 against 3.7 s).

From the SCP's second subproblem on, the solver starts from the previous solution's
multipliers (:class:`WarmStart`), with the starting slacks and multipliers floored at
the square of the previous step's predicted relative decrease instead of a cold start's
1e-2 and 0.1 (paper run: 40 against 48 iterations for ``tracking``, 69 against 101 for
``peak``); a warm start that fails is retried cold.

Most bounds are far from active (near the SCP's solution ~97 % have a slack above a
fifth of their range), and each costs the same in every iteration as an active one. So
the kernel takes the bounds as a list, and with ``IpmSettings.bound_screen`` a solve
leaves out those far from the start (warm) or from both the start and the objective's
minimiser over the equalities alone (cold; ``peak`` has none, and keeps every bound):
the solution is checked against them, and those it breaks join for another round from
it, every bound after :data:`BOUND_ROUNDS` (measured on the paper run's warm
``tracking`` subproblems: 1.07-1.13 -> 0.57-0.59 ms per iteration, the same iterations,
no second round).

The kernels are compiled by numba (cached on disk after the first run). The solver reads
the subproblem from the ``qpsolvers.Problem`` the SCP builds, checks that it has this
structure (:func:`stage_problem`) and returns the solution with multipliers in that
problem's conventions, so the SCP verifies it on the problem itself like any other
solver's.
"""

from __future__ import annotations

import weakref
from typing import Dict, List, NamedTuple, Optional, Tuple

import numpy as np
import qpsolvers

from ..errors import SolverError
from ..signals import interrupts_deferred
from .riccati_stages import (
    StageProblem,
    _coefficients,
    dynamics_matrix,
    stage_problem,
)

__all__ = [
    "DualBound",
    "FACTOR_SIZES",
    "IpmResult",
    "IpmSettings",
    "SolverCache",
    "StageProblem",
    "WarmStart",
    "dual_bound",
    "dynamics_matrix",
    "solve",
    "stage_problem",
]


class IpmSettings(NamedTuple):
    """Options of :func:`solve`.

    Attributes:
        max_iter: Iteration cap.
        eps_primal: Largest residual of the inequalities at a solution (units of the
            variables; 10x below the SCP's check) [-].
        eps_dual: Largest dual residual relative to ``1 + max(|q|, |P z|)`` [-].
        eps_gap: Largest total complementarity ``w . zeta`` (the duality gap; the
            SCP's objective is 1 at the current plan) [-].
        step_fraction: Fraction of the step to the boundary taken [-].
        start_floor: Smallest starting slack, relative to max(1, |bound|) [-].
        start_multiplier: Starting multiplier of every inequality [-].
        bound_screen: The bounds (of a variable bounded on both sides) farther than
            this fraction of the variable's range from the start (and, cold-started,
            from the objective's minimiser over the equalities alone, where there is
            one) are left out of the iterations; the solution is checked against them,
            and those it breaks join for another solve (:func:`solve`) [-]. 0: every
            bound in from the start.
    """

    max_iter: int = 60
    eps_primal: float = 1e-9
    eps_dual: float = 1e-9
    eps_gap: float = 1e-10
    step_fraction: float = 0.995
    start_floor: float = 1e-2
    start_multiplier: float = 0.1
    bound_screen: float = 0.0


class WarmStart(NamedTuple):
    """Multipliers to start :func:`solve` from: a previous, similar subproblem's
    solution, in the problem's conventions (as :class:`IpmResult`).

    A cold start sets every multiplier to ``start_multiplier`` and floors every slack at
    ``start_floor``; near the SCP's solution consecutive subproblems differ little, and
    starting from the last one's multipliers with both floors lowered to ``floor`` saves
    iterations (measured on the paper run: 48 -> 40 for ``tracking``, 101 -> 69 for
    ``peak``).

    Attributes:
        y: Multipliers of the equalities (only the dynamics' are read).
        z_ineq: Multipliers of the inequalities (>= 0; None or empty without any).
        z_box: Multipliers of the bounds (< 0 at a lower, > 0 at an upper bound).
        floor: The starting slacks' floor (relative to max(1, |bound|)) and the
            multipliers' [-].
    """

    y: np.ndarray
    z_ineq: Optional[np.ndarray]
    z_box: np.ndarray
    floor: float


class IpmResult(NamedTuple):
    """Outcome of :func:`solve`, in the problem's conventions (``qpsolvers``: stationarity
    ``P z + q + A' y + G' z_ineq + z_box = 0``).

    Attributes:
        z: Primal solution.
        y: Multipliers of the equalities.
        z_ineq: Multipliers of the inequalities (>= 0; None without any).
        z_box: Multipliers of the bounds (< 0 at a lower, > 0 at an upper bound).
        converged: Whether the stopping tolerances were met.
        iterations: Interior-point iterations.
        eliminated: Whether the eliminated end at rest gave it (False: the carried form,
            or an end without rest).
        screened: Bounds left out of the last solve (``bound_screen``; the solution
            keeps them, with multiplier 0).
        rounds: Solves of the bounds' working set (1 without ``bound_screen``).
    """

    z: np.ndarray
    y: np.ndarray
    z_ineq: Optional[np.ndarray]
    z_box: np.ndarray
    converged: bool
    iterations: int
    eliminated: bool = False
    screened: int = 0
    rounds: int = 1


#: The slider counts with a compiled factorisation kernel (``factor_<ns>`` of
#: :mod:`rrr_pin.redundancy._compiled_factor_sizes`, scripts/generate_factor.py's
#: ``SIZES``; tests/test_scp_sizes.py checks that they agree): :func:`solve` refuses
#: another count with a :class:`~rrr_pin.errors.SolverError`.
FACTOR_SIZES = (2, 3)


#: The floor of the slacks and multipliers when the carried form continues from the
#: eliminated form's best iterate (:func:`solve`). Measured on the 8,696-row peak path's
#: first subproblem: 6 iterations continued against 16 from the start (floors 1e-6 .. 1e-10
#: tried: 1e-10 gave solutions that failed the SCP's checks).
CONTINUATION_FLOOR = 1e-8

#: Rounds of the bounds' working set (``IpmSettings.bound_screen``) before every bound
#: joins.
BOUND_ROUNDS = 3
#: The floor of the slacks and multipliers of a round after a cold-started one (the
#: bounds that join start there; a warm start's rounds keep its floor).
COLD_ROUND_FLOOR = 1e-4


def solve(
    problem: qpsolvers.Problem,
    settings: IpmSettings = IpmSettings(),
    z0: Optional[np.ndarray] = None,
    warm: Optional[WarmStart] = None,
    eliminate: bool = True,
    cache: Optional[SolverCache] = None,
) -> IpmResult:
    """Solve a subproblem of the SCP by the structured interior-point method.

    Args:
        problem: The subproblem (:func:`stage_problem` checks its structure).
        settings: Tolerances and iteration cap.
        z0: A point that satisfies the equalities (the SCP's current plan), to start
            from; zeros if omitted (the masses at rest satisfy them).
        warm: Multipliers to start from (a cold start if omitted).
        eliminate: Try the eliminated end at rest first (False: the carried form only).
        cache: The run's :class:`SolverCache` (what this solve asks of it is computed
            anew without one).

    Returns:
        The last iterate and its multipliers (a bound left out of the solve by
        ``settings.bound_screen`` holds at it, with multiplier 0); ``converged`` says
        whether it met the tolerances (the caller verifies it either way).

    Raises:
        SolverError: The problem is not in stage form, or a Newton system is not
            positive definite.
    """
    st = getattr(problem, "stages", None)
    if not isinstance(st, StageProblem):
        st = stage_problem(problem)
    n, dt, rest = st.Q.shape[0], st.dt, st.rest
    ns = st.sliders
    nx, nw = 2 * ns, 3 * ns
    if ns not in FACTOR_SIZES:
        raise SolverError(
            f"riccati: no factorisation kernel for {ns} sliders (it has "
            f"{', '.join(str(k) for k in FACTOR_SIZES)}: add the size to SIZES in "
            "scripts/generate_factor.py, or use another redundancy.global_solver)",
            solver="riccati",
        )
    try:
        from ._compiled import bound_list, ipm
    except ImportError as e:  # numba is a dependency; a broken install lands here
        raise SolverError(
            f"the riccati solver needs numba ({e}): pip install numba", solver="riccati"
        ) from e
    peak = st.peak
    free = np.ones((n, nw), bool)
    free[0, :nx] = False
    if rest:
        free[n - 1] = False
    free_full = np.append(free.ravel(), True) if peak else free.ravel()
    lb = np.append(st.lb.ravel(), st.lb_t) if peak else st.lb.ravel()
    ub = np.append(st.ub.ravel(), st.ub_t) if peak else st.ub.ravel()
    has_lo = free_full & np.isfinite(lb)
    has_up = free_full & np.isfinite(ub)
    if not (np.any(has_lo) or np.any(has_up) or st.h.shape[0]):
        raise SolverError("riccati: a subproblem without inequalities", problem=problem)
    q = np.append(st.q.ravel(), st.q_t) if peak else st.q.ravel()
    start = np.zeros(q.shape[0]) if z0 is None else np.array(z0, float)
    if start.shape != q.shape:
        raise SolverError("riccati: the start point has the wrong size", problem=problem)
    paired = _paired(st, cache)
    mg = st.h.shape[0]
    alpha, beta = _coefficients(dt)

    def multipliers(w: Optional[WarmStart]) -> Tuple[np.ndarray, ...]:
        # the kernel's warm-start arrays (empty for a cold start)
        if w is None:
            return np.zeros(0), np.zeros(0), np.zeros(0), np.zeros((0, nx))
        zb = np.asarray(w.z_box, float)
        zi = np.zeros(0) if w.z_ineq is None else np.asarray(w.z_ineq, float)
        if zb.shape != q.shape or zi.shape != (mg,) or w.y.shape[0] < nx * (n - 1):
            raise SolverError("riccati: the warm start has the wrong size", problem=problem)
        return np.maximum(-zb, 0.0), np.maximum(zb, 0.0), zi, _stage_multipliers(w.y, n, ns)

    first_start = multipliers(warm)

    def run(
        elim: bool, z_start: np.ndarray, w: Optional[WarmStart], lo: np.ndarray, up: np.ndarray
    ) -> IpmResult:
        # the end at rest eliminated (elim) or its 2 ns multipliers carried as parameters;
        # from z_start and the multipliers of w (a cold start if None); the bounds where
        # lo / up
        ze_lo0, ze_up0, ze_g0, y0 = first_start if w is warm else multipliers(w)
        b_var, b_low, b_val, b_start, ze_b0 = bound_list(lo, up, lb, ub, ze_lo0, ze_up0)
        if w is None:
            floor, zeta0 = settings.start_floor, settings.start_multiplier
        else:
            floor = zeta0 = float(w.floor)
        mp = (1 if peak else 0) + (nx if rest and not elim else 0)
        Gn = np.zeros((nx, mp))
        if rest and not elim:  # the last free row's value function is nu' x
            Gn[:, mp - nx :] = np.eye(nx)
        T3, T2, Winv = (
            (_rest_maps(dt, ns) if cache is None else cache.rest_maps(dt, ns))
            if elim
            else (np.zeros((nw, nx)),) * 2 + (np.zeros((4 * ns, 4 * ns)),)
        )
        z = z_start.copy()
        with interrupts_deferred():  # (see rrr_pin.signals)
            it, status, y, ze_b, ze_g = ipm(
                st.Q,
                q,
                b_var,
                b_low,
                b_val,
                b_start,
                st.g,
                st.g_row,
                st.c,
                st.h,
                alpha,
                beta,
                (n - 4 if elim else n - 2) if rest else n - 1,
                Gn,
                elim,
                T3,
                T2,
                Winv,
                0 if peak else -1,
                paired,
                free_full,
                z,
                settings.max_iter,
                settings.eps_primal,
                settings.eps_dual,
                settings.eps_gap,
                settings.step_fraction,
                floor,
                zeta0,
                w is not None,
                ze_b0,
                ze_g0,
                y0,
            )
        ze_lo = np.zeros(q.shape[0])
        ze_up = np.zeros(q.shape[0])
        ze_lo[b_var[b_low]] = ze_b[b_low]
        ze_up[b_var[~b_low]] = ze_b[~b_low]
        if status == 2 and it <= 1:
            raise SolverError(
                "riccati: the first Newton system is not positive definite",
                problem=problem,
                solver="riccati",
            )
        # status 2 later: the Newton systems lost definiteness to round-off near the
        # solution (the bounds' weights span ~1e20 there); the best iterate is returned
        # unconverged and stands or falls by the caller's verification
        if not np.all(np.isfinite(z)):
            raise SolverError("riccati: no finite solution", problem=problem, solver="riccati")
        r = _result(problem, st, z, y, ze_lo, ze_up, ze_g, status == 0, int(it))
        return r._replace(eliminated=elim)

    def attempt(
        z_start: np.ndarray, w: Optional[WarmStart], lo: np.ndarray, up: np.ndarray
    ) -> IpmResult:
        if rest and n >= 5 and eliminate:
            # the eliminated end first (a third cheaper per iteration); where it did not
            # converge, the carried multipliers, which keep definiteness longer (measured
            # on the 8,696-row peak path: the eliminated form broke down at iteration 12,
            # its best iterate 8.5e-5 from dual feasibility; continued by the carried
            # form, 6 more iterations to the caller's checks)
            try:
                r = run(True, z_start, w, lo, up)
            except SolverError:
                r = None
            if r is not None and r.converged:
                return r
            if r is not None:
                # the carried form continues from the eliminated form's best iterate
                # (where that fails at once, it starts again as given)
                try:
                    cont = WarmStart(r.y, r.z_ineq, r.z_box, CONTINUATION_FLOOR)
                    return run(False, r.z, cont, lo, up)
                except SolverError:
                    pass
        return run(False, z_start, w, lo, up)

    # the bounds' working set: those near the start (warm) or near the minimiser of the
    # objective over the equalities alone (cold, where it exists: not for peak, whose t
    # is unbounded below without the rows), and those a solution breaks
    points: List[np.ndarray] = []
    if settings.bound_screen > 0.0:
        points = [start] if warm is not None else _free_minimiser(problem, st, start, cache)
    if not points:
        return attempt(start, warm, has_lo, has_up)
    span = np.where(has_lo & has_up, ub - lb, np.inf)
    margin = settings.bound_screen * span

    def near(z: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        return has_lo & ~(z - lb > margin), has_up & ~(ub - z > margin)

    lo, up = near(points[0])
    for p in points[1:]:
        p_lo, p_up = near(p)
        lo, up = lo | p_lo, up | p_up
    if not (np.any(lo) or np.any(up) or mg):
        lo, up = has_lo, has_up  # (the kernel needs an inequality)
    floor = warm.floor if warm is not None else COLD_ROUND_FLOOR
    z_start, w, iterations, rounds = start, warm, 0, 0
    while True:  # (ends: with every bound in, none is left to break)
        rounds += 1
        r = attempt(z_start, w, lo, up)
        iterations += r.iterations
        out_lo, out_up = has_lo & ~lo, has_up & ~up
        if not (np.any(out_lo & (r.z < lb)) or np.any(out_up & (r.z > ub))):
            left_out = int(np.count_nonzero(out_lo) + np.count_nonzero(out_up))
            return r._replace(iterations=iterations, screened=left_out, rounds=rounds)
        if rounds < BOUND_ROUNDS:
            near_lo, near_up = near(r.z)
            lo, up = lo | near_lo, up | near_up
        else:
            lo, up = has_lo, has_up
        # on from the solution and its multipliers (the bounds that join start at
        # `floor`: the warm start's, or COLD_ROUND_FLOOR)
        z_start, w = r.z, WarmStart(r.y, r.z_ineq, r.z_box, floor)


def _free_minimiser(
    problem: qpsolvers.Problem,
    st: StageProblem,
    start: np.ndarray,
    cache: Optional[SolverCache] = None,
) -> List[np.ndarray]:
    """[start, the minimiser of the objective over the equalities alone], or [] where
    that has no minimum (peak; an accelerations' block not positive definite): the
    Lagrangian at zero multipliers, by :func:`dual_bound`."""
    if st.peak:
        return []
    n, ns = st.Q.shape[0], st.sliders
    zero = WarmStart(
        np.zeros(2 * ns * n + (3 * ns if st.rest else 0)), None, np.zeros(3 * ns * n), 0.0
    )
    free = dual_bound(problem, zero, start, cache)
    return [] if free is None else [start, free.z]


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """Dot product of two vectors without BLAS: a 1-D ``@`` or ``np.vdot`` above ~10^4
    entries goes to OpenBLAS, whose threads took ~8 ms per dot product on the busy 2-core
    machine (measured; 3 us in one thread)."""
    return float(np.einsum("i,i->", a, b))


class DualBound(NamedTuple):
    """Outcome of :func:`dual_bound`.

    Attributes:
        decrease: Upper bound of the objective's decrease from ``z0`` to any feasible
            point, the subproblem's optimum included (the problem's units) [-].
        error: Bound of the round-off in ``decrease`` [-].
        z: The minimiser of the Lagrangian at the multipliers (satisfies the
            equalities; it may break the inequalities).
    """

    decrease: float
    error: float
    z: np.ndarray


def dual_bound(
    problem: qpsolvers.Problem,
    warm: WarmStart,
    z0: np.ndarray,
    cache: Optional[SolverCache] = None,
) -> Optional[DualBound]:
    """A bound of the subproblem's optimal decrease from the Lagrangian dual function at
    the multipliers of ``warm`` (weak duality: for any multipliers of the right signs the
    minimum of the Lagrangian over the equalities is at most the optimum), by one Riccati
    solve instead of the interior-point iterations.

    The bounds' and rows' multipliers are used with their signs clipped (a bound that is
    infinite gets none); for ``peak`` the rows' multipliers are scaled so that the
    Lagrangian does not depend on t (otherwise its minimum is -inf) and t's own are
    dropped. Near the SCP's solution consecutive subproblems differ by the last step, so
    the last subproblem's multipliers nearly solve the dual of the next one (measured on
    the paper run's last subproblem: bound 2.40e-8 against the optimum's 2.17e-8 for
    ``tracking``, 6.448e-8 against 6.445e-8 for ``peak``).

    Args:
        problem: The subproblem in stage form (:func:`stage_problem`).
        warm: The multipliers (a previous subproblem's, :class:`WarmStart`).
        z0: A point that satisfies the equalities (the current plan).
        cache: The run's :class:`SolverCache`, as :func:`solve`'s.

    Returns:
        The bound, or None where there is none: an end at rest on fewer than 5 rows, no
        positive multiplier of t's rows for ``peak``, or a Lagrangian without a minimum
        (an accelerations' block of the recursion not positive definite).

    Raises:
        SolverError: The problem is not in stage form, or the sizes do not match.
    """
    from ._compiled import block_matvec, lagrangian_step, row_transpose

    st = getattr(problem, "stages", None)
    if not isinstance(st, StageProblem):
        st = stage_problem(problem)
    n, peak, mg = st.Q.shape[0], st.peak, st.h.shape[0]
    ns = st.sliders
    nw = 3 * ns
    if ns not in FACTOR_SIZES:
        return None
    nz = nw * n
    nv = nz + (1 if peak else 0)
    zb = np.asarray(warm.z_box, float)
    zi = np.zeros(0) if warm.z_ineq is None else np.asarray(warm.z_ineq, float)
    z0 = np.asarray(z0, float)
    if zb.shape != (nv,) or zi.shape != (mg,) or z0.shape != (nv,):
        raise SolverError(
            "riccati: the dual bound's multipliers have the wrong size", problem=problem
        )
    if st.rest and n < 5:
        return None
    lb = st.lb.ravel()
    ub = st.ub.ravel()
    mu_up = np.where(np.isfinite(ub), np.maximum(zb[:nz], 0.0), 0.0)
    mu_lo = np.where(np.isfinite(lb), np.maximum(-zb[:nz], 0.0), 0.0)
    mu_g = np.maximum(zi, 0.0)
    lin = (st.q.ravel() + mu_up - mu_lo).reshape(n, nw)
    if mg:
        gt = np.zeros((n, nw))
        coef_t = row_transpose(st.g, st.g_row, st.c, mu_g, _paired(st, cache), gt)
        if peak:
            # t's coefficient q_t + c' mu must vanish: mu scaled (any mu >= 0 bounds)
            if not -coef_t > 0.0:
                return None
            f = st.q_t / -coef_t
            mu_g = f * mu_g
            gt *= f
        lin += gt
    elif peak:
        return None
    const = -_dot(mu_up[mu_up > 0], ub[mu_up > 0]) + _dot(mu_lo[mu_lo > 0], lb[mu_lo > 0])
    const -= _dot(mu_g, st.h)
    x0 = z0[:nz].reshape(n, nw)
    qx = np.zeros((n, nw))
    block_matvec(st.Q, x0, qx)
    dt = st.dt
    elim = st.rest
    first = n - 4 if elim else n - 1
    T3, T2, _ = (
        (_rest_maps(dt, ns) if cache is None else cache.rest_maps(dt, ns))
        if elim
        else (np.zeros((nw, 2 * ns)),) * 2 + (None,)
    )
    dz = np.zeros((n, nw))
    alpha, beta = _coefficients(dt)
    if lagrangian_step(st.Q, qx + lin, alpha, beta, first, elim, T3, T2, dz) >= 0:
        return None
    x = x0 + dz
    qz = np.zeros((n, nw))
    block_matvec(st.Q, x, qz)
    quad, linear = 0.5 * _dot(x.ravel(), qz.ravel()), _dot(lin.ravel(), x.ravel())
    quad0, linear0 = 0.5 * _dot(x0.ravel(), qx.ravel()), _dot(st.q.ravel(), x0.ravel())
    f0 = quad0 + linear0 + (st.q_t * z0[nz] if peak else 0.0)
    lagrangian = quad + linear + const
    # round-off: a few ulps of the largest terms summed (the sums run over ~1e4 terms)
    scale = abs(quad) + abs(linear) + abs(const) + abs(quad0) + abs(linear0) + abs(f0)
    if not (np.isfinite(scale) and np.all(np.isfinite(dz))):
        return None
    error = 64.0 * np.sqrt(nv) * np.finfo(float).eps * scale
    z = np.append(x.ravel(), z0[nz]) if peak else x.ravel()
    return DualBound(f0 - lagrangian, float(error), z)


def _stage_multipliers(y: np.ndarray, n: int, sliders: int = 3) -> np.ndarray:
    """The dynamics' multipliers (n - 1, 2 ns) of ns = ``sliders`` from the problem's
    order (inverse of :func:`_result`'s)."""
    ns = sliders
    # (row 2 (ns k + i) is slider i's s at step k, the next one its sd)
    pairs = np.asarray(y[: 2 * ns * (n - 1)], float).reshape(n - 1, ns, 2)
    out = np.empty((n - 1, 2 * ns))
    out[:, :ns] = pairs[:, :, 0]
    out[:, ns:] = pairs[:, :, 1]
    return out


#: Stage problems whose pairing a :class:`SolverCache` remembers (the solver, its
#: working-set rounds, the dual bound and each check of a solution ask it of one problem:
#: measured on the paper run's ``peak``, 16 scans of its 8,250 rows per run, ~3 ms of
#: ~100, against 8 with the memory, one per subproblem and per working set).
PAIRED_MEMO_SIZE = 4


def _paired(st: StageProblem, cache: Optional[SolverCache] = None) -> bool:
    """Whether the rows come in pairs g, -g with one c and one row (the epigraph's two
    sides of each torque, as the SCP writes them): then assembled once per pair. Asked
    of ``cache`` where given (remembered there), else scanned."""
    if cache is not None:
        return cache.paired(st)
    from ._compiled import paired_rows

    # (compiled)
    with interrupts_deferred():
        return bool(
            paired_rows(
                np.ascontiguousarray(st.g, dtype=float),
                np.ascontiguousarray(st.c, dtype=float),
                np.ascontiguousarray(st.g_row, dtype=np.int64),
            )
        )


def _rest_maps(dt: float, sliders: int = 3) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The end at rest as maps of x_{n-3} (``terminal = "rest"``).

    The last row is fixed at 0, so row n-2 must reach it in one step: per slider
    u = -sd / dt and s + dt/2 sd = 0; that is a condition on x_{n-2} = F z_{n-3}, which
    fixes row n-3's acceleration, u = -(s + 3/2 dt sd) / dt^2. Rows n-3 and n-2 are then
    ``z = T3 x_{n-3}`` and ``z = T2 x_{n-3}`` ((3 ns)x(2 ns) each, ns = ``sliders``), and
    the recursion runs from row n-4 with no multiplier of the end condition to carry.
    Their dynamics' multipliers follow from the stationarity of row n-2's variables and
    row n-3's accelerations: the constant (4 ns)x(4 ns) system [E' -F'; B' 0]
    (y_{n-3}, y_{n-2}) = (-g_{n-2}, g_{n-3,u}), returned inverted.

    Returns:
        (T3, T2, Winv).
    """
    ns = sliders
    nx = 2 * ns
    eye = np.eye(ns)
    zero = np.zeros((ns, ns))
    F = dynamics_matrix(dt, ns)
    A, B = F[:, :nx], F[:, nx:]
    K3 = -np.hstack([eye, 1.5 * dt * eye]) / (dt * dt)
    T3 = np.vstack([np.eye(nx), K3])
    Kd = np.hstack([zero, -eye / dt])
    T2 = np.vstack([np.eye(nx), Kd]) @ (A + B @ K3)
    E_T = np.vstack([np.eye(nx), np.zeros((ns, nx))])
    W = np.block([[E_T, -F.T], [B.T, np.zeros((ns, nx))]])
    return T3, T2, np.linalg.inv(W)


class SolverCache:
    """What the structured solver computes once and reuses over the subproblems of one
    SCP run: the end at rest's maps per time step (:func:`_rest_maps`) and, for the last
    :data:`PAIRED_MEMO_SIZE` stage problems asked, whether their rows come in pairs
    (:func:`_paired`).

    Owned by the run (its :class:`~rrr_pin.redundancy.scp_workspace.ScpWorkspace`) and
    dropped with it; :func:`solve`, :func:`dual_bound` and the SCP's checks take it as
    ``cache`` and compute anew without one. A run's subproblems are solved one after
    the other in one thread, so it takes no lock; it is not for sharing between threads.

    The pairings are remembered by the identity of the rows' arrays (g, c, g_row): a
    problem with other rows has other arrays (``_replace``), and the arrays are never
    written after they are built. Weak references, so that the cache keeps no
    subproblem alive (a long path's rows are ~10 MB) and an identity is not mistaken
    for that of a later array.
    """

    def __init__(self) -> None:
        self._rest: Dict[Tuple[float, int], Tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._pairings: List[Tuple[Tuple[weakref.ref[np.ndarray], ...], bool]] = []

    def rest_maps(self, dt: float, sliders: int = 3) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:func:`_rest_maps` of time step ``dt`` [s] and ``sliders``, computed once (only
        read)."""
        maps = self._rest.get((dt, sliders))
        if maps is None:
            maps = self._rest[(dt, sliders)] = _rest_maps(dt, sliders)
        return maps

    def paired(self, st: StageProblem) -> bool:
        """:func:`_paired` of ``st``, scanned once per rows' arrays."""
        rows = (st.g, st.c, st.g_row)
        for refs, answer in self._pairings:
            if all(ref() is a for ref, a in zip(refs, rows, strict=True)):
                return answer
        answer = _paired(st)
        try:
            entry = (tuple(weakref.ref(a) for a in rows), answer)
        except TypeError:  # (not arrays: not remembered)
            return answer
        self._pairings[:] = [entry, *self._pairings[: PAIRED_MEMO_SIZE - 1]]
        return answer


def _result(
    problem: qpsolvers.Problem,
    st: StageProblem,
    z: np.ndarray,
    y: np.ndarray,
    ze_lo: np.ndarray,
    ze_up: np.ndarray,
    ze_g: np.ndarray,
    converged: bool,
    iterations: int,
) -> IpmResult:
    """The iterate's multipliers in the problem's order and conventions."""
    n, ns = st.Q.shape[0], st.sliders
    nx, nw = 2 * ns, 3 * ns
    pairs = np.empty((n - 1, ns, 2))  # (rows 2 (ns k + i) and 2 (ns k + i) + 1: s, sd)
    pairs[:, :, 0] = y[:, :ns]
    pairs[:, :, 1] = y[:, ns:]
    yd = pairs.ravel()
    z_box = ze_up - ze_lo
    z_ineq = None if problem.h is None else np.asarray(ze_g, float).copy()
    # the fixed variables' rows (the first row's state; with rest, the last row): their
    # multipliers close the stationarity there
    zs = z[: nw * n].reshape(n, nw)
    alpha, beta = _coefficients(st.dt)

    def grad_row(k: int) -> np.ndarray:
        out = st.Q[k] @ zs[k] + st.q[k] + z_box[nw * k : nw * k + nw]
        on = st.g_row == k
        if np.any(on):
            out = out + ze_g[on] @ st.g[on]
        if k < n - 1:  # - F' y_k
            for a in range(3):
                out[ns * a : ns * a + ns] -= alpha[a] * y[k, :ns] + beta[a] * y[k, ns:]
        if k > 0:  # + y_{k-1} on x_k
            out[:nx] += y[k - 1]
        return out

    y_fixed = [-grad_row(0)[:nx]]
    if st.rest:
        y_fixed.append(-grad_row(n - 1))
    return IpmResult(z, np.concatenate([yd, *y_fixed]), z_ineq, z_box, converged, iterations)
