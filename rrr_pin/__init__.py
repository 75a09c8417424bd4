"""rrr_pin: planar mechanisms with internal redundancy, on Pinocchio.

Actively driven masses slide on the links of a closed-loop robot; the package computes
the closed-loop actuator efforts with Pinocchio and plans the masses' motion along a path
so that the base actuators need less torque. The planners read a robot through
`rrr_pin.mechanism.Mechanism`; the robots are found by kind in `rrr_pin.robots` (the
3-RRR of the source paper, the default, whose names this package re-exports; the
five-bar; any URDF with loop closures).
"""

# the modules that describe a motion otherwise than the built-in paths enter their kind in
# rrr_pin.trajectory.MOTION_KINDS when imported: importing them here, which runs before any
# module of the package, fills the table before trajectory.from_params can be called
from . import dxf_path, motion_file, waypoints  # noqa: F401
from ._version import __version__  # noqa: F401 (the package's version, rrr_pin.__version__)
from .closed_loop import ConstrainedInverseDynamics
from .errors import (
    ConfigError,
    InfeasibleLimitsError,
    InputFileError,
    KinematicsError,
    ModelError,
    OutputError,
    ParallelSingularityError,
    RRRError,
    SerialSingularityError,
    SingularityError,
    SolverError,
    UnreachablePoseError,
)
from .params import Config, RedundancyParams, RobotParams, TrajectoryParams, load_config
from .robots.three_rrr.batch import EffortPolynomials
from .robots.three_rrr.dynamics import (
    AffineForm,
    Baseline,
    Linearisation,
    RRRDynamics,
)
from .robots.three_rrr.kinematics import LegKinematics, inverse_kinematics
from .robots.three_rrr.model import LoadedModel, load, urdf_string

__all__ = [
    "AffineForm",
    "Baseline",
    "Config",
    "ConfigError",
    "ConstrainedInverseDynamics",
    "EffortPolynomials",
    "InfeasibleLimitsError",
    "InputFileError",
    "KinematicsError",
    "LegKinematics",
    "Linearisation",
    "LoadedModel",
    "ModelError",
    "OutputError",
    "ParallelSingularityError",
    "RRRDynamics",
    "RRRError",
    "RedundancyParams",
    "RobotParams",
    "SerialSingularityError",
    "SingularityError",
    "SolverError",
    "TrajectoryParams",
    "UnreachablePoseError",
    "inverse_kinematics",
    "load",
    "load_config",
    "urdf_string",
]
