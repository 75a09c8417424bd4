"""A URDF with in-file loop closures, loaded into Pinocchio: any robot's (the 3-RRR's, the
five-bar's, the user's own), for the replays' trees and the meshcat viewer.

The closures are ``<loop_closure name=".." type="point" frame1=".." frame2=".."/>``
elements beside the links and joints (Pinocchio's URDF parser ignores them); each becomes
a ``pin.PointAnchorConstraintModel`` joining the two frames' origins.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import List, NamedTuple

import pinocchio as pin

from ..errors import ModelError, format_value

__all__ = [
    "LoadedModel",
    "LoopClosure",
    "ROD_AXIAL_INERTIA",
    "load_urdf_text",
    "parse_loop_closures",
]

#: Inertia [kg m^2] given to a slender rod about its own axis by every robot's URDF and
#: MJCF writer (not used by the planar dynamics, but keeps the inertia tensor physical for
#: engines that check it).
ROD_AXIAL_INERTIA = 1e-6


class LoopClosure(NamedTuple):
    """One ``<loop_closure>`` element.

    Attributes:
        name: Closure name.
        type: Closure type (only ``point`` is supported).
        frame1: First frame (link) name.
        frame2: Second frame (link) name.
    """

    name: str
    type: str
    frame1: str
    frame2: str


def parse_loop_closures(urdf_xml: str) -> List[LoopClosure]:
    """Read the ``<loop_closure>`` elements of a URDF document.

    Raises:
        ModelError: Malformed XML, missing attribute, or unsupported type.
    """
    try:
        root = ET.fromstring(urdf_xml)
    except ET.ParseError as e:
        raise ModelError(f"malformed URDF XML: {e}") from e
    out = []
    for el in root.iter("loop_closure"):
        missing = [k for k in ("name", "type", "frame1", "frame2") if k not in el.attrib]
        if missing:
            raise ModelError(f"<loop_closure> lacks attribute(s) {', '.join(missing)}")
        if el.attrib["type"] != "point":
            raise ModelError(
                f"<loop_closure name={format_value(el.attrib['name'])}>: unsupported type "
                f"{format_value(el.attrib['type'])} (supported: 'point')"
            )
        out.append(
            LoopClosure(
                el.attrib["name"], el.attrib["type"], el.attrib["frame1"], el.attrib["frame2"]
            )
        )
    return out


class LoadedModel(NamedTuple):
    """What :func:`load` returns (example-robot-data's ``load()`` convention, plus loops).

    Attributes:
        model: Pinocchio kinematic-tree model.
        data: Its data.
        constraint_models: One ``pin.PointAnchorConstraintModel`` per loop closure.
        constraint_datas: Their data.
        visual_model: Pinocchio visual geometry model.
        closures: The parsed loop-closure elements, in file order.
        urdf: The URDF text.
    """

    model: pin.Model
    data: pin.Data
    constraint_models: List[pin.PointAnchorConstraintModel]
    constraint_datas: List[pin.PointAnchorConstraintData]
    visual_model: pin.GeometryModel
    closures: List[LoopClosure]
    urdf: str


def load_urdf_text(text: str, package_dirs=None) -> LoadedModel:
    """Load a URDF document (any robot's, loop closures optional) into Pinocchio.

    Args:
        text: The URDF text.
        package_dirs: Package directories for mesh lookup (for URDFs with meshes).

    Returns:
        The model, data, constraint models and datas, visual model, closures and URDF text.

    Raises:
        ModelError: Invalid URDF, or a closure naming an unknown frame.
    """
    closures = parse_loop_closures(text)
    try:
        model = pin.buildModelFromXML(text)
    except Exception as e:  # Pinocchio raises ValueError/RuntimeError from C++
        raise ModelError(f"Pinocchio cannot build the URDF model: {e}") from e
    try:
        kwargs = {} if package_dirs is None else {"package_dirs": package_dirs}
        visual = pin.buildGeomFromUrdfString(model, text, pin.GeometryType.VISUAL, **kwargs)
    except Exception as e:
        raise ModelError(f"Pinocchio cannot build the visual model: {e}") from e
    cmodels = []
    for c in closures:
        ids = []
        for fr in (c.frame1, c.frame2):
            if not model.existFrame(fr):
                raise ModelError(
                    f"<loop_closure name={format_value(c.name)}>: unknown frame {format_value(fr)}"
                )
            ids.append(model.getFrameId(fr))
        f1, f2 = (model.frames[k] for k in ids)
        cm = pin.PointAnchorConstraintModel(
            model, f1.parentJoint, f1.placement, f2.parentJoint, f2.placement
        )
        cm.name = c.name
        cmodels.append(cm)
    data = model.createData()
    cdatas = [cm.createData() for cm in cmodels]
    return LoadedModel(model, data, cmodels, cdatas, visual, closures, text)
