"""Package surface: every ``__all__`` is sorted, unique and names what the module holds."""

from __future__ import annotations

import importlib
import pkgutil

import pytest

import rrr_pin

MODULES = sorted({"rrr_pin"} | {m.name for m in pkgutil.walk_packages(rrr_pin.__path__,
                                                                        "rrr_pin.")
                                if not m.name.startswith("rrr_pin.models")
                                and m.name != "rrr_pin.__main__"})
# modules whose import needs an optional extra are still importable (they import it lazily)


@pytest.mark.parametrize("name", MODULES)
def test_all_is_sorted_and_resolves(name):
    mod = importlib.import_module(name)
    names = getattr(mod, "__all__", None)
    if names is None:
        return
    assert list(names) == sorted(names), f"{name}.__all__ is not sorted"
    assert len(set(names)) == len(names), f"{name}.__all__ has duplicates"
    missing = [n for n in names if not hasattr(mod, n)]
    assert not missing, f"{name}.__all__ names missing attributes {missing}"


def test_version_is_a_release_string():
    parts = rrr_pin.__version__.split(".")
    assert len(parts) == 3 and all(p.isdigit() for p in parts)


def test_modules_found():
    # the walk must see the subpackage, or the parametrised test above checks nothing
    assert "rrr_pin.redundancy.scp" in MODULES and "rrr_pin.dynamics" in MODULES
