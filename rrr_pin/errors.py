"""Exception hierarchy of rrr_pin.

Every error the package raises on purpose derives from :class:`RRRError`, so a
caller can catch one type. Subclasses carry the context needed to locate the
problem (configuration key, file and row, time, leg). Errors from backends
(Pinocchio, qpsolvers, the TOML parser, CSV parsing) are wrapped with
``raise ... from e`` so no backend exception type leaks through the API.
"""

from __future__ import annotations

from typing import Any, Optional

__all__ = [
    "ConfigError",
    "FailedCasesError",
    "InfeasibleLimitsError",
    "InputFileError",
    "Interrupted",
    "KinematicsError",
    "MechanismError",
    "MissingExtraError",
    "ModelError",
    "OutputError",
    "ParallelSingularityError",
    "RRRError",
    "SerialSingularityError",
    "SingularityError",
    "SolverError",
    "SweepEngineError",
    "UnreachablePoseError",
    "ValidationError",
    "format_value",
]


class RRRError(Exception):
    """Root of all rrr_pin errors."""

    #: Exit status used by the command line for this kind of error.
    exit_code: int = 1


class ConfigError(RRRError):
    """Invalid configuration: unknown key, wrong type or out-of-range value.

    Attributes:
        key: Dotted name of the offending key (e.g. ``robot.l1``), if known.
        source: File the configuration came from, if any.
    """

    exit_code = 2

    def __init__(self, message: str, key: Optional[str] = None, source: Optional[str] = None):
        self.key = key
        self.source = source
        where = ""
        if source is not None:
            where += f"{source}: "
        if key is not None:
            where += f"{key}: "
        super().__init__(where + message)


class KinematicsError(RRRError):
    """Base of pose-related failures of the inverse kinematics.

    Attributes:
        leg: Index of the leg (1-based) concerned, if one.
        pose: Platform pose (x, y, phi) [m, m, rad] at which it happened, or the end
            point (x, y) [m] of a mechanism whose task has no orientation.
        time: Time [s] along a trajectory, when known.
    """

    exit_code = 3

    def __init__(
        self,
        message: str,
        leg: Optional[int] = None,
        pose: Optional[Any] = None,
        time: Optional[float] = None,
    ):
        self.leg = leg
        self.pose = None if pose is None else tuple(float(p) for p in pose)
        self.time = time
        self._message = message
        super().__init__(self._format())

    def _format(self) -> str:
        parts = []
        if self.time is not None:
            parts.append(f"t = {self.time:.6g} s")
        if self.leg is not None:
            parts.append(f"leg {self.leg}")
        if self.pose is not None and len(self.pose) == 2:  # a task point (x, y): the five-bar
            x, y = self.pose
            parts.append(f"pose (x={x:.6g} m, y={y:.6g} m)")
        elif self.pose is not None:
            x, y, phi = self.pose
            parts.append(f"pose (x={x:.6g} m, y={y:.6g} m, phi={phi:.6g} rad)")
        prefix = ", ".join(parts)
        return f"{prefix}: {self._message}" if prefix else self._message

    def at_time(self, time: float) -> KinematicsError:
        """Return a copy of this error that also names the time [s]."""
        err = type(self)(self._message, leg=self.leg, pose=self.pose, time=time)
        return err


class UnreachablePoseError(KinematicsError):
    """A platform vertex lies out of reach of its leg (|G_i A_i| > l1 + l2 or < |l1 - l2|)."""


class SingularityError(KinematicsError):
    """Base of singular-configuration errors."""


class SerialSingularityError(SingularityError):
    """A leg is stretched or folded (sin(beta_i - theta_i) close to zero)."""


class ParallelSingularityError(SingularityError):
    """The platform Jacobian is ill conditioned (parallel / type-II singularity)."""


class InfeasibleLimitsError(RRRError):
    """The slider limits cannot be met (e.g. the mass cannot brake before the track end)."""

    exit_code = 4


class SolverError(RRRError):
    """A numerical solver failed.

    Attributes:
        problem: The problem handed to the solver (e.g. a ``qpsolvers.Problem``), for inspection.
        solver: Name of the solver.
        time: Time [s] along the trajectory, when known.
    """

    exit_code = 5

    def __init__(
        self,
        message: str,
        problem: Any = None,
        solver: Optional[str] = None,
        time: Optional[float] = None,
    ):
        self.problem = problem
        self.solver = solver
        self.time = time
        prefix = []
        if time is not None:
            prefix.append(f"t = {time:.6g} s")
        if solver is not None:
            prefix.append(f"solver {format_value(solver)}")
        super().__init__((", ".join(prefix) + ": " if prefix else "") + message)


class InputFileError(RRRError):
    """A malformed input file (motion CSV, ...).

    Attributes:
        path: The file.
        row: 1-based data row (header excluded), if the problem is in one row.
        column: Column name, if one.
    """

    exit_code = 6

    def __init__(
        self,
        message: str,
        path: Optional[str] = None,
        row: Optional[int] = None,
        column: Optional[str] = None,
    ):
        self.path = path
        self.row = row
        self.column = column
        where = []
        if path is not None:
            where.append(str(path))
        if row is not None:
            where.append(f"row {row}")
        if column is not None:
            where.append(f"column {format_value(column)}")
        super().__init__((", ".join(where) + ": " if where else "") + message)


class OutputError(RRRError):
    """An output location cannot be written."""

    exit_code = 7


class ModelError(RRRError):
    """The URDF model is malformed or inconsistent (e.g. a bad loop-closure element)."""

    exit_code = 8


class MechanismError(ModelError):
    """A mechanism lacks what was asked of it (e.g. no MJCF for a replay), breaks its own
    interface (sizes that disagree with its arrays), or no mechanism of that kind is
    registered (:mod:`rrr_pin.robots`)."""


class ValidationError(RRRError):
    """A simulation disagrees with the plan beyond its tolerance, or the run's files do
    not describe the plan of the configuration."""

    exit_code = 9


class MissingExtraError(RRRError, ImportError):
    """An optional dependency is missing (the message names the extra to install).

    The one error of every optional extra (``validate``: mujoco, ``viz``: meshcat,
    ``dxf``: ezdxf, ``sweep``: dask[distributed]); the old per-extra names
    (``MeshcatMissingError``, ``DxfMissingError``, ``SweepDependencyError``) are aliases of
    it in their modules.
    """

    exit_code = 1


class SweepEngineError(RRRError):
    """The Dask engine cannot be started or reached (scheduler address, cluster start)."""

    exit_code = 1


class FailedCasesError(RRRError):
    """A sweep finished, its table written, but some of its cases failed.

    Attributes:
        failed: Number of failed cases.
        total: Number of cases of the sweep.
    """

    exit_code = 10

    def __init__(self, message: str, failed: int = 0, total: int = 0):
        self.failed = failed
        self.total = total
        super().__init__(message)


class Interrupted(KeyboardInterrupt):
    """A termination signal (SIGTERM, SIGHUP) turned into an exception so cleanup runs.

    It derives from :class:`KeyboardInterrupt` (not :class:`RRRError`: it is no error),
    so every ``except KeyboardInterrupt`` / ``finally`` cleanup path handles it the way
    it handles Ctrl-C.

    Attributes:
        signum: The signal number; the command line exits with 128 + signum.
    """

    def __init__(self, signum: int):
        self.signum = int(signum)
        super().__init__(signum)

    @property
    def exit_code(self) -> int:
        """Conventional shell status of a process ended by this signal (128 + signum)."""
        return 128 + self.signum


def format_value(value: Any) -> str:
    """A value as it reads in a message: numpy scalars and arrays as plain Python numbers
    and lists (``0.04``, not ``np.float64(0.04)``), strings quoted, the rest ``repr``."""
    try:
        import numpy as np
    except ImportError:  # pragma: no cover - numpy is a hard dependency
        pass
    else:
        if isinstance(value, np.ndarray):
            value = value.tolist()
        elif isinstance(value, np.generic):
            value = value.item()
    if isinstance(value, (list, tuple)):
        inner = ", ".join(format_value(v) for v in value)
        if isinstance(value, list):
            return f"[{inner}]"
        return f"({inner}{',' if len(value) == 1 else ''})"
    return repr(value)
