"""Forward simulation of a planned run on Pinocchio: does the plan reproduce itself?

A run (:func:`rrr_pin.run.run`) plans the platform motion and the sliding masses and
computes, by closed-loop *inverse* dynamics, the base torques ``tau`` and slider forces
``f``. This module closes the loop the other way: it drives the closed-loop tree with
those efforts through *forward* dynamics, integrates, and compares the motion it gets
with the planned one.

Planned motion at any time (:class:`PlannedMotion`)
    The platform follows the configured trajectory exactly
    (:func:`rrr_pin.trajectory.from_params` ``.sample(t)``). The masses follow, over each
    step ``[t_k, t_k + dt)``, the law of row k: in optimised rows (phases ``ramp`` and
    ``corner``), ``return`` and ``hold`` rows alike, of every method, a constant
    acceleration, ``s = s_k + sd_k tau + sdd_k tau^2 / 2`` (the run's one motion law),
    written as a polynomial in ``tau = t - t0`` (:class:`SliderLaw`). Rows past the end
    of the platform motion (the masses finishing their return) have the platform at rest
    at its end point. The rebuilt plan is checked against every row of the CSV.

Inputs (``inputs="planned"``, the default)
    The consistent input at any time is the inverse-dynamics effort of the planned motion
    at that time: within an optimised step the slider acceleration is constant but the
    torques vary with the state, so a piecewise-constant (or linearly interpolated)
    ``tau`` is *not* what produced the planned motion. The efforts are therefore
    recomputed by the replay tree's ``efforts`` (:meth:`Mechanism.replay_tree
    <rrr_pin.mechanism.Mechanism.replay_tree>`; the 3-RRR's per-call Pinocchio model) at
    every RK4 stage time. They are open-loop (a function of time only), exactly what a
    feed-forward controller would send. ``inputs="linear"`` interpolates the CSV's
    ``tau``/``f`` linearly between rows instead; it is kept to measure how much that
    costs. It is not O(dt^2) here but O(dt), mostly because a row holds the efforts
    *after* the step's slider-acceleration jump (the QP picks a new sdd every step, so f
    jumps by about ms * delta-sdd at every row time): the interpolation leads the true
    input by about half a step, and the open-loop mechanism integrates that twice (paper
    run: 1.8e-2 m platform error, 3.5e-2 m on the sliders, against 6.9e-13 m with the
    planned efforts).

Time grid (:func:`build_schedule`)
    The efforts jump where the slider acceleration jumps (row times) and where the
    platform acceleration jumps (the trajectory's breakpoints: ramp ends, path joins),
    which may fall inside a step. Each step is split at the breakpoints inside it, and
    each piece is covered by equal RK4 substeps of at most ``dt / substeps``, so that no
    RK4 step straddles a discontinuity (RK4 drops to first order across one: on the
    paper run, whose 8 breakpoints inside steps are the corner entries and exits, not
    splitting gives 2e-4 m platform error at 8 substeps, against 7e-13 m). The efforts
    at the two ends of a piece are the one-sided limits from inside it (evaluated
    ``NUDGE * dt`` inside).

Dynamics (:class:`ForwardDynamics`, in :mod:`rrr_pin.forward_dynamics` with the RK4 step)
    The tree equations ``M a + h = S^T u + J^T lam`` with the closures' acceleration
    condition ``J a + gamma = 0`` form the KKT system ``[M J^T; J 0] [a; -lam] =
    [S^T u - h; -gamma]``: ``M`` from ``pin.crba`` (upper triangle, symmetrised), ``h``
    from ``pin.nonLinearEffects``, ``J`` the kept x, y rows of the three point
    closures, ``gamma`` their acceleration error at zero joint acceleration (the
    ``Jdot v`` drift term). Actuated: ``leg{i}_theta`` (``tau_i``) and ``leg{i}_slider``
    (``f_i``); everything else is passive.

Integration
    Fixed-step classical RK4 in *minimal* coordinates: the nine revolute/prismatic joint
    coordinates and the platform's ``(x, y, phi)`` with their time derivatives
    (Pinocchio's planar joint stores ``cos, sin`` and a body-frame velocity; mapping to
    ``(x, y, phi)`` makes the state a plain vector, so RK4 keeps its fourth order). The
    work of the inputs, ``W' = tau . thetad + f . sd``, is integrated with the state by
    the same RK4.

Constraint drift (``stabilisation``)
    ``"projection"`` (default): at every row time the state is projected back onto the
    constraint manifold, positions by Gauss-Newton and then velocities, both as the
    minimum-kinetic-energy-metric correction ``dx = -M^-1 J^T (J M^-1 J^T)^-1 r``. The
    correction has the size of the integration error, so it does not change the order
    of accuracy, and nothing needs tuning. ``"baumgarte"`` adds ``2 alpha J v + beta^2
    phi`` to the acceleration condition instead (gains :data:`BAUMGARTE_GAINS`);
    ``"none"`` leaves the index-1 formulation to drift (useful to measure the drift).
    The reported constraint violation is the largest closure residual at the end of any
    substep, *before* a projection, i.e. what the integration itself produces.

:func:`pointwise_check` is the instantaneous version: at every row the forward-dynamics
accelerations under the row's efforts must equal the planned tree accelerations to
round-off.
"""

from __future__ import annotations

import math
import time
from typing import Any, Dict, List, Mapping, NamedTuple, Optional, Sequence, Tuple

import numpy as np
from numpy.typing import ArrayLike

from .errors import MechanismError, ValidationError, format_value

# re-exported: the forward dynamics lived here before rrr_pin.forward_dynamics
from .forward_dynamics import (
    BAUMGARTE_GAINS,
    PROJECTION_ITERATIONS,
    PROJECTION_TARGET,
    STABILISATIONS,
    ForwardDynamics,
    rk4_step,
)
from .mechanism import Mechanism, ReplayTree, task_motion
from .params import Config
from .trajectory import Trajectory, TrajectorySamples, from_params

__all__ = [
    "BAUMGARTE_GAINS",
    "ForwardDynamics",
    "INPUT_MODES",
    "PINOCCHIO_TOLERANCES",
    "PROJECTION_ITERATIONS",
    "PROJECTION_TARGET",
    "PlannedMotion",
    "PointwiseCheck",
    "STABILISATIONS",
    "Schedule",
    "SimulationResult",
    "SliderLaw",
    "Tolerances",
    "TreeState",
    "ValidationError",
    "build_schedule",
    "compare",
    "pointwise_check",
    "simulate_pinocchio",
]

#: Input interpolation modes of :func:`build_schedule`.
INPUT_MODES = ("planned", "linear")
#: Default RK4 substeps per row step dt.
DEFAULT_SUBSTEPS = 8
#: The ends of a piece of a step are evaluated this fraction of dt inside the piece
#: (one-sided limits of the efforts at a discontinuity; 1e-10 s at dt = 5 ms).
NUDGE = 2e-8
#: Breakpoints closer than this fraction of dt to a row time do not split the step.
SNAP = 1e-8
#: Tolerance (absolute [m, m/s, m/s^2, rad ...]) of the checks that trajectory.csv is the
#: plan of the configuration (same arithmetic, so only round-off separates them).
CONSISTENCY_TOL = 1e-9


class Tolerances(NamedTuple):
    """Largest accepted errors of a forward simulation against the plan.

    Attributes:
        position_m: Platform position error [m].
        orientation_rad: Platform orientation error [rad].
        constraint_m: Loop-closure violation [m].
    """

    position_m: float
    orientation_rad: float
    constraint_m: float


#: Pinocchio tolerances. Measured on the paper run (8 substeps, planned inputs,
#: projection): position 6.9e-13 m, orientation 1.0e-12 rad, closure 1.1e-14 m; the
#: tolerances keep the issue's 1e-6 m goal for the position and leave several decades of
#: margin for round-off growth and coarser substeps (4th order: 4 substeps 3.9e-12 m).
PINOCCHIO_TOLERANCES = Tolerances(position_m=1e-6, orientation_rad=1e-6, constraint_m=1e-9)


# ---------------------------------------------------------------------------------------
# planned motion


class SliderLaw(NamedTuple):
    """Slider motion over one step as polynomials in ``tau = t - t0``.

    Attributes:
        kind: ``"constant-acceleration"`` (the one law of every row).
        t0: Origin of tau [s].
        coeffs: (internal, 6) coefficients per slider, lowest order first [m, m/s,
            m/s^2, ...].
    """

    kind: str
    t0: float
    coeffs: np.ndarray

    def evaluate(self, t: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, sd, sdd) of the sliders at time t [s] ([m], [m/s], [m/s^2])."""
        x = float(t) - self.t0
        c = self.coeffs
        p = np.array([1.0, x, x * x, x**3, x**4, x**5])
        dp = np.array([0.0, 1.0, 2.0 * x, 3.0 * x * x, 4.0 * x**3, 5.0 * x**4])
        ddp = np.array([0.0, 0.0, 2.0, 6.0 * x, 12.0 * x * x, 20.0 * x**3])
        return c @ p, c @ dp, c @ ddp


def _columns(columns: Mapping[str, np.ndarray], names: Sequence[str]) -> np.ndarray:
    return np.column_stack([np.asarray(columns[c], float) for c in names])


def _numbered(prefix: str, n: int) -> List[str]:
    return [f"{prefix}{i}" for i in range(1, n + 1)]


class TreeState(NamedTuple):
    """A state of a replay tree (:meth:`PlannedMotion.state`).

    Attributes:
        q: Configuration (nq,) [rad, m].
        v: Velocity (nv,) [rad/s, m/s].
        a: Acceleration (nv,) [rad/s^2, m/s^2].
    """

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray


class PlannedMotion:
    """The planned motion of a run at any time, rebuilt from its columns and configuration.

    Any mechanism with a replay tree (:meth:`~rrr_pin.mechanism.Mechanism.replay_tree`):
    its task coordinates (``task_names``, the "platform" here) and ``internal`` sliders
    are read from the columns of its result table.

    Args:
        config: The configuration the run was made with.
        columns: The run's columns (``RunResult.columns`` or
            :func:`rrr_pin.figures.read_trajectory_csv`), the result contract of docs/results.md.
        dynamics: An object whose ``replay_tree()`` gives the tree to replay on (e.g. the
            3-RRR's per-call model of ``config.robot``); by default the mechanism's own
            (:meth:`~rrr_pin.mechanism.Mechanism.replay_tree`).

    Raises:
        ValidationError: The columns are not the plan of this configuration (other row
            times, task motion or slider motion), naming the row.
        MechanismError: The robot has no replay tree.
    """

    def __init__(
        self,
        config: Config,
        columns: Mapping[str, np.ndarray],
        dynamics: Optional[Any] = None,
    ):
        self.config = config
        self.robot: Mechanism = config.mechanism
        self.dt = float(config.trajectory.dt)
        # the mechanism: a motion file gives its task's coordinates (and the 3-RRR's
        # parameters, which it carries, the platform radius of the file's phases)
        self.trajectory: Trajectory = from_params(config.trajectory, robot=self.robot)
        source = self.robot if dynamics is None else dynamics
        self.replay: ReplayTree = source.replay_tree()
        #: The mechanism's own model the tree was made from (the 3-RRR's per-call model;
        #: None for another robot: see :attr:`dyn`).
        self.rrr_dynamics: Optional[Any] = self.replay.owner
        task = tuple(self.robot.task_names)
        n_act, n_int = self.robot.sizes.actuated, self.robot.sizes.internal
        self.t = np.asarray(columns["t"], float)
        self.phase = np.asarray(columns["phase"]).astype(str)
        self.pose = _columns(columns, task)
        self.twist = _columns(columns, [c + "d" for c in task])
        self.acc = _columns(columns, [c + "dd" for c in task])
        self.s, self.sd, self.sdd = (
            _columns(columns, _numbered(p, n_int)) for p in ("s", "sd", "sdd")
        )
        self.tau = _columns(columns, _numbered("tau", n_act))
        self.f = _columns(columns, _numbered("f", n_int))
        self._breaks = np.asarray(self.trajectory.breakpoints, float)
        self._check_platform()
        self.laws: List[SliderLaw] = self._slider_laws()
        self._check_sliders()

    @property
    def dyn(self) -> Any:
        """The model the replay tree was made from (:attr:`ReplayTree.owner
        <rrr_pin.mechanism.ReplayTree>`: the 3-RRR's per-call closed-loop model), kept
        for callers of the older API; the replay itself uses :attr:`replay`.

        Raises:
            MechanismError: The tree has no such model (its replay is :attr:`replay`).
        """
        if self.rrr_dynamics is None:
            raise MechanismError(
                f"mechanism {format_value(self.robot.kind)} has no 3-RRR per-call model "
                "(its replay tree is PlannedMotion.replay)"
            )
        return self.rrr_dynamics

    # -- construction and checks ---------------------------------------------------------
    @property
    def n_rows(self) -> int:
        """Number of rows N (N - 1 steps)."""
        return int(self.t.shape[0])

    def _check_platform(self) -> None:
        grid = self.trajectory.time_grid()
        n = self.n_rows
        if n < 2:
            raise ValidationError(f"trajectory.csv has {n} row(s); a simulation needs two")
        # rows t_k = k dt: the platform motion's grid, then rows at rest until the masses are
        rows = np.arange(n, dtype=float) * self.dt
        rows[: min(n, grid.shape[0])] = grid[:n]
        if n < grid.shape[0] or np.max(np.abs(rows - self.t)) > CONSISTENCY_TOL * self.dt:
            raise ValidationError(
                f"trajectory.csv has {n} rows from t = {self.t[0]:.6g} s to "
                f"{self.t[-1]:.6g} s; the configured trajectory needs rows t_k = k dt "
                f"(dt = {self.dt:g} s) to at least t = {grid[-1]:.6g} s: wrong "
                f"configuration?"
            )
        ref = self.task_samples(self.t)
        for name, mine, theirs in (
            ("pose", self.pose, ref[0]),
            ("twist", self.twist, ref[1]),
            ("acceleration", self.acc, ref[2]),
        ):
            err = np.max(np.abs(mine - theirs), axis=1)
            k = int(np.argmax(err))
            if err[k] > CONSISTENCY_TOL:
                raise ValidationError(
                    f"row {k + 1} (t = {self.t[k]:.6g} s): platform {name} differs from the "
                    f"configured trajectory by {err[k]:.3g}: wrong configuration?"
                )

    def _slider_laws(self) -> List[SliderLaw]:
        # One law on every row of every method: the row's acceleration held over the step.
        laws: List[SliderLaw] = []
        for k in range(self.n_rows):
            c = np.zeros((self.s.shape[1], 6))
            c[:, 0], c[:, 1], c[:, 2] = self.s[k], self.sd[k], 0.5 * self.sdd[k]
            laws.append(SliderLaw("constant-acceleration", float(self.t[k]), c))
        return laws

    def _check_sliders(self) -> None:
        for k in range(self.n_rows):
            law = self.laws[k]
            s, sd, sdd = law.evaluate(self.t[k])
            err = max(
                np.max(np.abs(s - self.s[k])),
                np.max(np.abs(sd - self.sd[k])),
                np.max(np.abs(sdd - self.sdd[k])),
            )
            if err > CONSISTENCY_TOL:
                raise ValidationError(
                    f"row {k + 1} (t = {self.t[k]:.6g} s, {self.phase[k]}): the slider law "
                    f"({law.kind}) does not reproduce the row (error {err:.3g}): "
                    f"wrong configuration?"
                )
            if k + 1 < self.n_rows:
                s, sd, _ = law.evaluate(self.t[k + 1])
                err = max(np.max(np.abs(s - self.s[k + 1])), np.max(np.abs(sd - self.sd[k + 1])))
                if err > CONSISTENCY_TOL:
                    raise ValidationError(
                        f"row {k + 2} (t = {self.t[k + 1]:.6g} s): the slider law of the "
                        f"previous row ({law.kind}) does not reach its s, sd (error "
                        f"{err:.3g}): wrong configuration?"
                    )

    # -- evaluation ----------------------------------------------------------------------
    def breakpoints(self, k: int) -> np.ndarray:
        """Trajectory breakpoints [s] strictly inside step k, ``(t_k, t_{k+1})``, at least
        ``SNAP * dt`` away from both ends."""
        a, b = self.t[k], self.t[k + 1]
        bp = self._breaks
        gap = SNAP * self.dt
        return bp[(bp > a + gap) & (bp < b - gap)]

    def platform(self, t: ArrayLike) -> TrajectorySamples:
        """Exact platform states at the times t [s] (see :meth:`Trajectory.sample_many`)."""
        return self.trajectory.sample_many(np.asarray(t, float))

    def task_samples(self, t: ArrayLike) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(pose, twist, acc) of the task at the times t [s], each (n, task) [m, rad;
        /s; /s^2]: :meth:`platform` in the robot's task coordinates
        (:func:`~rrr_pin.mechanism.task_motion`; the 3-RRR's are all three)."""
        return task_motion(self.robot, self.platform(t))

    def sliders(self, k: int, t: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, sd, sdd) [m, m/s, m/s^2] at time t [s] by the law of step k."""
        return self.laws[k].evaluate(t)

    def efforts(self, rows: ArrayLike, t: ArrayLike) -> np.ndarray:
        """Inverse-dynamics efforts of the planned motion, (n, actuated + internal): tau
        [N m], then f [N] (the replay tree's ``efforts``; the 3-RRR's per state on
        Pinocchio).

        Args:
            rows: Step index k of each time (its slider law).
            t: Times [s], inside (or at the ends of) their steps; the platform is sampled
                there, so a time at a platform discontinuity takes the later piece.
        """
        t_arr = np.asarray(t, float)
        pose, twist, acc = self.task_samples(t_arr)
        n_int = self.s.shape[1]
        S, SD, SDD = (np.empty((t_arr.shape[0], n_int)) for _ in range(3))
        for j, (k, tj) in enumerate(zip(np.asarray(rows), t_arr, strict=True)):
            S[j], SD[j], SDD[j] = self.laws[int(k)].evaluate(tj)
        return np.asarray(self.replay.efforts(pose, twist, acc, S, SD, SDD), float)

    def state(self, k: int, t: float) -> TreeState:
        """Planned tree state (q, v, a) at time t [s] of step k (the replay tree's
        ``state``)."""
        pose, twist, acc = self.task_samples([t])
        s, sd, sdd = self.laws[k].evaluate(t)
        return TreeState(*self.replay.state(pose[0], twist[0], acc[0], s, sd, sdd))

    def row_state(self, k: int) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The tree's (q, v, a) of row k of the CSV (its own task and slider columns)."""
        return self.replay.state(
            self.pose[k], self.twist[k], self.acc[k], self.s[k], self.sd[k], self.sdd[k]
        )

    def row_efforts(self) -> np.ndarray:
        """The CSV's efforts per row, (N, actuated + internal): tau [N m], then f [N]."""
        return np.column_stack([self.tau, self.f])


# ---------------------------------------------------------------------------------------
# time grid and inputs


class Schedule(NamedTuple):
    """Substeps of a simulation and the inputs at their RK4 stage times.

    Attributes:
        t: Substep boundaries (M + 1,) [s], from the first row time to the last.
        row: Step (row index k) of each substep (M,).
        row_end: Whether each substep ends at a row time (M,) (bool).
        u_start, u_mid, u_end: Efforts (M, actuated + internal) (tau [N m], then f [N])
            at each substep's start (right limit), midpoint and end (left limit).
        pose: Planned task pose (M + 1, task) at the boundaries [m, rad] (the 3-RRR's
            platform (x, y, phi), the five-bar's end point (x, y)).
        s: Planned slider positions (M + 1, internal) at the boundaries [m].
        inputs: The input mode (:data:`INPUT_MODES`).
        substeps: Substeps per dt asked for.
        build_time_s: Wall time spent building it (mostly the inverse dynamics) [s].
    """

    t: np.ndarray
    row: np.ndarray
    row_end: np.ndarray
    u_start: np.ndarray
    u_mid: np.ndarray
    u_end: np.ndarray
    pose: np.ndarray
    s: np.ndarray
    inputs: str
    substeps: int
    build_time_s: float

    def u_average(self) -> np.ndarray:
        """Simpson average of the efforts over each substep (M, actuated + internal)
        (zero-order-hold input)."""
        return (self.u_start + 4.0 * self.u_mid + self.u_end) / 6.0


def build_schedule(
    plan: PlannedMotion, substeps: int = DEFAULT_SUBSTEPS, inputs: str = "planned"
) -> Schedule:
    """Split every step at the trajectory's breakpoints into equal substeps, and compute
    the inputs at the RK4 stage times.

    Args:
        plan: The planned motion.
        substeps: Substeps per dt (a piece of a step gets ``ceil(length / (dt /
            substeps))`` of them).
        inputs: ``"planned"`` (inverse dynamics of the planned motion at each time) or
            ``"linear"`` (the CSV's efforts interpolated linearly between rows).

    Raises:
        ValueError: Bad ``substeps`` or ``inputs``.
    """
    if inputs not in INPUT_MODES:
        raise ValueError(f"inputs must be one of {INPUT_MODES}, got {format_value(inputs)}")
    if not (isinstance(substeps, (int, np.integer)) and substeps >= 1):
        raise ValueError(f"substeps must be an integer >= 1, got {format_value(substeps)}")
    t_start = time.perf_counter()
    dt = plan.dt
    hmax = dt / substeps
    nudge = NUDGE * dt
    bounds: List[float] = [float(plan.t[0])]
    rows: List[int] = []
    row_end: List[bool] = []
    # per substep: times (start, mid, end) at which the inputs are evaluated
    ev: List[Tuple[float, float, float]] = []
    for k in range(plan.n_rows - 1):
        cuts = [float(plan.t[k]), *plan.breakpoints(k).tolist(), float(plan.t[k + 1])]
        for p, (a, b) in enumerate(zip(cuts[:-1], cuts[1:], strict=True)):
            n = max(1, int(math.ceil((b - a) / hmax - 1e-9)))
            h = (b - a) / n
            for j in range(n):
                t0 = a + j * h
                t1 = b if j == n - 1 else a + (j + 1) * h
                ev.append(
                    (
                        t0 + nudge if j == 0 else t0,
                        0.5 * (t0 + t1),
                        t1 - nudge if j == n - 1 else t1,
                    )
                )
                bounds.append(t1)
                rows.append(k)
                row_end.append(j == n - 1 and p == len(cuts) - 2)
    ev_arr = np.asarray(ev)
    rows_arr = np.asarray(rows, dtype=int)
    m = rows_arr.shape[0]
    if inputs == "planned":
        # A substep's end equals the next one's start unless a discontinuity separates them.
        flat_t = ev_arr.reshape(-1)
        flat_rows = np.repeat(rows_arr, 3)
        same = np.zeros(3 * m, bool)
        same[3::3] = np.abs(ev_arr[1:, 0] - ev_arr[:-1, 2]) == 0.0
        need = ~same
        n_u = plan.tau.shape[1] + plan.f.shape[1]
        u = np.empty((3 * m, n_u))
        u[need] = plan.efforts(flat_rows[need], flat_t[need])
        for i in np.nonzero(same)[0]:
            u[i] = u[i - 1]
        u = u.reshape(m, 3, n_u)
    else:
        ue = plan.row_efforts()
        u = np.stack(
            [
                np.column_stack(
                    [np.interp(ev_arr[:, c], plan.t, ue[:, j]) for j in range(ue.shape[1])]
                )
                for c in range(3)
            ],
            axis=1,
        )
    tb = np.asarray(bounds)
    pose = plan.task_samples(tb)[0]
    srow = np.concatenate([rows_arr, [plan.n_rows - 2]])
    s = np.array([plan.sliders(int(k), float(tj))[0] for k, tj in zip(srow, tb, strict=True)])
    return Schedule(
        tb,
        rows_arr,
        np.asarray(row_end, bool),
        u[:, 0].copy(),
        u[:, 1].copy(),
        u[:, 2].copy(),
        pose,
        s,
        inputs,
        int(substeps),
        time.perf_counter() - t_start,
    )


# ---------------------------------------------------------------------------------------
# simulation


class SimulationResult(NamedTuple):
    """A forward simulation compared with the plan, at every substep boundary.

    Attributes:
        engine: ``"pinocchio"`` or ``"mujoco"``.
        t: Times (M + 1,) [s].
        pose: Simulated task pose (M + 1, task) [m, rad] (the 3-RRR's platform
            (x, y, phi), the five-bar's end point (x, y)).
        pose_planned: Planned task pose (M + 1, task) [m, rad].
        s: Simulated slider positions (M + 1, internal) [m].
        s_planned: Planned slider positions (M + 1, internal) [m].
        position_error: |p - p_planned| of the task point (M + 1,) [m].
        orientation_error: |phi - phi_planned| (M + 1,) [rad], or None for a task
            without an orientation (its metric is then null).
        constraint_violation: Largest loop-closure gap (M + 1,) [m] (Pinocchio: before
            the projection).
        work: Work done by the inputs since t[0] (M + 1,) [J], or None.
        kinetic_energy: Kinetic energy (M + 1,) [J], or None.
        wall_time_s: Wall time [s]: building the schedule (the inputs) plus the
            integration; model building excluded. A schedule shared by two engines counts
            in both.
        settings: What was simulated how (engine-specific; JSON-serialisable).
    """

    engine: str
    t: np.ndarray
    pose: np.ndarray
    pose_planned: np.ndarray
    s: np.ndarray
    s_planned: np.ndarray
    position_error: np.ndarray
    orientation_error: Optional[np.ndarray]
    constraint_violation: np.ndarray
    work: Optional[np.ndarray]
    kinetic_energy: Optional[np.ndarray]
    wall_time_s: float
    settings: Dict[str, Any]

    def metrics(self) -> Dict[str, Optional[float]]:
        """The maxima over the simulation (JSON-serialisable floats; the orientation's is
        None for a task without one)."""
        oe = self.orientation_error
        out: Dict[str, Optional[float]] = {
            "max_position_error_m": float(np.max(self.position_error)),
            "max_orientation_error_rad": None if oe is None else float(np.max(oe)),
            "max_constraint_violation_m": float(np.max(self.constraint_violation)),
            "max_slider_error_m": float(np.max(np.abs(self.s - self.s_planned))),
            "final_position_error_m": float(self.position_error[-1]),
        }
        if self.work is not None and self.kinetic_energy is not None:
            de = self.kinetic_energy - self.kinetic_energy[0]
            out["max_energy_balance_error_J"] = float(np.max(np.abs(self.work - de)))
        return out


def compare(
    engine: str,
    sched: Schedule,
    pose: np.ndarray,
    s: np.ndarray,
    violation: np.ndarray,
    work: Optional[np.ndarray],
    ke: Optional[np.ndarray],
    wall: float,
    settings: Dict[str, Any],
) -> SimulationResult:
    """Build a :class:`SimulationResult` from simulated trajectories on ``sched.t``
    (``pose``'s columns: x, y, and phi when the task has it)."""
    dp = pose[:, :2] - sched.pose[:, :2]
    dphi = None
    if pose.shape[1] > 2:
        dphi = np.abs(np.angle(np.exp(1j * (pose[:, 2] - sched.pose[:, 2]))))
    return SimulationResult(
        engine,
        sched.t,
        pose,
        sched.pose,
        s,
        sched.s,
        np.hypot(dp[:, 0], dp[:, 1]),
        dphi,
        violation,
        work,
        ke,
        wall,
        settings,
    )


def simulate_pinocchio(
    plan: PlannedMotion,
    substeps: int = DEFAULT_SUBSTEPS,
    inputs: str = "planned",
    stabilisation: str = "projection",
    schedule: Optional[Schedule] = None,
) -> SimulationResult:
    """Forward-simulate the run on Pinocchio from its planned initial state.

    Args:
        plan: The planned motion (and its efforts).
        substeps: RK4 substeps per dt (see :func:`build_schedule`).
        inputs: ``"planned"`` or ``"linear"`` (see :func:`build_schedule`).
        stabilisation: ``"projection"``, ``"baumgarte"`` or ``"none"`` (module docstring).
        schedule: A schedule already built (then ``substeps`` and ``inputs`` are its own).

    Returns:
        The simulated motion compared with the plan at every substep boundary.

    Raises:
        ValidationError: ``ms = 0``.
        ValueError: Bad ``stabilisation``, ``substeps`` or ``inputs``.
    """
    if stabilisation not in STABILISATIONS:
        raise ValueError(
            f"stabilisation must be one of {STABILISATIONS}, got {format_value(stabilisation)}"
        )
    fd = ForwardDynamics(plan.replay, BAUMGARTE_GAINS if stabilisation == "baumgarte" else None)
    sched = schedule if schedule is not None else build_schedule(plan, substeps, inputs)
    t_start = time.perf_counter()
    st = plan.state(0, float(sched.t[0]))
    x, xd = fd.from_tree(st.q, st.v)
    n = sched.t.shape[0]
    nv = fd.nv
    act = fd.actuated
    X = np.empty((n, nv))
    XD = np.empty((n, nv))
    work = np.zeros(n)
    ke = np.empty(n)
    viol = np.empty(n)
    X[0], XD[0], ke[0], viol[0] = x, xd, fd.kinetic_energy(x, xd), fd.closure_violation(x)
    W = 0.0

    def f(x_, xd_, u_):
        return fd.rhs(x_, xd_, u_), float(u_ @ xd_[act])

    for j in range(n - 1):
        h = float(sched.t[j + 1] - sched.t[j])
        x, xd, dw = rk4_step(f, x, xd, h, sched.u_start[j], sched.u_mid[j], sched.u_end[j])
        W += dw
        viol[j + 1] = fd.closure_violation(x)
        if stabilisation == "projection" and sched.row_end[j]:
            x, xd = fd.project(x, xd)
        X[j + 1], XD[j + 1], work[j + 1] = x, xd, W
        ke[j + 1] = fd.kinetic_energy(x, xd)
    t_run = time.perf_counter() - t_start
    settings = {
        "integrator": "RK4 (classical, fixed step) in minimal coordinates",
        "substeps_per_dt": sched.substeps,
        "substeps": int(n - 1),
        "max_substep_s": float(np.max(np.diff(sched.t))),
        "inputs": sched.inputs,
        "stabilisation": stabilisation,
        "input_time_s": sched.build_time_s,
        "integration_time_s": t_run,
    }
    if stabilisation == "baumgarte":
        settings["baumgarte_alpha_beta"] = list(BAUMGARTE_GAINS)
    return compare(
        "pinocchio",
        sched,
        np.array([fd.task(x_) for x_ in X]),
        X[:, fd.sliders],
        viol,
        work,
        ke,
        sched.build_time_s + t_run,
        settings,
    )


# ---------------------------------------------------------------------------------------
# pointwise check


class PointwiseCheck(NamedTuple):
    """Forward-dynamics accelerations under the row efforts vs the planned ones.

    Attributes:
        error: Per row, max |a_fd - a_planned| over the tree coordinates (N,)
            [m/s^2 or rad/s^2].
        scale: Per row, max |a_planned| (N,) (same units).
        max_error: Largest error.
        closure: Per row, the largest closure position residual of the planned state [m].
    """

    error: np.ndarray
    scale: np.ndarray
    max_error: float
    closure: np.ndarray


def pointwise_check(plan: PlannedMotion) -> PointwiseCheck:
    """At every row, the KKT forward dynamics driven by the row's tau and f must give the
    planned tree accelerations (the result contract of docs/results.md read back through the model).

    Returns:
        Per-row errors; they are round-off (the KKT system's condition number, about
        1e3-1e4, times the accelerations' size times machine epsilon).
    """
    fd = ForwardDynamics(plan.replay)
    n = plan.n_rows
    err, scale, clo = np.empty(n), np.empty(n), np.empty(n)
    u = plan.row_efforts()
    for k in range(n):
        q, v, acc = plan.row_state(k)
        a, _ = fd.tree_acceleration(q, v, u[k])
        err[k] = float(np.max(np.abs(a - acc)))
        scale[k] = float(np.max(np.abs(acc)))
        clo[k] = fd.cid.residuals(q, v, acc).position
    return PointwiseCheck(err, scale, float(np.max(err)), clo)
