"""The generic URDF route against the 3-RRR's fast path on the paper's path (medians).

Times, on the paper's path (``TrajectoryParams()``, 679 rows at 0.005 s), each step of
the generic 3-RRR (:class:`rrr_pin.robots.urdf.UrdfMechanism` on the shipped
rrr_paper.urdf, written from ``urdf_string()``) and of :class:`~rrr_pin.robots.three_rrr.ThreeRRR`:

* ``build``: constructing the mechanism (loading and checking the file, assembling home,
  the diagonal check); the fast path has none;
* ``rows``: ``robot.rows`` (inverse kinematics, baseline, effort coefficients), and its
  two parts for the generic route, ``inverse kinematics`` and ``identification``;
* ``plan_task``: the whole per-step plan (closed form), rows included;
* ``run qp`` and ``run global peak``: ``rrr_pin.run.run`` of examples/generic_3rrr.toml
  (its own URDF, the package's models/urdf/rrr_paper.urdf) against ``run`` of the
  default configuration (the fast path), per-step (``qp``, closed form) and global
  (``redundancy.method = "global"``, ``objective = "peak"``): the whole run without
  figures, the mechanism built from the configuration included.

Every step runs once untimed first (imports, first calls), then ``--repeat`` times; the
median and the spread (lowest, highest) are printed with the load average before and
after, and the largest relative difference of the two plans' efforts (a check that both
computed the same thing). The issue's targets: the generic 3-RRR's per-step run within
0.5 s and its global peak within 2 s on the 2-core machine.

Usage: ``python scripts/bench_urdf.py [--repeat N]`` (N >= 1, default 7). Exit status 0,
or 2 on a usage error.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable, List


def _times(fn: Callable[[], object], repeat: int) -> List[float]:
    fn()
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7, help="timed runs per step (default 7)")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be at least 1")

    import dataclasses

    import numpy as np

    from rrr_pin.params import Config, TrajectoryParams, load_config
    from rrr_pin.redundancy.task_plan import TaskMotion, plan_task
    from rrr_pin.robots.three_rrr import ThreeRRR
    from rrr_pin.robots.three_rrr import kinematics as rrr_kinematics
    from rrr_pin.robots.three_rrr.model import urdf_string
    from rrr_pin.robots.urdf import UrdfMechanism, UrdfParams
    from rrr_pin.robots.urdf.efforts import identify
    from rrr_pin.robots.urdf.kinematics import inverse_kinematics
    from rrr_pin.run import run
    from rrr_pin.trajectory import from_params

    smp = from_params(TrajectoryParams()).sample_grid()
    motion = TaskMotion(smp.t, smp.pose, smp.twist, smp.acc, np.asarray(smp.phase))
    fast = ThreeRRR()
    kin = rrr_kinematics.inverse_kinematics(fast.params, smp.pose[0])
    home: dict = {"platform_joint": [float(x) for x in smp.pose[0]]}
    for i in range(3):
        home[f"leg{i + 1}_theta"] = float(kin.theta[i])
        home[f"leg{i + 1}_elbow"] = float(kin.beta[i] - kin.theta[i])
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "rrr_paper.urdf"
        path.write_text(urdf_string(), encoding="utf-8")
        params = UrdfParams(
            urdf=path,
            actuated=("leg1_theta", "leg2_theta", "leg3_theta"),
            internal=("leg1_slider", "leg2_slider", "leg3_slider"),
            task_frame="platform",
            task=("x", "y", "phi"),
            home=home,
        )
        generic = UrdfMechanism(params)
        config = Config()
        load0 = os.getloadavg()
        k = inverse_kinematics(generic.model, smp.t, smp.pose, smp.twist, smp.acc)
        steps = [
            ("generic build", lambda: UrdfMechanism(params)),
            (
                "generic inverse kinematics",
                lambda: inverse_kinematics(generic.model, smp.t, smp.pose, smp.twist, smp.acc),
            ),
            ("generic identification", lambda: identify(generic.model, k, smp.t)),
            ("generic rows", lambda: generic.rows(smp.t, smp.pose, smp.twist, smp.acc)),
            ("fast rows", lambda: fast.rows(smp.t, smp.pose, smp.twist, smp.acc)),
            ("generic plan_task", lambda: plan_task(generic, motion, config)),
            ("fast plan_task", lambda: plan_task(fast, motion, config)),
        ]
        example = Path(__file__).resolve().parent.parent / "examples" / "generic_3rrr.toml"
        peak = dict(method="global", objective="peak")
        fast_peak = dataclasses.replace(
            config, redundancy=dataclasses.replace(config.redundancy, **peak)
        )

        def generic_run(**changes):
            cfg = load_config(example)  # the mechanism built from the file each time
            if changes:
                cfg = dataclasses.replace(
                    cfg, redundancy=dataclasses.replace(cfg.redundancy, **changes)
                )
            return run(cfg)

        steps += [
            ("generic run qp", generic_run),
            ("fast run qp", lambda: run(config)),
            ("generic run global peak", lambda: generic_run(**peak)),
            ("fast run global peak", lambda: run(fast_peak)),
        ]
        print(f"paper path: {len(smp.t)} rows; {args.repeat} timed runs per step")
        print(f"{'step':<28} {'median [s]':>11} {'lowest':>9} {'highest':>9}")
        for name, fn in steps:
            t = _times(fn, args.repeat)
            print(f"{name:<28} {statistics.median(t):>11.4f} {min(t):>9.4f} {max(t):>9.4f}")
        a, b = plan_task(generic, motion, config), plan_task(fast, motion, config)
        diff = max(
            float(np.max(np.abs(x - y)) / np.max(np.abs(y)))
            for x, y in ((a.tau, b.tau), (a.f, b.f))
        )
        print(f"plans' efforts, largest relative difference: {diff:.2e}")
        load1 = os.getloadavg()
        print(f"load average: {load0[0]:.2f} before, {load1[0]:.2f} after ({os.cpu_count()} cpus)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
