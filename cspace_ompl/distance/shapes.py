"""Obstacle -> collision-library shape conversion, shared by the coal and python-fcl backends."""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..scene import BOX, CAPSULE, CYLINDER, MESH, SPHERE, Obstacle

import coal  # noqa: E402
import pinocchio as pin  # noqa: E402


def quat_to_matrix(quat: tuple[float, float, float, float]) -> np.ndarray:
    """Rotation matrix of a unit quaternion given as (x, y, z, w)."""
    x, y, z, w = quat
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def obstacle_placement(o: Obstacle) -> "pin.SE3":
    """World placement of an obstacle's local frame."""
    return pin.SE3(quat_to_matrix(o.quat), np.asarray(o.position, dtype=np.float64))


def coal_shape(o: Obstacle):
    """The coal collision geometry of an obstacle (in its local frame)."""
    if o.kind == BOX:
        return coal.Box(*o.size)
    if o.kind == SPHERE:
        return coal.Sphere(o.size[0])
    if o.kind == CYLINDER:
        return coal.Cylinder(o.size[0], o.size[1])
    if o.kind == CAPSULE:
        return coal.Capsule(o.size[0], o.size[1])
    if o.kind == MESH:
        try:
            loader = coal.MeshLoader()
            return loader.load(o.mesh_file, np.asarray(o.size, dtype=np.float64))
        except Exception as exc:  # coal raises a bare RuntimeError for unreadable meshes
            raise ConfigError(str(o.mesh_file), "file", f"cannot load mesh ({exc})") from exc
    raise ConfigError("<scene>", o.name, f"unsupported obstacle type {o.kind!r}")
