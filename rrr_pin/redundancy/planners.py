"""The planner registry: ``redundancy.method`` name -> :class:`~rrr_pin.redundancy.planner.Planner`.

Adding a planner is one module (a :class:`~rrr_pin.redundancy.planner.Planner` subclass)
and one entry here; :data:`rrr_pin.params.METHODS` lists the same names (a test checks
it; params stays below the planners in the layering, so it does not import this).
"""

from __future__ import annotations

from typing import Dict

from ..errors import ConfigError, format_value
from ..params import METHODS
from .global_planner import GlobalPlanner
from .per_step import QPPlanner, SLSQPPlanner
from .planner import Planner

__all__ = ["PLANNERS", "get_planner"]

#: The planners by ``redundancy.method`` name, in :data:`rrr_pin.params.METHODS` order.
PLANNERS: Dict[str, Planner] = {
    "qp": QPPlanner(),
    "slsqp": SLSQPPlanner(),
    "global": GlobalPlanner(),
}


def get_planner(name: str) -> Planner:
    """The planner called ``name``.

    Raises:
        ConfigError: No planner of that name (key ``redundancy.method``).
    """
    try:
        return PLANNERS[name]
    except KeyError:
        raise ConfigError(
            f"unknown method {format_value(name)} (one of {', '.join(METHODS)})",
            key="redundancy.method",
        ) from None
