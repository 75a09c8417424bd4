"""What a global plan reuses is the plan's own (:mod:`rrr_pin.redundancy.scp_workspace`):
no module of the package keeps a cache filled at call time, two plans in one process
(one after the other or in two threads) give the same numbers bit for bit, and a
finished plan's arrays are kept alive by nothing once its caller drops them."""

from __future__ import annotations

import ast
import gc
import threading
import weakref
from pathlib import Path
from typing import Any, Dict, List, Tuple

import numpy as np
import pytest

from rrr_pin.dynamics import RRRDynamics
from rrr_pin.params import Config, RedundancyParams, TrajectoryParams
from rrr_pin.redundancy import riccati, scp, scp_step, scp_workspace
from rrr_pin.redundancy.global_planner import platform_motion

PACKAGE_DIR = Path(__file__).resolve().parent.parent / "rrr_pin"

#: A short path: a 0.1 m square with 0.02 m corners on a 0.01 s grid (~200 rows).
SHORT = TrajectoryParams(side=0.1, corner_radius=0.02, dt=0.01)

#: Decorators that keep a cache beyond one object's life (a function's or a class's).
CACHE_DECORATORS = {"lru_cache", "cache"}

#: Calls that make a mutable container.
MUTABLE_CALLS = {
    "list",
    "dict",
    "set",
    "defaultdict",
    "OrderedDict",
    "deque",
    "WeakValueDictionary",
    "WeakKeyDictionary",
    "WeakSet",
    "local",
}

#: Methods that change a container in place.
MUTATORS = {
    "append",
    "extend",
    "insert",
    "clear",
    "update",
    "pop",
    "popitem",
    "setdefault",
    "add",
    "discard",
    "remove",
}

#: Module-level state that functions change, each ``(module, name): why it stays``. A
#: cache filled at call time is not one of them: it belongs to an object its user owns.
ALLOWED_STATE: Dict[Tuple[str, str], str] = {
    ("rrr_pin.redundancy._compiled_base", "_KERNELS"): (
        "the @_jit decorator's list of the compiled kernels, filled while the kernels' "
        "modules are imported, never by a call"
    ),
    ("rrr_pin.trajectory", "MOTION_KINDS"): (
        "the registry of motion kinds, filled by the register decorator at import"
    ),
    ("rrr_pin.robots", "_REGISTERED"): (
        "the robot registry (kind -> factory): the built-in kinds, the installed "
        "packages' entry points and register(), a table of the process, like MOTION_KINDS"
    ),
    ("rrr_pin.robots", "_ENTRY_POINTS_READ"): (
        "whether the installed packages' entry points were read into the registry (once "
        "per process)"
    ),
    ("rrr_pin.cli.entry", "_signal_received"): (
        "the signal the process received: a signal goes to the process, not to a run"
    ),
    ("rrr_pin.signals", "_deferring"): (
        "the depth of the deferred-signal blocks: signals go to the process's main "
        "thread, so their handling is the process's"
    ),
    ("rrr_pin.atomic_files", "_renameat2_fn"): (
        "libc's renameat2 looked up once per process (a function of the C library, "
        "the same whatever the input)"
    ),
    ("rrr_pin.sweep", "_LOCAL"): (
        "the robot models a sweep's worker thread reuses between its cases "
        "(threading.local, one per thread): not yet moved to an owner (issue 31)"
    ),
}


def _module_name(path: Path, package_dir: Path) -> str:
    parts = list(path.relative_to(package_dir.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _decorator_name(node: ast.expr) -> str:
    if isinstance(node, ast.Call):
        node = node.func
    if isinstance(node, ast.Attribute):
        return node.attr
    return node.id if isinstance(node, ast.Name) else ""


def _mutable_value(node: ast.expr) -> bool:
    if isinstance(node, (ast.List, ast.Dict, ast.Set, ast.ListComp, ast.DictComp, ast.SetComp)):
        return True
    return isinstance(node, ast.Call) and _decorator_name(node.func) in MUTABLE_CALLS


def _root_name(node: ast.expr) -> str:
    """The name a subscript or attribute chain starts from (``a`` of ``a[0].b``)."""
    while isinstance(node, (ast.Subscript, ast.Attribute)):
        node = node.value
    return node.id if isinstance(node, ast.Name) else ""


def _inside_functions(tree: ast.Module):
    """Every node inside a function or lambda of the module (each once)."""
    todo: List[ast.AST] = [tree]
    while todo:
        node = todo.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            yield from ast.walk(node)
        else:
            todo.extend(ast.iter_child_nodes(node))


def _function_state(tree: ast.Module) -> Tuple[List[Tuple[str, str]], set, set]:
    """One pass over the module's functions: the cache decorators ``(function, name)``,
    the names rebound by ``global``, and the names a function changes in place or
    assigns through a subscript or attribute."""
    decorated: List[Tuple[str, str]] = []
    rebound: set = set()
    changed: set = set()
    for node in _inside_functions(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            decorated += [
                (node.name, _decorator_name(d))
                for d in node.decorator_list
                if _decorator_name(d) in CACHE_DECORATORS
            ]
        elif isinstance(node, ast.Global):
            rebound.update(node.names)
        elif isinstance(node, (ast.Assign, ast.AugAssign, ast.AnnAssign, ast.Delete)):
            targets = node.targets if isinstance(node, (ast.Assign, ast.Delete)) else [node.target]
            changed.update(
                _root_name(t) for t in targets if isinstance(t, (ast.Subscript, ast.Attribute))
            )
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr in MUTATORS
        ):
            changed.add(_root_name(node.func.value))
    return decorated, rebound, changed


def module_state(package_dir: Path) -> List[Tuple[str, str, str]]:
    """Every cache decorator and every module-level name a function changes, in the
    package under ``package_dir``: ``(module, name, what)``."""
    found = []
    for path in sorted(package_dir.rglob("*.py")):
        module = _module_name(path, package_dir)
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        decorated, rebound, changed = _function_state(tree)
        found += [(module, name, f"@{dec}") for name, dec in decorated]
        for stmt in tree.body:
            if isinstance(stmt, ast.Assign):
                names = [t.id for t in stmt.targets if isinstance(t, ast.Name)]
                value = stmt.value
            elif isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name):
                names, value = [stmt.target.id], stmt.value
            else:
                continue
            for name in names:
                if name in rebound:
                    found.append((module, name, "rebound by `global`"))
                elif value is not None and _mutable_value(value) and name in changed:
                    found.append((module, name, "a container changed by a function"))
    return found


def test_no_module_level_cache():
    """No function or method of the package has a cache decorator (``functools.lru_cache``,
    ``functools.cache``: their cache outlives every run), and no module-level container
    is filled by a function, except the state of :data:`ALLOWED_STATE` (a per-object
    ``functools.cached_property`` is allowed: it goes with its object)."""
    found = module_state(PACKAGE_DIR)
    left = [f for f in found if (f[0], f[1]) not in ALLOWED_STATE]
    assert not left, "module-level state: " + "; ".join(f"{m}.{n} ({w})" for m, n, w in left)
    # (every exception is still there: one that went is taken off the list)
    stale = set(ALLOWED_STATE) - {(m, n) for m, n, _ in found}
    assert not stale, f"no longer found, drop from ALLOWED_STATE: {sorted(stale)}"


def test_the_scan_finds_a_cache(tmp_path):
    """The scan sees each kind of module-level cache the global method used to keep."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "m.py").write_text(
        "import functools\n"
        "_MEMO = []\n"
        "_TABLE: dict = {}\n"
        "_FN = None\n"
        "CONSTANT = {'a': 1}\n"
        "@functools.lru_cache(maxsize=8)\n"
        "def f(n):\n"
        "    return n\n"
        "class C:\n"
        "    @functools.cache\n"
        "    def g(self):\n"
        "        return 1\n"
        "def h(x):\n"
        "    global _FN\n"
        "    _FN = x\n"
        "    _MEMO[:] = [x]\n"
        "    _TABLE[x] = CONSTANT['a']\n"
    )
    found = {(n, w) for _, n, w in module_state(pkg)}
    assert found == {
        ("f", "@lru_cache"),
        ("g", "@cache"),
        ("_FN", "rebound by `global`"),
        ("_MEMO", "a container changed by a function"),
        ("_TABLE", "a container changed by a function"),
    }


@pytest.fixture(scope="module")
def dyn():
    return RRRDynamics()


@pytest.fixture(scope="module")
def motions():
    """The short path's platform motion per objective (``tracking`` and ``peak``)."""
    return {
        objective: platform_motion(
            Config(trajectory=SHORT, redundancy=RedundancyParams(objective=objective)),
            objective,
        )
        for objective in ("tracking", "peak")
    }


def _settings(objective: str) -> scp.GlobalSettings:
    return scp.GlobalSettings.from_config(
        Config(trajectory=SHORT, redundancy=RedundancyParams(method="global", objective=objective))
    )


def _numbers(res: scp.GlobalResult) -> Dict[str, Any]:
    """The plan's and its efforts' arrays (their bytes) and every other field of the
    result (its repr: floats to the last bit) but the wall-clock times."""
    out: Dict[str, Any] = {
        name: np.asarray(a).tobytes()
        for name, a in {**res.plan._asdict(), **res.lin._asdict()}.items()
    }
    out["iterations"] = repr([it._replace(qp_time_s=0.0) for it in res.iterations])
    out["rest"] = repr([res.objective, *res[4:]])
    return out


@pytest.mark.slow
def test_plans_one_after_another_and_in_two_threads_agree_bit_for_bit(dyn, motions):
    """A ``peak`` plan, a ``tracking`` plan, then the ``peak`` plan again in one process:
    the second ``peak`` plan is the first bit for bit; the two plans run at once in two
    threads are the serial ones bit for bit (each plan has its own workspace: nothing
    one plan remembers can reach the other)."""
    peak, tracking = _settings("peak"), _settings("tracking")
    first = _numbers(scp.optimise(dyn, motions["peak"], peak))
    other = _numbers(scp.optimise(dyn, motions["tracking"], tracking))
    again = _numbers(scp.optimise(dyn, motions["peak"], peak))
    assert first == again
    assert first != other

    out: Dict[str, Dict[str, Any]] = {}
    errors: List[BaseException] = []

    def plan(name: str, motion: scp.PlatformMotion, settings: scp.GlobalSettings) -> None:
        try:
            # (a model per thread: the model's work buffers are per object)
            out[name] = _numbers(scp.optimise(RRRDynamics(), motion, settings))
        except BaseException as e:  # (re-raised in the test's thread below)
            errors.append(e)

    threads = [
        threading.Thread(target=plan, args=("peak", motions["peak"], peak)),
        threading.Thread(target=plan, args=("tracking", motions["tracking"], tracking)),
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=300)
    assert not errors, errors
    assert out["peak"] == first and out["tracking"] == other


def _blank_timings(value: Any) -> Any:
    """``value`` with every wall-clock time of a summary set to None (as
    scripts/compare_outputs.py does)."""
    if isinstance(value, dict):
        return {
            k: None
            if (k.endswith("time_s") and k != "end_time_s") or k == "planning_max_s"
            else _blank_timings(v)
            for k, v in value.items()
        }
    if isinstance(value, list):
        return [_blank_timings(v) for v in value]
    return value


@pytest.mark.slow
def test_two_runs_in_one_process_write_the_same_summary():
    """Two global runs of one configuration in one process give the same summary (its
    timings aside) and the same columns, bit for bit."""
    from rrr_pin.run import run

    cfg = Config(trajectory=SHORT, redundancy=RedundancyParams(method="global", objective="peak"))
    a, b = run(cfg), run(cfg)
    assert _blank_timings(a.summary) == _blank_timings(b.summary)
    assert a.columns.keys() == b.columns.keys()
    for key in a.columns:
        assert np.asarray(a.columns[key]).tobytes() == np.asarray(b.columns[key]).tobytes(), key


@pytest.mark.slow
def test_a_finished_plan_is_kept_by_nothing(dyn, motions, monkeypatch):
    """Once the caller drops a plan's result, its arrays, its workspace and every
    subproblem it built are gone (a module-level memo of the last samples kept the last
    plan and its efforts alive; one of the subproblems would keep their rows)."""
    workspaces: List[weakref.ref] = []
    subproblems: List[weakref.ref] = []

    class Recorded(scp_workspace.ScpWorkspace):
        # (a subclass without __slots__: it can be weakly referenced)
        def __init__(self) -> None:
            super().__init__()
            workspaces.append(weakref.ref(self))

    real_build = scp_step.build_problem

    def recorded_build(*args: Any, **kwargs: Any) -> Any:
        problem = real_build(*args, **kwargs)
        subproblems.append(weakref.ref(problem.stages.g))
        subproblems.append(weakref.ref(problem.stages.Q))
        return problem

    monkeypatch.setattr(scp, "ScpWorkspace", Recorded)
    monkeypatch.setattr(scp_step, "build_problem", recorded_build)
    res = scp.optimise(dyn, motions["peak"], _settings("peak"))
    assert res.converged and len(workspaces) == 1 and subproblems
    arrays = [weakref.ref(a) for a in (res.plan.s, res.plan.u, res.lin.tau, res.lin.dtau)]
    del res
    gc.collect()
    alive = [r for r in [*arrays, *workspaces, *subproblems] if r() is not None]
    assert not alive, f"{len(alive)} objects of a finished plan still alive"


def test_workspace_keeps_the_last_samples_by_identity(dyn, motions):
    """The workspace hands back the last samples for the same arguments (the same
    object), computes them anew for another plan, and its numbers are those computed
    without it, bit for bit; likewise the targets."""
    motion = motions["tracking"]
    settings = _settings("tracking")
    poly = scp.path_polynomials(dyn, motion.pose, motion.twist, motion.acc, motion.kin)
    n = motion.pose.shape[0]
    held = scp.integrate_plan(np.zeros((n, 3)), settings.dt)
    moved = scp.integrate_plan(np.full((n, 3), 1e-3), settings.dt)
    ws = scp.ScpWorkspace()
    lin_held, lin_moved = scp.linearise_poly(poly, held), scp.linearise_poly(poly, moved)
    a = ws.samples(settings, motion, held, lin_held)
    assert ws.samples(settings, motion, held, lin_held) is a
    b = ws.samples(settings, motion, moved, lin_moved)
    assert b is not a
    plain = scp._samples(settings, motion, moved, lin_moved)
    assert plain is not b
    for x, y in zip(b, plain, strict=True):
        assert np.asarray(x).tobytes() == np.asarray(y).tobytes()
    target = ws.targets(settings, motion, b)
    assert ws.targets(settings, motion, b) is target and not target.flags.writeable
    assert np.any(target != 0.0)  # (tracking: lambda times the baseline torques)
    for plan, lin in ((held, lin_held), (moved, lin_moved)):
        assert scp.plan_objective(settings, motion, plan, lin, ws) == scp.plan_objective(
            settings, motion, plan, lin
        )


def test_solver_cache_keeps_the_rest_maps_per_time_step():
    """The solver's cache computes the end at rest's maps once per time step, the
    numbers of :func:`riccati._rest_maps` bit for bit."""
    cache = riccati.SolverCache()
    first = cache.rest_maps(0.005)
    assert cache.rest_maps(0.005) is first
    other = cache.rest_maps(0.01)
    assert other is not first
    for x, y in zip(first, riccati._rest_maps(0.005), strict=True):
        assert x.tobytes() == y.tobytes()
