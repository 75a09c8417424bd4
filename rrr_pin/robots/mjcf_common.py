"""What every robot's MJCF for MuJoCo's replay shares: the sliding point masses' inertia,
the loop closures' default impedance, the constraint solver's tolerance, the way numbers
are written, the ``<option>`` of the replay, and the import of the optional ``mujoco``
package (``pip install rrr-pin[validate]``).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Any

from ..errors import MissingExtraError

__all__ = [
    "DEFAULT_SOLIMP",
    "POINT_INERTIA",
    "SOLVER_TOLERANCE",
    "add_replay_options",
    "import_mujoco",
    "mjcf_number",
    "mjcf_vector",
]

#: Rotational inertia [kg m^2] given to the sliding point mass (MuJoCo refuses zero).
POINT_INERTIA = 1e-9
#: Default impedance of the loop closures (d0, dwidth, width [m], midpoint, power).
DEFAULT_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
#: Constraint solver tolerance (Newton).
SOLVER_TOLERANCE = 1e-12


def mjcf_number(x: float) -> str:
    """``x`` as an MJCF attribute: its shortest round-trip form (the model is exact)."""
    return repr(float(x))


def mjcf_vector(*xs: float) -> str:
    """Numbers as an MJCF attribute, space-separated (:func:`mjcf_number` each)."""
    return " ".join(mjcf_number(x) for x in xs)


def add_replay_options(root: ET.Element, timestep: float) -> None:
    """The replay's ``<option>`` under ``root``: RK4 at ``timestep`` [s], gravity along
    -z (normal to the plane: it does no work), the Newton constraint solver to
    :data:`SOLVER_TOLERANCE` with dense Jacobians, and contacts off (the links overlap in
    the plane)."""
    opt = ET.SubElement(
        root,
        "option",
        timestep=mjcf_number(timestep),
        integrator="RK4",
        gravity="0 0 -9.81",
        solver="Newton",
        tolerance=mjcf_number(SOLVER_TOLERANCE),
        iterations="100",
        jacobian="dense",
    )
    ET.SubElement(opt, "flag", contact="disable")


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
