"""What a planner needs to know about a robot: the :class:`Mechanism` interface.

A mechanism with internal redundancy has ``actuated`` base actuators (efforts ``tau``),
``internal`` sliding masses (positions ``s`` along their tracks, driving forces ``f``)
and ``task`` coordinates that the motion prescribes (the end effector's pose). For a
given task motion, the efforts are affine in the slider accelerations ``sdd``::

    tau = tau_c(s, sd) + B(s) sdd        [N m]
    f   = f_c(s, sd)   + C(s) sdd        [N]

row by row along the motion: that is everything the per-step planner uses
(:meth:`Mechanism.row_affine`), and with the vectorised efforts
(:meth:`Mechanism.efforts`) everything a run needs to write its columns.

The planners read the sizes, the track half-length (``stroke``) and the affine form from
here and know nothing else of the robot. A mechanism knows nothing of planning. The
3-RRR of the source paper is one implementation (:mod:`rrr_pin.robots.three_rrr`);
others are registered by ``kind`` in :mod:`rrr_pin.robots`, also from other packages
through the entry-point group ``rrr_pin.robots`` (docs/mechanisms.md).

The members a mechanism may lack (a URDF for Pinocchio, an MJCF for MuJoCo's replay, the
scene of the meshcat viewer, a drawing for figures) raise
:class:`~rrr_pin.errors.MechanismError` by default, naming the mechanism and what it
lacks, so a command that needs one fails with one line.
"""

from __future__ import annotations

import abc
from typing import (
    Any,
    Callable,
    ClassVar,
    Dict,
    List,
    Mapping,
    NamedTuple,
    Optional,
    Protocol,
    Sequence,
    Tuple,
)

import numpy as np

from .errors import ConfigError, MechanismError, format_value

__all__ = [
    "Affine",
    "AffineForm",
    "AffineRows",
    "Mechanism",
    "MechanismRows",
    "ReplayTree",
    "RowDynamics",
    "Sizes",
    "TRAJECTORY_COORDINATES",
    "task_motion",
]


class Sizes(NamedTuple):
    """How many of each a mechanism has.

    Attributes:
        actuated: Base actuators (efforts ``tau``, columns ``tau1..``).
        internal: Sliding masses (``s``, ``sd``, ``sdd``, ``f`` columns ``s1..``).
        task: Task coordinates the motion prescribes (e.g. 3 for x, y, phi).
    """

    actuated: int
    internal: int
    task: int


class Affine(NamedTuple):
    """One row's efforts at a slider state, affine in the slider accelerations.

    ``tau = tau_c + B sdd`` and ``f = f_c + C sdd``. With a mechanism whose
    :attr:`Mechanism.diagonal_inputs` is true, ``B`` and ``C`` are the diagonals (one
    float per slider; ``actuated == internal``), else full matrices as lists of rows
    (``actuated`` rows of ``internal`` floats for B, ``internal`` rows for C).

    Attributes:
        tau_c: Efforts at zero slider acceleration [N m] (actuated,).
        B: d tau / d sdd [N m / (m/s^2)].
        f_c: Slider forces at zero slider acceleration [N] (internal,).
        C: d f / d sdd [N / (m/s^2)].
    """

    tau_c: List[float]
    B: Any
    f_c: List[float]
    C: Any


#: ``affine(k, s, sd)``: row k's :class:`Affine` form at slider state (s, sd), in plain
#: float lists (the per-step hot loop calls it once per optimised row).
AffineRows = Callable[[int, Sequence[float], Sequence[float]], Affine]


#: ``dynamics(k, s, sd)``: row k's efforts at slider state (s, sd) as a function of the
#: slider accelerations, ``efforts(sdd) -> u`` ((actuated + internal,): ``tau`` [N m]
#: then ``f`` [N]), each call by the mechanism's full model (:meth:`Mechanism.row_dynamics`).
RowDynamics = Callable[[int, Sequence[float], Sequence[float]], Callable[[np.ndarray], np.ndarray]]


class AffineForm(NamedTuple):
    """A state's efforts as affine functions of the slider accelerations sdd [m/s^2], as
    arrays: ``tau = tau0 + B @ sdd`` [N m] and ``f = f0 + C @ sdd`` [N] (B (actuated,
    internal), C (internal, internal)): what the per-step QP solves with
    (:mod:`rrr_pin.redundancy.qp`). ``kin`` is the mechanism's kinematics of the state
    (the 3-RRR's legs, :class:`~rrr_pin.robots.three_rrr.kinematics.LegKinematics`), None
    for a form assembled from its parts (a per-step row).
    """

    tau0: np.ndarray
    B: np.ndarray
    f0: np.ndarray
    C: np.ndarray
    kin: Optional[Any]


class ReplayTree(NamedTuple):
    """The closed-loop Pinocchio tree that ``rrr-pin validate`` drives through forward
    dynamics (:class:`rrr_pin.forward_dynamics.ForwardDynamics`), and the maps between a
    result table's state and the tree's (:meth:`Mechanism.replay_tree`).

    The tree's joints are revolute or prismatic (one coordinate each) and at most one
    planar joint (``x, y, cos phi, sin phi``; the 3-RRR's platform); the replay integrates
    it in minimal coordinates ``x`` (nv,), Pinocchio's velocity order with ``(x, y,
    phi)`` in place of a planar joint's four numbers.

    Attributes:
        dynamics: The tree's closed-loop inverse dynamics
            (:class:`~rrr_pin.closed_loop.ConstrainedInverseDynamics`: its ``model``,
            ``constraint_models``, kept ``rows`` and ``residuals``).
        actuated: Velocity index of each effort, (actuated + internal,) ints: the base
            actuators in ``tau`` order, then the sliders in ``f`` order.
        sliders: Velocity index of each slider's coordinate s_i, (internal,) ints.
        state: ``state(pose, twist, acc, s, sd, sdd) -> (q, v, a)``: the tree's state of
            one task state ((task,) each [m, rad; /s; /s^2]) and slider state ((internal,)
            each [m, m/s, m/s^2]); a ``KinematicsError`` for a pose out of reach.
        efforts: ``efforts(pose, twist, acc, s, sd, sdd) -> u``: the efforts of N such
            states ((N, task) and (N, internal) arrays), (N, actuated + internal):
            ``tau`` [N m] then ``f`` [N], by the model the plan was made with.
        task: ``task(x) -> pose``: the task coordinates (task,) [m, rad] of the tree at
            minimal coordinates x (nv,): where the replay's task point is.
    """

    dynamics: Any
    actuated: np.ndarray
    sliders: np.ndarray
    state: Callable[..., Tuple[np.ndarray, np.ndarray, np.ndarray]]
    efforts: Callable[..., np.ndarray]
    task: Callable[[np.ndarray], np.ndarray]


class MechanismRows(Protocol):
    """A mechanism's rows along a task motion: whatever it computes once per run
    (inverse kinematics, baseline efforts, effort coefficients). The planners read only
    the baseline; the rest is the mechanism's own, handed back to its methods."""

    @property
    def taubar(self) -> np.ndarray:
        """(N, actuated) baseline efforts [N m] (the planners' targets scale these)."""
        ...  # pragma: no cover

    @property
    def pose(self) -> np.ndarray:
        """(N, task) task coordinates of the rows [m, rad]."""
        ...  # pragma: no cover

    @property
    def twist(self) -> np.ndarray:
        """(N, task) their time derivatives [m/s, rad/s]."""
        ...  # pragma: no cover

    @property
    def acc(self) -> np.ndarray:
        """(N, task) their second derivatives [m/s^2, rad/s^2]."""
        ...  # pragma: no cover

    def take(self, index: Any) -> MechanismRows:
        """The rows ``index`` (a slice or an integer array: rows may repeat)."""
        ...  # pragma: no cover

    def concat(self, other: MechanismRows) -> MechanismRows:
        """These rows followed by ``other``'s."""
        ...  # pragma: no cover


class Mechanism(abc.ABC):
    """A planar mechanism with internal redundancy, as the planners see it.

    Subclass it, give :attr:`kind`, :attr:`sizes`, :attr:`stroke` and the three row
    methods, and register it (:func:`rrr_pin.robots.register`). A mechanism is
    immutable once built: its parameters are a frozen dataclass (:attr:`params`).

    Attributes:
        kind: Name in the registry and in ``[robot] kind``.
        diagonal_inputs: Whether B and C are diagonal at every state (slider i acts on
            effort i alone): the per-step QP then has an exact closed form per slider.
            A mechanism that claims it must mean it; a test of its own should verify it
            on states other than those it was derived on.
    """

    kind: ClassVar[str]
    diagonal_inputs: ClassVar[bool] = False

    @property
    @abc.abstractmethod
    def params(self) -> Any:
        """The mechanism's parameters (a frozen dataclass)."""

    @property
    @abc.abstractmethod
    def sizes(self) -> Sizes:
        """Actuated, internal and task sizes."""

    @property
    @abc.abstractmethod
    def stroke(self) -> float:
        """Half-length of every slider's track [m]: ``|s_i| <= stroke``."""

    @property
    def task_names(self) -> Tuple[str, ...]:
        """Names of the task coordinates (CSV columns), e.g. ``("x", "y", "phi")``."""
        return tuple(f"q{i + 1}" for i in range(self.sizes.task))

    @abc.abstractmethod
    def rows(
        self,
        times: np.ndarray,
        pose: np.ndarray,
        twist: np.ndarray,
        acc: np.ndarray,
        baseline: str = "none",
    ) -> MechanismRows:
        """The rows of a task motion: inverse kinematics, baseline, effort coefficients.

        Args:
            times: (N,) row times [s] (named in errors).
            pose: (N, task) task coordinates [m, rad].
            twist: (N, task) their time derivatives [m/s, rad/s].
            acc: (N, task) their second derivatives [m/s^2, rad/s^2].
            baseline: ``"none"`` (sliders removed) or ``"locked"`` (held at s = 0).

        Raises:
            KinematicsError: A pose unreachable or singular (with its time).
        """

    def state_rows(
        self,
        times: np.ndarray,
        pose: np.ndarray,
        twist: np.ndarray,
        acc: np.ndarray,
        baseline: str = "none",
    ) -> MechanismRows:
        """The rows of N independent states, as :meth:`rows` computes them, each checked
        on its own and none against the next: the states need not follow each other along
        a motion (``rrr-pin torques``' rows), so what :meth:`rows` checks between two
        rows (a parallel singularity crossed) is not checked.

        By default :meth:`rows` of each state alone, concatenated; a mechanism whose
        :meth:`rows` can skip its checks between rows does that on all of them at once.

        Args:
            times: (N,) times of the states [s] (named in errors).
            pose: (N, task) task coordinates [m, rad].
            twist: (N, task) their time derivatives [m/s, rad/s].
            acc: (N, task) their second derivatives [m/s^2, rad/s^2].
            baseline: ``"none"`` or ``"locked"``, as for :meth:`rows`.

        Raises:
            KinematicsError: The first state unreachable or singular (with its time).
        """
        n = int(np.shape(pose)[0])
        if n == 0:
            return self.rows(times, pose, twist, acc, baseline)
        parts = [
            self.rows(times[k : k + 1], pose[k : k + 1], twist[k : k + 1], acc[k : k + 1], baseline)
            for k in range(n)
        ]
        while len(parts) > 1:  # pairwise: each row is copied log2(N) times, not N
            parts = [
                parts[i].concat(parts[i + 1]) if i + 1 < len(parts) else parts[i]
                for i in range(0, len(parts), 2)
            ]
        return parts[0]

    @abc.abstractmethod
    def row_affine(self, rows: MechanismRows, optimised: np.ndarray) -> AffineRows:
        """The affine form of the given rows, as a function of (row, slider state).

        Args:
            rows: The run's rows (:meth:`rows`).
            optimised: Indices of the rows the function will be asked for.
        """

    @abc.abstractmethod
    def efforts(
        self, rows: MechanismRows, s: np.ndarray, sd: np.ndarray, sdd: np.ndarray
    ) -> Tuple[np.ndarray, np.ndarray]:
        """(tau, f) of every row, (N, actuated) [N m] and (N, internal) [N].

        Args:
            rows: The rows (:meth:`rows`).
            s: (N, internal) slider positions [m].
            sd: (N, internal) slider speeds [m/s].
            sdd: (N, internal) slider accelerations [m/s^2].
        """

    def efforts_before_rows(
        self, rows: MechanismRows, s: np.ndarray, sd: np.ndarray, sdd: np.ndarray
    ) -> Tuple[np.ndarray, np.ndarray]:
        """(tau, f) just before rows 1 .. N-1, each (N-1, ...) [N m], [N]: the task and
        sliders at row k+1's state while the acceleration is still row k's (the motion law
        holds row k's sdd over [t_k, t_k+1]), so these and the rows' own efforts bound the
        efforts' jumps. By default from :meth:`efforts` on rows 1 .. N-1."""
        return self.efforts(rows.take(slice(1, None)), s[1:], sd[1:], sdd[:-1])

    def effort_polynomials(self, rows: MechanismRows) -> Any:
        """The efforts of the rows as exact polynomials in each row's slider state, for
        a mechanism whose slider i acts on effort i alone (``actuated == internal``,
        B and C diagonal): a :class:`rrr_pin.robots.polynomials.EffortPolynomials` of
        the N rows. The global planner (``redundancy.method = "global"``) plans
        the mechanisms that give them.

        Args:
            rows: The rows (:meth:`rows`).

        Raises:
            MechanismError: The mechanism gives none (the default).
        """
        raise MechanismError(f"mechanism {format_value(self.kind)} gives no effort polynomials")

    def task_polynomials(self, pose: np.ndarray, twist: np.ndarray, acc: np.ndarray) -> Any:
        """:meth:`effort_polynomials` at N task states that need not be rows of a
        motion (the global planner's samples inside a step, where the task's
        acceleration jumps): no check between consecutive states.

        Args:
            pose: (N, task) task coordinates [m, rad].
            twist: (N, task) their time derivatives [m/s, rad/s].
            acc: (N, task) their second derivatives [m/s^2, rad/s^2].

        Raises:
            KinematicsError: A state out of reach or singular.
            MechanismError: The mechanism gives none (the default).
        """
        raise MechanismError(f"mechanism {format_value(self.kind)} gives no effort polynomials")

    def joint_columns(self, rows: MechanismRows, s: np.ndarray) -> Dict[str, np.ndarray]:
        """The mechanism's own columns of a result table (e.g. its joint angles [rad]),
        by name, one value per row; none by default.

        Args:
            rows: The rows (:meth:`rows`).
            s: (N, internal) the sliders' positions on them [m] (for a mechanism whose
                columns include the slider joints' own coordinates).
        """
        return {}

    def result_columns(self) -> Tuple[str, ...]:
        """The columns of a run's result table, in file order: ``t``; the task
        coordinates, their rates (suffix ``d``) and accelerations (``dd``); the
        mechanism's :meth:`joint_columns`; ``s``, ``sd``, ``sdd`` per slider; ``tau``,
        ``taubar`` per actuator; ``f`` per slider; ``phase``. (The names of the joint
        columns come from :meth:`joint_column_names`.)"""
        task = self.task_names
        act, internal = range(1, self.sizes.actuated + 1), range(1, self.sizes.internal + 1)
        return (
            ("t",)
            + task
            + tuple(c + "d" for c in task)
            + tuple(c + "dd" for c in task)
            + self.joint_column_names()
            + tuple(f"{p}{i}" for p in ("s", "sd", "sdd") for i in internal)
            + tuple(f"{p}{i}" for p in ("tau", "taubar") for i in act)
            + tuple(f"f{i}" for i in internal)
            + ("phase",)
        )

    def joint_column_names(self) -> Tuple[str, ...]:
        """Names of :meth:`joint_columns`, in file order; none by default."""
        return ()

    def summary_parameters(self) -> Dict[str, Any]:
        """``parameters.robot`` of a summary: the parameters as plain values."""
        import dataclasses

        return {
            k: list(v) if isinstance(v, tuple) else v
            for k, v in dataclasses.asdict(self.params).items()
        }

    def urdf(self) -> str:
        """The URDF text (kinematic tree with prismatic sliders and in-file loop
        closures) that Pinocchio loads.

        Raises:
            MechanismError: The mechanism has none.
        """
        raise MechanismError(f"mechanism {format_value(self.kind)} has no URDF")

    def mjcf(self, timestep: float) -> str:
        """The MJCF text of MuJoCo's replay.

        Args:
            timestep: The replay's nominal time step [s] (``opt.timestep``).

        Raises:
            MechanismError: The mechanism has none.
        """
        raise MechanismError(f"mechanism {format_value(self.kind)} has no MJCF (no MuJoCo replay)")

    def full_model(self, given: Any = None) -> Any:
        """The mechanism's own model of its full inverse dynamics, built once and handed
        to :meth:`row_dynamics` (its ``model``): a run builds it once, before its clock
        starts, and a sweep once per worker thread and robot
        (:func:`rrr_pin.sweep.cached_dynamics`). Reusing one must be exact (it keeps no
        state from one call to the next). The 3-RRR's is its closed-loop Pinocchio model
        (:class:`~rrr_pin.robots.three_rrr.dynamics.RRRDynamics`).

        By default None: the mechanism has no model of its own (its :meth:`row_dynamics`
        builds what it needs), and ``given`` is ignored.

        Args:
            given: A model built before (e.g. the ``dynamics`` of
                :func:`rrr_pin.run.run`), returned when it is this mechanism's; None to
                build one.

        Raises:
            ValueError: ``given`` is not a model of this mechanism.
        """
        return None

    def row_dynamics(self, rows: MechanismRows, model: Any = None) -> RowDynamics:
        """The full inverse dynamics of the rows, one state at a time: what the paper's
        per-step method (``redundancy.method = "slsqp"``) evaluates at every iterate,
        instead of the affine form or the polynomials.

        By default on :meth:`replay_tree`: the tree's state of row k at (s, sd) and zero
        slider accelerations, computed once per (k, s, sd); each call puts ``sdd`` in the
        sliders' accelerations (the tree's other coordinates follow the task alone: the
        sliders are internal) and solves the closed-loop inverse dynamics (Pinocchio's
        ``rnea``, the closures' Jacobian and one solve for their forces).

        Args:
            rows: The rows (:meth:`rows`).
            model: The mechanism's :meth:`full_model`, when built before (None: built
                here if the mechanism has one; the default ignores it).

        Raises:
            MechanismError: The mechanism has no full model (the default without a
                replay tree).
        """
        try:
            tree = self.replay_tree()
        except MechanismError as e:
            raise MechanismError(
                f"mechanism {format_value(self.kind)} gives no full inverse dynamics (it has "
                "no replay tree)"
            ) from e
        sliders = tree.sliders
        solve = tree.dynamics.solve
        pose, twist, acc = rows.pose, rows.twist, rows.acc
        zero = np.zeros(len(sliders))

        def at(k: int, s: Sequence[float], sd: Sequence[float]) -> Callable[..., np.ndarray]:
            q, v, a0 = tree.state(pose[k], twist[k], acc[k], s, sd, zero)

            def efforts(sdd: np.ndarray) -> np.ndarray:
                a = a0.copy()
                a[sliders] = sdd
                return solve(q, v, a).u

            return efforts

        return at

    def replay_tree(self) -> ReplayTree:
        """The closed-loop tree of :meth:`urdf` that ``rrr-pin validate`` replays a run on
        (forward dynamics driven by the planned efforts), with the maps between a result
        table's state and the tree's (:class:`ReplayTree`).

        Raises:
            MechanismError: The mechanism has none.
        """
        raise MechanismError(
            f"mechanism {format_value(self.kind)} has no replay tree (no forward-dynamics "
            "replay for rrr-pin validate)"
        )

    def baseline_replay_tree(self, kind: str) -> ReplayTree:
        """The replay tree of the run's *baseline* robot (``rrr-pin track`` drives it
        with its sliders locked at s = 0): for ``"locked"`` the mechanism's own
        :meth:`replay_tree` (the masses present, held), for ``"none"`` the tree of the
        mechanism without its sliding masses. Its ``efforts`` at s = sd = sdd = 0 must be
        the rows' ``taubar``.

        By default :meth:`replay_tree` for ``"locked"``; a mechanism that can remove its
        masses gives ``"none"``.

        Args:
            kind: ``"none"`` or ``"locked"`` (``redundancy.baseline``).

        Raises:
            MechanismError: The mechanism has no such tree (the default for ``"none"``).
        """
        if kind == "locked":
            return self.replay_tree()
        raise MechanismError(
            f"mechanism {format_value(self.kind)} has no replay tree of baseline "
            f"{format_value(kind)} (no torque-limited tracking for rrr-pin track)"
        )

    # -- the meshcat viewer's scene (rrr-pin viz); a mechanism without one lacks them ----

    def tree_configurations(self, columns: Mapping[str, np.ndarray]) -> np.ndarray:
        """The configuration q of the Pinocchio tree of :meth:`urdf` at each row of a
        result table (its joint angles [rad], slider positions [m] and, for a tree that
        has one, the end effector's placement), (N, nq).

        Args:
            columns: A result table's columns by name (:meth:`result_columns`), the
                numeric ones as (N,) float arrays.

        Raises:
            MechanismError: The mechanism has no viewer scene.
            KinematicsError: A row cannot be placed (naming its time).
        """
        raise _no_scene(self, "tree configurations")

    def base_points(self) -> np.ndarray:
        """Where each base actuator sits in the plane, (actuated, 2) [m] (the viewer's
        torque discs are centred there).

        Raises:
            MechanismError: The mechanism has no viewer scene.
        """
        raise _no_scene(self, "base points")

    def workspace_points(self, columns: Mapping[str, np.ndarray]) -> np.ndarray:
        """Points of the plane the robot covers along the rows of a result table
        (base, joints, track ends, path), (M, 2) [m]: what the viewer's camera frames.

        Args:
            columns: As :meth:`tree_configurations`.

        Raises:
            MechanismError: The mechanism has no viewer scene.
        """
        raise _no_scene(self, "workspace points")

    def visual_width(self) -> float:
        """Width of the links in the URDF's visual geometry [m]: the viewer draws the
        path that far above the links and the torque discs below them.

        Raises:
            MechanismError: The mechanism has no viewer scene.
        """
        raise _no_scene(self, "visual width")

    def torque_marker_radius(self) -> float:
        """Radius [m] of the viewer's torque disc at an actuator's peak |tau| of the run
        (the disc's radius scales with |tau_i|).

        Raises:
            MechanismError: The mechanism has no viewer scene.
        """
        raise _no_scene(self, "torque marker radius")


def _no_scene(mechanism: Mechanism, what: str) -> MechanismError:
    """The refusal of a viewer member a mechanism lacks."""
    return MechanismError(
        f"mechanism {format_value(mechanism.kind)} has no {what} (no meshcat scene for rrr-pin viz)"
    )


#: The coordinates a trajectory gives, in its pose columns: the platform's or end
#: effector's position and orientation (a robot's task is some of them).
TRAJECTORY_COORDINATES = ("x", "y", "phi")


def task_motion(
    robot: Mechanism, samples: Any, rows: Optional[slice] = None
) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(pose, twist, acc) of a trajectory's samples in the robot's task coordinates.

    A trajectory samples (x, y, phi); a robot whose task is (x, y) takes those two, and
    the motion must then keep phi at 0 (a robot without an orientation cannot follow one).

    Args:
        robot: The mechanism (its ``task_names``, a subset of
            :data:`TRAJECTORY_COORDINATES`).
        samples: The trajectory's samples (``pose``, ``twist``, ``acc``, (N, 3)).
        rows: The rows to take (all when None).

    Raises:
        ConfigError: The motion turns phi for a robot without it (key
            ``trajectory.phi``, with the first such time when the samples have times).
    """
    sl = slice(None) if rows is None else rows
    pose, twist, acc = samples.pose[sl], samples.twist[sl], samples.acc[sl]
    task = robot.task_names
    if task == TRAJECTORY_COORDINATES:
        return pose, twist, acc
    try:
        cols = [TRAJECTORY_COORDINATES.index(c) for c in task]
    except ValueError:
        raise ConfigError(
            f"mechanism {format_value(robot.kind)}'s task {list(task)} is not made of the "
            f"trajectory's coordinates {list(TRAJECTORY_COORDINATES)}",
            key="robot.kind",
        ) from None
    rest = [j for j in range(len(TRAJECTORY_COORDINATES)) if j not in cols]
    moved = np.any(pose[:, rest] != 0.0, axis=1) | np.any(twist[:, rest] != 0.0, axis=1)
    moved |= np.any(acc[:, rest] != 0.0, axis=1)
    if np.any(moved):
        k = int(np.argmax(moved))
        t = getattr(samples, "t", None)
        when = f" at t = {format_value(float(t[sl][k]))} s" if t is not None else ""
        names = ", ".join(TRAJECTORY_COORDINATES[j] for j in rest)
        raise ConfigError(
            f"mechanism {format_value(robot.kind)} has no {names}: the motion gives "
            f"{names} = {format_value(float(pose[k, rest[0]]))}{when}; keep it 0",
            key="trajectory.phi",
        )
    return pose[:, cols], twist[:, cols], acc[:, cols]
