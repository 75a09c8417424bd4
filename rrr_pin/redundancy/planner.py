"""The planner interface: what every redundancy-resolution method is, and what they share.

A planner plans the sliders along a platform motion: given the run's rows (the platform
motion on the time grid, its inverse kinematics, baseline torques and effort
coefficients: :class:`PlanContext`) it returns a :class:`Plan`, the slider state and
acceleration of every row with each row's motion law, the row labels, and its typed
report (:class:`~rrr_pin.summary.PlannerReport`, the planner's part of summary.json).
:func:`rrr_pin.run.run` does the rest (efforts, columns, summary) the same way for every
planner. The planners are registered by name in :data:`rrr_pin.redundancy.planners.PLANNERS`.

Motion law: today every row's law is :data:`CONSTANT_ACCELERATION`, the row's ``sdd``
held over ``[t_k, t_k+1]`` (``s_k+1 = s_k + sd_k dt + sdd_k dt^2 / 2``, ``sd_k+1 = sd_k
+ sdd_k dt``); the efforts, the CSV and the replays assume it, so a run refuses a plan
with another law.

Shared here: the rows (:class:`GridRows`), the per-row affine efforts of the per-step hot
loop (:class:`RowAffine`), and the returns of the masses to rest between optimised phases
(:class:`Returns`, :func:`return_block`, :func:`finish_at_rest`).
"""

from __future__ import annotations

import abc
import time
from typing import Any, Callable, ClassVar, Iterable, List, NamedTuple, Optional, Tuple

import numpy as np

from .. import batch
from ..dynamics import RRRDynamics
from ..kinematics import LegKinematics
from ..params import Config
from ..summary import PlannerReport, ReturnsReport, Summary
from .returning import ReturnPlan, SliderReturn, plan_return

__all__ = [
    "CONSTANT_ACCELERATION",
    "GridRows",
    "LAWS",
    "OPTIMISED_PHASES",
    "Plan",
    "PlanContext",
    "Planner",
    "Progress",
    "REST_TOL",
    "Returns",
    "RowAffine",
    "advance",
    "concat_rows",
    "final_steps",
    "finish_at_rest",
    "gaps",
    "platform_rows",
    "rest_rows",
    "return_block",
    "start_return",
]

#: Trajectory phases in which the masses are optimised.
OPTIMISED_PHASES = ("ramp", "corner")
#: Slider state counted as at rest at s = 0 in a whole-plan's labels [m, m/s, m/s^2].
REST_TOL = 1e-9
#: Motion law of a row: its slider acceleration held over ``[t_k, t_k+1]``.
CONSTANT_ACCELERATION = "constant_acceleration"
#: The motion laws a run can integrate and replay.
LAWS = (CONSTANT_ACCELERATION,)

#: ``progress(iterable, total)``: a wrapper (e.g. a progress bar) over a planner's loop.
Progress = Callable[[Iterable, int], Iterable]


class GridRows(NamedTuple):
    """The run's rows: platform motion and leg kinematics, baseline torques and effort
    coefficients of N rows.

    Attributes:
        kin: Vectorised inverse kinematics (:class:`rrr_pin.batch.PlatformRows`).
        taubar: (N, 3) baseline torques [N m].
        poly: The efforts' exact polynomial coefficients per row
            (:class:`rrr_pin.batch.EffortPolynomials`).
    """

    kin: batch.PlatformRows
    taubar: np.ndarray
    poly: batch.EffortPolynomials

    @property
    def pose(self) -> np.ndarray:
        return self.kin.pose

    @property
    def twist(self) -> np.ndarray:
        return self.kin.twist

    @property
    def acc(self) -> np.ndarray:
        return self.kin.acc

    def leg_kinematics(self, k: int) -> LegKinematics:
        """Row k as the per-call :class:`~rrr_pin.kinematics.LegKinematics`."""
        r = self.kin
        return LegKinematics(
            r.theta[k],
            r.beta[k],
            r.thetad[k],
            r.betad[k],
            r.thetadd[k],
            r.betadd[k],
            r.A[k],
            r.B[k],
        )

    def take(self, sl: slice) -> GridRows:
        return GridRows(
            batch.PlatformRows(*(a[sl] for a in self.kin)),
            self.taubar[sl],
            batch.EffortPolynomials(*(a[sl] for a in self.poly)),
        )


def platform_rows(robot, baseline: str, times, pose, twist, acc) -> GridRows:
    """Inverse kinematics, baseline torques and effort coefficients of every row, with the
    singularity checks (a pose that is unreachable or singular, a parallel singularity
    crossed between two rows): raises the :class:`KinematicsError` with its time."""
    kin = batch.platform_rows(robot, pose, twist, acc, times=times)
    return GridRows(
        kin, batch.baseline_torques(robot, kin, baseline), batch.effort_polynomials(robot, kin)
    )


def concat_rows(a: GridRows, b: GridRows) -> GridRows:
    return GridRows(
        batch.PlatformRows(*(np.concatenate([x, y]) for x, y in zip(a.kin, b.kin, strict=True))),
        np.concatenate([a.taubar, b.taubar]),
        batch.EffortPolynomials(
            *(np.concatenate([x, y]) for x, y in zip(a.poly, b.poly, strict=True))
        ),
    )


class RowAffine:
    """The affine form of one row at a slider state in scalar arithmetic (the per-step
    hot loop: no small-array numpy calls), from the row's polynomial coefficients, packed
    into one list per optimised row."""

    def __init__(self, poly: batch.EffortPolynomials, rows: np.ndarray):
        n = rows.shape[0]
        packed = np.concatenate(
            [
                poly.tau0[rows],
                poly.Ts[rows].reshape(n, 9),
                poly.Tss[rows].reshape(n, 9),
                poly.Tssd[rows].reshape(n, 9),
                np.diagonal(poly.Tsd[rows], axis1=1, axis2=2),
                poly.b[rows],
                poly.f0[rows],
                poly.fs[rows],
                poly.fsdd[rows],
            ],
            axis=1,
        ).tolist()
        self.packed: List[Optional[List[float]]] = [None] * poly.tau0.shape[0]
        for i, k in enumerate(rows.tolist()):
            self.packed[k] = packed[i]

    def __call__(self, k: int, s: List[float], sd: List[float]):
        """(tau_c, b, f_c, fsdd) of row k at (s, sd): ``tau = tau_c + b * sdd``."""
        c = self.packed[k]
        if c is None:
            raise ValueError(f"RowAffine: row {k} is not one of the optimised rows")
        s0, s1, s2 = s
        q0, q1, q2 = s0 * s0, s1 * s1, s2 * s2
        p0, p1, p2 = s0 * sd[0], s1 * sd[1], s2 * sd[2]
        tau = [
            c[i]
            + c[3 + 3 * i] * s0
            + c[4 + 3 * i] * s1
            + c[5 + 3 * i] * s2
            + c[12 + 3 * i] * q0
            + c[13 + 3 * i] * q1
            + c[14 + 3 * i] * q2
            + c[21 + 3 * i] * p0
            + c[22 + 3 * i] * p1
            + c[23 + 3 * i] * p2
            + c[30 + i] * sd[i]
            for i in range(3)
        ]
        return (
            tau,
            c[33:36],
            [c[36] + c[39] * s0, c[37] + c[40] * s1, c[38] + c[41] * s2],
            c[42:45],
        )


class PlanContext(NamedTuple):
    """What the methods need: configuration, trajectory, grid samples, platform rows."""

    config: Config
    traj: Any
    samples: Any
    rows: GridRows
    dyn: Optional[RRRDynamics]


def rest_rows(ctx: PlanContext, first: int, count: int) -> GridRows:
    """Platform rows ``first .. first + count - 1`` past the grid (platform at rest)."""
    dt = ctx.config.trajectory.dt
    times = np.arange(first, first + count, dtype=float) * dt
    ends = ctx.traj.sample_many(times[[0, -1]])
    if (
        np.array_equal(ends.pose[0], ends.pose[1])
        and not np.any(ends.twist)
        and not np.any(ends.acc)
    ):
        # the platform rests at its end point: one row's kinematics and coefficients,
        # repeated (the same numbers the batch would compute on every row)
        one = platform_rows(
            ctx.config.robot,
            ctx.config.redundancy.baseline,
            times[:1],
            ends.pose[:1],
            ends.twist[:1],
            ends.acc[:1],
        )
        idx = np.zeros(count, dtype=int)
        return GridRows(
            batch.PlatformRows(*(a[idx] for a in one.kin)),
            one.taubar[idx],
            batch.EffortPolynomials(*(a[idx] for a in one.poly)),
        )
    smp = ctx.traj.sample_many(times)
    return platform_rows(
        ctx.config.robot, ctx.config.redundancy.baseline, times, smp.pose, smp.twist, smp.acc
    )


# ---------------------------------------------------------------------------------------
# Returns


def gaps(optimised: np.ndarray) -> Tuple[List[Optional[int]], int]:
    """Per row, the index of the next optimised row at or after it (None if none), and
    the longest run of non-optimised rows between two optimised ones."""
    n = optimised.shape[0]
    nxt: List[Optional[int]] = [None] * n
    upcoming: Optional[int] = None
    for k in range(n - 1, -1, -1):
        if optimised[k]:
            upcoming = k
        nxt[k] = upcoming
    longest, run_len, seen = 0, 0, False
    for k in range(n):
        if optimised[k]:
            if seen:
                longest = max(longest, run_len)
            seen, run_len = True, 0
        else:
            run_len += 1
    return nxt, longest


def final_steps(longest_gap: int, n_grid: int) -> int:
    """Steps the smooth rule spreads the return after the last optimised phase over: the
    run's longest time between two optimised phases (its own measure of the time a return
    gets), or, when it has none, the platform motion's (rows 0 .. n_grid - 1)."""
    return longest_gap if longest_gap > 0 else max(n_grid - 1, 1)


class Returns:
    """Plans the returns of a run and reports on them."""

    def __init__(self, config: Config, longest_gap: int):
        red = config.redundancy
        self.l2, self.vmax, self.amax = config.robot.l2, red.sdot_max, red.sddot_max
        self.dt, self.rule, self.final = config.trajectory.dt, red.return_rule, longest_gap
        self.count = 0
        self.unfinished = 0
        self.planning_max = 0.0

    def plan(self, s: List[float], sd: List[float], horizon: Optional[int]) -> ReturnPlan:
        t0 = time.perf_counter()
        plan = plan_return(
            s,
            sd,
            horizon,
            self.l2,
            self.vmax,
            self.amax,
            self.dt,
            self.rule,
            final_steps=self.final,
        )
        self.planning_max = max(self.planning_max, time.perf_counter() - t0)
        self.count += 1
        self.unfinished += 0 if plan.finished else 1
        return plan

    def report(self) -> ReturnsReport:
        return ReturnsReport(self.rule, self.count, self.unfinished, self.planning_max)


def return_block(
    s: List[float], sd: List[float], plan: ReturnPlan, count: int, out, labels: List[str], dt: float
):
    """Append ``count`` rows following ``plan`` from state (s, sd) (``return`` while a mass
    moves, ``hold`` once all are at rest at 0) and return the state after them.

    Each slider is integrated by the motion law (the arithmetic of the optimised rows);
    when its plan ends its state is rest to round-off and is put exactly at rest.
    """
    cols_s, cols_sd, cols_u, end, end_v = [], [], [], [], []
    half = 0.5 * dt * dt
    for i, p in enumerate(plan.sliders):
        x, v, u = s[i], sd[i], p.u
        m = len(u)
        xs, vs, us = [], [], []
        for j in range(count):
            a = u[j] if j < m else 0.0
            xs.append(x)
            vs.append(v)
            us.append(a)
            if j + 1 >= m:
                x = v = 0.0
            else:
                x, v = x + v * dt + a * half, v + a * dt
        cols_s.append(xs)
        cols_sd.append(vs)
        cols_u.append(us)
        end.append(x)
        end_v.append(v)
    out[0].extend(map(list, zip(*cols_s, strict=True)))
    out[1].extend(map(list, zip(*cols_sd, strict=True)))
    out[2].extend(map(list, zip(*cols_u, strict=True)))
    moving = plan.steps
    labels.extend(["return"] * min(moving, count) + ["hold"] * max(count - moving, 0))
    return end, end_v


def finish_at_rest(
    s, sd, plan: ReturnPlan, out, labels: List[str], dt: float, at_least: int = 1
) -> None:
    """Append at least ``at_least`` rows (platform at rest from the first of them on)
    following ``plan`` until the masses are at rest at s = 0; the last row is ``hold``."""
    return_block(s, sd, plan, max(at_least, plan.steps + 1), out, labels, dt)


def start_return(
    returns: Returns, s: List[float], sd: List[float], horizon: Optional[int]
) -> ReturnPlan:
    if any(s) or any(sd):
        return returns.plan(s, sd, horizon)
    return ReturnPlan((SliderReturn((), True),) * 3, returns.rule)


def advance(s: List[float], sd: List[float], u: List[float], dt: float):
    """The next row's state by the motion law."""
    half = 0.5 * dt * dt
    return (
        [
            s[0] + sd[0] * dt + u[0] * half,
            s[1] + sd[1] * dt + u[1] * half,
            s[2] + sd[2] * dt + u[2] * half,
        ],
        [sd[0] + u[0] * dt, sd[1] + u[1] * dt, sd[2] + u[2] * dt],
    )


class Plan(NamedTuple):
    """A planner's plan: the sliders on every row of the run.

    The plan may be longer than the grid (rows after the platform motion, the platform at
    rest, until the masses are at rest at s = 0).

    Attributes:
        s: (n, 3) slider positions at the rows' start [m].
        sd: (n, 3) slider speeds [m/s].
        sdd: (n, 3) slider accelerations held over each row [m/s^2].
        labels: Phase label per row (``ramp``, ``corner``, ``return``, ``hold``).
        laws: Motion law per row (:data:`LAWS`).
        efforts: ``(tau, f)`` on the grid rows, (n_grid, 3) each [N m, N], when the
            planner computed them itself (its model's), else None (the run computes them
            from the effort polynomials).
        report: The planner's report.
        returns: The returns' report.
    """

    s: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    labels: List[str]
    laws: Tuple[str, ...]
    efforts: Optional[Tuple[np.ndarray, np.ndarray]]
    report: PlannerReport
    returns: ReturnsReport


class Planner(abc.ABC):
    """A redundancy-resolution method. Subclass it, implement :meth:`plan`, and register
    an instance in :data:`rrr_pin.redundancy.planners.PLANNERS` under :attr:`name` (the
    ``redundancy.method`` value).

    Attributes:
        name: ``redundancy.method`` value.
        needs_dynamics: The planner evaluates the per-call closed-loop model
            (:class:`~rrr_pin.dynamics.RRRDynamics`; the run builds or reuses one).
        options: ``redundancy`` fields only this planner reads (the CLI refuses their
            flags with another planner).
    """

    name: ClassVar[str]
    needs_dynamics: ClassVar[bool] = True
    options: ClassVar[Tuple[str, ...]] = ()

    def check(self, config: Config) -> None:  # noqa: B027 (a hook: no check by default)
        """Raise a :class:`~rrr_pin.errors.ConfigError` for a configuration this planner
        cannot run (e.g. its solver is not installed), before any row is computed."""

    def prepare(self, progress: Optional[Progress] = None) -> None:  # noqa: B027 (a hook)
        """The process's one-time set-up for this planner (e.g. loading compiled code),
        done before a run's clock starts: ``wall_time_s`` and ``optimise_time_s`` leave
        it out, as they leave out imports and model loading. A second call costs nothing.

        Args:
            progress: Optional wrapper ``progress(iterable, total)`` over its steps.
        """

    def progress_label(self, config: Config) -> Tuple[str, str]:
        """(description, unit) of the progress bar over :meth:`plan`'s loop."""
        return "run", "step"

    def title(self, config: Config) -> str:
        """The method as named in figure titles."""
        return self.name

    @abc.abstractmethod
    def plan(self, ctx: PlanContext, progress: Optional[Progress]) -> Plan:
        """Plan the sliders on the rows of ``ctx``.

        Args:
            ctx: Configuration, trajectory, grid samples and rows.
            progress: Optional wrapper over the planner's loop.

        Raises:
            InfeasibleLimitsError: The slider limits cannot be met.
            SolverError: A solve failed (the problem attached).
        """

    def objective(
        self,
        config: Config,
        tau: np.ndarray,
        f: np.ndarray,
        taubar: np.ndarray,
        optimised: np.ndarray,
    ) -> Optional[float]:
        """The objective of the plan from the run's efforts, when the planner leaves it
        to the run (its report's ``objective`` is then None), else None.

        Args:
            config: The whole configuration.
            tau: (n, 3) actuator torques [N m].
            f: (n, 3) slider forces [N].
            taubar: (n, 3) baseline torques [N m].
            optimised: (n,) rows in the optimised phases.
        """
        return None

    def describe(self, summary: Summary) -> Optional[str]:
        """A line the CLI prints after the torque table (None: nothing)."""
        return None
