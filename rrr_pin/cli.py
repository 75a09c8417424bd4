"""Command line: ``rrr-pin run``, ``torques``, ``validate``, ``viz``, ``sweep``, ``track``,
``study``.

Argument parsing, mapping errors to exit statuses, progress bars; nothing else.
Exit statuses: 0 success; 1 other rrr_pin error (missing optional extra, sweep engine);
2 configuration (and usage); 3 kinematics (unreachable pose, singularity); 4 infeasible
limits; 5 solver failure; 6 input file; 7 output cannot be written; 8 model (URDF);
9 validation past its tolerance; 10 sweep finished with failed cases; 129, 130, 143
terminated by SIGHUP, SIGINT (Ctrl-C), SIGTERM (128 + the signal number, after cleaning
up); 141 the reader of the output pipe left early (``rrr-pin run | head``: quiet, the
results are complete). One table of them for every command, what each command
guarantees and the range of every numeric option (:data:`OPTION_BOUNDS`):
docs/commands.md.
"""

from __future__ import annotations

import argparse
import signal
import sys
import traceback
from pathlib import Path
from typing import Dict, List, NoReturn, Optional, Sequence, Tuple, Union

from . import __version__
from .errors import (
    ConfigError,
    InputFileError,
    Interrupted,
    KinematicsError,
    RRRError,
    format_value,
)
from .params import BOUNDS, METHODS, OBJECTIVES, RETURN_RULES, TERMINALS, Bound, check_number
from .signals import TERMINATION_SIGNALS, Handler, signal_handlers

__all__ = [
    "OPTION_BOUNDS",
    "build_parser",
    "check_options",
    "main",
]

#: Most integration substeps per dt of ``validate`` and ``track`` (a run of 1000 rows at
#: 64 substeps takes tens of seconds; the default 8 reproduces a plan to ~1e-12 m).
MAX_SUBSTEPS = 64
_SUBSTEPS = Bound(1, MAX_SUBSTEPS, "", positive=True, integer=True)
_WORKERS = Bound(1, 4096, "", positive=True, integer=True)
_TAU = Bound(1e-9, 1e12, "N m")
_FORCE = Bound(1e-9, 1e12, "N")
# Gains: the integrator's stability bounds them further for the run's dt and the substeps
# (rrr_pin.tracking.check_gains, refused with the stable range once the run is read).
_KP = Bound(0.0, 1e12, "1/s^2", positive=False)
_KD = Bound(0.0, 1e6, "1/s", positive=False)

#: The range of every numeric option of every command: (command, flag) -> its
#: :class:`~rrr_pin.params.Bound`. A value outside it is refused in one line naming the
#: option and the range (status 2); the options that override a configuration key
#: take the key's bound (:data:`rrr_pin.params.BOUNDS`). A list option (``--speeds``,
#: ``--tau-max`` of the studies) bounds each of its values. A new numeric option gets its
#: entry here (tests/test_cli.py walks the parser).
#: The options of ``run`` that override a configuration key: (command, flag) -> the key.
_OVERRIDES: Dict[Tuple[str, str], str] = {
    ("run", "--lambda"): "redundancy.lambda",
    ("run", "--sdot-max"): "redundancy.sdot_max",
    ("run", "--sddot-max"): "redundancy.sddot_max",
    ("run", "--force-weight"): "redundancy.force_weight",
    ("run", "--max-iterations"): "redundancy.max_iterations",
}

OPTION_BOUNDS: Dict[Tuple[str, str], Bound] = {
    **{option: BOUNDS[key] for option, key in _OVERRIDES.items()},
    ("validate", "--substeps"): _SUBSTEPS,
    ("sweep", "--workers"): _WORKERS,
    ("track", "--tau-max"): _TAU,
    ("track", "--kp"): _KP,
    ("track", "--kd"): _KD,
    ("track", "--f-max"): _FORCE,
    ("track", "--substeps"): _SUBSTEPS,
    ("study torque-limit", "--speeds"): BOUNDS["trajectory.speed"],
    ("study torque-limit", "--tau-max"): _TAU,
    # (= studies.torque_limit.MAX_REFINE, which that module documents; tested equal)
    ("study torque-limit", "--refine"): Bound(0, 50, "", positive=False, integer=True),
    ("study torque-limit", "--workers"): _WORKERS,
    ("study tracking", "--speeds"): BOUNDS["trajectory.speed"],
    ("study tracking", "--tau-max"): _TAU,
    ("study tracking", "--kp"): _KP,
    ("study tracking", "--kd"): _KD,
    ("study tracking", "--f-max"): _FORCE,
    ("study tracking", "--substeps"): _SUBSTEPS,
    ("study tracking", "--threshold"): Bound(1e-12, 1.0, "m"),
    ("study tracking", "--workers"): _WORKERS,
}


#: Options whose range the parser itself checks (a usage error, as before the table):
#: the study grids' lists and the bisection count; every other bound is checked once the
#: command line is parsed (:func:`check_options`: a ConfigError naming the option).
_IN_PARSER = {
    ("study torque-limit", "--refine"),
    ("study torque-limit", "--speeds"),
    ("study torque-limit", "--tau-max"),
    ("study tracking", "--speeds"),
    ("study tracking", "--tau-max"),
}


def _check_option(command: str, flag: str, value: object) -> None:
    """Check one value of an option against its bound (ArgumentTypeError, without the
    flag: argparse names it)."""
    try:
        check_number(flag, value, OPTION_BOUNDS[(command, flag)])
    except ConfigError as e:
        raise argparse.ArgumentTypeError(str(e).split(": ", 1)[-1]) from None


def _bounded(command: str, flag: str):
    """The argparse type of a numeric option: a number (an integer where its
    OPTION_BOUNDS entry says so); its range is checked by the parser for the options of
    :data:`_IN_PARSER`, else by :func:`check_options`."""
    bound = OPTION_BOUNDS[(command, flag)]

    def convert(text: str):
        try:
            value = int(text) if bound.integer else float(text)
        except ValueError:
            kind = "an integer" if bound.integer else "a number"
            raise argparse.ArgumentTypeError(f"must be {kind}, got {format_value(text)}") from None
        if (command, flag) in _IN_PARSER:
            _check_option(command, flag, value)
        return value

    convert.__name__ = "integer" if bound.integer else "number"
    convert.option_bound = (command, flag)  # type: ignore[attr-defined]
    return convert


#: argparse destinations that are not the flag's name.
_DESTS = {"--lambda": "lam"}


def check_options(args: argparse.Namespace) -> None:
    """Check every numeric option given to the parsed command against its bound.

    Raises:
        ConfigError: A value outside its range, naming the option and the range
            (status 2).
    """
    command = " ".join(c for c in (args.command, getattr(args, "study", None)) if c)
    for (cmd, flag), bound in OPTION_BOUNDS.items():
        if cmd != command or (cmd, flag) in _IN_PARSER:
            continue
        value = getattr(args, _DESTS.get(flag, flag[2:].replace("-", "_")), None)
        # an override names its key too: the message reads as the configuration's would
        name = f"{flag} ({_OVERRIDES[cmd, flag]})" if (cmd, flag) in _OVERRIDES else flag
        for v in value if isinstance(value, list) else [value]:
            if v is not None:
                check_number(name, v, bound)


def _bounded_list(command: str, flag: str, parse, what: str):
    """The argparse type of a list option: ``parse(text)``, each value within its bound."""

    def convert(text: str):
        try:
            values = parse(text)
        except ValueError as e:
            raise argparse.ArgumentTypeError(f"{what}: {e}") from None
        for v in values:
            _check_option(command, flag, v)
        return values

    convert.__name__ = what
    convert.option_bound = (command, flag)  # type: ignore[attr-defined]
    return convert


#: Exit status when stdout's reader has gone (a shell's 128 + SIGPIPE).
EXIT_BROKEN_PIPE = 141


def _path(text: str) -> Path:
    """argparse type of every path argument: a path, never the empty string (which
    ``Path`` would read as the current folder)."""
    if text == "":
        raise argparse.ArgumentTypeError("must not be empty")
    return Path(text)


def _progress(iterable, total: int, desc: str, unit: str = "step", delay: float = 0.0):
    """A tqdm progress bar on a terminal (shown once ``delay`` seconds have passed), the
    bare iterable otherwise."""
    if not sys.stderr.isatty():
        return iterable
    from tqdm import tqdm

    return tqdm(iterable, total=total, desc=desc, unit=unit, leave=False, delay=delay)


def _first_bad_row(robot, motion, path) -> InputFileError:
    """The input-file error naming the first row whose pose is unreachable or singular."""
    from .kinematics import inverse_kinematics

    for k in range(len(motion.rows)):
        try:
            inverse_kinematics(robot, motion.pose[k], motion.twist[k], motion.acc[k])
        except KinematicsError as e:
            return InputFileError(str(e), path=str(path), row=k + 1)
    return InputFileError("the motion is unreachable or singular", path=str(path))


def cmd_torques(args: argparse.Namespace) -> int:
    """Inverse dynamics of a user-given motion CSV."""
    import numpy as np

    from .batch import effort_polynomials, platform_rows
    from .params import load_config
    from .results import atomic_write_text, output_target
    from .run_folder import check_motion_result, csv_text, read_motion_csv, torque_columns

    inputs = [args.motion] + ([args.config] if args.config is not None else [])
    output_target(args.output, inputs=inputs)  # refuse before the work, again when writing
    cfg = load_config(args.config)
    motion = read_motion_csv(args.motion, track=cfg.robot.l2)
    computed = torque_columns()
    # Columns the command computes replace input columns of the same name (a run's own
    # trajectory.csv has them), so the output never repeats a name and reads back as input.
    header = list(motion.header) + [c for c in computed if c not in motion.header]
    at = [header.index(c) for c in computed]
    # All rows at once, with the run's own arithmetic (rrr_pin.batch), so a run's
    # trajectory.csv comes back to the last bit.
    robot = cfg.robot
    # Overflowing rows give inf or NaN, refused below naming the cell.
    with np.errstate(over="ignore", invalid="ignore"):
        try:
            kin = platform_rows(robot, motion.pose, motion.twist, motion.acc, check_crossing=False)
        except KinematicsError as e:
            raise _first_bad_row(robot, motion, args.motion) from e
        tau, f = effort_polynomials(robot, kin).efforts(motion.s, motion.sd, motion.sdd)
    out_rows = []
    n = len(motion.rows)
    for k in range(n):
        values = [float(v) for v in (*kin.theta[k], *kin.beta[k], *tau[k], *f[k])]
        check_motion_result(motion, k, dict(zip(computed, values, strict=True)), path=args.motion)
        row: List[Union[str, float]] = [*motion.rows[k], *[""] * (len(header) - len(motion.header))]
        for j, v in zip(at, values, strict=True):
            row[j] = v
        out_rows.append(row)
    target = output_target(args.output, inputs=inputs)
    atomic_write_text(target, csv_text(header, out_rows))
    print(f"wrote {args.output} ({n} rows)")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    """The paper's experiment (or the configured one): trajectory.csv, summary.json, figures."""
    import dataclasses

    from .params import load_config
    from .results import write_run
    from .run import CSV_COLUMNS, run

    motion = None if args.motion is None else {"trajectory": {"motion": str(args.motion)}}
    cfg = load_config(args.config, overrides=motion)
    overrides = {
        name: getattr(args, dest)
        for dest, name in _RUN_OVERRIDES
        if getattr(args, dest) is not None
    }
    if overrides:
        cfg = dataclasses.replace(cfg, redundancy=_replace_redundancy(cfg.redundancy, overrides))
    red = cfg.redundancy
    from .redundancy.planners import PLANNERS, get_planner

    planner = get_planner(red.method)
    for name in _planner_options():
        if name in overrides and name not in planner.options:
            flag = "--" + name.replace("_", "-")
            owners = ", ".join(p.name for p in PLANNERS.values() if name in p.options)
            raise ConfigError(
                f"{flag} applies to --method {owners} only (method is {format_value(red.method)})",
                key=f"redundancy.{name} ({flag})",
            )
    desc, unit = planner.progress_label(cfg)
    # the planner's set-up has its own bar: on the first run after an install the global
    # method compiles its kernels (~40 s); a load from the cache (~0.5 s) shows none
    setup = "compiling the global method's kernels (once after an install)"
    result = run(
        cfg,
        progress=lambda it, n: _progress(it, n, desc, unit),
        setup_progress=lambda it, n: _progress(it, n, setup, "kernel", delay=1.0),
    )

    figures = None
    if not args.no_figures:
        from .figures import write_figures

        method = planner.title(cfg)

        def figures(folder: Path):
            return write_figures(
                result.columns, folder, baseline=red.baseline, lam=red.lambda_, method=method
            )

    written = write_run(args.out, result.columns, result.summary, CSV_COLUMNS, figures)
    sm = result.report
    print(f"wrote {len(written)} files to {args.out}/ ({sm.steps} steps, {sm.wall_time_s:.3f} s)")
    print("actuator   peak|tau|  peak|taubar|   rms|tau|  rms|taubar|  [N m]")
    for i in range(3):
        print(
            f"   {i + 1}     {sm.peak_tau[i]:9.4f}  {sm.peak_taubar[i]:11.4f}  "
            f"{sm.rms_tau[i]:9.4f}  {sm.rms_taubar[i]:11.4f}"
        )
    line = planner.describe(sm)
    if line is not None:
        print(line)
    return 0


def _planner_options() -> Tuple[str, ...]:
    """The ``run`` overrides that only some planners read (an error with another one)."""
    from .redundancy.planners import PLANNERS

    out: List[str] = []
    for p in PLANNERS.values():
        out += [o for o in p.options if o not in out]
    return tuple(out)


#: (argparse dest, RedundancyParams field) of the ``run`` overrides.
_RUN_OVERRIDES = (
    ("lam", "lambda_"),
    ("sdot_max", "sdot_max"),
    ("sddot_max", "sddot_max"),
    ("baseline", "baseline"),
    ("method", "method"),
    ("solver", "solver"),
    ("force_weight", "force_weight"),
    ("objective", "objective"),
    ("terminal", "terminal"),
    ("global_solver", "global_solver"),
    ("max_iterations", "max_iterations"),
    ("return_rule", "return_rule"),
)


def _replace_redundancy(red, overrides):
    import dataclasses

    try:
        return dataclasses.replace(red, **overrides)
    except ConfigError as e:
        flag = "--" + (e.key or "").split(".")[-1].replace("_", "-")
        raise ConfigError(str(e).split(": ", 1)[-1], key=f"{e.key} ({flag})") from None


def cmd_validate(args: argparse.Namespace) -> int:
    """Replay a run folder in Pinocchio and MuJoCo; validation.json; status 9 on failure."""
    from .provenance import read_run
    from .validation import format_table, raise_if_failed, validate_run, write_report

    cfg, columns, inputs = read_run(args.run_dir, args.config)
    engines = ("pinocchio", "mujoco") if args.engine == "both" else (args.engine,)
    report = validate_run(
        args.run_dir, cfg, columns, engines=engines, substeps=args.substeps, inputs=inputs
    )
    path = write_report(report)  # before printing: a closed output pipe loses no verdict
    print(format_table(report))
    print(f"wrote {path}")
    raise_if_failed(report)
    return 0


def cmd_viz(args: argparse.Namespace) -> int:
    """Meshcat animation of a run folder: a live server until Ctrl-C, or a static page."""
    from .visualization import serve, write_static_html

    markers = not args.no_markers
    if args.html is not None:
        path = write_static_html(args.run_dir, args.html, torque_markers=markers)
        print(f"wrote {path} (self-contained page, plays offline)")
        return 0
    serve(args.run_dir, open_browser=args.open, torque_markers=markers)
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    """Design study: every case of a parameter grid on Dask; sweep.csv and heatmap.png."""
    from .sweep import sweep

    heat = None if args.heatmap is None else args.heatmap.split(",")
    rep = sweep(
        args.spec,
        args.out,
        scheduler=args.scheduler,
        workers=args.workers,
        save_runs=args.save_runs,
        heatmap=heat,
        progress=lambda it, n: _progress(it, n, "sweep"),
    )
    oc = rep.outcome
    print(
        f"wrote {oc.csv_path} ({len(oc.rows)} cases: {oc.ran} run, {oc.skipped} kept from "
        f"an earlier sweep, {oc.failed} failed; {oc.wall_time_s:.2f} s)"
    )
    if rep.heatmap is not None:
        keys = rep.heatmap_keys
        assert keys is not None  # a heat map is drawn on its two keys
        print(f"wrote {rep.heatmap} ({keys[0]} x {keys[1]})")
    else:
        print("no heat map (fewer than two grid keys with more than one value)")
    if oc.failed:
        from .errors import FailedCasesError

        raise FailedCasesError(
            f"{oc.failed} of {len(oc.rows)} cases failed (the status "
            f"column of {oc.csv_path} says why)",
            oc.failed,
            len(oc.rows),
        )
    return 0


def cmd_track(args: argparse.Namespace) -> int:
    """Torque-limited tracking of a run folder: tracking.json, tracking.csv, tracking.png."""
    from .tracking import TrackingParams, track_run, tracking_target, write_tracking

    params = TrackingParams(
        tau_max=args.tau_max, kp=args.kp, kd=args.kd, f_max=args.f_max, substeps=args.substeps
    )
    if args.run_dir.is_dir():  # refuse an unusable target before the work (a missing
        tracking_target(args.run_dir)  # folder is the input error of the read)
    rep = track_run(args.run_dir, params, args.config)
    paths = write_tracking(rep, args.run_dir, figure=not args.no_figure)
    print(
        f"tau_max {params.tau_max:g} N m, kp {params.kp:.6g} 1/s^2, kd {params.kd:.6g} 1/s"
        + ("" if params.f_max is None else f", f_max {params.f_max:g} N")
    )
    print(
        f"{'robot':<22} {'max path err [m]':>17} {'rms path err [m]':>17} "
        f"{'max time err [m]':>17} {'saturated rows':>15}"
    )
    for name, met, res in (
        ("with masses", rep.with_masses_metrics, rep.with_masses),
        (f"baseline ({rep.baseline})", rep.baseline_metrics, rep.baseline_result),
    ):
        sm = met.summary(res.t)
        print(
            f"{name:<22} {sm['max_path_error_m']:17.3e} {sm['rms_path_error_m']:17.3e} "
            f"{sm['max_time_error_m']:17.3e} {sm['saturated_fraction']:15.1%}"
        )
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def cmd_study_torque_limit(args: argparse.Namespace) -> int:
    """Largest cruise speed per actuator rating (bare, per-step, global peak)."""
    from .studies.torque_limit import check_counts, run_command

    def progress(it, n, desc):
        return _progress(it, n, desc, "run" if desc == "bisection" else "speed")

    check_counts(args.speeds, args.tau_max, args.refine)  # before an engine starts
    with _study_engine(args) as client:
        run_command(
            args.speeds,
            args.tau_max,
            args.refine,
            args.out,
            figure=not args.no_figure,
            progress=progress,
            client=client,
        )
    return 0


def cmd_study_tracking(args: argparse.Namespace) -> int:
    """Path error of the torque-limited robots against speed (bare, per-step, global)."""
    from .studies.tracking import check_counts, run_command
    from .tracking import TrackingParams

    # flags checked before an engine starts
    TrackingParams(tau_max=1.0, kp=args.kp, kd=args.kd, f_max=args.f_max, substeps=args.substeps)
    check_counts(args.speeds, args.tau_max)
    with _study_engine(args) as client:
        run_command(
            args.speeds,
            args.tau_max,
            args.out,
            kp=args.kp,
            kd=args.kd,
            f_max=args.f_max,
            substeps=args.substeps,
            threshold_m=args.threshold,
            figure=not args.no_figure,
            client=client,
            progress=lambda it, n, desc: _progress(it, n, desc, "speed"),
        )
    return 0


def _study_engine(args: argparse.Namespace):
    """The sweep engine's Dask client when --scheduler or --workers is given, else a
    context giving None (the study runs in this process)."""
    import contextlib

    if args.scheduler is None and args.workers is None:
        return contextlib.nullcontext(None)
    from .sweep import dask_client

    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"must be >= 1, got {args.workers}", key="--workers")
    return dask_client(args.scheduler, args.workers)


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (status 2), as every other
    error: the usage of a command with many options would otherwise fill the screen
    above the one line that says what is wrong."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The ``rrr-pin`` argument parser."""
    parser = _Parser(
        prog="rrr-pin",
        description="3-RRR planar parallel manipulator with internal redundancy (Pinocchio).",
    )
    parser.add_argument("--version", action="version", version=f"rrr-pin {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser(
        "torques",
        help="inverse dynamics of a motion CSV",
        description="Base torques and slider forces for a platform and "
        "slider motion given as CSV (columns x..phidd, "
        "s1..sdd3, t optional).",
    )
    p.add_argument("motion", type=_path, help="motion CSV")
    p.add_argument("--config", type=_path, help="TOML configuration (robot table used)")
    p.add_argument("-o", "--output", type=_path, required=True, help="output CSV")
    p.set_defaults(func=cmd_torques)

    p = sub.add_parser(
        "run",
        help="run the paper's experiment (or a configured one)",
        description="Plan the sliding masses along the trajectory and write "
        "trajectory.csv, summary.json and figures. With no "
        "arguments: the paper's experiment (lambda 0.5) into "
        "results/.",
    )
    p.add_argument("--config", type=_path, help="TOML configuration")
    p.add_argument("--out", type=_path, default=Path("results"), help="output folder")
    p.add_argument(
        "--motion",
        type=_path,
        metavar="MOTION.csv",
        help="plan along this platform motion (columns t,x,y,phi [,xd..phidd] "
        "[,phase]) instead of the configured path; dt is the file's step "
        "unless the configuration gives trajectory.dt (then resampled)",
    )
    p.add_argument(
        "--lambda",
        dest="lam",
        type=_bounded("run", "--lambda"),
        help="torque ratio target in [0, 1]",
    )
    p.add_argument(
        "--sdot-max", type=_bounded("run", "--sdot-max"), help="slider speed limit [m/s]"
    )
    p.add_argument(
        "--sddot-max", type=_bounded("run", "--sddot-max"), help="slider acceleration limit [m/s^2]"
    )
    p.add_argument("--baseline", choices=["none", "locked"], help="baseline for taubar")
    p.add_argument(
        "--method",
        choices=list(METHODS),
        help="redundancy resolution: per-step QP (default), the paper's "
        "per-step SLSQP, or the whole trajectory at once (SCP)",
    )
    p.add_argument(
        "--solver",
        help="solver of method qp: closed-form (default, exact) or a "
        "qpsolvers solver (e.g. daqp, quadprog, osqp)",
    )
    p.add_argument(
        "--return-rule",
        choices=list(RETURN_RULES),
        help="return of the masses between optimised phases: smooth (default, "
        "smallest accelerations) or fastest",
    )
    p.add_argument(
        "--force-weight", type=_bounded("run", "--force-weight"), help="weight of slider forces"
    )
    p.add_argument(
        "--objective",
        choices=list(OBJECTIVES),
        help="objective of method global (default tracking)",
    )
    p.add_argument(
        "--terminal",
        choices=list(TERMINALS),
        help="method global: masses at rest at s = 0 at the end (default) or free",
    )
    p.add_argument(
        "--global-solver",
        help=(
            "subproblem solver of method global: riccati (its own structured solver, "
            "default), piqp, clarabel, osqp, proxqp"
        ),
    )
    p.add_argument(
        "--max-iterations",
        type=_bounded("run", "--max-iterations"),
        help="iteration cap of method global",
    )
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser(
        "validate",
        help="replay a run in Pinocchio and MuJoCo forward dynamics",
        description="Drive the closed-loop model with the run's efforts "
        "(forward dynamics in Pinocchio and MuJoCo), compare with "
        "the planned motion and write RUN_DIR/validation.json. "
        "Exit status 9 when an error is past its tolerance.",
    )
    p.add_argument(
        "run_dir", type=_path, help="folder written by rrr-pin run (trajectory.csv, summary.json)"
    )
    p.add_argument(
        "--config", type=_path, help="TOML configuration (default: summary.json's parameters)"
    )
    p.add_argument(
        "--engine",
        choices=["both", "pinocchio", "mujoco"],
        default="both",
        help="engine(s) to run (default both; mujoco needs rrr-pin[validate])",
    )
    p.add_argument(
        "--substeps",
        type=_bounded("validate", "--substeps"),
        default=8,
        help=f"integration steps per dt (default 8, at most {MAX_SUBSTEPS})",
    )
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser(
        "viz",
        help="meshcat animation of a run (live server or static page)",
        description="Animate a run folder in meshcat at real speed: the "
        "robot from its URDF visuals, the planned path and "
        "torque markers at G_i. Serves until Ctrl-C and prints "
        "the URL; with --html writes a self-contained page "
        "instead. Needs rrr-pin[viz].",
    )
    p.add_argument(
        "run_dir", type=_path, help="folder written by rrr-pin run (trajectory.csv, summary.json)"
    )
    p.add_argument(
        "--html",
        type=_path,
        metavar="FILE",
        help="write a static page that plays offline, then exit",
    )
    p.add_argument("--no-markers", action="store_true", help="no torque markers")
    p.add_argument("--open", action="store_true", help="open the URL in a web browser")
    p.set_defaults(func=cmd_viz)

    p = sub.add_parser(
        "sweep",
        help="design study over a parameter grid (on Dask)",
        description="Run every case of the grid in SPEC (a [base] "
        "configuration and a [grid] of dotted keys to lists) on "
        "Dask; write DIR/sweep.csv (resumable: cases with status "
        "ok are kept) and DIR/heatmap.png. Needs rrr-pin[sweep].",
    )
    p.add_argument("spec", type=_path, help="sweep specification TOML")
    p.add_argument("--out", type=_path, required=True, help="output folder")
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="address of a running Dask scheduler (default: a local cluster)",
    )
    p.add_argument(
        "--workers",
        type=_bounded("sweep", "--workers"),
        help="local cluster worker processes (default: os.cpu_count())",
    )
    p.add_argument(
        "--save-runs",
        action="store_true",
        help="also write each case's run folder DIR/runs/<case>/",
    )
    p.add_argument(
        "--heatmap",
        metavar="KEY1,KEY2",
        help="grid keys of the heat map of the peak-torque ratio (default: "
        "the first two with more than one value; other axes averaged)",
    )
    p.set_defaults(func=cmd_sweep)

    from .tracking import DEFAULT_BANDWIDTH_HZ, DEFAULT_DAMPING, DEFAULT_KD, DEFAULT_KP

    p = sub.add_parser(
        "track",
        help="torque-limited tracking of a run (closed loop, with and without the masses)",
        description="Forward-simulate the run's plan in closed loop "
        "(feedforward from the plan plus inertia-scaled PD on "
        "the actuated joints, base torques clipped at "
        "+-TAU_MAX), and the baseline robot along the same "
        "path; write RUN_DIR/tracking.json, tracking.csv and "
        "tracking.png.",
    )
    p.add_argument(
        "run_dir", type=_path, help="folder written by rrr-pin run (trajectory.csv, summary.json)"
    )
    p.add_argument(
        "--tau-max",
        type=_bounded("track", "--tau-max"),
        required=True,
        metavar="T",
        help="base torque limit of every actuator [N m]",
    )
    p.add_argument(
        "--kp",
        type=_bounded("track", "--kp"),
        default=DEFAULT_KP,
        help=f"proportional gain [1/s^2] (default {DEFAULT_KP:.1f}: "
        f"{DEFAULT_BANDWIDTH_HZ:g} Hz bandwidth squared)",
    )
    p.add_argument(
        "--kd",
        type=_bounded("track", "--kd"),
        default=DEFAULT_KD,
        help=f"derivative gain [1/s] (default {DEFAULT_KD:.2f}: damping ratio {DEFAULT_DAMPING:g})",
    )
    p.add_argument(
        "--f-max",
        type=_bounded("track", "--f-max"),
        metavar="F",
        help="slider force limit [N] (default: none)",
    )
    p.add_argument(
        "--substeps",
        type=_bounded("track", "--substeps"),
        default=8,
        help=f"integration steps per dt (default 8, at most {MAX_SUBSTEPS})",
    )
    p.add_argument(
        "--config", type=_path, help="TOML configuration (default: summary.json's parameters)"
    )
    p.add_argument("--no-figure", action="store_true", help="skip tracking.png")
    p.set_defaults(func=cmd_track)

    from .studies import torque_limit as tls
    from .studies import tracking as trs

    p = sub.add_parser(
        "study",
        help="studies: torque-limit, tracking",
        description="Studies over the cruise speed of the paper's square and the actuator rating.",
    )
    studies = p.add_subparsers(dest="study", metavar="STUDY")
    studies.required = True
    lo, hi, st = tls.DEFAULT_SPEEDS
    q = studies.add_parser(
        "torque-limit",
        help="largest speed with every |tau_i| <= tau_max",
        description=tls.__doc__.split("\n\n")[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    q.add_argument(
        "--speeds",
        type=_bounded_list("study torque-limit", "--speeds", tls.speed_grid, "speed grid"),
        default=tls.speed_grid(f"{lo},{hi},{st}"),
        metavar="MIN,MAX,STEP",
        help=f"speed grid [m/s] (default {lo},{hi},{st})",
    )
    q.add_argument(
        "--tau-max",
        type=_bounded_list("study torque-limit", "--tau-max", tls.rating_list, "ratings"),
        default=tls.rating_list(",".join(f"{v:g}" for v in tls.DEFAULT_TAU_MAX)),
        metavar="LIST",
        help="actuator ratings [N m]: A,B,C or MIN:MAX:STEP (default 2:20:1)",
    )
    q.add_argument(
        "--refine",
        type=_bounded("study torque-limit", "--refine"),
        default=tls.DEFAULT_REFINE,
        metavar="N",
        help=f"bisection steps per case and rating (default {tls.DEFAULT_REFINE}; 0: grid only)",
    )
    q.add_argument(
        "--out",
        type=_path,
        default=Path("results/torque_limit_study"),
        metavar="DIR",
        help="output directory (default results/torque_limit_study)",
    )
    q.add_argument(
        "--scheduler", metavar="ADDRESS", help="run on the sweep engine: a running Dask scheduler"
    )
    q.add_argument(
        "--workers",
        type=_bounded("study torque-limit", "--workers"),
        help="run on the sweep engine: a local Dask cluster of N processes "
        "(default: neither, the study runs in this process)",
    )
    q.add_argument("--no-figure", action="store_true", help="skip the PNG")
    q.set_defaults(func=cmd_study_torque_limit)

    lo, hi, st = trs.DEFAULT_SPEEDS
    q = studies.add_parser(
        "tracking",
        help="path error of the torque-limited robots against speed",
        description=trs.__doc__.split("\n\n")[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    q.add_argument(
        "--speeds",
        type=_bounded_list("study tracking", "--speeds", tls.speed_grid, "speed grid"),
        default=tls.speed_grid(f"{lo},{hi},{st}"),
        metavar="MIN,MAX,STEP",
        help=f"speed grid [m/s] (default {lo},{hi},{st})",
    )
    q.add_argument(
        "--tau-max",
        type=_bounded_list("study tracking", "--tau-max", tls.rating_list, "ratings"),
        default=list(trs.DEFAULT_TAU_MAX),
        metavar="LIST",
        help="actuator ratings [N m]: A,B,C or MIN:MAX:STEP (default "
        + ",".join(f"{v:g}" for v in trs.DEFAULT_TAU_MAX)
        + ")",
    )
    q.add_argument("--out", type=_path, required=True, metavar="DIR", help="output directory")
    q.add_argument(
        "--kp",
        type=_bounded("study tracking", "--kp"),
        default=DEFAULT_KP,
        help=f"proportional gain [1/s^2] (default {DEFAULT_KP:.1f})",
    )
    q.add_argument(
        "--kd",
        type=_bounded("study tracking", "--kd"),
        default=DEFAULT_KD,
        help=f"derivative gain [1/s] (default {DEFAULT_KD:.2f})",
    )
    q.add_argument(
        "--f-max",
        type=_bounded("study tracking", "--f-max"),
        metavar="F",
        help="slider force limit [N]",
    )
    q.add_argument(
        "--substeps",
        type=_bounded("study tracking", "--substeps"),
        default=trs.DEFAULT_SUBSTEPS,
        help=f"integration steps per dt (default {trs.DEFAULT_SUBSTEPS})",
    )
    q.add_argument(
        "--threshold",
        type=_bounded("study tracking", "--threshold"),
        default=trs.DEFAULT_THRESHOLD_M,
        metavar="M",
        help="path-error threshold of the speed limits [m] (default 1e-3)",
    )
    q.add_argument(
        "--scheduler", metavar="ADDRESS", help="run on the sweep engine: a running Dask scheduler"
    )
    q.add_argument(
        "--workers",
        type=_bounded("study tracking", "--workers"),
        help="run on the sweep engine: a local Dask cluster of N processes "
        "(default: neither, the study runs in this process)",
    )
    q.add_argument("--no-figure", action="store_true", help="skip the PNG")
    q.set_defaults(func=cmd_study_tracking)
    return parser


#: The signal received during this command, if any. A signal raises its exception at the
#: next bytecode, which may be inside a C++ extension's argument conversion (matplotlib's
#: Agg) that turns it into another exception (a TypeError): the record still tells.
_signal_received: List[int] = []


def _on_termination(signum: int, frame: object) -> None:
    _signal_received.append(signum)
    raise Interrupted(signum)


def _on_sigint(signum: int, frame: object) -> None:
    _signal_received.append(signum)
    raise KeyboardInterrupt


def _interrupted_status(command: str) -> Optional[int]:
    """Status and one line for a command ended by a signal, if one was received."""
    if not _signal_received:
        return None
    signum = _signal_received[0]
    if signum == signal.SIGINT:
        print(f"rrr-pin {command}: interrupted (SIGINT)", file=sys.stderr)
    else:
        print(f"rrr-pin {command}: terminated ({signal.Signals(signum).name})", file=sys.stderr)
    return 128 + int(signum)


def _stdout_broken() -> bool:
    """Whether stdout is a pipe whose reader has gone (poll reports an error on it)."""
    import select

    try:
        fd = sys.stdout.fileno()
        poller = select.poll()
        poller.register(fd, select.POLLOUT)
        return any(ev & (select.POLLERR | select.POLLHUP) for _, ev in poller.poll(0))
    except (OSError, ValueError, AttributeError):
        return False


def _silence_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's last flush does not fail again."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of the ``rrr-pin`` console script; returns the exit status.

    SIGTERM and SIGHUP raise :class:`~rrr_pin.errors.Interrupted` (like Ctrl-C raises
    KeyboardInterrupt), so every command cleans up what it created; the status is then
    128 + the signal number (130 for SIGINT, 143 for SIGTERM, 129 for SIGHUP).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    _signal_received.clear()
    handlers: Dict[str, Handler] = dict.fromkeys(TERMINATION_SIGNALS, _on_termination)
    handlers["SIGINT"] = _on_sigint
    # Ctrl-C keeps a handler an embedding program set; ours only replaces Python's own
    with signal_handlers(handlers, only_over_default=("SIGINT",)):
        return _run_command(args)


def _run_command(args: argparse.Namespace) -> int:
    """Run the parsed command; errors and signals -> one line on stderr and the status."""
    try:
        check_options(args)
        return int(args.func(args) or 0)
    except RRRError as e:
        status = _interrupted_status(args.command)
        if status is not None:  # a signal surfaced as a wrapped backend error
            return status
        if args.debug:
            traceback.print_exc()
        print(f"rrr-pin {args.command}: error: {e}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt as e:
        if isinstance(e, Interrupted):
            name = signal.Signals(e.signum).name
            print(f"rrr-pin {args.command}: terminated ({name})", file=sys.stderr)
            return e.exit_code
        print(f"rrr-pin {args.command}: interrupted (SIGINT)", file=sys.stderr)
        return 130
    except BrokenPipeError as e:
        status = _interrupted_status(args.command)
        if status is not None:
            return status
        if _stdout_broken():  # the reader of our output left (``| head``): not an error
            _silence_stdout()
            return EXIT_BROKEN_PIPE
        if args.debug:
            traceback.print_exc()
        print(
            f"rrr-pin {args.command}: internal error: {type(e).__name__}: {e} "
            "(rerun with --debug for the traceback)",
            file=sys.stderr,
        )
        return 1
    except Exception as e:  # a bug, not bad input: still one line, the trace on request
        status = _interrupted_status(args.command)
        if status is not None:  # a signal surfaced as another exception
            return status
        if args.debug:
            traceback.print_exc()
        print(
            f"rrr-pin {args.command}: internal error: {type(e).__name__}: {e} "
            "(rerun with --debug for the traceback)",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
