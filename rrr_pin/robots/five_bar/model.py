"""The five-bar's URDF, generated from its parameters, and its closed-loop Pinocchio model.

The URDF is a kinematic tree of two legs (docs/urdf.md's layout, two legs instead of
three): per leg i a base revolute joint ``leg{i}_theta`` at G_i (theta_i), an elbow
revolute joint ``leg{i}_elbow`` at B_i (beta_i - theta_i) and a prismatic joint
``leg{i}_slider`` along the distal track (s_i); a fixed marker link ``leg{i}_tip`` at
the track's end C. The end-effector mass hangs on leg 1's tip (link ``end_effector`` on
a fixed joint), and one element closes the loop, joining leg 2's tip to it::

    <loop_closure name="loop" type="point" frame1="leg2_tip" frame2="end_effector"/>

:func:`load` reads it through the package's loader
(:func:`rrr_pin.robots.loop_urdf.load_urdf_text`) and :func:`closed_loop_dynamics`
builds :class:`~rrr_pin.closed_loop.ConstrainedInverseDynamics` on it (the z rows of the
point closure dropped, :data:`~rrr_pin.closed_loop.PLANAR_ROWS`). Pinocchio orders the
joints its own way (sibling joints by name in 4.1), so coordinates are found by joint
name (:func:`tree_motion`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import NamedTuple, Optional, Sequence, Tuple

import numpy as np

from ...closed_loop import PLANAR_ROWS, ConstrainedInverseDynamics
from ...errors import ModelError
from ...mechanism import ReplayTree
from ..loop_urdf import ROD_AXIAL_INERTIA, LoadedModel, load_urdf_text
from .params import FiveBarParams

__all__ = [
    "ACTUATED_JOINTS",
    "FiveBarTree",
    "closed_loop_dynamics",
    "load",
    "replay_tree",
    "tree_configurations",
    "tree_motion",
    "urdf_string",
    "visual_width",
]

#: The actuated joints in the order of the efforts (tau1, tau2, f1, f2).
ACTUATED_JOINTS = ("leg1_theta", "leg2_theta", "leg1_slider", "leg2_slider")

_COLOURS = {
    "base": (0.35, 0.35, 0.38, 1.0),
    "proximal": (0.20, 0.45, 0.80, 1.0),
    "distal": (0.60, 0.62, 0.66, 1.0),
    "slider": (0.90, 0.35, 0.10, 1.0),
    "end_effector": (0.15, 0.65, 0.35, 1.0),
}


def _f(x: float) -> str:
    return repr(float(x))


def _xyz(*v: float) -> str:
    return " ".join(_f(c) for c in v)


def _inertial(link: ET.Element, mass: float, com: float, ixx: float, izz: float) -> None:
    """Mass [kg] at (com, 0, 0) [m] in the link frame; a rod along x: Iyy = Izz [kg m^2]."""
    el = ET.SubElement(link, "inertial")
    ET.SubElement(el, "origin", xyz=_xyz(com, 0, 0), rpy="0 0 0")
    ET.SubElement(el, "mass", value=_f(mass))
    ET.SubElement(el, "inertia", ixx=_f(ixx), ixy="0", ixz="0", iyy=_f(izz), iyz="0", izz=_f(izz))


def _visual(link: ET.Element, material: str, geometry: str, xyz: Sequence[float], **size) -> None:
    vis = ET.SubElement(link, "visual")
    ET.SubElement(vis, "origin", xyz=_xyz(*xyz), rpy="0 0 0")
    ET.SubElement(ET.SubElement(vis, "geometry"), geometry, **size)
    ET.SubElement(vis, "material", name=material)


def _joint(
    root: ET.Element,
    name: str,
    kind: str,
    parent: str,
    child: str,
    xyz: Tuple[float, float, float],
    axis: str = "0 0 1",
    limit: Optional[Tuple[float, float, float]] = None,
) -> None:
    """A joint; ``limit`` = (effort, lower, upper)."""
    j = ET.SubElement(root, "joint", name=name, type=kind)
    ET.SubElement(j, "parent", link=parent)
    ET.SubElement(j, "child", link=child)
    ET.SubElement(j, "origin", xyz=_xyz(*xyz), rpy="0 0 0")
    if kind != "fixed":
        ET.SubElement(j, "axis", xyz=axis)
    if limit is not None:
        effort, lo, hi = limit
        ET.SubElement(j, "limit", effort=_f(effort), velocity="100", lower=_f(lo), upper=_f(hi))


def visual_width(params: FiveBarParams) -> float:
    """Width of the links in the URDF's visual geometry [m] (2 % of the longer link)."""
    return 0.02 * max(params.l1, params.l2)


def urdf_string(params: Optional[FiveBarParams] = None, name: str = "five_bar") -> str:
    """The five-bar's URDF, its loop closure included (deterministic text).

    Args:
        params: The parameters; the defaults if omitted.
        name: Robot name.
    """
    p = FiveBarParams() if params is None else params
    l1, l2 = p.l1, p.l2
    I1, I2 = p.inertias
    w = visual_width(p)
    root = ET.Element("robot", name=name)
    for mat, rgba in _COLOURS.items():
        ET.SubElement(ET.SubElement(root, "material", name=mat), "color", rgba=_xyz(*rgba))
    base = ET.SubElement(root, "link", name="base")
    _visual(base, "base", "box", (p.base_distance / 2, 0, -2 * w), size=_xyz(p.base_distance, w, w))
    G = ((0.0, 0.0), (p.base_distance, 0.0))
    for g in G:
        _visual(base, "base", "cylinder", (g[0], g[1], -w), radius=_f(1.5 * w), length=_f(2 * w))
    two_pi = 2.0 * np.pi
    for i in range(2):
        n = i + 1
        prox = ET.SubElement(root, "link", name=f"leg{n}_proximal")
        _inertial(prox, p.m1, l1 / 2, ROD_AXIAL_INERTIA, I1)
        _visual(prox, "proximal", "box", (l1 / 2, 0, 0), size=_xyz(l1, w, w))
        dist = ET.SubElement(root, "link", name=f"leg{n}_distal")
        _inertial(dist, p.m2, 0.0, ROD_AXIAL_INERTIA, I2)
        _visual(dist, "distal", "box", (0, 0, w), size=_xyz(2 * l2, 0.6 * w, 0.6 * w))
        mass = ET.SubElement(root, "link", name=f"leg{n}_mass")
        _inertial(mass, p.ms, 0.0, 0.0, 0.0)  # a point mass
        _visual(mass, "slider", "box", (0, 0, w), size=_xyz(3 * w, 2 * w, 2 * w))
        ET.SubElement(root, "link", name=f"leg{n}_tip")
        _joint(
            root,
            f"leg{n}_theta",
            "revolute",
            "base",
            f"leg{n}_proximal",
            (G[i][0], G[i][1], 0.0),
            limit=(1000.0, -two_pi, two_pi),
        )
        _joint(
            root,
            f"leg{n}_elbow",
            "revolute",
            f"leg{n}_proximal",
            f"leg{n}_distal",
            (l1, 0.0, 0.0),
            limit=(0.0, -two_pi, two_pi),
        )
        _joint(
            root,
            f"leg{n}_slider",
            "prismatic",
            f"leg{n}_distal",
            f"leg{n}_mass",
            (0.0, 0.0, 0.0),
            axis="1 0 0",
            limit=(1000.0, -l2, l2),
        )
        _joint(root, f"leg{n}_tip_joint", "fixed", f"leg{n}_distal", f"leg{n}_tip", (l2, 0.0, 0.0))
    ee = ET.SubElement(root, "link", name="end_effector")
    _inertial(ee, p.me, 0.0, 0.0, 0.0)  # a point mass at C
    _visual(ee, "end_effector", "cylinder", (0, 0, 2 * w), radius=_f(2 * w), length=_f(w))
    _joint(root, "end_effector_joint", "fixed", "leg1_tip", "end_effector", (0.0, 0.0, 0.0))
    ET.SubElement(
        root, "loop_closure", name="loop", type="point", frame1="leg2_tip", frame2="end_effector"
    )
    ET.indent(root, space="  ")
    header = (
        '<?xml version="1.0"?>\n'
        "<!-- Generated by rrr_pin.robots.five_bar.model.urdf_string; do not edit by hand. -->\n"
    )
    return header + ET.tostring(root, encoding="unicode") + "\n"


def load(params: Optional[FiveBarParams] = None) -> LoadedModel:
    """The five-bar's URDF loaded into Pinocchio with its loop closure.

    Raises:
        ModelError: Pinocchio refuses the model (a bug of the generator).
    """
    return load_urdf_text(urdf_string(params))


class FiveBarTree(NamedTuple):
    """Pinocchio's closed-loop inverse dynamics of the five-bar and where its joints are.

    Attributes:
        dynamics: Efforts of :data:`ACTUATED_JOINTS` from a tree motion.
        idx_q: Configuration index per joint name (``leg{i}_theta|elbow|slider``).
        idx_v: Velocity index per joint name.
    """

    dynamics: ConstrainedInverseDynamics
    idx_q: dict
    idx_v: dict


def closed_loop_dynamics(params: Optional[FiveBarParams] = None) -> FiveBarTree:
    """:class:`~rrr_pin.closed_loop.ConstrainedInverseDynamics` of the generated URDF:
    ``rnea`` on the tree, the closure's Jacobian and one solve for the closure force."""
    loaded = load(params)
    model = loaded.model
    names = [f"leg{i}_{j}" for i in (1, 2) for j in ("theta", "elbow", "slider")]
    idx_q = {nm: int(model.idx_qs[model.getJointId(nm)]) for nm in names}
    idx_v = {nm: int(model.idx_vs[model.getJointId(nm)]) for nm in names}
    dyn = ConstrainedInverseDynamics(
        model,
        loaded.constraint_models,
        actuated=[idx_v[nm] for nm in ACTUATED_JOINTS],
        rows=PLANAR_ROWS,
    )
    return FiveBarTree(dyn, idx_q, idx_v)


def tree_motion(
    tree: FiveBarTree,
    theta: Sequence[float],
    beta: Sequence[float],
    rates: Tuple[Sequence[float], Sequence[float]],
    accs: Tuple[Sequence[float], Sequence[float]],
    s: Sequence[float],
    sd: Sequence[float],
    sdd: Sequence[float],
) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The tree's (q, v, a) of one state: the legs' absolute angles (theta, beta), their
    rates ``(thetad, betad)`` and accelerations ``(thetadd, betadd)`` [rad, rad/s,
    rad/s^2] and the sliders' s, sd, sdd [m, m/s, m/s^2], each per leg."""
    model = tree.dynamics.model
    q, v, a = np.zeros(model.nq), np.zeros(model.nv), np.zeros(model.nv)
    for i in range(2):
        n = i + 1
        for vec, th, be, sl, idx in (
            (q, theta, beta, s, tree.idx_q),
            (v, rates[0], rates[1], sd, tree.idx_v),
            (a, accs[0], accs[1], sdd, tree.idx_v),
        ):
            vec[idx[f"leg{n}_theta"]] = th[i]
            vec[idx[f"leg{n}_elbow"]] = be[i] - th[i]  # relative to the proximal link
            vec[idx[f"leg{n}_slider"]] = sl[i]
    return q, v, a


def tree_configurations(
    tree: FiveBarTree, theta: np.ndarray, beta: np.ndarray, s: np.ndarray
) -> np.ndarray:
    """The tree's q at N states, (N, nq): from each row's absolute leg angles theta and
    beta [rad] and slider positions s [m], each (N, 2), as :func:`tree_motion` lays
    them out."""
    zero = (0.0, 0.0)
    return np.array(
        [
            tree_motion(tree, th, be, (zero, zero), (zero, zero), sl, zero, zero)[0]
            for th, be, sl in zip(theta, beta, s, strict=True)
        ]
    ).reshape(len(theta), tree.dynamics.model.nq)


#: The frame whose origin is the end point C (the task point of the replay).
TASK_FRAME = "end_effector"


def replay_tree(params: Optional[FiveBarParams] = None) -> ReplayTree:
    """The tree of :func:`closed_loop_dynamics` for the forward-dynamics replay
    (:class:`~rrr_pin.mechanism.ReplayTree`).

    Every joint has one coordinate, so the minimal coordinates are q itself. A state's
    tree motion comes from the closed-form inverse kinematics (:func:`tree_motion`), the
    efforts from the effort polynomials the planner used
    (:mod:`~rrr_pin.robots.five_bar.efforts`), and the task point from Pinocchio's
    forward kinematics of the frame :data:`TASK_FRAME` on the tree (leg 1's chain): the
    replay's position error is read off the URDF, not off the planner's kinematics.

    Raises:
        ModelError: The tree has a joint of more than one coordinate (a bug of the
            generator).
    """
    import pinocchio as pin

    from .efforts import effort_polynomials
    from .kinematics import inverse_kinematics

    p = FiveBarParams() if params is None else params
    tree = closed_loop_dynamics(p)
    model = tree.dynamics.model
    if model.nq != model.nv:
        raise ModelError(
            f"the five-bar's tree has nq = {model.nq} != nv = {model.nv}: a joint of "
            "more than one coordinate"
        )
    data = model.createData()
    frame = model.getFrameId(TASK_FRAME)

    def state(pose, twist, acc, s, sd, sdd):
        kin = inverse_kinematics(
            p, np.reshape(pose, (1, 2)), np.reshape(twist, (1, 2)), np.reshape(acc, (1, 2))
        )
        return tree_motion(
            tree,
            kin.theta[0],
            kin.beta[0],
            (kin.thetad[0], kin.betad[0]),
            (kin.thetadd[0], kin.betadd[0]),
            s,
            sd,
            sdd,
        )

    def efforts(pose, twist, acc, s, sd, sdd) -> np.ndarray:
        # states at the RK4 stage times, not a motion's rows: no check between them
        kin = inverse_kinematics(p, pose, twist, acc, check_crossing=False)
        tau, f = effort_polynomials(p, kin).efforts(s, sd, sdd)
        return np.column_stack([tau, f])

    def task(x: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(model, data, x)
        return np.array(data.oMf[frame].translation[:2])

    actuated = np.array([tree.idx_v[nm] for nm in ACTUATED_JOINTS], dtype=int)
    sliders = np.array([tree.idx_v[f"leg{i}_slider"] for i in (1, 2)], dtype=int)
    return ReplayTree(tree.dynamics, actuated, sliders, state, efforts, task)
