"""Two source trees of rrr_pin timed side by side in one run, and their outputs compared.

A refactor keeps outputs and speed; this script shows both in one run. Each tree
(``--before``, and ``--after``, by default the repository holding this script) is used
by a child Python (this interpreter, ``sys.executable``) started in the tree with
``PYTHONPATH=<tree>``, so that ``import rrr_pin`` gives that tree's package (the child
checks ``rrr_pin.__file__`` and refuses a package from anywhere else). The children run
in rounds that alternate, before then after (ABAB...), so that the shared machine's
drifting load falls alike on both trees. Each child runs every case once untimed (numba's
compiled kernels loaded, first calls), then ``--repeat`` timed runs of each case in turn;
the timings are the summary's own (``wall_time_s``, ``optimise_time_s``), so imports and
the kernels' loading are outside them, and the CPU time of the process over the whole
``run()`` call (``run CPU [ms]``, ``time.process_time``: every thread's), which on a
machine shared with other jobs moves far less from round to round than the wall times.

Cases (those of scripts/bench_run.py and scripts/bench_global.py):

* ``qp paper``: the per-step closed form on the paper's run (lambda 0.5): microseconds
  per optimised step (``optimise_time_s`` / ``optimised_phases.steps``) and the run's
  ``wall_time_s``;
* ``global peak paper``, ``global tracking paper``: the global method (riccati) on the
  paper's path: the plan's ``optimise_time_s`` and the run's ``wall_time_s``;
* ``global peak dt0.0025`` (not with ``--quick``): the same square on a 0.0025 s grid
  (1,356 rows), bench_global's longer path that still plans in well under a second.

Printed: per case and quantity the median of every sample of each tree (``--repeat`` x
``--rounds`` samples), the ratio after / before and the lowest and highest ratio of one
round's medians (how far the ratio moves from round to round: the noise), the number of
samples, and the load average at the start and the end. Then the outputs: each case's
rows, optimised rows, iterations and objective, which are deterministic and must be
identical in every sample of both trees (``outputs: identical``; else each difference).

Exit status: 0 when the outputs are identical; 1 when they differ or a child failed
(its message printed); 2 on a usage error (a ``--before``/``--after`` that is not a
directory or holds no rrr_pin package, ``--repeat``/``--rounds`` below 1), with a
one-line message naming the option and the path.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

HERE = Path(__file__).resolve().parent

#: case name -> (method, objective (None: the configuration's default), [trajectory]
#: overrides).
CASES: Dict[str, Tuple[str, Optional[str], Dict[str, float]]] = {
    "qp paper": ("qp", None, {}),
    "global peak paper": ("global", "peak", {}),
    "global tracking paper": ("global", "tracking", {}),
    "global peak dt0.0025": ("global", "peak", {"dt": 0.0025}),
}
#: The cases that --quick leaves out.
LONG_CASES = ("global peak dt0.0025",)

#: The outputs compared between the trees: the summary's steps, optimised_phases.steps,
#: iterations (None for the per-step method) and objective.
OUTPUT_KEYS = ("steps", "optimised steps", "iterations", "objective")

#: Exit statuses (the project's: rrr_pin/cli.py's table; this script imports no package).
EXIT_DIFFER, EXIT_USAGE = 1, 2

#: What the child runs: this script's :func:`child`, the package from PYTHONPATH.
_BOOT = (
    "import sys; sys.path.insert(0, sys.argv[1]); import bench_compare; "
    "sys.exit(bench_compare.child(sys.argv[2:]))"
)


# ------------------------------------------------------------------------------ the child


def _measure(summary: Dict[str, Any]) -> Tuple[Dict[str, float], Dict[str, Any]]:
    """One run's timings and outputs from its summary.

    Returns:
        ``({quantity: value}, {output key: value})``: the timings in the table's units
        (microseconds per optimised step, milliseconds), the outputs as the summary has
        them (floats exact: JSON writes their repr).
    """
    n_opt = summary["optimised_phases"]["steps"]
    if summary["method"] == "global":
        times = {"optimise [ms]": summary["optimise_time_s"] * 1e3}
    else:
        times = {"us/optimised step": summary["optimise_time_s"] / n_opt * 1e6}
    times["run [ms]"] = summary["wall_time_s"] * 1e3
    outputs = {
        "steps": summary["steps"],
        "optimised steps": n_opt,
        "iterations": summary.get("iterations"),
        "objective": summary["objective"],
    }
    return times, outputs


def child(argv: Sequence[str]) -> int:
    """Time the cases with the rrr_pin of one tree; prints one JSON line.

    Args:
        argv: ``[tree, repeat, case, ...]``: the tree whose package must be imported,
            the timed runs per case, the case names (keys of :data:`CASES`).

    Returns:
        0, or 2 when ``import rrr_pin`` did not give the tree's package (the JSON line
        then holds ``error``).
    """
    tree, repeat, names = Path(argv[0]).resolve(), int(argv[1]), list(argv[2:])
    import dataclasses

    import rrr_pin

    where = Path(rrr_pin.__file__).resolve()
    if tree not in where.parents:
        print(json.dumps({"error": f"import rrr_pin gave {where}, not a package under {tree}"}))
        return EXIT_USAGE
    from rrr_pin.params import Config
    from rrr_pin.run import run

    base = Config()
    configs = {}
    for name in names:
        method, objective, trajectory = CASES[name]
        red = dataclasses.replace(base.redundancy, method=method)
        if objective is not None:
            red = dataclasses.replace(red, objective=objective)
        traj = dataclasses.replace(base.trajectory, **trajectory)
        configs[name] = dataclasses.replace(base, redundancy=red, trajectory=traj)
    for cfg in configs.values():
        run(cfg)  # the warm-up: compiled kernels loaded, first calls (untimed)
    samples: Dict[str, Dict[str, List[float]]] = {name: {} for name in names}
    outputs: Dict[str, List[Dict[str, Any]]] = {name: [] for name in names}
    for _ in range(repeat):
        # one run of each case in turn, so that a load change falls on all of them
        for name, cfg in configs.items():
            cpu = time.process_time()
            result = run(cfg)
            cpu = time.process_time() - cpu
            times, out = _measure(result.summary)
            # the process's CPU time (every thread's) of the whole call: unlike the wall
            # times it leaves out the time the shared machine gives other jobs
            times["run CPU [ms]"] = cpu * 1e3
            for quantity, value in times.items():
                samples[name].setdefault(quantity, []).append(value)
            outputs[name].append(out)
    print(json.dumps({"rrr_pin": str(where), "samples": samples, "outputs": outputs}))
    return 0


# ----------------------------------------------------------------------------- the parent


class UsageError(Exception):
    """A bad option (exit status 2): the message names the option and the path."""


def check_tree(option: str, path: str) -> Path:
    """The tree of ``--before``/``--after``, resolved.

    Raises:
        UsageError: Not a directory, or no ``rrr_pin/__init__.py`` in it.
    """
    tree = Path(path).expanduser()
    if not tree.is_dir():
        what = "does not exist" if not tree.exists() else "is not a directory"
        raise UsageError(f"{option} {path}: {what}")
    if not (tree / "rrr_pin" / "__init__.py").is_file():
        raise UsageError(
            f"{option} {path}: no rrr_pin package in it (no rrr_pin/__init__.py); "
            "give the root of an rrr_pin checkout"
        )
    return tree.resolve()


def run_child(label: str, tree: Path, repeat: int, names: List[str], timeout_s: float) -> Dict:
    """One child's results (the parsed JSON line).

    Raises:
        RuntimeError: The child failed, timed out or refused the package it imported;
            the message names the tree.
    """
    env = dict(os.environ)
    inherited = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    env["PYTHONPATH"] = os.pathsep.join([str(tree), *inherited])
    argv = [sys.executable, "-c", _BOOT, str(HERE), str(tree), str(repeat), *names]
    try:
        # cwd: the tree, so that the '' of ``python -c`` finds no other rrr_pin first
        r = subprocess.run(
            argv, cwd=tree, env=env, capture_output=True, text=True, timeout=timeout_s
        )
    except subprocess.TimeoutExpired as e:
        raise RuntimeError(f"{label} {tree}: the child took over {timeout_s:g} s") from e
    lines = r.stdout.strip().splitlines()
    try:
        result = json.loads(lines[-1]) if lines else None
    except json.JSONDecodeError:
        result = None
    if isinstance(result, dict) and "error" in result:
        raise RuntimeError(f"{label} {tree}: {result['error']}")
    if r.returncode != 0 or not isinstance(result, dict):
        tail = (r.stderr.strip().splitlines() or ["(no message)"])[-1]
        raise RuntimeError(f"{label} {tree}: the child failed (exit {r.returncode}): {tail}")
    return result


def _range(values: List[float]) -> str:
    return f"{min(values):.3f}-{max(values):.3f}"


def report(
    names: List[str], rounds: List[Dict[str, Dict]], repeat: int
) -> Tuple[List[str], List[str]]:
    """The table's lines and the outputs' differences (empty: identical).

    Args:
        names: The cases.
        rounds: Per round ``{"before": result, "after": result}`` (:func:`child`'s JSON).
        repeat: Timed runs per case and child.
    """
    lines = [
        f"{'case':<22s} {'quantity':<18s} {'before':>9s} {'after':>9s} "
        f"{'after/before':>12s} {'rounds':>12s}"
    ]
    for name in names:
        quantities = list(rounds[0]["before"]["samples"][name])
        for i, quantity in enumerate(quantities):
            per = {
                tree: [r[tree]["samples"][name][quantity] for r in rounds]
                for tree in ("before", "after")
            }
            median = {tree: statistics.median(sum(per[tree], [])) for tree in per}
            ratios = [
                statistics.median(a) / statistics.median(b)
                for a, b in zip(per["after"], per["before"], strict=True)
            ]
            lines.append(
                f"{name if i == 0 else '':<22s} {quantity:<18s} {median['before']:9.3f} "
                f"{median['after']:9.3f} {median['after'] / median['before']:12.3f} "
                f"{_range(ratios):>12s}"
            )
    lines.append(
        f"before, after: medians of {len(rounds) * repeat} samples per case and tree "
        f"({len(rounds)} rounds x {repeat} runs); rounds: the lowest and highest ratio of "
        "one round's medians"
    )
    lines.append("")
    lines.append(
        f"{'case':<22s} {'steps':>6s} {'optimised':>9s} {'iterations':>10s} {'objective':>20s}"
    )
    differences: List[str] = []
    for name in names:
        seen = {
            tree: [out for r in rounds for out in r[tree]["outputs"][name]]
            for tree in ("before", "after")
        }
        first = seen["before"][0]
        it = "-" if first["iterations"] is None else str(first["iterations"])
        lines.append(
            f"{name:<22s} {first['steps']:6d} {first['optimised steps']:9d} {it:>10s} "
            f"{first['objective']!r:>20s}"
        )
        for tree, outs in seen.items():
            for k, out in enumerate(outs):
                for key in OUTPUT_KEYS:
                    if out[key] != first[key]:
                        differences.append(
                            f"{name}: {key} {first[key]!r} (before, sample 1) != "
                            f"{out[key]!r} ({tree}, sample {k + 1})"
                        )
    return lines, differences


def _load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def main(argv: Optional[Sequence[str]] = None) -> int:
    """The command line (module docstring); returns the exit status."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--before", required=True, help="root of the old checkout")
    parser.add_argument(
        "--after", default=str(HERE.parent), help="root of the new checkout (default: this one)"
    )
    parser.add_argument("--repeat", type=int, default=5, help="timed runs per case and child")
    parser.add_argument("--rounds", type=int, default=3, help="before/after child pairs")
    parser.add_argument("--quick", action="store_true", help="the paper's path only")
    parser.add_argument(
        "--timeout",
        type=float,
        default=600.0,
        help="seconds a child may take (its first run may compile the numba kernels)",
    )
    args = parser.parse_args(argv)
    try:
        for option, value in (("--repeat", args.repeat), ("--rounds", args.rounds)):
            if value < 1:
                raise UsageError(f"{option} {value}: must be >= 1")
        trees = {"before": check_tree("--before", args.before)}
        trees["after"] = check_tree("--after", args.after)
    except UsageError as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_USAGE
    names = [n for n in CASES if not (args.quick and n in LONG_CASES)]
    load_start = _load()
    t0 = time.monotonic()
    rounds: List[Dict[str, Dict]] = []
    try:
        for _ in range(args.rounds):
            rounds.append(
                {
                    label: run_child(f"--{label}", tree, args.repeat, names, args.timeout)
                    for label, tree in trees.items()  # before, then after: ABAB...
                }
            )
    except RuntimeError as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_DIFFER
    load_end = _load()
    print(f"before: {trees['before']} (rrr_pin from {rounds[0]['before']['rrr_pin']})")
    print(f"after:  {trees['after']} (rrr_pin from {rounds[0]['after']['rrr_pin']})")
    print(
        f"python {sys.executable}; {args.rounds} rounds before/after alternating, each child "
        f"one untimed warm-up run of each case then {args.repeat} timed; "
        f"{time.monotonic() - t0:.0f} s in all"
    )
    print(
        f"load average (1, 5, 15 min): start {load_start}, end {load_end} ({os.cpu_count()} cores)"
    )
    lines, differences = report(names, rounds, args.repeat)
    print("\n".join(lines))
    if differences:
        print("outputs: differ")
        print("\n".join(differences))
        return EXIT_DIFFER
    print("outputs: identical")
    return 0


if __name__ == "__main__":
    sys.exit(main())
