"""The global method's convex subproblem as a structured QP (:mod:`rrr_pin.redundancy.scp`):
its index structure (:class:`_Layout`, with the fixed CSC patterns of its matrices, one
per grid), :func:`build_problem` (the sparse matrices built on demand, the stage form for
the structured solver, :class:`StagedProblem`), the current plan as its variables, and
the way back: the clean-up of a solution into a plan that keeps the limits exactly
(:func:`_plan_from_solution`), and the limits' check (:func:`violations`)."""

from __future__ import annotations

import functools
from typing import Any, Callable, Dict, Optional, Tuple

import numpy as np
import qpsolvers
import scipy.sparse as sp

from ..signals import interrupts_deferred
from .scp_objectives import (
    Curvature,
    _positive,
    _sample_objective,
    _weights,
    problem_scale,
)
from .scp_samples import (
    PathLinearisation,
    PlatformMotion,
    SliderPlan,
    integrate_plan,
)
from .scp_settings import GlobalSettings
from .scp_workspace import ScpWorkspace, _samples, _targets

__all__ = [
    "StagedProblem",
    "build_problem",
    "iterate_variables",
    "violations",
]

#: Regularisation of the accelerations' block, relative to max b^2 (b = d tau / d sdd):
#: keeps the subproblem strictly convex in u where some b_k vanishes; its share of the
#: objective is ~1e-12 (b u / (tau - target))^2, far below the stopping tolerance.
REGULARISATION_REL = 1e-12


#: Relative tightening of the speed and position bounds in the QP, larger than the solvers'
#: feasibility error (PIQP, Clarabel ~1e-12; OSQP / ProxQP ~1e-8 at the options below), so that
#: the re-integrated plan keeps the true limits.
LIMIT_MARGIN = 1e-7


class _Layout:
    """Index structure of the sparse QP, fixed for a given grid (values change per
    iteration).

    Variables z = [x_0, ..., x_{n-1}, t] with x_k = (s_k, sd_k, u_k) at 9k..9k+8 and the
    epigraph variable t (peak objective only) at 9n. (Per-row copies of t tied by
    t_{k+1} = t_k make the KKT matrix banded, but PIQP then takes 6x longer per
    iteration on the paper run: measured 13 vs 2 ms.)

    Every effort sample depends on the state of one row (:class:`_Samples`: the value
    just before row k+1 through row k's law), so P is block diagonal (one (3 ns)x(3 ns)
    block per row for ns sliders, the sum of its samples' terms) and each peak row has
    3 ns + 1 entries.

    The sparse matrices' structures (:attr:`A`, :attr:`P_pattern`, :attr:`G_pattern`)
    are built on first use and kept by the layout: the structured solver reads the stage
    form and never asks for them, so a plan with it does not build them (a few ms on the
    paper run's 679 rows, ~60 ms on the 8,696-row path's ``peak``).
    """

    def __init__(
        self,
        n: int,
        dt: float,
        terminal: str,
        peak: bool,
        steps: np.ndarray,
        sliders: int = 3,
    ):
        self.n, self.peak = n, peak
        self.dt, self.rest = dt, terminal == "rest"
        self.steps = steps
        self.sliders = ns = sliders
        w = 3 * ns
        self.nz = w * n + (1 if peak else 0)
        self.x_index = w * np.arange(n)[:, None] + np.arange(w)[None, :]  # (n, 3 ns)
        # the equalities: integration between rows (2 per slider and step), start, end
        self.b = np.zeros(2 * ns * (n - 1) + 2 * ns + (w if self.rest else 0))
        if peak:
            self.t_index = w * n

    @functools.cached_property
    def A(self) -> sp.csc_matrix:
        """Equalities A z = 0: integration between rows, start, end."""
        n, dt, ns = self.n, self.dt, self.sliders
        w = 3 * ns
        k = np.arange(n - 1)
        a, b = (w * k)[:, None], (w * (k + 1))[:, None]
        i = np.arange(ns)[None, :]
        me = ns * (n - 1)
        r_s = (2 * (ns * k[:, None] + i)).ravel()  # s_{k+1} - s_k - dt sd_k - dt^2/2 u_k
        r_v = r_s + 1  # sd_{k+1} - sd_k - dt u_k
        rows = [np.repeat(r_s, 4), np.repeat(r_v, 3)]
        cols = [
            np.stack([b + i, a + i, a + ns + i, a + 2 * ns + i], axis=-1).ravel(),
            np.stack([b + ns + i, a + ns + i, a + 2 * ns + i], axis=-1).ravel(),
        ]
        vals = [np.tile([1.0, -1.0, -dt, -0.5 * dt * dt], me), np.tile([1.0, -1.0, -dt], me)]
        r = 2 * me
        fixed = list(range(2 * ns))  # s_0, sd_0
        if self.rest:
            fixed += [w * (n - 1) + j for j in range(w)]
        rows.append(r + np.arange(len(fixed)))
        cols.append(np.array(fixed))
        vals.append(np.ones(len(fixed)))
        r += len(fixed)
        return sp.csc_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(r, self.nz)
        )

    @functools.cached_property
    def P_pattern(self) -> _CscPattern:
        """Block-diagonal (3 ns)x(3 ns) pattern of P (row-major within each block)."""
        n, w = self.n, 3 * self.sliders
        kk = np.arange(n)[:, None, None]
        ii = np.arange(w)[None, :, None]
        jj = np.arange(w)[None, None, :]
        P_rows = np.broadcast_to(w * kk + ii, (n, w, w)).ravel()
        P_cols = np.broadcast_to(w * kk + jj, (n, w, w)).ravel()
        return _CscPattern(P_rows, P_cols, (self.nz, self.nz))

    @functools.cached_property
    def G_pattern(self) -> _CscPattern:
        """Pattern of the epigraph rows (``peak`` only): rows 2 (ns j + i) and
        2 (ns j + i) + 1 are +-(dtau_ji . x_step_j) - t <= -+c_ji."""
        m, ns = self.steps.shape[0], self.sliders
        w = 3 * ns
        base = np.repeat(self.x_index[self.steps], ns, axis=0)  # (ns m, 3 ns)
        tcol = np.full(ns * m, self.t_index)
        G_rows = np.concatenate(
            [
                np.repeat(2 * np.arange(ns * m), w),
                np.repeat(2 * np.arange(ns * m) + 1, w),
                2 * np.arange(ns * m),
                2 * np.arange(ns * m) + 1,
            ]
        )
        G_cols = np.concatenate([base.ravel(), base.ravel(), tcol, tcol])
        return _CscPattern(G_rows, G_cols, (2 * ns * m, self.nz))


def _layout(settings: GlobalSettings, motion: PlatformMotion, n: int) -> _Layout:
    """The :class:`_Layout` of a grid and its samples. :func:`~rrr_pin.redundancy.scp.optimise`
    builds one per plan and hands it to every subproblem (its arrays are only read;
    building one takes a few ms on the paper run's 679 rows)."""
    k = np.arange(n, dtype=np.int64)
    parts = [k, k[:-1]]
    if motion.extra is not None:
        parts.append(np.asarray(motion.extra.step, dtype=np.int64))
    steps = np.concatenate(parts)
    return _Layout(
        n,
        settings.dt,
        settings.terminal,
        settings.objective == "peak",
        steps,
        int(motion.taubar.shape[1]),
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
    workspace: Optional[ScpWorkspace] = None,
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
        tau_shift: ``peak`` only: (M, ns) added to the torque samples' linear models
            in the epigraph rows (a second-order correction, :func:`_corrected_trial`)
            [N m].
        workspace: The plan's :class:`~rrr_pin.redundancy.scp_workspace.ScpWorkspace`,
            if any.

    Returns:
        The QP in z (see :class:`_Layout`). Its objective is the model divided by the
        objective at ``plan`` (:func:`problem_scale`), so that the subproblem is
        normalised whatever the path's length and torque scale.
    """
    from ._compiled import stage_blocks, weighted_normal_rows

    n = plan.s.shape[0]
    peak = settings.objective == "peak"
    lay = _layout(settings, motion, n) if layout is None else layout
    smp = _samples(settings, motion, plan, lin, workspace)
    w_tau, w_f = _weights(settings, n)
    target = _targets(settings, motion, smp, workspace)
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
    ns = lin.tau.shape[1]
    nw = 3 * ns
    j3 = np.arange(ns)
    bscale = float(np.max(np.abs(lin.dtau[:, j3, 2 * ns + j3]))) ** 2
    reg = REGULARISATION_REL * w_tau * max(bscale, 1e-300)
    Hc = np.zeros((0, ns, 3, 3)) if curv is None else np.ascontiguousarray(curv.convex)
    H, g = np.zeros((n, nw, nw)), np.zeros((n, nw))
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
    q = np.zeros(lay.nz)
    q[lay.x_index] = q_st
    # Bounds: limits, trust region on s.
    l2, v, a_ = settings.l2, settings.sdot_max, settings.sddot_max
    from ._compiled import stage_bounds

    lb = np.empty((n, nw))
    ub = np.empty((n, nw))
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
    lb_z, ub_z = np.zeros(lay.nz), np.full(lay.nz, np.inf)  # t >= 0 for peak
    lb_z[lay.x_index], ub_z[lay.x_index] = lb, ub
    if peak:
        q[lay.t_index] = 1.0
        # in the subproblem's units: t' = scale t (1 at the iterate), rows times scale;
        # the stage form's rows 2r and 2r + 1 are the two sides of torque sample r
        # (compiled: one pass instead of NumPy's eight, 0.6 -> 0.1 ms on the paper run)
        from ._compiled import epigraph_rows

        m = J.shape[0]
        mr = 2 * ns * m  # (two rows per sample and torque)
        g_st, g_row, h = np.empty((mr, nw)), np.empty(mr, np.int64), np.empty(mr)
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

        def G_ineq() -> sp.csc_matrix:  # (built on demand: StagedProblem)
            ones = -np.ones(ns * m)
            return lay.G_pattern.fill(
                np.concatenate([g_st[0::2].ravel(), g_st[1::2].ravel(), ones, ones])
            )

        c_st, h_st = -np.ones(mr), h
    else:
        g_st, g_row = np.zeros((0, nw)), np.zeros(0, np.int64)
        c_st, h_st = np.zeros(0), np.zeros(0)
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
    # (copies: the layout is shared by every subproblem of the plan, :func:`_layout`, and
    # the solver interfaces need writeable arrays)
    return StagedProblem(
        lambda: lay.P_pattern.fill(Q_st.ravel()),
        q,
        G_ineq,
        h,
        lambda: lay.A.copy(),
        lay.b.copy(),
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


def iterate_variables(
    settings: GlobalSettings,
    plan: SliderPlan,
    lin: PathLinearisation,
    motion: PlatformMotion,
    objective: Optional[float] = None,
    workspace: Optional[ScpWorkspace] = None,
) -> np.ndarray:
    """The current plan as the subproblem's variables z (with ``t' = scale max |tau|``
    over every sample for ``peak``, :func:`problem_scale`; ``objective`` and
    ``workspace`` as there): a feasible point of every subproblem built around it."""
    z = np.concatenate([plan.s, plan.sd, plan.u], axis=1).ravel()
    if settings.objective == "peak":
        scale = problem_scale(settings, lin, motion, plan, objective, workspace)
        smp = _samples(settings, motion, plan, lin, workspace)
        z = np.append(z, scale * float(np.max(np.abs(smp.tau))))
    return z


def _plan_from_solution(z: np.ndarray, n: int, settings: GlobalSettings) -> SliderPlan:
    """The clean-up of the module docstring: clip, correct the end state, re-integrate."""
    from ._compiled import clean_up

    ns = z.shape[0] // (3 * n)  # (3 ns n variables, and peak's t)
    s, sd, u = np.empty((n, ns)), np.empty((n, ns)), np.empty((n, ns))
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
