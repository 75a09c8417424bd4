"""The ``rrr-pin`` argument parser: every command, its options and its handler."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import NoReturn

from .._version import __version__
from ..params import METHODS, OBJECTIVES, RETURN_RULES, TERMINALS
from .options import MAX_SUBSTEPS, bounded, bounded_list, path_type
from .replays import cmd_track, cmd_validate, cmd_viz
from .runs import cmd_run, cmd_torques
from .studies import cmd_study_design, cmd_study_torque_limit, cmd_study_tracking, cmd_sweep

__all__ = ["build_parser"]

#: Help of the run folder argument of validate, viz and track.
_RUN_DIR = "folder written by rrr-pin run (trajectory.csv, summary.json)"


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (status 2), as every other
    error: the usage of a command with many options would otherwise fill the screen
    above the one line that says what is wrong."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _study_options(q: argparse.ArgumentParser, command: str, func) -> None:
    """The options every study takes: where it runs (``--scheduler``, ``--workers``),
    what every run starts from (``--config``), ``--no-figure``; and its command."""
    q.add_argument(
        "--scheduler", metavar="ADDRESS", help="run on the sweep engine: a running Dask scheduler"
    )
    q.add_argument(
        "--workers",
        type=bounded(command, "--workers"),
        help="run on the sweep engine: a local Dask cluster of N processes "
        "(default: neither, the study runs in this process)",
    )
    q.add_argument(
        "--config",
        type=path_type,
        help="TOML configuration: the robot, path and settings every run starts from "
        "(default: the paper's; the study sets each run's speed and method)",
    )
    q.add_argument("--no-figure", action="store_true", help="skip the PNG")
    q.set_defaults(func=func)


def build_parser() -> argparse.ArgumentParser:
    """The ``rrr-pin`` argument parser."""
    parser = _Parser(
        prog="rrr-pin",
        description=(
            "Planar mechanisms with internal redundancy (Pinocchio): the 3-RRR (default),"
            " the five-bar or your own URDF, by [robot] kind."
        ),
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
    p.add_argument("motion", type=path_type, help="motion CSV")
    p.add_argument("--config", type=path_type, help="TOML configuration (robot table used)")
    p.add_argument("-o", "--output", type=path_type, required=True, help="output CSV")
    p.set_defaults(func=cmd_torques)

    p = sub.add_parser(
        "run",
        help="run the paper's experiment (or a configured one)",
        description="Plan the sliding masses along the trajectory and write "
        "trajectory.csv, summary.json and figures. With no "
        "arguments: the paper's experiment (lambda 0.5) into "
        "results/.",
    )
    p.add_argument("--config", type=path_type, help="TOML configuration")
    p.add_argument("--out", type=path_type, default=Path("results"), help="output folder")
    p.add_argument(
        "--motion",
        type=path_type,
        metavar="MOTION.csv",
        help="plan along this platform motion (columns t,x,y,phi [,xd..phidd] "
        "[,phase]) instead of the configured path; dt is the file's step "
        "unless the configuration gives trajectory.dt (then resampled)",
    )
    p.add_argument(
        "--lambda",
        dest="lam",
        type=bounded("run", "--lambda"),
        help="torque ratio target in [0, 1]",
    )
    p.add_argument("--sdot-max", type=bounded("run", "--sdot-max"), help="slider speed limit [m/s]")
    p.add_argument(
        "--stroke",
        type=bounded("run", "--stroke"),
        help="slider travel [m]: |s| <= stroke (default robot.l2, the whole track)",
    )
    p.add_argument(
        "--sddot-max", type=bounded("run", "--sddot-max"), help="slider acceleration limit [m/s^2]"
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
        "--force-weight", type=bounded("run", "--force-weight"), help="weight of slider forces"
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
        type=bounded("run", "--max-iterations"),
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
        "run_dir",
        type=path_type,
        help="folder written by rrr-pin run (trajectory.csv, summary.json)",
    )
    p.add_argument(
        "--config", type=path_type, help="TOML configuration (default: summary.json's parameters)"
    )
    p.add_argument(
        "--engine",
        choices=["both", "pinocchio", "mujoco"],
        default="both",
        help="engine(s) to run (default both; mujoco needs rrr-pin[validate])",
    )
    p.add_argument(
        "--substeps",
        type=bounded("validate", "--substeps"),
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
        "run_dir",
        type=path_type,
        help="folder written by rrr-pin run (trajectory.csv, summary.json)",
    )
    p.add_argument(
        "--html",
        type=path_type,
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
    p.add_argument("spec", type=path_type, help="sweep specification TOML")
    p.add_argument("--out", type=path_type, required=True, help="output folder")
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="address of a running Dask scheduler (default: a local cluster)",
    )
    p.add_argument(
        "--workers",
        type=bounded("sweep", "--workers"),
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

    from ..tracking import DEFAULT_BANDWIDTH_HZ, DEFAULT_DAMPING, DEFAULT_KD, DEFAULT_KP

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
        "run_dir",
        type=path_type,
        help="folder written by rrr-pin run (trajectory.csv, summary.json)",
    )
    p.add_argument(
        "--tau-max",
        type=bounded("track", "--tau-max"),
        required=True,
        metavar="T",
        help="base torque limit of every actuator [N m]",
    )
    p.add_argument(
        "--kp",
        type=bounded("track", "--kp"),
        default=DEFAULT_KP,
        help=f"proportional gain [1/s^2] (default {DEFAULT_KP:.1f}: "
        f"{DEFAULT_BANDWIDTH_HZ:g} Hz bandwidth squared)",
    )
    p.add_argument(
        "--kd",
        type=bounded("track", "--kd"),
        default=DEFAULT_KD,
        help=f"derivative gain [1/s] (default {DEFAULT_KD:.2f}: damping ratio {DEFAULT_DAMPING:g})",
    )
    p.add_argument(
        "--f-max",
        type=bounded("track", "--f-max"),
        metavar="F",
        help="slider force limit [N] (default: none)",
    )
    p.add_argument(
        "--substeps",
        type=bounded("track", "--substeps"),
        default=8,
        help=f"integration steps per dt (default 8, at most {MAX_SUBSTEPS})",
    )
    p.add_argument(
        "--config", type=path_type, help="TOML configuration (default: summary.json's parameters)"
    )
    p.add_argument("--no-figure", action="store_true", help="skip tracking.png")
    p.set_defaults(func=cmd_track)

    from ..studies import torque_limit as tls
    from ..studies import tracking as trs

    p = sub.add_parser(
        "study",
        help="studies: torque-limit, tracking, design",
        description="Studies over the cruise speed of the paper's square, the actuator "
        "rating and the sliders' design.",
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
        type=bounded_list("study torque-limit", "--speeds", tls.speed_grid, "speed grid"),
        default=tls.speed_grid(f"{lo},{hi},{st}"),
        metavar="MIN,MAX,STEP",
        help=f"speed grid [m/s] (default {lo},{hi},{st})",
    )
    q.add_argument(
        "--tau-max",
        type=bounded_list("study torque-limit", "--tau-max", tls.rating_list, "ratings"),
        default=tls.rating_list(",".join(f"{v:g}" for v in tls.DEFAULT_TAU_MAX)),
        metavar="LIST",
        help="actuator ratings [N m]: A,B,C or MIN:MAX:STEP (default 2:20:1)",
    )
    q.add_argument(
        "--refine",
        type=bounded("study torque-limit", "--refine"),
        default=tls.DEFAULT_REFINE,
        metavar="N",
        help=f"bisection steps per case and rating (default {tls.DEFAULT_REFINE}; 0: grid only)",
    )
    q.add_argument(
        "--out",
        type=path_type,
        default=Path("results/torque_limit_study"),
        metavar="DIR",
        help="output directory (default results/torque_limit_study)",
    )
    _study_options(q, "study torque-limit", cmd_study_torque_limit)

    lo, hi, st = trs.DEFAULT_SPEEDS
    q = studies.add_parser(
        "tracking",
        help="path error of the torque-limited robots against speed",
        description=trs.__doc__.split("\n\n")[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    q.add_argument(
        "--speeds",
        type=bounded_list("study tracking", "--speeds", tls.speed_grid, "speed grid"),
        default=tls.speed_grid(f"{lo},{hi},{st}"),
        metavar="MIN,MAX,STEP",
        help=f"speed grid [m/s] (default {lo},{hi},{st})",
    )
    q.add_argument(
        "--tau-max",
        type=bounded_list("study tracking", "--tau-max", tls.rating_list, "ratings"),
        default=list(trs.DEFAULT_TAU_MAX),
        metavar="LIST",
        help="actuator ratings [N m]: A,B,C or MIN:MAX:STEP (default "
        + ",".join(f"{v:g}" for v in trs.DEFAULT_TAU_MAX)
        + ")",
    )
    q.add_argument("--out", type=path_type, required=True, metavar="DIR", help="output directory")
    q.add_argument(
        "--kp",
        type=bounded("study tracking", "--kp"),
        default=DEFAULT_KP,
        help=f"proportional gain [1/s^2] (default {DEFAULT_KP:.1f})",
    )
    q.add_argument(
        "--kd",
        type=bounded("study tracking", "--kd"),
        default=DEFAULT_KD,
        help=f"derivative gain [1/s] (default {DEFAULT_KD:.2f})",
    )
    q.add_argument(
        "--f-max",
        type=bounded("study tracking", "--f-max"),
        metavar="F",
        help="slider force limit [N]",
    )
    q.add_argument(
        "--substeps",
        type=bounded("study tracking", "--substeps"),
        default=trs.DEFAULT_SUBSTEPS,
        help=f"integration steps per dt (default {trs.DEFAULT_SUBSTEPS})",
    )
    q.add_argument(
        "--threshold",
        type=bounded("study tracking", "--threshold"),
        default=trs.DEFAULT_THRESHOLD_M,
        metavar="M",
        help="path-error threshold of the speed limits [m] (default 1e-3)",
    )
    _study_options(q, "study tracking", cmd_study_tracking)
    _design_parser(studies)
    return parser


def _design_parser(studies) -> None:
    """``rrr-pin study design``'s options."""
    from ..studies import design as ds
    from ..studies import design_grid as dg

    q = studies.add_parser(
        "design",
        help="peak torque of slider designs over a grid (ms, limits, stroke, speed)",
        description=ds.__doc__.split("\n\n")[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    for axis in dg.AXES:
        flag = dg.AXIS_FLAGS[axis]
        q.add_argument(
            flag,
            type=bounded_list("study design", flag, dg.value_list, f"{axis} values"),
            metavar="LIST",
            help=f"{axis} values [{dg.AXIS_UNITS[axis]}]: A,B,C or MIN:MAX:STEP "
            f"(default: the configuration's {dg.AXIS_KEYS[axis]})",
        )
    q.add_argument(
        "--refine",
        type=bounded("study design", "--refine"),
        default=0,
        metavar="N",
        help="designs to add where the cut changes fastest between grid neighbours "
        f"(default 0, at most {dg.MAX_REFINE_DESIGNS:,})",
    )
    q.add_argument(
        "--target",
        type=bounded("study design", "--target"),
        metavar="PEAK",
        help="find the smallest slider spec whose global peak is <= PEAK [N m]",
    )
    q.add_argument(
        "--out",
        type=path_type,
        default=Path("results/design_study"),
        metavar="DIR",
        help="output directory (default results/design_study)",
    )
    _study_options(q, "study design", cmd_study_design)
