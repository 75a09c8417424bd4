"""Return of the sliding masses to s = 0 on a quintic (3-4-5 family) between corners.

The paper steers the masses back to their initial position with a 3-4-5 polynomial once
the end effector stops accelerating. Here the quintic starts from whatever (s, sd, sdd)
the masses have and ends at rest at s = 0 with zero acceleration; its duration is the
shortest multiple of dt for which the limits hold along it (checked on a fine grid and,
at the step times, with the room to brake of :mod:`rrr_pin.redundancy.limits`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import InfeasibleLimitsError
from .limits import room_to_brake

#: Sub-samples per step at which the limits are checked along a candidate quintic.
CHECK_SUBSAMPLES = 8
#: Points of the coarse first check of a candidate duration.
COARSE_POINTS = 33
#: Candidate durations checked together on the coarse grid.
CHUNK = 256
#: Longest return considered [s] before the limits are declared infeasible.
MAX_RETURN_TIME = 10.0


class ReturnPlan(NamedTuple):
    """A quintic per slider from (s0, v0, a0) at t0 to rest at 0 at t0 + duration.

    Attributes:
        t0: Start time [s].
        duration: Duration [s].
        coeffs: (3, 6) polynomial coefficients in tau = t - t0, lowest order first.
    """

    t0: float
    duration: float
    coeffs: np.ndarray

    def evaluate(self, t: float):
        """(s, sd, sdd) of the three sliders at time t [s]; at rest at 0 after the end."""
        tau = min(max(t - self.t0, 0.0), self.duration)
        if t - self.t0 >= self.duration:
            z = np.zeros(3)
            return z, z.copy(), z.copy()
        c = self.coeffs
        p = np.array([1.0, tau, tau**2, tau**3, tau**4, tau**5])
        dp = np.array([0.0, 1.0, 2 * tau, 3 * tau**2, 4 * tau**3, 5 * tau**4])
        ddp = np.array([0.0, 0.0, 2.0, 6 * tau, 12 * tau**2, 20 * tau**3])
        return c @ p, c @ dp, c @ ddp

    def done(self, t: float) -> bool:
        """Whether the masses are back at rest at time t [s]."""
        return t - self.t0 >= self.duration


def _eval(c: np.ndarray, tau: np.ndarray):
    """Positions, velocities, accelerations (len(tau), 3) of quintics c (3, 6) at tau."""
    one, zero = np.ones_like(tau), np.zeros_like(tau)
    P = np.column_stack([one, tau, tau**2, tau**3, tau**4, tau**5])
    dP = np.column_stack([zero, one, 2 * tau, 3 * tau**2, 4 * tau**3, 5 * tau**4])
    ddP = np.column_stack([zero, zero, 2 * one, 6 * tau, 12 * tau**2, 20 * tau**3])
    return P @ c.T, dP @ c.T, ddP @ c.T


def _within_limits(c, tau, l2, sdot_max, sddot_max, tol) -> bool:
    s, sd, sdd = _eval(c, tau)
    return bool(np.max(np.abs(s)) <= l2 + tol and np.max(np.abs(sd)) <= sdot_max + tol
                and np.max(np.abs(sdd)) <= sddot_max + tol)


def _coarse_ok(s0, v0, a0, T: np.ndarray, x: np.ndarray, l2, sdot_max, sddot_max,
               tol) -> np.ndarray:
    """For each duration T (M,), whether the limits hold at the points x T (x in [0, 1])."""
    s0, v0, a0 = (np.asarray(v, float)[None, None, :] for v in (s0, v0, a0))
    T = T[:, None, None]
    x = x[None, :, None]
    # normalised quintic: s(x) = s0 + v0 T x + a0 T^2 x^2 / 2 + c3 T^3 x^3 + ...
    k3 = (-20 * s0 - 12 * v0 * T - 3 * a0 * T**2) / 2
    k4 = (30 * s0 + 16 * v0 * T + 3 * a0 * T**2) / 2
    k5 = (-12 * s0 - 6 * v0 * T - a0 * T**2) / 2
    s = s0 + v0 * T * x + a0 * T**2 * x**2 / 2 + k3 * x**3 + k4 * x**4 + k5 * x**5
    sd = (v0 * T + a0 * T**2 * x + 3 * k3 * x**2 + 4 * k4 * x**3 + 5 * k5 * x**4) / T
    sdd = (a0 * T**2 + 6 * k3 * x + 12 * k4 * x**2 + 20 * k5 * x**3) / T**2
    return ((np.abs(s).max(axis=(1, 2)) <= l2 + tol)
            & (np.abs(sd).max(axis=(1, 2)) <= sdot_max + tol)
            & (np.abs(sdd).max(axis=(1, 2)) <= sddot_max + tol))


def quintic_coeffs(s0: np.ndarray, v0: np.ndarray, a0: np.ndarray, T: float) -> np.ndarray:
    """Coefficients (3, 6) of the quintic from (s0, v0, a0) to (0, 0, 0) in time T [s]."""
    s0, v0, a0 = (np.asarray(x, float) for x in (s0, v0, a0))
    c3 = (-20 * s0 - 12 * v0 * T - 3 * a0 * T**2) / (2 * T**3)
    c4 = (30 * s0 + 16 * v0 * T + 3 * a0 * T**2) / (2 * T**4)
    c5 = (-12 * s0 - 6 * v0 * T - a0 * T**2) / (2 * T**5)
    return np.stack([s0, v0, a0 / 2, c3, c4, c5], axis=1)


def plan_return(t0: float, s0: np.ndarray, v0: np.ndarray, a0: np.ndarray, l2: float,
                sdot_max: float, sddot_max: float, dt: float) -> ReturnPlan:
    """Shortest quintic return (a multiple of dt) that respects every limit.

    The quintic starts with acceleration ``a0`` (continuous with the previous step). When
    no such quintic exists (a mass at its speed limit and still accelerating outward
    cannot continue with a0 without exceeding it), it starts with zero acceleration
    instead: the step before held a constant acceleration over [t0 - dt, t0), so the
    acceleration at t0 is a free choice either way.

    Raises:
        InfeasibleLimitsError: No duration up to :data:`MAX_RETURN_TIME` works.
    """
    try:
        return _plan_return(t0, s0, v0, a0, l2, sdot_max, sddot_max, dt)
    except InfeasibleLimitsError:
        if not np.any(np.asarray(a0) != 0.0):
            raise
        return _plan_return(t0, s0, v0, np.zeros(3), l2, sdot_max, sddot_max, dt)


def _plan_return(t0: float, s0: np.ndarray, v0: np.ndarray, a0: np.ndarray, l2: float,
                 sdot_max: float, sddot_max: float, dt: float) -> ReturnPlan:
    tol = 1e-12
    m_max = int(np.ceil(MAX_RETURN_TIME / dt))
    coarse = np.linspace(0.0, 1.0, COARSE_POINTS)
    for first in range(1, m_max + 1, CHUNK):
        ms = np.arange(first, min(first + CHUNK, m_max + 1))
        # a cheap rejection of a whole chunk of durations on a coarse grid first (a
        # violation there is final) ...
        for m in ms[_coarse_ok(s0, v0, a0, ms * dt, coarse, l2, sdot_max, sddot_max, tol)]:
            T = float(m) * dt
            c = quintic_coeffs(s0, v0, a0, T)
            # ... then the full check on CHECK_SUBSAMPLES points per step
            tau = np.linspace(0.0, T, int(m) * CHECK_SUBSAMPLES + 1)
            if not _within_limits(c, tau, l2, sdot_max, sddot_max, tol):
                continue
            # at the step times: room to brake, so an interruption by the next corner
            # is safe
            s, sd, _ = _eval(c, tau[::CHECK_SUBSAMPLES])
            if np.all(room_to_brake(s, sd, l2, sddot_max, dt) >= -tol):
                return ReturnPlan(t0, T, c)
    raise InfeasibleLimitsError(
        f"t = {t0:.6g} s: the sliding masses cannot return to s = 0 within "
        f"{MAX_RETURN_TIME:g} s under sdot_max = {sdot_max:g} m/s, "
        f"sddot_max = {sddot_max:g} m/s^2 and |s| <= {l2:g} m")
