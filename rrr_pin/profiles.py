"""Speed and orientation profiles along a path: the arc length as a function of time
(:class:`SpeedProfile`: rest, ramp up, cruise, ramp down, rest) and the platform's
orientation as a function of the arc length (:class:`OrientationProfile`, C2).

:class:`rrr_pin.trajectory.Trajectory` joins a path and the two; the names here are
re-exported there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple, Tuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ConfigError
from .errors import format_value as _fv
from .paths import JOIN_TOL, FloatArray, _local_u

__all__ = [
    "OrientationProfile",
    "ProfilePoint",
    "RAMP_SHAPES",
    "SpeedProfile",
]

#: Speed ramp shapes accepted by :class:`SpeedProfile`.
RAMP_SHAPES: Tuple[str, ...] = ("linear", "quintic")


# ----------------------------------------------------------------------- speed profile


def _ramp_shape(shape: str, x: FloatArray) -> Tuple[FloatArray, FloatArray, FloatArray]:
    """Normalised ramp: integral I(x), speed S(x), slope S'(x) for x in [0, 1].

    S(0) = 0, S(1) = 1 and I(1) = 1/2 for both shapes.
    """
    if shape == "linear":
        return 0.5 * x**2, x, np.ones_like(x)
    # quintic 3-4-5 smootherstep S = 10 x^3 - 15 x^4 + 6 x^5
    x2 = x * x
    integral = x2 * x2 * (2.5 - 3.0 * x + x2)
    speed = x2 * x * (10.0 - 15.0 * x + 6.0 * x2)
    slope = 30.0 * x2 * (1.0 - x) ** 2
    return integral, speed, slope


class ProfilePoint(NamedTuple):
    """Arc length along the path and its time derivatives.

    Attributes:
        u: Arc length [m].
        udot: Path speed [m/s].
        uddot: Path (tangential) acceleration [m/s^2].
    """

    u: FloatArray
    udot: FloatArray
    uddot: FloatArray


@dataclass(frozen=True)
class SpeedProfile:
    """Rest -> ramp up -> cruise -> ramp down -> rest along a path of length L.

    Over ``[0, ramp_time]`` the speed rises from 0 to ``speed``; it stays there until
    ``T - ramp_time`` and falls back to 0 at ``T = L / speed + ramp_time``, where
    ``u = L`` exactly. Each ramp covers the distance ``speed ramp_time / 2``. For
    ``t < 0`` the profile rests at ``u = 0``, for ``t > T`` at ``u = L``.

    Intervals (used for derivatives and phases): ramp up ``[0, ramp_time)``, cruise
    ``[ramp_time, T - ramp_time)``, ramp down ``[T - ramp_time, T]``, rest otherwise.

    Attributes:
        length: Path length L [m].
        speed: Cruise speed v [m/s].
        ramp_time: Ramp duration [s].
        shape: ``"linear"`` (constant acceleration v / ramp_time) or ``"quintic"``
            (speed = v S(t / ramp_time), S the 3-4-5 smootherstep polynomial).
        key: Configuration key named when L is too short for the two ramps.

    Raises:
        ConfigError: Non-positive values, unknown shape, or ``L < speed ramp_time``.
    """

    length: float
    speed: float
    ramp_time: float
    shape: str = "linear"
    key: str = field(default="trajectory.side", compare=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("length", "speed", "ramp_time"):
            value = getattr(self, name)
            if not (
                isinstance(value, (int, float, np.floating)) and math.isfinite(value) and value > 0
            ):
                raise ConfigError(
                    f"speed profile {name} must be a finite number > 0, got {_fv(value)}"
                )
            object.__setattr__(self, name, float(value))
        if not math.isfinite(self.length / self.speed + self.ramp_time):
            raise ConfigError(
                f"the motion's duration overflows (path {_fv(self.length)} m at "
                f"{_fv(self.speed)} m/s)",
                key=self.key,
            )
        if self.shape not in RAMP_SHAPES:
            raise ConfigError(
                f"must be 'linear' or 'quintic', got {_fv(self.shape)}", key="trajectory.ramp"
            )
        if self.length < 2.0 * self.ramp_distance * (1.0 - 1e-12):
            raise ConfigError(
                f"path length {self.length:.6g} m is shorter than the two speed ramps "
                f"(2 * speed * ramp_time / 2 = {2.0 * self.ramp_distance:.6g} m)",
                key=self.key,
            )

    @property
    def ramp_distance(self) -> float:
        """Distance covered by one ramp, speed ramp_time / 2 [m]."""
        return 0.5 * self.speed * self.ramp_time

    @property
    def duration(self) -> float:
        """End of the motion T = L / speed + ramp_time [s]."""
        return self.length / self.speed + self.ramp_time

    @property
    def cruise_end(self) -> float:
        """Start of the ramp down T - ramp_time [s]."""
        return self.duration - self.ramp_time

    @property
    def peak_acceleration(self) -> float:
        """Largest |uddot| [m/s^2]: v / ramp_time (linear) or 15/8 v / ramp_time (quintic)."""
        return self.speed / self.ramp_time * (1.0 if self.shape == "linear" else 1.875)

    def evaluate(self, t: ArrayLike) -> ProfilePoint:
        """Exact ``u``, ``udot``, ``uddot`` at time ``t`` (vectorised).

        Args:
            t: Time [s], scalar or array.

        Returns:
            :class:`ProfilePoint` of arrays of the shape of ``t`` [m, m/s, m/s^2].

        Raises:
            ValueError: ``t`` is not finite.
        """
        tt = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(tt)):
            raise ValueError("time t must be finite")
        v, tr, L, T = self.speed, self.ramp_time, self.length, self.duration
        t_down = self.cruise_end
        u = np.zeros_like(tt)
        ud = np.zeros_like(tt)
        udd = np.zeros_like(tt)
        up = (tt >= 0.0) & (tt < tr)
        cruise = (tt >= tr) & (tt < t_down)
        down = (tt >= t_down) & (tt <= T)
        after = tt > T
        if np.any(up):
            i, s, ds = _ramp_shape(self.shape, tt[up] / tr)
            u[up], ud[up], udd[up] = v * tr * i, v * s, v / tr * ds
        u[cruise] = self.ramp_distance + v * (tt[cruise] - tr)
        ud[cruise] = v
        if np.any(down):
            i, s, ds = _ramp_shape(self.shape, np.clip((T - tt[down]) / tr, 0.0, 1.0))
            u[down], ud[down], udd[down] = L - v * tr * i, v * s, -v / tr * ds
        u[after] = L
        return ProfilePoint(u, ud, udd)

    def in_ramp(self, t: ArrayLike) -> NDArray[np.bool_]:
        """True where ``t`` [s] lies in a ramp, ``[0, ramp_time)`` or ``[T - ramp_time, T]``."""
        tt = np.asarray(t, dtype=float)
        return ((tt >= 0.0) & (tt < self.ramp_time)) | (
            (tt >= self.cruise_end) & (tt <= self.duration)
        )

    def time_at(self, u: float) -> float:
        """Time [s] at which the arc length reaches ``u`` [m] (inverse of u(t)).

        Args:
            u: Arc length in [0, L] [m].

        Returns:
            The unique t in [0, T] with u(t) = u (bisection to machine precision in the
            ramps, closed form in the cruise).

        Raises:
            ValueError: ``u`` outside [0, L].
        """
        uu = float(_local_u(u, self.length, JOIN_TOL))
        d = self.ramp_distance
        if d <= uu <= self.length - d:
            return self.ramp_time + (uu - d) / self.speed
        lo, hi = (0.0, self.ramp_time) if uu < d else (self.cruise_end, self.duration)
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if mid <= lo or mid >= hi:
                break
            if float(self.evaluate(mid).u) < uu:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)


# ------------------------------------------------------------------ orientation profile


def _smootherstep(x: FloatArray) -> Tuple[FloatArray, FloatArray, FloatArray]:
    """sigma(x) = 10 x^3 - 15 x^4 + 6 x^5 and its first two derivatives, x in [0, 1].

    sigma' and sigma'' vanish at both ends, so a chain of such blends (and constants) is C2.
    """
    x2 = x * x
    return (
        x2 * x * (10.0 - 15.0 * x + 6.0 * x2),
        30.0 * x2 * (1.0 - x) ** 2,
        60.0 * x * (1.0 - x) * (1.0 - 2.0 * x),
    )


@dataclass(frozen=True)
class OrientationProfile:
    """Platform orientation as a function of the arc length, phi(u), C2.

    On ``[breaks[j], breaks[j+1]]`` phi goes from ``values[j]`` to ``values[j+1]`` on the
    3-4-5 smootherstep of ``x = (u - breaks[j]) / (breaks[j+1] - breaks[j])``; an interval
    with equal end values is constant. dphi/du and d2phi/du2 vanish at every break, so the
    profile is C2 whatever the values. Values are taken literally (no wrapping to
    (-pi, pi]): from 3 to -3 rad the platform turns by -6 rad.

    Attributes:
        breaks: Increasing arc lengths, the first 0 [m].
        values: phi at each break [rad].

    Raises:
        ConfigError: Fewer than two breaks, non-increasing breaks, lengths differ, or
            non-finite numbers.
    """

    breaks: Tuple[float, ...]
    values: Tuple[float, ...]

    def __post_init__(self) -> None:
        b = np.asarray(self.breaks, dtype=float)
        v = np.asarray(self.values, dtype=float)
        if (
            b.ndim != 1
            or b.shape != v.shape
            or b.size < 2
            or not np.all(np.isfinite(b))
            or not np.all(np.isfinite(v))
            or np.any(np.diff(b) <= 0.0)
        ):
            raise ConfigError(
                f"orientation profile needs >= 2 increasing finite breaks and "
                f"as many finite values, got {_fv(self.breaks)}, {_fv(self.values)}"
            )
        object.__setattr__(self, "breaks", tuple(float(x) for x in b))
        object.__setattr__(self, "values", tuple(float(x) for x in v))

    @property
    def length(self) -> float:
        """Arc length covered [m]."""
        return self.breaks[-1]

    def evaluate(self, u: ArrayLike) -> Tuple[FloatArray, FloatArray, FloatArray]:
        """phi, dphi/du and d2phi/du2 at arc length ``u`` (vectorised).

        Args:
            u: Arc length in [0, length] [m].

        Returns:
            Three arrays of the shape of ``u`` [rad, rad/m, rad/m^2].
        """
        uu = _local_u(u, self.length, JOIN_TOL)
        b = np.asarray(self.breaks)
        v = np.asarray(self.values)
        j = np.clip(np.searchsorted(b, uu, side="right") - 1, 0, b.size - 2)
        h = b[j + 1] - b[j]
        x = np.clip((uu - b[j]) / h, 0.0, 1.0)
        delta = v[j + 1] - v[j]
        sig, dsig, ddsig = _smootherstep(x)
        return v[j] + delta * sig, delta * dsig / h, delta * ddsig / h**2

    def turning(self, u: ArrayLike) -> NDArray[np.bool_]:
        """True where ``u`` [m] lies inside an interval whose end values differ."""
        uu = _local_u(u, self.length, JOIN_TOL)
        b = np.asarray(self.breaks)
        v = np.asarray(self.values)
        j = np.clip(np.searchsorted(b, uu, side="right") - 1, 0, b.size - 2)
        return v[j + 1] != v[j]
