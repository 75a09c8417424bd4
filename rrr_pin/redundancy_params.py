"""The ``[redundancy]`` table: :class:`RedundancyParams` and the names its keys take
(methods, objectives, return rules, end conditions).

Below :mod:`rrr_pin.params` (which re-exports every name here), as
:mod:`rrr_pin.trajectory_params` is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from .errors import ConfigError, format_value
from .trajectory_params import check_fields

__all__ = ["METHODS", "OBJECTIVES", "RETURN_RULES", "RedundancyParams", "TERMINALS"]

#: Redundancy resolution methods: per-step QP, the paper's per-step SLSQP, whole trajectory.
METHODS = ("qp", "slsqp", "global")
#: Objectives of the global method (:mod:`rrr_pin.redundancy.scp`).
OBJECTIVES = ("tracking", "peak", "effort")
#: Return rules of the per-step methods (:mod:`rrr_pin.redundancy.returning`).
RETURN_RULES = ("smooth", "fastest")
#: End conditions of the masses in the global method.
TERMINALS = ("rest", "free")


@dataclass(frozen=True)
class RedundancyParams:
    """Redundancy resolution settings (docs/configuration.md, paper equations 21-24).

    Attributes:
        lambda_: Torque ratio target lambda in [0, 1] (TOML key ``lambda``).
        sdot_max: Slider speed limit [m/s].
        sddot_max: Slider acceleration limit [m/s^2].
        baseline: ``"none"`` (no sliding mass) or ``"locked"`` (mass held at s = 0).
        method: ``"qp"`` (default), ``"slsqp"`` (the paper's) or ``"global"``
            (whole-trajectory SCP, :mod:`rrr_pin.redundancy.scp`).
        solver: Solver of the per-step QP: ``"closed-form"`` (default: the exact
            per-slider solution, :func:`rrr_pin.redundancy.qp.closed_form_step`) or a
            qpsolvers solver name (``"daqp"``, ``"quadprog"``, ...) for the same problem.
        force_weight: Weight of the squared slider forces [(N m)^2 / N^2].
        objective: Objective of the global method: ``"tracking"`` (the paper's, summed
            over all rows), ``"peak"`` (largest |tau_i| over the run) or ``"effort"``.
        terminal: Global method's end condition: ``"rest"`` (masses at rest at s = 0 on
            the last row) or ``"free"``.
        global_solver: QP solver of the global method's subproblems: ``"riccati"`` (its
            own structured interior-point solver, :mod:`rrr_pin.redundancy.riccati`) or a
            sparse qpsolvers solver (piqp, clarabel, osqp, proxqp;
            :data:`rrr_pin.redundancy.scp_settings.SOLVER_OPTIONS`).
        max_iterations: Iteration cap of the global method.
        tolerance: Relative objective decrease at which the global method stops [-].
        return_rule: How the per-step methods bring the masses back to rest at s = 0
            between optimised phases: ``"smooth"`` (default: smallest accelerations over
            the whole time to the next optimised phase) or ``"fastest"`` (fewest steps);
            :mod:`rrr_pin.redundancy.returning`.
        stroke: Half-length of the sliders' travel [m]: ``|s_i| <= stroke`` for every
            method; None (default) is the whole track, ``robot.l2``.
    """

    lambda_: float = 0.5
    sdot_max: float = 1.0
    sddot_max: float = 8.0
    baseline: str = "none"
    method: str = "qp"
    solver: str = "closed-form"
    force_weight: float = 0.0
    objective: str = "tracking"
    terminal: str = "rest"
    global_solver: str = "riccati"
    max_iterations: int = 50
    tolerance: float = 1e-5
    return_rule: str = "smooth"
    stroke: Optional[float] = None

    def __post_init__(self) -> None:
        check_fields(self, "redundancy")
        if self.baseline not in ("none", "locked"):
            raise ConfigError(
                f"must be 'none' or 'locked', got {format_value(self.baseline)}",
                key="redundancy.baseline",
            )
        if self.method not in METHODS:
            raise ConfigError(
                f"must be 'qp', 'slsqp' or 'global', got {format_value(self.method)}",
                key="redundancy.method",
            )
        if not isinstance(self.solver, str) or not self.solver:
            raise ConfigError(
                f"must be a solver name, got {format_value(self.solver)}", key="redundancy.solver"
            )
        for key, allowed in (
            ("objective", OBJECTIVES),
            ("terminal", TERMINALS),
            ("return_rule", RETURN_RULES),
        ):
            if getattr(self, key) not in allowed:
                raise ConfigError(
                    f"must be one of {', '.join(map(repr, allowed))}, got "
                    f"{format_value(getattr(self, key))}",
                    key=f"redundancy.{key}",
                )
        if not isinstance(self.global_solver, str) or not self.global_solver:
            raise ConfigError(
                f"must be a solver name, got {format_value(self.global_solver)}",
                key="redundancy.global_solver",
            )
        tol = self.tolerance
        if not (
            isinstance(tol, (int, float))
            and not isinstance(tol, bool)
            and math.isfinite(tol)
            and 0.0 < tol < 1.0
        ):
            raise ConfigError(
                f"must be a number in (0, 1), got {format_value(tol)}", key="redundancy.tolerance"
            )
