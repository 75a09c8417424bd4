"""Parameters of ``rrr-pin track``: the controller's gains, the actuators' limits, the
integrator's substeps, and the check that RK4 can simulate the gains stably.

The gains' defaults and the stability bound are explained in :mod:`rrr_pin.tracking`
(sections *Gains* and *Stability*).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Optional, Tuple

import numpy as np

from .errors import ConfigError, format_value
from .simulation import DEFAULT_SUBSTEPS

__all__ = [
    "DEFAULT_BANDWIDTH_HZ",
    "DEFAULT_DAMPING",
    "DEFAULT_KD",
    "DEFAULT_KP",
    "RK4_REAL_LIMIT",
    "SAT_TOL",
    "TrackingParams",
    "check_gains",
    "gains_stable",
    "stable_kp_range",
]

#: Closed-loop bandwidth of the default gains [Hz].
DEFAULT_BANDWIDTH_HZ = 10.0
#: Damping ratio of the default gains [-].
DEFAULT_DAMPING = 1.0
#: Default proportional gain omega^2 [1/s^2] (see the module docstring).
DEFAULT_KP = (2.0 * math.pi * DEFAULT_BANDWIDTH_HZ) ** 2
#: Default derivative gain 2 zeta omega [1/s].
DEFAULT_KD = 2.0 * DEFAULT_DAMPING * 2.0 * math.pi * DEFAULT_BANDWIDTH_HZ
#: A torque is saturated when |command| >= tau_max (1 - SAT_TOL) (round-off of the clip).
SAT_TOL = 1e-12


@dataclasses.dataclass(frozen=True)
class TrackingParams:
    """Controller, actuator limits and integration settings.

    Attributes:
        tau_max: Base torque limit, > 0 [N m] (each actuator: |tau_i| <= tau_max).
        kp: Proportional gain, >= 0 [1/s^2] (acceleration per unit error, scaled by the
            actuated-joint inertia).
        kd: Derivative gain, >= 0 [1/s].
        f_max: Slider force limit, > 0 [N], or None (unlimited).
        substeps: RK4 substeps per dt (as ``validate --substeps``).

    Raises:
        ConfigError: A value out of range (naming its command-line flag).
    """

    tau_max: float
    kp: float = DEFAULT_KP
    kd: float = DEFAULT_KD
    f_max: Optional[float] = None
    substeps: int = DEFAULT_SUBSTEPS

    def __post_init__(self) -> None:
        def check(name: str, value: Any, strict: bool) -> None:
            ok = isinstance(value, (int, float, np.floating)) and not isinstance(value, bool)
            ok = ok and math.isfinite(value) and (value > 0 if strict else value >= 0)
            if not ok:
                raise ConfigError(
                    f"must be a finite number {'>' if strict else '>='} 0, got "
                    f"{format_value(value)}",
                    key="--" + name.replace("_", "-"),
                )

        check("tau_max", self.tau_max, True)
        check("kp", self.kp, False)
        check("kd", self.kd, False)
        if self.f_max is not None:
            check("f_max", self.f_max, True)
        if not (
            isinstance(self.substeps, (int, np.integer))
            and not isinstance(self.substeps, bool)
            and self.substeps >= 1
        ):
            raise ConfigError(
                f"must be an integer >= 1, got {format_value(self.substeps)}", key="--substeps"
            )


# ---------------------------------------------------------------------------------------
# stability of the gains under the integrator

#: Left end of RK4's stability interval on the negative real axis: the real root of
#: 1 + z/2 + z^2/6 + z^3/24 (|R(z)| = 1 with R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24).
RK4_REAL_LIMIT = float(
    min(r.real for r in np.roots([1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0]) if abs(r.imag) < 1e-12)
)


def _rk4_amplification(z: np.ndarray) -> np.ndarray:
    """|R(z)| of classical RK4 (the factor of one step on y' = lambda y, z = h lambda)."""
    return np.abs(1.0 + z + z * z / 2.0 + z**3 / 6.0 + z**4 / 24.0)


def gains_stable(kp: float, kd: float, h: float) -> bool:
    """Whether RK4 with step ``h`` keeps the controlled error dynamics bounded.

    Without saturation the computed-torque law makes every actuated error obey
    ``e'' + kd e' + kp e = 0`` (module docstring), whatever the robot: its poles are
    the roots lambda of ``lambda^2 + kd lambda + kp``, and RK4 (the controller evaluated
    at every stage) multiplies each mode by R(h lambda) per substep. The simulation is
    stable when both |R(h lambda)| <= 1; saturation only lowers the feedback.

    Args:
        kp: Proportional gain [1/s^2].
        kd: Derivative gain [1/s].
        h: Largest substep [s].
    """
    lam = np.roots([1.0, float(kd), float(kp)])
    return bool(np.all(_rk4_amplification(h * lam) <= 1.0 + 1e-12))


def stable_kp_range(kd: float, h: float) -> Optional[Tuple[float, float]]:
    """The proportional gains [1/s^2] that :func:`gains_stable` accepts at ``kd``, ``h``.

    Below ``kd^2 / 4`` the poles are real, in [-kd, 0]: the larger one in magnitude,
    (kd + sqrt(kd^2 - 4 kp)) / 2, must stay within c = |RK4_REAL_LIMIT| / h, i.e.
    ``kp >= c kd - c^2`` (no gain when kd > 2c). Above, the poles run up the vertical
    line Re(h lambda) = -kd h / 2, which leaves RK4's region once: the upper end is
    found by bisection (to 1e-12 relative).

    Returns:
        ``(kp_low, kp_high)``, or None when no kp is stable at this kd.
    """
    c = -RK4_REAL_LIMIT / h
    if kd > 2.0 * c * (1.0 + 1e-12):
        return None
    low = max(0.0, c * kd - c * c)
    lo = max(low, 0.25 * kd * kd)
    hi = max(2.0 * lo, 16.0 / (h * h))
    while gains_stable(hi, kd, h):  # pragma: no cover - 16 / h^2 is past the region
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if gains_stable(mid, kd, h):
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * hi:
            break
    return low, lo


def check_gains(
    params: TrackingParams, dt: Optional[float] = None, h: Optional[float] = None
) -> None:
    """Refuse gains that the integrator cannot simulate stably (:func:`gains_stable`).

    Args:
        params: Gains and substeps.
        dt: The run's time step [s] (needed when ``h`` is not given).
        h: Largest substep [s] (default ``dt / params.substeps``, the largest substep
            :func:`~rrr_pin.simulation.build_schedule` makes).

    Raises:
        ConfigError: Unstable gains, naming ``--kp`` (with the stable range at this kd
            and the substeps that would make them stable) or ``--kd`` (no stable kp).
    """
    if h is None:
        if dt is None:
            raise ValueError("check_gains needs dt or h")
        step = float(dt) / int(params.substeps)
    else:
        step = float(h)
    kp, kd = float(params.kp), float(params.kd)
    if gains_stable(kp, kd, step):
        return
    if h is None:
        at = (
            f"the RK4 integrator's substep h = dt / substeps = {step * params.substeps:.6g} s / "
            f"{int(params.substeps)} = {step:.4g} s"
        )
    else:
        at = f"the RK4 integrator's largest substep h = {step:.4g} s"
    span = step * int(params.substeps)  # h at other substeps: span / substeps
    need = None
    for n in (2**k for k in range(31)):  # smallest substeps that would be stable
        if n > params.substeps and gains_stable(kp, kd, span / n):
            lo, hi = int(params.substeps), n
            while hi - lo > 1:
                mid = (lo + hi) // 2
                lo, hi = (lo, mid) if gains_stable(kp, kd, span / mid) else (mid, hi)
            need = hi
            break
    more = "" if need is None else f", or --substeps {need} or more"
    rng = stable_kp_range(kd, step)
    if rng is None:
        raise ConfigError(
            f"{kd:.6g} 1/s makes the closed-loop simulation unstable at {at}: no kp is "
            f"stable unless kd <= {-2.0 * RK4_REAL_LIMIT / step:.4g} 1/s{more}",
            key="--kd",
        )
    raise ConfigError(
        f"{kp:.6g} 1/s^2 (with --kd {kd:.6g} 1/s) makes the closed-loop simulation "
        f"unstable at {at}: at this kd, kp must be in [{rng[0]:.4g}, {rng[1]:.4g}] "
        f"1/s^2{more}",
        key="--kp",
    )
