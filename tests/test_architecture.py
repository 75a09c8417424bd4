"""The package's import graph: no cycle, imports running one way.

The graph is built from the source (the AST of every module under ``rrr_pin/``), not from
``sys.modules`` after an import, so an import inside a function counts as much as one at
the top of a module: a function-level import that closes a circle only hides the cycle
until the function runs. ``from . import x`` is an edge to the submodule ``x`` when there
is one, to the package otherwise; an import under ``if TYPE_CHECKING:`` counts too (it
says the module knows the other one). Importing ``rrr_pin.a.b`` runs ``rrr_pin/__init__``
first, but that implicit edge to a parent package is not counted: every module would
otherwise sit on a circle through the package's re-exports.
"""

from __future__ import annotations

import ast
import fnmatch
from collections.abc import Iterable, Mapping
from pathlib import Path

import pytest

PACKAGE_DIR = Path(__file__).resolve().parent.parent / "rrr_pin"

#: The architecture's tiers, bottom first: a module may import modules of its own tier and
#: of the tiers below, never above (function-level imports counted). Each entry: (name,
#: fnmatch patterns of dotted module names); every module of the package must match one.
TIERS: list[tuple[str, list[str]]] = [
    (
        "foundation",
        [
            "rrr_pin._version",
            "rrr_pin.errors",
            "rrr_pin.signals",
            "rrr_pin.summary",
            "rrr_pin.bounds",
            "rrr_pin.csv_table",
            "rrr_pin.motion_csv",
            "rrr_pin.mechanism",
            "rrr_pin.mechanism_types",
            "rrr_pin.robots",
        ],
    ),
    (
        "configuration and file formats",
        [
            "rrr_pin.trajectory_params",
            "rrr_pin.redundancy_params",
            "rrr_pin.params",
            "rrr_pin.run_folder",
            # each robot's parameters: a configuration's [robot] table holds them
            "rrr_pin.robots.*.params",
        ],
    ),
    (
        "robots and multibody",
        [
            "rrr_pin.robots.*",
            "rrr_pin.closed_loop",
            "rrr_pin.forward_dynamics",
            # the 3-RRR's modules under their old names (aliases of robots.three_rrr.*)
            "rrr_pin.kinematics",
            "rrr_pin.batch",
            "rrr_pin.dynamics",
            "rrr_pin.model",
            "rrr_pin.analytic",
        ],
    ),
    (
        "motion",
        [
            "rrr_pin.paths",
            "rrr_pin.profiles",
            "rrr_pin.trajectory",
            "rrr_pin.fillets",
            "rrr_pin.waypoints",
            "rrr_pin.dxf_path",
            "rrr_pin.motion_file",
        ],
    ),
    ("planning", ["rrr_pin.redundancy", "rrr_pin.redundancy.*", "rrr_pin.run"]),
    (
        "output",
        [
            "rrr_pin.atomic_files",
            "rrr_pin.output_locks",
            "rrr_pin.file_sets",
            "rrr_pin.provenance",
            "rrr_pin.results",
        ],
    ),
    (
        "replays",
        ["rrr_pin.simulation", "rrr_pin.mujoco_model", "rrr_pin.validation", "rrr_pin.tracking*"],
    ),
    (
        "studies and views",
        [
            "rrr_pin.sweep*",
            "rrr_pin.studies",
            "rrr_pin.studies.*",
            "rrr_pin.figures",
            "rrr_pin.visualization",
        ],
    ),
    ("command line", ["rrr_pin.cli", "rrr_pin.cli.*", "rrr_pin.__main__", "rrr_pin"]),
]

#: Edges skipped by the cycle check, each ``(importer, imported): why it is left``. Empty:
#: the modules on the circles found (params/motion_file, trajectory/dxf_path/waypoints/
#: fillets) were changed so that the lower module no longer knows the higher one.
ALLOWED_EDGES: dict[tuple[str, str], str] = {}


def module_names(package_dir: Path) -> dict[str, Path]:
    """Every module of the package under ``package_dir`` by its dotted name.

    Args:
        package_dir: The package's folder (holding ``__init__.py``).

    Returns:
        ``{"pkg.sub.mod": path}``; a package's ``__init__.py`` under the package's name.
    """
    root = package_dir.parent
    out: dict[str, Path] = {}
    for path in sorted(package_dir.rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _resolve_from(module: str, is_package: bool, level: int, target: str | None) -> str:
    """The dotted name a ``from`` import's module part names, relative levels resolved."""
    if level == 0:
        return target or ""
    # level 1 is the importing module's own package (the module itself for an __init__)
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([target] if target else []))


def _innermost(name: str, modules: Mapping[str, Path]) -> str | None:
    """The longest prefix of ``name`` that is a module of the package, or None."""
    parts = name.split(".")
    while parts:
        candidate = ".".join(parts)
        if candidate in modules:
            return candidate
        parts.pop()
    return None


def import_graph(package_dir: Path) -> dict[str, set[str]]:
    """The import graph of a package, from the AST of each of its modules.

    Every ``import`` and ``from ... import`` anywhere in a module (top level, function,
    class, ``if TYPE_CHECKING:``) that names a module of the package is an edge.

    Args:
        package_dir: The package's folder.

    Returns:
        ``{importer: {imported, ...}}`` over every module of the package (dotted names);
        a module importing nothing of the package maps to an empty set.
    """
    modules = module_names(package_dir)
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for module, path in modules.items():
        is_package = path.name == "__init__.py"
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve_from(module, is_package, node.level, node.module)
                for alias in node.names:
                    sub = f"{base}.{alias.name}"
                    # `from pkg import sub` imports the submodule when there is one
                    targets.append(sub if sub in modules else base)
            for target in targets:
                hit = _innermost(target, modules)
                if hit is not None and hit != module:
                    graph[module].add(hit)
    return graph


def without(
    graph: Mapping[str, Iterable[str]], edges: Iterable[tuple[str, str]]
) -> dict[str, set[str]]:
    """A copy of ``graph`` with ``edges`` removed."""
    skip = set(edges)
    return {m: {t for t in ts if (m, t) not in skip} for m, ts in graph.items()}


def strongly_connected(graph: Mapping[str, Iterable[str]]) -> list[list[str]]:
    """The graph's strongly connected components of more than one module (Tarjan).

    Returns:
        Each component's modules sorted; components sorted by their first module.
    """
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = 0

    def visit(v: str) -> None:
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def a_cycle(graph: Mapping[str, Iterable[str]], component: list[str]) -> list[str]:
    """One circle through a strongly connected component: ``[a, b, ..., a]``."""
    inside = set(component)
    start = component[0]
    # breadth-first from start's successors back to start, inside the component
    parent: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v]):
                if w not in inside or w in parent:
                    continue
                parent[w] = v
                if w == start:
                    path = [start]
                    while path[-1] != start or len(path) == 1:
                        path.append(parent[path[-1]])
                    return path[::-1]
                nxt.append(w)
        frontier = nxt
    raise AssertionError(f"{component} is not strongly connected")


def cycle_report(graph: Mapping[str, Iterable[str]]) -> list[str]:
    """One line per import cycle of ``graph``: its modules and one circle through them."""
    return [
        f"{len(comp)} modules {comp}: " + " -> ".join(a_cycle(graph, comp))
        for comp in strongly_connected(graph)
    ]


def layers(graph: Mapping[str, Iterable[str]]) -> list[list[str]]:
    """The modules in layers, a topological order: layer 0 imports nothing of the package,
    layer k imports only modules of layers below k.

    Raises:
        AssertionError: the graph has a cycle (no such order).
    """
    level: dict[str, int] = {}
    remaining = {m: set(ts) for m, ts in graph.items()}
    k = 0
    while remaining:
        ready = sorted(m for m, ts in remaining.items() if ts <= level.keys())
        if not ready:
            raise AssertionError(f"cycle among {sorted(remaining)}")
        for m in ready:
            level[m] = k
            del remaining[m]
        k += 1
    out: list[list[str]] = [[] for _ in range(k)]
    for m, lv in level.items():
        out[lv].append(m)
    return [sorted(layer) for layer in out]


def tier_of(module: str, tiers: list[tuple[str, list[str]]]) -> int | None:
    """Index of the first tier whose patterns match ``module`` (None: no tier)."""
    for k, (_, patterns) in enumerate(tiers):
        if any(fnmatch.fnmatchcase(module, p) for p in patterns):
            return k
    return None


def upward_edges(
    graph: Mapping[str, Iterable[str]], tiers: list[tuple[str, list[str]]]
) -> list[str]:
    """Every edge from a module to one of a higher tier, and every module of no tier, as
    lines naming them."""
    out = [f"{m}: in no tier" for m in sorted(graph) if tier_of(m, tiers) is None]
    for m in sorted(graph):
        tm = tier_of(m, tiers)
        for d in sorted(graph[m]):
            td = tier_of(d, tiers)
            if tm is not None and td is not None and td > tm:
                out.append(f"{m} ({tiers[tm][0]}) imports {d} ({tiers[td][0]})")
    return out


def check_no_cycle(graph: Mapping[str, Iterable[str]]) -> None:
    """Fail, naming each cycle, if ``graph`` has one."""
    report = cycle_report(graph)
    assert not report, "import cycles:\n" + "\n".join(report)


# --- the package ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    return import_graph(PACKAGE_DIR)


def test_graph_sees_the_package(graph):
    # the walk must see the subpackages and the function-level imports, or the checks
    # below pass on nothing: the torques command imports the result writer only inside
    # cmd_torques, the global planner the trajectory only inside platform_motion
    assert "rrr_pin.redundancy.scp" in graph and "rrr_pin.cli.parser" in graph
    assert len(graph) >= 50
    assert "rrr_pin.errors" in graph["rrr_pin.params"]
    assert "rrr_pin.results" in graph["rrr_pin.cli.runs"]
    assert "rrr_pin.trajectory" in graph["rrr_pin.redundancy.global_planner"]


def test_no_import_cycle(graph):
    check_no_cycle(without(graph, ALLOWED_EDGES))


def test_allowed_edges_exist(graph):
    # an allowlisted edge that no longer exists is stale: drop it from ALLOWED_EDGES
    stale = [e for e in ALLOWED_EDGES if e[1] not in graph.get(e[0], ())]
    assert not stale, f"ALLOWED_EDGES lists edges the package no longer has: {stale}"


def test_imports_run_down_the_tiers(graph):
    bad = upward_edges(graph, TIERS)
    assert not bad, "imports against the tiers:\n" + "\n".join(bad)


def test_print_layers(graph, capsys):
    # the layering, printed (capture off, so it shows without -s); not yet a check of its
    # own beyond there being an order at all, which the cycle test already implies
    order = layers(without(graph, ALLOWED_EDGES))
    with capsys.disabled():
        print("\nimport layers (0 imports nothing of the package's own):")
        for k, layer in enumerate(order):
            print(f"  {k:2d}: {' '.join(m.removeprefix('rrr_pin.') for m in layer)}")
    assert sum(len(layer) for layer in order) == len(graph)


# --- nothing outside rrr_pin/robots/ knows the 3-RRR (issue 31) ------------------------------

THREE_RRR = "rrr_pin.robots.three_rrr"

#: Modules that import the 3-RRR's only to keep its public names where they were: the
#: package's own re-exports, the old module names (each is the very module, through
#: ``sys.modules``) and the 3-RRR's MuJoCo model under its old module. Each name they
#: import from it must be in their ``__all__`` and, but for an alias module, unused in
#: their own code (checked below).
RE_EXPORTS = {
    "rrr_pin": "the package's public names (RRRDynamics, load, ...)",
    "rrr_pin.analytic": "alias of robots.three_rrr.analytic",
    "rrr_pin.batch": "alias of robots.three_rrr.batch",
    "rrr_pin.dynamics": "alias of robots.three_rrr.dynamics",
    "rrr_pin.kinematics": "alias of robots.three_rrr.kinematics",
    "rrr_pin.model": "alias of robots.three_rrr.model",
    "rrr_pin.mujoco_model": "MujocoModel, load_mujoco, mjcf_string (now robots.three_rrr.mujoco)",
    "rrr_pin.redundancy.planner": "GridRows, RowAffine, concat_rows, platform_rows (now "
    "robots.three_rrr.rows)",
}
#: The configuration table: a configuration's [robot] table holds the 3-RRR's parameters.
CONFIGURATION = {"rrr_pin.params"}
#: Modules outside rrr_pin/robots/ that still know the 3-RRR (import rrr_pin.robots.three_rrr)
#: for more than a re-export. Empty since the last two (the planner's re-exported rows,
#: now in RE_EXPORTS, and the global planner's ``platform_motion``, now the mechanism's
#: rows) were cleaned, and it stays empty: no module is ever added.
#: Each ``module: why``; what a planner or replay needs of a robot goes through
#: :class:`rrr_pin.mechanism.Mechanism` (docs/mechanisms.md), the 3-RRR's faster paths as
#: its members (``full_model``, ``row_dynamics``, ``effort_polynomials``, ...).
STILL_KNOWS_THE_3RRR: dict[str, str] = {}
#: The modules cleaned of the 3-RRR: beyond importing none of its modules, their code
#: names none of its classes (the branches ``isinstance(config.robot, RobotParams)``,
#: ``isinstance(x, RRRDynamics)``, ``isinstance(robot, ThreeRRR)`` are gone: they call
#: the Mechanism's members). The replays and the motion's readers, then the planning side.
CLEANED = (
    "rrr_pin.dxf_path",
    "rrr_pin.forward_dynamics",
    "rrr_pin.motion_file",
    "rrr_pin.mujoco_model",
    "rrr_pin.simulation",
    "rrr_pin.tracking_plant",
    "rrr_pin.tracking_report",
    "rrr_pin.validation",
    "rrr_pin.visualization",
    "rrr_pin.waypoints",
    "rrr_pin.redundancy.global_planner",
    "rrr_pin.redundancy.qp",
    "rrr_pin.redundancy.scp_model",
    "rrr_pin.redundancy.slsqp",
    "rrr_pin.redundancy.task_plan",
    "rrr_pin.run",
    "rrr_pin.studies.design_cases",
    "rrr_pin.sweep",
)
THREE_RRR_NAMES = {"RobotParams", "RRRDynamics", "ThreeRRR", "Baseline", "RRRState", "GridRows"}


def knows_three_rrr(graph: Mapping[str, Iterable[str]]) -> set[str]:
    """The modules outside ``rrr_pin.robots`` that import a module of the 3-RRR's."""
    return {
        m
        for m, ts in graph.items()
        if not m.startswith("rrr_pin.robots")
        and any(t == THREE_RRR or t.startswith(THREE_RRR + ".") for t in ts)
    }


def test_only_the_allow_list_knows_the_three_rrr(graph):
    known = knows_three_rrr(graph) - set(RE_EXPORTS) - CONFIGURATION
    new = sorted(known - set(STILL_KNOWS_THE_3RRR))
    assert not new, (
        f"modules outside rrr_pin/robots/ import {THREE_RRR} (go through the Mechanism's "
        f"members instead): {new}"
    )


def test_three_rrr_allow_list_is_not_stale(graph):
    # a module that no longer imports the 3-RRR leaves the list, so that it only shrinks
    stale = sorted(set(STILL_KNOWS_THE_3RRR) - knows_three_rrr(graph))
    assert not stale, f"STILL_KNOWS_THE_3RRR lists modules cleaned of it: drop {stale}"
    assert not set(STILL_KNOWS_THE_3RRR) & set(CLEANED)


def _module_all(tree: ast.Module) -> set[str]:
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets
        ):
            return {ast.literal_eval(e) for e in node.value.elts}  # type: ignore[attr-defined]
    return set()


def _is_alias(tree: ast.Module) -> bool:
    """Whether the module replaces itself in ``sys.modules`` (an old module name)."""
    return any(
        isinstance(node, ast.Assign)
        and any(
            isinstance(t, ast.Subscript) and ast.unparse(t.value) == "sys.modules"
            for t in node.targets
        )
        for node in tree.body
    )


@pytest.mark.parametrize("module", sorted(RE_EXPORTS))
def test_re_export_modules_only_re_export(module):
    modules = module_names(PACKAGE_DIR)
    path = modules[module]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    if _is_alias(tree):
        return
    exported = _module_all(tree)
    imported: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = _resolve_from(module, path.name == "__init__.py", node.level, node.module)
            if base == THREE_RRR or base.startswith(THREE_RRR + "."):
                imported |= {a.asname or a.name for a in node.names}
    assert imported, f"{module} imports nothing of {THREE_RRR}: drop it from RE_EXPORTS"
    assert imported <= exported, f"{module} imports {sorted(imported - exported)} unexported"
    if module == "rrr_pin":
        return  # the package's namespace: its public API, nothing else runs there
    used = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    assert not imported & used, f"{module} uses the 3-RRR's {sorted(imported & used)} itself"


@pytest.mark.parametrize("module", CLEANED)
def test_cleaned_modules_name_no_three_rrr_class(module):
    path = module_names(PACKAGE_DIR)[module]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    names |= {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
    assert not names & THREE_RRR_NAMES, f"{module} names {sorted(names & THREE_RRR_NAMES)}"


def test_the_three_rrr_check_sees_an_import(tmp_path):
    # the check must see a function-level import from a module outside robots/
    pkg = _package(
        tmp_path,
        {
            "__init__.py": "",
            "robots/__init__.py": "",
            "robots/three_rrr/__init__.py": "",
            "robots/three_rrr/dynamics.py": "X = 1\n",
            "robots/five_bar.py": "from .three_rrr.dynamics import X\n",
            "replay.py": "def f():\n    from .robots.three_rrr import dynamics\n",
        },
    )
    g = {
        m.replace("pkg", "rrr_pin", 1): {t.replace("pkg", "rrr_pin", 1) for t in ts}
        for m, ts in import_graph(pkg).items()
    }
    assert knows_three_rrr(g) == {"rrr_pin.replay"}


# --- the checker on synthetic packages ----------------------------------------------------


def _package(root: Path, files: dict[str, str]) -> Path:
    pkg = root / "pkg"
    for rel, text in files.items():
        f = pkg / rel
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(text, encoding="utf-8")
    return pkg


def test_function_level_cycle_fails(tmp_path):
    # a -> b at the top, b -> c, and c closes the circle from inside a function: the
    # check must fail and name all three
    pkg = _package(
        tmp_path,
        {
            "__init__.py": "",
            "a.py": "from . import b\n",
            "b.py": "from .c import thing\n",
            "c.py": "def thing():\n    from pkg.a import x\n    return x\n",
            "d.py": "import pkg.a\n",
        },
    )
    g = import_graph(pkg)
    assert g == {
        "pkg": set(),
        "pkg.a": {"pkg.b"},
        "pkg.b": {"pkg.c"},
        "pkg.c": {"pkg.a"},
        "pkg.d": {"pkg.a"},
    }
    with pytest.raises(AssertionError, match=r"pkg\.a -> pkg\.b -> pkg\.c -> pkg\.a"):
        check_no_cycle(g)
    with pytest.raises(AssertionError, match="cycle"):
        layers(g)
    # the allowlist mechanism: skipping the closing edge leaves no cycle, and a layering
    check_no_cycle(without(g, [("pkg.c", "pkg.a")]))
    assert layers(without(g, [("pkg.c", "pkg.a")])) == [
        ["pkg", "pkg.c"],
        ["pkg.b"],
        ["pkg.a"],
        ["pkg.d"],
    ]


def test_relative_levels_and_packages(tmp_path):
    # `from .. import x` from a subpackage, `from . import name` that is no submodule (an
    # edge to the package), an import under TYPE_CHECKING, and a package __init__
    pkg = _package(
        tmp_path,
        {
            "__init__.py": "from .sub import mod\n",
            "top.py": "X = 1\n",
            "sub/__init__.py": "from . import mod\nfrom .mod import Y\n",
            "sub/mod.py": (
                "from typing import TYPE_CHECKING\n"
                "from .. import top\n"
                "if TYPE_CHECKING:\n    from ..other import Z\n"
                "import os\n"
            ),
            "other.py": "from .sub import NAME\nfrom pkg import top as t\n",
        },
    )
    g = import_graph(pkg)
    assert g == {
        "pkg": {"pkg.sub.mod"},
        "pkg.top": set(),
        "pkg.sub": {"pkg.sub.mod"},
        "pkg.sub.mod": {"pkg.top", "pkg.other"},
        "pkg.other": {"pkg.sub", "pkg.top"},
    }
    # sub.mod -> other -> sub -> sub.mod: a circle through a package __init__
    report = cycle_report(g)
    assert report == [
        "3 modules ['pkg.other', 'pkg.sub', 'pkg.sub.mod']: "
        "pkg.other -> pkg.sub -> pkg.sub.mod -> pkg.other"
    ]


def test_layers_of_an_acyclic_graph():
    g = {"a": set(), "b": {"a"}, "c": {"a", "b"}, "d": {"a"}}
    assert layers(g) == [["a"], ["b", "d"], ["c"]]
    assert strongly_connected(g) == []


def test_an_upward_import_and_a_module_of_no_tier_fail():
    tiers = [("low", ["p.low*"]), ("high", ["p.high"])]
    graph = {"p.low": {"p.high"}, "p.low2": set(), "p.high": {"p.low"}, "p.stray": set()}
    assert upward_edges(graph, tiers) == [
        "p.stray: in no tier",
        "p.low (low) imports p.high (high)",
    ]
    assert upward_edges({"p.low": set(), "p.high": {"p.low"}}, tiers) == []


def robot_folders_importing_others(graph: Mapping[str, Iterable[str]]) -> list[str]:
    """Edges from one robot's folder (``rrr_pin.robots.<a>.*``) into another's
    (``rrr_pin.robots.<b>.*``, b != a), as lines; the shared modules directly under
    ``robots/`` (the URDF loader, the MJCF writers' common part) are no robot's."""

    def folder(m: str) -> str | None:
        parts = m.split(".")
        if len(parts) >= 3 and parts[:2] == ["rrr_pin", "robots"]:
            return parts[2] if (PACKAGE_DIR / "robots" / parts[2]).is_dir() else None
        return None

    return [
        f"{m} imports {t}"
        for m in sorted(graph)
        for t in sorted(graph[m])
        if folder(m) is not None and folder(t) is not None and folder(m) != folder(t)
    ]


def test_robots_do_not_know_each_other(graph):
    # each robot's folder stands on its own and on robots/'s shared modules: the five-bar
    # and the URDF route once took the URDF loader from the 3-RRR's model
    assert {"three_rrr", "five_bar", "urdf"} <= {
        p.name for p in (PACKAGE_DIR / "robots").iterdir() if p.is_dir()
    }
    bad = robot_folders_importing_others(graph)
    assert not bad, "robot folders importing another robot's:\n" + "\n".join(bad)


def test_the_robot_folder_check_sees_an_import():
    g = {
        "rrr_pin.robots.five_bar.model": {"rrr_pin.robots.three_rrr.model"},
        "rrr_pin.robots.five_bar.mjcf": {"rrr_pin.robots.mjcf_common"},
        "rrr_pin.robots.urdf.rows": {"rrr_pin.robots.urdf.kinematics"},
    }
    assert robot_folders_importing_others(g) == [
        "rrr_pin.robots.five_bar.model imports rrr_pin.robots.three_rrr.model"
    ]
