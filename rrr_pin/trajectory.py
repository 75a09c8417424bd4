"""Reference trajectories of the platform: speed profiles, orientation and phases on a path.

Three layers, all numpy and all exact (closed-form, no numerical differentiation):

* **Path** (:mod:`rrr_pin.paths`, its names re-exported here) -- a planar curve
  parametrised by its arc length ``u`` [m]. It is a chain of
  :class:`Segment` (straight line) and :class:`Arc` (circular arc) pieces; for arc-length
  parametrisation ``p'(u)`` is the unit tangent and ``p''(u)`` the curvature vector
  (pointing to the centre of curvature, magnitude 1 / radius).
* **Speed profile** (:mod:`rrr_pin.profiles`, with the orientation profile; re-exported
  here) -- :class:`SpeedProfile` gives ``u(t)``, ``udot(t)``, ``uddot(t)``:
  a ramp from rest to the cruise speed over ``ramp_time``, cruise, and a symmetric ramp
  to rest that ends exactly at ``u = L``. The ramp is ``"linear"`` (constant
  acceleration) or ``"quintic"`` (speed on a 3-4-5 "smootherstep" polynomial in time,
  zero acceleration at both ends of the ramp).
* **Orientation** -- constant ``phi``, or an :class:`OrientationProfile` phi(u): a C2
  chain of 3-4-5 blends in the arc length (waypoint paths turn the platform along each
  straight part).
* **Trajectory** -- :class:`Trajectory` combines them by the chain rule
  (``v = p' udot``, ``a = p'' udot^2 + p' uddot``; ``phid = phi' udot``,
  ``phidd = phi'' udot^2 + phi' uddot``) and labels each instant with a phase (see
  :data:`PHASES`).

The paper's reference trajectory (docs/conventions.md) is :func:`rounded_square`.
:func:`from_params` builds the configured motion from
:class:`~rrr_pin.params.TrajectoryParams`, whatever its kind: the built-in square, polygon
and circle here, waypoint paths
(:mod:`rrr_pin.waypoints`), DXF drawings (:mod:`rrr_pin.dxf_path`) and motion files
(:mod:`rrr_pin.motion_file`), all with the interface of :class:`Trajectory`.

Rounded-square layout (``direction = "ccw"``, default numbers in parentheses): with
``p1 = start`` (1, 0.4), ``r = corner_radius`` (0.025), ``d = speed * ramp_time / 2``
(0.02, the ramp distance) and ``a = side`` (0.17), the sharp-cornered square is
``[x1 - a, x1] x [y1 - d - r, y1 - d - r + a]`` ((0.83, 1.0) x (0.355, 0.525)), i.e. p1
lies on its right side, ``d`` above the exit of the bottom-right corner arc. The path
runs: up the right side from p1 to the top-right corner (``a - 2r - d``), the top side
right to left, the left side downwards, the bottom side left to right (each ``a - 2r``),
with the four corner arcs turned to the left in between (top-right, top-left,
bottom-left, bottom-right), then the last ``d`` up the right side back to p1. So the
speed ramp-down starts exactly at the exit of the last corner and ends at p1.
``direction = "cw"`` is the mirror image about the vertical line ``x = x1`` (first
motion still along +y, corners turned to the right). Length ``4 (a - 2r) + 2 pi r``
(0.48 + 0.05 pi = 0.6371 m), duration ``L / speed + ramp_time`` (3.3854 s).

Errors: invalid geometry or parameters raise :class:`~rrr_pin.errors.ConfigError`;
evaluating a path outside ``[0, L]`` or at a non-finite time raises ``ValueError``
(a programming error of the caller, not a user error).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, Mapping, NamedTuple, Optional, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ConfigError, SerialSingularityError
from .errors import format_value as _fv
from .mechanism import Mechanism, task_motion
from .params import MAX_ROWS, RobotParams, TrajectoryParams
from .paths import (
    Arc,
    FloatArray,
    Path,
    PathPoint,
    Piece,
    Segment,
    circle,
    polygon,
    rounded_square,
)

# the profiles are their own module; re-exported here
from .profiles import RAMP_SHAPES, OrientationProfile, ProfilePoint, SpeedProfile

__all__ = [
    "Arc",
    "MOTION_KINDS",
    "MotionBuilder",
    "MotionRobot",
    "OrientationProfile",
    "PHASES",
    "Path",
    "PathPoint",
    "Piece",
    "ProfilePoint",
    "RAMP_SHAPES",
    "Segment",
    "SpeedProfile",
    "Trajectory",
    "TrajectoryPoint",
    "TrajectorySamples",
    "check_path_reachable",
    "circle",
    "from_params",
    "grid_steps",
    "path_from_params",
    "path_mechanism",
    "polygon",
    "register_motion_kind",
    "rounded_square",
    "three_rrr_params",
]

#: Phase labels of :meth:`Trajectory.phase`: ``"ramp"`` while the speed ramps up or down,
#: ``"corner"`` on an arc outside the ramps, ``"cruise"`` on a straight at constant speed,
#: ``"rest"`` before t = 0 and after the end of the motion.
PHASES: Tuple[str, ...] = ("ramp", "corner", "cruise", "rest")

# -------------------------------------------------------------------------- trajectory


class TrajectoryPoint(NamedTuple):
    """Platform state at one instant.

    Attributes:
        t: Time [s].
        pose: (x, y, phi) [m, m, rad].
        twist: (xd, yd, phid) [m/s, m/s, rad/s].
        acc: (xdd, ydd, phidd) [m/s^2, m/s^2, rad/s^2].
        phase: One of :data:`PHASES`.
    """

    t: float
    pose: FloatArray
    twist: FloatArray
    acc: FloatArray
    phase: str


class TrajectorySamples(NamedTuple):
    """Platform states at N instants.

    Attributes:
        t: Times (N,) [s].
        pose: (x, y, phi) per row, (N, 3) [m, m, rad].
        twist: (xd, yd, phid) per row, (N, 3) [m/s, m/s, rad/s].
        acc: (xdd, ydd, phidd) per row, (N, 3) [m/s^2, m/s^2, rad/s^2].
        phase: Phase label per row, (N,) array of str (see :data:`PHASES`).
    """

    t: FloatArray
    pose: FloatArray
    twist: FloatArray
    acc: FloatArray
    phase: NDArray[np.str_]


@dataclass(frozen=True)
class Trajectory:
    """A path travelled with a speed profile; constant orientation or phi(u).

    Phases per instant: ``"ramp"`` while the speed ramps (see
    :meth:`SpeedProfile.in_ramp`), else ``"corner"`` while on an arc, else ``"ramp"``
    while the orientation turns on a straight (the platform accelerates angularly), else
    ``"cruise"`` during the motion (a straight at constant speed and orientation),
    ``"rest"`` for ``t < 0`` and ``t > T``. At rest the platform sits at the path's start
    (t < 0) or end (t > T) with zero velocity and acceleration.

    With an :class:`OrientationProfile` the orientation follows the chain rule:
    ``phid = phi'(u) udot``, ``phidd = phi''(u) udot^2 + phi'(u) uddot``.

    Attributes:
        path: The geometric path.
        profile: Speed profile; its ``length`` must equal ``path.length``.
        dt: Default time step of :meth:`time_grid` [s].
        phi: Constant platform orientation [rad] (when ``orientation`` is None).
        orientation: Orientation along the path, phi(u); None for constant ``phi``.
        info: What the trajectory is (summary.json's ``"motion"``): kind, files, ...

    Raises:
        ConfigError: Path and profile (or orientation) lengths differ, or bad ``dt`` /
            ``phi``.
    """

    path: Path
    profile: SpeedProfile
    dt: float = 0.005
    phi: float = 0.0
    orientation: Optional[OrientationProfile] = None
    info: Mapping[str, Any] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        if abs(self.profile.length - self.path.length) > 1e-12 * max(1.0, self.path.length):
            raise ConfigError(
                f"speed profile length {_fv(self.profile.length)} m differs from "
                f"the path length {_fv(self.path.length)} m"
            )
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ConfigError(
                f"must be a finite number > 0, got {_fv(self.dt)}", key="trajectory.dt"
            )
        if not math.isfinite(self.phi):
            raise ConfigError(f"trajectory orientation phi must be finite, got {_fv(self.phi)}")
        if self.orientation is not None and abs(self.orientation.length - self.path.length) > (
            1e-9 * max(1.0, self.path.length)
        ):
            raise ConfigError(
                f"orientation profile length {_fv(self.orientation.length)} m "
                f"differs from the path length {_fv(self.path.length)} m"
            )

    @classmethod
    def build(
        cls,
        path: Path,
        speed: float,
        ramp_time: float,
        ramp: str = "linear",
        dt: float = 0.005,
        phi: float = 0.0,
        orientation: Optional[OrientationProfile] = None,
        info: Optional[Mapping[str, Any]] = None,
    ) -> Trajectory:
        """Trajectory along ``path`` with a speed profile fitted to its length.

        Args:
            path: The path.
            speed: Cruise speed [m/s].
            ramp_time: Ramp duration [s].
            ramp: ``"linear"`` or ``"quintic"``.
            dt: Default time step [s].
            phi: Constant orientation [rad] (when ``orientation`` is None).
            orientation: Orientation along the path, phi(u).
            info: Description for summary.json.
        """
        return cls(
            path,
            SpeedProfile(path.length, speed, ramp_time, ramp),
            dt=dt,
            phi=phi,
            orientation=orientation,
            info=dict(info or {}),
        )

    @classmethod
    def from_params(cls, params: TrajectoryParams) -> Trajectory:
        """The configured built-in trajectory (``params.path``: square, polygon or circle)."""
        return cls.build(
            path_from_params(params),
            params.speed,
            params.ramp_time,
            params.ramp,
            dt=params.dt,
            phi=params.phi,
            info={"kind": params.path},
        )

    @property
    def end_pose(self) -> FloatArray:
        """Pose (x, y, phi) where the motion ends and the platform rests [m, m, rad]."""
        return self.sample_many([self.duration]).pose[0]

    @property
    def duration(self) -> float:
        """End of the motion T [s]."""
        return self.profile.duration

    @property
    def start(self) -> Tuple[float, float]:
        """Start point of the path (p1 for the rounded square) [m]."""
        return self.path.start

    @property
    def breakpoints(self) -> FloatArray:
        """Sorted times [s] where the path piece or the profile interval changes.

        Includes 0, ramp_time, T - ramp_time, T and the time of every interior path join;
        the acceleration may jump there (curvature or linear-ramp discontinuities).
        """
        times = [0.0, self.profile.ramp_time, self.profile.cruise_end, self.duration]
        times += [self.profile.time_at(float(u)) for u in self.path.breaks[1:-1]]
        return np.unique(np.asarray(times))

    def time_grid(self, dt: Optional[float] = None) -> FloatArray:
        """Times t_k = k dt for k = 0 .. K, K the first index with K dt >= T.

        Computed as integer times dt (not accumulated sums), so grids are reproducible.

        Args:
            dt: Time step [s]; default ``self.dt``.

        Returns:
            Array (K + 1,) [s]; the last row may lie past T (platform at rest).
        """
        step = self.dt if dt is None else float(dt)
        if not (math.isfinite(step) and step > 0):
            raise ConfigError(f"must be a finite number > 0, got {_fv(dt)}", key="trajectory.dt")
        return np.arange(grid_steps(self.duration, step) + 1, dtype=float) * step

    def phase(self, t: ArrayLike) -> NDArray[np.str_]:
        """Phase label per time (vectorised), see the class docstring.

        Args:
            t: Time [s], scalar or array.

        Returns:
            Array of str of the shape of ``t``.
        """
        tt = np.asarray(t, dtype=float)
        u = self.profile.evaluate(tt).u
        moving = (tt >= 0.0) & (tt <= self.duration)
        out = np.where(self.path.is_arc(u), "corner", "cruise").astype("<U6")
        if self.orientation is not None:
            out[(out == "cruise") & self.orientation.turning(u)] = "ramp"
        out[self.profile.in_ramp(tt)] = "ramp"
        out[~moving] = "rest"
        return out

    def sample_many(self, t: ArrayLike) -> TrajectorySamples:
        """Exact platform pose, twist and acceleration at the times ``t`` (vectorised).

        Args:
            t: Times [s], 1-D array (a scalar is treated as one row).

        Returns:
            :class:`TrajectorySamples` with N = len(t) rows.

        Raises:
            ValueError: A time is not finite.
        """
        tt = np.atleast_1d(np.asarray(t, dtype=float)).ravel()
        prof = self.profile.evaluate(tt)
        pp = self.path.evaluate(prof.u)
        n = tt.shape[0]
        ud = prof.udot[:, None]
        udd = prof.uddot[:, None]
        pos = pp.p.copy()
        vel = pp.dp * ud
        acc = pp.ddp * ud**2 + pp.dp * udd
        after = tt > self.duration
        before = tt < 0.0
        pos[after] = self.path.end
        pos[before] = self.path.start
        vel[after | before] = 0.0
        acc[after | before] = 0.0
        if self.orientation is None:
            phi, phid, phidd = np.full(n, self.phi), np.zeros(n), np.zeros(n)
        else:
            phi, dphi, ddphi = self.orientation.evaluate(prof.u)
            phid = dphi * prof.udot
            phidd = ddphi * prof.udot**2 + dphi * prof.uddot
            phid[after | before] = 0.0
            phidd[after | before] = 0.0
        pose = np.column_stack([pos, phi])
        twist = np.column_stack([vel, phid])
        accel = np.column_stack([acc, phidd])
        return TrajectorySamples(tt, pose, twist, accel, self.phase(tt))

    def sample(self, t: float) -> TrajectoryPoint:
        """Exact platform state at one time ``t`` [s].

        Returns:
            :class:`TrajectoryPoint` with (3,) arrays ``pose``, ``twist``, ``acc``
            [m, m, rad], [m/s, m/s, rad/s], [m/s^2, m/s^2, rad/s^2] and the phase.
        """
        s = self.sample_many([float(t)])
        return TrajectoryPoint(float(s.t[0]), s.pose[0], s.twist[0], s.acc[0], str(s.phase[0]))

    def sample_grid(self, dt: Optional[float] = None) -> TrajectorySamples:
        """:meth:`sample_many` on :meth:`time_grid` (``dt`` [s], default ``self.dt``)."""
        return self.sample_many(self.time_grid(dt))


def grid_steps(duration: float, step: float) -> int:
    """The first K with K step >= duration (the last row of a time grid), bounded.

    ceil(duration / step) is off by at most one either way (rounding of the quotient),
    so a few bounded corrections give K exactly.

    Args:
        duration: End of the motion T [s].
        step: Time step dt [s], > 0.

    Raises:
        ConfigError: The grid would have more than :data:`~rrr_pin.params.MAX_ROWS` rows
            (naming ``trajectory.dt``).
    """
    ratio = duration / step
    if not (math.isfinite(ratio) and ratio + 2.0 <= MAX_ROWS):
        raise ConfigError(
            f"{_fv(step)} s gives about {ratio + 2.0:.3g} rows over the {duration:.6g} s "
            f"motion; at most {MAX_ROWS:,} rows",
            key="trajectory.dt",
        )
    k = max(int(math.ceil(ratio)), 0)
    for _ in range(4):
        if k > 0 and (k - 1) * step >= duration:
            k -= 1
        elif k * step < duration:
            k += 1
        else:
            break
    return k


def path_from_params(params: TrajectoryParams) -> Path:
    """The path the ``[trajectory]`` table describes (see :class:`TrajectoryParams`).

    Raises:
        ConfigError: The geometry does not fit (naming the key).
    """
    if params.path == "square":
        return rounded_square(params)
    if params.path == "polygon":
        d = params.speed * params.ramp_time / 2.0
        try:
            return polygon(params.corners, params.corner_radius, start_offset=d)
        except ConfigError as e:
            raise ConfigError(str(e), key="trajectory.corners") from None
    x, y = params.start
    r = params.radius
    if params.direction == "ccw":  # start at the rightmost point, moving along +y
        return circle((x - r, y), r, 0.0, "ccw")
    return circle((x + r, y), r, math.pi, "cw")


#: The robot :func:`from_params` builds a motion for: a mechanism (its task says which
#: coordinates a motion file gives, its :attr:`~rrr_pin.mechanism.Mechanism.angular_radius`
#: weighs the file's angular accelerations in its phases), the parameters of
#: :data:`rrr_pin.robots.DEFAULT_KIND` (:class:`RobotParams`, the 3-RRR's: kept for the
#: callers that pass them; :func:`path_mechanism` makes them that kind's mechanism), or
#: None (the default kind's mechanism with its defaults).
MotionRobot = Optional[Union[RobotParams, Mechanism]]

#: Builds the motion of one kind: ``build(params, robot, check)`` with the arguments of
#: :func:`from_params`.
MotionBuilder = Callable[[TrajectoryParams, MotionRobot, bool], Any]


def three_rrr_params(robot: MotionRobot) -> Optional[RobotParams]:
    """The 3-RRR's parameters of ``robot`` (its :class:`RobotParams`, or a mechanism whose
    parameters they are), else None.

    Deprecated, unused by the package: the length that weighs a motion file's angular
    accelerations in its phases is the mechanism's own
    :attr:`~rrr_pin.mechanism.Mechanism.angular_radius` (``path_mechanism(robot)
    .angular_radius``), which every robot has, not only the 3-RRR.

    Warns:
        DeprecationWarning: On every call.
    """
    warnings.warn(
        "rrr_pin.trajectory.three_rrr_params is deprecated: use the mechanism's "
        "angular_radius (rrr_pin.trajectory.path_mechanism(robot).angular_radius)",
        DeprecationWarning,
        stacklevel=2,
    )
    if isinstance(robot, RobotParams):
        return robot
    params = getattr(robot, "params", None)
    return params if isinstance(params, RobotParams) else None


#: The motion kinds :func:`from_params` builds: a ``[trajectory] path`` value
#: (:data:`rrr_pin.params.PATHS`), or ``"motion"`` for a motion file, -> its builder. The
#: built-in paths are this module's; the modules above it that describe a motion otherwise
#: (:mod:`rrr_pin.waypoints`, :mod:`rrr_pin.dxf_path`, :mod:`rrr_pin.motion_file`) enter
#: theirs with :func:`register_motion_kind` when imported, and the package imports them
#: (``rrr_pin/__init__.py``), so the table is full before any function of the package
#: runs, while this module knows none of them (they import it).
MOTION_KINDS: Dict[str, MotionBuilder] = {}


def register_motion_kind(kind: str, build: MotionBuilder) -> None:
    """Enter the builder of a motion kind in :data:`MOTION_KINDS`.

    Args:
        kind: A ``[trajectory] path`` value, or ``"motion"`` (a motion file).
        build: ``build(params, robot, check)``: the motion (the interface of
            :class:`Trajectory`).

    Raises:
        ValueError: Another builder holds the kind already (two modules claiming it).
    """
    held = MOTION_KINDS.get(kind)
    # a reloaded module enters its builder again: the same function by name is no clash
    if held is not None and (held.__module__, held.__qualname__) != (
        build.__module__,
        build.__qualname__,
    ):
        raise ValueError(
            f"motion kind {_fv(kind)} is held by {held.__module__}.{held.__qualname__}"
        )
    MOTION_KINDS[kind] = build


def _built_in(
    params: TrajectoryParams, robot: MotionRobot = None, check: bool = False
) -> Trajectory:
    """A built-in path (square, polygon, circle); the run checks its reach itself."""
    return Trajectory.from_params(params)


for _kind in ("square", "polygon", "circle"):
    register_motion_kind(_kind, _built_in)


def from_params(params: TrajectoryParams, robot: MotionRobot = None, check: bool = False):
    """The configured platform motion, whatever its kind.

    ``params.motion`` set: :class:`rrr_pin.motion_file.MotionTrajectory`; else
    ``params.path``: the built-in square, polygon or circle (:class:`Trajectory`), a
    waypoint path (:func:`rrr_pin.waypoints.waypoint_trajectory`) or a DXF drawing
    (:func:`rrr_pin.dxf_path.dxf_trajectory`), each the builder :data:`MOTION_KINDS`
    holds for it. Each offers the same interface (``duration``, ``dt``, ``start``,
    ``end_pose``, ``breakpoints``, ``time_grid``, ``sample_many``, ``sample``,
    ``sample_grid``, ``phase``, ``info``).

    Args:
        params: Trajectory parameters.
        robot: The robot (:data:`MotionRobot`: a mechanism, the default kind's
            parameters, or None for the default kind's mechanism): a motion file gives
            its task's coordinates, and its
            :attr:`~rrr_pin.mechanism.Mechanism.angular_radius` weighs the file's angular
            accelerations in its phases (:func:`rrr_pin.motion_file.motion_trajectory`).
        check: Check that the motion is reachable by ``robot`` before anything runs,
            naming the motion file's row or the path's point (and drawing entity), for
            any robot (its :meth:`~rrr_pin.mechanism.Mechanism.task_point_fault`); a
            built-in path is checked at the run's rows instead.

    Returns:
        The motion.

    Raises:
        ConfigError: The geometry does not fit (naming the key), or no builder is
            registered for the path (naming ``trajectory.path``).
        InputFileError: A motion file or drawing is malformed (naming row or entity).
        KinematicsError: ``check`` and a row or path point is unreachable or singular.
    """
    kind = "motion" if params.motion else params.path
    build = MOTION_KINDS.get(kind)
    if build is None:
        raise ConfigError(
            f"no builder is registered for {_fv(kind)} (registered: "
            f"{', '.join(sorted(MOTION_KINDS))})",
            key="trajectory.motion" if params.motion else "trajectory.path",
        )
    return build(params, robot, check)


#: Largest spacing of the points at which :func:`check_path_reachable` checks a path [m].
CHECK_SPACING = 1e-3


def path_mechanism(robot: MotionRobot) -> Mechanism:
    """The mechanism of ``robot``: itself, that of the default kind's parameters
    (:class:`RobotParams` are those of :data:`rrr_pin.robots.DEFAULT_KIND`), or for None
    the default kind's with its defaults (through the registry, :mod:`rrr_pin.robots`)."""
    if isinstance(robot, Mechanism):
        return robot
    from . import robots

    return robots.mechanism(robots.DEFAULT_KIND, robot)


def check_path_reachable(
    traj: Trajectory, robot: Union[RobotParams, Mechanism], where: Callable[[float], str]
) -> None:
    """The robot's kinematics at points along the path, in path order.

    The points are every piece's ends and points at most :data:`CHECK_SPACING` apart, at
    the orientation the trajectory has there, taken in the robot's task coordinates
    (:func:`rrr_pin.mechanism.task_motion`); the robot's
    :meth:`~rrr_pin.mechanism.Mechanism.task_point_fault` checks each (reach,
    singularities) and the step from each to the next (a singularity crossed, e.g. the
    3-RRR's det of the platform Jacobian changing sign).

    Args:
        traj: The trajectory.
        robot: The robot: a mechanism, or the 3-RRR's parameters.
        where: Describes the point at arc length u [m] for the message (e.g. "waypoint
            segment 2 from point 2 to 3").

    Raises:
        ConfigError: The path turns phi for a robot without it (naming
            ``trajectory.phi``).
        KinematicsError: The first unreachable or singular point (its error's type, leg
            and pose), or the first singularity crossed if there is none before it, with
            ``where(u)`` in the message.
    """
    mech = path_mechanism(robot)
    path = traj.path
    us = [
        np.linspace(a, b, max(2, int(math.ceil((b - a) / CHECK_SPACING)) + 1))
        for a, b in zip(path.breaks[:-1], path.breaks[1:], strict=True)
    ]
    u = np.unique(np.concatenate(us))
    p = path.evaluate(u).p
    phi = (
        np.full(u.shape, traj.phi) if traj.orientation is None else traj.orientation.evaluate(u)[0]
    )
    still = np.zeros((u.size, 3))
    points = _Points(np.column_stack([p, phi]), still, still)
    pose = task_motion(mech, points)[0]
    fault = mech.task_point_fault(pose)
    if fault is not None and not fault.crossed and fault.point > 1:
        # the points before it pass: a crossing among them comes first along the path
        earlier = mech.task_point_fault(pose[: fault.point])
        fault = earlier if earlier is not None else fault
    if fault is None:
        return
    e, k = fault.error, fault.point
    at = tuple(float(x) for x in pose[k])
    if fault.crossed:
        kind = "serial" if isinstance(e, SerialSingularityError) else "parallel"
        raise type(e)(
            f"{where(float(u[k]))}: the path crosses a {kind} singularity ({e._message})",
            leg=e.leg,
            pose=at,
        ) from e
    raise type(e)(f"{where(float(u[k]))}: {e._message}", leg=e.leg, pose=at) from e


class _Points(NamedTuple):
    """Points of a path at rest, as :func:`~rrr_pin.mechanism.task_motion` reads them."""

    pose: FloatArray
    twist: FloatArray
    acc: FloatArray
