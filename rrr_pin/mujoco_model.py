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

``mujoco`` is imported only inside functions; without it they raise
:class:`MissingExtraError` (``pip install rrr-pin[validate]``).
"""

from __future__ import annotations

import time
from typing import Any, Dict, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from .errors import MissingExtraError, RRRError
from .params import RobotParams, three_rrr_robot
from .robots.three_rrr.mjcf import DEFAULT_SOLIMP, POINT_INERTIA, SOLVER_TOLERANCE, mjcf_text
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


def import_mujoco():
    """Import and return the ``mujoco`` module.

    Raises:
        MissingExtraError: mujoco is not installed.
    """
    try:
        import mujoco
    except ImportError as e:
        raise MissingExtraError("MuJoCo is not installed: pip install rrr-pin[validate]") from e
    return mujoco


def mjcf_string(
    robot: Optional[RobotParams] = None,
    timestep: float = 0.005 / DEFAULT_SUBSTEPS,
    solref: Optional[Tuple[float, float]] = None,
    solimp: Sequence[float] = DEFAULT_SOLIMP,
) -> str:
    """MJCF of the manipulator (:func:`rrr_pin.robots.three_rrr.mjcf.mjcf_text`), at the
    replay's default time step unless given.

    Args:
        robot: Parameters; the paper's if omitted.
        timestep: Nominal time step [s] (``opt.timestep``).
        solref: Loop-closure (timeconst [s], dampratio [-]); default ``(2 timestep, 1)``.
        solimp: Loop-closure impedance (d0, dwidth, width [m], midpoint, power).

    Returns:
        The MJCF document (deterministic for given arguments).
    """
    return mjcf_text(robot, timestep, solref, solimp)


class MujocoModel(NamedTuple):
    """A compiled MuJoCo model with the addresses the simulation needs.

    Attributes:
        model: ``mujoco.MjModel``.
        data: ``mujoco.MjData``.
        qpos: Joint name -> qpos address.
        qvel: Joint name -> qvel address.
        tips: Site ids of ``leg{i}_tip``.
        vertices: Site ids of ``platform_vertex{i}``.
        xml: The MJCF text.
    """

    model: Any
    data: Any
    qpos: Dict[str, int]
    qvel: Dict[str, int]
    tips: Tuple[int, int, int]
    vertices: Tuple[int, int, int]
    xml: str


def load_mujoco(
    robot: Optional[RobotParams] = None,
    timestep: float = 0.005 / DEFAULT_SUBSTEPS,
    solref: Optional[Tuple[float, float]] = None,
    solimp: Sequence[float] = DEFAULT_SOLIMP,
) -> MujocoModel:
    """Compile :func:`mjcf_string` and fix the platform-side anchors of the closures.

    Raises:
        MissingExtraError: mujoco is not installed.
        RRRError: MuJoCo refuses the model.
    """
    mujoco = import_mujoco()
    robot = robot or RobotParams()
    xml = mjcf_string(robot, timestep, solref, solimp)
    try:
        model = mujoco.MjModel.from_xml_string(xml)
    except ValueError as e:
        raise RRRError(f"MuJoCo cannot compile the generated MJCF: {e}") from e
    A = robot.platform_points
    for i in range(3):
        eq = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, f"loop{i + 1}")
        model.eq_data[eq, 3:6] = (A[i, 0], A[i, 1], 0.0)
    data = mujoco.MjData(model)
    qpos, qvel = {}, {}
    for j in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        qpos[name], qvel[name] = int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j])

    def site(name: str) -> int:
        return int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name))

    tips = (site("leg1_tip"), site("leg2_tip"), site("leg3_tip"))
    vertices = (site("platform_vertex1"), site("platform_vertex2"), site("platform_vertex3"))
    return MujocoModel(model, data, qpos, qvel, tips, vertices, xml)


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
    """
    mujoco = import_mujoco()
    robot = three_rrr_robot(plan.config, "the MuJoCo replay")
    sched = schedule if schedule is not None else build_schedule(plan, substeps, inputs)
    h_nom = plan.dt / sched.substeps
    if solref is None:
        solref = (2.0 * h_nom, 1.0)
    build0 = time.perf_counter()
    mm = load_mujoco(robot, h_nom, solref, solimp)
    t_build = time.perf_counter() - build0
    m, d = mm.model, mm.data
    dyn = plan.dyn
    st = plan.state(0, float(sched.t[0]))
    legs = (1, 2, 3)
    # initial state: the tree's joint coordinates are MuJoCo's (planar joint: x, y, phi)
    q, v = st.q, st.v
    qp, vp = int(dyn.q_platform), int(dyn.v_platform)
    for i in range(3):
        for name, iq, iv in (
            ("theta", dyn.q_theta, dyn.v_theta),
            ("elbow", dyn.q_elbow, dyn.v_elbow),
            ("slider", dyn.q_slider, dyn.v_slider),
        ):
            jn = f"leg{legs[i]}_{name}"
            d.qpos[mm.qpos[jn]] = q[int(iq[i])]
            d.qvel[mm.qvel[jn]] = v[int(iv[i])]
    c, s = q[qp + 2], q[qp + 3]
    d.qpos[mm.qpos["platform_x"]], d.qpos[mm.qpos["platform_y"]] = q[qp], q[qp + 1]
    d.qpos[mm.qpos["platform_phi"]] = np.arctan2(s, c)
    d.qvel[mm.qvel["platform_x"]] = c * v[vp] - s * v[vp + 1]
    d.qvel[mm.qvel["platform_y"]] = s * v[vp] + c * v[vp + 1]
    d.qvel[mm.qvel["platform_phi"]] = v[vp + 2]
    mujoco.mj_forward(m, d)

    ip = [mm.qpos["platform_x"], mm.qpos["platform_y"], mm.qpos["platform_phi"]]
    isl = [mm.qpos[f"leg{i}_slider"] for i in legs]
    act_ids = [
        mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, nm)
        for nm in ("tau1", "tau2", "tau3", "f1", "f2", "f3")
    ]
    n = sched.t.shape[0]
    pose = np.empty((n, 3))
    sl = np.empty((n, 3))
    viol = np.empty(n)
    tips, verts = list(mm.tips), list(mm.vertices)

    def record(j: int) -> None:
        pose[j] = d.qpos[ip]
        sl[j] = d.qpos[isl]
        gap = d.site_xpos[tips, :2] - d.site_xpos[verts, :2]
        viol[j] = float(np.max(np.abs(gap)))

    record(0)
    u = sched.u_average()
    dts = np.diff(sched.t)
    run0 = time.perf_counter()
    for j in range(n - 1):
        m.opt.timestep = float(dts[j])
        d.ctrl[act_ids] = u[j]
        mujoco.mj_step(m, d)
        mujoco.mj_kinematics(m, d)
        record(j + 1)
    t_run = time.perf_counter() - run0
    settings = {
        "integrator": "MuJoCo RK4",
        "mujoco_version": str(mujoco.__version__),
        "substeps_per_dt": sched.substeps,
        "steps": int(n - 1),
        "timestep_s": h_nom,
        "inputs": sched.inputs + " (Simpson average over each step, held)",
        "solref": [float(x) for x in solref],
        "solimp": [float(x) for x in solimp],
        "solver": "Newton",
        "solver_tolerance": SOLVER_TOLERANCE,
        "input_time_s": sched.build_time_s,
        "integration_time_s": t_run,
        "model_build_time_s": t_build,
    }
    return compare(
        "mujoco", sched, pose, sl, viol, None, None, sched.build_time_s + t_run, settings
    )
