"""The paper's experiment end to end: trajectory -> redundancy resolution -> columns.

:func:`run` is a pure function from a :class:`~rrr_pin.params.Config` to a
:class:`RunResult` (the CSV columns and the summary of docs/results.md); writing
files is :mod:`rrr_pin.results`' job.

Motion law (every method, every row): the slider acceleration ``sdd_k`` of row k is held
over ``[t_k, t_k+1]``, so ``s_k+1 = s_k + sd_k dt + sdd_k dt^2 / 2`` and
``sd_k+1 = sd_k + sdd_k dt``; the run integrates the rows in exactly this arithmetic.

Rows: ``t_k = k dt`` from 0. The platform motion ends at T (the row at the first
``t_k >= T`` shows it at rest at the end point); rows then go on at dt, platform at rest,
until the masses are at rest at s = 0: the last row has s = sd = sdd = 0 (phase
``hold``). A run has at most :data:`~rrr_pin.params.MAX_ROWS` rows, those after the
motion included (:func:`rows_bound`, checked before any row is computed).

Methods: a planner (:mod:`rrr_pin.redundancy.planner`, registered by name in
:data:`rrr_pin.redundancy.planners.PLANNERS`) plans the sliders on the rows; the per-step
ones (``qp``, ``slsqp``; paper, section 3: :mod:`rrr_pin.redundancy.per_step`) optimise
the rows of the phases ``ramp`` and ``corner`` and return the masses to rest at s = 0 on
the other rows (phases ``return`` then ``hold``, rule ``return_rule``; a return cut short
by the next optimised phase counts in ``unfinished_returns``); the global one
(``global``: :mod:`rrr_pin.redundancy.global_planner`) chooses every row's acceleration
at once.

Every method first gets the inverse kinematics and the baseline torques of every row, with
the singularity checks, so a path that cannot be followed fails before any optimisation;
the run then computes the efforts, the columns and the summary
(:class:`~rrr_pin.summary.Summary`) the same way for every planner.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any, Callable, Dict, Iterable, List, NamedTuple, Optional, Tuple

import numpy as np

from . import run_folder
from .errors import ConfigError, InputFileError, MechanismError, format_value
from .mechanism import Mechanism, MechanismRows
from .params import MAX_ROWS, Config
from .redundancy.per_step import FALLBACK_RULES
from .redundancy.planner import (
    LAWS,
    OPTIMISED_PHASES,
    REST_TOL,
    GridRows,
    Plan,
    PlanContext,
    RowAffine,
    final_steps,
    gaps,
    platform_rows,
    rest_rows,
    task_motion,
)
from .redundancy.planners import get_planner
from .redundancy.returning import longest_return_steps
from .summary import PhaseStats, SingularityStat, Summary
from .trajectory import from_params

__all__ = [
    "CSV_COLUMNS",
    "FALLBACK_RULES",
    "GridRows",
    "OPTIMISED_PHASES",
    "REST_TOL",
    "RunResult",
    "result_columns",
    "rows_bound",
    "run",
    "singularity_stats",
]


#: trajectory.csv's column order under its old name here (:mod:`rrr_pin.run_folder`'s):
#: the default robot's (the 3-RRR's), computed at each access by the module's
#: ``__getattr__``; a run's own is its mechanism's
#: :meth:`~rrr_pin.mechanism.Mechanism.result_columns`.
CSV_COLUMNS: List[str]
_COLUMN_LISTS = ("CSV_COLUMNS",)


# the default robot's column lists under their old names here: run_folder's, computed
# at each access (PEP 562; dir() lists them too)
__getattr__, __dir__ = run_folder.column_list_access(__name__, _COLUMN_LISTS, globals)


# the names these had in this module (tests and scripts import them from here)
_platform_rows = platform_rows
_RowAffine = RowAffine


class RunResult(NamedTuple):
    """Result of a run.

    Attributes:
        columns: Column name -> array (floats; ``phase`` as str), in the order of the
            robot's :meth:`~rrr_pin.mechanism.Mechanism.result_columns` (the 3-RRR's:
            :data:`CSV_COLUMNS`).
        report: The summary, typed (:class:`~rrr_pin.summary.Summary`).
    """

    columns: Dict[str, np.ndarray]
    report: Summary

    @property
    def summary(self) -> Dict[str, object]:
        """The summary.json content (``report.to_dict()``, a new dict at each call)."""
        return self.report.to_dict()


def result_columns(
    robot: Mechanism,
    t: np.ndarray,
    rows: MechanismRows,
    plan: Plan,
    tau: np.ndarray,
    f: np.ndarray,
    phase: np.ndarray,
) -> Dict[str, np.ndarray]:
    """A run's result table, column name -> values, in the mechanism's file order
    (:meth:`~rrr_pin.mechanism.Mechanism.result_columns`).

    Args:
        robot: The mechanism.
        t: (n,) row times [s].
        rows: The mechanism's rows (task motion, joint columns, baseline ``taubar``).
        plan: The sliders' plan.
        tau: (n, actuated) efforts [N m].
        f: (n, internal) slider forces [N].
        phase: (n,) phase labels.
    """
    out: Dict[str, np.ndarray] = {"t": t}
    for j, c in enumerate(robot.task_names):
        out[c] = rows.pose[:, j].copy()
        out[c + "d"] = rows.twist[:, j].copy()
        out[c + "dd"] = rows.acc[:, j].copy()
    out.update(robot.joint_columns(rows, plan.s))
    slider = {"s": plan.s, "sd": plan.sd, "sdd": plan.sdd}
    for i in range(robot.sizes.internal):
        for name in ("s", "sd", "sdd"):
            out[f"{name}{i + 1}"] = np.asarray(slider[name][:, i], float).copy()
        out[f"f{i + 1}"] = f[:, i].copy()
    taubar = rows.taubar
    for i in range(robot.sizes.actuated):
        out[f"tau{i + 1}"] = tau[:, i].copy()
        out[f"taubar{i + 1}"] = taubar[:, i].copy()
    columns: Dict[str, np.ndarray] = {c: out[c] for c in robot.result_columns() if c != "phase"}
    columns["phase"] = phase
    return columns


def _stats(
    tau: np.ndarray, mask: Optional[np.ndarray] = None
) -> Tuple[Tuple[float, ...], Tuple[float, ...]]:
    """(peak |x|, rms x) per column, over the rows of ``mask`` (zeros when none)."""
    x = tau if mask is None else tau[mask]
    if x.shape[0] == 0:
        return (0.0,) * x.shape[1], (0.0,) * x.shape[1]
    return (
        tuple(float(v) for v in np.max(np.abs(x), axis=0)),
        tuple(float(v) for v in np.sqrt(np.mean(x**2, axis=0))),
    )


def singularity_stats(
    robot: Mechanism, rows: MechanismRows, t: np.ndarray
) -> Optional[Tuple[SingularityStat, ...]]:
    """The closest the rows came to each of the mechanism's singularities (summary.json's
    ``singularity``): per :meth:`~rrr_pin.mechanism.Mechanism.singularity_measures`
    measure its smallest value over the rows and that row's time (the first on ties).

    Args:
        robot: The mechanism.
        rows: The run's rows (:meth:`~rrr_pin.mechanism.Mechanism.rows`).
        t: (n,) their times [s].

    Returns:
        One record per measure, or None when the mechanism gives none (its
        ``singularity_measures`` raises :class:`~rrr_pin.errors.MechanismError`).
    """
    try:
        measures = robot.singularity_measures(rows)
    except MechanismError:
        return None
    out = []
    for m in measures:
        values = np.asarray(m.values, dtype=float)
        k = int(np.argmin(values))  # the first of equal minima
        out.append(
            SingularityStat(
                m.name, m.kind, m.definition, float(m.limit), float(values[k]), float(t[k])
            )
        )
    return tuple(out)


def rows_bound(config: Config, phase: np.ndarray) -> Tuple[int, int]:
    """(rows of the time grid, most rows a run on it can have): the grid, then the rows
    after it while the masses return to rest.

    The return after the last optimised row has no deadline: under the rule ``smooth``
    it is spread over :func:`~rrr_pin.redundancy.planner.final_steps` rows (the longest
    time between two optimised phases, up to the whole motion's) or, when that does not
    fit the limits, is the fastest one; under ``fastest`` it is the fastest one, at most
    :func:`~rrr_pin.redundancy.returning.longest_return_steps` rows from any state the
    limits allow. Either is followed by one ``hold`` row.

    Args:
        config: The whole configuration.
        phase: Phase label of each grid row (the trajectory's samples).
    """
    red, dt = config.redundancy, config.trajectory.dt
    n_grid = int(phase.shape[0])
    fastest = longest_return_steps(config.stroke, red.sdot_max, red.sddot_max, dt)
    steps = fastest
    if red.return_rule == "smooth":
        optimised = np.isin(phase.astype(str), OPTIMISED_PHASES)
        steps = max(steps, final_steps(gaps(optimised)[1], n_grid))
    return n_grid, n_grid + steps + 1


def _check_rows(config: Config, traj: object, phase: np.ndarray) -> None:
    """Refuse a run that could have more than :data:`~rrr_pin.params.MAX_ROWS` rows
    (:func:`rows_bound`), before its rows are computed: naming the motion file when its
    rows are the run's (no ``dt`` given), else ``trajectory.dt``."""
    n_grid, most = rows_bound(config, phase)
    if most <= MAX_ROWS:
        return
    what = (
        f"the run could have {most:,} rows (the motion's {n_grid:,}, then up to "
        f"{most - n_grid:,} while the masses return to rest, return_rule = "
        f"{format_value(config.redundancy.return_rule)}); at most {MAX_ROWS:,} rows"
    )
    motion = getattr(traj, "motion", None)
    if motion is not None and not getattr(traj, "resampled", True):
        raise InputFileError(f"{what} (the most a run may have)", path=str(motion.path))
    raise ConfigError(f"{what}: increase trajectory.dt", key="trajectory.dt")


def run(
    config: Config,
    progress: Optional[Callable[[Iterable, int], Iterable]] = None,
    *,
    dynamics: Any = None,
    setup_progress: Optional[Callable[[Iterable, int], Iterable]] = None,
) -> RunResult:
    """Run the configured trajectory with the configured redundancy resolution.

    Args:
        config: The whole configuration.
        progress: Optional wrapper ``progress(iterable, total)`` (e.g. a progress bar)
            over the grid rows (per-step methods) or the iterations (global method).
        dynamics: The robot's full model already built (:meth:`Mechanism.full_model
            <rrr_pin.mechanism.Mechanism.full_model>`: the 3-RRR's
            :class:`~rrr_pin.dynamics.RRRDynamics`), for the methods that evaluate one
            (``slsqp``; sweeps build one per worker); built here if omitted, ignored by
            the other methods and by a robot without one.
        setup_progress: Optional wrapper ``progress(iterable, total)`` over the planner's
            one-time set-up (:meth:`~rrr_pin.redundancy.planner.Planner.prepare`: the
            global method loads its compiled kernels, compiling them on the first run
            after an install), done after the checks and before the clock starts.

    Returns:
        The columns and the summary (``wall_time_s`` covers the trajectory computation
        only: kinematics, baseline, redundancy resolution, efforts).

    Raises:
        ConfigError: Unknown or uninstalled QP solver, bad trajectory geometry, a run
            that could have more than :data:`~rrr_pin.params.MAX_ROWS` rows
            (:func:`rows_bound`; naming ``trajectory.dt``).
        InputFileError: A malformed motion file, or one whose rows (no ``dt`` given)
            make a run that could have more than ``MAX_ROWS`` rows (naming the file).
        KinematicsError: A pose on the path is unreachable or singular (with its time).
        InfeasibleLimitsError: The slider limits cannot be met.
        SolverError: A QP solve failed (the problem attached).
    """
    red = config.redundancy
    dt = config.trajectory.dt
    robot = config.mechanism
    planner = get_planner(red.method)
    # a path is checked along its points, every robot's (its Mechanism.task_point_fault,
    # naming the waypoint segment or drawing entity); a motion file's rows and the motion
    # between them after the bound on the run's rows below, which is cheaper
    motion = bool(config.trajectory.motion)
    traj = from_params(config.trajectory, robot=robot, check=not motion)
    planner.check(config)
    samples = traj.sample_grid()
    # the rows after the grid are the planner's: bounded before any of them is computed
    _check_rows(config, traj, np.asarray(samples.phase))
    if motion:
        from .motion_file import check_reachable

        check_reachable(traj.motion, robot)
    # the mechanism's own full model only for the planners that evaluate it per call
    # (None for a mechanism without one: its row_dynamics builds what it needs)
    dyn = robot.full_model(dynamics) if planner.needs_dynamics else None
    planner.prepare(setup_progress)
    n_grid = samples.t.shape[0]

    t_start = time.perf_counter()
    rows = robot.rows(samples.t, *task_motion(robot, samples), red.baseline)
    ctx = PlanContext(config, traj, samples, rows, dyn, robot)
    plan = planner.plan(ctx, progress)
    bad = sorted(set(plan.laws) - set(LAWS))
    if bad:
        raise ValueError(
            f"run(): planner {format_value(planner.name)} returned rows with the motion "
            f"law(s) {bad}; a run integrates only {list(LAWS)}"
        )
    n = len(plan.labels)
    if n > n_grid:
        rows = rows.concat(rest_rows(ctx, n_grid, n - n_grid))
    if plan.efforts is None:
        tau, f = robot.efforts(rows, plan.s, plan.sd, plan.sdd)
    else:
        extra = rows.take(slice(n_grid, None))
        tau_x, f_x = robot.efforts(extra, plan.s[n_grid:], plan.sd[n_grid:], plan.sdd[n_grid:])
        tau, f = np.vstack([plan.efforts[0], tau_x]), np.vstack([plan.efforts[1], f_x])
    wall = time.perf_counter() - t_start

    phase = np.array(plan.labels, dtype=str)
    opt_mask = np.isin(phase, OPTIMISED_PHASES)
    taubar = rows.taubar
    report = plan.report
    if report.objective is None:
        report = dataclasses.replace(
            report, objective=planner.objective(config, tau, f, taubar, opt_mask)
        )
    t = np.arange(n, dtype=float) * dt
    t[:n_grid] = samples.t
    columns = result_columns(robot, t, rows, plan, tau, f, phase)
    peak_tau, rms_tau = _stats(tau)
    peak_bar, rms_bar = _stats(taubar)
    # The acceleration of row k acts until t_k+1: the torque just before each row.
    tau_before, _ = robot.efforts_before_rows(rows, plan.s, plan.sd, plan.sdd)
    peak_before = _stats(tau_before)[0]
    phases, counts = np.unique(phase, return_counts=True)
    # after the clock: how near the rows came to a singularity is a report, not planning
    singularity = singularity_stats(robot, rows, t)
    summary = Summary(
        parameters=config.to_dict(),
        lambda_=red.lambda_,
        baseline=red.baseline,
        method=red.method,
        steps=int(n),
        dt=dt,
        duration_s=float(traj.duration),
        end_time_s=float(t[-1]),
        returns=plan.returns,
        peak_tau=peak_tau,
        rms_tau=rms_tau,
        peak_taubar=peak_bar,
        rms_taubar=rms_bar,
        optimised_phases=PhaseStats(
            int(opt_mask.sum()), *_stats(tau, opt_mask), *_stats(taubar, opt_mask)
        ),
        phase_steps={str(p): int(c) for p, c in zip(phases, counts, strict=True)},
        motion=dict(traj.info),
        planner=report,
        wall_time_s=wall,
        peak_tau_before_rows=peak_before,
        singularity=singularity,
    )
    return RunResult(columns, summary)
