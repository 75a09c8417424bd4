"""The closed-loop simulation of ``rrr-pin track``: the references of each robot at the RK4
stage times (:class:`Reference`) and the RK4 integration under the saturated controller
(:func:`simulate_tracking`, its record :class:`TrackingResult`).
"""

from __future__ import annotations

import math
import time
from typing import List, NamedTuple

import numpy as np

from .errors import SolverError
from .simulation import NUDGE, PlannedMotion, Schedule
from .tracking_params import SAT_TOL, TrackingParams, check_gains
from .tracking_plant import BaselineRobot, Plant

__all__ = [
    "Reference",
    "TrackingResult",
    "simulate_tracking",
]


class Reference(NamedTuple):
    """What one robot must do, at the RK4 stage times of a schedule.

    Attributes:
        x0, xd0: Planned initial minimal coordinates and rates (nv,).
        q_b, qd_b: Planned actuated coordinates and rates at the substep boundaries
            (M + 1, n_act) [rad, m, rad/s, m/s].
        q_m, qd_m: The same at the substep midpoints (M, n_act).
        u_start, u_mid, u_end: Feedforward efforts (M, n_act) at each substep's start
            (right limit), midpoint and end (left limit) [N m, N].
        u_last: Feedforward at the last row (its own efforts: the motion after the
            plan's end) (n_act,) [N m, N].
    """

    x0: np.ndarray
    xd0: np.ndarray
    q_b: np.ndarray
    qd_b: np.ndarray
    q_m: np.ndarray
    qd_m: np.ndarray
    u_start: np.ndarray
    u_mid: np.ndarray
    u_end: np.ndarray
    u_last: np.ndarray


def _stage_times(plan: PlannedMotion, sched: Schedule):
    """The three input-evaluation times of every substep, as :func:`build_schedule` takes
    them: the ends of a piece of a step (a row time or a trajectory breakpoint) are
    evaluated ``NUDGE * dt`` inside it (one-sided limits)."""
    t = sched.t
    nudge = NUDGE * plan.dt
    m = sched.row.shape[0]
    cuts = set(float(v) for v in plan.t)
    for k in range(plan.n_rows - 1):
        cuts.update(float(v) for v in plan.breakpoints(k))
    start = np.array([t[j] + nudge if float(t[j]) in cuts else t[j] for j in range(m)])
    end = np.array([t[j + 1] - nudge if float(t[j + 1]) in cuts else t[j + 1] for j in range(m)])
    return start, 0.5 * (t[:-1] + t[1:]), end


def _references(
    plan: PlannedMotion, sched: Schedule, plant_m: Plant, plant_b: Plant, baseline: BaselineRobot
):
    """References of the redundant robot and of the baseline on ``sched`` (each robot's
    tree state of the planned task motion: the plan's sliders, the baseline's at 0)."""
    fd_m, fd_b = plant_m.fd, plant_b.fd
    m = sched.row.shape[0]
    srow = np.concatenate([sched.row, [plan.n_rows - 2]])
    mids = 0.5 * (sched.t[:-1] + sched.t[1:])
    zero = np.zeros(baseline.n_int)
    tree_m, tree_b = plan.replay, baseline.tree

    def planned(k: int, tt: float, pose, twist, acc):
        q, v, _ = tree_m.state(pose, twist, acc, *plan.sliders(k, tt))
        x, xd = fd_m.from_tree(q, v)
        qb, vb, _ = tree_b.state(pose, twist, acc, zero, zero, zero)
        xb, xdb = fd_b.from_tree(qb, vb)
        return x, xd, xb, xdb

    pb = plan.task_samples(sched.t)
    pm = plan.task_samples(mids)
    nm, nb = plant_m.n_act, plant_b.n_act
    qb_m, qdb_m = np.empty((m + 1, nm)), np.empty((m + 1, nm))
    qb_b, qdb_b = np.empty((m + 1, nb)), np.empty((m + 1, nb))
    qm_m, qdm_m = np.empty((m, nm)), np.empty((m, nm))
    qm_b, qdm_b = np.empty((m, nb)), np.empty((m, nb))
    x0 = None
    for j in range(m + 1):
        x, xd, xb, xdb = planned(int(srow[j]), float(sched.t[j]), pb[0][j], pb[1][j], pb[2][j])
        if j == 0:
            x0 = (x, xd, xb, xdb)
        qb_m[j], qdb_m[j] = x[plant_m.act], xd[plant_m.act]
        qb_b[j], qdb_b[j] = xb[plant_b.act], xdb[plant_b.act]
    for j in range(m):
        x, xd, xb, xdb = planned(int(sched.row[j]), float(mids[j]), pm[0][j], pm[1][j], pm[2][j])
        qm_m[j], qdm_m[j] = x[plant_m.act], xd[plant_m.act]
        qm_b[j], qdm_b[j] = xb[plant_b.act], xdb[plant_b.act]
    # baseline feedforward: its own inverse dynamics at the stage times of build_schedule
    ts, tm, te = _stage_times(plan, sched)
    ub = [baseline.torques_many(*plan.task_samples(times)) for times in (ts, tm, te)]
    assert x0 is not None
    k = plan.n_rows - 1
    ref_m = Reference(
        x0[0],
        x0[1],
        qb_m,
        qdb_m,
        qm_m,
        qdm_m,
        sched.u_start,
        sched.u_mid,
        sched.u_end,
        plan.row_efforts()[k],
    )
    ref_b = Reference(
        x0[2],
        x0[3],
        qb_b,
        qdb_b,
        qm_b,
        qdm_b,
        ub[0],
        ub[1],
        ub[2],
        baseline.torques(plan.pose[k], plan.twist[k], plan.acc[k]),
    )
    return ref_m, ref_b


class TrackingResult(NamedTuple):
    """One robot's closed-loop simulation.

    Attributes:
        robot: ``"with_masses"`` or ``"baseline"``.
        t: Substep boundaries (M + 1,) [s].
        pose: Simulated task pose (M + 1, task) [m, rad] (the 3-RRR's platform (x, y,
            phi), the five-bar's end point (x, y)).
        s: Simulated slider positions (M + 1, internal) [m] (zeros for a locked
            baseline).
        row_index: Index into ``t`` of every run row (N,).
        u_cmd: Commanded efforts at the rows (N, n_act) [N m, N].
        u: Applied efforts at the rows (N, n_act).
        stage_saturated: Whether some base torque was clipped at any RK4 stage of each
            substep (M,).
        work: Work of the applied efforts since t[0] (M + 1,) [J].
        kinetic_energy: Kinetic energy (M + 1,) [J].
        constraint_violation: Largest closure gap before projection (M + 1,) [m].
        peak_feedforward: max |u_ff| over every RK4 stage time (n_act,) [N m, N]: the
            plan's continuous-time peak (it can exceed the row peak where the platform
            acceleration jumps inside a step).
        wall_time_s: Integration wall time [s].
        n_base: Base actuators: the first ``n_base`` columns of ``u_cmd`` and ``u`` are
            the base torques, the rest slider forces.
    """

    robot: str
    t: np.ndarray
    pose: np.ndarray
    s: np.ndarray
    row_index: np.ndarray
    u_cmd: np.ndarray
    u: np.ndarray
    stage_saturated: np.ndarray
    work: np.ndarray
    kinetic_energy: np.ndarray
    constraint_violation: np.ndarray
    peak_feedforward: np.ndarray
    wall_time_s: float
    n_base: int = 3


def simulate_tracking(
    plant: Plant, ref: Reference, sched: Schedule, params: TrackingParams, robot: str
) -> TrackingResult:
    """Integrate one robot under the saturated controller (RK4 on ``sched``, projection
    onto the closures at every row time).

    Args:
        plant: The robot.
        ref: Its references on ``sched``.
        sched: The substeps (:func:`~rrr_pin.simulation.build_schedule`).
        params: Gains and limits.
        robot: Label of the result.
    """
    check_gains(params, h=float(np.max(np.diff(sched.t))))
    t_start = time.perf_counter()
    fd = plant.fd
    act = plant.act
    n_act, n_base = plant.n_act, plant.n_base
    limit = np.full(n_act, float(params.tau_max))
    if n_act > n_base:
        limit[n_base:] = math.inf if params.f_max is None else float(params.f_max)
    kp, kd = float(params.kp), float(params.kd)
    sat_level = float(params.tau_max) * (1.0 - SAT_TOL)
    n = sched.t.shape[0]
    x, xd = plant.project(ref.x0, ref.xd0)
    X = np.empty((n, fd.nv))
    XD = np.empty((n, fd.nv))
    work, ke, viol = np.zeros(n), np.empty(n), np.empty(n)
    X[0], XD[0] = x, xd
    ke[0], viol[0] = fd.kinetic_energy(x, xd), fd.closure_violation(x)
    rows = [0]
    row_cmd: List[np.ndarray] = []
    row_u: List[np.ndarray] = []
    stage_sat = np.zeros(n - 1, bool)
    row_start = True
    W = 0.0

    def f(x_, xd_, u_ff, q_ref, qd_ref):
        xdd, u_cmd, u = plant.accelerations(
            x_, xd_, u_ff, q_ref - x_[act], qd_ref - xd_[act], kp, kd, limit
        )
        return xdd, float(u @ xd_[act]), u_cmd, u

    for j in range(n - 1):
        h = float(sched.t[j + 1] - sched.t[j])
        qb0, qdb0 = ref.q_b[j], ref.qd_b[j]
        qm, qdm = ref.q_m[j], ref.qd_m[j]
        qb1, qdb1 = ref.q_b[j + 1], ref.qd_b[j + 1]
        a1, p1, c1, u1 = f(x, xd, ref.u_start[j], qb0, qdb0)
        if row_start:
            row_cmd.append(c1)
            row_u.append(u1)
        x2, v2 = x + 0.5 * h * xd, xd + 0.5 * h * a1
        a2, p2, c2, _ = f(x2, v2, ref.u_mid[j], qm, qdm)
        x3, v3 = x + 0.5 * h * v2, xd + 0.5 * h * a2
        a3, p3, c3, _ = f(x3, v3, ref.u_mid[j], qm, qdm)
        x4, v4 = x + h * v3, xd + h * a3
        a4, p4, c4, _ = f(x4, v4, ref.u_end[j], qb1, qdb1)
        stage_sat[j] = max(np.max(np.abs(c[:n_base])) for c in (c1, c2, c3, c4)) >= sat_level
        x = x + h / 6.0 * (xd + 2.0 * v2 + 2.0 * v3 + v4)
        xd = xd + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        W += h / 6.0 * (p1 + 2.0 * p2 + 2.0 * p3 + p4)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(xd))):
            raise SolverError(
                f"the closed-loop simulation of {robot} diverged (non-finite state at "
                f"t = {float(sched.t[j + 1]):.6g} s)"
            )
        viol[j + 1] = fd.closure_violation(x)
        row_start = bool(sched.row_end[j])
        if row_start:
            x, xd = plant.project(x, xd)
            rows.append(j + 1)
        X[j + 1], XD[j + 1], work[j + 1] = x, xd, W
        ke[j + 1] = fd.kinetic_energy(x, xd)
    # the last row: the controller at the final state, with the last row's own efforts
    _, _, c_end, u_end = f(x, xd, ref.u_last, ref.q_b[-1], ref.qd_b[-1])
    row_cmd.append(c_end)
    row_u.append(u_end)
    return TrackingResult(
        robot,
        sched.t,
        np.array([fd.task(x_) for x_ in X]),
        X[:, fd.sliders].copy(),
        np.asarray(rows, int),
        np.array(row_cmd),
        np.array(row_u),
        stage_sat,
        work,
        ke,
        viol,
        np.max(
            np.abs(np.concatenate([ref.u_start, ref.u_mid, ref.u_end, ref.u_last[None]])), axis=0
        ),
        time.perf_counter() - t_start,
        n_base,
    )
