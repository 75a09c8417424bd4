"""The commands over many runs: ``rrr-pin sweep`` (a parameter grid on Dask) and
``rrr-pin study torque-limit`` / ``study tracking`` / ``study design``."""

from __future__ import annotations

import argparse

from ..errors import ConfigError
from .progress import progress_bar

__all__ = ["cmd_study_design", "cmd_study_torque_limit", "cmd_study_tracking", "cmd_sweep"]


def cmd_sweep(args: argparse.Namespace) -> int:
    """Design study: every case of a parameter grid on Dask; sweep.csv and heatmap.png."""
    from ..sweep import sweep

    heat = None if args.heatmap is None else args.heatmap.split(",")
    rep = sweep(
        args.spec,
        args.out,
        scheduler=args.scheduler,
        workers=args.workers,
        save_runs=args.save_runs,
        heatmap=heat,
        progress=lambda it, n: progress_bar(it, n, "sweep"),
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
        from ..errors import FailedCasesError

        raise FailedCasesError(
            f"{oc.failed} of {len(oc.rows)} cases failed (the status "
            f"column of {oc.csv_path} says why)",
            oc.failed,
            len(oc.rows),
        )
    return 0


def cmd_study_torque_limit(args: argparse.Namespace) -> int:
    """Largest cruise speed per actuator rating (bare, per-step, global peak)."""
    from ..studies.torque_limit import check_counts, run_command

    def progress(it, n, desc):
        return progress_bar(it, n, desc, "run" if desc == "bisection" else "speed")

    check_counts(args.speeds, args.tau_max, args.refine)  # before an engine starts
    _check_out(args.out)
    base = _study_config(args, "rrr-pin study torque-limit")
    with _study_engine(args) as client:
        run_command(
            args.speeds,
            args.tau_max,
            args.refine,
            args.out,
            figure=not args.no_figure,
            base=base,
            progress=progress,
            client=client,
            config_path=args.config,
        )
    return 0


def cmd_study_tracking(args: argparse.Namespace) -> int:
    """Path error of the torque-limited robots against speed (bare, per-step, global)."""
    from ..studies.tracking import check_counts, run_command
    from ..tracking import TrackingParams

    # flags checked before an engine starts
    TrackingParams(tau_max=1.0, kp=args.kp, kd=args.kd, f_max=args.f_max, substeps=args.substeps)
    check_counts(args.speeds, args.tau_max)
    _check_out(args.out)
    base = _study_config(args, "rrr-pin study tracking", replay=True)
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
            base=base,
            client=client,
            config_path=args.config,
            progress=lambda it, n, desc: progress_bar(it, n, desc, "speed"),
        )
    return 0


def cmd_study_design(args: argparse.Namespace) -> int:
    """Peak torque of slider designs (bare, held, per-step, global peak) over a grid."""
    from ..params import load_config
    from ..studies.design import COMMAND, run_command
    from ..studies.design_grid import AXES, AXIS_FLAGS, check_design_config

    given = {a: getattr(args, AXIS_FLAGS[a].lstrip("-").replace("-", "_")) for a in AXES}
    _check_out(args.out)
    base = load_config(args.config)
    # the design study's own check (any robot with the global method; --ms only for a
    # robot with a sliding mass robot.ms)
    check_design_config(base, COMMAND, given)
    with _study_engine(args) as client:
        run_command(
            base,
            given,
            args.out,
            refine=args.refine,
            target=args.target,
            figure=not args.no_figure,
            client=client,
            progress=lambda it, n, desc: progress_bar(it, n, desc, "design"),
            config_path=args.config,
        )
    return 0


def _study_config(args: argparse.Namespace, what: str, replay: bool = False):
    """The configuration every run of a study starts from: ``--config``'s, or the
    defaults. A study runs any robot that has what it needs: the torque-limit study its
    runs (``qp`` and ``global``), the tracking study (``replay``) also the replay trees
    of the robot and of its baseline; a robot without them is refused (exit 2, naming
    robot.kind) before anything runs."""
    from ..errors import MechanismError
    from ..params import load_config

    base = load_config(args.config)
    if replay:
        robot = base.mechanism
        try:
            robot.replay_tree()
            robot.baseline_replay_tree(base.redundancy.baseline)
        except MechanismError as e:
            raise ConfigError(f"{what} needs the robot's replay tree: {e}", key="robot.kind") from e
    return base


def _check_out(out) -> None:
    """Refuse the output folder the study's writer would refuse, before minutes of runs."""
    from ..results import check_output_folder
    from ..studies import STUDY_CWD_HINT

    check_output_folder(out, cwd_hint=STUDY_CWD_HINT)


def _study_engine(args: argparse.Namespace):
    """The sweep engine's Dask client when --scheduler or --workers is given, else a
    context giving None (the study runs in this process)."""
    import contextlib

    if args.scheduler is None and args.workers is None:
        return contextlib.nullcontext(None)
    from ..sweep import dask_client

    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"must be >= 1, got {args.workers}", key="--workers")
    return dask_client(args.scheduler, args.workers)
