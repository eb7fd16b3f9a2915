"""Obstacle -> collision-library shape conversion, shared by the coal and python-fcl backends;
and the two scene rules both backends apply to their pair lists (attached objects and the
allowed-collision matrix, :mod:`cspace_ompl.attached`)."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

from ..errors import ConfigError
from ..robot import Robot
from ..scene import BOX, CAPSULE, CYLINDER, HALFSPACE, MESH, OCTREE, SPHERE, Obstacle, Scene
from .base import Pair

#: Largest number of finest-resolution cells an octree obstacle may expand to for coal (coal's
#: ``makeOctree`` takes points at the finest resolution; coarse occupied leaves are split).
MAX_OCTREE_CELLS = 2_000_000


def quat_to_matrix(quat: tuple[float, float, float, float]) -> np.ndarray:
    """Rotation matrix of a unit quaternion given as (x, y, z, w)."""
    x, y, z, w = (float(c) for c in quat)
    return np.array(pin.Quaternion(w, x, y, z).toRotationMatrix())


def obstacle_placement(o: Obstacle) -> pin.SE3:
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
    if o.kind == MESH and o.vertices is not None:
        mesh = coal.BVHModelOBBRSS()
        V = np.asarray(o.vertices, dtype=np.float64).reshape(-1, 3)
        F = np.asarray(o.triangles, dtype=np.int64).reshape(-1, 3)
        mesh.beginModel(len(F), len(V))
        mesh.addVertices(V)
        mesh.addTriangles(F)
        mesh.endModel()
        return mesh
    if o.kind == MESH:
        try:
            loader = coal.MeshLoader()
            return loader.load(o.mesh_file, np.asarray(o.size, dtype=np.float64))
        except Exception as exc:  # coal raises a bare RuntimeError for unreadable meshes
            raise ConfigError(str(o.mesh_file), "file", f"cannot load mesh ({exc})") from exc
    if o.kind == HALFSPACE:
        return coal.Halfspace(np.asarray(o.size[:3], dtype=np.float64), -float(o.size[3]))
    if o.kind == OCTREE:
        return coal_octree(o)
    raise ConfigError("<scene>", o.name, f"unsupported obstacle type {o.kind!r}")


def coal_octree(o: Obstacle):
    """A coal ``OcTree`` with the obstacle's occupied leaves (coarse leaves split into cells of
    the finest resolution, whose centres ``makeOctree`` marks occupied)."""
    res = float(o.size[0])
    V = np.asarray(o.voxels, dtype=np.float64).reshape(-1, 4)
    cells = np.rint(V[:, 3] / res).astype(np.int64)
    total = int(np.sum(cells.astype(float) ** 3))
    if total > MAX_OCTREE_CELLS:
        raise ConfigError("<scene>", o.name, f"octree of {len(V)} leaves expands to {total} cells "
                                             f"of {res:g} m, more than {MAX_OCTREE_CELLS}")
    pts = []
    for (cx, cy, cz, edge), n in zip(V, cells):
        if n == 1:
            pts.append(np.array([[cx, cy, cz]]))
            continue
        offs = (np.arange(n) + 0.5) * res - edge / 2.0
        g = np.stack(np.meshgrid(offs, offs, offs, indexing="ij"), axis=-1).reshape(-1, 3)
        pts.append(g + (cx, cy, cz))
    P = np.concatenate(pts) if pts else np.zeros((0, 3))
    return coal.makeOctree(P, res)


# ---------------------------------------------------------------------- scene rules
def check_fitted(robot: Robot, scene: Scene) -> None:
    """Refuse a robot that does not carry what the scene adds to it (attached objects, or
    allowed self-collision pairs): distances would silently ignore them."""
    from ..attached import needs_fitting

    if robot.scene_key and robot.scene_key == scene.content_hash():
        return
    if needs_fitting(robot, scene):
        what = ("attached objects" if scene.attached
                else "allowed-collision matrix (it allows some of the robot's self pairs)")
        raise ConfigError(scene.source or "<scene>", "", f"robot {robot.name} does not carry this "
                          f"scene's {what}: load the problem with cspace_ompl.problem.load_problem "
                          "or pass the robot through cspace_ompl.attached.fit_robot(robot, scene)")


def allowed_pairs(pairs: tuple[Pair, ...], robot: Robot, scene: Scene) -> tuple[Pair, ...]:
    """``pairs`` without the robot-obstacle pairs the scene's allowed-collision matrix allows
    (self pairs were filtered when the robot was fitted)."""
    if scene.acm is None:
        return pairs
    names = robot.collision_names
    acm = scene.acm
    allows: dict[tuple[str, str], bool] = {}  # several geometries share a link's name

    def kept(p: Pair) -> bool:
        if p.self_pair:
            return True
        key = (names[p.a], scene.obstacles[p.b].acm_name)
        hit = allows.get(key)
        if hit is None:
            hit = allows[key] = acm.allows(*key)
        return not hit

    return tuple(p for p in pairs if kept(p))
