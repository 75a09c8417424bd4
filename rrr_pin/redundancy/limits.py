"""Slider limits as bounds on the next slider acceleration.

The sliders move with piecewise-constant acceleration ``u`` over each step of length
``dt`` (exact integration: ``s' = s + sd dt + u dt^2 / 2``, ``sd' = sd + u dt``). Three
limits apply: ``|u| <= a`` (a = sddot_max), ``|sd'| <= v`` (v = sdot_max) and the track
``|s| <= l2`` *with room to brake*: from the next state the mass must be able to stop
before the track end with ``|u| <= a``. With the braking policy "full deceleration, and
in the last step the exact deceleration that stops at the step's end", the distance
covered from speed ``w >= 0`` is the discrete stopping distance

    D(w) = dt [ (n + 1/2) w - a dt n (n + 1) / 2 ],   n = floor(w / (a dt)),

which is convex, piecewise linear, and satisfies ``D(w) = s' - s + D(w')`` along that
policy exactly. So the set ``s + D(max(sd, 0)) <= l2`` (and its mirror image) is
invariant: whenever a state is inside it, the braking action keeps it inside, and the
three limits define a non-empty interval ``lb <= u <= ub`` at every step.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Tuple

import numpy as np

__all__ = [
    "LIMIT_NAMES",
    "ROUND_OFF_GAP",
    "StepBounds",
    "admissible",
    "braking_action",
    "integrate",
    "room_to_brake",
    "slider_bounds",
    "step_bounds",
    "stopping_distance",
    "stopping_distances",
]


#: Names of the limits, in the order used by :class:`StepBounds`.
LIMIT_NAMES = ("sddot_max", "sdot_max", "position")


def stopping_distance(w: float, a: float, dt: float) -> float:
    """Discrete stopping distance D(w) [m] from speed ``w`` >= 0 [m/s] (module docstring)."""
    if w <= 0.0:
        return 0.0
    n = math.floor(w / (a * dt))
    return dt * ((n + 0.5) * w - a * dt * n * (n + 1) / 2.0)


def stopping_distances(w: np.ndarray, a: float, dt: float) -> np.ndarray:
    """Vectorised :func:`stopping_distance` (0 for w <= 0)."""
    w = np.maximum(np.asarray(w, float), 0.0)
    n = np.floor(w / (a * dt))
    return dt * ((n + 0.5) * w - a * dt * n * (n + 1) / 2.0)


def room_to_brake(s: np.ndarray, sd: np.ndarray, l2: float, a: float, dt: float) -> np.ndarray:
    """Signed margin [m] of the invariant set: ``l2 - max(s + D(sd+), -s + D(sd-))``.

    Non-negative exactly when the masses can still stop inside the track.
    """
    s = np.asarray(s, float)
    sd = np.asarray(sd, float)
    up = s + stopping_distances(sd, a, dt)
    down = -s + stopping_distances(-sd, a, dt)
    return l2 - np.maximum(up, down)


def _upper_position_bound(s: float, sd: float, l2: float, a: float, dt: float) -> float:
    """Largest u with s' + D(max(sd', 0)) <= l2."""
    # In terms of w = sd': g(w) = s + (sd + w) dt / 2 + D(max(w, 0)), increasing in w.
    room = l2 - s - sd * dt / 2.0
    if room < 0.0:
        w = 2.0 * (l2 - s) / dt - sd  # the mass must move back: g linear for w <= 0
    else:
        # g at w = n a dt is s + sd dt / 2 + a dt^2 n (n + 1) / 2: the last n below l2.
        R = 2.0 * room / (a * dt * dt)
        n = math.floor((-1.0 + math.sqrt(1.0 + 4.0 * R)) / 2.0)
        while n * (n + 1) > R:  # guard the float floor
            n -= 1
        while (n + 1) * (n + 2) <= R:
            n += 1
        w = (room + a * dt * dt * n * (n + 1) / 2.0) / (dt * (n + 1))
    return (w - sd) / dt


def _surely_clear(s: float, sd: float, l2: float, a: float, dt: float) -> bool:
    """Whether full acceleration +a keeps the room to brake with a margin, so the position
    bound exceeds a and need not be computed: with ``w = (n + f) a dt``,
    ``D(w) = w^2 / (2 a) + a dt^2 f (1 - f) / 2 <= w^2 / (2 a) + a dt^2 / 8``."""
    w = sd + a * dt
    s_next = s + sd * dt + 0.5 * a * dt * dt
    reach = s_next + (w * w / (2.0 * a) + a * dt * dt / 8.0 if w > 0.0 else 0.0)
    return reach <= l2 * (1.0 - 1e-9)


class StepBounds(NamedTuple):
    """Bounds on the slider accelerations of one step.

    Attributes:
        lb: Lower bounds [m/s^2], one per slider.
        ub: Upper bounds [m/s^2], one per slider.
        lb_kind: Index into :data:`LIMIT_NAMES` of the limit giving each lower bound.
        ub_kind: Same for the upper bounds.
    """

    lb: np.ndarray
    ub: np.ndarray
    lb_kind: np.ndarray
    ub_kind: np.ndarray


def step_bounds(
    s: np.ndarray, sd: np.ndarray, l2: float, sdot_max: float, sddot_max: float, dt: float
) -> StepBounds:
    """Interval of slider accelerations that keeps every limit at the next step.

    Args:
        s: Slider positions [m], one per slider.
        sd: Slider velocities [m/s], one per slider.
        l2: Track half-length [m].
        sdot_max: Speed limit [m/s].
        sddot_max: Acceleration limit [m/s^2].
        dt: Time step [s].

    Returns:
        Bounds and which limit sets each. ``lb > ub`` only for a state outside the
        invariant set (see module docstring), or by round-off on its boundary, where the
        braking action is the one admissible acceleration; see :func:`admissible`.
    """
    lb, ub, lbk, ubk = [], [], [], []
    for si, vi in zip(np.asarray(s, float).tolist(), np.asarray(sd, float).tolist(), strict=True):
        lo, hi, k_lo, k_hi = slider_bounds(si, vi, l2, sdot_max, sddot_max, dt)
        ub.append(hi)
        ubk.append(k_hi)
        lb.append(lo)
        lbk.append(k_lo)
    return StepBounds(np.array(lb), np.array(ub), np.array(lbk), np.array(ubk))


def slider_bounds(
    s: float, sd: float, l2: float, sdot_max: float, sddot_max: float, dt: float
) -> Tuple[float, float, int, int]:
    """:func:`step_bounds` of one slider in scalar arithmetic (the per-step hot loop).

    Args:
        s: Position [m].
        sd: Velocity [m/s].
        l2: Track half-length [m].
        sdot_max: Speed limit [m/s].
        sddot_max: Acceleration limit [m/s^2].
        dt: Time step [s].

    Returns:
        ``(lb, ub, lb_kind, ub_kind)``: the interval [m/s^2] and the index into
        :data:`LIMIT_NAMES` of the limit setting each end (the first one on ties).
    """
    a = sddot_max
    hi, k_hi = a, 0
    x = (sdot_max - sd) / dt
    if x < hi:
        hi, k_hi = x, 1
    if not _surely_clear(s, sd, l2, a, dt):
        x = _upper_position_bound(s, sd, l2, a, dt)
        if x < hi:
            hi, k_hi = x, 2
    lo, k_lo = -a, 0
    x = (-sdot_max - sd) / dt
    if x > lo:
        lo, k_lo = x, 1
    if not _surely_clear(-s, -sd, l2, a, dt):
        x = -_upper_position_bound(-s, -sd, l2, a, dt)
        if x > lo:
            lo, k_lo = x, 2
    return lo, hi, k_lo, k_hi


#: Gap [relative to sddot_max] below which lb > ub is round-off on the boundary of the
#: room-to-brake set rather than a state outside it.
ROUND_OFF_GAP = 1e-9


def admissible(bounds: StepBounds, s: np.ndarray, sd: np.ndarray, sddot_max: float, dt: float):
    """Per-slider repair of empty intervals: ``(lb, ub, fallback mask)``.

    A slider whose interval is empty gets ``lb = ub =`` its braking action (the action
    that keeps the room-to-brake set invariant). ``fallback`` marks the sliders whose gap
    was more than round-off (a state outside the set: the documented fallback); a gap of
    at most :data:`ROUND_OFF_GAP` sddot_max is the boundary of the set itself, where
    braking is the one admissible action, and is not a fallback.
    """
    lb, ub = bounds.lb.copy(), bounds.ub.copy()
    gap = lb - ub
    empty = gap > 0.0
    fallback = gap > ROUND_OFF_GAP * sddot_max
    if np.any(empty):
        brake = braking_action(s, sd, sddot_max, dt)
        lb[empty] = brake[empty]
        ub[empty] = brake[empty]
    return lb, ub, fallback


def integrate(s: np.ndarray, sd: np.ndarray, u: np.ndarray, dt: float):
    """Exact state after one step of constant acceleration ``u``: ``(s', sd')``."""
    return s + sd * dt + 0.5 * u * dt * dt, sd + u * dt


def braking_action(s: np.ndarray, sd: np.ndarray, sddot_max: float, dt: float) -> np.ndarray:
    """The braking policy of the module docstring (used as the documented fallback)."""
    return np.array(
        [
            -math.copysign(min(sddot_max, abs(v) / dt), v) if v != 0.0 else 0.0
            for v in np.asarray(sd, float).tolist()
        ]
    )
