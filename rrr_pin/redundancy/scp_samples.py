"""The path and the sliders' plan on the global method's grid (:mod:`rrr_pin.redundancy.scp`):
the platform's motion (:class:`PlatformMotion`, with the samples inside the steps at the
trajectory's breakpoints), the plan (:class:`SliderPlan`, integrated exactly from its
accelerations), the efforts and their derivatives along it (:class:`PathLinearisation`,
from the dynamics or the effort polynomials), and every effort sample the objective counts
with its linear model in its row's state (:class:`_Samples`) and its target
(:func:`_compute_targets`)."""

from __future__ import annotations

from typing import Any, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from ..signals import interrupts_deferred
from .scp_model import PathPolynomials, path_polynomials
from .scp_settings import GlobalSettings

__all__ = [
    "PathLinearisation",
    "PlatformMotion",
    "SliderPlan",
    "StepSamples",
    "breakpoint_samples",
    "effort_maps",
    "efforts_before_rows",
    "integrate_plan",
    "linearise_path",
    "linearise_poly",
    "sample_polynomials",
    "sample_weights",
    "step_sample_efforts",
    "step_sample_states",
]


class PlatformMotion(NamedTuple):
    """The task motion on the time grid, with what the optimisation needs of it (the
    3-RRR's platform, or any mechanism's task; ns sliders, one per effort).

    Attributes:
        pose: (n, task) poses [m, rad].
        twist: (n, task) velocities.
        acc: (n, task) accelerations.
        kin: Inverse kinematics per row, for a model's per-row linearisation
            (:func:`linearise_path`); empty: that model recomputes them.
        taubar: (n, ns) baseline torques [N m].
        extra: The samples inside the steps that ``peak`` also bounds (None: none).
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
    """Slider motion on the grid: (n, ns) arrays of s [m], sd [m/s], u = sdd [m/s^2]."""

    s: np.ndarray
    sd: np.ndarray
    u: np.ndarray


class PathLinearisation(NamedTuple):
    """Efforts along the grid and their derivatives in each row's (s, sd, u).

    Attributes:
        tau: (n, ns) base torques [N m].
        f: (n, ns) slider forces [N].
        dtau: (n, ns, 3 ns) d tau_k / d(s_k, sd_k, u_k).
        df: (n, ns, 3 ns) d f_k / d(s_k, sd_k, u_k).
        tau_before: (n - 1, ns) torques just before rows 1..n-1 [N m] (row k's state with
            row k-1's acceleration, :func:`efforts_before_rows`; None: not computed).
        f_before: (n - 1, ns) slider forces just before rows 1..n-1 [N].
    """

    tau: np.ndarray
    f: np.ndarray
    dtau: np.ndarray
    df: np.ndarray
    tau_before: Optional[np.ndarray] = None
    f_before: Optional[np.ndarray] = None


def integrate_plan(u: np.ndarray, dt: float) -> SliderPlan:
    """Exact rows (s, sd) of piecewise-constant accelerations ``u`` (n, ns) from rest at 0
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
        dynamics.effort_map(motion.pose[k], motion.twist[k], motion.acc[k], kin=_row_kin(motion, k))
        for k in range(motion.pose.shape[0])
    ]


def _row_kin(motion: PlatformMotion, k: int) -> Any:
    """Row ``k``'s inverse kinematics if the motion carries them, else None (recomputed)."""
    return motion.kin[k] if len(motion.kin) else None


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
    n, ns = plan.s.shape
    n_act = motion.taubar.shape[1]
    tau, f = np.empty((n, n_act)), np.empty((n, ns))
    dtau, df = np.empty((n, n_act, 3 * ns)), np.empty((n, ns, 3 * ns))
    lin = dynamics.linearise
    for k in range(n):
        r = lin(
            motion.pose[k],
            motion.twist[k],
            motion.acc[k],
            plan.s[k],
            plan.sd[k],
            plan.u[k],
            kin=_row_kin(motion, k),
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
        tau, f: (n, ns) efforts at the rows [N m], [N].
        dtau, df: (n, ns, 3 ns) their derivatives in (s_k, sd_k, u_k).
        u: (n, ns) accelerations [m/s^2].

    Returns:
        ``(tau_before, f_before)``, each (n - 1, ns).
    """
    ns = u.shape[1]
    i = np.arange(ns)
    du = u[:-1] - u[1:]
    return (
        tau[1:] + dtau[1:, i, 2 * ns + i] * du,
        f[1:] + df[1:, i, 2 * ns + i] * du,
    )


def linearise_poly(poly: PathPolynomials, plan: SliderPlan) -> PathLinearisation:
    """Efforts and first derivatives at every row of the plan, and the efforts just
    before the rows, from the effort polynomials (all rows at once; same result as
    :func:`linearise_path`)."""
    from ._compiled import linearise_rows

    n, ns = plan.s.shape
    tau, f = np.empty((n, ns)), np.empty((n, ns))
    dtau, df = np.empty((n, ns, 3 * ns)), np.empty((n, ns, 3 * ns))
    tau_before, f_before = np.empty((max(n - 1, 0), ns)), np.empty((max(n - 1, 0), ns))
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
    """The sliders' (s, sd, sdd), each (m, ns), at :class:`StepSamples`, on their step's
    law: s = s_k + o sd_k + o^2/2 u_k, sd = sd_k + o u_k, sdd = u_k."""
    from ._compiled import step_states

    m, ns = samples.step.shape[0], plan.s.shape[1]
    s_, sd_, u_ = np.empty((m, ns)), np.empty((m, ns)), np.empty((m, ns))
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
    """The efforts (tau, f), each (m, ns), at :class:`StepSamples` with the sliders on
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
        dynamics: The robot: a :class:`~rrr_pin.mechanism.Mechanism` that gives effort
            polynomials, or the 3-RRR's :class:`~rrr_pin.dynamics.RRRDynamics`
            (:func:`~rrr_pin.redundancy.scp_model.path_polynomials`).
        trajectory: The task trajectory (``breakpoints``, ``sample_many``; its poses
            have the mechanism's task coordinates).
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


def _chain(d: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Derivatives (m, ns, 3 ns) in the sliders' state (s, sd, sdd) at ``offset`` [s] into
    a step as derivatives in the state of the step's row (s_k, sd_k, u_k)."""
    ns = d.shape[1]
    tau = offset[:, None, None]
    out = d.copy()
    ds, dsd = d[:, :, 0:ns], d[:, :, ns : 2 * ns]
    out[:, :, ns : 2 * ns] += tau * ds
    out[:, :, 2 * ns : 3 * ns] += 0.5 * tau * tau * ds + tau * dsd
    return out


class _Samples(NamedTuple):
    """Every effort the objective counts, linearised around the plan: rows 0..n-1, the
    values just before rows 1..n-1, then :attr:`PlatformMotion.extra`. Sample j depends
    on its step's row state x = (s, sd, u) only: ``tau_j ~ c_tau_j + J_tau_j x_step_j``.

    Attributes:
        step: (M,) row whose state the sample depends on.
        offset: (M,) time after that row [s].
        weight: (M,) weight in the sums (0 for the extra samples).
        tau, f: (M, ns) efforts at the plan.
        J_tau, J_f: (M, ns, 3 ns) their derivatives in (s_step, sd_step, u_step).
        c_tau, c_f: (M, ns) constants of the linear model. (``J_f`` and ``c_f`` are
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


def _compute_samples(
    settings: GlobalSettings, motion: PlatformMotion, plan: SliderPlan, lin: PathLinearisation
) -> _Samples:
    """The :class:`_Samples` of ``plan`` with efforts ``lin`` (computed; a plan's
    :class:`~rrr_pin.redundancy.scp_workspace.ScpWorkspace` keeps the last iterate's)."""
    from ._compiled import row_samples

    n, ns = plan.s.shape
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
    tau, f = np.empty((M, ns)), np.empty((M, ns))
    tau[:n], tau[n:nr] = lin.tau, tb
    f[:n], f[n:nr] = lin.f, fb
    J_tau, c_tau = np.empty((M, ns, 3 * ns)), np.empty((M, ns))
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
        x = np.concatenate([plan.s, plan.sd, plan.u], axis=1)  # (n, 3 ns)
        c_f = f - _sample_products(J_f, x, step)
    else:  # (read-only zeros: nothing uses them)
        J_f = np.broadcast_to(0.0, J_tau.shape)
        c_f = np.broadcast_to(0.0, tau.shape)
    return _Samples(step, offset, weight, tau, f, J_tau, J_f, c_tau, c_f)


def _compute_targets(
    settings: GlobalSettings, motion: PlatformMotion, shape: Tuple[int, ...]
) -> np.ndarray:
    """Target torque of every sample (``shape``: the samples' (M, ns)): ``lambda taubar``
    for ``tracking`` (a row's, and the next row's for the value just before it: the
    platform's state is continuous there), else 0; 0 for the extra samples (no weight in
    the sums). Read-only: the same for every iterate of a run (a plan's
    :class:`~rrr_pin.redundancy.scp_workspace.ScpWorkspace` keeps it)."""
    out = np.zeros(shape)
    if settings.objective == "tracking":
        n = motion.taubar.shape[0]
        out[: 2 * n - 1] = settings.lambda_ * _stack_samples(motion.taubar, None)
    out.flags.writeable = False
    return out


def _sample_products(J: np.ndarray, x: np.ndarray, step: np.ndarray) -> np.ndarray:
    """(M, ns): ``J[m] @ x[step[m]]`` for derivatives J (M, ns, 3 ns) and rows' states x
    (n, 3 ns)
    (compiled: :func:`rrr_pin.redundancy._compiled.sample_products`)."""
    from ._compiled import sample_products

    out = np.empty(J.shape[:2])
    with interrupts_deferred():
        sample_products(
            np.ascontiguousarray(J), np.ascontiguousarray(x), np.ascontiguousarray(step), out
        )
    return out


def sample_polynomials(poly: PathPolynomials, motion: PlatformMotion) -> PathPolynomials:
    """The effort polynomials of every sample the objective counts, in the samples'
    order: the rows', the next rows' (the values just before them) and those of
    :attr:`PlatformMotion.extra`."""
    parts = [poly, PathPolynomials(*(a[1:] for a in poly))]
    if motion.extra is not None and motion.extra.step.size:
        parts.append(motion.extra.poly)
    return PathPolynomials(*(np.concatenate(arrays) for arrays in zip(*parts, strict=True)))
