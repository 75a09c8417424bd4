"""A user's URDF as a planar mechanism: loading, the checks, the assembled home, and the
kinematic quantities of one configuration (closure and task residuals, their Jacobians
and drift terms).

The file is a kinematic tree closed by ``<loop_closure type="point">`` elements
(docs/urdf.md), read by the package's loader
(:func:`rrr_pin.robots.loop_urdf.load_urdf_text`). The mechanism moves in the
base's xy plane; each point closure then contributes the x and y rows of its two frames'
origins meeting (the z rows are identically zero and dropped,
:data:`~rrr_pin.closed_loop.PLANAR_ROWS`), the task the task frame's origin x, y and
(with ``phi``) its rotation about z. The unknowns of the kinematics are the velocity
coordinates of every joint but the internal ones, whose value moves neither the task
frame nor a closure (checked here): the internal joints are held at 0 for the
kinematics. :class:`UrdfModel` holds the model and the index bookkeeping, and is
:mod:`~rrr_pin.robots.urdf.kinematics`'s and :mod:`~rrr_pin.robots.urdf.efforts`' one
source of the mechanism's structure.

Refusals (one line each, naming what and where): a file that cannot be read
(``ConfigError``, ``robot.urdf``); a file Pinocchio refuses (``ModelError``); an unknown
joint or frame, listing those that exist, an actuated joint that is not revolute or
prismatic, an internal joint that is not prismatic, that moves the task frame or a
closure (kinematic, not internal, redundancy), or whose limits do not straddle 0
(``ConfigError``, ``robot.<key>``); a joint or closure out of the plane, unknowns that do
not match the equations, or actuators that do not match the task coordinates
(``MechanismError``); a home from which the loops cannot be closed, at a singularity, or
from which the actuated joints cannot move the task frame (``ConfigError``,
``robot.home`` / ``robot.actuated``).
"""

from __future__ import annotations

import hashlib
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np
import pinocchio as pin

from ...closed_loop import PLANAR_ROWS, ConstrainedInverseDynamics
from ...errors import ConfigError, MechanismError, ModelError, format_value
from ..loop_urdf import load_urdf_text
from .params import UrdfParams

__all__ = [
    "ASSEMBLY_TOL",
    "Configuration",
    "PARALLEL_COND_MAX",
    "PLANE_TOL",
    "SERIAL_COND_MAX",
    "UrdfModel",
    "wrap_angle",
]

#: Largest scaled residual of a solved configuration: closure and task position errors
#: over the mechanism's length scale, angle errors in rad (Newton converges
#: quadratically, so the solved rows sit at round-off, far below this).
ASSEMBLY_TOL = 1e-12
#: Largest accepted condition number of the scaled closure Jacobian in the passive
#: joints (its singularity is a parallel, type II, singularity); the 3-RRR's
#: ``PARALLEL_COND_MAX``.
PARALLEL_COND_MAX = 1e4
#: Largest accepted condition number of the scaled map from the actuated joints' rates
#: to the task's (its singularity is a serial, type I, one: a chain stretched or folded).
SERIAL_COND_MAX = 1e4
#: Largest out-of-plane motion accepted as none: a Jacobian entry out of the xy plane
#: (scaled like the in-plane ones) or a closure's z offset over the length scale.
PLANE_TOL = 1e-9
#: Largest step of the damped Newton iterations, per scaled coordinate (rad, or the
#: length scale), so that a far guess does not jump to another assembly.
MAX_STEP = 0.25
#: Iterations of one Newton solve (a row from the previous row's prediction needs 2-3).
MAX_ITERATIONS = 60
#: Actuator perturbations of the sample configurations of the construction's checks
#: (rad, or times the length scale), and how many.
SAMPLE_PERTURBATION = 0.05
SAMPLE_CONFIGURATIONS = 3
_SEED = 20240532

_LWA = pin.LOCAL_WORLD_ALIGNED


def wrap_angle(a: float) -> float:
    """``a`` wrapped into [-pi, pi) [rad]."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _listing(names: Sequence[str]) -> str:
    return ", ".join(names) if names else "none"


class Configuration(NamedTuple):
    """One solved configuration of the tree.

    Attributes:
        q: Tree configuration (the internal joints at 0), (nq,).
        residual: Scaled residual of the closures and the task (see :data:`ASSEMBLY_TOL`).
        J: Jacobian of the closures' and the task's rows in the unknowns, (rows, unknowns).
    """

    q: np.ndarray
    residual: float
    J: np.ndarray


def _urdf_joint_types(text: str) -> Dict[str, str]:
    """The URDF's joint names -> types (fixed ones included, which Pinocchio drops)."""
    root = ET.fromstring(text)  # parsed once already by the loader: it is well-formed
    return {el.attrib.get("name", ""): el.attrib.get("type", "") for el in root.iter("joint")}


class UrdfModel:
    """The URDF of :class:`UrdfParams`, loaded and checked, with its assembled home.

    Args:
        params: The mechanism's parameters.

    Attributes:
        params: The parameters.
        text: The URDF text; ``sha256`` its SHA-256 (hex).
        model: Pinocchio's tree; ``data`` its data.
        dynamics: Closed-loop inverse dynamics with the motors and then the internal
            joints actuated (efforts tau1..N, f1..M).
        dynamics_none: The same with the bodies moved by each internal joint removed
            (mass 0): the baseline ``none``.
        length: The length scale of the scaled residuals and Jacobians [m].
        home: The assembled home (the internal joints at 0).
        home_internal: The internal joints' home values (s of the baseline ``locked``) [m].
        stroke: The largest |s| every internal joint's limits allow [m].
        signs: ``(sign det J_cp, sign det J_fwd)`` at home: the working mode kept.

    Raises:
        ConfigError, ModelError, MechanismError: The refusals of the module docstring.
    """

    def __init__(self, params: UrdfParams):
        self.params = params
        path = Path(params.urdf)
        try:
            raw = path.read_bytes()
        except OSError as e:
            raise ConfigError(
                f"cannot read the URDF {path}: {e.strerror or e}", key="robot.urdf"
            ) from e
        try:
            self.text = raw.decode("utf-8")
        except UnicodeDecodeError as e:
            raise ConfigError(f"the URDF {path} is not UTF-8 text: {e}", key="robot.urdf") from e
        self.sha256 = hashlib.sha256(raw).hexdigest()
        try:
            # a mesh of the visual geometry is named relative to the file
            loaded = load_urdf_text(self.text, package_dirs=[str(path.resolve().parent)])
        except ModelError as e:
            raise ModelError(f"{path}: {e}") from e
        self.path = path
        self.loaded = loaded
        model = self.model = loaded.model
        self.data = model.createData()
        self.closures = loaded.closures
        self._check_names(_urdf_joint_types(self.text))
        jid = {name: model.getJointId(name) for name in model.names[1:]}
        self.actuated_v = [int(model.idx_vs[jid[n]]) for n in params.actuated]
        self.internal_v = [int(model.idx_vs[jid[n]]) for n in params.internal]
        self.internal_q = [int(model.idx_qs[jid[n]]) for n in params.internal]
        rest = sorted(set(range(model.nv)) - set(self.actuated_v) - set(self.internal_v))
        self.passive_v = rest
        #: The unknowns of the kinematics, actuated first: v indices.
        self.unknown_v = self.actuated_v + rest
        self.n_act, self.n_int = len(self.actuated_v), len(self.internal_v)
        #: [r, j]: whether M[r, internal_v[j]] lies in M's upper triangle.
        self.upper_mask = np.arange(model.nv)[:, None] <= np.array(self.internal_v)[None, :]
        self.n_task = len(params.task)
        self.n_closure_rows = 2 * len(self.closures)
        self.task_fid = model.getFrameId(params.task_frame)
        self.closure_fids = [
            (model.getFrameId(c.frame1), model.getFrameId(c.frame2)) for c in self.closures
        ]
        self._check_counts()
        q0 = self._home_guess()
        self.length = self._length_scale()
        self.translational = self._translational(q0)
        self._check_plane(q0)
        self._check_internal(q0)
        self.stroke, self.home_internal = self._stroke_and_home()
        self.row_scale = np.array(
            [1.0 / self.length] * (self.n_closure_rows + 2) + [1.0] * (self.n_task - 2)
        )
        self.col_scale = np.where(self.translational[self.unknown_v], self.length, 1.0)
        self.home = self._assemble(q0)
        self.signs = self._home_signs()
        self.dynamics = ConstrainedInverseDynamics(
            model,
            loaded.constraint_models,
            actuated=self.actuated_v + self.internal_v,
            rows=PLANAR_ROWS,
        )
        bare = pin.Model(model)
        for k in self.moved_by_internal():
            bare.inertias[k] = pin.Inertia.Zero()
        self.dynamics_none = ConstrainedInverseDynamics(
            bare,
            loaded.constraint_models,
            actuated=self.actuated_v + self.internal_v,
            rows=PLANAR_ROWS,
        )

    # -- the checks -----------------------------------------------------------------------
    def _check_names(self, types: Dict[str, str]) -> None:
        model, p = self.model, self.params
        movable = list(model.names[1:])

        def unknown(key: str, name: str) -> ConfigError:
            what = (
                f"joint {format_value(name)} is fixed in {self.path.name}"
                if types.get(name) == "fixed"
                else f"no joint {format_value(name)} in {self.path.name}"
            )
            return ConfigError(f"{what} (movable joints: {_listing(movable)})", key=key)

        for name in p.actuated:
            if name not in movable:
                raise unknown("robot.actuated", name)
            if types.get(name) not in ("revolute", "continuous", "prismatic"):
                raise ConfigError(
                    f"joint {format_value(name)} is {types.get(name)}: an actuated joint must be "
                    "revolute or prismatic",
                    key="robot.actuated",
                )
        for name in p.internal:
            if name not in movable:
                raise unknown("robot.internal", name)
            if name in p.actuated:
                raise ConfigError(
                    f"joint {format_value(name)} is also in robot.actuated: a joint either "
                    "drives the mechanism or moves a sliding mass",
                    key="robot.internal",
                )
            if types.get(name) != "prismatic":
                raise ConfigError(
                    f"joint {format_value(name)} is {types.get(name)}: an internal joint must "
                    "be prismatic (it slides a mass along a track)",
                    key="robot.internal",
                )
        links = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
        if not model.existFrame(p.task_frame):
            raise ConfigError(
                f"no frame {format_value(p.task_frame)} in {self.path.name} "
                f"(links: {_listing(links)})",
                key="robot.task_frame",
            )
        for name, value in p.home_pairs:
            if name not in movable:
                raise unknown(f"robot.home.{name}", name)
            nq = model.joints[model.getJointId(name)].nq
            planar = types.get(name) == "planar"
            if planar != isinstance(value, tuple) or (not planar and nq != 1):
                want = "[x, y, phi]" if planar else "a number"
                raise ConfigError(
                    f"joint {format_value(name)} is {types.get(name)}: its home is {want}, "
                    f"got {format_value(value)}",
                    key=f"robot.home.{name}",
                )

    def _check_counts(self) -> None:
        unknowns = self.model.nv - self.n_int
        equations = self.n_closure_rows + self.n_task
        if unknowns != equations:
            raise MechanismError(
                f"{self.path.name}: {unknowns} unknown joint velocities (nv {self.model.nv} "
                f"less {self.n_int} internal) for {equations} equations "
                f"({len(self.closures)} point closures x 2 rows + {self.n_task} task "
                "coordinates): the kinematics is not square"
            )
        if self.n_act != self.n_task:
            raise MechanismError(
                f"{self.path.name}: {self.n_act} actuated joints for {self.n_task} task "
                "coordinates: a mechanism without kinematic redundancy has one motor per "
                "task coordinate"
            )

    def _home_guess(self) -> np.ndarray:
        model = self.model
        q = pin.neutral(model)
        for name, value in self.params.home_pairs:
            j = model.getJointId(name)
            iq = int(model.idx_qs[j])
            if isinstance(value, tuple):
                x, y, phi = value
                q[iq : iq + 4] = (x, y, math.cos(phi), math.sin(phi))
            else:
                q[iq] = value
        self.home_given = q.copy()
        for iq in self.internal_q:
            q[iq] = 0.0
        return q

    def _length_scale(self) -> float:
        model = self.model
        lengths = [float(np.linalg.norm(pl.translation)) for pl in model.jointPlacements[1:]]
        lengths += [float(np.linalg.norm(f.placement.translation)) for f in model.frames]
        scale = max(lengths, default=0.0)
        return scale if scale > 0.0 else 1.0

    def _translational(self, q: np.ndarray) -> np.ndarray:
        """Per velocity coordinate: whether it is a translation (its motion has no
        rotation), for the scaling of the Jacobians' columns."""
        J = pin.computeJointJacobians(self.model, self.data, q)
        return np.linalg.norm(J[3:], axis=0) == 0.0

    def _check_plane(self, q: np.ndarray) -> None:
        model, data = self.model, self.data
        J = pin.computeJointJacobians(model, data, q).copy()
        pin.updateFramePlacements(model, data)
        # dimensionless like the kinematics' Jacobians: linear rows over the length
        # scale, translational coordinates times it
        cols = np.where(self.translational, self.length, 1.0)
        out = np.abs(J[2:5]) * np.array([[1.0 / self.length], [1.0], [1.0]]) * cols
        for j in range(1, model.njoints):
            iv, nv = int(model.idx_vs[j]), model.joints[j].nv
            if np.max(out[:, iv : iv + nv], initial=0.0) > PLANE_TOL:
                raise MechanismError(
                    f"{self.path.name}: joint {format_value(model.names[j])} moves out of the "
                    "base's xy plane (a revolute joint must turn about z, a prismatic one "
                    "slide in the plane, at home)"
                )
        for c, (f1, f2) in zip(self.closures, self.closure_fids, strict=True):
            dz = float(data.oMf[f1].translation[2] - data.oMf[f2].translation[2])
            tilt = max(abs(data.oMf[f].rotation[2, 2]) for f in (f1, f2))
            if abs(dz) > PLANE_TOL * self.length or abs(tilt - 1.0) > PLANE_TOL:
                raise MechanismError(
                    f"{self.path.name}: <loop_closure name={format_value(c.name)}> is not "
                    f"planar: its frames lie {format_value(abs(dz))} m apart in z or their z "
                    "axes are not the base's"
                )

    def _check_internal(self, q: np.ndarray) -> None:
        """No internal joint moves the task frame or a closure (at home; for a prismatic
        joint the column is its axis, nonzero exactly when the frame is moved by it)."""
        _, J = self.residual_jacobian(q, None, full=True)
        for name, iv in zip(self.params.internal, self.internal_v, strict=True):
            col = np.abs(J[:, iv])
            hit = np.flatnonzero(col > PLANE_TOL)
            if hit.size:
                k = int(hit[0])
                if k >= self.n_closure_rows:
                    what = f"the task frame {format_value(self.params.task_frame)}"
                else:
                    what = f"closure {format_value(self.closures[k // 2].name)}"
                raise ConfigError(
                    f"joint {format_value(name)} moves {what}: that is kinematic redundancy, "
                    "not internal redundancy (an internal joint must move only masses)",
                    key="robot.internal",
                )

    def _stroke_and_home(self) -> Tuple[float, np.ndarray]:
        model = self.model
        strokes, home = [], []
        for name, iq in zip(self.params.internal, self.internal_q, strict=True):
            lo, hi = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
            if not (lo < 0.0 < hi) or not (math.isfinite(lo) and math.isfinite(hi)):
                raise ConfigError(
                    f"the limits [{format_value(lo)}, {format_value(hi)}] m of joint "
                    f"{format_value(name)} must straddle 0 (the masses plan about s = 0)",
                    key="robot.internal",
                )
            strokes.append(min(hi, -lo))
            home.append(float(self.home_given[iq]))
        return min(strokes), np.array(home)

    def moved_by_internal(self) -> List[int]:
        """Joint ids whose bodies an internal joint moves (its subtree, itself included)."""
        model = self.model
        out: set = set()
        for name in self.params.internal:
            out.update(int(k) for k in model.subtrees[model.getJointId(name)])
        return sorted(out)

    # -- kinematics of one configuration --------------------------------------------------
    def task_pose(self, q: np.ndarray) -> np.ndarray:
        """The task coordinates at q: x, y [m] (and phi [rad])."""
        pin.framesForwardKinematics(self.model, self.data, q)
        M = self.data.oMf[self.task_fid]
        out = [M.translation[0], M.translation[1]]
        if self.n_task == 3:
            out.append(math.atan2(M.rotation[1, 0], M.rotation[0, 0]))
        return np.array(out)

    def residual_jacobian(
        self, q: np.ndarray, target: Optional[np.ndarray], full: bool = False
    ) -> Tuple[np.ndarray, np.ndarray]:
        """The closures' and (with ``target``) the task's residuals and their Jacobian.

        Args:
            q: Tree configuration.
            target: Task coordinates [m, rad]; None for the closures alone (or, with
                ``full``, the task rows' Jacobian with a zero residual).
            full: The Jacobian in every velocity coordinate (else in the unknowns).

        Returns:
            ``(r, J)``: residuals (closure x, y per closure [m], then the task's [m,
            rad]) and their Jacobian, unscaled.
        """
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        with_task = target is not None or full
        n = self.n_closure_rows + (self.n_task if with_task else 0)
        r = np.zeros(n)
        J = np.zeros((n, model.nv))
        k = 0
        for f1, f2 in self.closure_fids:
            r[k : k + 2] = (data.oMf[f1].translation - data.oMf[f2].translation)[:2]
            J[k : k + 2] = (
                pin.getFrameJacobian(model, data, f1, _LWA)[:2]
                - pin.getFrameJacobian(model, data, f2, _LWA)[:2]
            )
            k += 2
        if with_task:
            Jt = pin.getFrameJacobian(model, data, self.task_fid, _LWA)
            J[k : k + 2] = Jt[:2]
            if self.n_task == 3:
                J[k + 2] = Jt[5]
            if target is not None:
                M = data.oMf[self.task_fid]
                r[k] = M.translation[0] - target[0]
                r[k + 1] = M.translation[1] - target[1]
                if self.n_task == 3:
                    phi = math.atan2(M.rotation[1, 0], M.rotation[0, 0])
                    r[k + 2] = wrap_angle(phi - target[2])
        return r, (J if full else J[:, self.unknown_v])

    def scaled_error(self, r: np.ndarray) -> float:
        """Largest scaled residual: positions over the length scale, angles in rad."""
        return float(np.max(np.abs(r) * self.row_scale[: r.size], initial=0.0))

    def drift(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The rows' second time derivative at zero joint acceleration (Pinocchio's frame
        accelerations: classical for the origins, angular for phi), (rows,)."""
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        out = np.zeros(self.n_closure_rows + self.n_task)
        k = 0
        for f1, f2 in self.closure_fids:
            a1 = pin.getFrameClassicalAcceleration(model, data, f1, _LWA).linear
            a2 = pin.getFrameClassicalAcceleration(model, data, f2, _LWA).linear
            out[k : k + 2] = (a1 - a2)[:2]
            k += 2
        at = pin.getFrameClassicalAcceleration(model, data, self.task_fid, _LWA)
        out[k : k + 2] = at.linear[:2]
        if self.n_task == 3:
            out[k + 2] = at.angular[2]
        return out

    def newton(
        self,
        q: np.ndarray,
        target: Optional[np.ndarray],
        max_iterations: int = MAX_ITERATIONS,
        unknowns: Optional[Sequence[int]] = None,
    ) -> Configuration:
        """Damped Newton on the closures (and the task, with ``target``) from q.

        Steps are limited to :data:`MAX_STEP` per scaled coordinate and halved until the
        residual decreases. With ``target`` None and all unknowns, each step is the
        least-norm one (the closures alone are underdetermined).

        Args:
            q: Starting configuration.
            target: Task coordinates [m, rad], or None.
            max_iterations: Iteration budget.
            unknowns: Columns (indices into the unknowns) to move; all by default.

        Returns:
            The last configuration; its ``residual`` says whether it converged
            (``<= ASSEMBLY_TOL``).
        """
        model = self.model
        cols = list(range(len(self.unknown_v))) if unknowns is None else list(unknowns)
        vcols = [self.unknown_v[c] for c in cols]
        col_scale = self.col_scale[cols]
        r, J = self.residual_jacobian(q, target)
        err = self.scaled_error(r)
        for _ in range(max_iterations):
            if err <= ASSEMBLY_TOL:
                break
            Js = (J[:, cols] * col_scale) * self.row_scale[: r.size, None]
            rs = r * self.row_scale[: r.size]
            if Js.shape[0] == Js.shape[1]:
                try:
                    step = np.linalg.solve(Js, -rs)
                except np.linalg.LinAlgError:
                    step = np.linalg.lstsq(Js, -rs, rcond=None)[0]
            else:
                step = np.linalg.lstsq(Js, -rs, rcond=None)[0]
            big = float(np.max(np.abs(step), initial=0.0))
            if big > MAX_STEP:
                step *= MAX_STEP / big
            dv = np.zeros(model.nv)
            dv[vcols] = step * col_scale
            alpha = 1.0
            while True:
                q_try = pin.integrate(model, q, alpha * dv)
                r_try, J_try = self.residual_jacobian(q_try, target)
                err_try = self.scaled_error(r_try)
                if err_try < err or alpha < 1e-3:
                    break
                alpha *= 0.5
            if not err_try < err:
                break  # no descent left: not closable from here
            q, r, J, err = q_try, r_try, J_try, err_try
        return Configuration(q, err, J)

    def blocks(self, J: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """The scaled closure Jacobian in the passive joints, J_cp (square), and the
        scaled map of the actuated joints' rates to the task's, J_fwd = J_ta - J_tp
        J_cp^-1 J_ca, from the Jacobian of the closures' and the task's rows in the
        unknowns (actuated first)."""
        Js = (J * self.col_scale) * self.row_scale[:, None]
        nc, na = self.n_closure_rows, self.n_act
        Jcp, Jca = Js[:nc, na:], Js[:nc, :na]
        Jta, Jtp = Js[nc:, :na], Js[nc:, na:]
        if nc == 0:
            return Jcp, Jta
        return Jcp, Jta - Jtp @ np.linalg.solve(Jcp, Jca)

    def singular(self, J: np.ndarray) -> Tuple[str, float, float, float]:
        """``(kind, cond, det_cp, det_fwd)`` of a configuration's Jacobian: kind is
        ``"parallel"``, ``"serial"`` or ``""`` (neither), cond the condition number that
        decided it, and the two determinants (their signs give the working mode)."""
        nc = self.n_closure_rows
        Jcp = ((J * self.col_scale) * self.row_scale[:, None])[:nc, self.n_act :]
        if nc:
            cond_p = float(np.linalg.cond(Jcp))
            if not cond_p <= PARALLEL_COND_MAX:
                return "parallel", cond_p, float(np.linalg.det(Jcp)), math.nan
        Jcp, Jfwd = self.blocks(J)
        cond_s = float(np.linalg.cond(Jfwd))
        det_p = float(np.linalg.det(Jcp)) if nc else 1.0
        det_f = float(np.linalg.det(Jfwd))
        if not cond_s <= SERIAL_COND_MAX:
            return "serial", cond_s, det_p, det_f
        return "", cond_s, det_p, det_f

    # -- home -----------------------------------------------------------------------------
    def _assemble(self, q0: np.ndarray) -> Configuration:
        """Close the loops from the home guess (least-norm steps over the unknowns); the
        task rows' Jacobian of the result comes along."""
        conf = self.newton(q0, None, max_iterations=200)
        if conf.residual > ASSEMBLY_TOL:
            raise ConfigError(
                f"the loops cannot be closed from this home: closure residual "
                f"{conf.residual * self.length:.3g} m left (length scale {self.length:.3g} "
                "m); give a home nearer an assembly",
                key="robot.home",
            )
        _, J = self.residual_jacobian(conf.q, None, full=True)
        return Configuration(conf.q, conf.residual, J[:, self.unknown_v])

    def _home_signs(self) -> Tuple[float, float]:
        kind, cond, det_p, det_f = self.singular(self.home.J)
        if kind == "parallel":
            raise ConfigError(
                f"the assembled home is at a parallel singularity (condition number "
                f"{cond:.3g} of the closures' Jacobian in the passive joints, limit "
                f"{PARALLEL_COND_MAX:.3g})",
                key="robot.home",
            )
        if kind == "serial":
            raise ConfigError(
                f"the actuated joints cannot move the task frame "
                f"{format_value(self.params.task_frame)} in every task coordinate at home "
                f"(condition number {cond:.3g} of the map from their rates to the task's, "
                f"limit {SERIAL_COND_MAX:.3g}): they do not drive it, or home is at a serial "
                "singularity",
                key="robot.actuated",
            )
        return math.copysign(1.0, det_p), math.copysign(1.0, det_f)

    def sample_configurations(self) -> List[np.ndarray]:
        """The assembled home and up to :data:`SAMPLE_CONFIGURATIONS` assemblies near it,
        the actuated joints moved by :data:`SAMPLE_PERTURBATION` and the loops closed
        over the passive joints (the construction's checks run on them)."""
        out = [self.home.q]
        rng = np.random.default_rng(_SEED)
        passive = list(range(self.n_act, len(self.unknown_v)))
        for _ in range(SAMPLE_CONFIGURATIONS):
            dv = np.zeros(self.model.nv)
            step = rng.uniform(-SAMPLE_PERTURBATION, SAMPLE_PERTURBATION, self.n_act)
            dv[self.actuated_v] = step * self.col_scale[: self.n_act]
            q = pin.integrate(self.model, self.home.q, dv)
            if passive and self.closures:
                conf = self.newton(q, None, unknowns=passive)
                if conf.residual > ASSEMBLY_TOL:
                    continue
                q = conf.q
            out.append(q)
        return out
