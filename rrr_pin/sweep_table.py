"""sweep.csv: its columns, its rows as text cells, and reading an earlier one to resume.

``DIR/sweep.csv`` has the columns ``case``, the grid keys, ``status``,
:data:`METRIC_COLUMNS` and :data:`INPUTS_COLUMN`, one row per case in case order; floats
are written in round-trip form. The engine (:mod:`rrr_pin.sweep`) rewrites it atomically
as cases finish, so that a killed sweep resumes where it stopped: a case whose row in an
existing ``sweep.csv`` has status ``ok`` (and finite metrics) and was computed from the
same inputs (its ``inputs_sha256``, :func:`~rrr_pin.sweep_spec.inputs_key`, equals the
case's now) is not run again and its row is kept verbatim. The metric cells of an earlier
``ok`` row are read by the package's one cell parser
(:func:`~rrr_pin.run_folder.parse_cell`): a cell that is not a number (``1_000``, text,
empty) means the file is not the sweep's own and is refused naming the row and column,
before any case runs; ``nan`` or ``inf`` in such a row (not a finished case) is run again.
"""

from __future__ import annotations

import csv
import io
import json
import math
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
    "read_sweep_csv",
]

#: Result columns of sweep.csv after ``case``, the grid keys and ``status``.
METRIC_COLUMNS: Tuple[str, ...] = (
    tuple(f"peak_tau{i}" for i in (1, 2, 3))
    + tuple(f"rms_tau{i}" for i in (1, 2, 3))
    + tuple(f"peak_taubar{i}" for i in (1, 2, 3))
    + ("limit_active_fraction", "wall_time_s")
)
#: Last column: SHA-256 of the case's configuration and of every file it names, as the
#: run read them (:func:`~rrr_pin.sweep_spec.inputs_key`); resume compares it.
INPUTS_COLUMN = "inputs_sha256"
#: Status of a case that ran to the end.
STATUS_OK = "ok"
#: File names inside the output folder.
CSV_NAME = "sweep.csv"


def header(spec: SweepSpec) -> List[str]:
    """sweep.csv header: ``case``, the grid keys, ``status``, :data:`METRIC_COLUMNS`,
    :data:`INPUTS_COLUMN`."""
    return ["case", *spec.keys, "status", *METRIC_COLUMNS, INPUTS_COLUMN]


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
    cells.update({c: _cell(result_row.get(c)) for c in ("status", *METRIC_COLUMNS, INPUTS_COLUMN)})
    return cells


def read_sweep_csv(path: Union[str, Path]) -> Dict[str, Dict[str, str]]:
    """Rows of an existing sweep.csv by case id (empty when the file does not exist).

    Raises:
        InputFileError: The file cannot be read or has no ``case`` / ``status`` column,
            or a row with status ``ok`` has a metric cell (:data:`METRIC_COLUMNS`) that is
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
    present = [c for c in METRIC_COLUMNS if c in fields]  # a column missing: run again
    for number, r in enumerate(rows, start=1):
        if r.get("status") == STATUS_OK:
            for c in present:
                # a short row has None there: refused like an empty cell
                parse_cell(r[c] or "", path=p, row=number, column=c, finite=False)
    return {r["case"]: r for r in rows if r.get("case")}


def _finished(row: Mapping[str, str]) -> bool:
    """Whether an earlier row (of :func:`read_sweep_csv`, its cells checked) is a finished
    case: status ``ok`` and every metric a finite number."""
    if row.get("status") != STATUS_OK:
        return False
    try:
        return all(
            math.isfinite(parse_cell(row[c], path=CSV_NAME, row=1, column=c, finite=False))
            for c in METRIC_COLUMNS
        )
    except (KeyError, AttributeError, InputFileError):
        return False


def _write_csv(path: Path, head: Sequence[str], rows: Iterable[Mapping[str, str]]) -> None:
    atomic_write_text(path, csv_text(head, ([r.get(c, "") for c in head] for r in rows)))
