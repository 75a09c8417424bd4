"""The 3-RRR's closed-loop inverse dynamics on Pinocchio, its affine form, the baselines.

The generic solver (``pin.rnea`` on the tree, closure forces from the unactuated rows) is
:class:`rrr_pin.closed_loop.ConstrainedInverseDynamics`. :class:`RRRDynamics` maps the
platform motion and the slider motion to the tree state through :mod:`rrr_pin.kinematics`
and returns the base torques ``tau`` and slider forces ``f``. Because the elbow and platform
accelerations do not depend on the slider accelerations ``sdd``, the efforts are affine in
``sdd``:
``tau = tau0 + B sdd`` and ``f = f0 + C sdd`` (:meth:`RRRDynamics.affine`;
:meth:`RRRDynamics.affine_and_efforts` gives the form and the efforts at one sdd together).

Hot path (a few microseconds per call matter: one call per time step and actuator set).
:class:`RRRDynamics` does the same algebra as :class:`ConstrainedInverseDynamics` with the
index work done once at construction: the state is gathered as Python floats and scattered
by precomputed maps (from the model's ``idx_q`` / ``idx_v``) into a work buffer; the closure
Jacobians come from one batched Pinocchio call, on copies of the closures made at
construction (checked there against the closures' own ``calc`` + ``jacobian``); the affine
form reads the joint Jacobians left by ``crba`` in the WORLD convention (also checked at
construction); ``J_p^T lam = rhs`` is one LAPACK ``dgesv`` (LU). Nothing is cached between
calls, so changes to ``model`` (e.g. its gravity) apply at once; the closures themselves are
read at construction.
"""

from __future__ import annotations

import math
from operator import itemgetter
from typing import TYPE_CHECKING, NamedTuple, Optional, Tuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike
from scipy.linalg.lapack import dgesv

from ...closed_loop import (  # noqa: F401  (re-exported: the generic solver's old home)
    PLANAR_ROWS,
    ClosedLoopResult,
    ClosureResiduals,
    ConstrainedInverseDynamics,
    _lu_suspect,
    _refuse_singular,
)
from ...errors import ModelError, format_value
from ...mechanism import AffineForm  # (also imported from here: its old home)
from .batch import EffortPolynomials, effort_polynomials, platform_rows
from .batch import efforts as batch_efforts
from .kinematics import LegKinematics, inverse_kinematics
from .model import LoadedModel, load
from .params import RobotParams

if TYPE_CHECKING:
    from ...mechanism import ReplayTree

__all__ = [
    "AffineForm",
    "Baseline",
    "ClosedLoopResult",
    "ClosureResiduals",
    "ConstrainedInverseDynamics",
    "InverseDynamicsResult",
    "Linearisation",
    "PLANAR_ROWS",
    "RRRDynamics",
    "RRRState",
]

_F64 = np.dtype(np.float64)
_REAL = frozenset((float, int, np.float64))
_IDX3 = np.arange(3)


def _floats3(v) -> list:
    """Three components as Python floats, with numpy's assignment rules (``q[idx] = v``)."""
    tv = type(v)
    if tv is np.ndarray:
        if v.dtype is _F64 and v.shape == (3,):
            return v.tolist()
    elif (tv is tuple or tv is list) and len(v) == 3:
        a, b, c = v
        if type(a) in _REAL and type(b) in _REAL and type(c) in _REAL:
            return [float(a), float(b), float(c)]
    out = np.zeros(3)
    out[_IDX3] = v  # as the original ``q[idx] = v``: same broadcasting, same errors
    return out.tolist()


def _kin18(kin: LegKinematics) -> list:
    """theta, beta, thetad, betad, thetadd, betadd of the legs as 18 Python floats."""
    th, be, thd, bed, thdd, bedd = (
        kin.theta,
        kin.beta,
        kin.thetad,
        kin.betad,
        kin.thetadd,
        kin.betadd,
    )
    nd, f64, s3 = np.ndarray, _F64, (3,)
    if (
        type(th) is nd
        and type(be) is nd
        and type(thd) is nd
        and type(bed) is nd
        and type(thdd) is nd
        and type(bedd) is nd
        and th.dtype is f64
        and be.dtype is f64
        and thd.dtype is f64
        and bed.dtype is f64
        and thdd.dtype is f64
        and bedd.dtype is f64
        and th.shape == s3
        and be.shape == s3
        and thd.shape == s3
        and bed.shape == s3
        and thdd.shape == s3
        and bedd.shape == s3
    ):
        return [
            *th.tolist(),
            *be.tolist(),
            *thd.tolist(),
            *bed.tolist(),
            *thdd.tolist(),
            *bedd.tolist(),
        ]
    return [
        *_floats3(th),
        *_floats3(be),
        *_floats3(thd),
        *_floats3(bed),
        *_floats3(thdd),
        *_floats3(bedd),
    ]


def _pose3(v) -> list:
    """``[float(c) for c in v]``, exactly three of them (fast paths for the usual types)."""
    tv = type(v)
    if tv is np.ndarray and v.dtype is _F64 and v.shape == (3,):
        return v.tolist()
    x, y, z = (float(c) for c in v)
    return [x, y, z]


class RRRState(NamedTuple):
    """Tree state of the 3-RRR model.

    Attributes:
        q: Configuration (nq,).
        v: Velocity (nv,).
        a: Acceleration (nv,).
        kin: The legs' inverse kinematics it was built from.
    """

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    kin: LegKinematics


class InverseDynamicsResult(NamedTuple):
    """Base torques and slider forces of the 3-RRR with sliding masses.

    Attributes:
        tau: Base actuator torques [N m] (3,).
        f: Slider actuator forces [N] (3,), positive toward A_i.
        kin: Inverse kinematics of the legs at that instant.
        lam: Loop-closure forces [N] (6,), x and y per closure in the tip frame.
    """

    tau: np.ndarray
    f: np.ndarray
    kin: LegKinematics
    lam: np.ndarray


class Linearisation(NamedTuple):
    """Efforts and their first derivatives in the slider state (s, sd, sdd).

    ``tau + dtau @ [ds; dsd; dsdd]`` is the first-order model of the base torques around
    the state it was taken at (and ``f + df @ ...`` of the slider forces). The last three
    columns are the affine form's ``B`` and ``C`` (the efforts are affine in sdd).

    Attributes:
        tau: Base torques [N m] (3,).
        f: Slider forces [N] (3,).
        dtau: d tau / d(s, sd, sdd) (3, 9) [N m/m, N m/(m/s), N m/(m/s^2)].
        df: d f / d(s, sd, sdd) (3, 9) [N/m, N/(m/s), N/(m/s^2)].
        kin: Inverse kinematics of the legs at that instant.
    """

    tau: np.ndarray
    f: np.ndarray
    dtau: np.ndarray
    df: np.ndarray
    kin: LegKinematics


class RRRDynamics:
    """Closed-loop inverse dynamics of the 3-RRR with sliding masses, on Pinocchio.

    Args:
        robot: Robot parameters; the paper's if omitted. ``ms = 0`` gives the bare robot.
        loaded: An already loaded model (e.g. from a URDF file); generated from ``robot``
            if omitted.
    """

    def __init__(self, robot: Optional[RobotParams] = None, loaded: Optional[LoadedModel] = None):
        self.robot = robot or RobotParams()
        self.loaded = loaded if loaded is not None else load(self.robot)
        model = self.loaded.model
        self.model = model
        jid = {name: k for k, name in enumerate(model.names)}

        def iq(name: str) -> int:
            return model.joints[jid[name]].idx_q

        def iv(name: str) -> int:
            return model.joints[jid[name]].idx_v

        try:
            self.q_theta = np.array([iq(f"leg{i}_theta") for i in (1, 2, 3)])
            self.q_elbow = np.array([iq(f"leg{i}_elbow") for i in (1, 2, 3)])
            self.q_slider = np.array([iq(f"leg{i}_slider") for i in (1, 2, 3)])
            self.v_theta = np.array([iv(f"leg{i}_theta") for i in (1, 2, 3)])
            self.v_elbow = np.array([iv(f"leg{i}_elbow") for i in (1, 2, 3)])
            self.v_slider = np.array([iv(f"leg{i}_slider") for i in (1, 2, 3)])
            self.q_platform = iq("platform_joint")
            self.v_platform = iv("platform_joint")
        except KeyError as e:
            raise ModelError(
                f"the URDF lacks joint {format_value(e.args[0])} of the 3-RRR layout"
            ) from e
        if len(self.loaded.constraint_models) != 3:
            raise ModelError(
                f"expected 3 loop closures, found {len(self.loaded.constraint_models)}"
            )
        actuated = np.concatenate([self.v_theta, self.v_slider])
        self.cid = ConstrainedInverseDynamics(
            model, self.loaded.constraint_models, actuated, rows=PLANAR_ROWS
        )
        self.data = self.cid.data
        self._setup_fast_path()

    def replay_tree(self) -> ReplayTree:
        """This tree as :class:`~rrr_pin.mechanism.ReplayTree` for the forward-dynamics
        replay: the efforts by :meth:`inverse_dynamics` per state, the task the planar
        platform joint's minimal coordinates (x, y, phi); its ``owner`` is this model."""
        from ...mechanism import ReplayTree

        vp = int(self.v_platform)

        def state(pose, twist, acc, s, sd, sdd):
            st = self.state(pose, twist, acc, s, sd, sdd)
            return st.q, st.v, st.a

        def efforts(pose, twist, acc, s, sd, sdd) -> np.ndarray:
            out = np.empty((len(pose), 6))
            for j in range(len(pose)):
                r = self.inverse_dynamics(pose[j], twist[j], acc[j], s[j], sd[j], sdd[j])
                out[j, :3], out[j, 3:] = r.tau, r.f
            return out

        def task(x: np.ndarray) -> np.ndarray:
            return x[vp : vp + 3]

        actuated = np.concatenate([self.v_theta, self.v_slider]).astype(int)
        massless = not self.robot.ms > 0.0
        return ReplayTree(
            self.cid, actuated, self.v_slider.astype(int), state, efforts, task, massless, self
        )

    # -- hot path: precomputed layout ------------------------------------------------------
    # The state is gathered as a flat list of Python floats in a fixed "canonical" order
    # (:meth:`_canonical`), then scattered to (q, v, a) by index maps built here from the
    # model's idx_q / idx_v, so any joint ordering of the URDF works.
    _ZERO = 34  # canonical slot holding 0.0 (coordinates the 3-RRR does not set)
    _SDD = 35  # first of the three slider accelerations, appended for the full state

    def _setup_fast_path(self) -> None:
        model, cid = self.model, self.cid
        nq, nv = model.nq, model.nv
        Z = self._ZERO
        qmap, vmap, amap, amap0 = [Z] * nq, [Z] * nv, [Z] * nv, [Z] * nv
        # Same order of assignment as a vectorised construction would use.
        for idx, first in ((self.q_theta, 0), (self.q_elbow, 3), (self.q_slider, 6)):
            for i in range(3):
                qmap[int(idx[i])] = first + i
        for k in range(4):
            qmap[self.q_platform + k] = 9 + k
        for idx, first in ((self.v_theta, 13), (self.v_elbow, 16), (self.v_slider, 19)):
            for i in range(3):
                vmap[int(idx[i])] = first + i
        for k in range(3):
            vmap[self.v_platform + k] = 22 + k
        for amp, first_sdd in ((amap, self._SDD), (amap0, None)):
            slots: Tuple[Tuple[np.ndarray, Optional[int]], ...] = (
                (self.v_theta, 25),
                (self.v_elbow, 28),
                (self.v_slider, first_sdd),
            )
            for idx, first_a in slots:
                for i in range(3):
                    amp[int(idx[i])] = Z if first_a is None else first_a + i
            for k in range(3):
                amp[self.v_platform + k] = 31 + k
        self._nq, self._nv = nq, nv
        self._gather_state = itemgetter(*(qmap + vmap + amap))
        self._gather_state0 = itemgetter(*(qmap + vmap + amap0))
        # Work buffer of the internal state (q, v, a); never handed out.
        self._buf = np.zeros(nq + 2 * nv)
        self._bq, self._bv, self._ba = (
            self._buf[:nq],
            self._buf[nq : nq + nv],
            self._buf[nq + nv :],
        )

        # Passive rows: J_p^T lam = rhs_p; actuated rows: u = rhs_a - J_a^T lam. From the
        # stacked closure Jacobians J (all rows), J_p = J[sel][:, passive] is gathered in
        # C order, so that J_p^T is in Fortran order for LAPACK; J_a likewise.
        sel = cid._sel
        self._np = cid.passive.size
        self._passive, self._actuated = cid.passive, cid.actuated
        self._idx_Jp = sel[:, None] * nv + cid.passive[None, :]
        self._idx_Ja = sel[:, None] * nv + cid.actuated[None, :]
        # Right-hand sides of the affine form, [rnea(q, v, a0) | M[:, sliders]] on the
        # passive and actuated rows, kept transposed (C order) for the same reason; only
        # M's upper triangle is read (crba's contract).
        self._idx_MT = []
        for rows in (cid.passive, cid.actuated):
            idx = np.empty((3, rows.size), dtype=np.intp)
            for r, row in enumerate(rows.tolist()):
                for k, j in enumerate(self.v_slider):
                    lo, hi = min(row, int(j)), max(row, int(j))
                    idx[k, r] = lo * nv + hi
            self._idx_MT.append(idx)
        self._rhsT_p = np.zeros((4, cid.passive.size))
        self._rhsT_a = np.zeros((4, cid.actuated.size))
        # U = [tau0 B; f0 C] (6, 4) (rows: thetas then sliders) is computed as U^T (4, 6)
        # and read as tau0 (3), B (9), f0 (3), C (9): U[i, j] = U^T.flat[6 j + i].
        n_a = cid.actuated.size
        self._idx_form = np.array(
            [
                j * n_a + i
                for i, j in [(i, 0) for i in range(3)]
                + [(i, 1 + k) for i in range(3) for k in range(3)]
                + [(3 + i, 0) for i in range(3)]
                + [(3 + i, 1 + k) for i in range(3) for k in range(3)]
            ]
        )
        # linearise(): the slider columns of (nv, nv) matrices, gathered flat, and a buffer
        self._idx_slider_cols = np.arange(nv)[:, None] * nv + self.v_slider[None, :]
        self._lin_rhs = np.zeros((nv, 10))
        self._setup_constraints()
        self._crba_world = self._crba_world_gives_jacobians()

    def _setup_constraints(self) -> None:
        """Constraint Jacobians of the hot path: Pinocchio's batched ``getConstraintsJacobian``
        on generic ``ConstraintModel`` copies of the closures, when it reproduces the closures'
        own ``calc`` + ``jacobian`` exactly on this model; else those, one by one."""
        model, cid = self.model, self.cid
        self._constraints = list(zip(cid.constraint_models, cid.constraint_datas, strict=True))
        self._batched = None
        try:
            vm, vd = pin.StdVec_ConstraintModel(), pin.StdVec_ConstraintData()
            for cm in cid.constraint_models:
                vm.append(pin.ConstraintModel(cm))
            for cm in vm:
                vd.append(cm.createData())
            elements = tuple(zip(list(vm), list(vd), strict=True))
            data = model.createData()
            q = pin.integrate(
                model,
                pin.neutral(model),
                np.random.default_rng(20240612).uniform(-1.0, 1.0, model.nv),
            )
            pin.computeJointJacobians(model, data, q)
            ref = []
            for cm in cid.constraint_models:
                cd = cm.createData()
                cm.calc(model, data, cd)
                ref.append(np.array(cm.jacobian(model, data, cd)))
            for cm, cd in elements:
                cm.calc(model, data, cd)
            J = np.array(pin.getConstraintsJacobian(model, data, vm, vd))
        except Exception:  # a Pinocchio without the generic constraint API
            return
        if (
            len(elements) == 3
            and J.shape == (3 * len(ref), model.nv)
            and np.array_equal(J, np.concatenate(ref))
        ):
            self._batched = (vm, vd, elements)

    def _crba_world_gives_jacobians(self) -> bool:
        """Whether ``crba`` in the WORLD convention also leaves the joint Jacobians that the
        constraints need (then the affine form skips ``computeJointJacobians``).

        Checked once on this model, against ``computeJointJacobians`` and the default crba.
        """
        model = self.model
        try:
            world = pin.Convention.WORLD
            q = pin.integrate(
                model,
                pin.neutral(model),
                np.random.default_rng(20240611).uniform(-1.0, 1.0, model.nv),
            )
            out = []
            for use_world in (False, True):
                data = model.createData()
                if use_world:
                    M = pin.crba(model, data, q, world)
                else:
                    M = pin.crba(model, data, q)
                    pin.computeJointJacobians(model, data, q)
                J = []
                for cm in self.cid.constraint_models:
                    cd = cm.createData()
                    cm.calc(model, data, cd)
                    J.append(np.array(cm.jacobian(model, data, cd)))
                out.append((np.triu(np.array(M)), np.concatenate(J)))
        except Exception:  # an older or newer Pinocchio without this behaviour
            return False
        (M0, J0), (M1, J1) = out
        if not np.any(J0):
            return False
        self._world = world
        return np.allclose(
            M0, M1, rtol=0, atol=1e-12 * max(1.0, float(np.max(np.abs(M0))))
        ) and np.array_equal(J0, J1)

    def _canonical(self, pose, twist, acc, s, sd, kin: Optional[LegKinematics]):
        """The tree state without the slider accelerations, as a flat list of floats."""
        if kin is None:
            kin = inverse_kinematics(self.robot, pose, twist, acc)
        x, y, phi = _pose3(pose)
        xd, yd, phid = _pose3(twist)
        xdd, ydd, phidd = _pose3(acc)
        (
            t0,
            t1,
            t2,
            b0,
            b1,
            b2,
            td0,
            td1,
            td2,
            bd0,
            bd1,
            bd2,
            tdd0,
            tdd1,
            tdd2,
            bdd0,
            bdd1,
            bdd2,
        ) = _kin18(kin)
        s0, s1, s2 = _floats3(s)
        sd0, sd1, sd2 = _floats3(sd)
        c, sn = math.cos(phi), math.sin(phi)
        # Planar joint: body-frame velocity vb = R^T pd; its derivative
        # ab = R^T pdd - phid E vb (E: +90 deg rotation).
        vbx, vby = c * xd + sn * yd, -sn * xd + c * yd
        return [
            t0,
            t1,
            t2,
            b0 - t0,
            b1 - t1,
            b2 - t2,
            s0,
            s1,
            s2,
            x,
            y,
            c,
            sn,
            td0,
            td1,
            td2,
            bd0 - td0,
            bd1 - td1,
            bd2 - td2,
            sd0,
            sd1,
            sd2,
            vbx,
            vby,
            phid,
            tdd0,
            tdd1,
            tdd2,
            bdd0 - tdd0,
            bdd1 - tdd1,
            bdd2 - tdd2,
            c * xdd + sn * ydd + phid * vby,
            -sn * xdd + c * ydd - phid * vbx,
            phidd,
            0.0,
        ], kin

    def _closure_jacobian(self, q: np.ndarray) -> np.ndarray:
        """The closures' Jacobians (all 3 rows of each) at q, stacked, (9, nv).

        The joint Jacobians at q must be in ``self.data`` already.
        """
        model, data = self.model, self.data
        if self._batched is not None:
            vm, vd, ((c1, d1), (c2, d2), (c3, d3)) = self._batched
            c1.calc(model, data, d1)
            c2.calc(model, data, d2)
            c3.calc(model, data, d3)
            return pin.getConstraintsJacobian(model, data, vm, vd)
        jac = []
        for cm, cd in self._constraints:
            cm.calc(model, data, cd)
            jac.append(cm.jacobian(model, data, cd))
        return np.concatenate(jac)

    def _solve(self, J: np.ndarray, rhs_p: np.ndarray, rhs_aT: np.ndarray):
        """Closure forces and actuated efforts from the stacked closure Jacobian J.

        ``rhs_p`` (n_p,) or (n_p, k), Fortran order, is overwritten; ``rhs_aT`` is the
        transpose of the actuated rows' right-hand side. Returns ``lam`` (as ``rhs_p``) and
        ``u^T = rhs_aT - lam^T J_a`` ((n_a,) or (k, n_a)).
        """
        lu, _, lam, info = dgesv(J.take(self._idx_Jp).T, rhs_p, 1, 1)
        if _lu_suspect(lu, info, self.cid.cond_max):
            _refuse_singular(J.take(self._idx_Jp).T, info, self.cid.cond_max)
        return lam, rhs_aT - np.dot(lam.T, J.take(self._idx_Ja))

    def _affine_core(self, canon: list):
        """``(Lam, U^T)``, (6, 4) and (4, 6): closure forces ``Lam @ [1, sdd]``, efforts
        ``[1, sdd] @ U^T``.

        One ``rnea`` at sdd = 0, one ``crba`` (the slider columns of M), the closure Jacobian
        and one LU solve with 4 right-hand sides. Nothing is cached between calls; ``Lam``
        lives in a work buffer (overwritten by the next call), ``U^T`` is a new array.
        """
        model, data = self.model, self.data
        self._buf[:] = self._gather_state0(canon)
        q = self._bq
        rp, ra = self._rhsT_p, self._rhsT_a
        r = pin.rnea(model, data, q, self._bv, self._ba)
        r.take(self._passive, out=rp[0], mode="clip")
        r.take(self._actuated, out=ra[0], mode="clip")
        if self._crba_world:
            M = pin.crba(model, data, q, self._world)
        else:
            M = pin.crba(model, data, q)
            pin.computeJointJacobians(model, data, q)
        idx_p, idx_a = self._idx_MT
        M.take(idx_p, out=rp[1:], mode="clip")
        M.take(idx_a, out=ra[1:], mode="clip")
        return self._solve(self._closure_jacobian(q), rp.T, ra)

    def _form(self, UT: np.ndarray, kin: LegKinematics) -> AffineForm:
        out = UT.take(self._idx_form)
        return AffineForm(
            out[0:3], out[3:12].reshape(3, 3), out[12:15], out[15:24].reshape(3, 3), kin
        )

    # -- state ----------------------------------------------------------------------------
    def state(
        self,
        pose: ArrayLike,
        twist: ArrayLike,
        acc: ArrayLike,
        s: ArrayLike,
        sd: ArrayLike,
        sdd: ArrayLike,
        kin: Optional[LegKinematics] = None,
    ) -> RRRState:
        """Tree state (q, v, a) of a platform motion and slider motion.

        Args:
            pose: Platform pose (x, y, phi) [m, m, rad].
            twist: Platform velocity (xd, yd, phid) [m/s, m/s, rad/s].
            acc: Platform acceleration (xdd, ydd, phidd) [m/s^2, m/s^2, rad/s^2].
            s: Slider positions [m].
            sd: Slider velocities [m/s].
            sdd: Slider accelerations [m/s^2].
            kin: Inverse kinematics, if already computed.
        """
        canon, kin = self._canonical(pose, twist, acc, s, sd, kin)
        buf = np.array(self._gather_state(canon + _floats3(sdd)))
        nq, nv = self._nq, self._nv
        return RRRState(buf[:nq], buf[nq : nq + nv], buf[nq + nv :], kin)

    # -- dynamics -------------------------------------------------------------------------
    def inverse_dynamics(
        self, pose, twist, acc, s, sd, sdd, kin: Optional[LegKinematics] = None
    ) -> InverseDynamicsResult:
        """Base torques and slider forces for a platform motion and slider motion.

        Args: as :meth:`state`.

        Returns:
            tau [N m], f [N], the leg kinematics and the closure forces.

        Raises:
            UnreachablePoseError, SerialSingularityError, ParallelSingularityError:
                from the inverse kinematics.
        """
        canon, kin = self._canonical(pose, twist, acc, s, sd, kin)
        model, data = self.model, self.data
        self._buf[:] = self._gather_state(canon + _floats3(sdd))
        q = self._bq
        r = pin.rnea(model, data, q, self._bv, self._ba)
        rhs_p, rhs_a = r.take(self._passive), r.take(self._actuated)
        pin.computeJointJacobians(model, data, q)
        lam, u = self._solve(self._closure_jacobian(q), rhs_p, rhs_a)
        return InverseDynamicsResult(u[0:3], u[3:6], kin, lam)

    def affine(self, pose, twist, acc, s, sd, kin: Optional[LegKinematics] = None) -> AffineForm:
        """Affine form of the efforts in the slider accelerations.

        Args: as :meth:`state`, without ``sdd``.

        Returns:
            ``tau0, B, f0, C`` with ``tau = tau0 + B sdd`` and ``f = f0 + C sdd``.
        """
        canon, kin = self._canonical(pose, twist, acc, s, sd, kin)
        return self._form(self._affine_core(canon)[1], kin)

    def affine_and_efforts(
        self, pose, twist, acc, s, sd, sdd, kin: Optional[LegKinematics] = None
    ) -> Tuple[AffineForm, InverseDynamicsResult]:
        """:meth:`affine` and :meth:`inverse_dynamics` at the same state, in one call.

        Args: as :meth:`state`.

        Returns:
            ``(form, result)``, equal to ``(affine(...), inverse_dynamics(...))`` up to
            round-off (the efforts are evaluated from the form, ``tau0 + B sdd``).
        """
        canon, kin = self._canonical(pose, twist, acc, s, sd, kin)
        Lam, UT = self._affine_core(canon)
        e = np.array([1.0] + _floats3(sdd))
        u = np.dot(e, UT)
        return (self._form(UT, kin), InverseDynamicsResult(u[0:3], u[3:6], kin, np.dot(Lam, e)))

    def effort_map(self, pose, twist, acc, kin: Optional[LegKinematics] = None) -> np.ndarray:
        """Closed-loop effort map of a platform motion: ``[tau; f] = E @ tau_tree``.

        ``E`` (6, nv) maps any tree effort (e.g. ``pin.rnea`` or its derivatives) to the
        base torques and slider forces. It depends on the closure Jacobians only, hence on
        the platform pose and the legs' angles, not on the slider coordinates: computed
        once per row, it serves every slider state of that row (see :meth:`linearise`).

        Args: as :meth:`state`, without the slider motion.
        """
        z = (0.0, 0.0, 0.0)
        canon, kin = self._canonical(pose, twist, acc, z, z, kin)
        self._buf[:] = self._gather_state0(canon)
        return self.cid.effort_map(self._bq.copy())

    def linearise(
        self,
        pose,
        twist,
        acc,
        s,
        sd,
        sdd,
        kin: Optional[LegKinematics] = None,
        effort_map: Optional[np.ndarray] = None,
    ) -> Linearisation:
        """Efforts and their derivatives in the slider positions, velocities, accelerations.

        The closure Jacobians do not depend on the slider coordinates (the closures sit on
        the distal links, which carry the sliders), so the effort map ``u = P(q) rnea`` has
        ``dP/ds = 0`` and the derivatives are ``P`` applied to the slider columns of
        Pinocchio's analytical RNEA derivatives (``computeRNEADerivatives``).

        Args:
            pose, twist, acc, s, sd, sdd, kin: as :meth:`state`.
            effort_map: :meth:`effort_map` of this platform motion, if already computed
                (skips the closure Jacobians and their solve: ~3x faster).

        Returns:
            The efforts and their (3, 9) Jacobians (columns s1..s3, sd1..sd3, sdd1..sdd3).
        """
        canon, kin = self._canonical(pose, twist, acc, s, sd, kin)
        model, data = self.model, self.data
        self._buf[:] = self._gather_state(canon + _floats3(sdd))
        q = self._bq
        dq, dv, M = pin.computeRNEADerivatives(model, data, q, self._bv, self._ba)
        rhs = self._lin_rhs  # [rnea | slider columns of d/dq, d/dv, M], (nv, 10)
        rhs[:, 0] = data.tau
        idx = self._idx_slider_cols
        rhs[:, 1:4] = dq.take(idx)
        rhs[:, 4:7] = dv.take(idx)
        rhs[:, 7:10] = M.take(idx)
        if effort_map is not None:
            E = effort_map @ rhs
        else:
            pin.computeJointJacobians(model, data, q)
            _, UT = self._solve(
                self._closure_jacobian(q),
                np.asfortranarray(rhs[self._passive]),
                rhs[self._actuated].T,
            )
            E = UT.T  # (6, 10): rows tau1..3, f1..3; columns value, d/ds, d/dsd, d/dsdd
        return Linearisation(
            E[0:3, 0].copy(), E[3:6, 0].copy(), E[0:3, 1:].copy(), E[3:6, 1:].copy(), kin
        )

    def residuals(self, pose, twist, acc, s, sd, sdd) -> ClosureResiduals:
        """Loop-closure residuals of the tree state built for this motion."""
        st = self.state(pose, twist, acc, s, sd, sdd)
        return self.cid.residuals(st.q, st.v, st.a)

    # -- batched (rrr_pin.batch: the same efforts from the equations of motion in closed
    # form, vectorised over rows; uses self.robot's parameters, not a loaded URDF's) ------
    def polynomials(self, pose, twist, acc, times=None) -> EffortPolynomials:
        """Coefficients of the efforts' exact polynomial form for N platform states.

        Args:
            pose: Platform poses [m, m, rad], (N, 3).
            twist: Platform velocities [m/s, m/s, rad/s], (N, 3).
            acc: Platform accelerations [m/s^2, m/s^2, rad/s^2], (N, 3).
            times: Row times [s], (N,), named in errors.

        Returns:
            :class:`rrr_pin.batch.EffortPolynomials`: ``tau = tau_c(s, sd) + b * sdd``,
            ``f = f_c(s) + ms * sdd`` per row, and their derivatives.

        Raises:
            KinematicsError: A row is unreachable or singular.
        """
        rows = platform_rows(self.robot, pose, twist, acc, times=times, check_crossing=False)
        return effort_polynomials(self.robot, rows)

    def inverse_dynamics_batch(self, pose, twist, acc, s, sd, sdd) -> Tuple[np.ndarray, np.ndarray]:
        """Base torques tau [N m] and slider forces f [N] of N states in one call.

        Args:
            pose, twist, acc: Platform motion, each (N, 3) (units as :meth:`polynomials`).
            s: Slider positions [m], (N, 3).
            sd: Slider velocities [m/s], (N, 3).
            sdd: Slider accelerations [m/s^2], (N, 3).

        Returns:
            ``(tau, f)``, each (N, 3); equal to :meth:`inverse_dynamics` row by row to
            round-off.
        """
        rows = platform_rows(self.robot, pose, twist, acc, check_crossing=False)
        return batch_efforts(self.robot, rows, s, sd, sdd)


class Baseline:
    """Torques ``taubar`` of the manipulator without internal redundancy.

    Args:
        robot: Parameters of the redundant robot.
        kind: ``"none"`` (no sliding mass: the paper's ms = 0) or ``"locked"`` (the mass
            present, held at s = 0).
    """

    def __init__(self, robot: RobotParams, kind: str = "none"):
        if kind not in ("none", "locked"):
            raise ValueError(f"baseline must be 'none' or 'locked', got {format_value(kind)}")
        self.kind = kind
        self.robot = robot if kind == "locked" else robot.with_(ms=0.0)
        self.dynamics = RRRDynamics(self.robot)

    def torques(self, pose, twist, acc, kin: Optional[LegKinematics] = None) -> np.ndarray:
        """Baseline base torques taubar [N m] at a platform motion."""
        z = np.zeros(3)
        return self.dynamics.inverse_dynamics(pose, twist, acc, z, z, z, kin).tau
