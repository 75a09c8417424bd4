"""The five-bar (2-RRR) with a sliding mass on each distal link: ``kind = "five_bar"``.

The mechanism (:class:`FiveBar`), its parameters (:class:`FiveBarParams`), its rows
(:class:`FiveBarRows`, :class:`FiveBarRowAffine`); the kinematics, the closed-form
efforts and the URDF are :mod:`.kinematics`, :mod:`.efforts` and :mod:`.model`
(docs/mechanisms.md, "The five-bar").
"""

from .mechanism import SIZES, FiveBar
from .params import FiveBarParams
from .rows import FiveBarRowAffine, FiveBarRows, five_bar_rows

__all__ = ["FiveBar", "FiveBarParams", "FiveBarRowAffine", "FiveBarRows", "SIZES", "five_bar_rows"]
