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

A planner knows the robot only as a :class:`~rrr_pin.mechanism.Mechanism` (``ctx.robot``):
its sizes, its track half-length and its rows' affine efforts. Shared here: the returns
of the masses to rest between optimised phases (:class:`Returns`, :func:`return_block`,
:func:`finish_at_rest`) and the motion law (:func:`advance`). The 3-RRR's rows
(:class:`GridRows`, :class:`RowAffine`, :func:`concat_rows`, :func:`platform_rows`) are
re-exported here under their old names only, for code that imports them from here
(deprecated: they live in :mod:`rrr_pin.robots.three_rrr.rows`; nothing here uses them).
"""

from __future__ import annotations

import abc
import time
import warnings
from typing import Any, Callable, ClassVar, Iterable, List, NamedTuple, Optional, Tuple

import numpy as np

from ..errors import ConfigError, format_value
from ..mechanism import TRAJECTORY_COORDINATES, Mechanism, task_motion
from ..params import ROBOT_KIND, Config
from ..robots.three_rrr.rows import GridRows, RowAffine, concat_rows, platform_rows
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
    "TRAJECTORY_COORDINATES",
    "advance",
    "advance_for",
    "concat_rows",
    "final_steps",
    "finish_at_rest",
    "gaps",
    "platform_rows",
    "require_three_rrr",
    "rest_rows",
    "return_block",
    "start_return",
    "task_motion",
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


class PlanContext(NamedTuple):
    """What the methods need: configuration, trajectory, grid samples, the mechanism's
    rows along the motion, and the mechanism.

    Attributes:
        config: The whole configuration (the planners read its ``redundancy`` and
            ``trajectory.dt``).
        traj: The trajectory (sampled past the grid for the rows after it).
        samples: The grid samples (``phase`` per row).
        rows: The mechanism's rows of the grid (:meth:`Mechanism.rows
            <rrr_pin.mechanism.Mechanism.rows>`).
        dyn: The mechanism's own model of its full inverse dynamics
            (:meth:`Mechanism.full_model <rrr_pin.mechanism.Mechanism.full_model>`: the
            3-RRR's per-call closed-loop model), for the planners that evaluate it
            (:attr:`Planner.needs_dynamics`), else None (also for a mechanism without one).
        mechanism: The robot; None is the 3-RRR of ``config.robot``.
    """

    config: Config
    traj: Any
    samples: Any
    rows: Any
    dyn: Any
    mechanism: Optional[Mechanism] = None

    @property
    def stroke(self) -> float:
        """The sliders' travel [m]: ``redundancy.stroke``, else the whole track
        (:attr:`Mechanism.stroke <rrr_pin.mechanism.Mechanism.stroke>`).

        Raises:
            ConfigError: ``redundancy.stroke`` is longer than the track.
        """
        given, track = self.config.redundancy.stroke, self.robot.stroke
        if given is None:
            return track
        if given > track:
            raise ConfigError(
                f"must be at most the track's half-length {format_value(track)} m of "
                f"mechanism {format_value(self.robot.kind)}, got {format_value(given)}",
                key="redundancy.stroke",
            )
        return given

    @property
    def robot(self) -> Mechanism:
        """:attr:`mechanism`, or the robot of ``config.robot`` when that is None."""
        if self.mechanism is not None:
            return self.mechanism
        return self.config.mechanism


def require_three_rrr(ctx: PlanContext, method: str) -> None:
    """Deprecated: no method needs it any more (each asks the mechanism for what it plans
    with: :meth:`~rrr_pin.mechanism.Mechanism.row_dynamics`,
    :meth:`~rrr_pin.mechanism.Mechanism.effort_polynomials`, and refuses a mechanism
    without it). Refuses a mechanism other than the default robot (kind
    :data:`~rrr_pin.params.ROBOT_KIND`, the 3-RRR).

    Raises:
        ConfigError: ``ctx.robot`` is another robot (key ``redundancy.method``).
    """
    warnings.warn(
        "rrr_pin.redundancy.planner.require_three_rrr is deprecated: the methods ask the "
        "mechanism for what they plan with",
        DeprecationWarning,
        stacklevel=2,
    )
    if ctx.robot.kind != ROBOT_KIND:
        raise ConfigError(
            f"method {format_value(method)} plans only the 3-RRR so far; mechanism "
            f"{format_value(ctx.robot.kind)} plans with method 'qp'",
            key="redundancy.method",
        )


def rest_rows(ctx: PlanContext, first: int, count: int) -> Any:
    """The mechanism's rows ``first .. first + count - 1`` past the grid (the motion
    sampled there; at rest at its end point)."""
    dt = ctx.config.trajectory.dt
    baseline = ctx.config.redundancy.baseline
    robot = ctx.robot
    times = np.arange(first, first + count, dtype=float) * dt
    ends = ctx.traj.sample_many(times[[0, -1]])
    if (
        np.array_equal(ends.pose[0], ends.pose[1])
        and not np.any(ends.twist)
        and not np.any(ends.acc)
    ):
        # the motion rests at its end point: one row's kinematics and coefficients,
        # repeated (the same numbers the batch would compute on every row)
        one = robot.rows(times[:1], *task_motion(robot, ends, rows=slice(0, 1)), baseline)
        return one.take(np.zeros(count, dtype=int))
    smp = ctx.traj.sample_many(times)
    return robot.rows(times, *task_motion(robot, smp), baseline)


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
    """Plans the returns of a run and reports on them.

    Args:
        config: The whole configuration (its limits, rule and dt).
        longest_gap: The run's longest time between optimised phases [rows].
        stroke: The sliders' travel [m]; ``config.stroke`` (the 3-RRR's) when None.
        sliders: Number of sliders; 3 (the 3-RRR's) when None.
    """

    def __init__(
        self,
        config: Config,
        longest_gap: int,
        stroke: Optional[float] = None,
        sliders: Optional[int] = None,
    ):
        red = config.redundancy
        self.l2 = config.stroke if stroke is None else stroke
        self.sliders = 3 if sliders is None else sliders
        self.vmax, self.amax = red.sdot_max, red.sddot_max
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
    return ReturnPlan((SliderReturn((), True),) * returns.sliders, returns.rule)


def advance(s: List[float], sd: List[float], u: List[float], dt: float):
    """The next row's state by the motion law (any number of sliders;
    :func:`advance_for` picks the per-step loop's)."""
    # indexed comprehensions: 0.8 us a call for three sliders, against 2.6 us with
    # zip(strict=True)
    half = 0.5 * dt * dt
    sliders = range(len(s))
    return (
        [s[i] + sd[i] * dt + u[i] * half for i in sliders],
        [sd[i] + u[i] * dt for i in sliders],
    )


def _advance_2(s: List[float], sd: List[float], u: List[float], dt: float):
    """:func:`advance` of two sliders, written out (the same sums in the same order)."""
    half = 0.5 * dt * dt
    return (
        [s[0] + sd[0] * dt + u[0] * half, s[1] + sd[1] * dt + u[1] * half],
        [sd[0] + u[0] * dt, sd[1] + u[1] * dt],
    )


def _advance_3(s: List[float], sd: List[float], u: List[float], dt: float):
    """:func:`advance` of three sliders, written out (the same sums in the same order)."""
    half = 0.5 * dt * dt
    return (
        [
            s[0] + sd[0] * dt + u[0] * half,
            s[1] + sd[1] * dt + u[1] * half,
            s[2] + sd[2] * dt + u[2] * half,
        ],
        [sd[0] + u[0] * dt, sd[1] + u[1] * dt, sd[2] + u[2] * dt],
    )


def advance_for(sliders: int) -> Callable[..., Tuple[List[float], List[float]]]:
    """The motion law :func:`advance` for a plan of ``sliders`` sliders, chosen once per
    plan: written out for 2 and 3 (the five-bar's and the 3-RRR's; the per-step loop's
    hottest line after the step itself: 0.3 against 1.0 us a call for three sliders,
    measured), else the loop over the sliders."""
    return {2: _advance_2, 3: _advance_3}.get(sliders, advance)


class Plan(NamedTuple):
    """A planner's plan: the sliders on every row of the run.

    The plan may be longer than the grid (rows after the platform motion, the platform at
    rest, until the masses are at rest at s = 0).

    Attributes:
        s: (n, internal) slider positions at the rows' start [m].
        sd: (n, internal) slider speeds [m/s].
        sdd: (n, internal) slider accelerations held over each row [m/s^2].
        labels: Phase label per row (``ramp``, ``corner``, ``return``, ``hold``).
        laws: Motion law per row (:data:`LAWS`).
        efforts: ``(tau, f)`` on the grid rows, (n_grid, actuated) [N m] and (n_grid,
            internal) [N], when the planner computed them itself (its model's), else
            None (the run computes them from the effort polynomials).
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
        needs_dynamics: The planner evaluates the mechanism's full model per call
            (``ctx.dyn``: :meth:`Mechanism.full_model
            <rrr_pin.mechanism.Mechanism.full_model>`, the 3-RRR's closed-loop model; the
            run builds or reuses one).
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
            tau: (n, actuated) actuator efforts [N m].
            f: (n, internal) slider forces [N].
            taubar: (n, actuated) baseline efforts [N m].
            optimised: (n,) rows in the optimised phases.
        """
        return None

    def describe(self, summary: Summary) -> Optional[str]:
        """A line the CLI prints after the torque table (None: nothing)."""
        return None
