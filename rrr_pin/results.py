"""Reading motion files and writing results atomically.

Every writer here writes to a temporary file beside the target and moves it into place
only once complete, so a failure never leaves a half-written result.
"""

from __future__ import annotations

import csv
import io
import math
import os
import tempfile
from pathlib import Path
from typing import Dict, Iterable, List, NamedTuple, Optional, Sequence, Union

import numpy as np

from .errors import InputFileError, OutputError

#: Platform motion columns of a motion CSV (DESIGN.md).
PLATFORM_COLUMNS = ("x", "y", "phi", "xd", "yd", "phid", "xdd", "ydd", "phidd")
#: Slider motion columns of a motion CSV.
SLIDER_COLUMNS = tuple(f"{p}{i}" for p in ("s", "sd", "sdd") for i in (1, 2, 3))
#: Columns a motion CSV must have (``t`` is optional).
MOTION_COLUMNS = PLATFORM_COLUMNS + SLIDER_COLUMNS


class Motion(NamedTuple):
    """A motion read from CSV.

    Attributes:
        header: The file's column names, in order.
        rows: The file's cells as text, one list per data row.
        t: Times [s] (N,), or None when the file has no ``t`` column.
        pose: (N, 3) x, y, phi [m, m, rad].
        twist: (N, 3) [m/s, m/s, rad/s].
        acc: (N, 3) [m/s^2, m/s^2, rad/s^2].
        s: (N, 3) slider positions [m].
        sd: (N, 3) slider velocities [m/s].
        sdd: (N, 3) slider accelerations [m/s^2].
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


def read_motion_csv(path: Union[str, Path]) -> Motion:
    """Read and validate a motion CSV (columns ``x..phidd``, ``s1..sdd3``, optional ``t``).

    Raises:
        InputFileError: Missing file, empty file, missing columns, a cell that is not a
            finite number (naming row and column), or non-increasing ``t``.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError as e:
        raise InputFileError("motion file not found", path=str(p)) from e
    except (OSError, UnicodeDecodeError) as e:
        raise InputFileError(f"cannot read motion file ({e})", path=str(p)) from e
    try:
        table = list(csv.reader(io.StringIO(text)))
    except csv.Error as e:
        raise InputFileError(f"malformed CSV: {e}", path=str(p)) from e
    table = [r for r in table if any(c.strip() for c in r)]
    if not table:
        raise InputFileError("empty file (no header)", path=str(p))
    header = [c.strip() for c in table[0]]
    missing = [c for c in MOTION_COLUMNS if c not in header]
    if missing:
        raise InputFileError(f"missing column(s) {', '.join(missing)}", path=str(p))
    dup = sorted({c for c in header if header.count(c) > 1})
    if dup:
        raise InputFileError(f"duplicate column(s) {', '.join(dup)}", path=str(p))
    rows = table[1:]
    if not rows:
        raise InputFileError("no data rows", path=str(p))
    cols = MOTION_COLUMNS + (("t",) if "t" in header else ())
    idx = {c: header.index(c) for c in cols}
    values = np.empty((len(rows), len(cols)))
    for r, row in enumerate(rows, start=1):
        if len(row) != len(header):
            raise InputFileError(f"has {len(row)} cells, header has {len(header)}",
                                 path=str(p), row=r)
        for k, c in enumerate(cols):
            cell = row[idx[c]].strip()
            try:
                val = float(cell)
            except ValueError:
                raise InputFileError(f"not a number: {cell!r}", path=str(p), row=r,
                                     column=c) from None
            if not math.isfinite(val):
                raise InputFileError(f"not a finite number: {cell!r}", path=str(p), row=r,
                                     column=c)
            values[r - 1, k] = val
    t = None
    if "t" in header:
        t = values[:, -1]
        bad = np.nonzero(np.diff(t) <= 0)[0]
        if bad.size:
            r = int(bad[0]) + 2
            raise InputFileError(f"t = {t[r - 1]!r} does not increase (previous {t[r - 2]!r})",
                                 path=str(p), row=r, column="t")
    v = values
    return Motion(header, rows, t, v[:, 0:3], v[:, 3:6], v[:, 6:9], v[:, 9:12], v[:, 12:15],
                  v[:, 15:18])


def format_float(x: float) -> str:
    """Shortest text that reads back as the same float (reproducible output)."""
    return repr(float(x))


def atomic_write_text(path: Union[str, Path], text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and an atomic rename.

    Raises:
        OutputError: The directory cannot be written.
    """
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=parent)
    except OSError as e:
        raise OutputError(f"cannot write to {parent}: {e.strerror or e}") from e
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
        os.replace(tmp, p)
    except OSError as e:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise OutputError(f"cannot write {p}: {e.strerror or e}") from e


def csv_text(header: Sequence[str], rows: Iterable[Sequence[object]]) -> str:
    """CSV text with floats in round-trip form."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow([format_float(c) if isinstance(c, (float, np.floating)) else c for c in row])
    return buf.getvalue()


def torque_columns() -> List[str]:
    """Columns that ``rrr-pin torques`` adds to a motion file."""
    return [f"{p}{i}" for p in ("theta", "beta", "tau", "f") for i in (1, 2, 3)]
