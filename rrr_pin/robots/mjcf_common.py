"""What every robot's MJCF for MuJoCo's replay shares: the sliding point masses' inertia,
the loop closures' default impedance, the constraint solver's tolerance, and the import
of the optional ``mujoco`` package (``pip install rrr-pin[validate]``).
"""

from __future__ import annotations

from typing import Any

from ..errors import MissingExtraError

__all__ = ["DEFAULT_SOLIMP", "POINT_INERTIA", "SOLVER_TOLERANCE", "import_mujoco"]

#: Rotational inertia [kg m^2] given to the sliding point mass (MuJoCo refuses zero).
POINT_INERTIA = 1e-9
#: Default impedance of the loop closures (d0, dwidth, width [m], midpoint, power).
DEFAULT_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
#: Constraint solver tolerance (Newton).
SOLVER_TOLERANCE = 1e-12


def import_mujoco() -> Any:
    """Import and return the ``mujoco`` module.

    Raises:
        MissingExtraError: mujoco is not installed.
    """
    try:
        import mujoco
    except ImportError as e:
        raise MissingExtraError("MuJoCo is not installed: pip install rrr-pin[validate]") from e
    return mujoco
