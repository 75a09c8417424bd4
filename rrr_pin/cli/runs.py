"""The commands that compute: ``rrr-pin torques`` (inverse dynamics of a motion CSV) and
``rrr-pin run`` (a plan along the trajectory, written as a run folder)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import List, Tuple, Union

from ..errors import ConfigError, InputFileError, KinematicsError, format_value
from .progress import progress_bar

__all__ = ["cmd_run", "cmd_torques"]


def _state_rows(robot, motion, path):
    """The mechanism's rows of the motion's states (each alone: torques' rows need not
    follow each other), an unreachable or singular row refused naming it."""
    import numpy as np

    # the row indices stand for the times, so the error's time names its row
    index = np.arange(len(motion.rows), dtype=float)
    try:
        return robot.state_rows(index, motion.pose, motion.twist, motion.acc)
    except KinematicsError as e:
        if e.time is None:
            raise InputFileError("the motion is unreachable or singular", path=str(path)) from e
        # the message of the state alone (leg, pose), as the scalar inverse kinematics has it
        alone = type(e)(e._message, leg=e.leg, pose=e.pose)
        raise InputFileError(str(alone), path=str(path), row=int(e.time) + 1) from e


def cmd_torques(args: argparse.Namespace) -> int:
    """Inverse dynamics of a user-given motion CSV: OUT.csv and its record
    OUT.csv.inputs.json, written as one locked set (:func:`rrr_pin.results.write_file_set`).

    The configuration's robot says which columns the file has
    (:func:`rrr_pin.run_folder.motion_columns`) and which it gets
    (:func:`rrr_pin.run_folder.torque_columns`); the rows are computed with the
    mechanism's own arithmetic, the run's (:meth:`~rrr_pin.mechanism.Mechanism.state_rows`
    and :meth:`~rrr_pin.mechanism.Mechanism.efforts`), so a run's trajectory.csv comes
    back to the last bit."""
    import numpy as np

    from ..params import load_config
    from ..provenance import (
        check_read_unchanged,
        file_sha256,
        torques_record,
        torques_record_path,
    )
    from ..results import output_target, write_file_set
    from ..run_folder import (
        check_motion_result,
        csv_text,
        read_motion_csv,
        summary_json_text,
        torque_columns,
    )

    inputs = [args.motion] + ([args.config] if args.config is not None else [])
    record_path = torques_record_path(args.output)
    output_target(args.output, inputs=inputs)  # refuse before the work, again when writing
    output_target(record_path, inputs=inputs)
    # the inputs by content: read before and after they are parsed, so the record names
    # the bytes the rows were computed from
    digests = {str(p): file_sha256(p) for p in inputs}
    cfg = load_config(args.config)
    robot = cfg.mechanism
    motion = read_motion_csv(args.motion, track=robot.stroke, robot=robot)
    check_read_unchanged(digests)
    computed = torque_columns(robot)
    # Columns the command computes replace input columns of the same name (a run's own
    # trajectory.csv has them), so the output never repeats a name and reads back as input.
    header = list(motion.header) + [c for c in computed if c not in motion.header]
    at = [header.index(c) for c in computed]
    joint_names = robot.joint_column_names()
    # All rows at once, with the run's own arithmetic (the mechanism's rows and efforts),
    # so a run's trajectory.csv comes back to the last bit.
    # Overflowing rows give inf or NaN, refused below naming the cell.
    with np.errstate(over="ignore", invalid="ignore"):
        rows = _state_rows(robot, motion, args.motion)
        tau, f = robot.efforts(rows, motion.s, motion.sd, motion.sdd)
    joints = robot.joint_columns(rows, motion.s)
    out_rows = []
    n = len(motion.rows)
    for k in range(n):
        values = [float(joints[c][k]) for c in joint_names] + [float(v) for v in (*tau[k], *f[k])]
        check_motion_result(motion, k, dict(zip(computed, values, strict=True)), path=args.motion)
        row: List[Union[str, float]] = [*motion.rows[k], *[""] * (len(header) - len(motion.header))]
        for j, v in zip(at, values, strict=True):
            row[j] = v
        out_rows.append(row)
    text = csv_text(header, out_rows)
    record = torques_record(args.motion, args.config, digests, cfg, args.output, text)
    # one set, locked and renamed with signals held back; the table first, then its
    # record (which names the table's digest), so after a SIGKILL between the two renames
    # the earlier record beside the new table tells by that digest
    write_file_set([(args.output, text), (record_path, summary_json_text(record))], inputs=inputs)
    print(f"wrote {args.output} ({n} rows) and {record_path}")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    """The paper's experiment (or the configured one): trajectory.csv, summary.json, figures."""
    import dataclasses

    from ..params import load_config
    from ..results import write_run
    from ..run import run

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
    from ..redundancy.planners import PLANNERS, get_planner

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
        progress=lambda it, n: progress_bar(it, n, desc, unit),
        setup_progress=lambda it, n: progress_bar(it, n, setup, "kernel", delay=1.0),
    )

    figures = None
    if not args.no_figures:
        from ..figures import write_figures

        method = planner.title(cfg)

        def figures(folder: Path):
            return write_figures(
                result.columns, folder, baseline=red.baseline, lam=red.lambda_, method=method
            )

    order = list(cfg.mechanism.result_columns())  # the 3-RRR's: CSV_COLUMNS
    written = write_run(args.out, result.columns, result.summary, order, figures)
    sm = result.report
    print(f"wrote {len(written)} files to {args.out}/ ({sm.steps} steps, {sm.wall_time_s:.3f} s)")
    print("actuator   peak|tau|  peak|taubar|   rms|tau|  rms|taubar|  [N m]")
    for i in range(len(sm.peak_tau)):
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
    from ..redundancy.planners import PLANNERS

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
    ("stroke", "stroke"),
)


def _replace_redundancy(red, overrides):
    import dataclasses

    try:
        return dataclasses.replace(red, **overrides)
    except ConfigError as e:
        flag = "--" + (e.key or "").split(".")[-1].replace("_", "-")
        raise ConfigError(str(e).split(": ", 1)[-1], key=f"{e.key} ({flag})") from None
