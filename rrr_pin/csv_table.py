"""CSV tables: the one cell parser and the one table reader of every CSV file the package
reads (motion files, run folders' trajectory.csv, sweep tables).

Below every file format: it knows no columns, only cells and rows, so the readers of the
configuration's own files (:mod:`rrr_pin.motion_csv`) and of the run folder
(:mod:`rrr_pin.run_folder`, which re-exports the names here) share it.
"""

from __future__ import annotations

import csv
import io
import math
import re
from pathlib import Path
from typing import Optional, Sequence, Union

import numpy as np

from .errors import InputFileError, format_value

__all__ = [
    "numeric_cells",
    "parse_cell",
    "read_csv_table",
]

#: A number as a cell may hold it: ASCII digits with an optional sign, decimal point and
#: exponent (``0.25``, ``-1.5e-3``, ``.5``, ``2.``, ``+3E+02``). Python's float() reads more
#: (``1_000``, Unicode digits such as ``١``, ``nan``, ``infinity``), which a CSV cell is not.
_PLAIN_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
#: The non-finite values a result CSV may hold (what format_float writes, and float()'s
#: other spellings of them).
_NON_FINITE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.IGNORECASE)
#: A character no plain number holds (numeric_cells' fast path; line ends join the cells).
_NOT_PLAIN_CHAR = re.compile(r"[^0-9eE.+\-\n]")


def parse_cell(
    text: str,
    *,
    path: Union[str, Path],
    row: int,
    column: str,
    finite: bool = True,
) -> float:
    """The number a CSV cell holds: the one parser of every CSV reader of the package.

    The cell is stripped of surrounding whitespace; what remains must be a plain decimal
    number (:data:`_PLAIN_NUMBER`: ASCII digits, optional sign, decimal point and
    exponent), or, with ``finite=False``, ``nan``, ``inf`` or ``infinity`` (any case,
    optional sign). Underscores (``1_000``), hexadecimal, other digits and empty cells
    are refused, as are numbers that overflow to infinity (``1e999``) when ``finite``.

    Args:
        text: The cell as read.
        path: The file, for the message.
        row: 1-based data row (header excluded), for the message.
        column: Column name, for the message.
        finite: Refuse ``nan`` and infinities (a result CSV may hold them).

    Raises:
        InputFileError: Naming the file, row and column.
    """
    cell = text.strip()
    if _PLAIN_NUMBER.fullmatch(cell) is not None:
        value = float(cell)
        if math.isfinite(value) or not finite:
            return value
        raise InputFileError(
            f"not a finite number: {format_value(cell)} (it overflows)",
            path=str(path),
            row=row,
            column=column,
        )
    if _NON_FINITE.fullmatch(cell) is not None:
        if not finite:
            return float(cell)
        raise InputFileError(
            f"not a finite number: {format_value(cell)}", path=str(path), row=row, column=column
        )
    raise InputFileError(
        f"not a number: {format_value(cell)} (a cell holds a plain decimal number such as -1.5e-3)",
        path=str(path),
        row=row,
        column=column,
    )


def _over_row_limit(p: Path, max_rows: int) -> bool:
    """Whether the CSV file has more than ``max_rows`` non-blank records after its header,
    read in bounded memory: line ends counted in binary chunks (a data row needs one
    before it, so their count bounds the rows), and, only when that bound exceeds the
    limit, the records counted as the csv module reads them, one at a time."""
    ends = 0
    with p.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            ends += chunk.count(b"\n") + chunk.count(b"\r")
    if ends <= max_rows:
        return False
    n = 0
    with p.open(encoding="utf-8-sig", newline="") as f:
        for r in csv.reader(f):
            if any(c.strip() for c in r):
                n += 1
                if n > max_rows + 1:  # the header and max_rows data rows
                    return True
    return False


def read_csv_table(path: Union[str, Path], what: str, max_rows: Optional[int] = None):
    """Header and non-blank rows of a CSV file (cells as text).

    Args:
        path: The file.
        what: What the file is, for messages (``"motion"``, ``"trajectory"``).
        max_rows: Most data rows accepted (None: no limit), counted before the file is
            read into memory, so a file over the limit is refused in bounded memory.

    Returns:
        ``(header, table)``: stripped column names and all non-blank rows, header first.

    Raises:
        InputFileError: Missing, unreadable, malformed or empty file, or more than
            ``max_rows`` data rows.
    """
    p = Path(path)
    try:
        if max_rows is not None and _over_row_limit(p, max_rows):
            raise InputFileError(
                f"more than {max_rows:,} data rows (the most a run may have)", path=str(p)
            )
        # utf-8-sig: a byte-order mark (Excel's "CSV UTF-8") is not part of the first name
        text = p.read_text(encoding="utf-8-sig")
    except FileNotFoundError as e:
        raise InputFileError(f"{what} file not found", path=str(p)) from e
    except (OSError, UnicodeDecodeError) as e:
        raise InputFileError(f"cannot read {what} file ({e})", path=str(p)) from e
    except csv.Error as e:
        raise InputFileError(f"malformed CSV: {e}", path=str(p)) from e
    try:
        table = list(csv.reader(io.StringIO(text)))
    except csv.Error as e:
        raise InputFileError(f"malformed CSV: {e}", path=str(p)) from e
    table = [r for r in table if any(c.strip() for c in r)]
    if not table:
        raise InputFileError("empty file (no header)", path=str(p))
    return [c.strip() for c in table[0]], table


def numeric_cells(
    rows: Sequence[Sequence[str]],
    header: Sequence[str],
    names: Sequence[str],
    path: Union[str, Path],
) -> np.ndarray:
    """The cells of columns ``names`` as finite floats, (len(rows), len(names)).

    Raises:
        InputFileError: A row with another cell count than the header, or a cell that
            is not a finite plain number (:func:`parse_cell`; naming the file, its
            1-based data row and column).
    """
    idx = [list(header).index(c) for c in names]
    width = len(header)
    for r, row in enumerate(rows, start=1):
        if len(row) != width:
            raise InputFileError(f"has {len(row)} cells, header has {width}", path=str(path), row=r)
    values = np.empty((len(rows), len(names)))
    # Fast path, a column at a time, with parse_cell's rule: a column whose cells use only
    # the characters of plain numbers (checked at once on the joined text) and all read
    # as finite floats holds plain numbers only (restricted to those characters, float()
    # reads exactly the plain-number pattern). Otherwise the cell-by-cell pass below
    # raises at the first bad cell, in row order.
    for k, i in enumerate(idx):
        cells = [row[i].strip() for row in rows]
        if _NOT_PLAIN_CHAR.search("\n".join(cells)) is not None:
            break
        try:
            values[:, k] = [float(c) for c in cells]
        except ValueError:
            break
        if not np.all(np.isfinite(values[:, k])):
            break
    else:
        return values
    for r, row in enumerate(rows, start=1):
        for c, i in zip(names, idx, strict=True):
            parse_cell(row[i], path=path, row=r, column=c)
    raise RuntimeError("numeric_cells: a column failed the fast path but no cell fails")
