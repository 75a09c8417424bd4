"""``rrr-pin study tracking``: path error of torque-limited robots against speed.

For each cruise speed of ``--speeds`` (the paper's square, everything else at the
configuration's values) the study plans two runs, the per-step method (``method = "qp"``,
the paper's rule) and the global peak plan (``method = "global"``, ``objective =
"peak"``), and for each actuator rating of ``--tau-max`` tracks, under the controller and
limit of ``rrr-pin track`` (:mod:`rrr_pin.tracking`):

- ``bare``: the baseline manipulator (the per-step run's baseline, ``none`` by default:
  no sliding mass) along the same platform path;
- ``per_step``: the redundant robot following the per-step plan;
- ``global``: the redundant robot following the global peak plan.

Per (speed, rating, case) it records the maximum and RMS path error, the maximum time
error, the share of saturated rows, the plan's peak base torque at the rows and its
continuous-time peak (over every integration stage time). A run or a simulation that
raises an :class:`~rrr_pin.errors.RRRError` is recorded with its message (no number).

For each rating and case, ``v_below`` is the largest grid speed at which the maximum path
error is <= ``--threshold`` (default 1 mm) there AND at every lower grid speed (the
inversion of :mod:`rrr_pin.studies.torque_limit`); ``-`` when the lowest speed fails.

Outputs in ``--out DIR``: ``tracking_study.csv`` (one row per speed and rating),
``tracking_limits.csv`` (one row per rating), ``study.json`` (what they were computed
from: :func:`rrr_pin.studies.study_record`) and ``tracking_study.png`` (maximum path
error against speed, one panel per rating), written as one set
(:func:`rrr_pin.studies.write_study_files`: built aside and swapped in whole under the
folder's lock; ``--no-figure`` removes an earlier ``tracking_study.png``).

Bounds, checked before anything runs (exit status 2, naming the limit): the ranges as in
:mod:`rrr_pin.studies.torque_limit` (:data:`~rrr_pin.studies.torque_limit.MAX_GRID_VALUES`
values each, the lowest speed within :data:`~rrr_pin.params.MAX_ROWS` rows) and at most
:data:`~rrr_pin.studies.torque_limit.MAX_RUNS` runs and simulations (2 runs per speed, 3
simulations per speed and rating). A case (bare, per-step, global) simulated at no speed
and rating ends the command with exit status 10
(:class:`~rrr_pin.errors.FailedCasesError`) after the files are written.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import (
    Any,
    Callable,
    Dict,
    Iterable,
    List,
    Mapping,
    NamedTuple,
    Optional,
    Sequence,
    Tuple,
)

import numpy as np

from ..errors import ConfigError, FailedCasesError, RRRError, format_value
from ..params import Config, config_from_dict
from ..results import csv_text
from ..run import run
from ..tracking import (
    DEFAULT_KD,
    DEFAULT_KP,
    TrackingParams,
    TrackingSetup,
    prepare_tracking,
    run_robot,
)
from . import check_study_folder, study_record, write_study_files
from .torque_limit import (
    MAX_GRID_VALUES,
    MAX_RUNS,
    case_config,
    check_speed_rows,
    max_feasible_index,
)

__all__ = [
    "CASES",
    "CASE_LABELS",
    "CaseResult",
    "DEFAULT_SPEEDS",
    "DEFAULT_SUBSTEPS",
    "DEFAULT_TAU_MAX",
    "DEFAULT_THRESHOLD_M",
    "FIGURE_NAME",
    "TrackingStudy",
    "check_counts",
    "draw_figure",
    "failed_cases",
    "limits_csv_text",
    "limits_table_text",
    "run_command",
    "speed_below",
    "speed_task",
    "study_csv_text",
    "study_tracking",
    "table_text",
    "write_outputs",
]

#: The cases, in output order.
CASES = ("bare", "per_step", "global")
#: Names of the cases in tables and figures.
CASE_LABELS = {"bare": "bare", "per_step": "per-step", "global": "global peak"}
#: Default speed grid MIN, MAX, STEP [m/s].
DEFAULT_SPEEDS = (0.1, 0.4, 0.05)
#: Default ratings [N m].
DEFAULT_TAU_MAX = (9.0, 12.0)
#: Default path-error threshold of ``v_below`` [m].
DEFAULT_THRESHOLD_M = 1e-3
#: Default RK4 substeps per dt of the study: the tracking errors differ from 8 substeps'
#: by far less than the errors themselves (see the README's figures).
DEFAULT_SUBSTEPS = 4
#: File names of the output set in ``--out DIR``.
FIGURE_NAME = "tracking_study.png"
_TABLES = ("tracking_study.csv", "tracking_limits.csv")


class CaseResult(NamedTuple):
    """One case at one speed and rating.

    Attributes:
        max_path_error_m: Largest distance to the planned path [m] (NaN when failed).
        rms_path_error_m: Time-RMS distance to the planned path [m].
        max_time_error_m: Largest distance to the planned point at the same time [m].
        saturated_fraction: Share of rows with a clipped base torque.
        row_peak: The plan's peak |tau_i| at the rows [N m].
        continuous_peak: The plan's peak |tau_i| over every stage time [N m].
        error: ``"ErrorType: message"`` when the run or the simulation failed, else "".
    """

    max_path_error_m: float
    rms_path_error_m: float
    max_time_error_m: float
    saturated_fraction: float
    row_peak: float
    continuous_peak: float
    error: str

    @property
    def ok(self) -> bool:
        """The case was simulated."""
        return not self.error


def _failed(msg: str) -> CaseResult:
    n = math.nan
    return CaseResult(n, n, n, n, n, n, msg)


class TrackingStudy(NamedTuple):
    """Everything the study measured.

    Attributes:
        speeds: Grid speeds [m/s].
        tau_max: Ratings [N m].
        params: Gains and settings (``tau_max`` of the first rating).
        threshold_m: Path-error threshold of :func:`speed_below` [m].
        results: ``results[case][i][j]``: case at rating i, speed j.
        steps: Rows of the per-step run per speed (None when it failed).
        wall_time_s: Whole study [s].
        record: The study's ``study.json`` content
            (:func:`~rrr_pin.studies.study_record`, taken before the runs).
    """

    speeds: List[float]
    tau_max: List[float]
    params: TrackingParams
    threshold_m: float
    results: Dict[str, List[List[CaseResult]]]
    steps: List[Optional[int]]
    wall_time_s: float
    record: Optional[Dict[str, Any]] = None


Progress = Callable[[Iterable, int, str], Iterable]


def _no_progress(iterable: Iterable, total: int, desc: str) -> Iterable:
    return iterable


def _err(e: BaseException) -> str:
    return f"{type(e).__name__}: {e}"


def study_tracking(
    base: Config,
    speeds: Sequence[float],
    tau_max: Sequence[float],
    kp: float = DEFAULT_KP,
    kd: float = DEFAULT_KD,
    f_max: Optional[float] = None,
    substeps: int = DEFAULT_SUBSTEPS,
    threshold_m: float = DEFAULT_THRESHOLD_M,
    progress: Optional[Progress] = None,
    client: Any = None,
    config_path: Optional[Path] = None,
) -> TrackingStudy:
    """Run the study (see the module docstring).

    Args:
        base: Configuration every run starts from (only speed and method change).
        speeds: Grid speeds, strictly increasing [m/s].
        tau_max: Ratings [N m].
        kp, kd: Gains [1/s^2], [1/s].
        f_max: Slider force limit [N], or None.
        substeps: RK4 substeps per dt.
        threshold_m: Path-error threshold of :func:`speed_below` [m].
        progress: ``progress(iterable, total, description)`` wrapper.
        client: A Dask client (:func:`rrr_pin.sweep.dask_client`): one task per speed
            (:func:`speed_task`); None runs them here, in order. Same numbers either way.
        config_path: The configuration file ``base`` was read from (recorded in
            study.json with its SHA-256), or None for the built-in configuration.

    Raises:
        ConfigError: Bad gains, limits, substeps or threshold; too many speeds, ratings
            or simulations (:func:`check_counts`), or the lowest speed gives too many
            rows (:func:`~rrr_pin.studies.torque_limit.check_speed_rows`).
    """
    t0 = time.perf_counter()
    check_counts(speeds, tau_max)
    check_speed_rows(base, speeds)
    if not (math.isfinite(threshold_m) and threshold_m > 0):
        raise ConfigError(
            f"must be a finite number > 0, got {format_value(threshold_m)}", key="--threshold"
        )
    ratings = [float(t) for t in tau_max]
    params = [
        TrackingParams(tau_max=t, kp=kp, kd=kd, f_max=f_max, substeps=substeps) for t in ratings
    ]
    speeds = [float(v) for v in speeds]
    if any(b <= a for a, b in zip(speeds, speeds[1:], strict=False)) or not speeds:
        raise ValueError("speeds must be non-empty and strictly increasing")
    record = study_record(
        "tracking",
        base,
        {
            "speeds": speeds,
            "tau_max": ratings,
            "kp": params[0].kp,
            "kd": params[0].kd,
            "f_max": params[0].f_max,
            "substeps": params[0].substeps,
            "threshold_m": float(threshold_m),
        },
        config_path,
    )
    results: Dict[str, List[List[CaseResult]]] = {c: [[] for _ in ratings] for c in CASES}
    steps: List[Optional[int]] = []
    prog = progress or _no_progress
    base_dict = base.to_dict()
    if client is None:
        outs = [
            speed_task(base_dict, v, params) for v in prog(speeds, len(speeds), "tracking study")
        ]
    else:
        from ..sweep import _require_distributed

        as_completed = _require_distributed().as_completed
        futs = [client.submit(speed_task, base_dict, v, params, pure=False) for v in speeds]
        for _ in prog(as_completed(futs), len(futs), "tracking study"):
            pass
        outs = client.gather(futs)
    for step_count, per_case in outs:
        steps.append(step_count)
        for case in CASES:
            for i in range(len(ratings)):
                results[case][i].append(per_case[case][i])
    return TrackingStudy(
        speeds,
        ratings,
        params[0],
        float(threshold_m),
        results,
        steps,
        time.perf_counter() - t0,
        record,
    )


def check_counts(speeds: Sequence[float], ratings: Sequence[float]) -> None:
    """Bound the study's size before anything runs.

    Args:
        speeds: Grid speeds [m/s].
        ratings: Actuator ratings [N m].

    Raises:
        ConfigError: More than :data:`~rrr_pin.studies.torque_limit.MAX_GRID_VALUES`
            speeds or ratings, or more than :data:`~rrr_pin.studies.torque_limit.MAX_RUNS`
            runs and simulations (2 runs per speed, 3 simulations per speed and rating).
    """
    for key, values in (("--speeds", speeds), ("--tau-max", ratings)):
        if len(values) > MAX_GRID_VALUES:
            raise ConfigError(f"{len(values):,} values; at most {MAX_GRID_VALUES:,}", key=key)
    work = 2 * len(speeds) + 3 * len(speeds) * len(ratings)
    if work > MAX_RUNS:
        raise ConfigError(
            f"{len(speeds):,} speeds x (2 runs + {len(ratings):,} ratings x 3 simulations) "
            f"= {work:,} runs and simulations; at most {MAX_RUNS:,}",
            key="--tau-max",
        )


def failed_cases(study: TrackingStudy) -> List[str]:
    """The cases simulated at no speed and rating (their columns are only errors)."""
    return [c for c in CASES if not any(r.ok for row in study.results[c] for r in row)]


def speed_task(
    base: Mapping[str, Any], speed: float, params: Sequence[TrackingParams]
) -> Tuple[Optional[int], Dict[str, List[CaseResult]]]:
    """Everything the study does at one speed: a pure function of picklable data (one
    task of the sweep engine).

    Args:
        base: ``Config.to_dict()`` of the base configuration.
        speed: Cruise speed [m/s].
        params: One :class:`TrackingParams` per rating.

    Returns:
        ``(steps, results)``: rows of the first run that worked (None if none did), and
        per case one :class:`CaseResult` per rating.
    """
    cfg_base = config_from_dict(dict(base))
    substeps = params[0].substeps
    setups: Dict[str, object] = {}
    peaks: Dict[str, float] = {}
    step_count: Optional[int] = None
    for case, method in (("per_step", "qp"), ("global", "global")):
        cfg = case_config(cfg_base, method, speed)
        try:
            res = run(cfg)
            setups[case] = prepare_tracking(
                cfg, res.columns, substeps, f"{method} run at {speed:g} m/s"
            )
        except RRRError as e:
            setups[case] = _err(e)
            continue
        peaks[case] = max(res.report.peak_tau)
        if step_count is None:
            step_count = int(res.report.steps)
        if "bare" not in peaks:  # the baseline of the first run that worked
            peaks["bare"] = max(res.report.peak_taubar)
            setups["bare"] = setups[case]
    if "bare" not in setups:
        setups["bare"] = "; ".join(f"{c}: {setups[c]}" for c in ("per_step", "global"))
    out: Dict[str, List[CaseResult]] = {c: [] for c in CASES}
    for p in params:
        for case in CASES:
            setup = setups[case]
            if not isinstance(setup, TrackingSetup):
                out[case].append(_failed(str(setup)))
                continue
            robot = "baseline" if case == "bare" else "with_masses"
            try:
                sim, met = run_robot(setup, p, robot)
            except RRRError as e:
                out[case].append(_failed(_err(e)))
                continue
            sm = met.summary(sim.t)
            # (these four are never None: only the orientation's is, for a task without)
            out[case].append(
                CaseResult(
                    float(sm["max_path_error_m"] or 0.0),
                    float(sm["rms_path_error_m"] or 0.0),
                    float(sm["max_time_error_m"] or 0.0),
                    float(sm["saturated_fraction"] or 0.0),
                    float(peaks[case]),
                    float(np.max(sim.peak_feedforward[: sim.n_base])),
                    "",
                )
            )
    return step_count, out


def speed_below(study: TrackingStudy, case: str, i: int) -> float:
    """Largest grid speed [m/s] whose max path error is <= the threshold there and at
    every lower grid speed (rating index i); NaN when the lowest speed fails."""
    errs = [r.max_path_error_m for r in study.results[case][i]]
    k = max_feasible_index(errs, study.threshold_m)
    return float(study.speeds[k]) if k >= 0 else math.nan


# ----------------------------------------------------------------------------- output


def study_csv_text(study: TrackingStudy) -> str:
    """``tracking_study.csv``: one row per speed and rating.

    Columns: ``speed`` [m/s], ``tau_max`` [N m], ``steps``; per case
    ``{case}_max_path_error_m``, ``{case}_rms_path_error_m``, ``{case}_max_time_error_m``
    [m], ``{case}_saturated_fraction``, ``{case}_row_peak_Nm``,
    ``{case}_continuous_peak_Nm`` and ``{case}_error`` (empty cells for a failed case).
    """
    fields = (
        "max_path_error_m",
        "rms_path_error_m",
        "max_time_error_m",
        "saturated_fraction",
        "row_peak",
        "continuous_peak",
    )
    names = (
        "max_path_error_m",
        "rms_path_error_m",
        "max_time_error_m",
        "saturated_fraction",
        "row_peak_Nm",
        "continuous_peak_Nm",
    )
    header = ["speed", "tau_max", "steps"]
    for c in CASES:
        header += [f"{c}_{n}" for n in names] + [f"{c}_error"]
    rows = []
    for i, t in enumerate(study.tau_max):
        for j, v in enumerate(study.speeds):
            st = study.steps[j]
            row: List[object] = [v, t, "" if st is None else st]
            for c in CASES:
                r = study.results[c][i][j]
                row += [getattr(r, f) if r.ok else "" for f in fields] + [r.error]
            rows.append(row)
    return csv_text(header, rows)


def limits_csv_text(study: TrackingStudy) -> str:
    """``tracking_limits.csv``: per rating, ``{case}_v_below`` [m/s] (empty: the lowest
    grid speed fails) and the threshold [m]."""
    header = ["tau_max", "threshold_m"] + [f"{c}_v_below" for c in CASES]
    rows: List[List[object]] = []
    for i, t in enumerate(study.tau_max):
        vs = [speed_below(study, c, i) for c in CASES]
        rows.append([t, study.threshold_m, *(v if math.isfinite(v) else "" for v in vs)])
    return csv_text(header, rows)


def _fmt(x: float, spec: str) -> str:
    return format(x, spec) if math.isfinite(x) else "-"


def table_text(study: TrackingStudy) -> str:
    """Printed table: max path error per case, per rating and speed."""
    lines = [
        f"{'tau_max':>8s} {'speed':>7s} "
        + " ".join(f"{CASE_LABELS[c] + ' [m]':>16s}" for c in CASES)
        + "   saturated rows (bare, "
        "per-step, global)"
    ]
    for i, t in enumerate(study.tau_max):
        for j, v in enumerate(study.speeds):
            rs = [study.results[c][i][j] for c in CASES]
            sat = ", ".join(_fmt(100 * r.saturated_fraction, ".0f") + "%" for r in rs)
            lines.append(
                f"{t:8.3g} {v:7.3f} "
                + " ".join(
                    f"{_fmt(r.max_path_error_m, '.3e') if r.ok else 'failed':>16s}" for r in rs
                )
                + f"   {sat}"
            )
    return "\n".join(lines)


def limits_table_text(study: TrackingStudy) -> str:
    """Printed table: per rating, the largest speed with the path error under the
    threshold, per case."""
    lines = [
        f"largest grid speed with max path error <= {study.threshold_m:g} m (and at "
        f"every lower grid speed; -: the lowest fails)",
        f"{'tau_max':>8s} " + " ".join(f"{CASE_LABELS[c]:>12s}" for c in CASES),
    ]
    for i, t in enumerate(study.tau_max):
        lines.append(
            f"{t:8.3g} " + " ".join(f"{_fmt(speed_below(study, c, i), '.3f'):>12s}" for c in CASES)
        )
    return "\n".join(lines)


_COLOURS = {"bare": "tab:gray", "per_step": "tab:blue", "global": "tab:orange"}


def draw_figure(study: TrackingStudy):
    """Maximum path error against speed, one panel per rating (log scale).

    Returns:
        A :class:`matplotlib.figure.Figure` with an Agg canvas (no pyplot).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    n = len(study.tau_max)
    fig = Figure(figsize=(4.8 * n + 0.6, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(1, n, sharey=True))
    sp = np.asarray(study.speeds, float)
    if not any(r.ok for c in CASES for row in study.results[c] for r in row):
        # nothing simulated: no data to scale the shared axis to (fixed before plotting)
        axes[0].set_yscale("log")
        axes[0].set_ylim(1e-9, max(1.0, 10 * study.threshold_m))
    for i, (ax, t) in enumerate(zip(axes, study.tau_max, strict=True)):
        for c in CASES:
            e = np.array([r.max_path_error_m for r in study.results[c][i]], float)
            # a path error at round-off (no saturation) is drawn at 1e-9 m
            ax.semilogy(
                sp, np.maximum(e, 1e-9), "o-", ms=3, color=_COLOURS[c], label=CASE_LABELS[c]
            )
        ax.axhline(
            study.threshold_m, color="k", ls=":", lw=0.8, label=f"{study.threshold_m * 1e3:g} mm"
        )
        ax.set_title(f"tau_max = {t:g} N m", fontsize=9)
        ax.set_xlabel("cruise speed [m/s]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("max distance to the planned path [m]")
    axes[0].legend(fontsize=7)
    return fig


def write_outputs(study: TrackingStudy, out_dir: Path, figure: bool = True) -> List[Path]:
    """Write the CSVs, ``study.json`` (``study.record``) and the PNG as one set into
    ``out_dir`` (created if missing; :func:`~rrr_pin.studies.write_study_files`: the
    earlier set is replaced whole, its PNG removed when ``figure`` is False).

    Raises:
        OutputError: The directory or a file cannot be written, or it holds another
            study's ``study.json``.
        InputFileError: A file the configuration names changed while the study ran.
    """
    return write_study_files(
        out_dir,
        {
            "tracking_study.csv": study_csv_text(study),
            "tracking_limits.csv": limits_csv_text(study),
        },
        (FIGURE_NAME, lambda: draw_figure(study)) if figure else None,
        files=(*_TABLES, FIGURE_NAME),
        record=study.record,
    )


def run_command(
    speeds: Sequence[float],
    ratings: Sequence[float],
    out: Path,
    kp: float = DEFAULT_KP,
    kd: float = DEFAULT_KD,
    f_max: Optional[float] = None,
    substeps: int = DEFAULT_SUBSTEPS,
    threshold_m: float = DEFAULT_THRESHOLD_M,
    figure: bool = True,
    base: Optional[Config] = None,
    progress: Optional[Progress] = None,
    client: Any = None,
    config_path: Optional[Path] = None,
) -> List[Path]:
    """The study as ``rrr-pin study tracking`` runs it: tables printed, files written.

    ``base`` (read from ``config_path`` by ``--config``) is the robot, path and settings
    every run starts from; the defaults when None.

    Returns:
        The files written.

    Raises:
        ConfigError: Bad settings, or the study is too large (:func:`check_counts`).
        OutputError: A file cannot be written, or ``out`` holds the other study's
            ``study.json`` (checked before the runs, and again before the swap).
        InputFileError: A file the configuration names changed while the study ran.
        FailedCasesError: A case was simulated at no speed and rating (after the files
            are written; exit status 10).
    """
    check_study_folder(out, "tracking")  # before the runs, not after them
    st = study_tracking(
        base or Config(),
        speeds,
        ratings,
        kp,
        kd,
        f_max,
        substeps,
        threshold_m,
        progress,
        client,
        config_path=config_path,
    )
    print(
        f"max distance to the planned path (kp {kp:.6g} 1/s^2, kd {kd:.6g} 1/s, "
        f"{substeps} substeps per dt)"
    )
    print(table_text(st))
    print()
    print(limits_table_text(st))
    paths = write_outputs(st, Path(out), figure=figure)
    print(f"study {st.wall_time_s:.1f} s; wrote " + ", ".join(str(p) for p in paths))
    bad = failed_cases(st)
    if bad:
        names = ", ".join(CASE_LABELS[c] for c in bad)
        raise FailedCasesError(
            f"{names} simulated at none of the {len(st.speeds)} speeds x "
            f"{len(st.tau_max)} ratings (the *_error columns of {Path(out) / _TABLES[0]} "
            "say why)",
            len(bad),
            len(CASES),
        )
    return paths
