"""``rrr-pin study torque-limit``: largest cruise speed of the paper's square per rating.

For each actuator rating tau_max [N m] of ``--tau-max``, the largest cruise speed
``trajectory.speed`` [m/s] at which the paper's rounded square (default configuration,
ramp_time 0.2 s, everything but the speed at its default) is tracked with every
|tau_i| <= tau_max over the whole run (every row, every actuator), for three cases:

- ``bare``: the manipulator without sliding masses (baseline ``none``, ms = 0): the
  ``taubar`` columns of the per-step run (of the global run if the per-step run failed);
- ``per-step``: ``method = "qp"`` (the paper's rule, lambda 0.5): the ``tau`` columns
  and the torques just before each row (summary ``peak_tau_before_rows``: row k's
  acceleration acts until t_k+1);
- ``global``: ``method = "global"``, ``objective = "peak"``: likewise.

Method. The peak torque max_i max_k |tau_ik| [N m] of each case is evaluated on the speed
grid ``--speeds MIN,MAX,STEP``. A speed whose run raises an ``RRRError`` (the geometry
refuses it: the ramp distance speed * ramp_time / 2 does not fit on the straight part of
a side; or a kinematics, slider-limit or solver failure) is infeasible for that case, with
the message kept. For each tau_max the reported grid speed ``v_grid`` is the largest grid
speed v_k such that the case ran and had peak <= tau_max (no tolerance) at v_k AND at every
lower grid speed, so a non-monotone curve never reports a speed above a grid speed that
fails. None ("-") when the lowest grid speed already fails; ">=" marks the top of the grid
(every grid speed passes: the true limit may be higher). With ``--refine N`` > 0 and a
failing grid speed v_{k+1} above v_grid, ``v_refined`` is found by N bisection steps on
[v_k, v_{k+1}]: a midpoint passes when its own run has peak <= tau_max. ``v_refined`` is the
lower end of the final bracket: a speed that was evaluated and passes, >= v_grid, within
(v_{k+1} - v_k) / 2^N of a pass/fail transition; it assumes the peak crosses tau_max once
in the bracket (speeds between grid points other than the bisection midpoints are not
evaluated). Without a bracket (no passing grid speed, or the top of the grid) v_refined
equals v_grid.

Outputs in ``--out DIR``: ``peaks.csv`` (every evaluated speed, grid and bisection, with
per-actuator peaks, wall times and error messages), ``speeds.csv`` (the inversion, one row
per tau_max), ``study.json`` (what they were computed from:
:func:`rrr_pin.studies.study_record`) and ``speed_vs_tau_max.png`` (speed against
tau_max, and peak torque against speed). The median wall time of a run per method is printed.

Bounds, checked before anything is built or run (a configuration error, exit status 2,
naming the limit): a range of ``--speeds`` or ``--tau-max`` has at most
:data:`MAX_GRID_VALUES` values (counted from MIN, MAX and STEP before the list is made),
``--refine`` at most :data:`MAX_REFINE` steps, the study at most :data:`MAX_RUNS` runs
(2 per grid speed and 2 per rating and bisection step), and the lowest grid speed at
most :data:`~rrr_pin.params.MAX_ROWS` rows (the run's own bound on its time grid).

The files are written as one set (:func:`rrr_pin.studies.write_study_files`: built aside
and swapped in whole under the folder's lock); ``--no-figure`` removes an earlier
``speed_vs_tau_max.png``. A case (bare, per-step, global) with no completed run at any grid
speed ends the command with exit status 10 (:class:`~rrr_pin.errors.FailedCasesError`)
after the files are written: its column is only error messages.

Command line: ``rrr-pin study torque-limit [--speeds MIN,MAX,STEP] [--tau-max LIST]
[--refine N] [--out DIR] [--no-figure]`` (:func:`run_command`).

Modules (each name stays importable from here, re-exported):
:mod:`~rrr_pin.studies.torque_limit_grid` (the grids' parsing and the size bounds),
:mod:`~rrr_pin.studies.torque_limit_cases` (the cases' runs, :class:`Runner`),
:mod:`~rrr_pin.studies.torque_limit_inversion` (the inversion and the bisection),
:mod:`~rrr_pin.studies.torque_limit_study` (:func:`study`) and
:mod:`~rrr_pin.studies.torque_limit_output` (the tables, the CSV files, the figure).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, List, Optional, Sequence

from ..errors import FailedCasesError
from ..params import Config
from . import check_study_folder

# (every name this module held before its split into the torque_limit_* modules stays
# importable from here)
from .torque_limit_cases import (  # noqa: F401
    _NAN3,
    CASE_LABELS,
    CASE_METHOD,
    CASES,
    Outcome,
    Runner,
    RunRecord,
    case_config,
    grid_record,
)
from .torque_limit_grid import (  # noqa: F401
    DEFAULT_REFINE,
    DEFAULT_SPEEDS,
    DEFAULT_TAU_MAX,
    MAX_GRID_VALUES,
    MAX_REFINE,
    MAX_RUNS,
    SPEED_DECIMALS,
    _range_count,
    check_counts,
    check_speed_rows,
    rating_list,
    refine_steps,
    speed_grid,
)
from .torque_limit_inversion import (  # noqa: F401
    Inversion,
    bisect_speed,
    invert,
    max_feasible_index,
    passes,
)
from .torque_limit_output import (  # noqa: F401
    _COLOURS,
    _TABLES,
    _WIDTHS,
    FIGURE_NAME,
    _fmt_peak,
    _fmt_speed,
    draw_figure,
    peaks_csv_text,
    peaks_table_text,
    speeds_csv_text,
    speeds_table_text,
    wall_time_stats,
    write_outputs,
)
from .torque_limit_study import (  # noqa: F401
    Progress,
    StudyResult,
    _no_progress,
    failed_cases,
    study,
)

__all__ = [
    "CASES",
    "CASE_LABELS",
    "CASE_METHOD",
    "DEFAULT_REFINE",
    "DEFAULT_SPEEDS",
    "DEFAULT_TAU_MAX",
    "FIGURE_NAME",
    "Inversion",
    "MAX_GRID_VALUES",
    "MAX_REFINE",
    "MAX_RUNS",
    "Outcome",
    "RunRecord",
    "Runner",
    "SPEED_DECIMALS",
    "StudyResult",
    "bisect_speed",
    "case_config",
    "check_counts",
    "check_speed_rows",
    "draw_figure",
    "failed_cases",
    "grid_record",
    "invert",
    "max_feasible_index",
    "passes",
    "peaks_csv_text",
    "peaks_table_text",
    "rating_list",
    "refine_steps",
    "run_command",
    "speed_grid",
    "speeds_csv_text",
    "speeds_table_text",
    "study",
    "wall_time_stats",
    "write_outputs",
]


def run_command(
    speeds: Sequence[float],
    ratings: Sequence[float],
    refine: int,
    out: Path,
    figure: bool = True,
    base: Optional[Config] = None,
    progress: Optional[Progress] = None,
    client: Any = None,
    config_path: Optional[Path] = None,
) -> List[Path]:
    """The study as ``rrr-pin study torque-limit`` runs it: tables printed, files written.

    Args:
        speeds: Grid speeds [m/s] (:func:`speed_grid`).
        ratings: Actuator ratings [N m] (:func:`rating_list`).
        refine: Bisection steps.
        out: Output directory.
        figure: Also draw the PNG.
        base: Configuration every run starts from (default: the defaults).
        progress: Progress-bar wrapper.
        client: A Dask client for the grid's runs, or None.
        config_path: The configuration file ``base`` was read from (``--config``), or
            None.

    Returns:
        The files written.

    Raises:
        ConfigError: The study is too large (:func:`check_counts`, :func:`check_speed_rows`).
        OutputError: A file cannot be written, or ``out`` holds the other study's
            ``study.json`` (checked before the runs, and again before the swap).
        InputFileError: A file the configuration names changed while the study ran.
        FailedCasesError: A case has no completed run at any grid speed (after the files
            are written; exit status 10).
    """
    check_study_folder(out, "torque-limit")  # before the runs, not after them
    t0 = time.perf_counter()
    res = study(
        base or Config(),
        speeds,
        ratings,
        refine,
        progress=progress,
        client=client,
        config_path=config_path,
    )
    total = time.perf_counter() - t0
    print(
        "peak |tau| [N m] (max over actuators and rows) per grid speed; t qp / t glob: "
        "the run's wall_time_s [s]"
    )
    print(peaks_table_text(res))
    print()
    print(
        f"largest cruise speed with every |tau_i| <= tau_max (grid: passes with every "
        f"lower grid speed; refined: {res.refine} bisection steps; -: the lowest grid "
        f"speed fails; >=: the top of the grid passes)"
    )
    print(speeds_table_text(res))
    print()
    stats = wall_time_stats(res)
    names = {"qp": "per-step (qp; bare shares it)", "global": "global (peak)"}
    for m, s in stats.items():
        print(
            f"{names[m]}: {int(s['runs'])} runs, median wall_time_s {s['median_wall_s']:.3f} s, "
            f"median run() call {s['median_call_s']:.3f} s"
        )
    paths = write_outputs(res, Path(out), figure=figure)
    print(f"study {total:.1f} s; wrote " + ", ".join(str(p) for p in paths))
    bad = failed_cases(res)
    if bad:
        labels = ", ".join(CASE_LABELS[c] for c in bad)
        raise FailedCasesError(
            f"no run of {labels} completed at any of the {len(res.speeds)} grid speeds "
            f"(the *_error columns of {Path(out) / _TABLES[0]} say why)",
            len(bad),
            len(CASES),
        )
    return paths
