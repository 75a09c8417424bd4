"""MuJoCo model of the 3-RRR with sliding masses, and a forward simulation of a run on it.

An independent second engine for :mod:`rrr_pin.simulation`: the MJCF is generated from the
same :class:`~rrr_pin.params.RobotParams` (not from the URDF), MuJoCo computes its own
dynamics in its own coordinates, and the loops are closed by MuJoCo's soft equality
constraints. Only the planned efforts and the initial state are shared.

Model (:func:`mjcf_string`)
    Per leg i a body chain from the world: ``leg{i}_proximal`` at G_i on a hinge
    ``leg{i}_theta`` (axis z; the body's x axis is G_i -> B_i), ``leg{i}_distal`` at
    ``(l1, 0, 0)`` on a hinge ``leg{i}_elbow`` (relative angle beta_i - theta_i; x axis
    along B_i -> A_i, centre of mass at B_i), and the sliding point mass ``leg{i}_mass``
    on a slide ``leg{i}_slider`` along the distal x axis (s from B_i). The platform hangs
    from the world on two slides and a hinge (``platform_x``, ``platform_y``,
    ``platform_phi``), so its joint coordinates are exactly (x, y, phi). Inertias as in
    :mod:`rrr_pin.model` (slender rods with :data:`~rrr_pin.model.ROD_AXIAL_INERTIA` about
    their axis; the point mass gets :data:`POINT_INERTIA`, which MuJoCo needs > 0). Gravity
    along -z (it does no work in the plane). Each loop is closed at A_i by an
    ``<equality><connect>`` between ``leg{i}_distal`` (anchor ``(l2, 0, 0)``) and the
    platform; MuJoCo computes the platform-side anchor from the reference configuration
    ``qpos0``, where the loops are open, so it is overwritten after compiling with A_i in
    the platform frame (``eq_data[3:6]``). Motors (gear 1, unlimited) drive the base
    hinges and the slides.

Time step and inputs
    The simulation steps on the time grid of :func:`rrr_pin.simulation.build_schedule`
    (``dt / substeps``, steps split at the trajectory's breakpoints; ``opt.timestep`` is
    set before each step) with MuJoCo's RK4 integrator. MuJoCo holds ``ctrl`` constant
    during a step, so each step gets the Simpson average of the planned efforts over it
    (start, midpoint, end), which makes the impulse of every step right to O(h^5); the
    platform error is then O(h^2) (paper run, 8 steps per dt: 1e-7 m; holding the midpoint
    value instead: 8e-7 m; the value at the step's start: 1.8e-3 m).

Constraint softness
    MuJoCo's equality constraints are soft: the closure acceleration obeys a damped
    spring ``r'' = -b r' - k r`` reached only partly (impedance d < 1). Defaults:
    ``solref = (2 h, 1)`` (time constant two time steps, the stiffest MuJoCo accepts
    without its ``refsafe`` clamp; critically damped) and ``solimp = (0.9999, 0.9999,
    0.001, 0.5, 2)`` (impedance 0.9999 at any violation), with the Newton solver at
    tolerance 1e-12. Measured on the paper run (8 steps per dt, h = 0.625 ms): closure
    gap 7e-10 m and platform error 1e-7 m with MuJoCo 4.0.1 (1.3e-7 m and 1.6e-7 m with
    3.0.1); the platform error falls as h^2 (1.5e-6 m at 2 steps per dt, 2.4e-8 m at 16)
    and does not move when the time constant is doubled at fixed h, so the input hold,
    not the softness, limits it. MuJoCo's default softness (solref 0.02 1, solimp 0.9
    0.95) gives 1.6e-4 m of closure gap and platform error instead.

Which model
    A mechanism that builds its own (:meth:`Mechanism.mujoco_replay
    <rrr_pin.mechanism.Mechanism.mujoco_replay>`: the 3-RRR's, above, in
    :mod:`rrr_pin.robots.three_rrr.mujoco`) runs on it; any other runs from its MJCF
    (:meth:`Mechanism.mjcf <rrr_pin.mechanism.Mechanism.mjcf>`, the five-bar's
    :mod:`rrr_pin.robots.five_bar.mjcf`), read by name (:func:`_mjcf_replay`: the URDF's
    joints, motors ``tau1``.., ``f1``.., a site ``task`` and per loop k the sites
    ``loop{k}_a``, ``loop{k}_b``); both are stepped the same way. Five-bar, default
    square: end point error 1.0e-7 m, closure gap 1.5e-10 m.

``mujoco`` is imported only inside functions; without it they raise
:class:`MissingExtraError` (``pip install rrr-pin[validate]``).
"""

from __future__ import annotations

import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from .errors import MechanismError, MissingExtraError, RRRError, format_value
from .mechanism import MujocoReplay
from .robots.mjcf_common import DEFAULT_SOLIMP, POINT_INERTIA, import_mujoco

# re-exported: the 3-RRR's MuJoCo model lived here before rrr_pin.robots.three_rrr.mujoco
from .robots.three_rrr.mujoco import MujocoModel, load_mujoco, mjcf_string
from .simulation import (
    DEFAULT_SUBSTEPS,
    PlannedMotion,
    Schedule,
    SimulationResult,
    Tolerances,
    build_schedule,
    compare,
)

__all__ = [
    "DEFAULT_SOLIMP",
    "MUJOCO_TOLERANCES",
    "MissingExtraError",
    "MujocoModel",
    "POINT_INERTIA",
    "import_mujoco",
    "load_mujoco",
    "mjcf_string",
    "simulate_mujoco",
]

#: MuJoCo tolerances: the issue's 1e-3 m goal for the position; 4e-3 rad moves a platform
#: vertex (radius 0.25 m) by 1e-3 m; closure gap 1e-4 m. Measured on the paper run with the
#: defaults: see the module docstring and the validate report.
MUJOCO_TOLERANCES = Tolerances(position_m=1e-3, orientation_rad=4e-3, constraint_m=1e-4)


def _step_through(mujoco: Any, m: Any, d: Any, sched: Schedule, act_ids, record) -> float:
    """Step the model over the schedule's steps, each with its held (Simpson-averaged)
    input on the motors ``act_ids``, calling ``record(j)`` at every step boundary
    (``record(0)`` first); returns the integration's wall time [s]."""
    record(0)
    u = sched.u_average()
    dts = np.diff(sched.t)
    run0 = time.perf_counter()
    for j in range(dts.shape[0]):
        m.opt.timestep = float(dts[j])
        d.ctrl[act_ids] = u[j]
        mujoco.mj_step(m, d)
        mujoco.mj_kinematics(m, d)
        record(j + 1)
    return time.perf_counter() - run0


def _common_settings(mujoco: Any, sched: Schedule, h_nom: float) -> Dict[str, Any]:
    """The replay settings every robot's MuJoCo run reports."""
    return {
        "integrator": "MuJoCo RK4",
        "mujoco_version": str(mujoco.__version__),
        "substeps_per_dt": sched.substeps,
        "steps": int(sched.t.shape[0] - 1),
        "timestep_s": h_nom,
        "inputs": sched.inputs + " (Simpson average over each step, held)",
    }


def simulate_mujoco(
    plan: PlannedMotion,
    substeps: int = DEFAULT_SUBSTEPS,
    inputs: str = "planned",
    solref: Optional[Tuple[float, float]] = None,
    solimp: Sequence[float] = DEFAULT_SOLIMP,
    schedule: Optional[Schedule] = None,
) -> SimulationResult:
    """Forward-simulate the run in MuJoCo from its planned initial state.

    Args:
        plan: The planned motion (and its efforts).
        substeps: Steps per dt (see :func:`rrr_pin.simulation.build_schedule`).
        inputs: ``"planned"`` or ``"linear"``.
        solref: Loop-closure (timeconst [s], dampratio); default ``(2 h, 1)`` with
            h = dt / substeps. MuJoCo's own default is (0.02, 1).
        solimp: Loop-closure impedance (default :data:`DEFAULT_SOLIMP`).
        schedule: A schedule already built (then ``substeps`` and ``inputs`` are its own).

    Returns:
        The simulated motion compared with the plan at every step boundary (no energy
        columns: soft constraints do work).

    Raises:
        MissingExtraError: mujoco is not installed.
        MechanismError: A robot without a model of its own nor an MJCF, or whose MJCF
            lacks a name the replay reads (:func:`_mjcf_replay`).
        ValueError: ``solref`` or ``solimp`` given for a robot without a model of its
            own (its MJCF sets them).
    """
    mujoco = import_mujoco()
    sched = schedule if schedule is not None else build_schedule(plan, substeps, inputs)
    h_nom = plan.dt / sched.substeps
    robot = plan.robot
    st = plan.state(0, float(sched.t[0]))
    # the mechanism's own model (the 3-RRR's), else its MJCF read by name
    replay = robot.mujoco_replay(mujoco, plan.replay, st.q, st.v, h_nom, solref, solimp)
    if replay is None:
        replay = _mjcf_replay(mujoco, plan, st, h_nom, solref, solimp)
    n = sched.t.shape[0]
    pose: List[np.ndarray] = [np.empty(0)] * n
    sl: List[np.ndarray] = [np.empty(0)] * n
    viol = np.empty(n)

    def record(j: int) -> None:
        pose[j], sl[j], viol[j] = replay.read()

    t_run = _step_through(mujoco, replay.model, replay.data, sched, replay.actuators, record)
    settings = {
        **_common_settings(mujoco, sched, h_nom),
        **replay.settings,
        "input_time_s": sched.build_time_s,
        "integration_time_s": t_run,
        "model_build_time_s": replay.build_time_s,
    }
    return compare(
        "mujoco",
        sched,
        np.array(pose, dtype=float),
        np.array(sl, dtype=float),
        viol,
        None,
        None,
        sched.build_time_s + t_run,
        settings,
    )


def _mjcf_replay(
    mujoco: Any,
    plan: PlannedMotion,
    st: Any,
    h_nom: float,
    solref: Optional[Tuple[float, float]],
    solimp: Sequence[float],
) -> MujocoReplay:
    """MuJoCo's replay model of a mechanism that builds none of its own
    (:meth:`Mechanism.mujoco_replay <rrr_pin.mechanism.Mechanism.mujoco_replay>` None),
    from its MJCF
    (:meth:`Mechanism.mjcf <rrr_pin.mechanism.Mechanism.mjcf>` at the step h_nom [s]).

    What it reads of the MJCF, by name: a joint for each joint of the replay tree's URDF
    (of one coordinate, or a planar joint as the slides ``<name>_x``, ``<name>_y`` and the
    hinge ``<name>_phi``; the initial state is copied joint by joint), a motor per
    effort (``tau1``.., then ``f1``..), a site ``task`` at the task point (its x, y are
    compared with the plan, and its rotation about z for a task with phi) and, per loop
    closure k of the URDF, the sites ``loop{k}_a`` and ``loop{k}_b`` its ``<connect>``
    joins (their gap is the closure violation). The stepping is every robot's (Simpson
    average of the planned efforts held over each step); the closure's solref and solimp
    are the MJCF's own, reported from the compiled model.

    Args:
        mujoco: The ``mujoco`` module.
        plan: The planned motion.
        st: The replay tree's state at the replay's start (its ``q``, ``v``).
        h_nom: The nominal step [s].
        solref: Must be None (the MJCF's own).
        solimp: Must be :data:`DEFAULT_SOLIMP` (the MJCF's own).
    """
    robot = plan.robot
    if solref is not None or tuple(solimp) != tuple(DEFAULT_SOLIMP):
        raise ValueError(
            f"solref and solimp are the MJCF's own for mechanism {format_value(robot.kind)}"
        )
    xml = robot.mjcf(h_nom)
    build0 = time.perf_counter()
    try:
        m = mujoco.MjModel.from_xml_string(xml)
    except ValueError as e:
        raise RRRError(f"MuJoCo cannot compile the MJCF of {format_value(robot.kind)}: {e}") from e
    d = mujoco.MjData(m)
    t_build = time.perf_counter() - build0

    def find(kind: Any, name: str, what: str) -> int:
        i = int(mujoco.mj_name2id(m, kind, name))
        if i < 0:
            raise MechanismError(
                f"the MJCF of mechanism {format_value(robot.kind)} has no {what} "
                f"{format_value(name)} (MuJoCo's replay reads it)"
            )
        return i

    J = mujoco.mjtObj.mjOBJ_JOINT
    pm = plan.replay.dynamics.model
    v_name = {}
    for k in range(1, pm.njoints):
        name = str(pm.names[k])
        iq, iv = int(pm.idx_qs[k]), int(pm.idx_vs[k])
        if (pm.joints[k].nq, pm.joints[k].nv) == (4, 3) and pm.joints[k].shortname() == (
            "JointModelPlanar"
        ):
            # a planar joint is MuJoCo's slides <name>_x, <name>_y and hinge <name>_phi:
            # Pinocchio's (x, y, cos, sin) and body-frame velocity to their coordinates
            jx, jy, jphi = (find(J, f"{name}_{c}", "joint") for c in ("x", "y", "phi"))
            c, sn = st.q[iq + 2], st.q[iq + 3]
            vx, vy = st.v[iv], st.v[iv + 1]
            d.qpos[m.jnt_qposadr[jx]], d.qpos[m.jnt_qposadr[jy]] = st.q[iq], st.q[iq + 1]
            d.qpos[m.jnt_qposadr[jphi]] = np.arctan2(sn, c)
            d.qvel[m.jnt_dofadr[jx]] = c * vx - sn * vy
            d.qvel[m.jnt_dofadr[jy]] = sn * vx + c * vy
            d.qvel[m.jnt_dofadr[jphi]] = st.v[iv + 2]
            continue
        if pm.joints[k].nq != 1 or pm.joints[k].nv != 1:
            raise MechanismError(
                f"MuJoCo's replay of mechanism {format_value(robot.kind)} copies joints of "
                f"one coordinate and planar joints; {format_value(name)} has "
                f"{pm.joints[k].nq}"
            )
        j = find(J, name, "joint")
        d.qpos[m.jnt_qposadr[j]] = st.q[iq]
        d.qvel[m.jnt_dofadr[j]] = st.v[iv]
        v_name[iv] = name
    mujoco.mj_forward(m, d)
    isl = [int(m.jnt_qposadr[find(J, v_name[int(i)], "joint")]) for i in plan.replay.sliders]
    sizes = robot.sizes
    motors = [f"tau{i}" for i in range(1, sizes.actuated + 1)]
    motors += [f"f{i}" for i in range(1, sizes.internal + 1)]
    act_ids = [find(mujoco.mjtObj.mjOBJ_ACTUATOR, nm, "motor") for nm in motors]
    S = mujoco.mjtObj.mjOBJ_SITE
    task_site = find(S, "task", "site")
    n_loops = len(plan.replay.dynamics.constraint_models)
    side_a = [find(S, f"loop{k}_a", "site") for k in range(1, n_loops + 1)]
    side_b = [find(S, f"loop{k}_b", "site") for k in range(1, n_loops + 1)]
    eqs = [
        find(mujoco.mjtObj.mjOBJ_EQUALITY, f"loop{k}", "equality") for k in range(1, n_loops + 1)
    ]
    # the task site's x, y, and its rotation about z for a task with phi
    with_phi = "phi" in tuple(robot.task_names)

    def read() -> Tuple[np.ndarray, np.ndarray, float]:
        pose = np.empty(3 if with_phi else 2)
        pose[:2] = d.site_xpos[task_site, :2]
        if with_phi:
            R = d.site_xmat[task_site]  # row-major 3 x 3
            pose[2] = np.arctan2(R[3], R[0])
        gap = d.site_xpos[side_a, :2] - d.site_xpos[side_b, :2]
        return pose, d.qpos[isl], float(np.max(np.abs(gap))) if n_loops else 0.0

    settings = {
        "mjcf": f"mechanism {format_value(robot.kind)}'s own (Mechanism.mjcf)",
        "solref": [float(x) for x in m.eq_solref[eqs[0]]] if eqs else None,
        "solimp": [float(x) for x in m.eq_solimp[eqs[0]]] if eqs else None,
        "solver": "Newton",
        "solver_tolerance": float(m.opt.tolerance),
    }
    return MujocoReplay(m, d, act_ids, read, settings, t_build)
