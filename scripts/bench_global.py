"""Time of the global method (whole-trajectory SCP) per objective, solver and path length.

Runs ``method = "global"`` for each objective and each solver of ``--solvers`` (default
riccati, the method's default, piqp and clarabel) on the paths of ``--paths`` (default:
the paper run, 679 rows; the same square on a 0.0025 s grid, 1,356 rows; and unless
``--quick``, the two long slow paths of speed 0.015 and 0.01 m/s with 1 s ramps, 8,696
and 12,943 rows), all in this process.
Prints the median over ``--repeat`` runs of the optimisation time (effort polynomials
and SCP iterations; the path's kinematics and baseline excluded) and its QP share, the
iterations, the objective and whether it converged, the relative objective gap between
the solvers, the growth ratio time(1,356 rows) / time(679 rows) per objective, and the
load average. The cases run round-robin, one run of each per round after an untimed
warm-up round (numba's cache loaded, first calls), so that the shared
machine's drifting load falls alike on all of them (the growth ratios compare runs taken
side by side); still, compare figures of one run.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from typing import Dict, List, Tuple

from rrr_pin.dynamics import RRRDynamics
from rrr_pin.errors import RRRError
from rrr_pin.params import Config, RedundancyParams, TrajectoryParams
from rrr_pin.redundancy import scp

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from compare_ipopt import for_objective, motion_of  # noqa: E402

#: name -> [trajectory] overrides.
PATHS = {
    "paper": {},
    "paper-dt0.0025": {"dt": 0.0025},
    "slow-0.015": {"speed": 0.015, "ramp_time": 1.0},
    "slow-0.01": {"speed": 0.01, "ramp_time": 1.0},
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=5, help="runs per case (median)")
    parser.add_argument(
        "--solvers",
        default="riccati,piqp,clarabel",
        help="comma-separated subproblem solvers (default riccati,piqp,clarabel)",
    )
    parser.add_argument(
        "--objectives",
        default=",".join(scp.OBJECTIVES),
        help="comma-separated objectives (default all)",
    )
    parser.add_argument(
        "--paths", default=None, help=f"comma-separated paths among {', '.join(PATHS)}"
    )
    parser.add_argument("--quick", action="store_true", help="the two short paths only")
    args = parser.parse_args()
    if args.repeat < 1:
        parser.error("--repeat must be >= 1")
    solvers = [s for s in args.solvers.split(",") if s]
    objectives = [s for s in args.objectives.split(",") if s]
    paths = args.paths.split(",") if args.paths else list(PATHS)[:2] if args.quick else list(PATHS)
    for p in paths:
        if p not in PATHS:
            parser.error(f"unknown path {p!r}")
    print(
        f"method global, median of {args.repeat} runs; load average at start "
        f"{os.getloadavg()[0]:.2f}"
    )
    print(
        f"{'path':<15s} {'rows':>6s} {'objective':<9s} {'solver':<9s} {'optimise [s]':>12s} "
        f"{'QP [s]':>8s} {'iterations':>10s} {'objective value':>16s}  converged"
    )
    times: Dict[Tuple[str, str, str], float] = {}
    try:
        dyn = RRRDynamics()
        # every case built first, then run round-robin (one run of each case per round),
        # so the machine's load drifts alike over all of them and the growth ratios
        # compare runs taken side by side
        cases = []
        for path in paths:
            cfg0 = Config(trajectory=TrajectoryParams(**PATHS[path]))
            motion = motion_of(cfg0)
            for objective in objectives:
                for solver in solvers:
                    cfg = Config(
                        trajectory=cfg0.trajectory,
                        redundancy=RedundancyParams(
                            method="global", objective=objective, global_solver=solver
                        ),
                    )
                    settings = scp.GlobalSettings.from_config(cfg)
                    mo = for_objective(motion, cfg, objective)
                    cases.append((path, motion.pose.shape[0], objective, solver, mo, settings))
        opt: Dict[Tuple[str, str, str], List[float]] = {(c[0], c[2], c[3]): [] for c in cases}
        qp: Dict[Tuple[str, str, str], List[float]] = {key: [] for key in opt}
        result: Dict[Tuple[str, str, str], scp.GlobalResult] = {}
        for round_ in range(args.repeat + 1):
            for path, _n, objective, solver, mo, settings in cases:
                t0 = time.perf_counter()
                res = scp.optimise(dyn, mo, settings)
                if round_ == 0:
                    continue  # (the warm-up round: compiled kernels loaded, first calls)
                key = (path, objective, solver)
                opt[key].append(time.perf_counter() - t0)
                qp[key].append(sum(it.qp_time_s for it in res.iterations))
                result[key] = res
        for path, n, objective, solver, _mo, _settings in cases:
            key = (path, objective, solver)
            res = result[key]
            times[key] = statistics.median(opt[key])
            print(
                f"{path:<15s} {n:6d} {objective:<9s} {solver:<9s} "
                f"{statistics.median(opt[key]):12.3f} {statistics.median(qp[key]):8.3f} "
                f"{len(res.iterations):10d} {res.objective:16.10g}  "
                f"{res.converged}{'' if res.converged else ' (' + res.reason + ')'}"
                f"{'  WORSE THAN HELD MASSES' if res.worse_than_held else ''}",
                flush=True,
            )
            if solver == solvers[-1] and len(solvers) > 1:
                values = [result[(path, objective, s_)].objective for s_ in solvers]
                gap = max(abs(v - values[0]) / abs(values[0]) for v in values)
                print(f"{'':<15s} {'':>6s} {objective:<9s} solvers agree to {gap:.1e} (relative)")
        if "paper" in paths and "paper-dt0.0025" in paths:
            for objective in objectives:
                for solver in solvers:
                    a = times[("paper", objective, solver)]
                    b = times[("paper-dt0.0025", objective, solver)]
                    print(
                        f"growth {objective:<9s} {solver:<9s} time(1356 rows) / "
                        f"time(679 rows) = {b / a:.2f}"
                    )
    except RRRError as e:
        print(f"error: {e}", file=sys.stderr)
        return e.exit_code
    print(f"load average at end {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
