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
    Mapping,
    Optional,
    Sequence,
    Tuple,
)

import numpy as np

from .errors import ConfigError, KinematicsError, MechanismError, format_value
from .mechanism_types import (
    Affine,
    AffineForm,
    AffineRows,
    MechanismRows,
    MujocoReplay,
    PointFault,
    ReplayTree,
    RowDynamics,
    SingularityMeasure,
    Sizes,
    indexed_measures,
)

__all__ = [
    "Affine",
    "AffineForm",
    "AffineRows",
    "Mechanism",
    "MechanismRows",
    "MujocoReplay",
    "PointFault",
    "ReplayTree",
    "RowDynamics",
    "SingularityMeasure",
    "Sizes",
    "TRAJECTORY_COORDINATES",
    "indexed_measures",
    "task_motion",
]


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

    @property
    def angular_radius(self) -> float:
        """The length that turns the task's angular acceleration into a linear one where
        a rule mixes them [m]: a motion file without a ``phase`` column optimises a row
        where ``|(xdd, ydd)|`` or ``|phidd| * angular_radius`` exceeds
        ``[trajectory] accel_threshold`` (:class:`rrr_pin.motion_file.MotionTrajectory`).

        The 3-RRR's is its platform radius (the pivots' tangential acceleration); the
        ``urdf`` kind's, with a task with phi, the farthest point of the task frame's
        body (its joints and frames) from the task frame in the plane. By default 0.0,
        right for a task without phi (the five-bar's x, y: its phidd is 0); a mechanism
        whose task has phi gives a length of its own (else its rows count as
        accelerating on their linear acceleration alone).
        """
        return 0.0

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

    def task_point_fault(
        self,
        pose: np.ndarray,
        times: Optional[np.ndarray] = None,
        crossing: bool = True,
    ) -> Optional[PointFault]:
        """The first fault of N task points in path order, or None: what a waypoint or
        DXF path (its points every 1 mm) and a motion file (its rows and the cuts between
        them) are checked with before a run, each caller naming where its point is (the
        waypoint segment, the drawing entity, the file's row).

        A point out of reach or singular comes first (the first such point); else, with
        ``crossing``, the first singularity crossed between two consecutive points that
        pass (a thin set the points step over: a determinant's sign changes). Only the
        task's position matters: the points are checked at rest.

        By default on :meth:`rows` at rest (zero rates), which checks both: one call when
        the points pass; on a refusal, the refused point alone by :meth:`state_rows`
        tells a point's fault from a step's, and the rows restart from that point to look
        for a point's fault further on. A crossing's ``error`` then carries the rows'
        message. The 3-RRR and the five-bar override it with their closed-form checks in
        one vectorised pass (without computing any effort).

        Args:
            pose: (N, task) task coordinates of the points [m, rad], in path order.
            times: (N,) their times [s], strictly increasing, when they have them (a
                motion file's rows and cuts): the default hands them to :meth:`rows`,
                whose messages may name them; else the points' indices stand for them.
            crossing: Also look for a singularity crossed between consecutive points
                (False: the points are independent).

        Returns:
            The first fault, or None when every point (and step) passes.
        """
        pose = np.asarray(pose, dtype=float)
        n = int(pose.shape[0])
        t = np.arange(n, dtype=float) if times is None else np.asarray(times, dtype=float)
        zero = np.zeros_like(pose)
        first: Optional[PointFault] = None
        start = 0
        while start < n:
            try:
                self.rows(t[start:], pose[start:], zero[start:], zero[start:])
                break
            except KinematicsError as e:
                k = start + _fault_index(e, t[start:], pose[start:])
                refused = e
            try:
                self.state_rows(t[k : k + 1], pose[k : k + 1], zero[k : k + 1], zero[k : k + 1])
            except KinematicsError as alone:
                return PointFault(k, _timeless(alone))
            if k == start:  # the rows' first point is checked as on its own: cannot pass
                return PointFault(k, _timeless(refused))
            if crossing and first is None:
                first = PointFault(
                    k,
                    type(refused)(
                        f"mechanism {format_value(self.kind)}'s rows refuse the step from the "
                        f"point before: {refused._message}",
                        leg=refused.leg,
                        pose=refused.pose,
                    ),
                    True,
                )
            start = k  # on from the point that passes alone: a point's fault may follow
        return first

    def singularity_measures(self, rows: MechanismRows) -> Tuple[SingularityMeasure, ...]:
        """How far each of the rows is from each of the mechanism's singularities: the
        measures its :meth:`rows` check against their limits, one
        :class:`SingularityMeasure` each (larger is farther, 0 at the singularity; every
        row of ``rows`` is at or above each limit, or :meth:`rows` would have refused it).

        Args:
            rows: The rows (:meth:`rows`).

        Raises:
            MechanismError: The mechanism gives none (the default).
        """
        raise MechanismError(f"mechanism {format_value(self.kind)} gives no singularity measures")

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

    def recompute_columns(
        self,
        times: np.ndarray,
        pose: np.ndarray,
        twist: np.ndarray,
        acc: np.ndarray,
        s: np.ndarray,
        sd: np.ndarray,
        sdd: np.ndarray,
        baseline: str = "none",
    ) -> Tuple[np.ndarray, Optional[str]]:
        """The columns a result table derives from its state, recomputed from each row's
        own state (what ``rrr-pin validate`` compares with the table): the
        :meth:`joint_columns` [rad or m], then ``taubar`` and ``tau`` per actuator [N m]
        and ``f`` per slider [N] (:func:`rrr_pin.validation.recomputed_columns`' order).

        By default by :meth:`state_rows` (each row alone: a table's rows are judged one by
        one, what the run checked between rows is its own business), :meth:`efforts` and
        :meth:`joint_columns`, the run's model; a mechanism with a second route to its
        efforts (the 3-RRR's per-call Pinocchio model) recomputes them on that.

        Args:
            times: (N,) row times [s] (named in the failure).
            pose: (N, task) task coordinates [m, rad].
            twist: (N, task) their time derivatives [m/s, rad/s].
            acc: (N, task) their second derivatives [m/s^2, rad/s^2].
            s: (N, internal) slider positions [m].
            sd: (N, internal) slider speeds [m/s].
            sdd: (N, internal) slider accelerations [m/s^2].
            baseline: ``"none"`` or ``"locked"`` (``redundancy.baseline``, for taubar).

        Returns:
            ``(values, failure)``: the (N, columns) values (NaN where not recomputed), and
            None, or one line saying which row's state cannot be recomputed and why (the
            values are then not to be compared).
        """
        from .errors import KinematicsError

        n = int(np.shape(pose)[0])
        n_cols = len(self.joint_column_names()) + 2 * self.sizes.actuated + self.sizes.internal
        try:
            rows = self.state_rows(times, pose, twist, acc, baseline)
        except KinematicsError as e:
            return np.full((n, n_cols), np.nan), f"a row's state cannot be recomputed: {e}"
        tau, f = self.efforts(rows, s, sd, sdd)
        jc = self.joint_columns(rows, s)
        joints = [jc[c] for c in self.joint_column_names()]
        return np.column_stack([*joints, rows.taubar, tau, f]), None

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

    def mujoco_replay(
        self,
        mujoco: Any,
        tree: ReplayTree,
        q: np.ndarray,
        v: np.ndarray,
        timestep: float,
        solref: Optional[Tuple[float, float]] = None,
        solimp: Optional[Sequence[float]] = None,
    ) -> Optional[MujocoReplay]:
        """MuJoCo's replay model of a mechanism that builds its own
        (:class:`MujocoReplay`), at the replay tree's initial state.

        None by default: MuJoCo's replay then reads the MJCF of :meth:`mjcf` by name
        (:mod:`rrr_pin.mujoco_model`, docs/mechanisms.md), with the MJCF's own closure
        softness. The 3-RRR builds its own (its closures' softness set per call).

        Args:
            mujoco: The ``mujoco`` module.
            tree: The run's replay tree (:meth:`replay_tree`).
            q: The tree's configuration at the replay's start (nq,) [rad, m].
            v: Its velocity (nv,) [rad/s, m/s].
            timestep: The replay's nominal step [s] (``dt / substeps``).
            solref: Loop-closure (timeconst [s], dampratio) asked for, or None.
            solimp: Loop-closure impedance asked for, or None (the mechanism's default).
        """
        return None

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


def _fault_index(error: KinematicsError, times: np.ndarray, pose: np.ndarray) -> int:
    """Which of the points an error of :meth:`Mechanism.rows` is about: the one at its
    time, else at its pose, else the first."""
    if error.time is not None:
        hit = np.flatnonzero(times == error.time)
        if hit.size:
            return int(hit[0])
    if error.pose is not None and len(error.pose) == pose.shape[1]:
        hit = np.flatnonzero(np.all(pose == np.asarray(error.pose), axis=1))
        if hit.size:
            return int(hit[0])
    return 0


def _timeless(error: KinematicsError) -> KinematicsError:
    """The error without its time (a point's caller names where and when)."""
    return type(error)(error._message, leg=error.leg, pose=error.pose)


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
