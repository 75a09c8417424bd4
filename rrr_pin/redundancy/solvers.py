"""The QP solvers the planners can use: one registry, built on qpsolvers' own lists.

qpsolvers knows every solver it has an interface for (a ``<name>_solve_problem`` in
:mod:`qpsolvers.solvers`, ``None`` when the package is missing) and lists the installed
ones (:data:`qpsolvers.available_solvers`, :data:`qpsolvers.sparse_solvers`). This module
adds what qpsolvers does not say: the pip package to install for a missing solver (where
its name differs from the solver's) and which solvers each method accepts.

- Per-step method ``qp``: ``"closed-form"`` (exact, no solver) or any installed solver.
- Global method: its structured solver ``"riccati"`` (:mod:`rrr_pin.redundancy.riccati`)
  or a sparse solver with options tight enough for its limit checks
  (:data:`rrr_pin.redundancy.scp_settings.SOLVER_OPTIONS`; the names are :data:`SPARSE_TUNED`).

The installed lists are read at each call (not copied at import), so a test can hide a
solver by patching ``qpsolvers.available_solvers``.
"""

from __future__ import annotations

from typing import Tuple

import qpsolvers
import qpsolvers.solvers

from ..errors import ConfigError, format_value

__all__ = [
    "CLOSED_FORM",
    "KNOWN_SOLVERS",
    "SPARSE_TUNED",
    "STRUCTURED",
    "check_global_solver",
    "check_step_solver",
    "installed",
    "package_of",
]

#: ``solver`` value of the exact per-slider solution (no QP solver involved).
CLOSED_FORM = "closed-form"

_SUFFIX = "_solve_problem"
#: Every solver qpsolvers has an interface for, installed or not (its own list).
KNOWN_SOLVERS: Tuple[str, ...] = tuple(
    sorted(n[: -len(_SUFFIX)] for n in dir(qpsolvers.solvers) if n.endswith(_SUFFIX))
)

#: pip package of the solvers whose package name is not the solver's name.
_PACKAGES = {
    "copt": "coptpy",
    "gurobi": "gurobipy",
    "highs": "highspy",
    "jaxopt_osqp": "jaxopt",
    "proxqp": "proxsuite",
    "qpswift": "qpSWIFT",
    "sip": "sip-python",
}

#: The global method's own structured solver (:mod:`rrr_pin.redundancy.riccati`; not a
#: qpsolvers solver: it needs numba, a dependency).
STRUCTURED = "riccati"
#: Solvers the global method has tuned options for (tolerances tight enough for its 1e-9
#: limit checks), in :data:`rrr_pin.redundancy.scp_settings.SOLVER_OPTIONS`: its own and the
#: sparse qpsolvers ones.
SPARSE_TUNED: Tuple[str, ...] = ("clarabel", "osqp", "piqp", "proxqp", STRUCTURED)


def package_of(name: str) -> str:
    """What to ``pip install`` for qpsolvers' solver ``name``."""
    return _PACKAGES.get(name, name)


def installed() -> Tuple[str, ...]:
    """The installed solvers, sorted (qpsolvers' list, read now)."""
    return tuple(sorted(qpsolvers.available_solvers))


def check_step_solver(name: str, key: str = "redundancy.solver") -> None:
    """Raise a :class:`ConfigError` naming what to install when ``name`` is unusable by
    the per-step method (``"closed-form"`` or an installed qpsolvers solver).

    Args:
        name: Solver name.
        key: Configuration key named in the error.
    """
    if name == CLOSED_FORM or name in qpsolvers.available_solvers:
        return
    if name not in KNOWN_SOLVERS:
        raise ConfigError(
            f"unknown QP solver {format_value(name)} ({format_value(CLOSED_FORM)} or an installed "
            f"one: {', '.join(installed())})",
            key=key,
        )
    raise ConfigError(
        f"QP solver {format_value(name)} is not installed: pip install {package_of(name)} "
        f"(installed: {', '.join(installed())})",
        key=key,
    )


def check_global_solver(name: str, key: str = "redundancy.global_solver") -> None:
    """Raise a :class:`ConfigError` unless ``name`` is the global method's structured
    solver (with numba importable) or an installed sparse QP solver it has options for.

    Args:
        name: Solver name.
        key: Configuration key named in the error.
    """
    if name not in SPARSE_TUNED:
        raise ConfigError(
            f"the global method needs a sparse QP solver, one of "
            f"{', '.join(sorted(SPARSE_TUNED))}; got {format_value(name)}",
            key=key,
        )
    if name == STRUCTURED:
        import importlib.util

        if importlib.util.find_spec("numba") is None:
            raise ConfigError(
                f"QP solver {format_value(name)} needs numba: pip install numba", key=key
            )
        return
    if name not in qpsolvers.available_solvers:
        raise ConfigError(
            f"QP solver {format_value(name)} is not installed: pip install {package_of(name)}",
            key=key,
        )
