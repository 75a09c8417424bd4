"""The five-bar's default run per method, side by side in one process.

Runs the default five-bar (``[robot] kind = "five_bar"``, every other key at its
default: examples/five_bar.toml) with ``method = "qp"`` (the per-step closed form),
``method = "slsqp"`` (the paper's per-step method on the five-bar's full closed-loop
inverse dynamics) and ``method = "global"`` with ``objective = "peak"`` (and
``"tracking"``), and prints per method the median over --repeat runs (after one warm-up)
of ``wall_time_s`` (the trajectory computation, as the summary records it) and of the
whole ``run()`` call, with the run's peak max_i |tau_i| and its objective.

Goals (issue 33, on 2 cores): the per-step run within 20 ms, the global peak plan
within 0.2 s. The machine's load average is printed beside the figures: on a shared
machine they scale with it.

    nice -n 10 python scripts/bench_five_bar.py    # about 15 s here
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from typing import Dict, List

from rrr_pin.params import Config, config_from_dict
from rrr_pin.run import run

#: (name, [redundancy] keys) of the methods timed, in the printed order.
VARIANTS = (
    ("qp (closed form)", {"method": "qp"}),
    ("slsqp (paper)", {"method": "slsqp"}),
    ("global peak", {"method": "global", "objective": "peak"}),
    ("global tracking", {"method": "global", "objective": "tracking"}),
)


def measure(cfg: Config, repeat: int) -> Dict[str, float]:
    """Medians over ``repeat`` runs (after one warm-up run) of the summary's
    ``wall_time_s`` and of the whole call [s], with the last run's peak [N m],
    objective and rows."""
    run(cfg)
    walls: List[float] = []
    calls: List[float] = []
    summary = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        summary = run(cfg).summary
        calls.append(time.perf_counter() - t0)
        walls.append(summary["wall_time_s"])
    assert summary is not None
    return {
        "wall": statistics.median(walls),
        "call": statistics.median(calls),
        "peak": max(summary["peak_tau"]),
        "objective": summary["objective"],
        "steps": summary["steps"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repeat", type=int, default=9, help="runs per method (median)")
    parser.add_argument("--slsqp-repeat", type=int, default=3, help="runs of slsqp (median)")
    args = parser.parse_args()
    load_before = os.getloadavg()
    rows = []
    for name, red in VARIANTS:
        cfg = config_from_dict({"robot": {"kind": "five_bar"}, "redundancy": red})
        rep = args.slsqp_repeat if red["method"] == "slsqp" else args.repeat
        rows.append((name, measure(cfg, rep)))
    load_after = os.getloadavg()
    print(
        f"default five-bar run: {rows[0][1]['steps']} rows; median of {args.repeat} runs "
        f"({args.slsqp_repeat} for slsqp)"
    )
    print(
        f"load average (1, 5, 15 min): before {load_before[0]:.2f} {load_before[1]:.2f} "
        f"{load_before[2]:.2f}, after {load_after[0]:.2f} {load_after[1]:.2f} "
        f"{load_after[2]:.2f}"
    )
    print(
        f"{'method':<18s} {'wall_time_s [ms]':>17s} {'run() [ms]':>11s} "
        f"{'peak [N m]':>11s} {'objective':>14s}"
    )
    for name, m in rows:
        print(
            f"{name:<18s} {m['wall'] * 1e3:17.2f} {m['call'] * 1e3:11.2f} "
            f"{m['peak']:11.4f} {m['objective']:14.6g}"
        )
    print("goals (2 cores): qp run <= 20 ms, global peak <= 200 ms")


if __name__ == "__main__":
    main()
