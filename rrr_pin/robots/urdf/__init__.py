"""Any planar mechanism with internal redundancy from the user's own URDF: ``kind =
"urdf"``.

The mechanism (:class:`UrdfMechanism`), its parameters (:class:`UrdfParams`), its rows
(:class:`UrdfRows`, :class:`UrdfRowAffine`); the file's checks and kinematic quantities,
the tree's inverse kinematics and the efforts' identification are :mod:`.model`,
:mod:`.kinematics` and :mod:`.efforts` (docs/urdf.md, "Your own mechanism from a URDF").
"""

from .efforts import UrdfPolynomials
from .mechanism import UrdfMechanism
from .params import UrdfParams
from .rows import UrdfRowAffine, UrdfRows

__all__ = ["UrdfMechanism", "UrdfParams", "UrdfPolynomials", "UrdfRowAffine", "UrdfRows"]
