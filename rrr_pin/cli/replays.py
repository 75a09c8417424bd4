"""The commands on a run folder: ``rrr-pin validate`` (replay in Pinocchio and MuJoCo),
``rrr-pin viz`` (meshcat) and ``rrr-pin track`` (torque-limited tracking)."""

from __future__ import annotations

import argparse

__all__ = ["cmd_track", "cmd_validate", "cmd_viz"]


def cmd_validate(args: argparse.Namespace) -> int:
    """Replay a run folder in Pinocchio and MuJoCo; validation.json; status 9 on failure."""
    from ..provenance import read_run
    from ..validation import format_table, raise_if_failed, validate_run, write_report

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
    from ..visualization import serve, write_static_html

    markers = not args.no_markers
    if args.html is not None:
        path = write_static_html(args.run_dir, args.html, torque_markers=markers)
        print(f"wrote {path} (self-contained page, plays offline)")
        return 0
    serve(args.run_dir, open_browser=args.open, torque_markers=markers)
    return 0


def cmd_track(args: argparse.Namespace) -> int:
    """Torque-limited tracking of a run folder: tracking.json, tracking.csv, tracking.png."""
    from ..tracking import TrackingParams, track_run, tracking_target, write_tracking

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
