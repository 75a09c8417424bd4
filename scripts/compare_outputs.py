"""Write the outputs of a fixed set of runs into one folder, to compare two versions.

Runs ``rrr-pin run`` (the console script beside this Python) for the paper's path with
``--method global`` (objectives tracking, peak and effort at rest and with a free end;
peak also with the piqp and clarabel subproblem solvers), the examples
``waypoints.toml`` and ``dxf_part.toml`` with ``--method global --objective peak``, and
the per-step method (``qp``, the default) on the paper's path. Each case's
trajectory.csv and summary.json go to ``OUT/<case>/``, the summary with its timings
(every ``*time_s`` key but ``end_time_s``, and ``planning_max_s``) set to null, so that
two versions that compute the same plans write byte-identical folders (the paths of
this repository in it written as ``<repository>``, so that two checkouts compare):

    python scripts/compare_outputs.py /tmp/before
    (change the code)
    python scripts/compare_outputs.py /tmp/after
    diff -r /tmp/before /tmp/after
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any, Dict, List

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"

#: case name -> arguments of ``rrr-pin run`` (besides --out and --no-figures).
CASES: Dict[str, List[str]] = {
    "paper-global-tracking": ["--method", "global", "--objective", "tracking"],
    "paper-global-peak": ["--method", "global", "--objective", "peak"],
    "paper-global-effort": ["--method", "global", "--objective", "effort"],
    "paper-global-tracking-free": [
        "--method",
        "global",
        "--objective",
        "tracking",
        "--terminal",
        "free",
    ],
    "paper-global-peak-free": ["--method", "global", "--objective", "peak", "--terminal", "free"],
    "paper-global-effort-free": [
        "--method",
        "global",
        "--objective",
        "effort",
        "--terminal",
        "free",
    ],
    "paper-global-peak-piqp": [
        "--method",
        "global",
        "--objective",
        "peak",
        "--global-solver",
        "piqp",
    ],
    "paper-global-tracking-clarabel": [
        "--method",
        "global",
        "--objective",
        "tracking",
        "--global-solver",
        "clarabel",
    ],
    "waypoints-global-peak": [
        "--config",
        str(EXAMPLES / "waypoints.toml"),
        "--method",
        "global",
        "--objective",
        "peak",
    ],
    "dxf-global-peak": [
        "--config",
        str(EXAMPLES / "dxf_part.toml"),
        "--method",
        "global",
        "--objective",
        "peak",
    ],
    "paper-qp": ["--method", "qp"],
}

#: Summary keys that hold wall-clock times [s] (blanked), besides every ``*time_s``.
TIMING_KEYS = {"planning_max_s"}
#: ``*time_s`` keys that are not wall-clock times (kept).
NOT_TIMINGS = {"end_time_s"}


def _blank_timings(value: Any) -> Any:
    """``value`` with every timing key's value set to None and this repository's path
    replaced (recursively)."""
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            timing = (k.endswith("time_s") and k not in NOT_TIMINGS) or k in TIMING_KEYS
            out[k] = None if timing else _blank_timings(v)
        return out
    if isinstance(value, list):
        return [_blank_timings(v) for v in value]
    if isinstance(value, str):
        return value.replace(str(ROOT), "<repository>")
    return value


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("out", type=Path, help="folder to write (replaced)")
    parser.add_argument("--cases", default=None, help=f"comma-separated among {', '.join(CASES)}")
    args = parser.parse_args()
    names = args.cases.split(",") if args.cases else list(CASES)
    for name in names:
        if name not in CASES:
            parser.error(f"unknown case {name!r}")
    exe = Path(sys.executable).with_name("rrr-pin")
    if args.out.exists():
        shutil.rmtree(args.out)
    args.out.mkdir(parents=True)
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            run_dir = Path(tmp) / name
            cmd = [str(exe), "run", *CASES[name], "--out", str(run_dir), "--no-figures"]
            out = subprocess.run(
                cmd, capture_output=True, text=True, timeout=900, check=False, cwd=tmp
            )
            if out.returncode != 0:
                print(f"{name}: exit {out.returncode}: {out.stderr.strip()}", file=sys.stderr)
                return 1
            dest = args.out / name
            dest.mkdir()
            shutil.copyfile(run_dir / "trajectory.csv", dest / "trajectory.csv")
            summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
            (dest / "summary.json").write_text(
                json.dumps(_blank_timings(summary), indent=2, sort_keys=True) + "\n",
                encoding="utf-8",
            )
            print(f"{name}: {out.stdout.strip().splitlines()[-1]}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
