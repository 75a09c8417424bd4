"""The MJCF of a URDF mechanism: the model MuJoCo's replay
(:func:`rrr_pin.mujoco_model.simulate_mujoco`) runs for ``[robot] kind = "urdf"``.

Written from the Pinocchio tree of the user's file (so the fixed joints' links are
already merged into their movable parents, as Pinocchio's dynamics sees them): one body
per joint, nested as the tree, at the joint's placement in its parent, holding the
joint's inertia (mass, centre of mass and full rotational inertia in the joint frame,
plus :data:`~rrr_pin.robots.mjcf_common.POINT_INERTIA` on the diagonal: MuJoCo
refuses a point mass; a massless moving body gets :data:`POINT_MASS`). A revolute joint
is a ``hinge`` and a prismatic joint a ``slide``, with the URDF's name, axis (in the
joint frame) and range (``limited="false"``: the plan keeps the sliders in their
tracks, and a limit would add a constraint Pinocchio's replay does not have); a planar
joint is two slides ``<name>_x``, ``<name>_y`` and a hinge ``<name>_phi`` in one body,
whose coordinates are exactly (x, y, phi).

Each ``<loop_closure>`` k (file order) is an ``<equality><connect>`` ``loop{k}`` between
the sites ``loop{k}_a`` (frame1) and ``loop{k}_b`` (frame2), placed at their frames; the
site ``task`` marks the task frame. Motors ``tau1``.. drive the actuated joints and
``f1``.. the internal ones (gear 1, unlimited). The time step, integrator, solver and the
closures' softness are the 3-RRR's (:mod:`rrr_pin.mujoco_model`); contacts are off and
gravity is along -z (no work in the plane).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Dict, Optional, Sequence, Tuple

import numpy as np
import pinocchio as pin

from ...errors import MechanismError, format_value
from ..mjcf_common import DEFAULT_SOLIMP, POINT_INERTIA, add_replay_options
from ..mjcf_common import mjcf_number as _f
from ..mjcf_common import mjcf_vector as _v
from .model import UrdfModel

__all__ = ["POINT_MASS", "joint_kind", "mjcf_text", "planar_joint_names"]

#: Mass [kg] MuJoCo gives a moving body of zero mass (it refuses none; 1e-9 kg changes
#: the replay's motion by round-off next to its 1e-3 m tolerance).
POINT_MASS = 1e-9


def _placement(el_attrs: Dict[str, str], M: pin.SE3) -> Dict[str, str]:
    quat = pin.Quaternion(M.rotation)  # (x, y, z, w); MJCF wants w first
    el_attrs["pos"] = _v(*M.translation)
    el_attrs["quat"] = _v(quat.w, quat.x, quat.y, quat.z)
    return el_attrs


def joint_kind(model: pin.Model, k: int) -> str:
    """``"revolute"``, ``"prismatic"`` or ``"planar"``: Pinocchio's joint k as the replay
    sees it.

    Raises:
        MechanismError: Another kind of joint (e.g. a continuous one, two coordinates).
    """
    j = model.joints[k]
    name = j.shortname()
    if (j.nq, j.nv) == (4, 3) and name == "JointModelPlanar":
        return "planar"
    if (j.nq, j.nv) == (1, 1) and (name.startswith("JointModelR") or "Revolute" in name):
        return "revolute"
    if (j.nq, j.nv) == (1, 1) and (name.startswith("JointModelP") or "Prismatic" in name):
        return "prismatic"
    raise MechanismError(
        f"joint {format_value(model.names[k])} is {name}: the replays take revolute joints "
        "with limits, prismatic joints and planar joints (a continuous joint has two "
        "coordinates: give it limits as a revolute one)"
    )


def planar_joint_names(name: str) -> Tuple[str, str, str]:
    """The MJCF joints of a planar URDF joint: its x, y slides and its hinge."""
    return (f"{name}_x", f"{name}_y", f"{name}_phi")


def _axis(model: pin.Model, data: pin.Data, k: int) -> np.ndarray:
    S = np.asarray(data.joints[k].S, dtype=float).reshape(6, -1)[:, 0]
    return S[3:] if np.linalg.norm(S[3:]) > 0.0 else S[:3]


def mjcf_text(
    um: UrdfModel,
    timestep: float,
    solref: Optional[Tuple[float, float]] = None,
    solimp: Sequence[float] = DEFAULT_SOLIMP,
) -> str:
    """MJCF of the mechanism (module docstring).

    Args:
        um: The mechanism's model.
        timestep: Nominal time step [s] (``opt.timestep``).
        solref: Loop-closure (timeconst [s], dampratio [-]); default ``(2 timestep, 1)``.
        solimp: Loop-closure impedance (d0, dwidth, width [m], midpoint, power).

    Returns:
        The MJCF document (deterministic for given arguments).

    Raises:
        MechanismError: A joint the replay cannot take (:func:`joint_kind`).
    """
    if solref is None:
        solref = (2.0 * timestep, 1.0)
    model = um.model
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    root = ET.Element("mujoco", model=f"{model.name or 'urdf'}_internal_redundancy")
    # a massless moving body (a carriage between two slides) gets the point masses'
    # bounds: MuJoCo refuses zero mass on a body with joints
    ET.SubElement(
        root,
        "compiler",
        angle="radian",
        inertiafromgeom="false",
        boundmass=_f(POINT_MASS),
        boundinertia=_f(POINT_INERTIA),
    )
    add_replay_options(root, timestep)
    world = ET.SubElement(root, "worldbody")
    bodies: Dict[int, ET.Element] = {0: world}
    size = _f(0.01 * um.length)
    for k in range(1, model.njoints):
        name = str(model.names[k])
        kind = joint_kind(model, k)
        body = ET.SubElement(
            bodies[int(model.parents[k])],
            "body",
            _placement({"name": f"body_{name}"}, model.jointPlacements[k]),
        )
        bodies[k] = body
        if kind == "planar":
            jx, jy, jphi = planar_joint_names(name)
            ET.SubElement(body, "joint", name=jx, type="slide", axis="1 0 0", limited="false")
            ET.SubElement(body, "joint", name=jy, type="slide", axis="0 1 0", limited="false")
            ET.SubElement(body, "joint", name=jphi, type="hinge", axis="0 0 1", limited="false")
        else:
            iq = int(model.idx_qs[k])
            attrs = {
                "name": name,
                "type": "hinge" if kind == "revolute" else "slide",
                "axis": _v(*_axis(model, data, k)),
                "limited": "false",
            }
            lo, hi = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
            if np.isfinite(lo) and np.isfinite(hi) and lo < hi:
                attrs["range"] = _v(lo, hi)
            ET.SubElement(body, "joint", attrs)
        inertia = model.inertias[k]
        if inertia.mass > 0.0:
            Ic = np.asarray(inertia.inertia) + POINT_INERTIA * np.eye(3)
            ET.SubElement(
                body,
                "inertial",
                pos=_v(*inertia.lever),
                mass=_f(inertia.mass),
                fullinertia=_v(Ic[0, 0], Ic[1, 1], Ic[2, 2], Ic[0, 1], Ic[0, 2], Ic[1, 2]),
            )

    def site(name: str, frame: str) -> None:
        fr = model.frames[model.getFrameId(frame)]
        attrs = _placement({"name": name, "size": size}, fr.placement)
        ET.SubElement(bodies[int(fr.parentJoint)], "site", attrs)

    for k, c in enumerate(um.closures, start=1):
        site(f"loop{k}_a", c.frame1)
        site(f"loop{k}_b", c.frame2)
    site("task", um.params.task_frame)
    if um.closures:
        eq = ET.SubElement(root, "equality")
        for k in range(1, len(um.closures) + 1):
            ET.SubElement(
                eq,
                "connect",
                name=f"loop{k}",
                site1=f"loop{k}_a",
                site2=f"loop{k}_b",
                solref=_v(*solref),
                solimp=_v(*solimp),
            )
    act = ET.SubElement(root, "actuator")
    motors = [(f"tau{i}", n) for i, n in enumerate(um.params.actuated, start=1)]
    motors += [(f"f{i}", n) for i, n in enumerate(um.params.internal, start=1)]
    for motor, joint in motors:
        ET.SubElement(act, "motor", name=motor, joint=joint, gear="1", ctrllimited="false")
    ET.indent(root, space="  ")
    return (
        f"<!-- Generated by rrr_pin.robots.urdf.mjcf.mjcf_text from {um.path.name} "
        f"(SHA-256 {um.sha256[:12]}); do not edit by hand. -->\n"
        + ET.tostring(root, encoding="unicode")
        + "\n"
    )
