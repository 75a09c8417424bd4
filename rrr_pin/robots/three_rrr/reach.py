"""The 3-RRR's check of task points along a path: :meth:`ThreeRRR.task_point_fault
<rrr_pin.robots.three_rrr.ThreeRRR.task_point_fault>`.

The points pass the checks of :func:`~rrr_pin.robots.three_rrr.batch.platform_rows`
in one vectorised pass (reach, serial singularity, conditioning of the platform
Jacobian; a point it refuses gets the scalar inverse kinematics' error and message), then
the sign of det A_p between consecutive points: a change is a parallel singularity
crossed, a thin set the points can step over. The leg named at a crossing is the one
whose row of A_p, at the point reached, is closest to the span of the other two.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from ...errors import KinematicsError, ParallelSingularityError
from ...mechanism import PointFault
from .batch import platform_rows
from .kinematics import inverse_kinematics, platform_jacobians, singular_leg
from .params import RobotParams

__all__ = ["CROSSING", "point_fault"]

#: What a parallel singularity crossed between two points changes (the message of a
#: crossed :class:`~rrr_pin.mechanism.PointFault`).
CROSSING = "det of the platform Jacobian changes sign"


def point_fault(
    robot: RobotParams, pose: np.ndarray, crossing: bool = True
) -> Optional[PointFault]:
    """The first fault of N platform poses in path order (module docstring), or None.

    Args:
        robot: Robot parameters.
        pose: (N, 3) platform poses (x, y, phi) [m, m, rad].
        crossing: Also look for det A_p changing sign between consecutive poses.
    """
    pose = np.asarray(pose, dtype=float)
    n = pose.shape[0]
    if n == 0:
        return None
    try:
        # the indices as times: the error of the first refused pose says which it is
        kin = platform_rows(robot, pose, times=np.arange(n, dtype=float), check_crossing=False)
    except KinematicsError as e:
        if e.time is None:  # a non-finite pose (the only error without the row's time)
            k = int(np.argmin(np.isfinite(pose).all(axis=1)))
            return PointFault(k, KinematicsError("non-finite platform state"))
        return PointFault(int(e.time), type(e)(e._message, leg=e.leg, pose=e.pose))
    if not crossing:
        return None
    sign = np.sign(kin.det)
    flips = np.flatnonzero(sign[:-1] * sign[1:] < 0)
    if not flips.size:
        return None
    k = int(flips[0]) + 1
    kin_k = inverse_kinematics(robot, pose[k], check_singularity=False)
    return PointFault(
        k,
        ParallelSingularityError(
            CROSSING, leg=singular_leg(platform_jacobians(robot, pose[k], kin_k)[0]), pose=pose[k]
        ),
        True,
    )
