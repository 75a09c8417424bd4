"""The five-bar's MJCF: the model MuJoCo's replay (:func:`rrr_pin.mujoco_model.simulate_mujoco`)
runs for ``[robot] kind = "five_bar"``.

Written from :class:`~rrr_pin.robots.five_bar.params.FiveBarParams` (not from the
URDF), with the URDF's joint names so the replay can start MuJoCo from the Pinocchio
tree's state: per leg i a body chain from the world, ``leg{i}_proximal`` at G_i on a
hinge ``leg{i}_theta`` (axis z; the body's x axis is G_i -> B_i, centre of mass at
l1 / 2), ``leg{i}_distal`` at ``(l1, 0, 0)`` on a hinge ``leg{i}_elbow`` (relative angle
beta_i - theta_i; x axis along e_i, centre of mass at B_i), and the sliding point mass
``leg{i}_mass`` on a slide ``leg{i}_slider`` along the distal x axis (s from B_i). The
end-effector mass is a body ``end_effector`` fixed at leg 1's tip C. Rods carry
:data:`~rrr_pin.robots.loop_urdf.ROD_AXIAL_INERTIA` about their axis and the point
masses :data:`~rrr_pin.robots.mjcf_common.POINT_INERTIA` (MuJoCo refuses zero).

The loop is closed by one ``<equality><connect>`` between two sites, ``loop1_a`` at
leg 2's tip and ``loop1_b`` at the end point (so no anchor is computed from MuJoCo's
open reference configuration); the site ``task`` marks the end point whose (x, y) the
replay compares with the plan. Motors ``tau1``, ``tau2`` drive the base hinges and
``f1``, ``f2`` the slides (gear 1, unlimited). The time step, integrator, solver and the
closure's softness are the 3-RRR's (:mod:`rrr_pin.mujoco_model`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Optional, Sequence, Tuple

from ..loop_urdf import ROD_AXIAL_INERTIA
from ..mjcf_common import DEFAULT_SOLIMP, POINT_INERTIA, add_replay_options
from ..mjcf_common import mjcf_number as _f
from ..mjcf_common import mjcf_vector as _v
from .params import FiveBarParams

__all__ = ["mjcf_text"]


def _inertial(body: ET.Element, pos: Tuple[float, float, float], mass: float, diag) -> None:
    ET.SubElement(body, "inertial", pos=_v(*pos), mass=_f(mass), diaginertia=_v(*diag))


def _geom(body: ET.Element, rgba: str, **attrs: str) -> None:
    ET.SubElement(body, "geom", {"contype": "0", "conaffinity": "0", "rgba": rgba, **attrs})


def mjcf_text(
    params: Optional[FiveBarParams],
    timestep: float,
    solref: Optional[Tuple[float, float]] = None,
    solimp: Sequence[float] = DEFAULT_SOLIMP,
) -> str:
    """MJCF of the five-bar (see the module docstring).

    Args:
        params: Parameters; the defaults if omitted.
        timestep: Nominal time step [s] (``opt.timestep``).
        solref: Loop-closure (timeconst [s], dampratio [-]); default ``(2 timestep, 1)``.
        solimp: Loop-closure impedance (d0, dwidth, width [m], midpoint, power).

    Returns:
        The MJCF document (deterministic for given arguments).
    """
    p = FiveBarParams() if params is None else params
    if solref is None:
        solref = (2.0 * timestep, 1.0)
    root = ET.Element("mujoco", model="five_bar_internal_redundancy")
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false")
    add_replay_options(root, timestep)
    world = ET.SubElement(root, "worldbody")
    l1, l2 = p.l1, p.l2
    w = 0.02 * max(l1, l2)
    I1, I2 = p.inertias
    point = (POINT_INERTIA, POINT_INERTIA, POINT_INERTIA)
    for i, gx in enumerate((0.0, p.base_distance)):
        n = i + 1
        prox = ET.SubElement(world, "body", name=f"leg{n}_proximal", pos=_v(gx, 0, 0))
        ET.SubElement(prox, "joint", name=f"leg{n}_theta", type="hinge", axis="0 0 1")
        _inertial(prox, (l1 / 2, 0, 0), p.m1, (ROD_AXIAL_INERTIA, I1, I1))
        _geom(prox, "0.2 0.45 0.8 1", type="capsule", fromto=_v(0, 0, 0, l1, 0, 0), size=_f(w))
        dist = ET.SubElement(prox, "body", name=f"leg{n}_distal", pos=_v(l1, 0, 0))
        ET.SubElement(dist, "joint", name=f"leg{n}_elbow", type="hinge", axis="0 0 1")
        _inertial(dist, (0, 0, 0), p.m2, (ROD_AXIAL_INERTIA, I2, I2))
        _geom(
            dist,
            "0.6 0.62 0.66 1",
            type="capsule",
            fromto=_v(-l2, 0, w, l2, 0, w),
            size=_f(0.6 * w),
        )
        if n == 2:
            ET.SubElement(dist, "site", name="loop1_a", pos=_v(l2, 0, 0), size=_f(w))
        else:
            ee = ET.SubElement(dist, "body", name="end_effector", pos=_v(l2, 0, 0))
            _inertial(ee, (0, 0, 0), p.me, point)
            _geom(ee, "0.15 0.65 0.35 1", type="sphere", size=_f(2 * w), pos=_v(0, 0, 2 * w))
            ET.SubElement(ee, "site", name="loop1_b", pos="0 0 0", size=_f(w))
            ET.SubElement(ee, "site", name="task", pos="0 0 0", size=_f(w))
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
        _inertial(mass, (0, 0, 0), p.ms, point)
        _geom(mass, "0.9 0.35 0.1 1", type="box", size=_v(1.5 * w, w, w), pos=_v(0, 0, w))
    eq = ET.SubElement(root, "equality")
    ET.SubElement(
        eq,
        "connect",
        name="loop1",
        site1="loop1_a",
        site2="loop1_b",
        solref=_v(*solref),
        solimp=_v(*solimp),
    )
    act = ET.SubElement(root, "actuator")
    for name, joint in (
        ("tau1", "leg1_theta"),
        ("tau2", "leg2_theta"),
        ("f1", "leg1_slider"),
        ("f2", "leg2_slider"),
    ):
        ET.SubElement(act, "motor", name=name, joint=joint, gear="1", ctrllimited="false")
    ET.indent(root, space="  ")
    return (
        "<!-- Generated by rrr_pin.robots.five_bar.mjcf.mjcf_text; do not edit by hand. -->\n"
        + ET.tostring(root, encoding="unicode")
        + "\n"
    )
