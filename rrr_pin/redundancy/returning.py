"""Return of the sliding masses to rest at s = 0 between optimised phases, on the time grid.

The masses move under one law on every row: the acceleration ``u_k`` of row k is held
over ``[t_k, t_k + dt]``, so ``s_k+1 = s_k + sd_k dt + u_k dt^2 / 2`` and
``sd_k+1 = sd_k + u_k dt``. A return is therefore a sequence of constant accelerations
``u_0 .. u_m-1`` per slider (the first one free: the previous row's acceleration ended at
this row) taking the slider from its state ``(s0, v0)`` to rest at s = 0 after m steps,
with every limit at every row: ``|u| <= a``, ``|sd_k| <= v``, ``|s_k| <= l2``.

Two rules (``[redundancy] return_rule``):

``"smooth"`` (default)
    The smallest accelerations: minimum ``sum u_j^2`` over the whole time to the next
    optimised phase, ending one row before it (so the row just before the next phase is
    a ``hold`` row: the masses demonstrably at rest). Without the limits the minimiser
    is linear in j (two Lagrange multipliers for the two end conditions, closed form);
    when that breaks a limit, the same objective with the limits is a small QP
    (:func:`return_problem`, solved by daqp).
``"fastest"``
    The fewest steps m for which an admissible sequence exists (the lower bound from the
    acceleration limit alone is exact and closed form, a fractional knapsack; then the
    row limits are checked with the QP, and m grows until it is feasible), with the
    smallest ``sum u^2`` among those.

When the smooth return does not fit in the time to the next optimised phase, the fastest
one is taken; when even that does not finish in time, the return is *unfinished*: the
next optimised phase interrupts it (the state is still inside the limits and, since an
admissible stop exists from every row of the plan, inside the room-to-brake set of
:mod:`rrr_pin.redundancy.limits`, so the next step's bounds are non-empty). The run
counts those in ``unfinished_returns``.

Every plan is checked by exact integration of its rows (the same arithmetic as the run)
and its end state is put at rest by a correction of the last two accelerations, so
rest is reached to round-off (~1e-17 m).
"""

from __future__ import annotations

import math
from ctypes import c_int
from typing import List, NamedTuple, Optional, Sequence, Tuple

import daqp
import numpy as np
import qpsolvers

from ..errors import InfeasibleLimitsError
from ..params import RETURN_RULES

__all__ = [
    "MAX_RETURN_TIME",
    "RETURN_RULES",
    "ReturnPlan",
    "SliderReturn",
    "fastest_steps_bound",
    "longest_return_steps",
    "min_norm_return",
    "plan_return",
    "plan_slider",
    "return_problem",
    "rows_of",
]

#: Longest return considered [s] before the limits are declared infeasible.
MAX_RETURN_TIME = 10.0
#: Tolerance of the limit checks of a planned return [relative to each limit].
LIMIT_TOL = 1e-12


class SliderReturn(NamedTuple):
    """One slider's return.

    Attributes:
        u: Accelerations of the return rows [m/s^2], in order; after them the slider is
            at rest at s = 0 (empty when it already is).
        finished: Whether it ends within the horizon it was planned for.
    """

    u: Tuple[float, ...]
    finished: bool


class ReturnPlan(NamedTuple):
    """The three sliders' returns, started on one row.

    Attributes:
        sliders: One :class:`SliderReturn` per slider.
        rule: The rule asked for (``"smooth"`` or ``"fastest"``).
    """

    sliders: Tuple[SliderReturn, ...]
    rule: str

    @property
    def steps(self) -> int:
        """Rows until every slider is at rest (the longest slider plan)."""
        return max(len(p.u) for p in self.sliders)

    @property
    def finished(self) -> bool:
        """Whether every slider reaches rest within the horizon."""
        return all(p.finished for p in self.sliders)

    def acceleration(self, j: int) -> List[float]:
        """Accelerations [m/s^2] of the three sliders on row j of the return (0 after
        each slider's end)."""
        return [p.u[j] if j < len(p.u) else 0.0 for p in self.sliders]


def rows_of(s0: float, v0: float, u: Sequence[float], dt: float):
    """Row states ``(s, sd)`` [m, m/s] (len(u) + 1 each) of a return from (s0, v0) with
    accelerations u, by the law's exact integration in the run's order of operations."""
    s, v = [s0], [v0]
    half = 0.5 * dt * dt
    for uj in u:
        s0, v0 = s0 + v0 * dt + uj * half, v0 + uj * dt
        s.append(s0)
        v.append(v0)
    return s, v


#: End-state residuals [m, m/s] below which a plan is not corrected (round-off of rows_of).
END_TOL = (1e-15, 1e-14)


def _admissible(
    s0: float, v0: float, u: List[float], l2: float, vmax: float, amax: float, dt: float, box: bool
) -> Optional[List[float]]:
    """u with its end state put at rest (:func:`_end_correction`) if it keeps every limit
    on every row (relative :data:`LIMIT_TOL`), else None."""
    top = amax * (1.0 + LIMIT_TOL)
    if any(abs(x) > top for x in u):
        return None
    s, v = rows_of(s0, v0, u, dt)
    if abs(s[-1]) > END_TOL[0] or abs(v[-1]) > END_TOL[1]:
        u = _end_correction(s0, v0, u, dt, amax if box else None)
        if any(abs(x) > top for x in u):
            return None
        s, v = rows_of(s0, v0, u, dt)
    ls, lv = l2 * (1.0 + LIMIT_TOL), vmax * (1.0 + LIMIT_TOL)
    if max(map(abs, s[1:]), default=0.0) > ls or max(map(abs, v[1:]), default=0.0) > lv:
        return None
    return u


def _end_correction(
    s0: float, v0: float, u: List[float], dt: float, amax: Optional[float] = None
) -> List[float]:
    """u corrected so that its integrated end state is rest at 0 up to the last rounding:
    the minimum-norm change of the entries off the acceleration bound ``amax`` (so the
    box still holds), or of the last two entries when fewer are free."""
    m = len(u)
    if m == 0:
        return u
    s, v = rows_of(s0, v0, u, dt)
    es, ev = s[-1], v[-1]
    if es == 0.0 and ev == 0.0:
        return u
    if m == 1:
        return [u[0] - ev / dt]
    # end-state change per entry j: d v_m = dt d_j, d s_m = dt^2 (m - j - 1/2) d_j
    free = range(m) if amax is None else [j for j in range(m) if abs(u[j]) < amax * (1.0 - 1e-9)]
    if len(free) < 2:
        free = [m - 2, m - 1]
    g11 = g12 = g22 = 0.0
    for j in free:
        c = dt * (m - j - 0.5)
        g11 += 1.0
        g12 += c
        g22 += c * c
    # minimum norm: d_j = l1 + l2 c_j (c_j = dt (m - j - 1/2)), G (l1, l2) = (r1, r2)
    r1, r2 = -ev / dt, -es / dt
    det = g11 * g22 - g12 * g12
    if det <= 0.0:
        return u
    l1 = (g22 * r1 - g12 * r2) / det
    l2_ = (g11 * r2 - g12 * r1) / det
    out = list(u)
    for j in free:
        out[j] += l1 + l2_ * dt * (m - j - 0.5)
    return out


def min_norm_return(s0: float, v0: float, m: int, dt: float) -> Optional[List[float]]:
    """Accelerations of minimum ``sum u^2`` from (s0, v0) to rest at 0 in m steps,
    without limits (closed form: ``u_j = alpha + beta c_j``, ``c_j = m - j - 1/2``).

    Returns None for m = 1 when one step cannot stop there (one unknown, two conditions).
    """
    if m <= 0:
        return [] if s0 == 0.0 and v0 == 0.0 else None
    U = -v0 / dt  # sum u_j (end speed 0)
    S = (-s0 - m * dt * v0) / (dt * dt)  # sum c_j u_j (end position 0)
    if m == 1:
        return [U] if abs(0.5 * U - S) <= 1e-12 * max(1.0, abs(S)) else None
    s1, s2, s3 = float(m), m * m / 2.0, m**3 / 3.0 - m / 12.0
    det = s1 * s3 - s2 * s2
    alpha = (s3 * U - s2 * S) / det
    beta = (s1 * S - s2 * U) / det
    return [alpha + beta * (m - j - 0.5) for j in range(m)]


def _return_matrices(s0: float, v0: float, m: int, dt: float):
    """Row maps of a return of m steps: ``sd_k = v0 + Gv[k-1] u`` and
    ``s_k = s0 + k dt v0 + Gs[k-1] u`` for k = 1 .. m."""
    j = np.arange(m)
    k = np.arange(1, m + 1)[:, None]
    below = j[None, :] < k  # u_j acts on row k when j < k
    Gv = np.where(below, dt, 0.0)
    Gs = np.where(below, dt * dt * (k - j[None, :] - 0.5), 0.0)
    return Gv, Gs, s0 + k[:, 0] * dt * v0


def return_problem(
    s0: float, v0: float, m: int, l2: float, vmax: float, amax: float, dt: float
) -> qpsolvers.Problem:
    """The constrained return of m steps as a ``qpsolvers.Problem`` in u (m,):
    min ``1/2 sum u^2`` s.t. end at rest at 0, ``|u| <= amax``, ``|sd_k| <= vmax`` and
    ``|s_k| <= l2`` on rows 1 .. m - 1 (what :func:`plan_slider` solves with daqp's own
    interface, which skips qpsolvers' conversions: 25 us instead of 0.9 ms at m = 118)."""
    Gv, Gs, ss = _return_matrices(s0, v0, m, dt)
    inner = slice(0, m - 1)
    G = np.vstack([Gv[inner], -Gv[inner], Gs[inner], -Gs[inner]])
    h = np.concatenate(
        [np.full(m - 1, vmax - v0), np.full(m - 1, vmax + v0), l2 - ss[inner], l2 + ss[inner]]
    )
    A = np.vstack([Gv[-1], Gs[-1]])
    b = np.array([-v0, -ss[-1]])
    return qpsolvers.Problem(
        np.eye(m),
        np.zeros(m),
        G if m > 1 else None,
        h if m > 1 else None,
        A,
        b,
        np.full(m, -amax),
        np.full(m, amax),
    )


#: daqp's primal feasibility tolerance for the returns (its default, 1e-6, is looser than
#: the limit checks).
DAQP_PRIMAL_TOL = 1e-12


def _daqp(
    s0: float,
    v0: float,
    m: int,
    l2: float,
    vmax: float,
    amax: float,
    dt: float,
    rows: Optional[np.ndarray] = None,
) -> Optional[List[float]]:
    """daqp on the return QP: box and end conditions, plus the speed and position limits
    of the given rows k (in 1 .. m - 1; None: no row limits). None if daqp finds no
    solution (infeasible, or a degenerate problem it refuses)."""
    j = np.arange(m)
    end = np.vstack([np.full(m, dt), dt * dt * (m - j - 0.5)])  # end speed, end position
    if rows is not None and rows.size:
        k = rows[:, None]
        below = j[None, :] < k  # u_j acts on row k when j < k
        Gv = np.where(below, dt, 0.0)
        Gs = np.where(below, dt * dt * (k - j[None, :] - 0.5), 0.0)
        ss = s0 + rows * dt * v0
        A = np.vstack([Gv, Gs, end])
        upper = np.concatenate([np.full(rows.size, vmax - v0), l2 - ss])
        lower = np.concatenate([np.full(rows.size, -vmax - v0), -l2 - ss])
    else:
        A = end
        upper = lower = np.zeros(0)
    b = np.array([-v0, -s0 - m * dt * v0])
    bu = np.concatenate([np.full(m, amax), upper, b])
    bl = np.concatenate([np.full(m, -amax), lower, b])
    sense = np.zeros(bu.shape[0], dtype=c_int)
    sense[-2:] = 5  # equality constraints (daqp's sense bits: active + immutable)
    try:
        x, _, flag, _ = daqp.solve(
            np.eye(m), np.zeros(m), A, bu, bl, sense, primal_tol=DAQP_PRIMAL_TOL
        )
    except Exception:  # daqp refuses some degenerate problems: no return of m steps
        return None
    if flag != 1 or not np.all(np.isfinite(x)):
        return None
    return [min(max(float(v), -amax), amax) for v in x]


#: Rounds of row-limit generation before the QP with every row limit is solved.
CUT_ROUNDS = 6


def _violated_rows(
    s0: float, v0: float, u: List[float], l2: float, vmax: float, dt: float
) -> np.ndarray:
    """Rows k in 1 .. m - 1 whose speed or position breaks its limit (relative
    :data:`LIMIT_TOL`)."""
    s, v = rows_of(s0, v0, u, dt)
    s_arr, v_arr = np.abs(np.array(s[1:-1])), np.abs(np.array(v[1:-1]))
    bad = (s_arr > l2 * (1.0 + LIMIT_TOL)) | (v_arr > vmax * (1.0 + LIMIT_TOL))
    return np.flatnonzero(bad) + 1


def _with_row_limits(
    s0: float,
    v0: float,
    m: int,
    l2: float,
    vmax: float,
    amax: float,
    dt: float,
    u: Optional[List[float]],
) -> Optional[List[float]]:
    """The return QP with row limits by constraint generation: starting from the
    box-only solution u, add the violated rows (and their neighbours) and re-solve; the
    QP with every row limit if that does not settle in :data:`CUT_ROUNDS` rounds. The
    optimum of a relaxation that keeps every limit is the optimum of the full problem."""
    included = np.zeros(0, dtype=int)
    for _ in range(CUT_ROUNDS):
        if u is None:
            break
        bad = _violated_rows(s0, v0, u, l2, vmax, dt)
        if bad.size == 0:
            return u
        grow = (bad[:, None] + np.arange(-2, 3)[None, :]).ravel()
        included = np.union1d(included, grow[(grow >= 1) & (grow <= m - 1)])
        u = _daqp(s0, v0, m, l2, vmax, amax, dt, included)
    return _daqp(s0, v0, m, l2, vmax, amax, dt, np.arange(1, m))


def _constrained(
    s0: float, v0: float, m: int, l2: float, vmax: float, amax: float, dt: float
) -> Optional[List[float]]:
    """Minimum ``sum u^2`` return of m steps within the limits, or None if there is none.

    Tried in order, each checked by integrating its rows: the closed form without limits;
    with the acceleration box (the usual active limit), Newton's method on the dual
    (:func:`_box_newton`), or daqp if that degenerates; with the row limits too, daqp with
    the violated rows added round by round (:func:`_with_row_limits`).
    """
    u = min_norm_return(s0, v0, m, dt)
    if u is not None:
        u = _admissible(s0, v0, u, l2, vmax, amax, dt, box=False)
        if u is not None:
            return u
    if m < 2:
        return None
    if not _box_reachable(s0, v0, m, amax, dt):
        return None
    box = _box_newton(s0, v0, m, amax, dt)
    if box is None:
        box = _daqp(s0, v0, m, l2, vmax, amax, dt)
    if box is not None:
        u = _admissible(s0, v0, box, l2, vmax, amax, dt, box=True)
        if u is not None:
            return u
    u = _with_row_limits(s0, v0, m, l2, vmax, amax, dt, box)
    return None if u is None else _admissible(s0, v0, u, l2, vmax, amax, dt, box=True)


def fastest_steps_bound(s0: float, v0: float, amax: float, dt: float, m_max: int) -> int:
    """Fewest steps m in which |u| <= amax alone can bring (s0, v0) to rest at 0.

    For m steps the end conditions are ``sum u_j = U`` and ``sum c_j u_j = S`` with
    ``c_j = m - j - 1/2``; with ``y_j = u_j + amax`` in ``[0, 2 amax]`` of fixed sum the
    reachable ``sum c_j y_j`` is an interval whose ends fill the largest (smallest) c_j
    first: exact, closed form per m. Returns ``m_max + 1`` when no m <= m_max works.
    """
    if s0 == 0.0 and v0 == 0.0:
        return 0
    for m in range(1, m_max + 1):
        if _box_reachable(s0, v0, m, amax, dt):
            return m
    return m_max + 1


def longest_return_steps(l2: float, vmax: float, amax: float, dt: float) -> int:
    """Most rows :func:`plan_slider` gives a return with no deadline under the rule
    ``"fastest"``, from any state within the limits (``|s| <= l2``, ``|sd| <= vmax``,
    room to brake inside the track).

    The longest continuous return under ``|sd| <= v``, ``|sdd| <= a`` from such a state:
    braking (the speed is at most ``min(v, 2 sqrt(a l2))``, the fastest a mass can go and
    still stop on the track: ``v0^2 / (2 a) <= 2 l2``), then from rest at ``|s| <= l2`` to
    rest at 0 (``l2 / v + v / a`` when the speed limit is reached, ``2 sqrt(l2 / a)``
    otherwise); in rows, plus 4: one per arc of that return (brake, accelerate, coast,
    brake), each of which may end inside a step on the grid; never more than the search's own cap,
    ``ceil(MAX_RETURN_TIME / dt)`` (:func:`_fastest` refuses longer returns).

    Args:
        l2: Track half-length [m].
        vmax: Speed limit [m/s].
        amax: Acceleration limit [m/s^2].
        dt: Time step [s].

    Returns:
        The bound [rows].
    """
    cap = int(math.ceil(MAX_RETURN_TIME / dt))
    v_top = min(vmax, 2.0 * math.sqrt(amax * l2))
    if l2 >= vmax * vmax / amax:
        back = l2 / vmax + vmax / amax
    else:
        back = 2.0 * math.sqrt(l2 / amax)
    rows = (v_top / amax + back) / dt
    if not math.isfinite(rows):
        return cap
    return min(cap, int(math.ceil(rows)) + 4)


def _box_reachable(s0: float, v0: float, m: int, amax: float, dt: float) -> bool:
    """Whether |u| <= amax alone admits a return of m steps (:func:`fastest_steps_bound`)."""
    cap = 2.0 * amax
    Y = -v0 / dt + m * amax
    if Y < -1e-12 * cap or Y > (2 * m * amax) * (1 + 1e-12):
        return False
    Y = min(max(Y, 0.0), 2 * m * amax)
    target = (-s0 - m * dt * v0) / (dt * dt) + amax * m * m / 2.0
    n = min(int(Y // cap), m)
    r = Y - cap * n
    hi = cap * (n * m - n * n / 2.0) + (r * (m - n - 0.5) if n < m else 0.0)
    lo = cap * (n * n / 2.0) + (r * (n + 0.5) if n < m else 0.0)
    slack = 1e-9 * max(1.0, abs(target))
    return lo - slack <= target <= hi + slack


#: Iteration cap of the dual Newton method of the box-constrained return.
NEWTON_ITERATIONS = 40


def _box_newton(s0: float, v0: float, m: int, amax: float, dt: float) -> Optional[List[float]]:
    """Minimum ``sum u^2`` return of m steps under ``|u| <= amax`` alone, by Newton's
    method on its two-variable concave dual (semismooth: piecewise quadratic).

    With ``c_j = dt (m - j - 1/2)`` the end conditions are ``sum u_j = -v0 / dt`` and
    ``sum c_j u_j = -(s0 + m dt v0) / dt``; the minimiser is ``u_j = clip(l1 + l2 c_j)``
    for the multipliers solving them. None when the dual step degenerates (fewer than two
    unclipped entries) or does not converge; the caller then uses daqp.
    """
    c = dt * (m - np.arange(m) - 0.5)
    b1, b2 = -v0 / dt, -(s0 + m * dt * v0) / dt
    # start: the unconstrained minimiser (no clipping)
    n1, n2, n3 = float(m), float(c.sum()), float(c @ c)
    det = n1 * n3 - n2 * n2
    lam1, lam2 = (n3 * b1 - n2 * b2) / det, (n1 * b2 - n2 * b1) / det

    def dual(l1: float, l2_: float) -> float:
        z = l1 + l2_ * c
        az = np.abs(z)
        psi = np.where(az <= amax, 0.5 * z * z, amax * az - 0.5 * amax * amax)
        return l1 * b1 + l2_ * b2 - float(psi.sum())

    scale = max(1.0, abs(b1), abs(b2))
    d_now = dual(lam1, lam2)
    for _ in range(NEWTON_ITERATIONS):
        z = lam1 + lam2 * c
        u = np.clip(z, -amax, amax)
        f1, f2 = float(u.sum()) - b1, float(c @ u) - b2
        if abs(f1) <= 1e-13 * scale and abs(f2) <= 1e-13 * scale:
            return u.tolist()
        free = np.abs(z) < amax
        cf = c[free]
        j11, j12, j22 = float(cf.size), float(cf.sum()), float(cf @ cf)
        det = j11 * j22 - j12 * j12
        if cf.size < 2 or det <= 1e-14 * max(1.0, j11 * j22):
            return None
        d1, d2 = -(j22 * f1 - j12 * f2) / det, -(j11 * f2 - j12 * f1) / det
        step = 1.0
        while step > 1e-4:  # backtracking: the dual must not decrease
            t1, t2 = lam1 + step * d1, lam2 + step * d2
            d_new = dual(t1, t2)
            if d_new >= d_now - 1e-15 * max(1.0, abs(d_now)):
                break
            step *= 0.5
        else:
            return None
        lam1, lam2, d_now = t1, t2, d_new
    return None


def _fastest(
    s0: float, v0: float, l2: float, vmax: float, amax: float, dt: float, m_max: int
) -> List[float]:
    m = fastest_steps_bound(s0, v0, amax, dt, m_max)
    if m == 0:
        return []
    # the speed limit bounds the distance per step: |s_k+1 - s_k| = |sd_k + sd_k+1| dt / 2
    # <= vmax dt on rows k >= 1 and (|v0| + vmax) dt / 2 on the first step
    reach = abs(s0) - 0.5 * (abs(v0) + vmax) * dt
    if reach > 0.0:
        m = max(m, 1 + int(math.ceil(reach / (vmax * dt) * (1.0 - 1e-12))))
    # the bound ignores the row limits: grow m (doubling, then bisection: a feasible
    # return of m steps extends to m + 1 by a hold step) until they hold
    lo, u = m - 1, None
    hi = m
    while hi <= m_max:
        u = _constrained(s0, v0, hi, l2, vmax, amax, dt)
        if u is not None:
            break
        lo, hi = hi, hi + max(1, hi - m + 1)
    if u is None:
        raise InfeasibleLimitsError(
            f"a sliding mass at s = {s0:.6g} m, sd = {v0:.6g} m/s cannot return to rest at "
            f"s = 0 within {MAX_RETURN_TIME:g} s under sdot_max = {vmax:g} m/s, "
            f"sddot_max = {amax:g} m/s^2, track +-{l2:g} m"
        )
    while hi - lo > 1:
        mid = (lo + hi) // 2
        um = _constrained(s0, v0, mid, l2, vmax, amax, dt)
        if um is None:
            lo = mid
        else:
            hi, u = mid, um
    return u


def plan_slider(
    s0: float,
    v0: float,
    horizon: Optional[int],
    l2: float,
    vmax: float,
    amax: float,
    dt: float,
    rule: str = "smooth",
) -> SliderReturn:
    """One slider's return (module docstring).

    Args:
        s0: Position [m] on the first return row.
        v0: Velocity [m/s] on the first return row.
        horizon: Steps from the first return row to the next optimised row (rest must be
            reached on that row at the latest); None: no deadline, and ``"smooth"`` then
            uses ``final_steps`` (see :func:`plan_return`).
        l2: Track half-length [m].
        vmax: Speed limit [m/s].
        amax: Acceleration limit [m/s^2].
        dt: Time step [s].
        rule: ``"smooth"`` or ``"fastest"``.

    Raises:
        InfeasibleLimitsError: No admissible return within :data:`MAX_RETURN_TIME`.
    """
    if s0 == 0.0 and v0 == 0.0:
        return SliderReturn((), True)
    m_max = int(math.ceil(MAX_RETURN_TIME / dt))
    if rule == "smooth" and horizon is not None and horizon >= 2:
        u = _constrained(s0, v0, horizon - 1, l2, vmax, amax, dt)
        if u is not None:
            return SliderReturn(tuple(u), True)
    u = _fastest(s0, v0, l2, vmax, amax, dt, m_max)
    return SliderReturn(tuple(u), horizon is None or len(u) <= horizon)


def plan_return(
    s0: Sequence[float],
    v0: Sequence[float],
    horizon: Optional[int],
    l2: float,
    sdot_max: float,
    sddot_max: float,
    dt: float,
    rule: str = "smooth",
    final_steps: Optional[int] = None,
) -> ReturnPlan:
    """Plan every slider's return to rest at s = 0 from one row.

    Args:
        s0: Slider positions [m] on the first return row (one per slider).
        v0: Slider velocities [m/s] on that row.
        horizon: Steps to the next optimised row, or None after the last one.
        l2: Track half-length [m].
        sdot_max: Speed limit [m/s].
        sddot_max: Acceleration limit [m/s^2].
        dt: Time step [s].
        rule: ``"smooth"`` (default) or ``"fastest"``.
        final_steps: With no deadline (``horizon`` None), the steps the smooth rule
            spreads the return over (at least the fastest return's; the run passes its
            longest time between optimised phases).

    Raises:
        InfeasibleLimitsError: Some slider has no admissible return (extreme limits).
    """
    if len(s0) != len(v0):
        raise ValueError(f"plan_return: {len(s0)} positions but {len(v0)} velocities")
    out = []
    for i in range(len(s0)):
        h = horizon
        if h is None and rule == "smooth" and final_steps:
            # no deadline: spread the return over final_steps (one more row for the hold);
            # plan_slider falls back to the fastest return when that is too short
            p = plan_slider(
                float(s0[i]), float(v0[i]), final_steps + 1, l2, sdot_max, sddot_max, dt, rule
            )
            out.append(SliderReturn(p.u, True))
            continue
        out.append(plan_slider(float(s0[i]), float(v0[i]), h, l2, sdot_max, sddot_max, dt, rule))
    return ReturnPlan(tuple(out), rule)
