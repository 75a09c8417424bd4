"""The 3-RRR of the source paper: three legs with a sliding mass on each distal link.

``[robot] kind = "3rrr"`` (the default). The mechanism (:class:`ThreeRRR`), its parameters
(:class:`RobotParams`, the ``[robot]`` table) and its rows (:class:`GridRows`,
:class:`RowAffine`); its kinematics, dynamics and models are
:mod:`rrr_pin.kinematics`, :mod:`rrr_pin.batch`, :mod:`rrr_pin.dynamics`,
:mod:`rrr_pin.model` and :mod:`rrr_pin.mujoco_model`.
"""

from .mechanism import SIZES, ThreeRRR
from .params import RobotParams
from .rows import GridRows, RowAffine, concat_rows, platform_rows

__all__ = [
    "GridRows",
    "RobotParams",
    "RowAffine",
    "SIZES",
    "ThreeRRR",
    "concat_rows",
    "platform_rows",
]
