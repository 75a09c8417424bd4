"""The design study's files: ``design.csv`` (:func:`design_csv_text`), ``design.md``
(:func:`design_md_text`) and ``design.png`` (:func:`draw_figure`).
"""

from __future__ import annotations

import math
from typing import Any, List, Mapping, Optional, Sequence

from ..results import csv_text
from .design_cases import STATUS_OK
from .design_grid import AXES, AXIS_UNITS

__all__ = [
    "BEST_ROWS",
    "FIGURE_NAME",
    "MD_NAME",
    "design_csv_text",
    "design_md_text",
    "draw_figure",
    "pareto_front",
]

#: The study's figure and report in its output folder.
FIGURE_NAME = "design.png"
MD_NAME = "design.md"
#: Designs listed in design.md's table of the best.
BEST_ROWS = 10


def design_csv_text(header: Sequence[str], rows: Sequence[Mapping[str, Any]]) -> str:
    """design.csv: one row per design (grid, then refined, then the target's), floats in
    round-trip form, an empty cell for a number not computed."""
    return csv_text(header, ([r.get(c) for c in header] for r in rows))


def _ok(r: Mapping[str, Any]) -> bool:
    return r.get("status") == STATUS_OK and r.get("cut_percent") is not None


def _axes(rows: Sequence[Mapping[str, Any]]) -> Sequence[str]:
    """The axes the designs have: all five, without ``ms`` for a robot without a sliding
    mass (its designs' ms is None)."""
    if rows and all(r.get("ms") is None for r in rows):
        return AXES[1:]
    return AXES


def _g(x: Optional[float], spec: str = ".4g") -> str:
    return "-" if x is None or not math.isfinite(float(x)) else format(float(x), spec)


def pareto_front(rows: Sequence[Mapping[str, Any]], axis: str) -> List[Mapping[str, Any]]:
    """The designs no other design beats on both ``axis`` (smaller) and the global peak
    (lower), by increasing ``axis``."""
    good = sorted((r for r in rows if _ok(r)), key=lambda r: (r[axis], r["global_peak"]))
    front: List[Mapping[str, Any]] = []
    best = math.inf
    for r in good:
        if r["global_peak"] < best:
            front.append(r)
            best = r["global_peak"]
    return front


def design_md_text(
    rows: Sequence[Mapping[str, Any]],
    kind: str,
    refine: int,
    refined: int,
    targets: Sequence[Any] = (),
) -> str:
    """design.md: the study's counts, the best designs with the limit that binds in each,
    and the target search's result.

    Args:
        rows: Every design's row.
        kind: The robot kind.
        refine: ``--refine`` as given; ``refined`` the designs it added.
        refined: Designs the refinement added.
        targets: The target search's results (:class:`~rrr_pin.studies.design_search.TargetResult`).
    """
    ok = [r for r in rows if _ok(r)]
    axes = _axes(rows)
    mass = "ms" in axes
    heads = [f"{a} [{AXIS_UNITS[a]}]" for a in axes]
    heads += ["bare", "held", "per-step", "global", "cut [%]", "binds"]
    sens = ["sdot_max", "sddot_max", "stroke"] + (["ms"] if mass else [])
    heads += [f"d/d {k}" for k in sens]
    lines = [
        "# Design study",
        "",
        f"Robot `{kind}`; {len(rows)} designs ({len(ok)} planned, {len(rows) - len(ok)} "
        f"failed; {refined} added by --refine {refine}, "
        f"{sum(r.get('source') == 'target' for r in rows)} by --target). Peaks are the "
        "largest |tau_i| over the actuators and the rows [N m]; the cut is "
        "100 (1 - global peak / bare peak) at the design's speed; sensitivities are "
        "d global peak / d parameter."
        + (
            ""
            if mass
            else f" Robot `{kind}` has no sliding mass robot.ms (its masses are its model "
            "file's): the designs vary the sliders' limits and the speed only."
        ),
        "",
        f"## The best {min(BEST_ROWS, len(ok))} designs (largest cut)",
        "",
        "| " + " | ".join(heads) + " |",
        "| " + " | ".join(["---"] * len(heads)) + " |",
    ]
    best = sorted(ok, key=lambda r: (-r["cut_percent"], *(r[a] for a in axes)))[:BEST_ROWS]
    for r in best:
        cells = [_g(r[a]) for a in axes]
        cells += [_g(r[f"{c}_peak"]) for c in ("bare", "held", "perstep", "global")]
        cells += [_g(r["cut_percent"], ".1f"), r.get("binding") or "-"]
        cells += [_g(r.get(f"sens_{k}"), ".3g") for k in sens]
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        "`binds`: the slider limit whose next unit lowers the peak most relative to its "
        "size (largest |d peak / d limit| x limit / peak); `none`: no limit is reached, "
        "the mass and the path set the peak.",
    ]
    for t in targets:
        lines += ["", f"## Target: global peak <= {_g(t.target)} N m at {_g(t.speed)} m/s", ""]
        if not t.reachable:
            lines.append(
                f"Unreachable on the designs evaluated: their lowest global peak at this "
                f"speed is {_g(t.lowest_peak)} N m."
            )
            continue
        b, br = t.best, t.best_row
        spec = [a for a in axes if a != "speed"]
        lines.append(
            "Smallest slider specification found: "
            + ", ".join(f"{a} {_g(getattr(b, a))} {AXIS_UNITS[a]}" for a in spec)
            + f"; its own plan's global peak {_g(br['global_peak'])} N m (cut "
            f"{_g(br['cut_percent'], '.1f')} %), from the grid's "
            + ", ".join(f"{a} {_g(getattr(t.start, a))}" for a in spec)
            + f" after {len(t.steps)} re-plans ({sum(s.accepted for s in t.steps)} taken)."
        )
    return "\n".join(lines) + "\n"


def draw_figure(rows: Sequence[Mapping[str, Any]], values: Mapping[str, Sequence[float]]):
    """design.png: the cut against each parameter with more than one grid value (every
    design a dot), and the Pareto fronts of the global peak against the sliders' mass
    and speed limit (the bare peak dashed); for a robot without a sliding mass (its
    designs' ms None) neither the mass's cut nor its front, the speed limit's front only.

    Returns:
        A :class:`matplotlib.figure.Figure` with an Agg canvas (no pyplot).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    ok = [r for r in rows if _ok(r)]
    mass = None not in values["ms"]
    have = AXES if mass else AXES[1:]
    varied = [a for a in have if len(values[a]) > 1] or [have[0]]
    fronts = ("ms", "sdot_max") if mass else ("sdot_max",)
    n = len(varied) + len(fronts)
    cols = min(n, 4)
    nrows = -(-n // cols)
    fig = Figure(figsize=(3.6 * cols, 3.1 * nrows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, cols, squeeze=False)
    flat = list(axes.ravel())
    for ax, a in zip(flat, varied, strict=False):
        xs = [r[a] for r in ok]
        ax.scatter(xs, [r["cut_percent"] for r in ok], s=9, alpha=0.5, c="tab:blue")
        ax.set_xlabel(f"{a} [{AXIS_UNITS[a]}]")
        ax.set_ylabel("cut of the peak [%]")
        ax.axhline(0.0, color="0.6", lw=0.8)
        ax.grid(alpha=0.3)
    for ax, a in zip(flat[len(varied) :], fronts, strict=False):
        ax.scatter(
            [r[a] for r in ok], [r["global_peak"] for r in ok], s=8, c="0.7", label="designs"
        )
        front = pareto_front(ok, a)
        ax.plot(
            [r[a] for r in front],
            [r["global_peak"] for r in front],
            "o-",
            c="tab:red",
            ms=4,
            label="Pareto front",
        )
        if ok:
            ax.axhline(max(r["bare_peak"] for r in ok), ls="--", c="k", lw=1, label="bare")
        ax.set_xlabel(f"{a} [{AXIS_UNITS[a]}]")
        ax.set_ylabel("global peak |tau| [N m]")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    for ax in flat[n:]:
        ax.set_visible(False)
    fig.suptitle(f"design study: {len(ok)} designs planned")
    return fig
