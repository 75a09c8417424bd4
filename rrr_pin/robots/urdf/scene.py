"""The meshcat viewer's scene of a URDF mechanism (``rrr-pin viz``): the tree's
configuration at each row of a result table, the base actuators' points, the plane the
robot covers, and the sizes the viewer draws with. The viewer draws the file's own
visual geometry (boxes, cylinders, spheres and meshes, a mesh's file named relative to
the URDF) through Pinocchio's ``MeshcatVisualizer``
(:func:`rrr_pin.visualization.build_scene`).
"""

from __future__ import annotations

import math
from typing import List, Mapping

import numpy as np
import pinocchio as pin

from ...errors import InputFileError, format_value
from .model import UrdfModel

__all__ = [
    "base_points",
    "torque_marker_radius",
    "tree_configurations",
    "visual_width",
    "workspace_points",
]

#: Rows of a table whose configurations the camera frames (evenly spread).
WORKSPACE_ROWS = 50


def _column(columns: Mapping[str, np.ndarray], name: str) -> np.ndarray:
    if name not in columns:
        raise InputFileError(
            f"no column {format_value(name)} (a URDF run's table has q_<joint> for every "
            "joint of the tree)",
            column=name,
        )
    return np.asarray(columns[name], dtype=float)


def tree_configurations(um: UrdfModel, columns: Mapping[str, np.ndarray]) -> np.ndarray:
    """The tree's q (N, nq) at each row, from the table's ``q_<joint>`` columns (a planar
    joint's ``q_<joint>_x``, ``_y``, ``_phi``; the internal joints' are the sliders' s).

    Raises:
        InputFileError: A joint's column is missing (naming it).
    """
    model = um.model
    n = len(np.asarray(columns["t"]))
    q = np.tile(pin.neutral(model), (n, 1))
    for j in range(1, model.njoints):
        name, iq = str(model.names[j]), int(model.idx_qs[j])
        if model.joints[j].nq == 4:  # planar: x, y, cos phi, sin phi
            x, y, phi = (_column(columns, f"q_{name}_{c}") for c in ("x", "y", "phi"))
            q[:, iq], q[:, iq + 1] = x, y
            q[:, iq + 2], q[:, iq + 3] = np.cos(phi), np.sin(phi)
        else:
            q[:, iq] = _column(columns, f"q_{name}")
    return q


def base_points(um: UrdfModel) -> np.ndarray:
    """Where each actuated joint sits in the plane at the assembled home, (actuated, 2)
    [m] (the joint's origin; a motor on the base does not move)."""
    model = um.model
    data = model.createData()
    pin.forwardKinematics(model, data, um.home.q)
    return np.array(
        [data.oMi[model.getJointId(n)].translation[:2] for n in um.params.actuated], dtype=float
    )


def workspace_points(um: UrdfModel, columns: Mapping[str, np.ndarray]) -> np.ndarray:
    """Every joint's and link's origin at :data:`WORKSPACE_ROWS` rows of the table, and
    the path (``x``, ``y``), (M, 2) [m]."""
    model = um.model
    data = model.createData()
    q = tree_configurations(um, columns)
    n = q.shape[0]
    rows = (
        np.unique(np.linspace(0, n - 1, min(n, WORKSPACE_ROWS)).astype(int))
        if n
        else np.zeros(0, int)
    )
    pts: List[np.ndarray] = [base_points(um)]
    for k in rows:
        pin.framesForwardKinematics(model, data, q[int(k)])
        pts.append(np.array([M.translation[:2] for M in data.oMi[1:]]))
        pts.append(np.array([M.translation[:2] for M in data.oMf]))
    pts.append(np.column_stack([_column(columns, "x"), _column(columns, "y")]))
    return np.vstack(pts)


def visual_width(um: UrdfModel) -> float:
    """A link's width in the file's visual geometry [m]: the median over its boxes,
    cylinders and spheres of their smallest size (a mesh counts by its bounding box when
    loaded), at least 0.5 % of the mechanism's length scale; 2 % of it without visuals."""
    sizes = []
    for g in um.loaded.visual_model.geometryObjects:
        geom = g.geometry
        kind = type(geom).__name__
        if kind == "Box":
            sizes.append(float(np.min(2.0 * np.asarray(geom.halfSide))))
        elif kind == "Cylinder":
            sizes.append(min(2.0 * float(geom.radius), 2.0 * float(geom.halfLength)))
        elif kind == "Sphere":
            sizes.append(2.0 * float(geom.radius))
    if not sizes:
        return 0.02 * um.length
    return max(float(np.median(sizes)), 0.005 * um.length)


def torque_marker_radius(um: UrdfModel) -> float:
    """The torque disc's radius at an actuator's peak |tau| [m]: 0.45 of the closest two
    base points' distance (the discs never overlap), at most 0.15 of the length scale."""
    pts = base_points(um)
    r = 0.15 * um.length
    for i in range(len(pts)):
        for j in range(i + 1, len(pts)):
            d = float(np.hypot(*(pts[i] - pts[j])))
            if d > 0.0:
                r = min(r, 0.45 * d)
    return r if math.isfinite(r) and r > 0.0 else 0.15 * um.length
