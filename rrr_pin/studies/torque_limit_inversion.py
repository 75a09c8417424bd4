"""The torque-limit study's inversion: the largest grid speed that passes a rating with
every lower one (:func:`max_feasible_index`), refined by bisection (:func:`bisect_speed`),
as an :class:`Inversion` (:func:`invert`; the rule in :mod:`rrr_pin.studies.torque_limit`,
*Method*).
"""

from __future__ import annotations

import math
from typing import (
    Callable,
    NamedTuple,
    Optional,
    Sequence,
    Tuple,
)

from .torque_limit_cases import Outcome
from .torque_limit_grid import SPEED_DECIMALS

__all__ = [
    "Inversion",
    "bisect_speed",
    "invert",
    "max_feasible_index",
    "passes",
]


def passes(outcome_peak: float, tau_max: float) -> bool:
    """A speed passes a rating: the run completed and its peak is <= tau_max.

    Args:
        outcome_peak: Peak |tau| of the run [N m], NaN when it failed.
        tau_max: Actuator rating [N m].
    """
    return math.isfinite(outcome_peak) and outcome_peak <= tau_max


def max_feasible_index(peaks: Sequence[float], tau_max: float) -> int:
    """Index of the largest grid speed that passes together with every lower one.

    Args:
        peaks: Peak |tau| [N m] per grid speed, speeds ascending; NaN for a failed run.
        tau_max: Actuator rating [N m].

    Returns:
        The largest k with ``passes(peaks[j], tau_max)`` for every j <= k; -1 when the
        first grid speed fails.
    """
    k = -1
    for p in peaks:
        if not passes(p, tau_max):
            break
        k += 1
    return k


def bisect_speed(
    peak_at: Callable[[float], float], lo: float, hi: float, tau_max: float, steps: int
) -> Tuple[float, float]:
    """Bisect between a passing and a failing speed.

    Args:
        peak_at: Speed [m/s] -> peak |tau| [N m] (NaN when the run fails).
        lo: A speed that passes [m/s].
        hi: A higher speed that fails [m/s].
        tau_max: Actuator rating [N m].
        steps: Number of bisection steps (one evaluation each).

    Returns:
        The final bracket ``(lo, hi)`` [m/s]: lo passes (or is the given lo), hi fails
        (or is the given hi), ``hi - lo = (hi0 - lo0) / 2^steps``.
    """
    for _ in range(steps):
        mid = round(0.5 * (lo + hi), SPEED_DECIMALS)
        if passes(peak_at(mid), tau_max):
            lo = mid
        else:
            hi = mid
    return lo, hi


class Inversion(NamedTuple):
    """Largest speed of one case for one rating.

    Attributes:
        v_grid: Largest passing grid speed with every lower grid speed passing [m/s];
            NaN when the lowest grid speed fails.
        v_refined: Lower end of the bisection bracket [m/s] (= v_grid without bracket).
        bound: ``"below_grid"`` (no grid speed passes), ``"grid_max"`` (every grid speed
            passes) or ``""``.
        v_fail: The first failing grid speed above v_grid [m/s] (NaN if none).
        fail_reason: Why it fails (``"peak P > tau_max"`` or the run's error).
    """

    v_grid: float
    v_refined: float
    bound: str
    v_fail: float
    fail_reason: str


def invert(
    speeds: Sequence[float],
    outcomes: Sequence[Outcome],
    tau_max: float,
    refine: int = 0,
    peak_at: Optional[Callable[[float], float]] = None,
) -> Inversion:
    """Largest speed for one rating from the grid outcomes of one case.

    Args:
        speeds: Grid speeds, ascending [m/s].
        outcomes: The case's outcome per grid speed (only ``peak`` and ``error`` are used).
        tau_max: Actuator rating [N m].
        refine: Bisection steps between the last passing and the first failing speed.
        peak_at: Speed -> peak [N m] for the bisection (needed when ``refine`` > 0).

    Returns:
        The :class:`Inversion` (see the module docstring for its meaning).
    """
    if len(speeds) != len(outcomes) or len(speeds) == 0:
        raise ValueError("speeds and outcomes must be non-empty and of the same length")
    if any(b <= a for a, b in zip(speeds, speeds[1:], strict=False)):
        raise ValueError("speeds must be strictly increasing")
    peaks = [o.peak for o in outcomes]
    k = max_feasible_index(peaks, tau_max)
    n = len(speeds)
    v_fail, reason = math.nan, ""
    if k + 1 < n:
        v_fail = float(speeds[k + 1])
        o = outcomes[k + 1]
        reason = o.error if o.error else f"peak {o.peak:.4g} > {tau_max:g} N m"
    if k < 0:
        return Inversion(math.nan, math.nan, "below_grid", v_fail, reason)
    v = float(speeds[k])
    if k == n - 1:
        return Inversion(v, v, "grid_max", v_fail, reason)
    v_ref = v
    if refine > 0:
        if peak_at is None:
            raise ValueError("refine > 0 needs peak_at")
        v_ref, _ = bisect_speed(peak_at, v, v_fail, tau_max, refine)
    return Inversion(v, v_ref, "", v_fail, reason)
