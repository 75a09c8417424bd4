"""The 3-RRR's MJCF: the model MuJoCo's replay (:mod:`rrr_pin.mujoco_model`) runs.

Per leg i a body chain from the world: ``leg{i}_proximal`` at G_i on a hinge
``leg{i}_theta`` (axis z; the body's x axis is G_i -> B_i), ``leg{i}_distal`` at
``(l1, 0, 0)`` on a hinge ``leg{i}_elbow`` (relative angle beta_i - theta_i; x axis along
B_i -> A_i, centre of mass at B_i), and the sliding point mass ``leg{i}_mass`` on a slide
``leg{i}_slider`` along the distal x axis (s from B_i). The platform hangs from the world
on two slides and a hinge (``platform_x``, ``platform_y``, ``platform_phi``), so its joint
coordinates are exactly (x, y, phi). Inertias as in :mod:`.model` (slender rods with
:data:`~.model.ROD_AXIAL_INERTIA` about their axis; the point mass gets
:data:`POINT_INERTIA`, which MuJoCo needs > 0). Each loop is closed at A_i by an
``<equality><connect>``; the replay's module docstring explains the anchors, the time step
and the constraint softness (:data:`DEFAULT_SOLIMP`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Optional, Sequence, Tuple

# every robot's MJCF shares these (re-exported: they were defined here first)
from ..mjcf_common import DEFAULT_SOLIMP, POINT_INERTIA, SOLVER_TOLERANCE, add_replay_options
from ..mjcf_common import mjcf_number as _f
from ..mjcf_common import mjcf_vector as _v
from .model import ROD_AXIAL_INERTIA
from .params import RobotParams

__all__ = ["DEFAULT_SOLIMP", "POINT_INERTIA", "SOLVER_TOLERANCE", "mjcf_text"]


def mjcf_text(
    robot: Optional[RobotParams],
    timestep: float,
    solref: Optional[Tuple[float, float]] = None,
    solimp: Sequence[float] = DEFAULT_SOLIMP,
) -> str:
    """MJCF of the manipulator (see the module docstring).

    Args:
        robot: Parameters; the paper's if omitted.
        timestep: Nominal time step [s] (``opt.timestep``).
        solref: Loop-closure (timeconst [s], dampratio [-]); default ``(2 timestep, 1)``.
        solimp: Loop-closure impedance (d0, dwidth, width [m], midpoint, power).

    Returns:
        The MJCF document (deterministic for given arguments).
    """
    robot = robot or RobotParams()
    if solref is None:
        solref = (2.0 * timestep, 1.0)
    root = ET.Element("mujoco", model="rrr_internal_redundancy")
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false")
    add_replay_options(root, timestep)
    world = ET.SubElement(root, "worldbody")
    G = robot.base_points
    l1, l2 = robot.l1, robot.l2
    w = 0.02 * max(l1, l2)
    I1, I2, Ie = robot.inertias
    for i in range(3):
        n = i + 1
        prox = ET.SubElement(world, "body", name=f"leg{n}_proximal", pos=_v(G[i, 0], G[i, 1], 0))
        ET.SubElement(prox, "joint", name=f"leg{n}_theta", type="hinge", axis="0 0 1")
        ET.SubElement(
            prox,
            "inertial",
            pos=_v(l1 / 2, 0, 0),
            mass=_f(robot.m1),
            diaginertia=_v(ROD_AXIAL_INERTIA, I1, I1),
        )
        ET.SubElement(
            prox,
            "geom",
            type="capsule",
            fromto=_v(0, 0, 0, l1, 0, 0),
            size=_f(w),
            contype="0",
            conaffinity="0",
            rgba="0.2 0.45 0.8 1",
        )
        dist = ET.SubElement(prox, "body", name=f"leg{n}_distal", pos=_v(l1, 0, 0))
        ET.SubElement(dist, "joint", name=f"leg{n}_elbow", type="hinge", axis="0 0 1")
        ET.SubElement(
            dist,
            "inertial",
            pos="0 0 0",
            mass=_f(robot.m2),
            diaginertia=_v(ROD_AXIAL_INERTIA, I2, I2),
        )
        ET.SubElement(
            dist,
            "geom",
            type="capsule",
            fromto=_v(-l2, 0, w, l2, 0, w),
            size=_f(0.6 * w),
            contype="0",
            conaffinity="0",
            rgba="0.6 0.62 0.66 1",
        )
        ET.SubElement(dist, "site", name=f"leg{n}_tip", pos=_v(l2, 0, 0), size=_f(w))
        if robot.ms > 0:
            mass = ET.SubElement(dist, "body", name=f"leg{n}_mass", pos="0 0 0")
            ET.SubElement(
                mass,
                "joint",
                name=f"leg{n}_slider",
                type="slide",
                axis="1 0 0",
                range=_v(-l2, l2),
                limited="false",
            )
            ET.SubElement(
                mass,
                "inertial",
                pos="0 0 0",
                mass=_f(robot.ms),
                diaginertia=_v(POINT_INERTIA, POINT_INERTIA, POINT_INERTIA),
            )
            ET.SubElement(
                mass,
                "geom",
                type="box",
                size=_v(1.5 * w, w, w),
                pos=_v(0, 0, w),
                contype="0",
                conaffinity="0",
                rgba="0.9 0.35 0.1 1",
            )
    plat = ET.SubElement(world, "body", name="platform", pos="0 0 0")
    ET.SubElement(plat, "joint", name="platform_x", type="slide", axis="1 0 0")
    ET.SubElement(plat, "joint", name="platform_y", type="slide", axis="0 1 0")
    ET.SubElement(plat, "joint", name="platform_phi", type="hinge", axis="0 0 1")
    ET.SubElement(
        plat,
        "inertial",
        pos="0 0 0",
        mass=_f(robot.me),
        diaginertia=_v(Ie / 2, Ie / 2, Ie),
    )
    A = robot.platform_points
    for i in range(3):
        ET.SubElement(
            plat, "site", name=f"platform_vertex{i + 1}", pos=_v(A[i, 0], A[i, 1], 0), size=_f(w)
        )
        nxt = A[(i + 1) % 3]
        ET.SubElement(
            plat,
            "geom",
            type="capsule",
            size=_f(w),
            contype="0",
            conaffinity="0",
            fromto=_v(A[i, 0], A[i, 1], 3 * w, nxt[0], nxt[1], 3 * w),
            rgba="0.15 0.65 0.35 1",
        )
    eq = ET.SubElement(root, "equality")
    for i in range(3):
        ET.SubElement(
            eq,
            "connect",
            name=f"loop{i + 1}",
            body1=f"leg{i + 1}_distal",
            body2="platform",
            anchor=_v(l2, 0, 0),
            solref=_v(*solref),
            solimp=_v(*solimp),
        )
    act = ET.SubElement(root, "actuator")
    for i in range(3):
        ET.SubElement(
            act,
            "motor",
            name=f"tau{i + 1}",
            joint=f"leg{i + 1}_theta",
            gear="1",
            ctrllimited="false",
        )
    if robot.ms > 0:
        for i in range(3):
            ET.SubElement(
                act,
                "motor",
                name=f"f{i + 1}",
                joint=f"leg{i + 1}_slider",
                gear="1",
                ctrllimited="false",
            )
    ET.indent(root, space="  ")
    return (
        "<!-- Generated by rrr_pin.mujoco_model.mjcf_string; do not edit by hand. -->\n"
        + ET.tostring(root, encoding="unicode")
        + "\n"
    )
