"""Whole-run time of the per-step QP and of the paper's SLSQP, in the same process.

Runs the paper's experiment (lambda 0.5 unless --lambda) with ``method = "qp"`` and
``method = "slsqp"``, prints the median wall time of the trajectory loop over --repeat
runs, microseconds per step (all steps, and the optimised steps alone: the return and
hold rows cost the same for both methods), each method's summed step objective (the paper's eq. 21
over the optimised steps: lower is better) and the speed-up. Goal: qp >= 50 x faster at
no worse objective.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics

from rrr_pin.params import Config
from rrr_pin.run import run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=5, help="runs per method (median)")
    parser.add_argument("--lambda", dest="lam", type=float, default=0.5)
    parser.add_argument("--solver", default="daqp", help="QP solver for method qp")
    args = parser.parse_args()
    base = Config()
    rows = []
    for method in ("qp", "slsqp"):
        red = dataclasses.replace(base.redundancy, method=method, lambda_=args.lam,
                                  solver=args.solver)
        cfg = dataclasses.replace(base, redundancy=red)
        times, opt_times, summary = [], [], None
        for _ in range(args.repeat):
            summary = run(cfg).summary
            times.append(summary["wall_time_s"])
            opt_times.append(summary["optimise_time_s"])
        med, med_opt = statistics.median(times), statistics.median(opt_times)
        n_opt = summary["optimised_phases"]["steps"]
        rows.append((method, med, med / summary["steps"] * 1e6, med_opt / n_opt * 1e6,
                     summary["objective"]))
    print(f"paper run, lambda {args.lam:g}: median of {args.repeat} runs "
          f"({summary['steps']} steps, {n_opt} optimised)")
    print(f"{'method':<8s} {'run [s]':>9s} {'us/step':>9s} {'us/optimised step':>18s} "
          f"{'objective [(N m)^2]':>20s}")
    for method, med, us, us_opt, obj in rows:
        print(f"{method:<8s} {med:9.4f} {us:9.1f} {us_opt:18.1f} {obj:20.6f}")
    (_, tq, _, oq_t, oq), (_, ts, _, os_t, os_) = rows
    print(f"speed-up qp vs slsqp: whole run {ts / tq:.1f} x, optimised steps "
          f"{os_t / oq_t:.1f} x (goal >= 50 x); objective qp / slsqp: {oq / os_:.4f} "
          "(goal <= 1)")


if __name__ == "__main__":
    main()
