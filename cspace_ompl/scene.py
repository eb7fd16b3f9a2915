"""Scenes: the obstacles, read from our YAML or from a MoveIt PlanningScene YAML.

Every obstacle is stored in 3-D (metres, world frame). Planar scenes give 2-D coordinates; they
are lifted to 3-D boxes/cylinders centred on the z = 0 plane with a large z extent
(:data:`PLANAR_HALF_HEIGHT`), so that a 3-D collision library computes exactly the planar distance
for robots moving in that plane.
"""

from __future__ import annotations

import hashlib
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import ConfigError
from .robot import _number, _positive, _read_yaml

#: Half-height [m] of the z extent given to obstacles of a 2-D scene. Chosen much larger than any
#: planar workspace here, so the z faces never decide a distance or a penetration depth.
PLANAR_HALF_HEIGHT = 10.0

BOX, SPHERE, CYLINDER, CAPSULE, MESH = "box", "sphere", "cylinder", "capsule", "mesh"
OBSTACLE_TYPES = (BOX, SPHERE, CYLINDER, CAPSULE, MESH)


@dataclass(frozen=True)
class Obstacle:
    """One rigid obstacle.

    Attributes:
        name: Unique name inside the scene.
        kind: One of :data:`OBSTACLE_TYPES`.
        size: box: full extents (x, y, z) [m]; sphere: (radius,); cylinder and capsule:
            (radius, length) with the axis along the local z; mesh: scale (sx, sy, sz).
        position: Centre (x, y, z) [m] in the world frame.
        quat: Orientation as a unit quaternion (x, y, z, w).
        mesh_file: Absolute path of the mesh file (mesh only).
    """

    name: str
    kind: str
    size: tuple[float, ...]
    position: tuple[float, float, float]
    quat: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    mesh_file: str | None = None

    def __post_init__(self) -> None:
        # Store a unit quaternion: a non-unit one would make the collision libraries shear the body.
        n = math.sqrt(sum(float(c) * float(c) for c in self.quat))
        if not math.isfinite(n) or n < 1e-12:
            raise ValueError(f"obstacle {self.name!r}: quaternion {self.quat} cannot be normalised")
        if abs(n - 1.0) > 1e-15:
            object.__setattr__(self, "quat", tuple(float(c) / n for c in self.quat))

    @property
    def convex(self) -> bool:
        """True when the obstacle is a convex solid (a backend can give its penetration depth)."""
        return self.kind != MESH


@dataclass(frozen=True)
class Scene:
    """A set of obstacles.

    Attributes:
        obstacles: The obstacles, in file order.
        planar: True when the file gave 2-D coordinates.
        source: The file it was read from ("" when built in code).
    """

    obstacles: tuple[Obstacle, ...]
    planar: bool = False
    source: str = ""

    def content_hash(self) -> str:
        """Hash of the obstacle geometry (hex, 16 chars); the same scene always hashes the same."""
        h = hashlib.sha256()
        for o in self.obstacles:
            h.update(repr((o.name, o.kind, o.size, o.position, o.quat)).encode())
            if o.mesh_file:
                with open(o.mesh_file, "rb") as f:
                    h.update(hashlib.sha256(f.read()).digest())
        return h.hexdigest()[:16]


# ====================================================================== rotations
Quat = tuple[float, float, float, float]
_IDENTITY: Quat = (0.0, 0.0, 0.0, 1.0)


def quat_from_rpy(roll: float, pitch: float, yaw: float) -> Quat:
    """Unit quaternion (x, y, z, w) of the URDF rotation R = Rz(yaw) Ry(pitch) Rx(roll).

    Args:
        roll: Rotation about the fixed x axis [rad], applied first.
        pitch: Rotation about the fixed y axis [rad], applied second.
        yaw: Rotation about the fixed z axis [rad], applied last.
    """
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return _canonical((
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    ))


def quat_multiply(a: Quat, b: Quat) -> Quat:
    """Hamilton product a * b of quaternions (x, y, z, w): the rotation b first, then a."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def quat_rotate(q: Quat, v: tuple[float, float, float]) -> tuple[float, float, float]:
    """The vector v rotated by the unit quaternion q (x, y, z, w)."""
    x, y, z, _ = quat_multiply(quat_multiply(q, (v[0], v[1], v[2], 0.0)), (-q[0], -q[1], -q[2], q[3]))
    return (x, y, z)


def _canonical(q: Quat) -> Quat:
    """The same rotation with w >= 0, so equal rotations hash equally."""
    return q if q[3] >= 0 else (-q[0], -q[1], -q[2], -q[3])


# ====================================================================== loading
def load_scene(path: str | Path) -> Scene:
    """Read a scene file: our obstacle YAML or a MoveIt ``PlanningScene`` YAML.

    The format is detected from the content. A ``world: collision_objects:`` list (or a bare
    top-level ``collision_objects:``) is a MoveIt scene, e.g. a MotionBenchMaker ``sceneNNNN.yaml``
    (primitives only: box ``[x, y, z]``, sphere ``[radius]``, cylinder ``[height, radius]``;
    meshes, planes and cones are refused; a primitive's pose is composed with its object's ``pose``;
    obstacles are named ``<id>``, or ``<id>_<k>`` for an object of several primitives; robot state,
    allowed-collision matrix and frame transforms are ignored). A top-level ``obstacles:`` list
    is our format,
    one mapping per obstacle with an optional ``name`` (default ``<type><index>``, unique) and a
    ``type`` (lengths [m], angles [rad]):

    * ``box``: ``size`` (full extents) + ``position`` (centre) + optional ``rpy`` (URDF,
      R = Rz(yaw) Ry(pitch) Rx(roll)) or ``quat`` (x, y, z, w; normalised); or ``min`` + ``max``
      corners (axis-aligned).
    * ``sphere``: ``radius``, ``position``.
    * ``cylinder``, ``capsule``: ``radius``, ``length``, ``position``, orientation; axis = local z.
    * ``mesh``: ``file`` (relative to the scene file), ``scale`` (a number or 3, default 1),
      ``position``, orientation.

    With 2-D coordinates the scene is planar (all obstacles must then be 2-D): boxes get a z extent
    of 2 * PLANAR_HALF_HEIGHT centred on z = 0, a 2-D sphere or cylinder (a disk of ``radius``)
    becomes a z-axis cylinder of that length, and the only rotation is about z (``yaw``, or ``rpy``
    with roll = pitch = 0). Capsules and meshes need 3-D. An optional top-level ``planar: true``
    marks an empty scene as planar.

    Args:
        path: The scene file. Mesh files in it are resolved relative to its folder.

    Returns:
        The scene, every obstacle in 3-D; ``planar`` is True for a scene given in 2-D.

    Raises:
        ConfigError: The file is missing, not YAML, in neither format, or a field is invalid; the
            message names the file and the field (``obstacles[2].size``).
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError(str(p), "", "file not found")
    doc = _read_yaml(p)
    return parse_scene(doc, source=str(p), base_dir=p.parent)


def parse_scene(doc: Mapping[str, Any], *, source: str = "<scene>",
                base_dir: str | Path | None = None) -> Scene:
    """Build a scene from an already-parsed YAML mapping (either format, see :func:`load_scene`).

    Args:
        doc: The top-level mapping.
        source: Name used in error messages and stored as ``Scene.source``.
        base_dir: Folder that relative mesh paths are resolved against (default: the current one).
    """
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    if not isinstance(doc, Mapping):
        raise ConfigError(source, "", "expected a YAML mapping at the top level")
    if "obstacles" in doc:
        return _parse_ours(doc, source, base)
    if "world" in doc or "collision_objects" in doc:
        return _parse_moveit(doc, source)
    raise ConfigError(source, "", "not a scene: expected a top-level `obstacles:` list (cspace_ompl "
                                  "scene) or `world: collision_objects:` (MoveIt PlanningScene)")


# ---------------------------------------------------------------------- field readers
def _vector(src: str, name: str, v: Any, lengths: tuple[int, ...]) -> tuple[float, ...]:
    """A list of finite numbers whose length is one of ``lengths``."""
    want = " or ".join(str(n) for n in lengths)
    if not isinstance(v, (list, tuple)):
        raise ConfigError(src, name, f"expected a list of {want} numbers, got {v!r}")
    if len(v) not in lengths:
        raise ConfigError(src, name, f"expected {want} numbers, got {len(v)}")
    return tuple(_number(src, f"{name}[{k}]", x) for k, x in enumerate(v))


def _point(v: tuple[float, ...]) -> tuple[float, float, float]:
    """A 3-D point from 3 coordinates, or a 2-D one lifted to z = 0."""
    return (v[0], v[1], v[2] if len(v) > 2 else 0.0)


def _normalised(src: str, name: str, q: tuple[float, ...]) -> Quat:
    norm = math.sqrt(sum(c * c for c in q))
    if norm < 1e-9:
        raise ConfigError(src, name, f"cannot normalise quaternion {list(q)} (norm {norm:.3g})")
    x, y, z, w = (c / norm for c in q)
    return _canonical((x, y, z, w))


def _require(src: str, item: Mapping[str, Any], pre: str, key: str, kind: str, needs: str) -> Any:
    if key not in item or item[key] is None:
        raise ConfigError(src, f"{pre}.{key}", f"missing (a {kind} needs {needs})")
    return item[key]


# ---------------------------------------------------------------------- our format
#: Fields accepted per obstacle type, in 3-D and in 2-D (name and type are always accepted).
_FIELDS_3D = {
    BOX: ("size", "position", "rpy", "quat", "min", "max"),
    SPHERE: ("radius", "position"),
    CYLINDER: ("radius", "length", "position", "rpy", "quat"),
    CAPSULE: ("radius", "length", "position", "rpy", "quat"),
    MESH: ("file", "scale", "position", "rpy", "quat"),
}
_FIELDS_2D = {
    BOX: ("size", "position", "yaw", "rpy", "min", "max"),
    SPHERE: ("radius", "position"),
    CYLINDER: ("radius", "position"),
}


def _parse_ours(doc: Mapping[str, Any], src: str, base: Path) -> Scene:
    """Our obstacle format (field reference in :func:`load_scene`)."""
    extra = sorted(set(doc) - {"obstacles", "planar"})
    if extra:
        raise ConfigError(src, extra[0], "unknown top-level field; valid: obstacles, planar")
    items = doc.get("obstacles")
    if items is None:
        items = []
    if not isinstance(items, list):
        raise ConfigError(src, "obstacles", "expected a list of obstacles")
    declared = doc.get("planar")
    if declared is not None and not isinstance(declared, bool):
        raise ConfigError(src, "planar", f"expected true or false, got {declared!r}")
    obstacles: list[Obstacle] = []
    dims: list[int] = []
    first_name: dict[str, int] = {}
    for i, item in enumerate(items):
        pre = f"obstacles[{i}]"
        if not isinstance(item, Mapping):
            raise ConfigError(src, pre, "expected a mapping with at least `type`")
        obstacle, dim, dim_field = _parse_obstacle(src, pre, i, item, base)
        if dims and dim != dims[0]:
            raise ConfigError(src, f"{pre}.{dim_field}",
                              f"{dim}-D coordinates in a scene whose obstacles[0] is {dims[0]}-D "
                              "(a scene is either planar or 3-D)")
        dims.append(dim)
        if obstacle.name in first_name:
            raise ConfigError(src, f"{pre}.name", f"duplicate name {obstacle.name!r} "
                                                  f"(also obstacles[{first_name[obstacle.name]}])")
        first_name[obstacle.name] = i
        obstacles.append(obstacle)
    planar = bool(dims) and dims[0] == 2
    if declared is not None:
        if dims and declared != planar:
            raise ConfigError(src, "planar", f"says {str(declared).lower()} but the obstacles "
                                             f"have {dims[0]}-D coordinates")
        planar = declared
    return Scene(tuple(obstacles), planar=planar, source=src)


def _parse_obstacle(src: str, pre: str, i: int, item: Mapping[str, Any],
                    base: Path) -> tuple[Obstacle, int, str]:
    """One obstacle of our format -> (obstacle in 3-D, 2 or 3, the field that set the dimension)."""
    kind = item.get("type")
    if kind is None:
        raise ConfigError(src, f"{pre}.type", f"missing; valid: {', '.join(OBSTACLE_TYPES)}")
    if kind not in OBSTACLE_TYPES:
        raise ConfigError(src, f"{pre}.type", f"unknown obstacle type {kind!r}; valid: "
                                              f"{', '.join(OBSTACLE_TYPES)}")
    name = item.get("name", f"{kind}{i}")
    if not isinstance(name, str) or not name:
        raise ConfigError(src, f"{pre}.name", f"expected a non-empty string, got {name!r}")
    # Dimension: from the box corners, else from the position.
    if kind == BOX and ("min" in item or "max" in item):
        dim_field = "min" if "min" in item else "max"
    else:
        dim_field = "position"
    raw = _require(src, item, pre, dim_field, kind,
                   "min and max" if dim_field != "position" else "a position")
    dim = len(_vector(src, f"{pre}.{dim_field}", raw, (2, 3)))
    if dim == 2 and kind not in _FIELDS_2D:
        raise ConfigError(src, f"{pre}.{dim_field}", f"a {kind} needs 3-D coordinates; planar "
                                                     f"scenes support {', '.join(_FIELDS_2D)}")
    valid = (_FIELDS_2D if dim == 2 else _FIELDS_3D)[kind]
    for key in item:
        if key not in ("name", "type") and key not in valid:
            hint = ""
            if key in ("rpy", "quat", "yaw") and kind in (SPHERE,) + ((CYLINDER,) if dim == 2 else ()):
                hint = " (its orientation does not matter)"
            raise ConfigError(src, f"{pre}.{key}", f"not a field of a {dim}-D {kind}{hint}; valid: "
                                                   f"name, type, {', '.join(valid)}")
    if kind == BOX:
        return _parse_box(src, pre, name, item, dim), dim, dim_field
    position = _point(_vector(src, f"{pre}.position", item["position"], (dim,)))
    if kind == SPHERE or (kind == CYLINDER and dim == 2):
        radius = _positive(src, f"{pre}.radius", _require(src, item, pre, "radius", kind,
                                                          "radius and position"))
        if dim == 2:  # a disk: a z-axis cylinder through the whole planar slab
            return (Obstacle(name, CYLINDER, (radius, 2 * PLANAR_HALF_HEIGHT), position),
                    dim, dim_field)
        return Obstacle(name, SPHERE, (radius,), position), dim, dim_field
    quat = _orientation(src, pre, item, dim)
    if kind in (CYLINDER, CAPSULE):
        needs = "radius, length and position"
        radius = _positive(src, f"{pre}.radius", _require(src, item, pre, "radius", kind, needs))
        length = _positive(src, f"{pre}.length", _require(src, item, pre, "length", kind, needs))
        return Obstacle(name, kind, (radius, length), position, quat), dim, dim_field
    # mesh
    file = _require(src, item, pre, "file", kind, "file and position")
    if not isinstance(file, str) or not file:
        raise ConfigError(src, f"{pre}.file", f"expected a file path, got {file!r}")
    mesh_path = Path(file)
    if not mesh_path.is_absolute():
        mesh_path = base / mesh_path
    if not mesh_path.is_file():
        raise ConfigError(src, f"{pre}.file", f"mesh file not found: {mesh_path}")
    scale_raw = item.get("scale", 1.0)
    if isinstance(scale_raw, (list, tuple)):
        scale = _vector(src, f"{pre}.scale", scale_raw, (3,))
        for k, s in enumerate(scale):
            _positive(src, f"{pre}.scale[{k}]", s)
    else:
        s = _positive(src, f"{pre}.scale", scale_raw)
        scale = (s, s, s)
    return Obstacle(name, MESH, scale, position, quat, str(mesh_path.resolve())), dim, dim_field


def _parse_box(src: str, pre: str, name: str, item: Mapping[str, Any], dim: int) -> Obstacle:
    corners = "min" in item or "max" in item
    if corners:
        for key in ("size", "position", "rpy", "quat", "yaw"):
            if key in item:
                raise ConfigError(src, f"{pre}.{key}", "a box given by min/max is axis-aligned; give "
                                                       "either min and max, or size and position "
                                                       "(with an optional orientation)")
        needs = "min and max, or size and position"
        lo = _vector(src, f"{pre}.min", _require(src, item, pre, "min", BOX, needs), (dim,))
        hi = _vector(src, f"{pre}.max", _require(src, item, pre, "max", BOX, needs), (dim,))
        for k in range(dim):
            if not lo[k] < hi[k]:
                raise ConfigError(src, f"{pre}.max", f"max must exceed min on every axis "
                                                     f"(axis {'xyz'[k]}: {hi[k]:g} <= {lo[k]:g})")
        size = tuple(h - l for l, h in zip(lo, hi))
        centre = tuple((l + h) / 2 for l, h in zip(lo, hi))
        quat = _IDENTITY
    else:
        needs = "size and position, or min and max"
        raw = _require(src, item, pre, "size", BOX, needs)
        size = _vector(src, f"{pre}.size", raw, (dim,))
        for k, s in enumerate(size):
            _positive(src, f"{pre}.size[{k}]", s)
        centre = _vector(src, f"{pre}.position", item["position"], (dim,))
        quat = _orientation(src, pre, item, dim)
    if dim == 2:
        size = (*size, 2 * PLANAR_HALF_HEIGHT)
    return Obstacle(name, BOX, size, _point(centre), quat)


def _orientation(src: str, pre: str, item: Mapping[str, Any], dim: int) -> Quat:
    """``rpy`` / ``quat`` (3-D) or ``yaw`` / ``rpy`` with roll = pitch = 0 (2-D); identity if absent."""
    given = [k for k in ("rpy", "quat", "yaw") if k in item]
    if len(given) > 1:
        raise ConfigError(src, f"{pre}.{given[1]}", f"give one orientation, not both {given[0]} "
                                                    f"and {given[1]}")
    if not given:
        return _IDENTITY
    key = given[0]
    if key == "yaw":
        return quat_from_rpy(0.0, 0.0, _number(src, f"{pre}.yaw", item["yaw"]))
    if key == "rpy":
        r, p, y = _vector(src, f"{pre}.rpy", item["rpy"], (3,))
        if dim == 2 and (r != 0.0 or p != 0.0):
            raise ConfigError(src, f"{pre}.rpy", "a planar scene allows rotation about z only "
                                                 "(roll and pitch must be 0; or give yaw)")
        return quat_from_rpy(r, p, y)
    return _normalised(src, f"{pre}.quat", _vector(src, f"{pre}.quat", item["quat"], (4,)))


# ---------------------------------------------------------------------- MoveIt PlanningScene
#: MoveIt ``shape_msgs/SolidPrimitive`` type constants.
_MOVEIT_TYPES = {1: "box", 2: "sphere", 3: "cylinder", 4: "cone"}


def _parse_moveit(doc: Mapping[str, Any], src: str) -> Scene:
    """A MoveIt ``PlanningScene`` (YAML) -> its world collision objects as obstacles.

    Only ``world.collision_objects`` is read; ``robot_state``, ``allowed_collision_matrix``,
    ``fixed_frame_transforms`` and the like describe the robot, not obstacles. Each object's
    ``header.frame_id`` is taken to be the world frame (the robot base), as in MotionBenchMaker.
    ``SolidPrimitive`` conventions: box ``[x, y, z]`` full extents [m], sphere ``[radius]``,
    cylinder ``[height, radius]`` along the local z. A primitive's pose is relative to the object's
    ``pose`` when the object has one (world = object pose * primitive pose). An object with one
    primitive is named by its ``id``; with several, ``<id>_<k>``.
    """
    if "world" in doc:
        world, pre = doc["world"], "world"
        if world is None:
            world = {}
        if not isinstance(world, Mapping):
            raise ConfigError(src, "world", "expected a mapping with collision_objects")
        pre += ".collision_objects"
    else:
        world, pre = doc, "collision_objects"
    objects = world.get("collision_objects") or []
    if not isinstance(objects, list):
        raise ConfigError(src, pre, "expected a list of collision objects")
    robot_state = doc.get("robot_state")
    if isinstance(robot_state, Mapping) and robot_state.get("attached_collision_objects"):
        warnings.warn(f"{src}: robot_state.attached_collision_objects are ignored", stacklevel=3)
    obstacles: list[Obstacle] = []
    seen: dict[str, int] = {}
    for i, obj in enumerate(objects):
        opre = f"{pre}[{i}]"
        if not isinstance(obj, Mapping):
            raise ConfigError(src, opre, "expected a collision object mapping")
        oid = obj.get("id")
        if not isinstance(oid, str) or not oid:
            raise ConfigError(src, f"{opre}.id", f"expected a non-empty string id, got {oid!r}")
        if oid in seen:
            raise ConfigError(src, f"{opre}.id", f"duplicate id {oid!r} (also {pre}[{seen[oid]}])")
        seen[oid] = i
        for unsupported in ("meshes", "planes"):
            if obj.get(unsupported):
                raise ConfigError(src, f"{opre}.{unsupported}",
                                  f"{unsupported} in MoveIt collision objects are not supported "
                                  "(only primitives: box, sphere, cylinder)")
        prims = obj.get("primitives") or []
        poses = obj.get("primitive_poses") or []
        if not isinstance(prims, list):
            raise ConfigError(src, f"{opre}.primitives", "expected a list")
        if not isinstance(poses, list) or len(poses) != len(prims):
            raise ConfigError(src, f"{opre}.primitive_poses",
                              f"expected one pose per primitive ({len(prims)})")
        if "pose" in obj and obj["pose"] is not None:
            base_pos, base_q = _moveit_pose(src, f"{opre}.pose", obj["pose"])
        else:
            base_pos, base_q = (0.0, 0.0, 0.0), _IDENTITY
        for k, (prim, pose) in enumerate(zip(prims, poses)):
            name = oid if len(prims) == 1 else f"{oid}_{k}"
            kind, size = _moveit_primitive(src, f"{opre}.primitives[{k}]", prim)
            pos, q = _moveit_pose(src, f"{opre}.primitive_poses[{k}]", pose)
            off = quat_rotate(base_q, pos)
            world_pos = (base_pos[0] + off[0], base_pos[1] + off[1], base_pos[2] + off[2])
            world_q = _canonical(quat_multiply(base_q, q))
            obstacles.append(Obstacle(name, kind, size, world_pos, world_q))
    names = [o.name for o in obstacles]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise ConfigError(src, pre, f"obstacle name {dup!r} arises twice (an id clashes with "
                                    "<id>_<k> of a multi-primitive object)")
    return Scene(tuple(obstacles), planar=False, source=src)


def _moveit_primitive(src: str, pre: str, prim: Any) -> tuple[str, tuple[float, ...]]:
    if not isinstance(prim, Mapping):
        raise ConfigError(src, pre, "expected a primitive mapping with type and dimensions")
    t = prim.get("type")
    kind = _MOVEIT_TYPES.get(t) if isinstance(t, int) and not isinstance(t, bool) else (
        t.lower() if isinstance(t, str) else None)
    if kind == "cone":
        raise ConfigError(src, f"{pre}.type", "cone primitives are not supported; valid: box, "
                                              "sphere, cylinder")
    if kind not in ("box", "sphere", "cylinder"):
        raise ConfigError(src, f"{pre}.type", f"unknown primitive type {t!r}; valid: box, sphere, "
                                              "cylinder")
    n = {"box": 3, "sphere": 1, "cylinder": 2}[kind]
    dims = _vector(src, f"{pre}.dimensions", prim.get("dimensions"), (n,))
    for k, d in enumerate(dims):
        _positive(src, f"{pre}.dimensions[{k}]", d)
    if kind == "box":
        return BOX, dims
    if kind == "sphere":
        return SPHERE, dims
    height, radius = dims
    return CYLINDER, (radius, height)


def _moveit_pose(src: str, pre: str, pose: Any) -> tuple[tuple[float, float, float], Quat]:
    """A geometry_msgs/Pose: position [x, y, z] or {x, y, z}; orientation [x, y, z, w] or {x, ...}."""
    if not isinstance(pose, Mapping):
        raise ConfigError(src, pre, "expected a pose mapping with position and orientation")
    if pose.get("position") is None:
        raise ConfigError(src, f"{pre}.position", "missing")
    pos = _point(_xyz(src, f"{pre}.position", pose["position"], "xyz"))
    if pose.get("orientation") is None:
        return pos, _IDENTITY
    q = _xyz(src, f"{pre}.orientation", pose["orientation"], "xyzw")
    return pos, _normalised(src, f"{pre}.orientation", q)


def _xyz(src: str, name: str, v: Any, keys: str) -> tuple[float, ...]:
    if isinstance(v, Mapping):
        missing = [k for k in keys if k not in v]
        if missing:
            raise ConfigError(src, f"{name}.{missing[0]}", "missing")
        return tuple(_number(src, f"{name}.{k}", v[k]) for k in keys)
    return _vector(src, name, v, (len(keys),))
