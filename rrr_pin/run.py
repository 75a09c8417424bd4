"""The paper's experiment end to end: trajectory -> per-step redundancy resolution -> columns.

:func:`run` is a pure function from a :class:`~rrr_pin.params.Config` to a
:class:`RunResult` (the CSV columns of DESIGN.md's result contract and the summary);
writing files is :mod:`rrr_pin.results`' job.

Phases (paper, section 3): the masses are optimised while the end effector accelerates
(trajectory phases ``ramp`` and ``corner``); on straight cruise they return to s = 0 on a
quintic (``return``) and then stay there (``hold``). The row past the end of the motion
(platform at rest at p1) starts the masses' return as well.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable, Dict, Iterable, List, NamedTuple, Optional

import numpy as np

from .dynamics import Baseline, RRRDynamics
from .errors import ConfigError, KinematicsError, ParallelSingularityError
from .kinematics import inverse_kinematics, platform_det, platform_jacobians, singular_leg
from .params import Config
from .redundancy.qp import QPStepper
from .redundancy.returning import ReturnPlan, plan_return
from .trajectory import from_params

#: Column order of trajectory.csv (DESIGN.md, result contract).
CSV_COLUMNS = (
    ["t", "x", "y", "phi", "xd", "yd", "phid", "xdd", "ydd", "phidd"]
    + [f"theta{i}" for i in (1, 2, 3)] + [f"beta{i}" for i in (1, 2, 3)]
    + [f"s{i}" for i in (1, 2, 3)] + [f"sd{i}" for i in (1, 2, 3)]
    + [f"sdd{i}" for i in (1, 2, 3)] + [f"tau{i}" for i in (1, 2, 3)]
    + [f"taubar{i}" for i in (1, 2, 3)] + [f"f{i}" for i in (1, 2, 3)] + ["phase"]
)
#: Trajectory phases in which the masses are optimised.
OPTIMISED_PHASES = ("ramp", "corner")
#: What a fallback step does, per method (named in summary.json when one happened).
FALLBACK_RULES = {
    "qp": ("a slider outside the room-to-brake set: its acceleration is fixed to the "
           "braking action for that step (the other sliders stay optimised); counted per "
           "slider-step"),
    "slsqp": "the finite-difference limits left no admissible s: the nearest s was taken",
}


class RunResult(NamedTuple):
    """Result of a run.

    Attributes:
        columns: Column name -> array (floats; ``phase`` as str), in :data:`CSV_COLUMNS`.
        summary: The summary.json content.
    """

    columns: Dict[str, np.ndarray]
    summary: Dict[str, Any]


def _stats(tau: np.ndarray, mask: Optional[np.ndarray] = None) -> Dict[str, List[float]]:
    x = tau if mask is None else tau[mask]
    if x.shape[0] == 0:
        return {"peak": [0.0] * 3, "rms": [0.0] * 3}
    return {"peak": [float(v) for v in np.max(np.abs(x), axis=0)],
            "rms": [float(v) for v in np.sqrt(np.mean(x**2, axis=0))]}


def run(config: Config, progress: Optional[Callable[[Iterable, int], Iterable]] = None
        ) -> RunResult:
    """Run the configured trajectory with the configured redundancy resolution.

    Args:
        config: The whole configuration.
        progress: Optional wrapper ``progress(iterable, total)`` (e.g. a progress bar).

    Returns:
        The columns and the summary (``wall_time_s`` covers the trajectory loop only).

    Raises:
        ConfigError: Unknown or uninstalled QP solver, bad trajectory geometry.
        KinematicsError: A pose on the path is unreachable or singular (with its time).
        InfeasibleLimitsError: The slider limits cannot be met.
        SolverError: A QP solve failed (the problem attached).
    """
    red = config.redundancy
    robot = config.robot
    dt = config.trajectory.dt
    traj = from_params(config.trajectory)
    dyn = RRRDynamics(robot)
    if red.method == "qp":
        stepper = QPStepper(dyn, red, robot.l2, dt)
    elif red.method == "slsqp":
        from .redundancy.slsqp import SLSQPStepper

        stepper = SLSQPStepper(dyn, red, robot.l2, dt)
    else:
        raise ConfigError(f"method {red.method!r} is not available in this version",
                          key="redundancy.method")
    samples = traj.sample_grid()
    base = Baseline(robot, red.baseline)
    n = samples.t.shape[0]
    l2, vmax, amax, lam = robot.l2, red.sdot_max, red.sddot_max, red.lambda_

    out = {c: np.zeros(n) for c in CSV_COLUMNS if c != "phase"}
    phase_out = np.empty(n, dtype=object)
    plan: Optional[ReturnPlan] = None
    zero = np.zeros(3)

    steps: Iterable[int] = range(n)
    if progress is not None:
        steps = progress(steps, n)
    optimise_time = 0.0
    prev_det_sign = 0.0
    t_start = time.perf_counter()
    for k in steps:
        t = float(samples.t[k])
        pose, twist, acc = samples.pose[k], samples.twist[k], samples.acc[k]
        tphase = str(samples.phase[k])
        try:
            kin = inverse_kinematics(robot, pose, twist, acc)
        except KinematicsError as e:
            raise e.at_time(t) from e
        # A parallel singularity is a thin set that the time grid can step over: the sign
        # of det(A) (platform Jacobian) flips across it.
        det_sign = math.copysign(1.0, platform_det(robot, pose, kin))
        if k > 0 and det_sign != prev_det_sign:
            raise ParallelSingularityError(
                f"the path crosses a parallel singularity between t = {t - dt:.6g} s and "
                f"t = {t:.6g} s (det of the platform Jacobian changes sign)",
                leg=singular_leg(platform_jacobians(robot, pose, kin)[0]), pose=pose,
                time=t)
        prev_det_sign = det_sign
        taubar = base.torques(pose, twist, acc, kin=kin)
        if tphase in OPTIMISED_PHASES:
            plan = None
            label = tphase
            t_opt = time.perf_counter()
            s, sd, u, tau, f = stepper.optimise(t, pose, twist, acc, kin, taubar)
            optimise_time += time.perf_counter() - t_opt
        else:
            if plan is None:
                t0, s0, v0, a0 = stepper.return_start(t)
                if np.any(s0 != 0.0) or np.any(v0 != 0.0) or np.any(a0 != 0.0):
                    plan = plan_return(t0, s0, v0, a0, l2, vmax, amax, dt)
            if plan is not None and not plan.done(t):
                s, sd, u = plan.evaluate(t)
                label = "return"
                s_next, sd_next, _ = plan.evaluate(t + dt)
            else:
                s, sd, u = zero, zero, zero
                label = "hold"
                s_next, sd_next = zero, zero
            r = dyn.inverse_dynamics(pose, twist, acc, s, sd, u, kin=kin)
            tau, f = r.tau, r.f
            stepper.follow(s, sd, u, s_next, sd_next)
        # record row k
        out["t"][k] = t
        for j, c in enumerate(("x", "y", "phi")):
            out[c][k] = pose[j]
        for j, c in enumerate(("xd", "yd", "phid")):
            out[c][k] = twist[j]
        for j, c in enumerate(("xdd", "ydd", "phidd")):
            out[c][k] = acc[j]
        for i in range(3):
            out[f"theta{i + 1}"][k] = kin.theta[i]
            out[f"beta{i + 1}"][k] = kin.beta[i]
            out[f"s{i + 1}"][k] = s[i]
            out[f"sd{i + 1}"][k] = sd[i]
            out[f"sdd{i + 1}"][k] = u[i]
            out[f"tau{i + 1}"][k] = tau[i]
            out[f"taubar{i + 1}"][k] = taubar[i]
            out[f"f{i + 1}"][k] = f[i]
        phase_out[k] = label
    wall = time.perf_counter() - t_start

    columns: Dict[str, np.ndarray] = dict(out)
    columns["phase"] = phase_out.astype(str)
    tau = np.column_stack([out[f"tau{i}"] for i in (1, 2, 3)])
    taubar = np.column_stack([out[f"taubar{i}"] for i in (1, 2, 3)])
    opt_mask = np.isin(columns["phase"], OPTIMISED_PHASES)
    st_tau, st_bar = _stats(tau), _stats(taubar)
    so_tau, so_bar = _stats(tau, opt_mask), _stats(taubar, opt_mask)
    phases, counts = np.unique(columns["phase"], return_counts=True)
    summary: Dict[str, Any] = {
        "parameters": config.to_dict(),
        "lambda": lam,
        "baseline": red.baseline,
        "method": red.method,
        "solver": red.solver if red.method == "qp" else "scipy-slsqp",
        "steps": int(n),
        "dt": dt,
        "duration_s": float(traj.duration),
        "peak_tau": st_tau["peak"],
        "rms_tau": st_tau["rms"],
        "peak_taubar": st_bar["peak"],
        "rms_taubar": st_bar["rms"],
        "optimised_phases": {
            "steps": int(opt_mask.sum()),
            "peak_tau": so_tau["peak"], "rms_tau": so_tau["rms"],
            "peak_taubar": so_bar["peak"], "rms_taubar": so_bar["rms"],
        },
        "phase_steps": {str(p): int(c) for p, c in zip(phases, counts)},
        "limit_active": dict(stepper.stats.active),
        "limit_active_fraction": stepper.stats.active_fraction(),
        "objective": stepper.stats.objective,
        "solver_failures": stepper.stats.failures,
        "fallbacks": stepper.stats.fallbacks,
        "wall_time_s": wall,
        "optimise_time_s": optimise_time,
    }
    if stepper.stats.fallbacks:
        summary["fallback_rule"] = FALLBACK_RULES[red.method]
    return RunResult(columns, summary)
