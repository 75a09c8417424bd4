"""Throughput of ``rrr-pin study design`` on the paper's square.

What runs: the design grid ``--ms`` x ``--sdot-max`` x ``--sddot-max`` (default 10 x 10 x
10 = 1,000 designs: ms 0.3..3 kg, sdot_max 0.3..3 m/s, sddot_max 3..30 m/s^2, the paper's
square at 0.2 m/s, everything else the defaults), each design its global peak plan, its
per-step plan, the bare and the held robot (:func:`rrr_pin.studies.design_cases.evaluate`).

What is timed:

* ``per design``: :func:`~rrr_pin.studies.design_cases.evaluate` on --serial designs of the
  grid (spread over it) in this process, after one warm-up design (the compiled kernels
  loaded): the median, and the medians of its two plans' ``run()`` calls;
* ``study``: :func:`rrr_pin.studies.design.study_design` on a local cluster of --workers
  processes (:func:`rrr_pin.sweep.dask_client`), from the first chunk submitted to the
  last row in, into a fresh folder (nothing resumed), the set written after it; the
  cluster's start-up is timed on its own line (each worker's first design loads the
  kernels, which the study time includes);
* designs/s per worker: designs / study time / workers (on a machine shared with other
  programs the workers do not get a whole core each: the load average is printed).

Usage: ``python scripts/bench_design.py [--workers 2] [--serial 20] [--out DIR]`` (DIR:
keep the study's folder, e.g. for the README's figure).
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from rrr_pin.params import Config
from rrr_pin.studies.design import study_design, write_outputs
from rrr_pin.studies.design_cases import evaluate
from rrr_pin.studies.design_grid import check_design_counts, design_grid, grid_values, value_list
from rrr_pin.sweep import dask_client


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ms", default="0.3:3:0.3")
    ap.add_argument("--sdot-max", default="0.3:3:0.3")
    ap.add_argument("--sddot-max", default="3:30:3")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--serial", type=int, default=20, help="designs timed in this process")
    ap.add_argument("--out", type=Path, help="keep the study's folder here")
    args = ap.parse_args()
    base = Config()
    given = {
        "ms": value_list(args.ms),
        "sdot_max": value_list(args.sdot_max),
        "sddot_max": value_list(args.sddot_max),
    }
    values = grid_values(base, given)
    n = check_design_counts(values)
    designs = design_grid(values)
    bd = base.to_dict()
    print(f"{n} designs; load average {os.getloadavg()[0]:.2f}")

    evaluate(bd, designs[0], 3)  # warm-up: imports, compiled kernels
    pick = designs[:: max(1, len(designs) // max(1, args.serial))][: args.serial]
    times, glob, qp = [], [], []
    for d in pick:
        t0 = time.perf_counter()
        row = evaluate(bd, d, 3)
        times.append(time.perf_counter() - t0)
        glob.append(row["global_wall_s"])
        qp.append(row["perstep_wall_s"])
    print(
        f"per design (in this process, median of {len(pick)}): {statistics.median(times):.3f} s "
        f"(global run() {statistics.median(glob):.3f} s, per-step run() "
        f"{statistics.median(qp):.3f} s)"
    )

    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp) / "design"
        t0 = time.perf_counter()
        with dask_client(None, args.workers) as client:
            t1 = time.perf_counter()
            print(f"cluster of {args.workers} workers started in {t1 - t0:.1f} s")
            res = study_design(base, given, out, client=client)
            t2 = time.perf_counter()
        write_outputs(res, out)
        t3 = time.perf_counter()
    ok = sum(r["status"] == "ok" for r in res.rows)
    wall = t2 - t1
    print(
        f"study: {len(res.rows)} designs ({ok} ok, {res.ran} planned) in {wall:.1f} s on "
        f"{args.workers} workers = {len(res.rows) / wall:.2f} designs/s, "
        f"{len(res.rows) / wall / args.workers:.2f} designs/s per worker; files written in "
        f"{t3 - t2:.1f} s; load average {os.getloadavg()[0]:.2f}"
    )


if __name__ == "__main__":
    main()
