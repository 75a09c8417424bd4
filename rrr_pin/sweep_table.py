"""sweep.csv: its columns, its rows as text cells, and reading an earlier one to resume.

``DIR/sweep.csv`` has the columns ``case``, the grid keys, ``status``, the metric
columns (:func:`metric_columns` of the robot's actuator count: :data:`METRIC_COLUMNS` for
the 3-RRR) and :data:`INPUTS_COLUMN`, one row per case in case order; floats are written
in round-trip form. The engine (:mod:`rrr_pin.sweep`) rewrites it atomically
as cases finish, so that a killed sweep resumes where it stopped: a case whose row in an
existing ``sweep.csv`` has status ``ok`` (and finite metrics) and was computed from the
same inputs (its ``inputs_sha256``, :func:`~rrr_pin.sweep_spec.inputs_key`, equals the
case's now) is not run again and its row is kept verbatim. The metric cells of an earlier
``ok`` row are read by the package's one cell parser
(:func:`~rrr_pin.run_folder.parse_cell`): a cell that is not a number (``1_000``, text,
empty) means the file is not the sweep's own and is refused naming the row and column,
before any case runs; ``nan`` or ``inf`` in such a row (not a finished case) is run again.
A table whose per-actuator columns are those of another actuator count (a five-bar's
``peak_tau1..2`` read by a 3-RRR sweep, or the reverse) is another robot's sweep and is
refused likewise, naming the file and the column.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from pathlib import Path
from typing import Any, Dict, Iterable, List, Mapping, Sequence, Tuple, Union

import numpy as np

from .errors import InputFileError
from .results import atomic_write_text
from .run_folder import csv_text, format_float, parse_cell
from .sweep_spec import Case, SweepSpec

__all__ = [
    "CSV_NAME",
    "INPUTS_COLUMN",
    "METRIC_COLUMNS",
    "STATUS_OK",
    "case_row",
    "header",
    "metric_columns",
    "read_sweep_csv",
]

#: The metric columns' names per actuator, in their order (``peak_tau1`` ...).
_PER_ACTUATOR = ("peak_tau", "rms_tau", "peak_taubar")
_PER_ACTUATOR_RE = re.compile(r"(?:peak_tau|rms_tau|peak_taubar)([0-9]+)")


def metric_columns(actuated: int = 3) -> Tuple[str, ...]:
    """Result columns of sweep.csv after ``case``, the grid keys and ``status``, for a
    robot of ``actuated`` base actuators: ``peak_tau1..N``, ``rms_tau1..N``,
    ``peak_taubar1..N`` [N m], ``limit_active_fraction`` [-], ``wall_time_s`` [s].

    Args:
        actuated: The robot's actuator count (``Mechanism.sizes.actuated``).
    """
    return tuple(f"{name}{i}" for name in _PER_ACTUATOR for i in range(1, actuated + 1)) + (
        "limit_active_fraction",
        "wall_time_s",
    )


#: Result columns of the 3-RRR's sweep.csv (three actuators): :func:`metric_columns`.
METRIC_COLUMNS: Tuple[str, ...] = metric_columns(3)
#: Last column: SHA-256 of the case's configuration and of every file it names, as the
#: run read them (:func:`~rrr_pin.sweep_spec.inputs_key`); resume compares it.
INPUTS_COLUMN = "inputs_sha256"
#: Status of a case that ran to the end.
STATUS_OK = "ok"
#: File names inside the output folder.
CSV_NAME = "sweep.csv"


def header(spec: SweepSpec) -> List[str]:
    """sweep.csv header: ``case``, the grid keys, ``status``, the metric columns of the
    spec's robot (:func:`metric_columns` of ``spec.actuated``), :data:`INPUTS_COLUMN`."""
    return ["case", *spec.keys, "status", *metric_columns(spec.actuated), INPUTS_COLUMN]


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, (float, np.floating)):
        return format_float(float(value))
    if isinstance(value, (list, tuple)):
        return json.dumps(_plain(value))
    return str(value)


def _plain(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def case_row(spec: SweepSpec, case: Case, result_row: Mapping[str, Any]) -> Dict[str, str]:
    """The sweep.csv row of a case, as text cells."""
    cells = {"case": case.case_id}
    cells.update({k: _cell(v) for k, v in zip(spec.keys, case.values, strict=True)})
    columns = ("status", *metric_columns(spec.actuated), INPUTS_COLUMN)
    cells.update({c: _cell(result_row.get(c)) for c in columns})
    return cells


def read_sweep_csv(path: Union[str, Path], actuated: int = 3) -> Dict[str, Dict[str, str]]:
    """Rows of an existing sweep.csv by case id (empty when the file does not exist).

    Args:
        path: The earlier sweep.csv.
        actuated: Actuator count of this sweep's robot (its columns,
            :func:`metric_columns`); 3 for the 3-RRR.

    Raises:
        InputFileError: The file cannot be read or has no ``case`` / ``status`` column,
            or its per-actuator columns are another actuator count's (naming the column),
            or a row with status ``ok`` has a metric cell (:func:`metric_columns`) that is
            not a number (naming the file, the row, 1-based after the header, and the
            column).
    """
    p = Path(path)
    if not p.exists():
        return {}
    try:
        text = p.read_text(encoding="utf-8")
        reader = csv.DictReader(io.StringIO(text))
        rows = list(reader)
        fields = reader.fieldnames or []
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise InputFileError(f"cannot read the earlier sweep results ({e})", path=str(p)) from e
    if not fields and not rows:
        return {}
    if "case" not in fields or "status" not in fields:
        raise InputFileError("not a sweep.csv (no 'case' or 'status' column)", path=str(p))
    _check_actuators(p, fields, actuated)
    columns = metric_columns(actuated)
    present = [c for c in columns if c in fields]  # a column missing: run again
    for number, r in enumerate(rows, start=1):
        if r.get("status") == STATUS_OK:
            for c in present:
                # a short row has None there: refused like an empty cell
                parse_cell(r[c] or "", path=p, row=number, column=c, finite=False)
    return {r["case"]: r for r in rows if r.get("case")}


def _check_actuators(path: Path, fields: Sequence[str], actuated: int) -> None:
    """Refuse a table whose per-actuator columns (``peak_tau<i>`` ...) are those of
    another actuator count than ``actuated``: another robot's sweep, whose rows this
    sweep would silently drop (a missing column alone is an older table: run again).

    Raises:
        InputFileError: A column's index is past ``actuated``, or the largest index is
            below it (naming the file and the column).
    """
    found = [(int(m.group(1)), c) for c in fields if (m := _PER_ACTUATOR_RE.fullmatch(c))]
    if not found:
        return
    top = max(i for i, _ in found)
    if top == actuated:
        return
    # the first column (in file order) that is not this robot's, else the last index's
    column = next(c for i, c in found if i == top or i > actuated)
    raise InputFileError(
        f"the columns of a robot with {top} actuators, this sweep's robot has {actuated} "
        f"(peak_tau1..peak_tau{actuated}): an earlier sweep of another robot; delete the "
        "file or choose another --out",
        path=str(path),
        column=column,
    )


def _finished(row: Mapping[str, str], actuated: int = 3) -> bool:
    """Whether an earlier row (of :func:`read_sweep_csv`, its cells checked) is a finished
    case: status ``ok`` and every metric (:func:`metric_columns` of ``actuated``) a
    finite number."""
    if row.get("status") != STATUS_OK:
        return False
    try:
        return all(
            math.isfinite(parse_cell(row[c], path=CSV_NAME, row=1, column=c, finite=False))
            for c in metric_columns(actuated)
        )
    except (KeyError, AttributeError, InputFileError):
        return False


def _write_csv(path: Path, head: Sequence[str], rows: Iterable[Mapping[str, str]]) -> None:
    atomic_write_text(path, csv_text(head, ([r.get(c, "") for c in head] for r in rows)))
