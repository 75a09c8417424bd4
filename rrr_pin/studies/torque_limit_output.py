"""The torque-limit study's outputs: the printed tables, ``peaks.csv`` and ``speeds.csv``,
the figure ``speed_vs_tau_max.png``, and their writing as one set (:func:`write_outputs`).
"""

from __future__ import annotations

import math
import statistics
from pathlib import Path
from typing import (
    Dict,
    List,
)

import numpy as np

from ..results import csv_text
from . import write_study_files
from .torque_limit_cases import CASE_LABELS, CASES, Outcome, Runner
from .torque_limit_study import StudyResult

__all__ = [
    "FIGURE_NAME",
    "draw_figure",
    "peaks_csv_text",
    "peaks_table_text",
    "speeds_csv_text",
    "speeds_table_text",
    "wall_time_stats",
    "write_outputs",
]

#: File names of the output set in ``--out DIR``.
FIGURE_NAME = "speed_vs_tau_max.png"
_TABLES = ("peaks.csv", "speeds.csv")


def _fmt_speed(v: float, bound: str = "") -> str:
    if not math.isfinite(v):
        return "-"
    return (">=" if bound == "grid_max" else "") + f"{v:.4f}"


def _fmt_peak(o: Outcome) -> str:
    return f"{o.peak:.3f}" if o.ok else "failed"


def wall_time_stats(res: StudyResult) -> Dict[str, Dict[str, float]]:
    """Median wall time of a completed run per method.

    Returns:
        ``{method: {"runs": n, "median_wall_s": ..., "median_call_s": ...}}``: ``wall`` is
        the run's ``wall_time_s`` (trajectory computation), ``call`` the whole ``run()``
        call with the model build [s]; NaN when no run of the method completed.
    """
    out: Dict[str, Dict[str, float]] = {}
    for method in ("qp", "global"):
        recs = [r for (m, _), r in res.records.items() if m == method and r.summary]
        walls = [float(r.summary.wall_time_s) for r in recs]  # type: ignore[union-attr]
        calls = [r.call_s for r in recs]
        out[method] = {
            "runs": float(len(recs)),
            "median_wall_s": statistics.median(walls) if walls else math.nan,
            "median_call_s": statistics.median(calls) if calls else math.nan,
        }
    return out


def peaks_table_text(res: StudyResult) -> str:
    """The grid table: speed, peak per case, wall times, errors (printed form)."""
    lines = [
        f"{'speed':>7s} {'steps':>6s} {'bare':>9s} {'per-step':>9s} {'global':>9s} "
        f"{'t qp':>7s} {'t glob':>7s}  notes",
        f"{'[m/s]':>7s} {'':>6s} {'[N m]':>9s} {'[N m]':>9s} {'[N m]':>9s} {'[s]':>7s} {'[s]':>7s}",
    ]
    for j, v in enumerate(res.speeds):
        o = {c: res.grid[c][j] for c in CASES}
        steps = o["per_step"].info.get("steps", o["global"].info.get("steps", ""))
        notes = []
        for c in CASES:
            if not o[c].ok:
                notes.append(f"{CASE_LABELS[c]}: {o[c].error}")
        g = o["global"]
        if g.ok and not g.info.get("converged", True):
            notes.append(f"global not converged ({g.info.get('stop_reason')})")
        if o["per_step"].ok and o["per_step"].info.get("fallbacks"):
            notes.append(f"per-step fallbacks {o['per_step'].info['fallbacks']}")
        wq, wg = o["per_step"].wall_s, g.wall_s
        lines.append(
            f"{v:7.4f} {steps!s:>6s} {_fmt_peak(o['bare']):>9s} "
            f"{_fmt_peak(o['per_step']):>9s} {_fmt_peak(g):>9s} "
            f"{wq:7.3f} {wg:7.3f}  {'; '.join(notes)}".rstrip()
        )
    return "\n".join(lines)


def speeds_table_text(res: StudyResult) -> str:
    """The inversion table: tau_max, largest speed per case (grid, refined)."""
    head = " ".join(f"{CASE_LABELS[c] + ' grid':>14s} {'refined':>8s}" for c in CASES)
    lines = [
        f"{'tau_max':>8s} {head}",
        f"{'[N m]':>8s} " + " ".join(f"{'[m/s]':>14s} {'[m/s]':>8s}" for _ in CASES),
    ]
    for i, t in enumerate(res.tau_max):
        cells = []
        for c in CASES:
            inv = res.inversions[c][i]
            cells.append(
                f"{_fmt_speed(inv.v_grid, inv.bound):>14s} "
                f"{_fmt_speed(inv.v_refined, inv.bound):>8s}"
            )
        lines.append(f"{t:8.3g} " + " ".join(cells))
    return "\n".join(lines)


def peaks_csv_text(res: StudyResult) -> str:
    """``peaks.csv``: one row per evaluated speed (grid and bisection), ascending.

    Columns: ``speed`` [m/s], ``source`` (grid / bisection), ``steps``; per case
    ``{case}_peak`` [N m] (max over actuators), ``{case}_peak1..N`` [N m] (N the robot's
    actuators), ``{case}_error``;
    for the per-step and global cases ``{case}_wall_s`` (trajectory computation) and
    ``{case}_call_s`` (whole run() call) [s]; ``global_iterations``, ``global_converged``,
    ``global_max_violation``, ``per_step_fallbacks``. Empty cells where a case was not
    evaluated at that speed (a bisection evaluates one case) or the value does not apply.
    """
    grid_keys = {Runner.key(v) for v in res.speeds}
    all_speeds = sorted(set().union(*[set(d) for d in res.evaluated.values()]))
    header = ["speed", "source", "steps"]
    for c in CASES:
        header += [f"{c}_peak"] + [f"{c}_peak{i}" for i in range(1, res.actuated + 1)]
        if c != "bare":
            header += [f"{c}_wall_s", f"{c}_call_s"]
        header += [f"{c}_error"]
    header += [
        "global_iterations",
        "global_converged",
        "global_max_violation",
        "per_step_fallbacks",
    ]
    rows = []
    for v in all_speeds:
        ev = {c: res.evaluated[c].get(v) for c in CASES}
        steps = next((o.info["steps"] for o in ev.values() if o and "steps" in o.info), "")
        row: List[object] = [v, "grid" if v in grid_keys else "bisection", steps]
        for c in CASES:
            o = ev[c]
            n = 1 + res.actuated + (2 if c != "bare" else 0) + 1
            if o is None:
                row += [""] * n
                continue
            row += [o.peak, *o.peaks] if o.ok else [""] * (1 + res.actuated)
            if c != "bare":
                row += [o.wall_s if o.ok else "", o.call_s if math.isfinite(o.call_s) else ""]
            row.append(o.error)
        g, p = ev["global"], ev["per_step"]
        row += (
            [g.info["iterations"], g.info["converged"], g.info["max_violation"]]
            if g is not None and g.ok
            else ["", "", ""]
        )
        row.append(p.info["fallbacks"] if p is not None and p.ok else "")
        rows.append(row)
    return csv_text(header, rows)


def speeds_csv_text(res: StudyResult) -> str:
    """``speeds.csv``: one row per rating.

    Columns: ``tau_max`` [N m]; per case ``{case}_v_grid`` and ``{case}_v_refined`` [m/s]
    (empty when no grid speed passes), ``{case}_bound`` (below_grid / grid_max / empty),
    ``{case}_v_fail`` (first failing grid speed above v_grid [m/s], empty if none) and
    ``{case}_fail_reason``; ``refine_steps``.
    """
    header = ["tau_max"]
    for c in CASES:
        header += [f"{c}_v_grid", f"{c}_v_refined", f"{c}_bound", f"{c}_v_fail", f"{c}_fail_reason"]
    header.append("refine_steps")

    def num(x: float) -> object:
        return x if math.isfinite(x) else ""

    rows = []
    for i, t in enumerate(res.tau_max):
        row: List[object] = [t]
        for c in CASES:
            inv = res.inversions[c][i]
            row += [
                num(inv.v_grid),
                num(inv.v_refined),
                inv.bound,
                num(inv.v_fail),
                inv.fail_reason,
            ]
        row.append(res.refine)
        rows.append(row)
    return csv_text(header, rows)


_COLOURS = {"bare": "tab:gray", "per_step": "tab:blue", "global": "tab:orange"}
#: Line widths: the wider lines underneath, so coinciding step lines stay visible.
_WIDTHS = {"bare": 4.0, "per_step": 2.5, "global": 1.2}


def draw_figure(res: StudyResult):
    """Speed against tau_max (left) and peak torque against speed (right).

    Returns:
        A :class:`matplotlib.figure.Figure` with an Agg canvas (no pyplot).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 4.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax_v, ax_p = fig.subplots(1, 2)
    tau = np.asarray(res.tau_max, float)
    for c in CASES:
        vg = np.array([inv.v_grid for inv in res.inversions[c]], float)
        ax_v.step(
            tau,
            vg,
            where="post",
            color=_COLOURS[c],
            lw=_WIDTHS[c],
            alpha=0.85,
            label=f"{CASE_LABELS[c]} (grid)",
        )
        if res.refine > 0:
            vr = np.array([inv.v_refined for inv in res.inversions[c]], float)
            ax_v.plot(
                tau,
                vr,
                ".",
                color=_COLOURS[c],
                ms=5,
                label=f"{CASE_LABELS[c]} (bisection, {res.refine} steps)",
            )
    ax_v.set_xlabel("actuator rating τ_max [N m]")
    ax_v.set_ylabel("largest cruise speed [m/s]")
    ax_v.set_title(
        "largest speed with every |τ_i| ≤ τ_max\n(no line: below the lowest "
        f"grid speed {res.speeds[0]:g} m/s)",
        fontsize=9,
    )
    ax_v.grid(True, alpha=0.3)
    ax_v.legend(fontsize=7)
    sp = np.asarray(res.speeds, float)
    top = 0.0
    for c in CASES:
        pk = np.array([o.peak for o in res.grid[c]], float)
        ax_p.plot(sp, pk, "o-", ms=3, color=_COLOURS[c], label=CASE_LABELS[c])
        bad = ~np.isfinite(pk)
        if np.any(bad):
            ax_p.plot(
                sp[bad],
                np.zeros(int(bad.sum())),
                "x",
                color=_COLOURS[c],
                label=f"{CASE_LABELS[c]}: run failed",
            )
        if np.any(~bad):
            top = max(top, float(np.nanmax(pk)))
    if len(tau):
        ax_p.axhspan(float(tau.min()), float(tau.max()), color="0.9", zorder=0, label="τ_max range")
    ax_p.set_xlabel("cruise speed [m/s]")
    ax_p.set_ylabel("peak |τ_i| over the run [N m]")
    ax_p.set_title("peak base torque (max over actuators and rows)", fontsize=9)
    ax_p.grid(True, alpha=0.3)
    ax_p.legend(fontsize=7)
    return fig


def write_outputs(res: StudyResult, out_dir: Path, figure: bool = True) -> List[Path]:
    """Write ``peaks.csv``, ``speeds.csv``, ``study.json`` (``res.record``) and
    ``speed_vs_tau_max.png`` as one set (:func:`~rrr_pin.studies.write_study_files`: the
    earlier set is replaced whole).

    Args:
        res: The study.
        out_dir: Output directory (created if missing).
        figure: Also draw the PNG (else an earlier one is removed).

    Returns:
        The paths written.

    Raises:
        OutputError: The directory or a file cannot be written, or it holds another
            study's ``study.json``.
        InputFileError: A file the configuration names changed while the study ran.
    """
    return write_study_files(
        out_dir,
        {"peaks.csv": peaks_csv_text(res), "speeds.csv": speeds_csv_text(res)},
        (FIGURE_NAME, lambda: draw_figure(res)) if figure else None,
        files=(*_TABLES, FIGURE_NAME),
        record=res.record,
    )
