"""Reading a platform motion file: its columns, the checks of its cells and rows, its time
step, and the derivatives it leaves out, completed (the format:
:mod:`rrr_pin.motion_file`, which re-exports every name here).

Below the configuration: :func:`rrr_pin.params.config_from_dict` takes a motion file's
time step for the run's dt when the configuration gives none (:func:`time_step`), so this
module knows no table and no trajectory, only the file.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np
from numpy.typing import NDArray

from .bounds import MAX_ROWS
from .csv_table import numeric_cells, read_csv_table
from .errors import ConfigError, InputFileError, format_value

__all__ = [
    "COORDINATES",
    "DERIVATIVE_COLUMNS",
    "DERIVATIVE_FLOOR",
    "DERIVATIVE_TOL",
    "FILE_PHASES",
    "POSE_COLUMNS",
    "PlatformMotion",
    "REST_TOL",
    "SPLINE_METHOD",
    "UNIFORM_TOL",
    "check_derivatives",
    "check_zero_columns",
    "coordinate_columns",
    "read_platform_motion",
    "time_step",
    "uniform_step",
]

FloatArray = NDArray[np.float64]

#: The coordinates a motion file may give, in file order: the platform's pose (x, y, phi).
#: A robot whose task is a part of them (the five-bar's x, y) reads those; the others
#: may be absent or all 0 (:func:`coordinate_columns`).
COORDINATES = ("x", "y", "phi")
#: Required columns of the 3-RRR's (whose task is every coordinate): t and its pose.
POSE_COLUMNS = ("t", "x", "y", "phi")
#: Optional derivative columns, velocity then acceleration of x, y, phi.
DERIVATIVE_COLUMNS = ("xd", "yd", "phid", "xdd", "ydd", "phidd")
#: Labels accepted in the ``phase`` column.
FILE_PHASES = ("ramp", "corner", "cruise", "rest", "return", "hold")
#: How missing derivatives are computed (recorded in summary.json).
SPLINE_METHOD = (
    "quintic interpolating spline of each pose coordinate over t "
    "(scipy.interpolate.make_interp_spline, k = 5, clamped: zero velocity and "
    "acceleration at the first and last rows)"
)
#: Largest |t_k - k dt| of a uniform file, and the snap of sample times to rows [s].
UNIFORM_TOL = 1e-9
#: Largest |velocity| accepted at the last row [m/s, rad/s].
REST_TOL = 1e-9
#: Largest drift of a given derivative column, as a fraction of the range it is compared
#: with (:func:`check_derivatives`). Measured (largest drift / range): examples/motion.csv
#: 1.3e-3 (velocities and accelerations); a run's own trajectory.csv 4e-5 (velocities) and
#: 0.037 (accelerations, the paper run: they jump at the ramp ends and corners, inside
#: steps), 0.042 on the waypoint example, 0.25 on a square at the coarsest dt accepted
#: (dt = ramp_time / 2, each jump of the acceleration inside a step); a column in mm/s
#: drifts by about 1000, an acceleration column of zeros by 1, a wrong sign by 2.
DERIVATIVE_TOL = 0.5
#: Smallest range the drift is compared with [m, rad; m/s, rad/s]: a coordinate that does
#: not move (or a velocity that does not change) tolerates round-off, not a motion.
DERIVATIVE_FLOOR = 1e-6


class PlatformMotion(NamedTuple):
    """A platform motion file, parsed and completed.

    Attributes:
        path: The file (absolute).
        t: Row times (N,) [s], t[0] = 0, increasing.
        pose: (N, 3) x, y, phi [m, m, rad] (phi 0 for a robot without it).
        twist: (N, 3) xd, yd, phid [m/s, m/s, rad/s] (given or computed).
        acc: (N, 3) xdd, ydd, phidd [m/s^2, m/s^2, rad/s^2] (given or computed).
        given: Derivative columns read from the file.
        phase: The file's phase labels (N,), or None without a ``phase`` column.
        sha256: SHA-256 of the file's bytes.
        task: The coordinates read (the robot's task); the others are 0 in ``pose``,
            ``twist`` and ``acc``.
    """

    path: str
    t: FloatArray
    pose: FloatArray
    twist: FloatArray
    acc: FloatArray
    given: Tuple[str, ...]
    phase: Optional[NDArray[np.str_]]
    sha256: str
    task: Tuple[str, ...] = COORDINATES


def coordinate_columns(task: Sequence[str]) -> Tuple[Tuple[str, ...], Tuple[str, ...]]:
    """The columns a motion file of a robot with this task reads, and those it must keep 0.

    Args:
        task: The robot's task coordinates, some of :data:`COORDINATES` in their order
            (the 3-RRR's x, y, phi; the five-bar's x, y).

    Returns:
        ``(derivatives, zero)``: the task's derivative columns, velocities then
        accelerations (``xd, yd, phid, xdd, ydd, phidd`` for the 3-RRR); the columns of
        the other coordinates, each with its derivatives (``phi, phid, phidd`` for the
        five-bar), which a file may hold only as 0 on every row.

    Raises:
        ConfigError: A task coordinate that is not one of :data:`COORDINATES` (key
            ``robot.kind``: a motion file gives only those).
    """
    bad = [c for c in task if c not in COORDINATES]
    if bad or list(task) != [c for c in COORDINATES if c in task]:
        raise ConfigError(
            f"the robot's task {list(task)} is not made of a motion file's coordinates "
            f"{list(COORDINATES)} (in that order)",
            key="robot.kind",
        )
    derivatives = tuple(c + "d" for c in task) + tuple(c + "dd" for c in task)
    zero = tuple(c + suffix for c in COORDINATES if c not in task for suffix in ("", "d", "dd"))
    return derivatives, zero


def check_zero_columns(
    values: FloatArray, names: Sequence[str], task: Sequence[str], path: str
) -> None:
    """Refuse a column of a coordinate outside the robot's task that is not 0.

    A robot without an orientation (the five-bar) reads a file that has a ``phi`` column
    (a 3-RRR's motion at phi = 0) as its own motion only when the platform does not turn:
    a ``phi``, ``phid`` or ``phidd`` that is not 0 is a motion this robot cannot follow.

    Args:
        values: (N, len(names)) the columns' cells.
        names: Their column names (of :func:`coordinate_columns`' ``zero``).
        task: The robot's task coordinates, for the message.
        path: The file, for the message.

    Raises:
        InputFileError: Naming the file, the first row that is not 0 and its column.
    """
    nonzero = values != 0.0
    if not np.any(nonzero):
        return
    rows_, cols_ = np.nonzero(nonzero)  # row-major: the first is the first in file order
    r, j = int(rows_[0]), int(cols_[0])
    coordinate = next(c for c in COORDINATES if names[j] in (c, c + "d", c + "dd"))
    raise InputFileError(
        f"{names[j]} = {format_value(float(values[r, j]))}: the robot's task is "
        f"{', '.join(task)}, without {coordinate}: this column must be 0 on every row "
        f"(or left out)",
        path=path,
        row=r + 1,
        column=names[j],
    )


def _read(
    path: Union[str, Path], task: Sequence[str] = COORDINATES
) -> Tuple[Dict[str, FloatArray], Optional[List[str]], bytes]:
    """The numeric columns (t, the task's coordinates and the derivatives present), the
    phase labels and the file's bytes; every cell checked, the columns of a coordinate
    outside the task checked to be 0."""
    p = Path(path)
    derivatives, zero = coordinate_columns(task)
    required = ("t",) + tuple(task)
    header, table = read_csv_table(p, "motion", max_rows=MAX_ROWS)
    dup = sorted({c for c in header if header.count(c) > 1})
    if dup:
        raise InputFileError(f"duplicate column(s) {', '.join(dup)}", path=str(p))
    missing = [c for c in required if c not in header]
    if missing:
        raise InputFileError(
            f"missing column(s) {', '.join(missing)} (a motion file needs {', '.join(required)})",
            path=str(p),
        )
    rows = table[1:]
    if len(rows) < 2:
        raise InputFileError(f"a motion needs at least 2 rows, got {len(rows)}", path=str(p))
    names = list(required) + [c for c in derivatives if c in header]
    kept = len(names)
    names += [c for c in zero if c in header]
    values = numeric_cells(rows, header, names, p)
    check_zero_columns(values[:, kept:], names[kept:], task, str(p))
    values = values[:, :kept]
    names = names[:kept]
    phase: Optional[List[str]] = [] if "phase" in header else None
    for r, row in enumerate(rows, start=1):
        if phase is not None:
            label = row[header.index("phase")].strip()
            if label not in FILE_PHASES:
                raise InputFileError(
                    f"unknown phase {format_value(label)} "
                    f"(expected one of {', '.join(FILE_PHASES)})",
                    path=str(p),
                    row=r,
                    column="phase",
                )
            phase.append(label)
    cols = {c: values[:, k].copy() for k, c in enumerate(names)}
    t = cols["t"]
    if abs(t[0]) > UNIFORM_TOL:
        raise InputFileError(
            f"t must start at 0, got {format_value(t[0])}", path=str(p), row=1, column="t"
        )
    bad = np.nonzero(np.diff(t) <= 0.0)[0]
    if bad.size:
        r = int(bad[0]) + 2
        raise InputFileError(
            f"t = {format_value(t[r - 1])} does not increase (previous {format_value(t[r - 2])})",
            path=str(p),
            row=r,
            column="t",
        )
    return cols, phase, p.read_bytes()


def uniform_step(t: FloatArray, path: str) -> float:
    """The step of uniform times t_k = k dt (to :data:`UNIFORM_TOL`), or InputFileError."""
    n = t.shape[0] - 1
    raw = float(t[-1]) / n
    k = np.arange(t.shape[0], dtype=float)
    for dt in (float(f"{raw:.12g}"), raw):
        off = np.abs(t - k * dt)
        if float(off.max()) <= UNIFORM_TOL:
            return dt
    r = int(np.argmax(off > UNIFORM_TOL)) + 1
    raise InputFileError(
        f"t = {format_value(t[r - 1])} is off the uniform grid k dt (dt = {raw:.12g} s) by "
        f"{off[r - 1]:.3g} s > {UNIFORM_TOL:g} s: give trajectory.dt to resample the motion",
        path=path,
        row=r,
        column="t",
    )


def time_step(path: Union[str, Path], task: Sequence[str] = COORDINATES) -> float:
    """The time step of a uniform motion file [s] (the run's dt when none is given).

    Args:
        path: The file.
        task: The robot's task coordinates (:func:`coordinate_columns`): the columns the
            file must have (default the 3-RRR's x, y, phi).

    Raises:
        InputFileError: Unreadable or malformed file, or non-uniform t (naming the row).
    """
    cols, _, _ = _read(path, task)
    return uniform_step(cols["t"], str(path))


def _clamped_spline_derivatives(t: FloatArray, y: FloatArray) -> Tuple[FloatArray, FloatArray]:
    """First and second derivatives at the knots of the clamped quintic spline of y(t)."""
    from scipy.interpolate import make_interp_spline

    rest = [(1, 0.0), (2, 0.0)]
    spl = make_interp_spline(t, y, k=5, bc_type=(rest, rest))
    d1 = spl.derivative(1)(t)
    d2 = spl.derivative(2)(t)
    # the clamped end values are exact by construction (evaluation leaves round-off)
    d1[[0, -1]] = 0.0
    d2[[0, -1]] = 0.0
    return d1, d2


def read_platform_motion(
    path: Union[str, Path], task: Sequence[str] = COORDINATES
) -> PlatformMotion:
    """Read a platform motion file and complete its derivatives (module docstring).

    Args:
        path: The file.
        task: The robot's task coordinates (default the 3-RRR's x, y, phi): the file
            must have ``t`` and these; a coordinate outside them is 0, and the file's
            columns of it, if any, must be 0 (:func:`coordinate_columns`).

    Raises:
        InputFileError: Missing or malformed file (a cell that is not a finite plain
            number, more than :data:`~rrr_pin.params.MAX_ROWS` data rows), non-increasing
            t, a motion that does not end at rest, a derivative column that contradicts
            the positions (:func:`check_derivatives`), a column of a coordinate outside
            the task that is not 0 (naming row and column).
    """
    p = Path(path)
    cols, phase, raw = _read(p, task)
    t = cols["t"]
    zeros = np.zeros(t.shape[0])
    pose = np.column_stack([cols.get(c, zeros) for c in COORDINATES])
    deriv = np.zeros((t.shape[0], 6))
    for j, c in enumerate(COORDINATES):
        if c not in task:
            continue  # 0, its derivatives too
        vel, acc = DERIVATIVE_COLUMNS[j], DERIVATIVE_COLUMNS[j + 3]
        if vel not in cols or acc not in cols:
            d1, d2 = _clamped_spline_derivatives(t, cols[c])
        deriv[:, j] = cols[vel] if vel in cols else d1
        deriv[:, j + 3] = cols[acc] if acc in cols else d2
    for j, c in enumerate(DERIVATIVE_COLUMNS[:3]):
        if abs(deriv[-1, j]) > REST_TOL:
            raise InputFileError(
                f"the motion must end at rest (the platform stays at the last pose after "
                f"it): {c} = {format_value(deriv[-1, j])}",
                path=str(p),
                row=t.shape[0],
                column=c,
            )
    given = tuple(c for c in DERIVATIVE_COLUMNS if c in cols)
    check_derivatives(t, pose, deriv[:, :3], deriv[:, 3:], given, str(p))
    return PlatformMotion(
        str(p),
        t,
        pose,
        deriv[:, :3].copy(),
        deriv[:, 3:].copy(),
        given,
        None if phase is None else np.array(phase, dtype=str),
        hashlib.sha256(raw).hexdigest(),
        tuple(task),
    )


def _integrated(t: FloatArray, y: FloatArray, dy: FloatArray) -> Tuple[FloatArray, FloatArray]:
    """Y, the trapezoid-rule integral of dy over t from y_0 (N, 3), and the range each
    column's drift is measured against (3,): max |y_k - y_0|, x and y sharing the larger
    of theirs, at least :data:`DERIVATIVE_FLOOR`."""
    h = np.diff(t)[:, None]
    steps = 0.5 * h * (dy[:-1] + dy[1:])
    integral = y[0] + np.vstack([np.zeros((1, 3)), np.cumsum(steps, axis=0)])
    span = np.max(np.abs(y - y[0]), axis=0)
    scale = np.maximum(np.array([max(span[0], span[1])] * 2 + [span[2]]), DERIVATIVE_FLOOR)
    return integral, scale


def check_derivatives(
    t: FloatArray,
    pose: FloatArray,
    twist: FloatArray,
    acc: FloatArray,
    given: Tuple[str, ...],
    path: str,
) -> None:
    """Refuse derivative columns that contradict the positions (wrong units, wrong sign).

    A given velocity column, integrated over t by the trapezoid rule from the first row,
    must give back its pose coordinate at every row to within :data:`DERIVATIVE_TOL` of
    that coordinate's range (x and y: the larger of their ranges; at least
    :data:`DERIVATIVE_FLOOR`); a given acceleration column, the same way, the velocity
    (given or computed). The drift is measured against the motion's range, not row by
    row, so an acceleration that jumps inside an interval (a ramp's end) costs only that
    interval's share, and a file that samples its motion too coarsely for the trapezoid
    rule is refused too.

    Args:
        t: Row times (N,) [s].
        pose: (N, 3) [m, m, rad].
        twist: (N, 3) velocities in use [m/s, m/s, rad/s].
        acc: (N, 3) accelerations in use [m/s^2, m/s^2, rad/s^2].
        given: The derivative columns read from the file (the others are not checked).
        path: The file, for the message.

    Raises:
        InputFileError: Naming the file, the first row past the tolerance and the column.
    """
    unit = ("m", "m", "rad", "m/s", "m/s", "rad/s", "m/s^2", "m/s^2", "rad/s^2")
    checks = (
        (DERIVATIVE_COLUMNS[:3], POSE_COLUMNS[1:], pose, twist, unit[0:3], unit[3:6]),
        (DERIVATIVE_COLUMNS[3:], DERIVATIVE_COLUMNS[:3], twist, acc, unit[3:6], unit[6:9]),
    )
    for names, of, y, dy, units, own in checks:
        if not any(c in given for c in names):
            continue
        integral, scale = _integrated(t, y, dy)
        drift = np.abs(y - integral) / scale
        for j, c in enumerate(names):
            if c not in given:
                continue
            bad = np.flatnonzero(~(drift[:, j] <= DERIVATIVE_TOL))
            if bad.size:
                k = int(bad[0])
                span = f"{of[0]} and {of[1]}" if j < 2 else of[2]
                raise InputFileError(
                    f"{c} contradicts {of[j]}: integrated over t (trapezoid rule) from row "
                    f"1 it gives {of[j]} = {float(integral[k, j]):.6g} {units[j]} here, the "
                    f"file has {float(y[k, j]):.6g} {units[j]}: a drift of "
                    f"{float(drift[k, j]):.3g} times the range of {span} (at most "
                    f"{DERIVATIVE_TOL:g}); is it in {own[j]}?",
                    path=path,
                    row=k + 1,
                    column=c,
                )
