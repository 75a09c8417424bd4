"""The design study's searches after its grid: ``--refine`` (designs between the grid's
neighbours where the cut changes fastest, :func:`refine_designs`) and ``--target`` (the
smallest slider specification reaching a peak, walked along the sensitivities and
verified by re-planning, :func:`target_search`). The algorithms are described in
:mod:`rrr_pin.studies.design`.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Dict, List, Mapping, NamedTuple, Optional, Sequence

from .design_cases import STATUS_OK
from .design_grid import AXES, MAX_TARGET_STEPS, Design

__all__ = [
    "SPEC_AXES",
    "TargetResult",
    "TargetStep",
    "refine_designs",
    "spec_size",
    "target_search",
]

#: The axes of the sliders' specification the target search shrinks (the speed is the
#: task's, not the sliders').
SPEC_AXES = ("ms", "sdot_max", "sddot_max", "stroke")
#: Backtracking halvings of a step before its axis is frozen.
_HALVINGS = 3
#: A step shorter than this share of its axis's value freezes the axis.
_MIN_STEP = 1e-3
#: Share of the slack a step is predicted to use (the model is linear, the peak is not).
_SLACK_USE = 0.9


def _ok(row: Optional[Mapping[str, Any]]) -> bool:
    return row is not None and row.get("status") == STATUS_OK and row.get("cut_percent") is not None


def refine_designs(
    values: Mapping[str, Sequence[float]],
    rows: Mapping[Design, Mapping[str, Any]],
    count: int,
) -> List[Design]:
    """The designs ``--refine`` adds: the midpoints of the ``count`` neighbouring grid
    pairs whose cut differs most.

    Neighbours differ in one axis only, by one step of its list. A pair counts when both
    designs planned (status ok); its weight is |cut_b - cut_a| [percentage points]. The
    pairs are taken by decreasing weight (ties: grid order), pairs of weight 0 never; a
    midpoint already in ``rows`` or taken is skipped.

    Args:
        values: Axis -> its sorted grid values.
        rows: Design -> its row (the grid's).
        count: Designs to add (at most).
    """
    pairs: List[tuple] = []
    for axis in AXES:
        vals = list(values[axis])
        for a, b in zip(vals, vals[1:], strict=False):
            for d in rows:
                if getattr(d, axis) != a:
                    continue
                e = d._replace(**{axis: b})
                ra, rb = rows.get(d), rows.get(e)
                if _ok(ra) and _ok(rb):
                    w = abs(float(rb["cut_percent"]) - float(ra["cut_percent"]))  # type: ignore[index]
                    if w > 0:
                        mid = d._replace(**{axis: round((a + b) / 2, 12)})
                        pairs.append((-w, len(pairs), mid))
    pairs.sort(key=lambda p: (p[0], p[1]))
    out: List[Design] = []
    for _, _, mid in pairs:
        if len(out) >= count:
            break
        if mid not in rows and mid not in out:
            out.append(mid)
    return out


def _sized(ref: Mapping[str, Optional[float]], k: str) -> bool:
    """Whether axis ``k`` counts in the size: a largest value that exists (a robot
    without a sliding mass has none for ``ms``) and is positive."""
    v = ref[k]
    return v is not None and v > 0


def spec_size(d: Design, ref: Mapping[str, Optional[float]]) -> float:
    """The size of a slider specification: sum over ms, sdot_max, sddot_max, stroke of
    the value divided by the grid's largest value of that axis (an axis whose largest
    value is 0 counts 0, ``ms`` of a robot without a sliding mass, None, counts
    nothing) [-]."""
    return sum(getattr(d, k) / ref[k] for k in SPEC_AXES if _sized(ref, k))


class TargetStep(NamedTuple):
    """One re-plan of the target search.

    Attributes:
        axis: The axis shrunk.
        design: The design planned.
        peak: Its global peak [N m] (NaN when it failed).
        accepted: It reached the target (peak <= target, converged) and was taken.
    """

    axis: str
    design: Design
    peak: float
    accepted: bool


class TargetResult(NamedTuple):
    """What the target search found at one speed.

    Attributes:
        speed: The grid speed [m/s].
        target: The peak to reach [N m].
        reachable: Some evaluated design reached it.
        start: The smallest grid (or refined) design reaching it, or None.
        best: The smallest design reaching it after the walk (verified by its own plan),
            or None.
        best_row: ``best``'s row.
        lowest_peak: The lowest global peak of the designs evaluated at this speed [N m].
        steps: The walk's re-plans.
    """

    speed: float
    target: float
    reachable: bool
    start: Optional[Design]
    best: Optional[Design]
    best_row: Optional[Dict[str, Any]]
    lowest_peak: float
    steps: List[TargetStep]


def _reaches(row: Optional[Mapping[str, Any]], target: float) -> bool:
    return (
        _ok(row)
        and row.get("converged") == "true"  # type: ignore[union-attr]
        and row.get("global_peak") is not None  # type: ignore[union-attr]
        and float(row["global_peak"]) <= target  # type: ignore[index]
    )


def _propose(d: Design, row: Mapping[str, Any], target: float, frozen: set, ref, lo):
    """The walk's next step: (axis, step) of the most size removed per predicted unit of
    peak added (a step predicted to add none first), or None."""
    slack = target - float(row["global_peak"])
    best = None
    for k in SPEC_AXES:
        value = getattr(d, k)
        if k in frozen or not _sized(ref, k) or value <= lo[k]:
            continue
        sens = row.get(f"sens_{k}")
        c = -float(sens) if sens is not None else math.inf  # peak added per unit removed
        step = 0.5 * value if c <= 0 else min(_SLACK_USE * slack / c, 0.5 * value)
        step = min(step, value - lo[k])
        if not step > _MIN_STEP * value:
            continue
        rank = (0, -step / ref[k]) if c <= 0 else (1, -(1 / ref[k]) / c)
        if best is None or rank < best[0]:
            best = (rank, k, step)
    return None if best is None else (best[1], best[2])


def target_search(
    target: float,
    speed: float,
    rows: Mapping[Design, Mapping[str, Any]],
    values: Mapping[str, Sequence[float]],
    lower: Mapping[str, float],
    plan: Callable[[Design], Dict[str, Any]],
) -> TargetResult:
    """The smallest slider specification (:func:`spec_size`) reaching ``target`` at
    ``speed``, walked from the smallest evaluated design that reaches it.

    Each step shrinks one axis of the current design, the one removing most size per unit
    of peak the sensitivities predict it adds (an axis whose sensitivity predicts no
    increase first, by half its value); the step uses 90 % of the slack (target - peak)
    at the predicted rate, at most half the value. The design is planned (``plan``): it
    is taken when it converged with a global peak <= target; else the step is halved, at
    most 3 times, then the axis is frozen. The walk ends when every axis is frozen or
    after :data:`~rrr_pin.studies.design_grid.MAX_TARGET_STEPS` plans.

    Args:
        target: Peak to reach [N m].
        speed: The grid speed [m/s].
        rows: Design -> row of every design evaluated so far.
        values: Axis -> its grid values (the sizes' references: each axis's largest).
        lower: Axis -> the smallest value a step may reach (the key's bound).
        plan: Plans a design and returns its row.
    """
    ref = {k: None if None in values[k] else max(values[k]) for k in SPEC_AXES}
    here = {d: r for d, r in rows.items() if d.speed == speed}
    peaks = [float(r["global_peak"]) for r in here.values() if _ok(r) and r.get("global_peak")]
    lowest = min(peaks) if peaks else math.nan
    reaching = [d for d, r in here.items() if _reaches(r, target)]
    if not reaching:
        return TargetResult(speed, target, False, None, None, None, lowest, [])
    start = min(reaching, key=lambda d: (spec_size(d, ref), d))
    cur, row = start, dict(here[start])
    frozen: set = set()
    halved: Dict[str, int] = {}
    steps: List[TargetStep] = []
    while len(steps) < MAX_TARGET_STEPS:
        prop = _propose(cur, row, target, frozen, ref, lower)
        if prop is None:
            break
        axis, step = prop
        step /= 2 ** halved.get(axis, 0)
        if step <= _MIN_STEP * getattr(cur, axis):
            frozen.add(axis)
            continue
        trial = cur._replace(**{axis: round(getattr(cur, axis) - step, 12)})
        new = plan(trial)
        ok = _reaches(new, target)
        pk = float(new["global_peak"]) if new.get("global_peak") is not None else math.nan
        steps.append(TargetStep(axis, trial, pk, ok))
        if ok:
            cur, row = trial, dict(new)
            halved.pop(axis, None)
        else:
            halved[axis] = halved.get(axis, 0) + 1
            if halved[axis] > _HALVINGS:
                frozen.add(axis)
    return TargetResult(speed, target, True, start, cur, row, lowest, steps)
