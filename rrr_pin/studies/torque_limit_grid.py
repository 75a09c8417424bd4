"""The torque-limit study's grids: the defaults, the parsing of ``--speeds``, ``--tau-max``
and ``--refine``, and the bounds on the study's size checked before anything runs
(:mod:`rrr_pin.studies.torque_limit`, *Bounds*).
"""

from __future__ import annotations

import dataclasses
import math
from typing import (
    List,
    Optional,
    Sequence,
)

from ..errors import ConfigError, format_value
from ..params import Config

__all__ = [
    "DEFAULT_REFINE",
    "DEFAULT_SPEEDS",
    "DEFAULT_TAU_MAX",
    "MAX_GRID_VALUES",
    "MAX_REFINE",
    "MAX_RUNS",
    "SPEED_DECIMALS",
    "check_counts",
    "check_speed_rows",
    "number_list",
    "rating_list",
    "refine_steps",
    "speed_grid",
]


#: Default speed grid MIN, MAX, STEP [m/s].
DEFAULT_SPEEDS = (0.05, 0.60, 0.025)
#: Default actuator ratings [N m].
DEFAULT_TAU_MAX = tuple(float(v) for v in range(2, 21))
#: Default number of bisection steps.
DEFAULT_REFINE = 4
#: Decimals speeds are rounded to (grid generation and cache keys) [m/s].
SPEED_DECIMALS = 12
#: Most values of a ``--speeds`` or ``--tau-max`` range (counted before the list is made).
#: Each grid speed costs two runs (0.01-1 s each), so 10,000 speeds are already hours; a
#: range past it is a slip (a STEP of 1e-12), refused at once instead of exhausting memory.
MAX_GRID_VALUES = 10_000
#: Most bisection steps. A bracket is at most one grid step wide, and a grid step at most
#: 1e3 m/s (the largest trajectory.speed): after 50 halvings it is below 1e-12 m/s, the
#: resolution speeds are rounded to (:data:`SPEED_DECIMALS`), so further midpoints repeat.
MAX_REFINE = 50
#: Most runs of a study (2 per grid speed, at most 2 per rating and bisection step: the
#: bare case shares the per-step run). Every run's record is kept (about 3 kB): 100,000
#: runs are about 300 MB and hours of planning.
MAX_RUNS = 100_000


def _range_count(text: str, lo: float, hi: float, step: float, what: str) -> int:
    """Values MIN, MIN + STEP, ... <= MAX of a range, counted (not listed) and bounded.

    Raises:
        ValueError: More than :data:`MAX_GRID_VALUES` values.
    """
    span = (hi - lo) / step  # finite numbers, STEP > 0: inf only on overflow
    if not math.isfinite(span) or span + 1 > MAX_GRID_VALUES:
        count = f"{math.floor(span) + 1:,}" if math.isfinite(span) else "too many"
        raise ValueError(
            f"{text} gives {count} {what}; at most {MAX_GRID_VALUES:,}: raise STEP "
            "or narrow MIN..MAX"
        )
    return int(math.floor(span + 1e-9)) + 1


def speed_grid(text: str, base: Optional[Config] = None) -> List[float]:
    """Parse ``MIN,MAX,STEP`` [m/s] into the grid MIN, MIN + STEP, ... <= MAX.

    Args:
        text: The argument.
        base: Configuration the study runs from, for the row bound (default: the
            defaults, as the command line runs).

    Raises:
        ValueError: Not three finite numbers with 0 < MIN <= MAX and STEP > 0; more than
            :data:`MAX_GRID_VALUES` speeds; or a run at MIN would have more than
            :data:`~rrr_pin.params.MAX_ROWS` rows (:func:`check_speed_rows`).
    """
    parts = text.split(",")
    if len(parts) != 3:
        raise ValueError(f"expected MIN,MAX,STEP, got {format_value(text)}")
    lo, hi, step = (float(p) for p in parts)
    if not all(math.isfinite(x) for x in (lo, hi, step)):
        raise ValueError(f"values must be finite, got {format_value(text)}")
    if not (lo > 0 and hi >= lo and step > 0):
        raise ValueError(f"needs 0 < MIN <= MAX and STEP > 0, got {format_value(text)}")
    n = _range_count(text, lo, hi, step, "speeds")
    speeds = [round(lo + k * step, SPEED_DECIMALS) for k in range(n)]
    try:
        check_speed_rows(Config() if base is None else base, speeds)
    except ConfigError as e:
        raise ValueError(str(e).removeprefix("--speeds: ")) from None
    return speeds


def number_list(
    text: str, plural: str, singular: str, positive: bool, range_rule: str
) -> List[float]:
    """Parse ``A,B,C`` or ``MIN:MAX:STEP`` into sorted distinct finite numbers, for the
    studies' list options (:func:`rating_list`, the design study's axes).

    Args:
        text: The option's value.
        plural: What the numbers are, in the messages (``"ratings"``).
        singular: One of them (``"rating"``: ``no rating given``).
        positive: Each must also be > 0.
        range_rule: What a bad range needs, in its message (``"MAX >= MIN and STEP >
            0"``).

    Raises:
        ValueError: Not numbers, a value not finite (or not > 0 with ``positive``), a
            bad range, or more than :data:`MAX_GRID_VALUES` values (a range counted
            before its list is made).
    """
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise ValueError(f"expected MIN:MAX:STEP, got {format_value(text)}")
        lo, hi, step = (float(p) for p in parts)
        if not (all(math.isfinite(x) for x in (lo, hi, step)) and step > 0 and hi >= lo):
            raise ValueError(f"needs {range_rule}, got {format_value(text)}")
        n = _range_count(text, lo, hi, step, plural)
        values = [round(lo + k * step, 12) for k in range(n)]
    else:
        parts = text.split(",")
        if len(parts) > MAX_GRID_VALUES:
            raise ValueError(f"{len(parts):,} {plural}; at most {MAX_GRID_VALUES:,}")
        values = [float(p) for p in parts if p.strip()]
    if not values:
        raise ValueError(f"no {singular} given")
    if not all(math.isfinite(v) and (v > 0 or not positive) for v in values):
        rule = "finite and > 0" if positive else "finite"
        raise ValueError(f"{plural} must be {rule}, got {format_value(text)}")
    return sorted(set(values))


def rating_list(text: str) -> List[float]:
    """Parse ``A,B,C`` or ``MIN:MAX:STEP`` [N m] into sorted distinct ratings > 0.

    Raises:
        ValueError: Not numbers, a value not finite and > 0, or more than
            :data:`MAX_GRID_VALUES` values.
    """
    return number_list(text, "ratings", "rating", True, "MAX >= MIN and STEP > 0")


def refine_steps(text: str) -> int:
    """Parse ``--refine N``: an integer in [0, :data:`MAX_REFINE`].

    Raises:
        ValueError: Not an integer, or outside the range.
    """
    v = int(text)
    if not 0 <= v <= MAX_REFINE:
        raise ValueError(f"must be in [0, {MAX_REFINE}] (bisection steps), got {v}")
    return v


def check_counts(speeds: Sequence[float], ratings: Sequence[float], refine: int) -> None:
    """Bound the study's size before anything runs.

    Args:
        speeds: Grid speeds [m/s].
        ratings: Actuator ratings [N m].
        refine: Bisection steps.

    Raises:
        ConfigError: More than :data:`MAX_GRID_VALUES` speeds or ratings, ``refine``
            outside [0, :data:`MAX_REFINE`], or more than :data:`MAX_RUNS` runs (2 per grid
            speed, up to 2 per rating and bisection step).
    """
    for key, values in (("--speeds", speeds), ("--tau-max", ratings)):
        if len(values) > MAX_GRID_VALUES:
            raise ConfigError(f"{len(values):,} values; at most {MAX_GRID_VALUES:,}", key=key)
    if not (isinstance(refine, int) and 0 <= refine <= MAX_REFINE):
        raise ConfigError(
            f"must be an integer in [0, {MAX_REFINE}], got {format_value(refine)}", key="--refine"
        )
    runs = 2 * len(speeds) + 2 * len(ratings) * refine
    if runs > MAX_RUNS:
        raise ConfigError(
            f"{len(speeds):,} speeds x 2 + {len(ratings):,} ratings x {refine} bisection "
            f"steps x 2 = up to {runs:,} runs; at most {MAX_RUNS:,}",
            key="--refine" if refine else "--speeds",
        )


def check_speed_rows(base: Config, speeds: Sequence[float]) -> None:
    """Refuse a grid whose low speeds give runs past the configuration's row bound
    (:data:`~rrr_pin.params.MAX_ROWS`, checked by the configuration itself), before any
    run: the lowest speeds have the most rows, so the check stops at the first that fits.
    A speed outside ``trajectory.speed``'s range is left to its run (infeasible there).

    Args:
        base: Configuration every run starts from.
        speeds: Grid speeds [m/s].

    Raises:
        ConfigError: A speed's run would have more than MAX_ROWS rows (key ``--speeds``).
    """
    for v in sorted(float(x) for x in speeds):
        try:
            dataclasses.replace(base.trajectory, speed=v)
        except ConfigError as e:
            if e.key != "trajectory.dt":  # not the row bound: the run reports it
                continue
            raise ConfigError(f"speed {format_value(v)} m/s: {e}", key="--speeds") from None
        return
