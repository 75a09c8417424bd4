"""Figures of a trajectory run, in the manner of the paper's Figs. 2-5.

The figures are drawn on :class:`matplotlib.figure.Figure` objects with the Agg canvas
directly: pyplot is never imported, no global matplotlib state (backend, open figures)
is touched and no display is needed. PNGs are written without the ``Software`` metadata
entry, so two runs on the same machine give byte-identical files, and each is written
atomically (temporary file in the output directory, then :func:`os.replace`).

Figures can be redrawn from a stored run: :func:`rrr_pin.run_folder.read_trajectory_csv`
(re-exported here with the column lists) reads a trajectory.csv into the column mapping
the figures take.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike

from . import run_folder
from .errors import OutputError, format_value
from .results import atomic_write
from .run_folder import PHASES, read_trajectory_csv

#: The result contract's column lists of :mod:`rrr_pin.run_folder` under their old names
#: here: the default robot's (the 3-RRR's), computed at each access by the module's
#: ``__getattr__``; declared without a value so that type checkers know them. The figures
#: draw the columns a run has (:func:`write_figures` counts its actuators and sliders).
NUMERIC_COLUMNS: Tuple[str, ...]
RESULT_COLUMNS: Tuple[str, ...]
_COLUMN_LISTS = ("NUMERIC_COLUMNS", "RESULT_COLUMNS")


# the default robot's column lists under their old names here: run_folder's, computed
# at each access (PEP 562; dir() lists them too)
__getattr__, __dir__ = run_folder.column_list_access(__name__, _COLUMN_LISTS, globals)


#: Light shading colour of each phase.
PHASE_COLOURS: Dict[str, str] = {
    "ramp": "#cfe2f3",  # light blue
    "corner": "#fde2c0",  # light orange
    "return": "#d5ecd0",  # light green
    "hold": "#e6e6e6",  # light grey
}
#: Shading colours for phase names outside :data:`PHASES` (used in order of appearance).
_EXTRA_COLOURS = ("#eadcf3", "#f6d5da", "#fbf3c4", "#d3eef0")
#: Legend text of each baseline of the torques taubar.
BASELINE_LABELS: Dict[str, str] = {
    "none": "without sliding mass",
    "locked": "sliding mass locked at s = 0",
}
#: File names written by :func:`write_figures`, in order.
FIGURE_FILES: Tuple[str, ...] = (
    "fig2_position.png",
    "fig3_speed.png",
    "fig4_torques.png",
    "fig5_sliders.png",
)

_DPI = 120
#: PNG metadata: no ``Software`` entry (it names the matplotlib version), so the bytes
#: depend on the drawing alone.
_PNG_METADATA: Dict[str, Optional[str]] = {"Software": None}
_SLIDER_COLOURS = ("tab:blue", "tab:orange", "tab:green")


# --------------------------------------------------------------------------- phases


def phase_spans(t: ArrayLike, phase: ArrayLike) -> List[Tuple[str, float, float]]:
    """Time spans of the contiguous runs of equal phase.

    A run of samples ``k0..k1`` covers ``[t[k0] - h0, t[k1] + h1]`` where ``h0`` is half
    the step before ``t[k0]`` and ``h1`` half the step after ``t[k1]``, so neighbouring
    spans meet midway between their samples; the result is clipped to ``[t[0], t[-1]]``
    (the first span starts at ``t[0]``, the last ends at ``t[-1]``).

    Args:
        t: Sample times [s], increasing, shape (N,).
        phase: Phase name of each sample, shape (N,).

    Returns:
        ``(phase, start [s], end [s])`` for each run, in time order; empty for N = 0.

    Raises:
        ValueError: ``t`` and ``phase`` differ in length, or ``t`` is not 1-D.
    """
    tt = np.asarray(t, dtype=float)
    ph = [str(p) for p in np.asarray(phase).ravel()]
    if tt.ndim != 1:
        raise ValueError(f"t must be 1-D, got shape {tt.shape}")
    if len(ph) != tt.size:
        raise ValueError(f"t has {tt.size} samples, phase has {len(ph)}")
    n = tt.size
    if n == 0:
        return []
    spans: List[Tuple[str, float, float]] = []
    start = 0
    for k in range(1, n + 1):
        if k < n and ph[k] == ph[start]:
            continue
        end = k - 1
        lo = float(tt[0]) if start == 0 else 0.5 * float(tt[start - 1] + tt[start])
        hi = float(tt[-1]) if end == n - 1 else 0.5 * float(tt[end] + tt[end + 1])
        spans.append((ph[start], lo, hi))
        start = k
    return spans


def _phase_colours(names: Sequence[str]) -> Dict[str, str]:
    """Shading colour of each phase name (known phases fixed, others in turn)."""
    colours: Dict[str, str] = {}
    extra = 0
    for name in names:
        if name in colours:
            continue
        if name in PHASE_COLOURS:
            colours[name] = PHASE_COLOURS[name]
        else:
            colours[name] = _EXTRA_COLOURS[extra % len(_EXTRA_COLOURS)]
            extra += 1
    return colours


def _shade(ax, spans: Sequence[Tuple[str, float, float]], colours: Mapping[str, str]) -> None:
    """Shade the phase spans behind the data of one axes."""
    for name, lo, hi in spans:
        ax.axvspan(
            lo,
            hi,
            facecolor=colours[name],
            edgecolor="none",
            linewidth=0,
            antialiased=False,
            zorder=0,
        )


def _phase_handles(spans: Sequence[Tuple[str, float, float]], colours: Mapping[str, str]):
    """Legend patches naming the phases present, in contract order then appearance."""
    from matplotlib.patches import Patch

    present = list(dict.fromkeys(name for name, _, _ in spans))
    ordered = [p for p in PHASES if p in present] + [p for p in present if p not in PHASES]
    return [Patch(facecolor=colours[p], edgecolor="0.6", label=f"phase: {p}") for p in ordered]


# --------------------------------------------------------------------------- figures


def _new_figure(width: float, height: float):
    """A figure with constrained layout on its own Agg canvas (no pyplot)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=_DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _heading(title: str, what: str) -> str:
    """What the figure shows, then (when given) the line naming the run."""
    return f"{what}\n{title}" if title else what


def _run_label(title: str, method: Optional[str], lam: Optional[float], baseline: str) -> str:
    """One line naming the run, each setting once: the caller's title, then the method,
    lambda and baseline."""
    parts = [title] if title else []
    if method:
        parts.append(f"method {method}")
    if lam is not None:
        parts.append(f"λ = {lam:g}")
    if baseline:
        parts.append(f"baseline: {baseline}")
    return ", ".join(parts)


def save_png(fig, path: Path, dpi: Optional[int] = None) -> None:
    """Write ``fig`` to ``path`` atomically (:func:`rrr_pin.results.atomic_write`), with
    no time stamp in the file (reproducible bytes).

    Args:
        fig: A matplotlib figure.
        path: The PNG to write.
        dpi: Resolution [dots per inch]; the run figures' by default.

    Raises:
        OutputError: The file cannot be written.
    """
    atomic_write(
        path,
        lambda fh: fig.savefig(fh, format="png", dpi=dpi or _DPI, metadata=_PNG_METADATA),
        binary=True,
    )


def _fig2_position(c: Mapping[str, np.ndarray], title: str):
    """x and y against t; the path y against x with equal axes."""
    t, x, y = c["t"], c["x"], c["y"]
    fig = _new_figure(10.0, 4.5)
    ax_t, ax_p = fig.subplots(1, 2, width_ratios=[1.4, 1.0])
    ax_t.plot(t, x, color="tab:blue", label="x")
    ax_t.plot(t, y, color="tab:red", label="y")
    ax_t.set_xlabel("t [s]")
    ax_t.set_ylabel("position [m]")
    ax_t.set_title("platform centre against time")
    ax_t.grid(True, alpha=0.3)
    ax_t.legend(loc="best")
    ax_p.plot(x, y, color="k", lw=1.5, label="path")
    if x.size:
        ax_p.plot(x[:1], y[:1], "o", color="tab:green", label="start")
        ax_p.plot(x[-1:], y[-1:], "x", color="tab:red", ms=8, label="end")
    ax_p.set_aspect("equal", adjustable="datalim")
    ax_p.set_xlabel("x [m]")
    ax_p.set_ylabel("y [m]")
    ax_p.set_title("path in the plane")
    ax_p.grid(True, alpha=0.3)
    ax_p.legend(loc="best")
    fig.suptitle(_heading(title, "Fig. 2: displacement of the end effector"))
    return fig


def _fig3_speed(c: Mapping[str, np.ndarray], title: str, spans, colours):
    """Norms of the platform centre's velocity and acceleration against t."""
    t = c["t"]
    v = np.hypot(c["xd"], c["yd"])
    a = np.hypot(c["xdd"], c["ydd"])
    fig = _new_figure(8.0, 6.0)
    ax_v, ax_a = fig.subplots(2, 1, sharex=True)
    for ax, val, label in ((ax_v, v, "|v| [m/s]"), (ax_a, a, "|a| [m/s²]")):
        _shade(ax, spans, colours)
        ax.plot(t, val, color="k", lw=1.3)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    ax_v.set_title("norm of the velocity of the platform centre")
    ax_a.set_title("norm of the acceleration of the platform centre")
    ax_a.set_xlabel("t [s]")
    handles = _phase_handles(spans, colours)
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncols=len(handles))
    fig.suptitle(_heading(title, "Fig. 3: reference trajectory"))
    return fig


def _fig4_torques(
    c: Mapping[str, np.ndarray], title: str, baseline: str, lam: Optional[float], spans, colours
):
    """One panel per base actuator: tau_i and taubar_i against t."""
    t = c["t"]
    base = BASELINE_LABELS[baseline]
    n = _count(c, "tau")
    fig = _new_figure(8.0, 3.0 * n)
    axes = np.atleast_1d(fig.subplots(n, 1, sharex=True))
    for i, ax in enumerate(axes, start=1):
        _shade(ax, spans, colours)
        ax.plot(t, c[f"tau{i}"], color="tab:blue", lw=1.4, label=f"τ{i}, with internal redundancy")
        ax.plot(t, c[f"taubar{i}"], color="tab:red", lw=1.2, ls="--", label=f"τ̄{i}, {base}")
        ax.axhline(0.0, color="0.5", lw=0.6, zorder=1)
        ax.set_ylabel(f"actuator {i} torque [N m]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel("t [s]")
    handles = _phase_handles(spans, colours)
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncols=len(handles))
    fig.suptitle(_heading(title, "Fig. 4: torques of the ground actuators"))
    return fig


def _fig5_sliders(c: Mapping[str, np.ndarray], title: str, lam: Optional[float], spans, colours):
    """Stacked panels: sdd_i, sd_i and s_i of the three sliders against t."""
    t = c["t"]
    fig = _new_figure(8.0, 9.0)
    axes = fig.subplots(3, 1, sharex=True)
    rows = (
        ("sdd", "slider acceleration s̈ [m/s²]"),
        ("sd", "slider velocity ṡ [m/s]"),
        ("s", "slider position s [m]"),
    )
    for ax, (key, label) in zip(axes, rows, strict=True):
        _shade(ax, spans, colours)
        for i in range(1, _count(c, "s") + 1):
            colour = _SLIDER_COLOURS[(i - 1) % len(_SLIDER_COLOURS)]
            ax.plot(t, c[f"{key}{i}"], color=colour, lw=1.3, label=f"slider {i}")
        ax.axhline(0.0, color="0.5", lw=0.6, zorder=1)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize="small", ncols=_count(c, "s"))
    axes[-1].set_xlabel("t [s]")
    handles = _phase_handles(spans, colours)
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncols=len(handles))
    fig.suptitle(_heading(title, "Fig. 5: motion of the sliding masses"))
    return fig


def _count(columns: Mapping[str, Any], prefix: str) -> int:
    """How many columns ``prefix1``, ``prefix2``, ... there are (actuators, sliders)."""
    n = 0
    while f"{prefix}{n + 1}" in columns:
        n += 1
    return n


def _plotted_columns(columns: Mapping[str, Any]) -> Tuple[str, ...]:
    """The columns the figures draw: the end point's motion, each actuator's tau and
    taubar, each slider's s, sd, sdd and f, and the phase (the 3-RRR's table has them all; a
    robot with other sizes has its own counts)."""
    n_act, n_int = max(_count(columns, "tau"), 1), max(_count(columns, "s"), 1)
    return (
        ("t", "x", "y", "xd", "yd", "xdd", "ydd")
        + tuple(f"{p}{i}" for p in ("tau", "taubar") for i in range(1, n_act + 1))
        + tuple(f"{p}{i}" for p in ("s", "sd", "sdd", "f") for i in range(1, n_int + 1))
    )


def _checked_columns(columns: Mapping[str, np.ndarray]) -> Dict[str, np.ndarray]:
    """The plotted columns (:func:`_plotted_columns`) as 1-D arrays of one length
    (floats, phase as str)."""
    names = _plotted_columns(columns)
    missing = [c for c in names + ("phase",) if c not in columns]
    if missing:
        raise ValueError(f"missing column(s) {', '.join(missing)}")
    out: Dict[str, np.ndarray] = {}
    for name in names:
        arr = np.asarray(columns[name], dtype=float)
        if arr.ndim != 1:
            raise ValueError(f"column {format_value(name)} must be 1-D, got shape {arr.shape}")
        out[name] = arr
    out["phase"] = np.asarray([str(p) for p in np.asarray(columns["phase"]).ravel()], dtype=object)
    lengths = {name: arr.shape[0] for name, arr in out.items()}
    n = lengths["t"]
    bad = [name for name, m in lengths.items() if m != n]
    if bad:
        raise ValueError(
            f"columns differ in length: t has {n} rows, "
            + ", ".join(f"{b} has {lengths[b]}" for b in bad)
        )
    if n == 0:
        raise ValueError("no rows to plot")
    return out


def write_figures(
    columns: Mapping[str, np.ndarray],
    out_dir: Union[str, Path],
    title: str = "",
    baseline: str = "none",
    lam: Optional[float] = None,
    method: Optional[str] = None,
) -> List[Path]:
    """Draw the paper-style figures of one run and write them as PNGs.

    Writes, in ``out_dir`` (created if missing):

    - ``fig2_position.png``: x and y [m] against t [s], and the path y against x [m]
      with equal axes (paper Fig. 2).
    - ``fig3_speed.png``: norms of the velocity [m/s] and acceleration [m/s^2] of the
      platform centre P (translation only, ``hypot(xd, yd)`` and ``hypot(xdd, ydd)``)
      against t, phases shaded (paper Fig. 3).
    - ``fig4_torques.png``: one panel per base actuator, tau_i and taubar_i [N m]
      against t, phases shaded (paper Fig. 4).
    - ``fig5_sliders.png``: stacked panels sdd_i [m/s^2], sd_i [m/s] and s_i [m] of the
      three sliders against t, phases shaded (paper Fig. 5).

    Each file is written atomically and without a ``Software`` metadata entry, so the
    same input gives the same bytes (same matplotlib, fonts and rcParams).

    Args:
        columns: Every column of the result contract (``t, x, ..., f3`` as float
            arrays [SI units], ``phase`` as str array), all of one length N >= 1;
            extra entries are ignored.
        out_dir: Directory to write into.
        title: Optional name of the run, first on the heading line that names the run
            (below the figure's own title, followed by the method, lambda and baseline
            on the figures that depend on them).
        baseline: Which baseline taubar is: ``"none"`` (manipulator without sliding
            mass) or ``"locked"`` (sliding mass held at s = 0).
        lam: The objective's lambda [-], shown in the headings of Figs. 4 and 5 when
            given.
        method: The redundancy resolution method (e.g. ``"qp"``), shown in the headings
            of Figs. 4 and 5 when given.

    Returns:
        The paths written, in the order of :data:`FIGURE_FILES`.

    Raises:
        ValueError: A column is missing, columns differ in length or are empty, or
            ``baseline`` is unknown.
        OutputError: ``out_dir`` cannot be created or written.
    """
    if baseline not in BASELINE_LABELS:
        raise ValueError(
            f"unknown baseline {format_value(baseline)} (expected one of "
            f"{', '.join(map(repr, BASELINE_LABELS))})"
        )
    c = _checked_columns(columns)
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"cannot create output directory {out}: {e.strerror or e}") from e

    spans = phase_spans(c["t"], c["phase"])
    colours = _phase_colours([name for name, _, _ in spans])
    lam_f = None if lam is None else float(lam)
    # each heading names the settings its figure depends on, each once
    motion = _run_label(title, None, None, "")
    makers = (
        lambda: _fig2_position(c, motion),
        lambda: _fig3_speed(c, motion, spans, colours),
        lambda: _fig4_torques(
            c, _run_label(title, method, lam_f, baseline), baseline, lam_f, spans, colours
        ),
        lambda: _fig5_sliders(c, _run_label(title, method, lam_f, ""), lam_f, spans, colours),
    )
    written: List[Path] = []
    for name, make in zip(FIGURE_FILES, makers, strict=True):
        path = out / name
        save_png(make(), path)
        written.append(path)
    return written


# --------------------------------------------------------------------------- comparison

#: Line styles of the plans in :func:`write_comparison_figure`, in order of the mapping.
_COMPARE_STYLES = (
    ("tab:blue", "-"),
    ("tab:green", "-"),
    ("tab:purple", "-"),
    ("tab:orange", "-"),
    ("tab:brown", "-"),
    ("tab:pink", "-"),
)


def write_comparison_figure(
    runs: Mapping[str, Mapping[str, np.ndarray]],
    path: Union[str, Path],
    title: str = "",
    baseline: str = "none",
) -> Path:
    """Overlay of the base torques of several plans of the same trajectory.

    One panel per actuator against t (tau_i of every plan with the baseline's taubar_i,
    from the first plan, the same in all of them, dashed), then max_i |tau_i| of every
    plan with its peak as a horizontal line, the quantity an actuator rating bounds.
    The actuators are counted from the first plan's ``taubar`` columns (three for the
    3-RRR, two for the five-bar).

    Args:
        runs: Label -> result columns (docs/results.md), same time grid.
        path: PNG file to write.
        title: First line of the heading.
        baseline: Baseline of taubar, for its legend label.

    Returns:
        The path written.

    Raises:
        ValueError: No runs, a run lacks a column, or the runs' time grids differ.
        OutputError: The file cannot be written.
    """
    if not runs:
        raise ValueError("no runs to compare")
    cols = {label: _checked_columns(c) for label, c in runs.items()}
    first = next(iter(cols.values()))
    t = first["t"]
    for label, c in cols.items():
        if c["t"].shape != t.shape or np.max(np.abs(c["t"] - t), initial=0.0) > 1e-12:
            raise ValueError(
                f"run {format_value(label)} is on another time grid than "
                f"{format_value(next(iter(cols)))}"
            )
    n_act = _count(first, "taubar")
    fig = _new_figure(9.0, 2.75 * (n_act + 1))
    axes = fig.subplots(n_act + 1, 1, sharex=True)
    bar = np.column_stack([first[f"taubar{i}"] for i in range(1, n_act + 1)])
    base = BASELINE_LABELS.get(baseline, baseline)
    for i, ax in enumerate(axes[:n_act], start=1):
        ax.plot(t, bar[:, i - 1], color="tab:red", lw=1.1, ls="--", label=f"τ̄, {base}")
        # the repeated styles outnumber the runs: zip stops at the last run
        for (label, c), (colour, ls) in zip(cols.items(), _COMPARE_STYLES * 4, strict=False):
            ax.plot(t, c[f"tau{i}"], color=colour, ls=ls, lw=1.1, label=label)
        ax.axhline(0.0, color="0.5", lw=0.6, zorder=1)
        ax.set_ylabel(f"τ{i} [N m]")
        ax.grid(True, alpha=0.3)
    ax = axes[n_act]
    peak_bar = np.max(np.abs(bar), axis=1)
    ax.plot(t, peak_bar, color="tab:red", lw=1.1, ls="--", label=f"τ̄, {base}")
    ax.axhline(float(peak_bar.max()), color="tab:red", lw=0.8, ls=":")
    # the repeated styles outnumber the runs: zip stops at the last run
    for (label, c), (colour, ls) in zip(cols.items(), _COMPARE_STYLES * 4, strict=False):
        m = np.max(np.abs(np.column_stack([c[f"tau{i}"] for i in range(1, n_act + 1)])), axis=1)
        ax.plot(t, m, color=colour, ls=ls, lw=1.1, label=f"{label} (peak {m.max():.2f})")
        ax.axhline(float(m.max()), color=colour, lw=0.8, ls=":")
    ax.set_ylabel("max_i |τ_i| [N m]")
    ax.set_xlabel("t [s]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize="small")
    axes[0].legend(loc="upper right", fontsize="small", ncols=2)
    fig.suptitle(_heading(title, "base torques of each plan; dotted: peaks"))
    out = Path(path)
    save_png(fig, out)
    return out


__all__ = [
    "FIGURE_FILES",
    "NUMERIC_COLUMNS",
    "PHASES",
    "RESULT_COLUMNS",
    "phase_spans",
    "read_trajectory_csv",
    "save_png",
    "write_comparison_figure",
    "write_figures",
]
