"""The five-bar's parameters: a frozen dataclass checked like the 3-RRR's ``[robot]``.

The keys are the ``[robot]`` keys of a five-bar configuration (``kind = "five_bar"``):
``FiveBarParams(**table)`` builds one from them. Each number is checked against its sane
range (:data:`rrr_pin.bounds.BOUNDS`, the 3-RRR's ranges for the keys the two robots
share; :data:`BASE_DISTANCE_BOUND` for the one key the 3-RRR lacks), and a bad value is
a :class:`~rrr_pin.errors.ConfigError` naming ``robot.<key>``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Dict, Optional, Tuple

from ...bounds import Bound, check_number, fill_defaults, filled, working_mode_signs

__all__ = ["BASE_DISTANCE_BOUND", "FiveBarParams", "TRAJECTORY_DEFAULTS"]

#: Sane range of ``robot.base_distance`` |G1 G2| [m] (the range of the other lengths).
BASE_DISTANCE_BOUND = Bound(1e-6, 1e3, "m")
#: The ``[trajectory]`` defaults of a five-bar configuration: where its default path
#: starts [m] (its workspace is elsewhere than the 3-RRR's; the default square of side
#: 0.17 m then spans x 0.165..0.335 m, y 1.30..1.47 m, reachable by the default robot).
TRAJECTORY_DEFAULTS: Dict[str, Any] = {"start": (0.335, 1.345)}


@dataclass(frozen=True)
class FiveBarParams:
    """Geometry and inertia of the five-bar (2-RRR) with a sliding mass on each distal link.

    Base joints G1 = (0, 0) and G2 = (base_distance, 0); proximal link i from G_i to the
    elbow B_i, distal link i a track of length 2 l2 centred on B_i whose end B_i + l2 e_i
    is the end point C, where the two distal links meet.

    Attributes:
        base_distance: |G1 G2| [m].
        l1: Proximal link length |G_i B_i| [m].
        l2: Half-length of the distal track, |B_i C| [m]; the slider spans s in [-l2, l2].
        m1: Proximal link mass [kg] (uniform rod, centre of mass at its middle).
        m2: Distal track mass [kg] (centre of mass at B_i).
        ms: Sliding point mass [kg]; 0 gives the bare five-bar.
        me: Point mass at the end point C [kg].
        I1: Proximal link inertia about its centre of mass [kg m^2]; default m1 l1^2 / 12.
        I2: Distal track inertia about B_i [kg m^2]; default m2 (2 l2)^2 / 12.
        working_mode: Per-leg branch sign, that of z((B_i - G_i) x (C - G_i)).
    """

    base_distance: float = 0.5
    l1: float = 1.0
    l2: float = 1.0
    m1: float = 1.0
    m2: float = 2.0
    ms: float = 3.0
    me: float = 0.5
    I1: Optional[float] = None
    I2: Optional[float] = None
    working_mode: Tuple[int, int] = (-1, 1)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "working_mode" or (value is None and f.default is None):
                continue
            key = f"robot.{f.name}"
            check_number(key, value, BASE_DISTANCE_BOUND if f.name == "base_distance" else None)
        fill_defaults(
            self, {"I1": self.m1 * self.l1**2 / 12.0, "I2": self.m2 * (2.0 * self.l2) ** 2 / 12.0}
        )
        for key in ("base_distance", "l1", "l2", "m1", "m2", "ms", "me"):
            object.__setattr__(self, key, float(getattr(self, key)))
        object.__setattr__(self, "working_mode", working_mode_signs(self.working_mode, 2))

    @property
    def inertias(self) -> Tuple[float, float]:
        """``(I1, I2)`` with the defaults filled in [kg m^2]."""
        return filled(self.I1, "FiveBarParams.I1"), filled(self.I2, "FiveBarParams.I2")

    def with_(self, **changes: Any) -> FiveBarParams:
        """A copy with some fields replaced (the inertias re-defaulted unless given, when
        a mass or length they derive from changes)."""
        data = {f.name: getattr(self, f.name) for f in fields(self)}
        for key, deps in (("I1", ("m1", "l1")), ("I2", ("m2", "l2"))):
            if key not in changes and any(k in changes for k in deps):
                data[key] = None
        data.update(changes)
        return FiveBarParams(**data)
