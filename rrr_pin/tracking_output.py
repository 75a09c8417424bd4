"""The files of ``rrr-pin track``: tracking.json (:func:`tracking_dict`), tracking.csv
(:func:`csv_columns`, :func:`csv_rows`), tracking.png (:func:`draw_figure`), written into
the run folder as one set (:func:`write_tracking`).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Dict, List, Sequence, Union

import numpy as np

from .errors import OutputError
from .provenance import RunInputs, check_unchanged
from .tracking_metrics import TrackingMetrics
from .tracking_report import TrackingReport
from .tracking_sim import TrackingResult

__all__ = [
    "TRACKING_FILES",
    "csv_columns",
    "csv_rows",
    "draw_figure",
    "tracking_dict",
    "tracking_target",
    "write_tracking",
]


def _block(res: TrackingResult, met: TrackingMetrics, lam: np.ndarray) -> Dict[str, Any]:
    out: Dict[str, Any] = dict(met.summary(res.t))
    de = res.kinetic_energy - res.kinetic_energy[0]
    out.update(
        {
            "final_position_error_m": float(met.time_error[-1]),
            "max_constraint_violation_m": float(np.max(res.constraint_violation)),
            "max_energy_balance_error_J": float(np.max(np.abs(res.work - de))),
            "saturated_substep_fraction": float(np.mean(res.stage_saturated)),
            "peak_command": [float(v) for v in np.max(np.abs(res.u_cmd), axis=0)],
            "peak_feedforward": [float(v) for v in res.peak_feedforward],
            "actuated_inertia_diagonal_at_start": [float(v) for v in np.diag(lam)],
            "wall_time_s": res.wall_time_s,
        }
    )
    return out


def tracking_dict(rep: TrackingReport) -> Dict[str, Any]:
    """The tracking.json content."""
    p = rep.params
    base = _block(rep.baseline_result, rep.baseline_metrics, rep.lambda_start["baseline"])
    base = {"kind": rep.baseline, **base}
    digests = RunInputs(None, None) if rep.inputs is None else rep.inputs
    return {
        **digests.as_dict(),
        "tau_max": float(p.tau_max),
        "kp": float(p.kp),
        "kd": float(p.kd),
        "f_max": None if p.f_max is None else float(p.f_max),
        "units": {
            "tau_max": "N m",
            "kp": "1/s^2",
            "kd": "1/s",
            "f_max": "N",
            "errors": "m (path, time), rad (orientation)",
        },
        "controller": "u = u_ff(t) + Lambda(q) (kp e + kd de/dt) on the actuated joints "
        "(theta_i; s_i on the redundant robot), base torques clipped at "
        "+-tau_max",
        "with_masses": _block(
            rep.with_masses, rep.with_masses_metrics, rep.lambda_start["with_masses"]
        ),
        "baseline": base,
        "settings": {
            "integrator": "RK4 (classical, fixed step) in minimal coordinates, "
            "projection onto the closures at every row",
            "substeps_per_dt": int(p.substeps),
            "substeps": int(rep.sched.t.shape[0] - 1),
            "error_samples": "every substep boundary",
            "path_distance": rep.path_method,
            "taubar_check_max_error_Nm": rep.taubar_check,
            "wall_time_s": rep.wall_time_s,
        },
    }


def csv_columns(
    task: Sequence[str] = ("x", "y", "phi"), actuated: int = 3, internal: int = 3
) -> List[str]:
    """Columns of tracking.csv (the 3-RRR's by default).

    Args:
        task: The robot's task coordinates (planned ``<c>_plan``, simulated ``<c>`` with
            the masses and ``<c>bar`` on the baseline).
        actuated: Base actuators (``tau_cmd``, ``tau``, ``taubar_cmd``, ``taubar``).
        internal: Sliders (``s``, ``f_cmd``, ``f``).
    """
    cols = ["t", *(f"{c}_plan" for c in task), *task, *(f"{c}bar" for c in task)]
    cols += [f"s{i}" for i in range(1, internal + 1)]
    for p in ("tau_cmd", "tau", "f_cmd", "f", "taubar_cmd", "taubar"):
        n = internal if p in ("f_cmd", "f") else actuated
        cols += [f"{p}{i}" for i in range(1, n + 1)]
    cols += [
        "path_error",
        "path_error_bar",
        "time_error",
        "time_error_bar",
        "saturated",
        "saturated_bar",
    ]
    return cols


def csv_rows(rep: TrackingReport) -> List[List[object]]:
    """tracking.csv rows, one per run row."""
    m, b = rep.with_masses, rep.baseline_result
    mm, bm = rep.with_masses_metrics, rep.baseline_metrics
    nb = m.n_base
    out = []
    for k, j in enumerate(m.row_index):
        jb = int(b.row_index[k])
        row: List[object] = [
            float(rep.run_t[k]),
            *map(float, rep.sched.pose[j]),
            *map(float, m.pose[j]),
            *map(float, b.pose[jb]),
            *map(float, m.s[j]),
            *map(float, m.u_cmd[k, :nb]),
            *map(float, m.u[k, :nb]),
            *map(float, m.u_cmd[k, nb:]),
            *map(float, m.u[k, nb:]),
            *map(float, b.u_cmd[k]),
            *map(float, b.u[k]),
            float(mm.path_error[j]),
            float(bm.path_error[jb]),
            float(mm.time_error[j]),
            float(bm.time_error[jb]),
            int(mm.row_saturated[k]),
            int(bm.row_saturated[k]),
        ]
        out.append(row)
    return out


def draw_figure(rep: TrackingReport):
    """The planned path and both traces (whole and zoomed on the worst error), and the
    base torques over time with the limit.

    Returns:
        A :class:`matplotlib.figure.Figure` with an Agg canvas (no pyplot).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13.0, 8.0), layout="constrained")
    FigureCanvasAgg(fig)
    gs = fig.add_gridspec(2, 2)
    ax_all, ax_zoom = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[0, 1])
    ax_tau = fig.add_subplot(gs[1, :])
    plan = rep.sched.pose
    m, b = rep.with_masses, rep.baseline_result
    mm, bm = rep.with_masses_metrics, rep.baseline_metrics
    lab_b = f"baseline ({rep.baseline})"
    for ax in (ax_all, ax_zoom):
        ax.plot(plan[:, 0], plan[:, 1], "k-", lw=2.5, alpha=0.35, label="planned path")
        ax.plot(b.pose[:, 0], b.pose[:, 1], "-", color="tab:red", lw=1.2, label=lab_b)
        ax.plot(
            m.pose[:, 0], m.pose[:, 1], "--", color="tab:blue", lw=1.2, label="with sliding masses"
        )
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    worst_b = int(np.argmax(bm.path_error))
    worst_m = int(np.argmax(mm.path_error))
    j = worst_b if bm.path_error[worst_b] >= mm.path_error[worst_m] else worst_m
    err = max(float(bm.path_error[worst_b]), float(mm.path_error[worst_m]))
    half = max(0.01, 4.0 * err)
    cx, cy = plan[j, 0], plan[j, 1]
    ax_zoom.set_xlim(cx - half, cx + half)
    ax_zoom.set_ylim(cy - half, cy + half)
    from matplotlib.patches import Rectangle

    ax_all.add_patch(
        Rectangle((cx - half, cy - half), 2 * half, 2 * half, fill=False, ec="0.4", lw=0.8)
    )
    ax_all.set_title(
        f"tau_max = {rep.params.tau_max:g} N m: max path error "
        f"{mm.path_error.max():.3g} m with masses, {bm.path_error.max():.3g} m "
        f"baseline",
        fontsize=9,
    )
    ax_zoom.set_title(f"zoom on the worst error (t = {rep.sched.t[j]:.3f} s)", fontsize=9)
    ax_all.legend(fontsize=8)
    t = rep.run_t
    T = rep.params.tau_max
    colours = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink")
    nb = m.n_base
    for i in range(nb):
        ax_tau.plot(
            t,
            b.u[:, i],
            "-",
            color=colours[i % len(colours)],
            lw=1.0,
            alpha=0.5,
            label=f"taubar{i + 1} applied ({lab_b})",
        )
        ax_tau.plot(
            t,
            m.u[:, i],
            "-",
            color=colours[i % len(colours)],
            lw=1.8,
            label=f"tau{i + 1} applied (with masses)",
        )
    for mask, y, c, lab in (
        (bm.row_saturated, -1.08 * T, "tab:red", f"{lab_b} saturated"),
        (mm.row_saturated, -1.14 * T, "tab:blue", "with masses saturated"),
    ):
        if np.any(mask):
            ax_tau.plot(t[mask], np.full(int(mask.sum()), y), "|", color=c, ms=8, label=lab)
    ax_tau.axhline(T, color="k", lw=0.8, ls=":")
    ax_tau.axhline(-T, color="k", lw=0.8, ls=":", label="±tau_max")
    peak = max(float(np.max(np.abs(b.u_cmd[:, :nb]))), float(np.max(np.abs(m.u_cmd[:, :nb]))))
    lim = min(peak, 1.25 * T) if math.isfinite(T) else peak
    ax_tau.set_ylim(-1.2 * max(lim, 1e-9), 1.2 * max(lim, 1e-9))
    ax_tau.set_xlabel("t [s]")
    ax_tau.set_ylabel("applied base torque [N m]")
    ax_tau.grid(True, alpha=0.3)
    ax_tau.legend(fontsize=7, ncol=4)
    return fig


#: The files of one tracking result, replaced (or dropped) as a set.
TRACKING_FILES = ("tracking.json", "tracking.csv", "tracking.png")


def tracking_target(run_dir: Union[str, Path]) -> Path:
    """The folder :func:`write_tracking` swaps (symbolic links followed), after refusing
    an unusable one (checked again when writing).

    Raises:
        OutputError: Empty path, not a folder, or the current folder (or one containing
            it: the swap would leave the shell in the old folder).
    """
    shown = str(run_dir)
    if shown == "":
        raise OutputError("the run folder path is empty")
    out = Path(os.path.realpath(run_dir))
    if not out.is_dir():
        raise OutputError(f"cannot write into {shown}: not a folder")
    cwd = Path(os.path.realpath(os.getcwd()))
    if out == cwd or out in cwd.parents:
        raise OutputError(
            f"{shown} is the current folder or contains it; the tracking files are "
            "swapped in with the folder as a whole, so name it from outside (e.g. "
            f"rrr-pin track ../{out.name})"
        )
    return out


def write_tracking(
    rep: TrackingReport, run_dir: Union[str, Path], figure: bool = True
) -> List[Path]:
    """Write tracking.json, tracking.csv (and tracking.png) into ``run_dir`` as one set.

    One :func:`~rrr_pin.results.folder_update` of the run folder D whose set is
    :data:`TRACKING_FILES`: the new files are written into a hidden build folder beside
    D, with D's other entries (the run's files hard-linked, so D never lacks one; a
    user's files moved), and the build folder is swapped in with one ``renameat2(2)``.
    The previous tracking files go with the old folder, so a figure not drawn this time
    (``figure=False``) does not stay beside new numbers. The swap happens under the
    locks ``rrr-pin run`` takes (:func:`~rrr_pin.results.folder_lock` on D's parent and
    on D), after checking, with them held, that trajectory.csv and summary.json are
    still the ones tracked (``rep.inputs``). On failure or interruption D is as it was
    and only what this call created is removed.

    Returns:
        The paths written (in D, as ``run_dir`` names it).

    Raises:
        OutputError: D is missing, is the current folder, changed since it was read
            (another run replaced it), or cannot be written.
    """
    from .results import csv_text, folder_update

    out = tracking_target(run_dir)
    texts = {
        "tracking.json": json.dumps(tracking_dict(rep), indent=2) + "\n",
        "tracking.csv": csv_text(
            csv_columns(
                rep.task_names,
                rep.with_masses.n_base,
                rep.with_masses.u_cmd.shape[1] - rep.with_masses.n_base,
            ),
            csv_rows(rep),
        ),
    }
    fig = draw_figure(rep) if figure else None
    inputs = rep.inputs

    def unchanged() -> None:
        if inputs is not None:
            check_unchanged(out, inputs, "the tracking files")

    with folder_update(
        run_dir,
        TRACKING_FILES,
        create=False,
        check=unchanged,
        cwd_hint="the tracking files are swapped in with the folder as a whole, so name "
        f"it from outside (e.g. rrr-pin track ../{out.name})",
    ) as up:
        for name, text in texts.items():
            (up.path / name).write_text(text, encoding="utf-8")
        if fig is not None:
            with open(up.path / "tracking.png", "wb") as fh:
                fig.savefig(fh, format="png", dpi=110)
    return [Path(run_dir) / p.name for p in up.written]
