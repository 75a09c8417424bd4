"""Package surface: every public module declares a sorted, unique ``__all__`` naming what it
holds, and every public class and function it defines is in it."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pytest

import rrr_pin

MODULES = sorted(
    {"rrr_pin"}
    | {
        m.name
        for m in pkgutil.walk_packages(rrr_pin.__path__, "rrr_pin.")
        if not m.name.startswith("rrr_pin.models") and m.name != "rrr_pin.__main__"
    }
)
# modules whose import needs an optional extra are still importable (they import it lazily)


@pytest.mark.parametrize("name", MODULES)
def test_all_is_declared_sorted_and_resolves(name):
    mod = importlib.import_module(name)
    assert "__all__" in vars(mod), f"{name} has no __all__"
    names = mod.__all__
    assert all(isinstance(n, str) for n in names), f"{name}.__all__ holds a non-string"
    assert list(names) == sorted(names), f"{name}.__all__ is not sorted"
    assert len(set(names)) == len(names), f"{name}.__all__ has duplicates"
    missing = [n for n in names if not hasattr(mod, n)]
    assert not missing, f"{name}.__all__ names missing attributes {missing}"


@pytest.mark.parametrize("name", MODULES)
def test_all_lists_every_public_definition(name):
    # A class or function defined here (not imported) without a leading underscore is part
    # of the module's surface, so __all__ must say so (the CLI's command handlers too: each
    # command module of rrr_pin.cli lists its cmd_* functions).
    mod = importlib.import_module(name)
    defined = {
        n
        for n, obj in vars(mod).items()
        if not n.startswith("_")
        and (inspect.isclass(obj) or inspect.isfunction(obj))
        and getattr(obj, "__module__", None) == name
    }
    unlisted = sorted(defined - set(mod.__all__))
    assert not unlisted, f"{name} defines public {unlisted} but its __all__ does not list them"


def test_package_exports_resolve_to_their_defining_module():
    # the top-level names are re-exports: each is the object of the module that defines it
    for n in rrr_pin.__all__:
        obj = getattr(rrr_pin, n)
        home = getattr(obj, "__module__", "")
        if home.startswith("rrr_pin."):
            assert getattr(importlib.import_module(home), n) is obj, n


def test_version_is_a_release_string():
    parts = rrr_pin.__version__.split(".")
    assert len(parts) == 3 and all(p.isdigit() for p in parts)


def test_modules_found():
    # the walk must see the subpackage, or the parametrised tests above check nothing
    assert "rrr_pin.redundancy.scp" in MODULES and "rrr_pin.dynamics" in MODULES
    assert len(MODULES) >= 20


#: The writer modules (``rrr_pin/<name>.py``), one family: their private names (``_x``)
#: are their building blocks, used inside the family only.
WRITERS = ("atomic_files", "file_sets", "output_locks", "results")


def _private_uses_of_writers(source: str) -> list:
    """The writer modules' private names (``_x``) a module's source uses, each as
    ``"module._x"``: imported from one (``from .results import _x``, ``from
    rrr_pin.atomic_files import _x``) or read off one (``results._x``, ``res._x`` after
    ``from . import results as res``, ``rrr_pin.output_locks._x``)."""
    import ast

    if not any(w in source for w in WRITERS):
        return []
    bound = {}  # local name -> the writer module it names
    found = []
    attributes = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Attribute):
            if node.attr.startswith("_"):
                attributes.append(node)
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ""
            for w in WRITERS:
                if module in (w, f"rrr_pin.{w}"):
                    found += [f"{w}.{a.name}" for a in node.names if a.name.startswith("_")]
            if module in ("", "rrr_pin"):
                bound |= {a.asname or a.name: a.name for a in node.names if a.name in WRITERS}
        elif isinstance(node, ast.Import):
            for a in node.names:
                w = a.name.removeprefix("rrr_pin.")
                if w in WRITERS and a.name == f"rrr_pin.{w}" and a.asname:
                    bound[a.asname] = w
    for node in attributes:
        v = node.value
        if isinstance(v, ast.Name) and v.id in bound:
            found.append(f"{bound[v.id]}.{node.attr}")
        elif isinstance(v, ast.Attribute) and v.attr in WRITERS:
            found.append(f"{v.attr}.{node.attr}")
    return found


def test_the_private_name_scan_finds_each_form():
    # the scan below must be able to fail: each way of reaching a private name is found,
    # for each module of the family
    scan = _private_uses_of_writers
    assert scan("from .results import LOCK_TIMEOUT_S, _swap_in") == ["results._swap_in"]
    assert scan("from ..results import (\n    _dispose,\n)") == ["results._dispose"]
    assert scan("from . import results as res\nres._make_temp_dir(p)") == ["results._make_temp_dir"]
    assert scan("import rrr_pin.results\nrrr_pin.results._remove(p)") == ["results._remove"]
    assert scan("from .atomic_files import output_target, _write_temp") == [
        "atomic_files._write_temp"
    ]
    assert scan("from rrr_pin.output_locks import _flock") == ["output_locks._flock"]
    assert scan("from .. import file_sets\nfile_sets._x()") == ["file_sets._x"]
    assert scan("import rrr_pin.output_locks as ol\nol._names(p, 3)") == ["output_locks._names"]
    assert scan("import rrr_pin.atomic_files\nrrr_pin.atomic_files._renameat2(a, b, 2)") == [
        "atomic_files._renameat2"
    ]
    assert scan("from .results import folder_update\nx._y") == []
    assert scan("from .run_folder import _x\nfrom .output_locks import folder_lock") == []


def test_no_module_uses_a_private_name_of_the_writers():
    """One folder writer: the other modules write through the writers' public functions
    (folder_update, folder_lock, atomic_write, write_file_set, ...), never their building
    blocks; the writer modules use each other's."""
    from pathlib import Path

    root = Path(rrr_pin.__file__).parent
    family = {root / f"{w}.py" for w in WRITERS}
    assert all(p.is_file() for p in family), "a writer module of WRITERS is missing"
    # the scan sees the family's own uses (so it reads real code, not only the samples)
    assert "atomic_files._renameat2" in _private_uses_of_writers(
        (root / "results.py").read_text(encoding="utf-8")
    )
    bad = {
        str(p.relative_to(root)): uses
        for p in sorted(root.rglob("*.py"))
        if p not in family
        for uses in [_private_uses_of_writers(p.read_text(encoding="utf-8"))]
        if uses
    }
    assert bad == {}
