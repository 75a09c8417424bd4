"""The 3-RRR's MuJoCo model and its replay (:meth:`ThreeRRR.mujoco_replay
<rrr_pin.mechanism.Mechanism.mujoco_replay>`): the MJCF of :mod:`.mjcf` compiled, the
platform-side anchors of the loop closures fixed, the initial state copied from the
Pinocchio tree's, and the platform, sliders and closure gaps read back by name
(:mod:`rrr_pin.mujoco_model` explains the model, the time step and the softness).

``mujoco`` is imported only inside functions (:func:`~rrr_pin.robots.mjcf_common.import_mujoco`).
"""

from __future__ import annotations

import time
from typing import Any, Dict, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from ...errors import RRRError
from ...mechanism import MujocoReplay, ReplayTree
from ..mjcf_common import DEFAULT_SOLIMP, SOLVER_TOLERANCE, import_mujoco
from .mjcf import mjcf_text
from .params import RobotParams

__all__ = ["MujocoModel", "load_mujoco", "mjcf_string", "mujoco_replay"]

#: The replay's default time step [s]: the paper's dt 5 ms over the default 8 substeps
#: (:data:`rrr_pin.simulation.DEFAULT_SUBSTEPS`).
_TIMESTEP = 0.005 / 8
_LEGS = (1, 2, 3)


def mjcf_string(
    robot: Optional[RobotParams] = None,
    timestep: float = _TIMESTEP,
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
    timestep: float = _TIMESTEP,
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


def mujoco_replay(
    mujoco: Any,
    robot: RobotParams,
    tree: ReplayTree,
    q: np.ndarray,
    v: np.ndarray,
    timestep: float,
    solref: Optional[Tuple[float, float]] = None,
    solimp: Sequence[float] = DEFAULT_SOLIMP,
) -> MujocoReplay:
    """The 3-RRR's replay model at the tree state (q, v) (see
    :meth:`Mechanism.mujoco_replay <rrr_pin.mechanism.Mechanism.mujoco_replay>`).

    Args:
        mujoco: The ``mujoco`` module.
        robot: The run's robot.
        tree: Its replay tree (the tree's joints by name: ``leg{i}_theta``,
            ``leg{i}_elbow``, ``leg{i}_slider``, ``platform_joint``).
        q: The tree's configuration at the replay's start [rad, m].
        v: Its velocity [rad/s, m/s].
        timestep: The replay's nominal step [s].
        solref: Loop-closure (timeconst [s], dampratio); default ``(2 timestep, 1)``.
        solimp: Loop-closure impedance (default :data:`DEFAULT_SOLIMP`).
    """
    if solref is None:
        solref = (2.0 * timestep, 1.0)
    build0 = time.perf_counter()
    mm = load_mujoco(robot, timestep, solref, solimp)
    t_build = time.perf_counter() - build0
    m, d = mm.model, mm.data
    pm = tree.dynamics.model
    jid = {name: k for k, name in enumerate(pm.names)}
    # initial state: the tree's joint coordinates are MuJoCo's (planar joint: x, y, phi)
    for i in _LEGS:
        for name in ("theta", "elbow", "slider"):
            jn = f"leg{i}_{name}"
            joint = pm.joints[jid[jn]]
            d.qpos[mm.qpos[jn]] = q[int(joint.idx_q)]
            d.qvel[mm.qvel[jn]] = v[int(joint.idx_v)]
    platform = pm.joints[jid["platform_joint"]]
    qp, vp = int(platform.idx_q), int(platform.idx_v)
    c, s = q[qp + 2], q[qp + 3]
    d.qpos[mm.qpos["platform_x"]], d.qpos[mm.qpos["platform_y"]] = q[qp], q[qp + 1]
    d.qpos[mm.qpos["platform_phi"]] = np.arctan2(s, c)
    d.qvel[mm.qvel["platform_x"]] = c * v[vp] - s * v[vp + 1]
    d.qvel[mm.qvel["platform_y"]] = s * v[vp] + c * v[vp + 1]
    d.qvel[mm.qvel["platform_phi"]] = v[vp + 2]
    mujoco.mj_forward(m, d)

    ip = [mm.qpos["platform_x"], mm.qpos["platform_y"], mm.qpos["platform_phi"]]
    isl = [mm.qpos[f"leg{i}_slider"] for i in _LEGS]
    act_ids = [
        mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, nm)
        for nm in ("tau1", "tau2", "tau3", "f1", "f2", "f3")
    ]
    tips, verts = list(mm.tips), list(mm.vertices)

    def read() -> Tuple[np.ndarray, np.ndarray, float]:
        gap = d.site_xpos[tips, :2] - d.site_xpos[verts, :2]
        return d.qpos[ip], d.qpos[isl], float(np.max(np.abs(gap)))

    settings = {
        "solref": [float(x) for x in solref],
        "solimp": [float(x) for x in solimp],
        "solver": "Newton",
        "solver_tolerance": SOLVER_TOLERANCE,
    }
    return MujocoReplay(m, d, act_ids, read, settings, t_build)
