"""Plan any mechanism's sliders along a task motion given as rows: :func:`plan_task`.

The run (:func:`rrr_pin.run.run`) plans the 3-RRR along a configured path and writes its
columns. This is the same planning for any :class:`~rrr_pin.mechanism.Mechanism`, on a
task motion the caller gives row by row (:class:`TaskMotion`): the registered planner of
``redundancy.method`` plans the sliders on the rows (optimising those of the phases
``ramp`` and ``corner``, returning the masses to rest at s = 0 on the others and after
the motion, the task then holding its last pose), and the mechanism's own efforts give
the torques and forces of every row.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple, Optional

import numpy as np

from ..errors import ConfigError, format_value
from ..mechanism import Mechanism
from ..params import Config
from .planner import OPTIMISED_PHASES, Plan, PlanContext, Progress
from .planners import get_planner

__all__ = ["TaskMotion", "TaskPlan", "plan_task"]

#: Relative tolerance on the rows' time step being uniform (round-off of t_k = k dt).
_STEP_RTOL = 1e-9


class TaskMotion(NamedTuple):
    """A task motion on a uniform time grid.

    Attributes:
        t: (N,) row times [s], uniform from 0 (``t_k = k dt``).
        pose: (N, task) task coordinates [m, rad].
        twist: (N, task) their time derivatives [m/s, rad/s].
        acc: (N, task) their second derivatives [m/s^2, rad/s^2]; the motion ends at
            rest (last row's twist and acc zero).
        phase: (N,) phase label per row: ``ramp`` and ``corner`` rows are optimised.
    """

    t: np.ndarray
    pose: np.ndarray
    twist: np.ndarray
    acc: np.ndarray
    phase: np.ndarray


class TaskPlan(NamedTuple):
    """A plan along a task motion, with its efforts.

    The plan may be longer than the motion: rows go on at dt, the task holding its last
    pose, until the masses are at rest at s = 0.

    Attributes:
        t: (n,) row times [s].
        plan: The planner's plan (slider state and acceleration of every row, labels).
        rows: The mechanism's rows of all n rows.
        tau: (n, actuated) efforts [N m].
        f: (n, internal) slider forces [N].
        taubar: (n, actuated) baseline efforts [N m].
        objective: The planner's objective over the optimised rows (None if it has
            none).
    """

    t: np.ndarray
    plan: Plan
    rows: Any
    tau: np.ndarray
    f: np.ndarray
    taubar: np.ndarray
    objective: Optional[float]


class _Samples(NamedTuple):
    t: np.ndarray
    phase: np.ndarray


def _checked(robot: Mechanism, motion: TaskMotion) -> float:
    """The motion's time step [s], after checking its shapes against the mechanism."""
    t = np.asarray(motion.t, dtype=float)
    n, task = t.shape[0], robot.sizes.task
    if t.ndim != 1 or n < 2:
        raise ConfigError(
            f"must be one time per row, at least 2 rows, got shape {t.shape}", key="motion.t"
        )
    for name in ("pose", "twist", "acc"):
        a = np.asarray(getattr(motion, name))
        if a.shape != (n, task):
            raise ConfigError(
                f"must have shape ({n}, {task}) for mechanism {format_value(robot.kind)} "
                f"({n} rows of {task} task coordinates), got {a.shape}",
                key=f"motion.{name}",
            )
        if not np.all(np.isfinite(a)):
            raise ConfigError("must be finite numbers", key=f"motion.{name}")
    if np.asarray(motion.phase).shape != (n,):
        raise ConfigError(f"must be one label per row ({n}),", key="motion.phase")
    dt = float(t[1] - t[0])
    if (
        not (t[0] == 0.0 and dt > 0.0)
        or np.max(np.abs(t - dt * np.arange(n))) > _STEP_RTOL * dt * n
    ):
        raise ConfigError("must be uniform from 0 (t_k = k dt)", key="motion.t")
    if np.any(motion.twist[-1]) or np.any(motion.acc[-1]):
        raise ConfigError(
            "must end at rest (the last row's twist and acc zero): the task holds its last "
            "pose while the masses return",
            key="motion.acc",
        )
    return dt


def plan_task(
    robot: Mechanism,
    motion: TaskMotion,
    config: Optional[Config] = None,
    progress: Optional[Progress] = None,
) -> TaskPlan:
    """Plan the sliders of ``robot`` along ``motion`` with the configured method.

    Args:
        robot: The mechanism.
        motion: The task motion, row by row (its step is the plan's dt).
        config: Redundancy settings (``config.redundancy``: method, lambda, limits,
            solver, return rule); the defaults when None. ``trajectory.dt`` is replaced
            by the motion's step; the ``robot`` table is not read.
        progress: Optional wrapper ``progress(iterable, total)`` over the planner's loop.

    Returns:
        The plan with the efforts of every row.

    Raises:
        ConfigError: A motion that does not fit the mechanism, a method or solver the
            mechanism cannot use (e.g. the closed form for coupled sliders).
        KinematicsError: A pose the mechanism cannot reach (from its :meth:`rows`).
        InfeasibleLimitsError: The slider limits cannot be met.
        SolverError: A QP solve failed (the problem attached).
    """
    dt = _checked(robot, motion)
    config = Config() if config is None else config
    config = dataclasses.replace(config, trajectory=dataclasses.replace(config.trajectory, dt=dt))
    red = config.redundancy
    planner = get_planner(red.method)
    planner.check(config)
    t = np.asarray(motion.t, dtype=float)
    rows = robot.rows(t, motion.pose, motion.twist, motion.acc, red.baseline)
    dyn = robot.full_model() if planner.needs_dynamics else None
    phase = np.asarray(motion.phase).astype(str)
    ctx = PlanContext(config, None, _Samples(t, phase), rows, dyn, robot)
    plan = planner.plan(ctx, progress)
    n_grid, n = t.shape[0], len(plan.labels)
    if n > n_grid:
        # the task at rest at its last pose: one row's kinematics, repeated
        zero = np.zeros((1, robot.sizes.task))
        last = robot.rows(
            np.array([n_grid * dt]), np.asarray(motion.pose)[-1:], zero, zero, red.baseline
        )
        rows = rows.concat(last.take(np.zeros(n - n_grid, dtype=int)))
    times = np.arange(n, dtype=float) * dt
    times[:n_grid] = t
    tau, f = robot.efforts(rows, plan.s, plan.sd, plan.sdd)
    taubar = np.asarray(rows.taubar)
    objective = plan.report.objective
    if objective is None:
        optimised = np.isin(np.array(plan.labels, dtype=str), OPTIMISED_PHASES)
        objective = planner.objective(config, tau, f, taubar, optimised)
    return TaskPlan(times, plan, rows, tau, f, taubar, objective)
