"""Any planar mechanism with internal redundancy from the user's own URDF: ``kind =
"urdf"``.

The mechanism (:class:`UrdfMechanism`), its parameters (:class:`UrdfParams`), its rows
(:class:`UrdfRows`, :class:`UrdfRowAffine`); the file's checks and kinematic quantities,
the tree's inverse kinematics, the efforts' identification and the singularity measures
are :mod:`.model`, :mod:`.kinematics`, :mod:`.efforts` and :mod:`.singularity`; the
replays' trees (``validate``, ``track``), the MJCF generated from the file (MuJoCo's
replay) and the viewer's scene (``viz``) are :mod:`.replay`, :mod:`.mjcf` and
:mod:`.scene` (docs/urdf.md, "Your own mechanism from a URDF").

The parameters are imported with the package (a configuration's ``[robot]`` table holds
them: :mod:`rrr_pin.params` imports them); the rest when first asked for, since the
mechanism's modules import the configuration themselves.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .params import UrdfParams

if TYPE_CHECKING:
    from .efforts import UrdfPolynomials
    from .mechanism import UrdfMechanism
    from .rows import UrdfRowAffine, UrdfRows

__all__ = ["UrdfMechanism", "UrdfParams", "UrdfPolynomials", "UrdfRowAffine", "UrdfRows"]

#: The names imported on first use, and their modules.
_LAZY = {
    "UrdfMechanism": ".mechanism",
    "UrdfPolynomials": ".efforts",
    "UrdfRowAffine": ".rows",
    "UrdfRows": ".rows",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module '{__name__}' has no attribute '{name}'")
