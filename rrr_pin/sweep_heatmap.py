"""The sweep's heat map: the peak-torque ratio over two grid axes, as a table and a PNG."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from .errors import ConfigError, InputFileError, format_value
from .results import atomic_write
from .run_folder import parse_cell
from .sweep_spec import Case, SweepSpec
from .sweep_table import CSV_NAME, STATUS_OK, _cell

__all__ = [
    "HEATMAP_NAME",
    "heatmap_keys",
    "heatmap_table",
    "torque_ratio",
    "write_heatmap",
]

#: File name of the heat map inside the output folder.
HEATMAP_NAME = "heatmap.png"


def heatmap_keys(
    spec: SweepSpec, keys: Optional[Sequence[str]] = None
) -> Optional[Tuple[str, str]]:
    """The two grid axes of the heat map.

    Args:
        spec: The sweep specification.
        keys: Two grid keys chosen by the user (``--heatmap KEY1,KEY2``), or None for the
            first two grid keys with more than one value.

    Returns:
        ``(row key, column key)``, or None when the grid has fewer than two axes with
        more than one value and none were chosen.

    Raises:
        ConfigError: A chosen key is not a grid key, or the two keys are the same.
    """
    if keys is None:
        multi = [k for k, v in spec.grid if len(v) > 1]
        return (multi[0], multi[1]) if len(multi) >= 2 else None
    keys = [k.strip() for k in keys]
    if len(keys) != 2 or keys[0] == keys[1]:
        raise ConfigError(
            f"needs two different grid keys KEY1,KEY2, got {format_value(','.join(keys))}",
            key="--heatmap",
        )
    for k in keys:
        if k not in spec.keys:
            raise ConfigError(
                f"{format_value(k)} is not a grid key (grid keys: {', '.join(spec.keys)})",
                key="--heatmap",
            )
    return keys[0], keys[1]


def torque_ratio(row: Mapping[str, Any], actuated: int = 3) -> float:
    """Peak-torque ratio max_i peak|tau_i| / max_i peak|taubar_i| [-] of a row, over the
    robot's actuators (NaN if failed, or if a cell is missing or not a number by
    :func:`~rrr_pin.run_folder.parse_cell`).

    Args:
        row: A sweep.csv row (text cells) or a case's result row (floats).
        actuated: The robot's actuator count (``peak_tau1..N``); 3 for the 3-RRR.
    """
    if row.get("status") != STATUS_OK:
        return math.nan

    def cell(column: str) -> float:
        return parse_cell(str(row[column]), path=CSV_NAME, row=1, column=column, finite=False)

    try:
        num = max(cell(f"peak_tau{i}") for i in range(1, actuated + 1))
        den = max(cell(f"peak_taubar{i}") for i in range(1, actuated + 1))
    except (KeyError, InputFileError):
        return math.nan
    return num / den if den > 0 else math.nan


def heatmap_table(
    spec: SweepSpec, cases: Sequence[Case], rows: Sequence[Mapping[str, Any]], keys: Tuple[str, str]
) -> np.ndarray:
    """Mean peak-torque ratio (:func:`torque_ratio`, over the spec's robot's actuators)
    per cell of two grid axes.

    Every other grid axis is averaged out: a cell is the mean of the ratio over the
    cases with status ok at that pair of values (NaN when none is ok).

    Args:
        spec: The sweep specification.
        cases: The cases, in the order of ``rows``.
        rows: Their sweep.csv rows.
        keys: ``(row key, column key)``.

    Returns:
        A (len(values of key 1), len(values of key 2)) array [-].
    """
    j1, j2 = spec.keys.index(keys[0]), spec.keys.index(keys[1])
    n1, n2 = len(spec.grid[j1][1]), len(spec.grid[j2][1])
    total = np.zeros((n1, n2))
    count = np.zeros((n1, n2))
    for case, row in zip(cases, rows, strict=True):
        r = torque_ratio(row, spec.actuated)
        if math.isfinite(r):
            total[case.indices[j1], case.indices[j2]] += r
            count[case.indices[j1], case.indices[j2]] += 1
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def write_heatmap(
    spec: SweepSpec,
    cases: Sequence[Case],
    rows: Sequence[Mapping[str, Any]],
    path: Union[str, Path],
    keys: Tuple[str, str],
) -> Path:
    """Draw the heat map of the peak-torque ratio over two grid axes as a PNG.

    Cells are annotated with their value (``failed`` where no case at that cell ran);
    other grid axes are averaged (see :func:`heatmap_table`). Uses matplotlib's Figure
    and Agg canvas (no pyplot).

    Returns:
        The written file.

    Raises:
        OutputError: The file cannot be written.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    table = heatmap_table(spec, cases, rows, keys)
    vals1 = spec.grid[spec.keys.index(keys[0])][1]
    vals2 = spec.grid[spec.keys.index(keys[1])][1]
    others = [k for k in spec.keys if k not in keys and len(dict(spec.grid)[k]) > 1]
    fig = Figure(
        figsize=(max(4.5, 1.1 * len(vals2) + 2.5), max(3.5, 0.7 * len(vals1) + 2.0)),
        layout="constrained",
    )
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    masked = np.ma.masked_invalid(table)
    im = ax.imshow(masked, cmap="viridis_r", aspect="auto", origin="lower")
    ax.set_xticks(range(len(vals2)), [_cell(v) for v in vals2])
    ax.set_yticks(range(len(vals1)), [_cell(v) for v in vals1])
    ax.set_xlabel(keys[1])
    ax.set_ylabel(keys[0])
    finite = table[np.isfinite(table)]
    mid = float(np.mean([finite.min(), finite.max()])) if finite.size else 0.0
    for a in range(table.shape[0]):
        for b in range(table.shape[1]):
            v = table[a, b]
            text = "failed" if not math.isfinite(v) else f"{v:.3f}"
            # viridis_r: high values are dark
            colour = "white" if math.isfinite(v) and v > mid else "black"
            ax.text(b, a, text, ha="center", va="center", color=colour, fontsize=9)
    fig.colorbar(im, ax=ax, label="max peak|tau| / max peak|taubar| [-]")
    title = "peak-torque ratio"
    if others:
        title += f" (mean over {', '.join(others)})"
    ax.set_title(title, fontsize=10)
    p = Path(path)
    atomic_write(p, lambda fh: fig.savefig(fh, format="png", dpi=120), binary=True)
    return p
