"""The run folder and its files: one place for the result contract's columns and formats.

A run folder holds ``trajectory.csv`` (one row per time step, the columns of its robot's
:meth:`~rrr_pin.mechanism.Mechanism.result_columns`) and ``summary.json`` (the run's
parameters and figures of merit); ``rrr-pin torques`` reads a motion CSV (the robot's
:func:`motion_columns`). This module holds

* the column lists of docs/results.md under their old names (:data:`CSV_COLUMNS`,
  :data:`MOTION_COLUMNS`, ...: the default robot's, the 3-RRR's, computed from its
  mechanism at each access), the phase names, and the text formats, floats in round-trip
  form (:func:`format_float`, :func:`csv_text`, :func:`trajectory_csv_text`,
  :func:`summary_json_text`);
* the readers: :func:`read_csv_table`, :func:`read_motion_csv`,
  :func:`read_trajectory_csv`, :func:`read_summary` and :func:`load_run` (the
  configuration and columns of a run folder), used by ``validate``, ``viz``, ``track``
  and the figures.

Writing a run folder all or nothing (the hidden build folder swapped in, the locks) is
:func:`rrr_pin.results.write_run`, which writes the files in the formats defined here.
Every reader raises :class:`~rrr_pin.errors.InputFileError` naming the file, and the row
and column where it can.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import (
    Any,
    Callable,
    Dict,
    Iterable,
    List,
    Mapping,
    NamedTuple,
    Optional,
    Sequence,
    SupportsFloat,
    Tuple,
    Union,
)

import numpy as np

from . import robots
from .csv_table import numeric_cells, parse_cell, read_csv_table
from .errors import InputFileError, format_value
from .mechanism import Mechanism
from .motion_csv import check_zero_columns, coordinate_columns
from .params import MAX_ROWS, Config, config_from_dict, load_config

__all__ = [
    "CSV_COLUMNS",
    "ColumnListAccess",
    "MOTION_COLUMNS",
    "Motion",
    "NUMERIC_COLUMNS",
    "PHASES",
    "PLATFORM_COLUMNS",
    "RESULT_COLUMNS",
    "SLIDER_COLUMNS",
    "SUMMARY_NAME",
    "TRAJECTORY_NAME",
    "check_motion_result",
    "column_list_access",
    "csv_text",
    "format_float",
    "load_run",
    "motion_columns",
    "numeric_cells",
    "parse_cell",
    "read_csv_table",
    "read_motion_csv",
    "read_summary",
    "read_trajectory_csv",
    "summary_json_text",
    "torque_columns",
    "trajectory_csv_text",
]

#: File names of a run folder.
TRAJECTORY_NAME = "trajectory.csv"
SUMMARY_NAME = "summary.json"

#: The phases a result row may be in.
PHASES: Tuple[str, ...] = ("ramp", "corner", "return", "hold")

# The column lists of docs/results.md under their old names: the default robot's
# (rrr_pin.robots.DEFAULT_KIND, the 3-RRR), computed from its mechanism at each access by
# the module's __getattr__ (PEP 562; nothing is kept). They are declared here without a
# value so that type checkers know them; this module's own code uses none of them (a
# run's columns are its mechanism's, Mechanism.result_columns and motion_columns).

#: Numeric columns of the result contract, in file order (the default robot's).
NUMERIC_COLUMNS: Tuple[str, ...]
#: All columns of the result contract, in file order, ``phase`` last (the default
#: robot's; any robot's: :meth:`~rrr_pin.mechanism.Mechanism.result_columns`).
RESULT_COLUMNS: Tuple[str, ...]
#: Column order of trajectory.csv (the default robot's result contract); a list, as the
#: run builds it (a new list at each access).
CSV_COLUMNS: List[str]
#: Task motion columns of a motion CSV (the default robot's: ``x, y, phi``, their rates
#: and accelerations).
PLATFORM_COLUMNS: Tuple[str, ...]
#: Slider motion columns of a motion CSV (the default robot's: ``s``, ``sd``, ``sdd`` per
#: slider).
SLIDER_COLUMNS: Tuple[str, ...]
#: Columns a motion CSV must have (``t`` is optional): the default robot's
#: (:func:`motion_columns` of another robot).
MOTION_COLUMNS: Tuple[str, ...]


def _default_robot() -> Mechanism:
    """The mechanism of the default kind with its default parameters."""
    return robots.mechanism(robots.DEFAULT_KIND)


def _task_block(robot: Mechanism) -> int:
    """How many columns of :func:`motion_columns` are the task's (coordinates, rates,
    accelerations)."""
    return 3 * len(robot.task_names)


#: The old names' values, from a mechanism.
_COLUMN_LISTS: Dict[str, Callable[[Mechanism], Sequence[str]]] = {
    "CSV_COLUMNS": lambda robot: list(robot.result_columns()),
    "MOTION_COLUMNS": lambda robot: motion_columns(robot),
    "NUMERIC_COLUMNS": lambda robot: tuple(c for c in robot.result_columns() if c != "phase"),
    "PLATFORM_COLUMNS": lambda robot: motion_columns(robot)[: _task_block(robot)],
    "RESULT_COLUMNS": lambda robot: robot.result_columns(),
    "SLIDER_COLUMNS": lambda robot: motion_columns(robot)[_task_block(robot) :],
}


class ColumnListAccess(NamedTuple):
    """A module's ``__getattr__`` and ``__dir__`` (PEP 562) serving some of this module's
    old column lists under their names there (:func:`column_list_access`)."""

    getattr: Callable[[str], Any]
    dir: Callable[[], List[str]]


def column_list_access(
    module: str, names: Sequence[str], namespace: Callable[[], Mapping[str, Any]]
) -> ColumnListAccess:
    """The ``__getattr__`` and ``__dir__`` of a module that re-exports some of this
    module's column lists (the default robot's, computed at each access here).

    Args:
        module: The module's name (in the AttributeError of another name).
        names: The lists it re-exports (each one of this module's).
        namespace: Its ``globals`` (what ``__dir__`` lists beside ``names``).
    """
    served = tuple(names)
    unknown = sorted(set(served) - set(_COLUMN_LISTS))
    if unknown:
        raise ValueError(f"not column lists of {__name__}: {', '.join(unknown)}")

    def get(name: str) -> Any:
        if name in served:
            return _COLUMN_LISTS[name](_default_robot())
        raise AttributeError(f"module '{module}' has no attribute '{name}'")

    def listed() -> List[str]:
        return sorted(set(namespace()) | set(served))

    return ColumnListAccess(get, listed)


def motion_columns(robot: Optional[Mechanism] = None) -> Tuple[str, ...]:
    """The columns a motion CSV of ``robot`` must have (``t`` is optional): its task
    coordinates, their rates and accelerations, then ``s``, ``sd``, ``sdd`` per slider.

    Args:
        robot: The mechanism (None: the default robot's, the 3-RRR's
            :data:`MOTION_COLUMNS`). The five-bar's: ``x, y, xd, yd, xdd, ydd, s1, s2,
            sd1, sd2, sdd1, sdd2``.
    """
    if robot is None:
        robot = _default_robot()
    task = robot.task_names
    sliders = range(1, robot.sizes.internal + 1)
    return (
        tuple(task)
        + coordinate_columns(task)[0]
        + tuple(f"{p}{i}" for p in ("s", "sd", "sdd") for i in sliders)
    )


class Motion(NamedTuple):
    """A motion read from CSV.

    Attributes:
        header: The file's column names, in order.
        rows: The file's cells as text, one list per data row.
        t: Times [s] (N,), or None when the file has no ``t`` column.
        pose: (N, task) task coordinates (x, y, phi for the 3-RRR) [m, m, rad].
        twist: (N, task) [m/s, m/s, rad/s].
        acc: (N, task) [m/s^2, m/s^2, rad/s^2].
        s: (N, internal) slider positions [m].
        sd: (N, internal) slider velocities [m/s].
        sdd: (N, internal) slider accelerations [m/s^2].
        columns: The columns read, in the order of the arrays above
            (:func:`motion_columns` of the file's robot).
    """

    header: List[str]
    rows: List[List[str]]
    t: Optional[np.ndarray]
    pose: np.ndarray
    twist: np.ndarray
    acc: np.ndarray
    s: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    columns: Tuple[str, ...]


def read_motion_csv(
    path: Union[str, Path], track: Optional[float] = None, robot: Optional[Mechanism] = None
) -> Motion:
    """Read and validate a motion CSV (the columns of :func:`motion_columns`: for the
    3-RRR ``x..phidd``, ``s1..sdd3``; optional ``t``).

    Args:
        path: The file.
        track: Half-length l2 of the sliders' track [m]: a slider position with
            ``|s_i| > l2`` is refused. None skips that check.
        robot: The mechanism whose columns the file has (None: the default robot's, the
            3-RRR's). A
            coordinate outside its task (the five-bar's phi) may be in the file only as
            0 (:func:`~rrr_pin.motion_csv.check_zero_columns`).

    Raises:
        InputFileError: Missing file, empty file, more than
            :data:`~rrr_pin.params.MAX_ROWS` data rows, missing or duplicate columns, a
            cell that is not a finite plain number (:func:`parse_cell`), a slider off its
            track, a column of a coordinate outside the task that is not 0 (naming row
            and column), or non-increasing ``t``.
    """
    p = Path(path)
    if robot is None:
        robot = _default_robot()
    columns = motion_columns(robot)
    task = robot.task_names
    header, table = read_csv_table(p, "motion", max_rows=MAX_ROWS)
    missing = [c for c in columns if c not in header]
    if missing:
        raise InputFileError(f"missing column(s) {', '.join(missing)}", path=str(p))
    dup = sorted({c for c in header if header.count(c) > 1})
    if dup:
        raise InputFileError(f"duplicate column(s) {', '.join(dup)}", path=str(p))
    rows = table[1:]
    if not rows:
        raise InputFileError("no data rows", path=str(p))
    zero = tuple(c for c in coordinate_columns(task)[1] if c in header)
    cols = columns + (("t",) if "t" in header else ()) + zero
    values = numeric_cells(rows, header, cols, p)
    check_zero_columns(values[:, len(cols) - len(zero) :], zero, task, str(p))
    t = None
    if "t" in header:
        t = values[:, len(columns)]
        bad = np.nonzero(np.diff(t) <= 0)[0]
        if bad.size:
            r = int(bad[0]) + 2
            raise InputFileError(
                f"t = {format_value(float(t[r - 1]))} does not increase "
                f"(previous {format_value(float(t[r - 2]))})",
                path=str(p),
                row=r,
                column="t",
            )
    nt = len(task)
    ni = (len(columns) - 3 * nt) // 3  # sliders
    # the blocks of the columns: pose, twist, acc (nt each), s, sd, sdd (ni each)
    edges = np.cumsum([0] + [nt] * 3 + [ni] * 3)
    pose, twist, acc, s, sd, sdd = (
        values[:, a:b] for a, b in zip(edges[:-1], edges[1:], strict=True)
    )
    if track is not None:
        # the track's ends are reachable exactly; 1e-9 relative absorbs a written round-off
        off = np.abs(s) > track * (1.0 + 1e-9)
        if np.any(off):
            r, i = (int(a) for a in np.argwhere(off)[0])
            raise InputFileError(
                f"s{i + 1} = {format_value(float(s[r, i]))} m is off the slider "
                f"track |s| <= l2 = {format_value(track)} m",
                path=str(p),
                row=r + 1,
                column=f"s{i + 1}",
            )
    return Motion(header, rows, t, pose, twist, acc, s, sd, sdd, columns)


def check_motion_result(
    motion: Motion, k: int, results: Mapping[str, float], path: Union[str, Path]
) -> None:
    """Refuse a row whose computed values are not finite (its inputs overflow).

    Args:
        motion: The motion read.
        k: 0-based row.
        results: Computed column name -> value of that row.
        path: The motion file, for the message.

    Raises:
        InputFileError: Naming the row and the input cell of largest magnitude (the one
            that overflows, e.g. ``sdd1 = 1e308``) and the first non-finite result.
    """
    bad = [c for c, v in results.items() if not math.isfinite(v)]
    if not bad:
        return
    cells = {
        c: float(x)
        for c, x in zip(
            motion.columns,
            np.concatenate(
                [
                    motion.pose[k],
                    motion.twist[k],
                    motion.acc[k],
                    motion.s[k],
                    motion.sd[k],
                    motion.sdd[k],
                ]
            ),
            strict=True,
        )
    }
    culprit = max(cells, key=lambda c: abs(cells[c]))
    raise InputFileError(
        f"{bad[0]} = {format_value(results[bad[0]])}: the row's values overflow the dynamics "
        f"({culprit} = {format_value(cells[culprit])} is the largest)",
        path=str(path),
        row=k + 1,
        column=culprit,
    )


def format_float(x: SupportsFloat) -> str:
    """Shortest text that reads back as the same float (reproducible output)."""
    return repr(float(x))


def csv_text(header: Sequence[str], rows: Iterable[Sequence[object]]) -> str:
    """CSV text with floats in round-trip form."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow([format_float(c) if isinstance(c, (float, np.floating)) else c for c in row])
    return buf.getvalue()


def torque_columns(robot: Optional[Mechanism] = None) -> List[str]:
    """Columns that ``rrr-pin torques`` adds to a motion file: the robot's joint columns
    (:meth:`~rrr_pin.mechanism.Mechanism.joint_column_names`), ``tau`` per actuator, ``f``
    per slider.

    Args:
        robot: The mechanism (None: the default robot's, the 3-RRR's ``theta1..3,
            beta1..3, tau1..3, f1..3``; the five-bar's ``theta1, theta2, beta1, beta2,
            tau1, tau2, f1, f2``).
    """
    if robot is None:
        robot = _default_robot()
    return (
        list(robot.joint_column_names())
        + [f"tau{i}" for i in range(1, robot.sizes.actuated + 1)]
        + [f"f{i}" for i in range(1, robot.sizes.internal + 1)]
    )


def trajectory_csv_text(columns: Mapping[str, np.ndarray], order: Sequence[str]) -> str:
    """trajectory.csv text: the columns in ``order``, floats in round-trip form."""
    n = len(columns[order[0]])
    cols = [columns[c] for c in order]
    rows = ([c[k] if isinstance(c[k], str) else float(c[k]) for c in cols] for k in range(n))
    return csv_text(order, rows)


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def summary_json_text(summary: Mapping[str, Any]) -> str:
    """summary.json text: indented JSON, numpy scalars and arrays as plain numbers and lists."""
    return json.dumps(summary, indent=2, default=_json_default) + "\n"


def read_trajectory_csv(
    path: Union[str, Path], contract: Optional[Sequence[str]] = None
) -> Dict[str, np.ndarray]:
    """Read a result CSV (docs/results.md, "trajectory.csv") into a column mapping.

    Blank lines are skipped. Cells are read by :func:`parse_cell` and may be ``nan`` or
    ``inf``, since a result may hold non-finite values; an empty cell is an error.

    Args:
        path: The CSV file.
        contract: The columns the table must have (the robot's
            :meth:`~rrr_pin.mechanism.Mechanism.result_columns`; None: the default
            robot's, the 3-RRR's).

    Returns:
        One array per column of the file: float arrays [SI units] for every contract
        column but ``phase``, a str array for ``phase``. Extra columns are kept, as
        floats when all their cells are numbers and as str otherwise.

    Raises:
        InputFileError: Missing or unreadable file, no header or no data rows, duplicate
            or missing contract columns, a row with the wrong number of cells, a
            non-numeric cell in a numeric column or an unknown phase (naming the 1-based
            data row and the column).
    """
    p = Path(path)
    if contract is None:
        contract = _default_robot().result_columns()
    header, table = read_csv_table(p, "trajectory")
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise InputFileError(f"duplicate column(s) {', '.join(dup)}", path=str(p))
    missing = [col for col in contract if col not in header]
    if missing:
        raise InputFileError(
            f"missing column(s) {', '.join(missing)}",
            path=str(p),
            column=missing[0] if len(missing) == 1 else None,
        )
    rows = table[1:]
    if not rows:
        raise InputFileError("no data rows", path=str(p))
    for r, row in enumerate(rows, start=1):
        if len(row) != len(header):
            raise InputFileError(
                f"has {len(row)} cells, header has {len(header)}", path=str(p), row=r
            )

    out: Dict[str, np.ndarray] = {}
    numeric = set(contract) - {"phase"}
    for k, name in enumerate(header):
        cells = [row[k].strip() for row in rows]
        if name == "phase":
            for r, cell in enumerate(cells, start=1):
                if cell not in PHASES:
                    raise InputFileError(
                        f"unknown phase {format_value(cell)} (expected one of {', '.join(PHASES)})",
                        path=str(p),
                        row=r,
                        column=name,
                    )
            out[name] = np.array(cells, dtype=str)
            continue
        values = np.empty(len(cells))
        is_numeric = True
        for r, cell in enumerate(cells, start=1):
            try:
                values[r - 1] = parse_cell(cell, path=p, row=r, column=name, finite=False)
            except InputFileError:
                if name in numeric:
                    raise
                is_numeric = False
                break
        out[name] = values if is_numeric else np.array(cells, dtype=str)
    return out


def read_summary(path: Union[str, Path], hint: str = "") -> Dict[str, Any]:
    """A run's summary.json, checked to hold its ``parameters`` table.

    Args:
        path: The summary.json file.
        hint: Appended to the messages of a missing file or table (e.g.
            ``" (or pass --config)"``).

    Raises:
        InputFileError: Missing or unreadable file, not JSON, or no ``parameters`` table.
    """
    sp = Path(path)
    try:
        # utf-8-sig: a byte-order mark added by an editor is not part of the JSON
        summary = json.loads(sp.read_text(encoding="utf-8-sig"))
    except FileNotFoundError as e:
        raise InputFileError(f"summary.json not found{hint}", path=str(sp)) from e
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputFileError(f"cannot read summary.json ({e})", path=str(sp)) from e
    if not isinstance(summary, dict) or not isinstance(summary.get("parameters"), dict):
        raise InputFileError(f'summary.json has no "parameters" table{hint}', path=str(sp))
    return summary


def load_run(
    run_dir: Union[str, Path],
    config_path: Optional[Union[str, Path]] = None,
    hint: str = " (or pass --config)",
) -> Tuple[Config, Dict[str, np.ndarray]]:
    """The configuration and the columns of a run folder.

    summary.json is read first (it is what makes a folder a run folder), then
    trajectory.csv (:func:`read_trajectory_csv`).

    Args:
        run_dir: Folder with ``trajectory.csv`` (and ``summary.json``).
        config_path: TOML configuration to use instead of ``summary.json``'s parameters
            (summary.json is then not read).
        hint: Appended to the message of a missing summary.json or parameters table.

    Returns:
        ``(config, columns)``: the run's configuration and its trajectory.csv columns.

    Raises:
        InputFileError: Missing folder, missing or malformed trajectory.csv or summary.json.
        ConfigError: Bad configuration.
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise InputFileError("run folder not found", path=str(run_dir))
    if config_path is not None:
        config = load_config(config_path)
    else:
        sp = run_dir / SUMMARY_NAME
        summary = read_summary(sp, hint)
        config = config_from_dict(summary["parameters"], source=str(sp))
    # the table the run's robot writes (the configuration says which robot)
    contract = config.mechanism.result_columns()
    return config, read_trajectory_csv(run_dir / TRAJECTORY_NAME, contract)


# the old column lists: the default robot's, computed at each access (a mechanism is cheap
# to build; a kept copy would not follow the registry)
__getattr__, __dir__ = column_list_access(__name__, tuple(_COLUMN_LISTS), globals)
