"""Time of the global method (whole-trajectory SCP) per objective and sparse QP solver.

Runs the paper's experiment with ``method = "global"`` for each objective and each
solver of ``--solvers`` (default piqp and clarabel; osqp and proxqp are accepted but need
minutes per subproblem at the accuracy the limits need), all in this process, and prints
the median over ``--repeat`` runs of the optimisation time, its QP share, the iterations
and the objective reached. Expected: every objective under 1 s with piqp, the same
objective (to ~1e-6 relative) from every solver.
"""

from __future__ import annotations

import argparse
import statistics
import sys

from rrr_pin.errors import RRRError
from rrr_pin.params import Config, RedundancyParams
from rrr_pin.redundancy.scp import OBJECTIVES
from rrr_pin.run import run


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=5, help="runs per case (median)")
    parser.add_argument("--solvers", default="piqp,clarabel",
                        help="comma-separated sparse QP solvers (default piqp,clarabel)")
    args = parser.parse_args()
    if args.repeat < 1:
        parser.error("--repeat must be >= 1")
    solvers = [s for s in args.solvers.split(",") if s]
    print(f"paper run, method global: median of {args.repeat} runs")
    print(f"{'objective':<10s} {'solver':<9s} {'optimise [s]':>12s} {'QP [s]':>8s} "
          f"{'iterations':>10s} {'objective':>14s} {'peak |tau| [N m]':>17s}")
    try:
        for objective in OBJECTIVES:
            for solver in solvers:
                cfg = Config(redundancy=RedundancyParams(method="global", objective=objective,
                                                         global_solver=solver))
                opt, qp, sm = [], [], None
                for _ in range(args.repeat):
                    sm = run(cfg).summary
                    opt.append(sm["optimise_time_s"])
                    qp.append(sm["global"]["qp_time_s"])
                print(f"{objective:<10s} {solver:<9s} {statistics.median(opt):12.3f} "
                      f"{statistics.median(qp):8.3f} {sm['iterations']:10d} "
                      f"{sm['objective']:14.6f} {max(sm['peak_tau']):17.4f}")
    except RRRError as e:
        print(f"error: {e}", file=sys.stderr)
        return e.exit_code
    return 0


if __name__ == "__main__":
    sys.exit(main())
