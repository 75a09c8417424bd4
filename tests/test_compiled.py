"""The global method's compiled kernels (:mod:`rrr_pin.redundancy._compiled`): loaded
before a run's clock starts, for exactly the argument types the runs call them with."""

from __future__ import annotations

import sys
from pathlib import Path

from children import last_json, python_child

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

# A fresh process (numba keeps what it compiled for the process's life, and other tests
# call the kernels with their own types): global runs over the objectives, end conditions,
# path kinds and solvers, counting every compile a call triggers (numba's lazy path,
# Dispatcher._compile_for_args: a call whose argument types no loaded version takes).
_AUDIT = r"""
import json, sys, time
from numba.core import dispatcher
import rrr_pin.run as rrr_run
from rrr_pin.params import load_config
from rrr_pin.redundancy import _compiled
from rrr_pin.run import run

lazy = []
original = dispatcher.Dispatcher._compile_for_args


def counted(self, *args, **kws):
    lazy.append(self.py_func.__name__)
    return original(self, *args, **kws)


dispatcher.Dispatcher._compile_for_args = counted

# the order of the kernels' load and the run's clock (run.py's time.perf_counter)
events = []
load = _compiled.load


def logged_load(*args):
    events.append("load")
    load(*args)


class Clock:
    def perf_counter(self):
        events.append("clock")
        return time.perf_counter()


_compiled.load = logged_load
rrr_run.time = Clock()
cases = [
    (None, {"objective": "tracking"}),
    (None, {"objective": "peak"}),
    (None, {"objective": "effort", "terminal": "free"}),
    (None, {"objective": "tracking", "global_solver": "piqp"}),
    (sys.argv[1] + "/waypoints.toml", {"objective": "peak", "terminal": "free"}),
    (sys.argv[1] + "/dxf_part.toml", {"objective": "peak", "terminal": "free"}),
]
history = []
for path, red in cases:
    cfg = load_config(path, {"redundancy": {"method": "global", **red}})
    summary = run(cfg).summary
    history.append([h["corrected"] for h in summary["global"]["history"]])
    assert summary["converged"], (path, red)
kernels = {k.py_func.__name__: [list(map(str, s)) for s in k.signatures] for k, _ in
           _compiled._KERNELS}
declared = {k.py_func.__name__: list(map(str, s)) for k, s in _compiled._KERNELS}
print(json.dumps({"lazy": lazy, "kernels": kernels, "declared": declared,
                  "corrected": history, "events": events}))
"""


def test_runs_call_only_the_loaded_kernels(tmp_path):
    """Every global run calls each cached kernel only with the argument types
    :func:`~rrr_pin.redundancy._compiled.load` loaded it for before the run's clock
    started (planner ``prepare``): no call compiles or loads code inside the timed run
    (numba's first load in a process costs ~0.5 s, which ``optimise_time_s`` showed as
    0.6 s for a 0.02 s plan), and no kernel holds a second version. The cases cover the
    three objectives, both end conditions, a qpsolvers solver, a drawing and waypoints
    with corrected steps (checked: the audit fails if those stop being exercised)."""
    # (cwd: the installed package, not the source tree)
    out = python_child(_AUDIT, str(EXAMPLES), timeout_s=900, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    report = last_json(out)
    assert report["lazy"] == [], report["lazy"]
    assert report["events"][:2] == ["load", "clock"], report["events"]
    assert len(report["declared"]) >= 20
    for name, signature in report["declared"].items():
        assert report["kernels"][name] == [signature], name
    # the second-order correction's path ran (its solves call the same kernels)
    assert any(any(h) for h in report["corrected"]), report["corrected"]


def _recorder(calls):
    def progress(iterable, total):
        calls.append(total)
        for item in iterable:
            calls.append(item)
            yield item

    return progress


def test_run_hands_its_setup_progress_to_the_kernels_load():
    """``run(..., setup_progress=)`` reaches the planner's set-up: the global method
    loads every kernel through it (the CLI's bar on a first run after an install, when
    they compile); the per-step method has no set-up and never calls it."""
    from rrr_pin.params import Config, RedundancyParams, TrajectoryParams
    from rrr_pin.redundancy import _compiled
    from rrr_pin.run import run

    short = TrajectoryParams(side=0.1, corner_radius=0.02, dt=0.01)
    calls: list = []
    run(
        Config(trajectory=short, redundancy=RedundancyParams(method="global")),
        setup_progress=_recorder(calls),
    )
    assert calls[0] == len(_compiled._KERNELS) >= 20
    assert calls[1:] == _compiled._KERNELS
    none: list = []
    run(Config(trajectory=short), setup_progress=_recorder(none))
    assert none == []


def test_cached_kernels_record_the_digests_of_the_files_they_inline():
    """numba's cache checks the time stamp of a cached kernel's own file only, not the
    files of the kernels compiled into it (a documented limit): every cached kernel that
    calls a kernel of another module, directly or through others, lives in a module whose
    ``INLINED_DIGESTS`` holds that module's file's SHA-256 as it is now
    (scripts/generate_factor.py rewrites them), so that a change there changes the
    caller's file too and its cache is rebuilt. The audit must see at least one such
    pair (the interior-point iteration inlines the Riccati recursions), or it checks
    nothing."""
    import hashlib
    import inspect

    from numba.core.dispatcher import Dispatcher

    from rrr_pin.redundancy import _compiled

    def names(code):
        out = set(code.co_names)
        for const in code.co_consts:
            if inspect.iscode(const):
                out |= names(const)
        return out

    def callees(kernel, seen):
        for name in names(kernel.py_func.__code__):
            obj = kernel.py_func.__globals__.get(name)
            key = (getattr(obj, "py_func", None) and obj.py_func.__module__, name)
            if isinstance(obj, Dispatcher) and key not in seen:
                seen[key] = obj
                callees(obj, seen)
        return seen.values()

    needed = {}
    for kernel, _ in _compiled._KERNELS:
        home = sys.modules[kernel.py_func.__module__]
        for callee in callees(kernel, {}):
            other = sys.modules[callee.py_func.__module__]
            if other is not home:
                needed.setdefault(home, set()).add(Path(other.__file__).name)
    assert needed, "no cached kernel inlines another module's kernels: the audit sees nothing"
    for home, files in needed.items():
        recorded = getattr(home, "INLINED_DIGESTS", {})
        for name in sorted(files):
            actual = hashlib.sha256((Path(home.__file__).parent / name).read_bytes()).hexdigest()
            assert recorded.get(name) == actual, (
                f"{home.__name__}.INLINED_DIGESTS[{name!r}] is not the file's digest: "
                "run python scripts/generate_factor.py"
            )
