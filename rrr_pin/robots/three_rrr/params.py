"""The 3-RRR's parameters: geometry and inertia, a frozen dataclass checked like every
``[robot]`` table.

The keys are the ``[robot]`` keys of a 3-RRR configuration (``kind = "3rrr"``, the
default): ``RobotParams(**table)`` builds one from them. Each number is checked against
its sane range (:data:`rrr_pin.bounds.BOUNDS`), and a bad value is a
:class:`~rrr_pin.errors.ConfigError` naming ``robot.<key>``. :mod:`rrr_pin.params`
re-exports both names (they lived there before the robot had its folder).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields
from typing import Any, Optional, Tuple

import numpy as np

from ...bounds import _fmt, fill_defaults, filled, working_mode_signs
from ...errors import ConfigError
from ...trajectory_params import check_fields

__all__ = ["RobotParams", "VERTEX_ANGLES_DEG"]

#: Directions (deg) of the platform vertices A_i from P at phi = 0, and of G_i from
#: the base centroid (docs/conventions.md).
VERTEX_ANGLES_DEG = (210.0, -30.0, 90.0)


@dataclass(frozen=True)
class RobotParams:
    """Geometry and inertia of the 3-RRR manipulator with sliding masses.

    Attributes:
        base_radius: Radius of the circle through G_1, G_2, G_3 [m].
        platform_radius: Radius of the circle through A_1, A_2, A_3 [m].
        l1: Proximal link length |G_i B_i| [m].
        l2: Distal link length |B_i A_i| [m]; the track spans s in [-l2, l2].
        m1: Proximal link mass [kg].
        m2: Distal track mass [kg] (centre of mass at B_i).
        ms: Sliding point mass [kg]; 0 gives the bare manipulator.
        me: Platform mass [kg].
        I1: Proximal link inertia about its centre of mass [kg m^2]; default m1 l1^2 / 12.
        I2: Distal track inertia about its centre of mass B_i [kg m^2]; default m2 (2 l2)^2 / 12.
        Ie: Platform inertia about P [kg m^2]; default me platform_radius^2 / 4.
        working_mode: Per-leg branch sign, +1 when z of (B_i - G_i) x (A_i - G_i) > 0.
    """

    base_radius: float = 1.0
    platform_radius: float = 0.25
    l1: float = 1.0
    l2: float = 1.0
    m1: float = 1.0
    m2: float = 2.0
    ms: float = 3.0
    me: float = 0.5
    I1: Optional[float] = None
    I2: Optional[float] = None
    Ie: Optional[float] = None
    working_mode: Tuple[int, int, int] = (1, 1, 1)

    def __post_init__(self) -> None:
        check_fields(self, "robot", skip=("working_mode",))
        fill_defaults(
            self,
            {
                "I1": self.m1 * self.l1**2 / 12.0,
                "I2": self.m2 * (2.0 * self.l2) ** 2 / 12.0,
                "Ie": self.me * self.platform_radius**2 / 4.0,
            },
        )
        object.__setattr__(self, "working_mode", working_mode_signs(self.working_mode, 3))
        if self.platform_radius >= self.base_radius:
            raise ConfigError(
                f"must be smaller than robot.base_radius = {_fmt(self.base_radius)}, "
                f"got {_fmt(self.platform_radius)}",
                key="robot.platform_radius",
            )

    @property
    def base_points(self) -> np.ndarray:
        """G_i in {O} as a (3, 2) array [m]: G1 at the origin, x along G1 G2."""
        R = self.base_radius
        h = math.sqrt(3.0) / 2.0
        return np.array([[0.0, 0.0], [2.0 * h * R, 0.0], [h * R, 1.5 * R]])

    @property
    def platform_points(self) -> np.ndarray:
        """A_i in the platform frame {N} as a (3, 2) array [m]."""
        ang = np.radians(VERTEX_ANGLES_DEG)
        return self.platform_radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)

    @functools.cached_property
    def leg_constants(self) -> Tuple[float, float, float, Tuple[Tuple[float, ...], ...], float]:
        """The fast inverse kinematics' constants as Python floats: ``(l1, l2,
        platform_radius, legs, l1 l2)`` with ``legs[i] = (Gx, Gy, ax, ay, working_mode)``
        (G_i in {O}, A_i in {N}) [m]. Computed once and kept by the instance (frozen, so
        they cannot go stale; not a field: equality, hashing and ``asdict`` ignore it)."""
        G = self.base_points.tolist()
        a = self.platform_points.tolist()
        legs = tuple(
            (float(G[i][0]), float(G[i][1]), float(a[i][0]), float(a[i][1]), float(w))
            for i, w in enumerate(self.working_mode)
        )
        l1, l2 = float(self.l1), float(self.l2)
        return (l1, l2, float(self.platform_radius), legs, l1 * l2)

    @property
    def inertias(self) -> Tuple[float, float, float]:
        """``(I1, I2, Ie)`` with the defaults filled in [kg m^2] (typed as floats: the
        fields are Optional only as constructor arguments)."""
        return (
            filled(self.I1, "RobotParams.I1"),
            filled(self.I2, "RobotParams.I2"),
            filled(self.Ie, "RobotParams.Ie"),
        )

    def with_(self, **changes: Any) -> RobotParams:
        """Return a copy with some fields replaced (inertias re-defaulted unless given)."""
        data = {f.name: getattr(self, f.name) for f in fields(self)}
        for key in ("I1", "I2", "Ie"):
            if key not in changes and any(
                k in changes for k in ("m1", "m2", "l1", "l2", "me", "platform_radius")
            ):
                data[key] = None
        data.update(changes)
        return RobotParams(**data)
