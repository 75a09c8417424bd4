"""The records the :class:`~rrr_pin.mechanism.Mechanism` interface speaks in: its sizes,
a row's affine form, the replay tree and MuJoCo replay it hands to the replays, the first
fault of a path's points, and the protocol of its rows. Re-exported by
:mod:`rrr_pin.mechanism`, where they are documented with the members that return them.
"""

from __future__ import annotations

from typing import Any, Callable, Dict, List, NamedTuple, Optional, Protocol, Sequence, Tuple

import numpy as np

from .errors import KinematicsError

__all__ = [
    "Affine",
    "AffineForm",
    "AffineRows",
    "MechanismRows",
    "MujocoReplay",
    "PointFault",
    "ReplayTree",
    "RowDynamics",
    "SingularityMeasure",
    "Sizes",
    "indexed_measures",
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


class SingularityMeasure(NamedTuple):
    """One measure of how far a mechanism's rows are from one of its singularities,
    dimensionless, on one convention for every mechanism: larger is farther, 0 at the
    singularity, and a row whose value falls below ``limit`` is the one the mechanism's
    :meth:`~rrr_pin.mechanism.Mechanism.rows` refuse (with a serial or parallel
    singularity error). A measure given as a condition number ``cond`` is reported as
    ``1 / cond`` (its limit ``1 / cond_max``).

    Attributes:
        name: Its name in a summary, e.g. ``"serial1"`` (leg 1), ``"parallel"``.
        kind: ``"serial"`` (a chain stretched or folded: an actuator loses its hold on
            the task) or ``"parallel"`` (the task gains a motion the actuators do not
            hold).
        values: (N,) the measure at each row [-].
        limit: The value below which a row is refused [-].
        definition: What it is, as a formula (e.g. ``"|sin(beta1 - theta1)|"``).
    """

    name: str
    kind: str
    values: np.ndarray
    limit: float
    definition: str


def indexed_measures(
    prefix: str, kind: str, values: np.ndarray, limit: float, definition: str
) -> List[SingularityMeasure]:
    """One :class:`SingularityMeasure` per column of ``values`` (e.g. one per leg): named
    ``prefix1``, ``prefix2``, ..., each definition ``definition`` with ``{i}`` the
    column's 1-based number.

    Args:
        prefix: The names' stem (``"serial"``).
        kind: ``"serial"`` or ``"parallel"``.
        values: (N, k) the measures at the rows [-].
        limit: Their common limit [-].
        definition: The formula, with ``{i}`` (e.g. ``"|sin(beta{i} - theta{i})|"``).
    """
    return [
        SingularityMeasure(
            f"{prefix}{i + 1}", kind, values[:, i], limit, definition.format(i=i + 1)
        )
        for i in range(values.shape[1])
    ]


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
        massless_sliders: Whether the sliders carry no inertia (a robot with its sliding
            masses at 0 kg): the forward dynamics of the whole tree is then singular, so
            :class:`~rrr_pin.forward_dynamics.ForwardDynamics` refuses it unless its
            caller locks the sliders (``track``'s baseline).
        owner: The mechanism's own model the tree was made from (the 3-RRR's per-call
            :class:`~rrr_pin.robots.three_rrr.dynamics.RRRDynamics`), or None; only
            for callers of the older API (:attr:`rrr_pin.simulation.PlannedMotion.dyn`).
    """

    dynamics: Any
    actuated: np.ndarray
    sliders: np.ndarray
    state: Callable[..., Tuple[np.ndarray, np.ndarray, np.ndarray]]
    efforts: Callable[..., np.ndarray]
    task: Callable[[np.ndarray], np.ndarray]
    massless_sliders: bool = False
    owner: Any = None


class MujocoReplay(NamedTuple):
    """A mechanism's compiled MuJoCo model, at the replay's initial state, and how
    ``rrr-pin validate`` drives and reads it (:meth:`Mechanism.mujoco_replay`).

    Attributes:
        model: The ``mujoco.MjModel``.
        data: Its ``mujoco.MjData``, at the tree's initial state (``mj_forward`` run).
        actuators: Motor ids of the efforts, ``tau`` then ``f`` ((actuated + internal,)).
        read: ``read() -> (pose, s, gap)`` at the data's current state: the task
            coordinates (task,) [m, rad], the slider positions (internal,) [m] and the
            largest loop-closure gap [m].
        settings: What the model was built with (JSON-serialisable; validation.json's
            ``mujoco.settings`` after the stepping's own): e.g. ``solref``, ``solimp``,
            ``solver``, ``solver_tolerance``.
        build_time_s: Wall time of building and compiling the model [s].
    """

    model: Any
    data: Any
    actuators: List[int]
    read: Callable[[], Tuple[np.ndarray, np.ndarray, float]]
    settings: Dict[str, Any]
    build_time_s: float


class PointFault(NamedTuple):
    """The first fault of N task points in path order (:meth:`Mechanism.task_point_fault`).

    Attributes:
        point: The point (0-based among the N) that is out of reach or singular, or, when
            ``crossed``, the point reached by a singularity crossed from point
            ``point - 1`` (both of which pass on their own; ``point >= 1``).
        error: The inverse kinematics' error, without a time (the caller names where the
            point is): its type (``UnreachablePoseError``, ``SerialSingularityError``,
            ``ParallelSingularityError``), leg and pose. When ``crossed``, its type is the
            singularity crossed and its message says what changed between the two points
            (the 3-RRR's: ``"det of the platform Jacobian changes sign"``), which the
            caller puts in its own sentence ("the path crosses a parallel singularity
            (...)").
        crossed: Whether the fault lies between points ``point - 1`` and ``point``.
    """

    point: int
    error: KinematicsError
    crossed: bool = False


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
