"""Parameters -> URDF (with loop-closure elements) -> Pinocchio model and constraints.

The URDF is a kinematic *tree*: per leg i a base revolute joint ``leg{i}_theta`` at G_i,
an elbow revolute joint ``leg{i}_elbow`` at B_i (relative angle beta_i - theta_i), and a
prismatic joint ``leg{i}_slider`` along the distal track carrying the sliding mass; the
platform hangs from the base on a ``planar`` joint ``platform_joint``. Fixed frames mark each
distal tip ``leg{i}_tip`` (A_i seen from the leg) and each platform vertex
``platform_vertex{i}``.

The three loops are closed by elements that urdfdom ignores, so the file stays a valid
URDF for any parser and is still the single source of truth::

    <loop_closure name="loop1" type="point" frame1="leg1_tip" frame2="platform_vertex1"/>

``type="point"``: the origins of the two frames coincide (a revolute joint between
the distal link and the platform in a planar mechanism). ``frame1``/``frame2`` name links
of the file (fixed-jointed marker links are fine).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from importlib import resources
from pathlib import Path
from typing import Optional, Sequence, Tuple, Union

import numpy as np

from ...errors import ModelError

# any robot's URDF loading (re-exported: it was defined here first)
from ..loop_urdf import (
    ROD_AXIAL_INERTIA,
    LoadedModel,
    LoopClosure,
    load_urdf_text,
    parse_loop_closures,
)
from .params import RobotParams

__all__ = [
    "DEFAULT_URDF",
    "LoadedModel",
    "LoopClosure",
    "ROD_AXIAL_INERTIA",
    "default_urdf_path",
    "default_urdf_text",
    "load",
    "load_urdf_text",
    "parse_loop_closures",
    "urdf_string",
    "visual_width",
]


#: Name of the URDF shipped with the package (the paper's manipulator).
DEFAULT_URDF = "rrr_paper.urdf"

_COLOURS = {
    "base": (0.35, 0.35, 0.38, 1.0),
    "proximal": (0.20, 0.45, 0.80, 1.0),
    "distal": (0.60, 0.62, 0.66, 1.0),
    "slider": (0.90, 0.35, 0.10, 1.0),
    "platform": (0.15, 0.65, 0.35, 1.0),
}


def _f(x: float) -> str:
    return repr(float(x))


def _xyz(*v: float) -> str:
    return " ".join(_f(c) for c in v)


def _inertial(
    parent: ET.Element,
    mass: float,
    com: Tuple[float, float, float],
    ixx: float,
    iyy: float,
    izz: float,
) -> None:
    el = ET.SubElement(parent, "inertial")
    ET.SubElement(el, "origin", xyz=_xyz(*com), rpy="0 0 0")
    ET.SubElement(el, "mass", value=_f(mass))
    ET.SubElement(el, "inertia", ixx=_f(ixx), ixy="0", ixz="0", iyy=_f(iyy), iyz="0", izz=_f(izz))


def _box(
    parent: ET.Element,
    material: str,
    size: Sequence[float],
    xyz: Sequence[float] = (0, 0, 0),
    yaw: float = 0.0,
) -> None:
    vis = ET.SubElement(parent, "visual")
    ET.SubElement(vis, "origin", xyz=_xyz(*xyz), rpy=_xyz(0, 0, yaw))
    geo = ET.SubElement(vis, "geometry")
    ET.SubElement(geo, "box", size=_xyz(*size))
    ET.SubElement(vis, "material", name=material)


def _cylinder(
    parent: ET.Element,
    material: str,
    radius: float,
    length: float,
    xyz: Sequence[float] = (0, 0, 0),
) -> None:
    vis = ET.SubElement(parent, "visual")
    ET.SubElement(vis, "origin", xyz=_xyz(*xyz), rpy="0 0 0")
    geo = ET.SubElement(vis, "geometry")
    ET.SubElement(geo, "cylinder", radius=_f(radius), length=_f(length))
    ET.SubElement(vis, "material", name=material)


def _edges(parent: ET.Element, material: str, pts: np.ndarray, width: float, z: float) -> None:
    for k in range(3):
        p, q = pts[k], pts[(k + 1) % 3]
        mid, d = (p + q) / 2.0, q - p
        _box(
            parent,
            material,
            (float(np.hypot(*d)), width, width),
            (mid[0], mid[1], z),
            math.atan2(d[1], d[0]),
        )


def visual_width(robot: RobotParams) -> float:
    """Width of the links in the URDF's visual geometry [m] (2 % of the longer link)."""
    return 0.02 * max(robot.l1, robot.l2)


def urdf_string(robot: Optional[RobotParams] = None, name: str = "rrr_internal_redundancy") -> str:
    """Generate the URDF of a manipulator, loop-closure elements included.

    Args:
        robot: Parameters; the paper's defaults if omitted.
        name: Robot name.

    Returns:
        The URDF document as a string (deterministic for given parameters).
    """
    robot = robot or RobotParams()
    l1, l2 = robot.l1, robot.l2
    w = visual_width(robot)
    root = ET.Element("robot", name=name)
    for mat, rgba in _COLOURS.items():
        m = ET.SubElement(root, "material", name=mat)
        ET.SubElement(m, "color", rgba=_xyz(*rgba))
    base = ET.SubElement(root, "link", name="base")
    G = robot.base_points
    _edges(base, "base", G, w, -2 * w)
    for g in G:
        _cylinder(base, "base", 1.5 * w, 2 * w, (g[0], g[1], -w))

    platform = ET.SubElement(root, "link", name="platform")
    I1, I2, Ie = robot.inertias
    _inertial(platform, robot.me, (0, 0, 0), Ie / 2, Ie / 2, Ie)
    _edges(platform, "platform", robot.platform_points, w, 3 * w)
    j = ET.SubElement(root, "joint", name="platform_joint", type="planar")
    ET.SubElement(j, "parent", link="base")
    ET.SubElement(j, "child", link="platform")
    ET.SubElement(j, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(j, "axis", xyz="0 0 1")
    ET.SubElement(j, "limit", effort="0", velocity="100", lower="-100", upper="100")

    for i in range(3):
        n = i + 1
        prox = ET.SubElement(root, "link", name=f"leg{n}_proximal")
        _inertial(prox, robot.m1, (l1 / 2, 0, 0), ROD_AXIAL_INERTIA, I1, I1)
        _box(prox, "proximal", (l1, w, w), (l1 / 2, 0, 0))
        dist = ET.SubElement(root, "link", name=f"leg{n}_distal")
        _inertial(dist, robot.m2, (0, 0, 0), ROD_AXIAL_INERTIA, I2, I2)
        _box(dist, "distal", (2 * l2, 0.6 * w, 0.6 * w), (0, 0, w))
        slider = ET.SubElement(root, "link", name=f"leg{n}_mass")
        _inertial(slider, robot.ms, (0, 0, 0), 0.0, 0.0, 0.0)
        _box(slider, "slider", (3 * w, 2 * w, 2 * w), (0, 0, w))
        tip = ET.SubElement(root, "link", name=f"leg{n}_tip")
        vertex = ET.SubElement(root, "link", name=f"platform_vertex{n}")
        del tip, vertex

        j = ET.SubElement(root, "joint", name=f"leg{n}_theta", type="revolute")
        ET.SubElement(j, "parent", link="base")
        ET.SubElement(j, "child", link=f"leg{n}_proximal")
        ET.SubElement(j, "origin", xyz=_xyz(G[i, 0], G[i, 1], 0), rpy="0 0 0")
        ET.SubElement(j, "axis", xyz="0 0 1")
        ET.SubElement(
            j, "limit", effort="1000", velocity="100", lower=_f(-2 * math.pi), upper=_f(2 * math.pi)
        )
        j = ET.SubElement(root, "joint", name=f"leg{n}_elbow", type="revolute")
        ET.SubElement(j, "parent", link=f"leg{n}_proximal")
        ET.SubElement(j, "child", link=f"leg{n}_distal")
        ET.SubElement(j, "origin", xyz=_xyz(l1, 0, 0), rpy="0 0 0")
        ET.SubElement(j, "axis", xyz="0 0 1")
        ET.SubElement(
            j, "limit", effort="0", velocity="100", lower=_f(-2 * math.pi), upper=_f(2 * math.pi)
        )
        j = ET.SubElement(root, "joint", name=f"leg{n}_slider", type="prismatic")
        ET.SubElement(j, "parent", link=f"leg{n}_distal")
        ET.SubElement(j, "child", link=f"leg{n}_mass")
        ET.SubElement(j, "origin", xyz="0 0 0", rpy="0 0 0")
        ET.SubElement(j, "axis", xyz="1 0 0")
        ET.SubElement(j, "limit", effort="1000", velocity="100", lower=_f(-l2), upper=_f(l2))
        j = ET.SubElement(root, "joint", name=f"leg{n}_tip_joint", type="fixed")
        ET.SubElement(j, "parent", link=f"leg{n}_distal")
        ET.SubElement(j, "child", link=f"leg{n}_tip")
        ET.SubElement(j, "origin", xyz=_xyz(l2, 0, 0), rpy="0 0 0")
        a = robot.platform_points[i]
        j = ET.SubElement(root, "joint", name=f"platform_vertex{n}_joint", type="fixed")
        ET.SubElement(j, "parent", link="platform")
        ET.SubElement(j, "child", link=f"platform_vertex{n}")
        ET.SubElement(j, "origin", xyz=_xyz(a[0], a[1], 0), rpy="0 0 0")
    for i in range(3):
        n = i + 1
        ET.SubElement(
            root,
            "loop_closure",
            name=f"loop{n}",
            type="point",
            frame1=f"leg{n}_tip",
            frame2=f"platform_vertex{n}",
        )
    ET.indent(root, space="  ")
    header = (
        '<?xml version="1.0"?>\n'
        "<!-- Generated by rrr_pin.model.urdf_string; do not edit by hand. -->\n"
    )
    return header + ET.tostring(root, encoding="unicode") + "\n"


def default_urdf_path() -> Path:
    """Path of the URDF shipped with the package (found through importlib.resources)."""
    ref = resources.files("rrr_pin") / "models" / "urdf" / DEFAULT_URDF
    return Path(str(ref))


def default_urdf_text() -> str:
    """Text of the shipped URDF."""
    return (resources.files("rrr_pin") / "models" / "urdf" / DEFAULT_URDF).read_text("utf-8")


def load(source: Union[None, RobotParams, str, Path] = None, package_dirs=None) -> LoadedModel:
    """Load a URDF into Pinocchio with its loop closures.

    Args:
        source: ``None`` for the shipped paper model, a :class:`RobotParams` to generate the
            URDF for, or the path of any URDF file (loop closures optional).
        package_dirs: Package directories for mesh lookup (for URDFs with meshes).

    Returns:
        The model, data, constraint models and datas, visual model, closures and URDF text.

    Raises:
        ModelError: Unreadable or invalid URDF, or a closure naming an unknown frame.
    """
    if source is None:
        text = default_urdf_text()
    elif isinstance(source, RobotParams):
        text = urdf_string(source)
    else:
        try:
            text = Path(source).read_text(encoding="utf-8")
        except OSError as e:
            raise ModelError(f"cannot read URDF {source}: {e}") from e
    return load_urdf_text(text, package_dirs)
