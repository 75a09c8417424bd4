"""What one plan of the global method computes once and reuses (:mod:`rrr_pin.redundancy.scp`).

An SCP iteration asks for the effort samples of one iterate several times (its
objective, the subproblem's scale and matrices, the curvature, the working set, the
model's value at the trial), every iterate of a run has the same sample targets, and the
structured solver asks the same of each subproblem several times (its rows' pairing, the
end at rest's maps). :func:`~rrr_pin.redundancy.scp.optimise` creates one
:class:`ScpWorkspace` per plan, passes it down to the functions that reuse these, and
drops it with the plan: nothing is kept in the modules, so two plans (in one thread or
in two) share nothing, and a finished plan's arrays are not kept alive.

The functions that take a ``workspace`` compute everything anew without one (the same
numbers: the workspace only saves the repeated work).
"""

from __future__ import annotations

from typing import Optional, Tuple

import numpy as np

from .riccati import SolverCache
from .scp_samples import (
    PathLinearisation,
    PlatformMotion,
    SliderPlan,
    _compute_samples,
    _compute_targets,
    _Samples,
)
from .scp_settings import GlobalSettings

__all__ = [
    "ScpWorkspace",
]


class ScpWorkspace:
    """The reusable parts of one global plan: the last iterate's effort samples, the
    samples' targets and the structured solver's cache.

    Remembered by the identity of the arguments: the plans, efforts and motions are
    immutable NamedTuples and the settings frozen, and the workspace holds them while
    it remembers them, so an identity cannot be reused by another object meanwhile.
    One plan's, so one thread's: it takes no lock and is not for sharing between
    threads.

    Attributes:
        riccati: The structured solver's cache (:class:`~rrr_pin.redundancy.riccati.SolverCache`:
            the end at rest's maps, the subproblems' row pairings).
    """

    __slots__ = ("riccati", "_samples", "_targets")

    def __init__(self) -> None:
        self.riccati = SolverCache()
        self._samples: Optional[
            Tuple[GlobalSettings, PlatformMotion, SliderPlan, PathLinearisation, _Samples]
        ] = None
        self._targets: Optional[
            Tuple[GlobalSettings, PlatformMotion, Tuple[int, ...], np.ndarray]
        ] = None

    def samples(
        self,
        settings: GlobalSettings,
        motion: PlatformMotion,
        plan: SliderPlan,
        lin: PathLinearisation,
    ) -> _Samples:
        """The effort samples of ``plan`` with efforts ``lin``
        (:func:`~rrr_pin.redundancy.scp_samples._compute_samples`), the last call's kept."""
        last = self._samples
        if (
            last is not None
            and last[0] is settings
            and last[1] is motion
            and last[2] is plan
            and last[3] is lin
        ):
            return last[4]
        out = _compute_samples(settings, motion, plan, lin)
        self._samples = (settings, motion, plan, lin, out)
        return out

    def targets(
        self, settings: GlobalSettings, motion: PlatformMotion, smp: _Samples
    ) -> np.ndarray:
        """The samples' target torques (read-only,
        :func:`~rrr_pin.redundancy.scp_samples._compute_targets`), the last call's kept."""
        shape = smp.tau.shape
        last = self._targets
        if last is not None and last[0] is settings and last[1] is motion and last[2] == shape:
            return last[3]
        out = _compute_targets(settings, motion, shape)
        self._targets = (settings, motion, shape, out)
        return out


def _samples(
    settings: GlobalSettings,
    motion: PlatformMotion,
    plan: SliderPlan,
    lin: PathLinearisation,
    workspace: Optional[ScpWorkspace] = None,
) -> _Samples:
    """:meth:`ScpWorkspace.samples` of ``workspace``, computed without one."""
    if workspace is None:
        return _compute_samples(settings, motion, plan, lin)
    return workspace.samples(settings, motion, plan, lin)


def _targets(
    settings: GlobalSettings,
    motion: PlatformMotion,
    smp: _Samples,
    workspace: Optional[ScpWorkspace] = None,
) -> np.ndarray:
    """:meth:`ScpWorkspace.targets` of ``workspace``, computed without one."""
    if workspace is None:
        return _compute_targets(settings, motion, smp.tau.shape)
    return workspace.targets(settings, motion, smp)
