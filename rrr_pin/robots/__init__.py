"""The robots: every :class:`~rrr_pin.mechanism.Mechanism` by ``kind``, in one registry.

The package's own robots are listed here by the module that holds them (imported only
when asked for: the 3-RRR is ``"3rrr"``, :mod:`rrr_pin.robots.three_rrr`; the five-bar
``"five_bar"``, :mod:`rrr_pin.robots.five_bar`; any planar mechanism of the user's own
URDF ``"urdf"``, :mod:`rrr_pin.robots.urdf`). Other
packages add theirs through the entry-point group ``rrr_pin.robots``, one entry per
kind, whose object is a factory called with the mechanism's parameters (or with none, for
its defaults)::

    # the other package's pyproject.toml
    [project.entry-points."rrr_pin.robots"]
    my_arm = "my_package.arm:MyArm"

or at run time with :func:`register`. :func:`mechanism` builds one by kind.
"""

from __future__ import annotations

import importlib
import re
import threading
from importlib import metadata
from typing import Any, Callable, Dict, Optional, Tuple, Union

from ..errors import MechanismError, format_value
from ..mechanism import Mechanism

__all__ = [
    "BUILTIN",
    "DEFAULT_KIND",
    "ENTRY_POINT_GROUP",
    "Factory",
    "factory",
    "kinds",
    "mechanism",
    "register",
    "unregister",
]

#: The entry-point group other packages register their mechanisms in.
ENTRY_POINT_GROUP = "rrr_pin.robots"
#: ``[robot] kind`` when the configuration gives none.
DEFAULT_KIND = "3rrr"
#: The package's own robots: kind -> ``"module:attribute"`` of the factory.
BUILTIN: Dict[str, str] = {
    "3rrr": "rrr_pin.robots.three_rrr:ThreeRRR",
    "five_bar": "rrr_pin.robots.five_bar:FiveBar",
    "urdf": "rrr_pin.robots.urdf:UrdfMechanism",
}

#: ``factory(params=None) -> Mechanism``: builds a mechanism (its defaults when None).
Factory = Callable[..., Mechanism]

_KIND = re.compile(r"[A-Za-z0-9_]+")
_LOCK = threading.Lock()
_REGISTERED: Dict[str, Union[str, Factory]] = dict(BUILTIN)
_ENTRY_POINTS_READ = False


def _read_entry_points() -> None:
    """Add the entry points of the installed packages, once (a kind registered by
    :func:`register` or built in wins over an entry point of the same name)."""
    global _ENTRY_POINTS_READ
    if _ENTRY_POINTS_READ:
        return
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        _REGISTERED.setdefault(ep.name, ep.value)
    _ENTRY_POINTS_READ = True


def register(kind: str, factory: Factory, *, replace: bool = False) -> None:
    """Register a mechanism factory under ``kind``.

    Args:
        kind: The ``[robot] kind`` name.
        factory: ``factory(params=None) -> Mechanism``, e.g. the Mechanism subclass.
        replace: Replace a kind already registered (else that is an error).

    Raises:
        MechanismError: ``kind`` is taken (and not ``replace``) or is not a name.
    """
    if not isinstance(kind, str) or not _KIND.fullmatch(kind):
        raise MechanismError(
            f"a mechanism kind must be letters, digits and underscores, got {format_value(kind)}"
        )
    with _LOCK:
        _read_entry_points()
        if kind in _REGISTERED and not replace:
            raise MechanismError(f"mechanism kind {format_value(kind)} is already registered")
        _REGISTERED[kind] = factory


def unregister(kind: str) -> None:
    """Remove a kind registered with :func:`register` (the built-in ones stay)."""
    with _LOCK:
        if kind in BUILTIN:
            raise MechanismError(f"mechanism kind {format_value(kind)} is built in")
        _REGISTERED.pop(kind, None)


def kinds() -> Tuple[str, ...]:
    """Every registered kind, sorted (built-in, entry points, :func:`register`)."""
    with _LOCK:
        _read_entry_points()
        return tuple(sorted(_REGISTERED))


def factory(kind: str) -> Factory:
    """The factory of ``kind`` (imported on first use).

    Raises:
        MechanismError: No such kind, or its entry point cannot be loaded.
    """
    with _LOCK:
        _read_entry_points()
        entry = _REGISTERED.get(kind)
    if entry is None:
        raise MechanismError(
            f"no mechanism of kind {format_value(kind)} (registered: {', '.join(kinds())})"
        )
    if not isinstance(entry, str):
        return entry
    module, _, attr = entry.partition(":")
    try:
        obj: Any = importlib.import_module(module)
        for part in attr.split("."):
            obj = getattr(obj, part)
    except Exception as e:  # a third party's import may raise anything
        raise MechanismError(
            f"mechanism kind {format_value(kind)}: cannot load {entry} ({type(e).__name__}: {e})"
        ) from e
    if not callable(obj):
        raise MechanismError(f"mechanism kind {format_value(kind)}: {entry} is not callable")
    with _LOCK:
        if _REGISTERED.get(kind) == entry:
            _REGISTERED[kind] = obj
    return obj


def mechanism(kind: str = DEFAULT_KIND, params: Optional[Any] = None) -> Mechanism:
    """A mechanism of ``kind`` with ``params`` (its defaults when None).

    Raises:
        MechanismError: No such kind, or the factory did not make a
            :class:`~rrr_pin.mechanism.Mechanism` of that kind.
    """
    make = factory(kind)
    m = make() if params is None else make(params)
    if not isinstance(m, Mechanism):
        raise MechanismError(
            f"mechanism kind {format_value(kind)}: the factory made a {type(m).__name__}, "
            "not a rrr_pin.mechanism.Mechanism"
        )
    return m
