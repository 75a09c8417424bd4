"""The paper's own redundancy resolution (equations 21-24), as the reference method.

Per optimised step, scipy's SLSQP minimises ``sum_i (tau_i - lambda taubar_i)^2`` with the
torques from the full inverse dynamics at each evaluation and its gradients by finite
differences, like the paper's fmincon. The paper's variable is the slider position; with
the run's motion law (the acceleration of row k held over ``[t_k, t_k + dt]``) choosing
the next row's positions ``s_k+1 = s_k + sd_k dt + sdd_k dt^2 / 2`` is choosing this row's
accelerations ``sdd_k`` (an affine map), so SLSQP works on ``z = sdd_k`` (the position
scaled by 2 / dt^2 about its zero-acceleration prediction: without the scaling its
finite-difference gradients and tolerances are off by dt^-2 = 4e4) and the row is
``(s_k, sd_k, sdd_k)`` as in every other method. The limits (eqs. 22-24) bound the next
row: ``|s_k+1| <= l2``, ``|sd_k+1| <= sdot_max`` and ``|sdd_k| <= sddot_max``, with the
same room to brake as the QP (:func:`rrr_pin.redundancy.limits.slider_bounds`), so both
methods solve the same step problem and differ only in the solver.

The full model is the mechanism's (:meth:`Mechanism.row_dynamics
<rrr_pin.mechanism.Mechanism.row_dynamics>`: the 3-RRR's per-call Pinocchio model, by
default the closed-loop inverse dynamics of the mechanism's tree); a mechanism without
one is refused (:func:`slsqp_stepper`).
"""

from __future__ import annotations

from typing import Any, Callable, List, Sequence, Tuple

import numpy as np
from scipy.optimize import minimize

from ..errors import ConfigError, MechanismError, format_value
from .qp import StepStats, count_active, row_bounds

__all__ = [
    "SLSQPStepper",
    "SLSQP_FTOL",
    "SLSQP_MAXITER",
    "slsqp_stepper",
]


#: SLSQP settings: objective tolerance [(N m)^2] and iteration cap.
SLSQP_FTOL = 1e-12
SLSQP_MAXITER = 200


class SLSQPStepper:
    """Per-step SLSQP on the full inverse dynamics with finite-difference gradients.

    Args:
        dynamics: The 3-RRR's inverse dynamics (:meth:`step`), or None for a stepper
            that is handed each row's efforts (:meth:`solve`).
        red: Redundancy settings.
        l2: Track half-length [m].
        dt: Time step [s].
    """

    def __init__(self, dynamics, red, l2: float, dt: float):
        self.dyn = dynamics
        self.red = red
        self.l2 = l2
        self.dt = dt
        self.stats = StepStats()

    def step(
        self,
        t: float,
        s: Sequence[float],
        sd: Sequence[float],
        pose,
        twist,
        acc,
        kin,
        taubar: Sequence[float],
    ) -> List[float]:
        """Slider accelerations [m/s^2] of the 3-RRR's row at time t [s] from its state
        (s, sd) and platform motion (``kin``: its leg kinematics)."""
        dyn = self.dyn
        s_arr, sd_arr = np.asarray(s, float), np.asarray(sd, float)

        def torques(z: np.ndarray) -> np.ndarray:
            return dyn.inverse_dynamics(pose, twist, acc, s_arr, sd_arr, z, kin=kin).tau

        return self.solve(s, sd, torques, taubar)

    def solve(
        self,
        s: Sequence[float],
        sd: Sequence[float],
        torques: Callable[[np.ndarray], np.ndarray],
        taubar: Sequence[float],
    ) -> List[float]:
        """Slider accelerations [m/s^2] of a row at slider state (s, sd) [m, m/s].

        Args:
            s: Slider positions [m].
            sd: Slider speeds [m/s].
            torques: ``torques(sdd) -> tau`` (actuated,) [N m] of the row, by the full
                model at each call.
            taubar: The row's baseline torques [N m].
        """
        red, st = self.red, self.stats
        lam = red.lambda_
        lb, ub, lbk, ubk = row_bounds(s, sd, self.l2, red.sdot_max, red.sddot_max, self.dt, st)
        target = lam * np.asarray(taubar, float)
        if all(lo == hi for lo, hi in zip(lb, ub, strict=True)):
            u = list(lb)
        else:

            def objective(z: np.ndarray) -> float:
                return float(np.sum((torques(z) - target) ** 2))

            res = minimize(
                objective,
                np.clip(np.zeros(len(lb)), lb, ub),
                method="SLSQP",
                bounds=list(zip(lb, ub, strict=True)),
                options={"ftol": SLSQP_FTOL, "maxiter": SLSQP_MAXITER},
            )
            if not res.success:
                st.failures += 1
            u = [min(max(float(x), lo), hi) for x, lo, hi in zip(res.x, lb, ub, strict=True)]
        count_active(u, lb, ub, lbk, ubk, st)
        return u


def slsqp_stepper(
    ctx: Any, method: str = "slsqp"
) -> Tuple[Callable[[int, List[float], List[float]], List[float]], StepStats]:
    """(step function ``step(k, s, sd) -> sdd``, its statistics) of a run's per-step SLSQP.

    Every mechanism evaluates its :meth:`~rrr_pin.mechanism.Mechanism.row_dynamics` (on
    its own model ``ctx.dyn`` when the run built one: :meth:`Mechanism.full_model
    <rrr_pin.mechanism.Mechanism.full_model>`), of whose efforts the first ``actuated``
    are the torques.

    Args:
        ctx: The run's :class:`~rrr_pin.redundancy.planner.PlanContext`.
        method: The method's name, in a refusal.

    Raises:
        ConfigError: The mechanism has no full inverse dynamics (key
            ``redundancy.method``).
    """
    red, dt, rows, robot = ctx.config.redundancy, ctx.config.trajectory.dt, ctx.rows, ctx.robot
    taubar = rows.taubar.tolist()
    try:
        dynamics = robot.row_dynamics(rows, ctx.dyn)
    except MechanismError as e:
        raise ConfigError(
            f"method {format_value(method)} plans the mechanisms that give their full "
            f"inverse dynamics: {e}; mechanism {format_value(robot.kind)} plans with "
            "method 'qp'",
            key="redundancy.method",
        ) from e
    generic = SLSQPStepper(None, red, ctx.stroke, dt)
    n_act = robot.sizes.actuated

    def step_any(k: int, s: List[float], sd: List[float]) -> List[float]:
        efforts = dynamics(k, s, sd)
        return generic.solve(s, sd, lambda z: efforts(z)[:n_act], taubar[k])

    return step_any, generic.stats
