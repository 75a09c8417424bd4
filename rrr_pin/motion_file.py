"""Platform motions given as a CSV file (``[trajectory] motion = "file.csv"``, ``--motion``).

File format: a header and one row per instant. Columns ``t, x, y, phi`` [s, m, m, rad] are
required; ``xd, yd, phid`` [m/s, m/s, rad/s], ``xdd, ydd, phidd`` [m/s^2, m/s^2, rad/s^2]
and ``phase`` are optional; other columns are ignored (so a run's own trajectory.csv is a
valid motion file). ``t`` starts at 0 and increases strictly. A cell is a plain decimal
number (:func:`rrr_pin.csv_table.parse_cell`: not ``1_000``, not ``nan``); a file has
at most :data:`~rrr_pin.params.MAX_ROWS` data rows, counted before it is parsed.

A robot whose task has no orientation (the five-bar, task x, y) reads ``t, x, y`` and
optionally ``xd, yd, xdd, ydd`` and ``phase``; its platform phi is 0, and a ``phi``,
``phid`` or ``phidd`` column, if the file has one (a 3-RRR's motion), must be 0 on every
row (else refused naming the row and column: :func:`check_zero_columns`). Its rows and
the motion between them are checked by its own
:meth:`~rrr_pin.mechanism.Mechanism.task_point_fault`, as the 3-RRR's
(:func:`check_reachable`).

Derivatives
    A missing derivative column is computed, at the rows, from a quintic interpolating
    spline of that pose coordinate over t (:data:`SPLINE_METHOD`: scipy's
    ``make_interp_spline`` with ``k = 5``, clamped: zero velocity and acceleration at the
    first and last rows; the motion starts and ends at rest, as every run). A quintic is
    C4, more than the continuous acceleration the dynamics need. A given column must
    agree with the positions (:func:`check_derivatives`: integrated over t by the
    trapezoid rule it gives back the coordinate, or the velocity, to within
    :data:`DERIVATIVE_TOL` of its range), which refuses wrong units (mm/s) or signs.

Between rows
    The platform follows, on each interval, the quintic Hermite polynomial that matches
    the position, velocity and acceleration of both end rows (:data:`INTERPOLATION`). The
    motion is C2 and reproduces every row exactly; this is what the run samples, and what
    ``rrr-pin validate`` integrates between rows. Its kinematics is checked at the rows
    and at :data:`CHECK_SAMPLES` equal parts of every interval (:func:`check_reachable`),
    so a parallel singularity crossed and crossed back between two rows is refused.

Time grid
    Without ``[trajectory] dt`` the run's rows are the file's rows: ``t`` must be uniform,
    ``|t_k - k dt| <= 1e-9 s`` (:data:`UNIFORM_TOL`), and dt is the file's step
    (:func:`time_step`, rounded to 12 significant digits when that still fits the rows).
    With ``dt`` given, the Hermite motion is resampled on ``t_k = k dt`` (t may then be
    non-uniform); dt may not exceed the file's mean row spacing ``T / (N - 1)`` (the run
    then has at least as many rows over the motion as the file: a coarser dt would step
    over the motion, e.g. a 0.4 s motion at dt = 1 s is two rows at rest). After the last
    row (time T) the platform rests at the last pose, so the last row's velocity must be
    zero (within :data:`REST_TOL`); its acceleration may be nonzero, and jumps to zero
    just after T (every time t > T is at rest: the one-sided values ``rrr-pin validate``
    evaluates on either side of T are those of the motion and of the rest).

Optimised rows (phases)
    With a ``phase`` column, its labels: ``ramp`` and ``corner`` rows are optimised;
    ``cruise``, ``rest``, ``return`` and ``hold`` rows are not (they become ``cruise``).
    Without one, a row is optimised where the platform accelerates: the norm of the
    linear acceleration, or the angular acceleration times the robot's
    :attr:`~rrr_pin.mechanism.Mechanism.angular_radius` (the 3-RRR's platform radius;
    0 for a robot without phi), above ``[trajectory] accel_threshold`` (default 1e-6
    m/s^2); it is labelled ``corner`` where the path curves (normal acceleration
    ``|v x a| / |v|`` above the threshold) and ``ramp`` elsewhere. Computed derivatives
    are rarely exactly zero on a straight at constant speed, so without a ``phase``
    column a larger threshold (or the column) may be wanted.

Errors: a malformed file (missing column, cell not a finite plain number, too many rows,
non-increasing or non-uniform t, a motion that does not end at rest, a derivative column
that contradicts the positions, a phi column that is not 0 for a robot without phi)
raises :class:`~rrr_pin.errors.InputFileError` naming
the file, row and column (exit status 6); a dt coarser than the file's rows raises
:class:`~rrr_pin.errors.ConfigError` naming ``trajectory.dt`` (exit status 2); a row, or
a stretch between rows, out of reach or singular raises the
:class:`~rrr_pin.errors.KinematicsError` of the inverse kinematics naming the row or rows
(exit status 3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np
from numpy.typing import NDArray

from .errors import (
    ConfigError,
    InputFileError,
    KinematicsError,
    SerialSingularityError,
    format_value,
)
from .mechanism import Mechanism

# the file's reading is below the configuration (which takes dt from it); re-exported here
from .motion_csv import (
    COORDINATES,
    DERIVATIVE_COLUMNS,
    DERIVATIVE_FLOOR,
    DERIVATIVE_TOL,
    FILE_PHASES,
    POSE_COLUMNS,
    REST_TOL,
    SPLINE_METHOD,
    UNIFORM_TOL,
    PlatformMotion,
    check_derivatives,
    check_zero_columns,
    coordinate_columns,
    read_platform_motion,
    time_step,
    uniform_step,
)
from .params import TrajectoryParams
from .trajectory import (
    MotionRobot,
    TrajectoryPoint,
    TrajectorySamples,
    grid_steps,
    path_mechanism,
    register_motion_kind,
)

__all__ = [
    "CHECK_SAMPLES",
    "COORDINATES",
    "DERIVATIVE_COLUMNS",
    "DERIVATIVE_FLOOR",
    "DERIVATIVE_TOL",
    "FILE_PHASES",
    "INTERPOLATION",
    "MotionTrajectory",
    "OPTIMISED_FILE_PHASES",
    "POSE_COLUMNS",
    "PlatformMotion",
    "REST_TOL",
    "SPLINE_METHOD",
    "UNIFORM_TOL",
    "check_derivatives",
    "check_reachable",
    "check_zero_columns",
    "coordinate_columns",
    "motion_trajectory",
    "read_platform_motion",
    "time_step",
    "uniform_step",
]

FloatArray = NDArray[np.float64]

#: Labels of the rows whose masses are optimised.
OPTIMISED_FILE_PHASES = ("ramp", "corner")
#: How the motion is defined between rows (recorded in summary.json).
INTERPOLATION = (
    "quintic Hermite polynomial per interval matching position, velocity and "
    "acceleration at both rows (C2, exact at the rows)"
)
#: Equal parts each file interval is cut into to check the kinematics between rows
#: (:func:`check_reachable`): the points are the times at which ``rrr-pin validate``
#: (8 substeps per step, each evaluated at its ends and midpoint) evaluates the efforts
#: of a run on the file's rows.
CHECK_SAMPLES = 16
#: Samples per batch of that check (bounds its memory: about 1 kB per sample).
_CHECK_CHUNK = 1 << 16


def _hermite_coeffs(h: FloatArray, p0, v0, a0, p1, v1, a1) -> FloatArray:
    """Coefficients c3, c4, c5 of p0 + v0 s + a0 s^2 / 2 + c3 s^3 + c4 s^4 + c5 s^5 that
    reach p1, v1, a1 at s = h; arrays (M, 3) in, (M, 3, 3) out (last axis c3..c5)."""
    h = h[:, None]
    dp = p1 - p0 - v0 * h - 0.5 * a0 * h**2
    dv = (v1 - v0 - a0 * h) * h
    da = (a1 - a0) * h**2
    c3 = (10.0 * dp - 4.0 * dv + 0.5 * da) / h**3
    c4 = (-15.0 * dp + 7.0 * dv - da) / h**4
    c5 = (6.0 * dp - 3.0 * dv + 0.5 * da) / h**5
    return np.stack([c3, c4, c5], axis=-1)


def _coefficients(m: PlatformMotion) -> FloatArray:
    """The quintic Hermite coefficients of every interval of the motion (N - 1, 3, 3)."""
    return _hermite_coeffs(
        np.diff(m.t), m.pose[:-1], m.twist[:-1], m.acc[:-1], m.pose[1:], m.twist[1:], m.acc[1:]
    )


def _hermite(
    m: PlatformMotion, coeffs: FloatArray, jj: NDArray[np.int_], s: FloatArray
) -> Tuple[FloatArray, FloatArray, FloatArray]:
    """Pose, twist and acceleration (M, 3) of interval jj at s [s] after its first row."""
    s = s[:, None]
    c = coeffs[jj]
    p0, v0, a0 = m.pose[jj], m.twist[jj], m.acc[jj]
    c3, c4, c5 = c[..., 0], c[..., 1], c[..., 2]
    pose = p0 + s * (v0 + s * (0.5 * a0 + s * (c3 + s * (c4 + s * c5))))
    twist = v0 + s * (a0 + s * (3.0 * c3 + s * (4.0 * c4 + s * 5.0 * c5)))
    acc = a0 + s * (6.0 * c3 + s * (12.0 * c4 + s * 20.0 * c5))
    return pose, twist, acc


@dataclass(frozen=True)
class MotionTrajectory:
    """A platform motion file as a trajectory (the interface of
    :class:`~rrr_pin.trajectory.Trajectory`).

    Attributes:
        motion: The parsed file.
        dt: Time step of the run's rows [s].
        accel_threshold: Optimised rows without a phase column [m/s^2].
        platform_radius: Weighs the angular acceleration in that test [m]: the robot's
            :attr:`~rrr_pin.mechanism.Mechanism.angular_radius` (the name is the 3-RRR's,
            kept for the callers that give it).
        resampled: Whether dt was given (rows at k dt of the Hermite motion, not the
            file's rows); for the record only, the sampling is the same.
        info: Description for summary.json.
    """

    motion: PlatformMotion
    dt: float
    accel_threshold: float = 1e-6
    platform_radius: float = 0.25
    resampled: bool = False
    info: Mapping[str, Any] = field(default_factory=dict, compare=False, repr=False)
    _coeffs: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        m = self.motion
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ConfigError(
                f"must be a finite number > 0, got {format_value(self.dt)}", key="trajectory.dt"
            )
        spacing = self.duration / (m.t.shape[0] - 1)
        # 1e-9 relative: the file's own step, rounded to 12 digits (time_step), is accepted
        if self.dt > spacing * (1.0 + 1e-9):
            raise ConfigError(
                f"{format_value(self.dt)} s is coarser than the motion file's rows "
                f"({m.t.shape[0]} rows over {self.duration:.6g} s, one every "
                f"{spacing:.6g} s on average): the run's rows would skip the motion "
                f"between them; give dt <= {spacing:.6g} s (or none: the file's rows)",
                key="trajectory.dt",
            )
        object.__setattr__(self, "_coeffs", _coefficients(m))

    @property
    def duration(self) -> float:
        """Time of the last row T [s]."""
        return float(self.motion.t[-1])

    @property
    def start(self) -> Tuple[float, float]:
        """First position (x, y) [m]."""
        return (float(self.motion.pose[0, 0]), float(self.motion.pose[0, 1]))

    @property
    def end_pose(self) -> FloatArray:
        """Last pose (x, y, phi), where the platform rests after T [m, m, rad]."""
        return self.motion.pose[-1].copy()

    @property
    def breakpoints(self) -> FloatArray:
        """The row times [s]: the jerk of the Hermite motion jumps there, the acceleration
        may jump at T (rest after it)."""
        return np.unique(np.asarray(self.motion.t, float))

    def time_grid(self, dt: Optional[float] = None) -> FloatArray:
        """Times t_k = k dt for k = 0 .. K, K the first with K dt >= T - 1e-9 s.

        The tolerance makes the grid of a uniform file its own rows whatever the last
        digit of dt.
        """
        step = self.dt if dt is None else float(dt)
        if not (math.isfinite(step) and step > 0):
            raise ConfigError(
                f"must be a finite number > 0, got {format_value(dt)}", key="trajectory.dt"
            )
        # bounded (the row count is limited; no loop on huge quotients)
        return np.arange(grid_steps(self.duration - UNIFORM_TOL, step) + 1, dtype=float) * step

    def _rows(self, tt: FloatArray) -> NDArray[np.int_]:
        """Row (interval) index of each time, snapping to a row within UNIFORM_TOL."""
        j = np.searchsorted(self.motion.t, tt + UNIFORM_TOL, side="right") - 1
        return np.clip(j, 0, self.motion.t.shape[0] - 1)

    def sample_many(self, t) -> TrajectorySamples:
        """Platform pose, twist and acceleration at the times ``t`` (vectorised).

        Args:
            t: Times [s], 1-D (a scalar is one row).

        Returns:
            :class:`~rrr_pin.trajectory.TrajectorySamples`; a time within 1e-9 s of a row
            gives that row's values, t > T the last pose at rest, t < 0 the first pose
            at rest.

        Raises:
            ValueError: A time is not finite.
        """
        tt = np.atleast_1d(np.asarray(t, dtype=float)).ravel()
        if not np.all(np.isfinite(tt)):
            raise ValueError("time t must be finite")
        m = self.motion
        n_rows = m.t.shape[0]
        j = self._rows(tt)
        after = tt > self.duration
        last = (j == n_rows - 1) & ~after
        before = tt < -UNIFORM_TOL
        jj = np.minimum(j, n_rows - 2)
        pose, twist, acc = _hermite(m, self._coeffs, jj, tt - m.t[jj])
        pose[last], twist[last], acc[last] = m.pose[-1], m.twist[-1], m.acc[-1]
        pose[after], twist[after], acc[after] = m.pose[-1], 0.0, 0.0
        pose[before], twist[before], acc[before] = m.pose[0], 0.0, 0.0
        phase = self._phase(j, twist, acc)
        phase[after | before] = "rest"
        return TrajectorySamples(tt, pose, twist, acc, phase)

    def _phase(self, j: NDArray[np.int_], twist: FloatArray, acc: FloatArray) -> NDArray[np.str_]:
        if self.motion.phase is not None:
            lab = self.motion.phase[j]
            return np.where(np.isin(lab, OPTIMISED_FILE_PHASES), lab, "cruise").astype("<U6")
        thr = self.accel_threshold
        lin = np.hypot(acc[:, 0], acc[:, 1])
        accelerating = (lin > thr) | (np.abs(acc[:, 2]) * self.platform_radius > thr)
        speed = np.hypot(twist[:, 0], twist[:, 1])
        cross = np.abs(twist[:, 0] * acc[:, 1] - twist[:, 1] * acc[:, 0])
        normal = np.divide(cross, speed, out=np.zeros_like(speed), where=speed > 0.0)
        out = np.where(accelerating, np.where(normal > thr, "corner", "ramp"), "cruise")
        return out.astype("<U6")

    def phase(self, t) -> NDArray[np.str_]:
        """Phase label per time (``ramp``, ``corner``, ``cruise``, ``rest``)."""
        tt = np.asarray(t, dtype=float)
        return self.sample_many(tt.ravel()).phase.reshape(tt.shape)

    def sample(self, t: float) -> TrajectoryPoint:
        """Platform state at one time ``t`` [s]."""
        s = self.sample_many([float(t)])
        return TrajectoryPoint(float(s.t[0]), s.pose[0], s.twist[0], s.acc[0], str(s.phase[0]))

    def sample_grid(self, dt: Optional[float] = None) -> TrajectorySamples:
        """:meth:`sample_many` on :meth:`time_grid`."""
        return self.sample_many(self.time_grid(dt))


def _where(rows: NDArray[np.int_], k: int, stretch: bool) -> str:
    """Where sample k lies in the file: ``rows[k]`` is its row, or -1 - j for a sample
    inside interval j; ``stretch``: the fault is in the stretch from sample k - 1 to k."""
    r = int(rows[k])
    if r >= 0 and not stretch:
        return f"row {r + 1}"
    j = r - 1 if r >= 0 else -1 - r  # the interval: the one before row r, or its own
    return f"between rows {j + 1} and {j + 2}"


def _check_samples(
    robot: Mechanism,
    motion: PlatformMotion,
    pose: FloatArray,
    twist: FloatArray,
    acc: FloatArray,
    times: FloatArray,
    rows: NDArray[np.int_],
    crossing: bool,
) -> None:
    """The robot's :meth:`~rrr_pin.mechanism.Mechanism.task_point_fault` of the samples
    (``rows`` as in :func:`_where`), its fault raised naming the file and where: a
    sample's fault its row (or the interval it lies in), a singularity crossed the
    stretch between the rows, with the times of the two samples."""
    if not (np.isfinite(pose).all() and np.isfinite(twist).all() and np.isfinite(acc).all()):
        # (the file's cells are finite: the Hermite motion between far rows can overflow)
        finite = np.isfinite(pose).all(1) & np.isfinite(twist).all(1) & np.isfinite(acc).all(1)
        k = int(np.argmin(finite))
        raise KinematicsError(
            f"motion file {motion.path}, {_where(rows, k, False)}: non-finite platform "
            f"state at t = {float(times[k]):.6g} s",
            pose=pose[k],
            time=float(times[k]),
        )
    task = robot.task_names
    points = pose if task == COORDINATES else pose[:, [COORDINATES.index(c) for c in task]]
    fault = robot.task_point_fault(points, times, crossing)
    if fault is None:
        return
    e, k = fault.error, fault.point
    t = float(times[k])
    if not fault.crossed:
        raise type(e)(
            f"motion file {motion.path}, {_where(rows, k, False)}: {e._message}",
            leg=e.leg,
            pose=pose[k],
            time=t,
        ) from e
    kind = "serial" if isinstance(e, SerialSingularityError) else "parallel"
    raise type(e)(
        f"motion file {motion.path}, {_where(rows, k, True)}: the motion crosses a {kind} "
        f"singularity between t = {float(times[k - 1]):.6g} s and t = {t:.6g} s "
        f"({e._message})",
        leg=e.leg,
        pose=pose[k],
        time=t,
    ) from e


def check_reachable(motion: PlatformMotion, robot: MotionRobot) -> None:
    """The kinematics of every row and between rows: no pose out of reach or singular,
    no singularity crossed.

    The rows first, each on its own, then every interval cut into :data:`CHECK_SAMPLES`
    equal parts: the rows and cuts, in time order, pass the robot's
    :meth:`~rrr_pin.mechanism.Mechanism.task_point_fault` (the 3-RRR's: the checks of
    :func:`rrr_pin.batch.platform_rows`, reach, serial singularity, conditioning of the
    platform Jacobian, then the sign of det A_p from a row or cut to the next; the
    five-bar's: its closed-form checks and det A's sign; another robot's: its own
    :meth:`~rrr_pin.mechanism.Mechanism.rows`), which catches a singularity that the
    motion crosses and crosses back between two rows, which the rows alone miss. Batched
    in chunks of intervals that overlap by one sample, so the memory is bounded whatever
    the file's length and the step across a seam is checked too.

    Args:
        motion: The parsed file.
        robot: A mechanism, the default kind's parameters, or None (the default kind's
            mechanism): :func:`rrr_pin.trajectory.path_mechanism`.

    Raises:
        KinematicsError: The first bad row, else the first bad stretch between rows (its
            error type and leg; the message names the file and the row or rows, the error
            its time).
    """
    mech = path_mechanism(robot)
    m = motion
    n = m.t.shape[0]
    for i0 in range(0, n, _CHECK_CHUNK):
        k = np.arange(i0, min(i0 + _CHECK_CHUNK, n))
        _check_samples(mech, m, m.pose[k], m.twist[k], m.acc[k], m.t[k], k, False)
    coeffs = _coefficients(m)
    parts = CHECK_SAMPLES
    per = max(1, _CHECK_CHUNK // parts)  # intervals per chunk
    for j0 in range(0, n - 1, per):
        j = np.arange(j0, min(j0 + per, n - 1))
        # per interval: its first row, then its parts - 1 cuts; the last row at the end;
        # each chunk after the first starts again at the previous chunk's last sample
        cut = np.tile(np.arange(parts), j.shape[0])
        jj = np.repeat(j, parts)
        if j[-1] == n - 2:
            cut, jj = np.append(cut, parts), np.append(jj, n - 2)
        if j0 > 0:
            cut, jj = np.insert(cut, 0, parts - 1), np.insert(jj, 0, j0 - 1)
        s = cut / parts * (m.t[jj + 1] - m.t[jj])
        pose, twist, acc = _hermite(m, coeffs, jj, s)
        # the rows exactly as the file gives them (the Hermite reproduces them to round-off)
        row = np.where(cut == parts, jj + 1, jj)
        at_row = (cut == 0) | (cut == parts)
        pose[at_row], twist[at_row], acc[at_row] = (
            m.pose[row[at_row]],
            m.twist[row[at_row]],
            m.acc[row[at_row]],
        )
        times = np.where(at_row, m.t[row], m.t[jj] + s)
        rows = np.where(at_row, row, -1 - jj)
        _check_samples(mech, m, pose, twist, acc, times, rows, True)


def motion_trajectory(
    params: TrajectoryParams,
    robot: MotionRobot = None,
    check: bool = False,
) -> MotionTrajectory:
    """The trajectory of ``params.motion`` (module docstring).

    Args:
        params: Trajectory parameters (``motion``, ``dt``, ``accel_threshold``).
        robot: The robot (a mechanism, the default kind's parameters, or None for the
            default kind's mechanism: :func:`rrr_pin.trajectory.path_mechanism`): the
            file gives its task's coordinates (the five-bar's x, y; a ``phi`` column, if
            any, all 0: :func:`read_platform_motion`), and its
            :attr:`~rrr_pin.mechanism.Mechanism.angular_radius` weighs the angular
            accelerations in the phases.
        check: Check every row's kinematics with ``robot`` (:func:`check_reachable`).

    Raises:
        InputFileError: Malformed file.
        KinematicsError: ``check`` and a row is unreachable or singular.
    """
    mech = path_mechanism(robot)
    task = mech.task_names
    motion = read_platform_motion(params.motion, task)
    try:
        file_dt: Optional[float] = uniform_step(motion.t, motion.path)
    except InputFileError:
        file_dt = None
    resampled = file_dt is None or abs(file_dt - params.dt) > 1e-15 * file_dt
    if check:
        check_reachable(motion, mech)
    derivatives, _ = coordinate_columns(task)
    computed = [c for c in derivatives if c not in motion.given]
    info: Dict[str, Any] = {
        "kind": "file",
        "file": motion.path,
        "sha256": motion.sha256,
        "rows": int(motion.t.shape[0]),
        "file_dt": file_dt,
        "resampled": bool(resampled),
        "derivatives_given": list(motion.given),
        "derivatives_computed": computed,
        "derivative_method": SPLINE_METHOD if computed else None,
        "interpolation": INTERPOLATION,
        "phases": (
            "phase column"
            if motion.phase is not None
            else f"accelerating rows (accel_threshold = {params.accel_threshold:g} m/s^2)"
        ),
    }
    return MotionTrajectory(
        motion, params.dt, params.accel_threshold, mech.angular_radius, resampled, info
    )


def _build(
    params: TrajectoryParams,
    robot: MotionRobot = None,
    check: bool = False,
) -> MotionTrajectory:
    """The motion file for :func:`rrr_pin.trajectory.from_params` (``robot`` weighs phases,
    a mechanism's task names the file's coordinates)."""
    return motion_trajectory(params, robot=robot, check=check)


register_motion_kind("motion", _build)
