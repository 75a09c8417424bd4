"""How far a URDF mechanism's rows are from its singularities: the two condition numbers
its rows are checked on (:meth:`UrdfModel.singular
<rrr_pin.robots.urdf.model.UrdfModel.singular>`), each given as ``1 / cond``.

At each row's configuration (the rows keep it: ``rows.kin.q``, the internal joints at 0;
the inverse kinematics is not run again) the Jacobian of the closures' and the task's
rows in the unknowns is rebuilt from Pinocchio, exactly as the kinematics' Newton solve
built it there, and split by :meth:`UrdfModel.blocks
<rrr_pin.robots.urdf.model.UrdfModel.blocks>` into the two matrices the check
conditions, with the check's scaling (position rows over the mechanism's length scale,
translational columns times it, so both are dimensionless):

- ``serial``: ``1 / cond(J_fwd)``, ``J_fwd = J_ta - J_tp J_cp^-1 J_ca`` the map of the
  actuated joints' rates to the task's (``J_ta`` alone without closures); limit
  ``1 / SERIAL_COND_MAX``;
- ``parallel``: ``1 / cond(J_cp)``, ``J_cp`` the closures' Jacobian in the passive
  joints; limit ``1 / PARALLEL_COND_MAX``. A mechanism without loop closures (a serial
  chain, e.g. ``examples/serial_arm.urdf``) has no passive joints (the kinematics is
  square: as many passive joints as closure rows) and no parallel singularity: it gets
  the serial measure alone.

The values are those the check decided on, to the bit (the same Jacobian at the same q,
the same arithmetic), so every row of a run is at or above each limit (a correctly
rounded 1 / x only grows as x shrinks). The rows also refuse a row whose determinant's
sign leaves home's (a singularity stepped over between two rows); that refusal has no
measure of its own: the rows on either side may both be above the limits.
"""

from __future__ import annotations

from typing import Tuple

import numpy as np

from ...mechanism import SingularityMeasure
from .model import PARALLEL_COND_MAX, SERIAL_COND_MAX, UrdfModel

__all__ = ["PARALLEL_DEFINITION", "SERIAL_DEFINITION", "singularity_measures"]

#: The serial measure's formula (its ``definition``).
SERIAL_DEFINITION = (
    "1 / cond(J_fwd), J_fwd = J_ta - J_tp J_cp^-1 J_ca the map of the actuated joints' "
    "rates to the task's (J_ta without closures), rows over the length scale, "
    "translational columns times it"
)
#: The parallel measure's formula (its ``definition``).
PARALLEL_DEFINITION = (
    "1 / cond(J_cp), J_cp the closures' Jacobian in the passive joints, rows over the "
    "length scale, translational columns times it"
)


def singularity_measures(um: UrdfModel, q: np.ndarray) -> Tuple[SingularityMeasure, ...]:
    """``serial`` (and, with loop closures, ``parallel``) at each configuration.

    Args:
        um: The mechanism's model.
        q: (N, nq) the rows' tree configurations (the internal joints at 0).

    Returns:
        ``(serial,)`` without closures, else ``(serial, parallel)``; values (N,) [-].
    """
    q = np.asarray(q, dtype=float)
    n = int(q.shape[0])
    closed = um.n_closure_rows > 0
    serial = np.empty(n)
    parallel = np.empty(n)
    unknown = um.unknown_v
    for k in range(n):
        _, J = um.residual_jacobian(q[k], None, full=True)
        Jcp, Jfwd = um.blocks(J[:, unknown])
        serial[k] = 1.0 / float(np.linalg.cond(Jfwd))
        if closed:
            parallel[k] = 1.0 / float(np.linalg.cond(Jcp))
    out = [SingularityMeasure("serial", "serial", serial, 1.0 / SERIAL_COND_MAX, SERIAL_DEFINITION)]
    if closed:
        out.append(
            SingularityMeasure(
                "parallel", "parallel", parallel, 1.0 / PARALLEL_COND_MAX, PARALLEL_DEFINITION
            )
        )
    return tuple(out)
