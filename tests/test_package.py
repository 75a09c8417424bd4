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


def _private_uses_of_results(source: str) -> list:
    """``results``'s private names (``_x``) a module's source uses: imported from it
    (``from .results import _x``) or read off it (``results._x``, ``res._x`` after
    ``from . import results as res``)."""
    import ast

    if "results" not in source:
        return []
    bound = set()  # local names of the results module
    found = []
    attributes = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Attribute):
            if node.attr.startswith("_"):
                attributes.append(node)
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if module in ("results", "rrr_pin.results"):
                found += [a.name for a in node.names if a.name.startswith("_")]
            elif module in ("", "rrr_pin"):
                bound |= {a.asname or a.name for a in node.names if a.name == "results"}
        elif isinstance(node, ast.Import):
            bound |= {a.asname for a in node.names if a.name == "rrr_pin.results" and a.asname}
    for node in attributes:
        v = node.value
        if (isinstance(v, ast.Name) and v.id in bound) or (
            isinstance(v, ast.Attribute) and v.attr == "results"
        ):
            found.append(node.attr)
    return found


def test_the_private_name_scan_finds_each_form():
    # the scan below must be able to fail: each way of reaching a private name is found
    assert _private_uses_of_results("from .results import LOCK_TIMEOUT_S, _swap_in") == ["_swap_in"]
    assert _private_uses_of_results("from ..results import (\n    _dispose,\n)") == ["_dispose"]
    assert _private_uses_of_results("from . import results as res\nres._make_temp_dir(p)") == [
        "_make_temp_dir"
    ]
    assert _private_uses_of_results("import rrr_pin.results\nrrr_pin.results._remove(p)") == [
        "_remove"
    ]
    assert _private_uses_of_results("from .results import folder_update\nx._y") == []


def test_no_module_uses_a_private_name_of_results():
    """One folder writer: the other modules write through results' public functions
    (folder_update, folder_lock, atomic_write, ...), never its building blocks."""
    from pathlib import Path

    root = Path(rrr_pin.__file__).parent
    bad = {
        str(p.relative_to(root)): uses
        for p in sorted(root.rglob("*.py"))
        if p.name != "results.py" or p.parent != root
        for uses in [_private_uses_of_results(p.read_text(encoding="utf-8"))]
        if uses
    }
    assert bad == {}
