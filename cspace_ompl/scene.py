"""Scenes: the obstacles, read from our YAML, a MoveIt PlanningScene YAML or a MoveIt ``.scene`` file.

Every obstacle is stored in 3-D (metres, world frame). Planar scenes give 2-D coordinates; they
are lifted to 3-D boxes/cylinders centred on the z = 0 plane with a large z extent
(:data:`PLANAR_HALF_HEIGHT`), so that a 3-D collision library computes exactly the planar distance
for robots moving in that plane. MoveIt input (:mod:`cspace_ompl.moveit`) adds meshes, half-spaces
(MoveIt planes), an occupancy octree, objects attached to robot links and an allowed-collision
matrix.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError
from .fields import (boolean, check_keys, number, positive, read_text, read_yaml, require,
                     sequence, string, unit_quaternion, vector, parse_yaml)
from .meshes import is_closed, load_mesh_file

import pinocchio as pin  # noqa: E402

#: Half-height [m] of the z extent given to obstacles of a 2-D scene. Chosen much larger than any
#: planar workspace here, so the z faces never decide a distance or a penetration depth.
PLANAR_HALF_HEIGHT = 10.0

BOX, SPHERE, CYLINDER, CAPSULE, MESH = "box", "sphere", "cylinder", "capsule", "mesh"
HALFSPACE, OCTREE = "halfspace", "octree"
OBSTACLE_TYPES = (BOX, SPHERE, CYLINDER, CAPSULE, MESH)
#: Every obstacle kind (our YAML offers :data:`OBSTACLE_TYPES`; MoveIt input adds the others).
ALL_KINDS = OBSTACLE_TYPES + (HALFSPACE, OCTREE)

Quat = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]
_IDENTITY: Quat = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class Obstacle:
    """One rigid obstacle.

    Attributes:
        name: Unique name inside the scene.
        kind: One of :data:`ALL_KINDS`.
        size: box: full extents (x, y, z) [m]; sphere: (radius,); cylinder and capsule:
            (radius, length) with the axis along the local z; mesh: scale (sx, sy, sz);
            halfspace: (nx, ny, nz, d), the solid {x : n . x + d <= 0} in the local frame (n a
            unit vector: MoveIt's plane a x + b y + c z + d = 0 with everything on the side its
            normal points away from); octree: (resolution,) [m].
        position: Centre (x, y, z) [m] in the world frame (the local frame's origin).
        quat: Orientation as a unit quaternion (x, y, z, w).
        mesh_file: Absolute path of the mesh file (a mesh read from a file).
        vertices: Vertices [m] of an inline mesh (local frame, scale applied), else None.
        triangles: Vertex indices of an inline mesh's triangles, else None.
        closed: For meshes: True when the mesh is closed and consistently oriented (it bounds a
            solid), False for an open mesh (a thin shell, :mod:`cspace_ompl.meshes`); else None.
        voxels: For octrees: the occupied leaves, (x, y, z, edge) [m] each, centres in the local
            frame; else None.
        group: The MoveIt object id the obstacle belongs to ("" when it is its own ``name``):
            the name an allowed-collision matrix knows it by.
    """

    name: str
    kind: str
    size: tuple[float, ...]
    position: Vec3
    quat: Quat = _IDENTITY
    mesh_file: str | None = None
    vertices: tuple[Vec3, ...] | None = None
    triangles: tuple[tuple[int, int, int], ...] | None = None
    closed: bool | None = None
    voxels: tuple[tuple[float, float, float, float], ...] | None = None
    group: str = ""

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
        return self.kind not in (MESH, OCTREE)

    @property
    def acm_name(self) -> str:
        """The name an allowed-collision matrix uses for this obstacle."""
        return self.group or self.name

    def geometry_key(self) -> tuple:
        """Everything that defines the obstacle's geometry besides a mesh file's bytes."""
        key: tuple = (self.name, self.kind, self.size, self.position, self.quat)
        if self.vertices is not None:
            key += (self.vertices, self.triangles)
        if self.voxels is not None:
            key += (self.voxels,)
        return key


@dataclass(frozen=True)
class AttachedObject:
    """A MoveIt attached collision object: shapes rigidly fixed to a robot link.

    Attributes:
        id: The object's id (the name its geometries and an allowed-collision matrix use).
        link: The robot link (URDF link / Pinocchio frame) it hangs from.
        touch_links: Links allowed to touch it (exempt from self-collision with it, as is
            ``link`` itself).
        shapes: Its shapes as obstacles whose ``position`` / ``quat`` are relative to the link.
        field: Where it was given (``robot_state.attached_collision_objects[0]``), for errors.
    """

    id: str
    link: str
    touch_links: tuple[str, ...]
    shapes: tuple[Obstacle, ...]
    field: str = ""


@dataclass(frozen=True)
class AllowedCollisions:
    """A MoveIt allowed-collision matrix.

    Attributes:
        entries: (a, b, allowed) with a < b, one per pair the matrix names.
        defaults: (name, allowed) of its default entries.
    """

    entries: tuple[tuple[str, str, bool], ...] = ()
    defaults: tuple[tuple[str, bool], ...] = ()

    def allows(self, a: str, b: str) -> bool:
        """True when collisions between the bodies named a and b are allowed (MoveIt's rule: an
        entry for the pair decides; else the default entries, both needed when both exist)."""
        key = (a, b) if a < b else (b, a)
        table = self._table()
        if key in table:
            return table[key]
        d = dict(self.defaults)
        given = [d[n] for n in (a, b) if n in d]
        return bool(given) and all(given)

    def _table(self) -> dict[tuple[str, str], bool]:
        t = self.__dict__.get("_t")
        if t is None:
            t = {(a, b): v for a, b, v in self.entries}
            object.__setattr__(self, "_t", t)
        return t

    def key_for(self, names: set[str]) -> tuple:
        """The part of the matrix that concerns the bodies in ``names`` (for a content hash)."""
        return (tuple(e for e in self.entries if e[0] in names or e[1] in names),
                self.defaults)


@dataclass(frozen=True)
class Scene:
    """A set of obstacles, and what a MoveIt scene adds for the robot.

    Attributes:
        obstacles: The obstacles, in file order.
        planar: True when the file gave 2-D coordinates.
        source: The file it was read from ("" when built in code).
        attached: Objects attached to robot links (MoveIt ``robot_state.attached_collision_objects``);
            a robot carries them after :func:`cspace_ompl.attached.fit_robot`.
        acm: The allowed-collision matrix, or None.
    """

    obstacles: tuple[Obstacle, ...]
    planar: bool = False
    source: str = ""
    attached: tuple[AttachedObject, ...] = ()
    acm: AllowedCollisions | None = None

    def content_hash(self) -> str:
        """Hash of the obstacle geometry (hex, 16 chars); the same scene always hashes the same.

        Attached objects and the allowed-collision matrix's entries that name an obstacle or an
        attached object enter the hash only when present, so scenes without them hash as they
        always did; matrix entries between two robot links change the robot's self-collision
        pairs instead, which the robot's own hash covers.
        """
        h = hashlib.sha256()
        for o in self.obstacles:
            _hash_obstacle(h, o)
        if self.attached:
            h.update(b"attached")
            for a in self.attached:
                h.update(repr((a.id, a.link, a.touch_links)).encode())
                for o in a.shapes:
                    _hash_obstacle(h, o)
        if self.acm is not None:
            names = {o.acm_name for o in self.obstacles} | {a.id for a in self.attached}
            key = self.acm.key_for(names)
            if key[0] or key[1]:
                h.update(repr(("acm",) + key).encode())
        return h.hexdigest()[:16]


def _hash_obstacle(h: Any, o: Obstacle) -> None:
    h.update(repr(o.geometry_key()).encode())
    if o.mesh_file:
        with open(o.mesh_file, "rb") as f:
            h.update(hashlib.sha256(f.read()).digest())


# ====================================================================== rotations (Pinocchio)
def _pin_quat(q: Quat) -> Any:
    return pin.Quaternion(float(q[3]), float(q[0]), float(q[1]), float(q[2]))


def _from_pin(q: Any) -> Quat:
    x, y, z, w = (float(c) for c in q.coeffs())
    return canonical((x, y, z, w))


def quat_from_rpy(roll: float, pitch: float, yaw: float) -> Quat:
    """Unit quaternion (x, y, z, w) of the URDF rotation R = Rz(yaw) Ry(pitch) Rx(roll).

    Args:
        roll: Rotation about the fixed x axis [rad], applied first.
        pitch: Rotation about the fixed y axis [rad], applied second.
        yaw: Rotation about the fixed z axis [rad], applied last.
    """
    q = pin.Quaternion(pin.rpy.rpyToMatrix(float(roll), float(pitch), float(yaw)))
    q.normalize()
    return _from_pin(q)


def quat_multiply(a: Quat, b: Quat) -> Quat:
    """Hamilton product a * b of quaternions (x, y, z, w): the rotation b first, then a."""
    x, y, z, w = (float(c) for c in (_pin_quat(a) * _pin_quat(b)).coeffs())
    return (x, y, z, w)


def quat_rotate(q: Quat, v: tuple[float, float, float]) -> Vec3:
    """The vector v rotated by the unit quaternion q (x, y, z, w)."""
    x, y, z = (float(c) for c in _pin_quat(q).toRotationMatrix() @ np.asarray(v, dtype=np.float64))
    return (x, y, z)


def canonical(q: Quat) -> Quat:
    """The same rotation with w >= 0 and no negative zeros, so equal rotations hash equally."""
    if q[3] < 0:
        q = (-q[0], -q[1], -q[2], -q[3])
    return (q[0] + 0.0, q[1] + 0.0, q[2] + 0.0, q[3] + 0.0)


Pose = tuple[Vec3, Quat]
IDENTITY_POSE: Pose = ((0.0, 0.0, 0.0), _IDENTITY)


def compose(a: Pose, b: Pose) -> Pose:
    """The pose a * b (b expressed in a's frame, returned in a's parent frame), as MoveIt
    composes an object's ``pose`` with its shapes' poses."""
    qa = _pin_quat(a[1])
    t = np.asarray(a[0], dtype=np.float64) + qa.toRotationMatrix() @ np.asarray(b[0], np.float64)
    q = qa * _pin_quat(b[1])
    q.normalize()
    return (float(t[0]), float(t[1]), float(t[2])), _from_pin(q)


# ====================================================================== loading
def load_scene(path: str | Path) -> Scene:
    """Read a scene file: our obstacle YAML, a MoveIt ``PlanningScene`` YAML or a ``.scene`` file.

    A file ending in ``.scene`` is MoveIt's scene text export (:func:`cspace_ompl.moveit.parse_scene_text`).
    Otherwise the YAML format is detected from the content. A ``world:`` mapping (or a bare
    top-level ``collision_objects:``) is a MoveIt scene (:func:`cspace_ompl.moveit.parse_planning_scene`),
    e.g. a MotionBenchMaker ``sceneNNNN.yaml``. A top-level ``obstacles:`` list is our format,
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
        ConfigError: The file is missing, not UTF-8 text, not YAML, in neither format, or a field
            is invalid; the message names the file and the field (``obstacles[2].size``).
    """
    p = Path(path)
    if p.suffix == ".scene":
        from .moveit import parse_scene_text

        return parse_scene_text(read_text(p), source=str(p), base_dir=p.parent)
    doc = read_yaml(p)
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
        from .moveit import parse_planning_scene

        return parse_planning_scene(doc, source, base)
    raise ConfigError(source, "", "not a scene: expected a top-level `obstacles:` list (cspace_ompl "
                                  "scene) or `world: collision_objects:` (MoveIt PlanningScene)")


def mesh_from_file(src: str, field: str, name: str, path: Path, scale: Vec3, position: Vec3,
                   quat: Quat, group: str = "") -> Obstacle:
    """A mesh obstacle read from a file (loaded now, to tell closed from open: see
    :func:`warn_if_open`)."""
    V, F = load_mesh_file(src, field, path, scale)
    o = Obstacle(name, MESH, scale, position, quat, str(path.resolve()), closed=is_closed(V, F),
                 group=group)
    warn_if_open(src, field, o)
    return o


def warn_if_open(src: str, field: str, o: Obstacle) -> None:
    """Warn (:class:`~cspace_ompl.errors.OpenMeshWarning`) that an open mesh is a thin shell."""
    if o.closed is False:
        import warnings

        from .errors import OpenMeshWarning

        warnings.warn(f"{src}: {field}: mesh {o.name!r} is open (not watertight): it is a thin "
                      "shell, a body inside it or passing through a hole touches nothing",
                      OpenMeshWarning, stacklevel=4)


# ---------------------------------------------------------------------- field readers
def point(v: tuple[float, ...]) -> Vec3:
    """A 3-D point from 3 coordinates, or a 2-D one lifted to z = 0."""
    return (v[0], v[1], v[2] if len(v) > 2 else 0.0)


def _require(src: str, item: Mapping[str, Any], pre: str, key: str, kind: str, needs: str) -> Any:
    return require(src, item, pre, key, f"a {kind} needs {needs}")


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
    extra = [k for k in doc if k not in ("obstacles", "planar")]
    if extra:
        raise ConfigError(src, str(extra[0]), "unknown top-level field; valid: obstacles, planar")
    items = doc.get("obstacles")
    if items is None:
        items = []
    if not isinstance(items, list):
        raise ConfigError(src, "obstacles", "expected a list of obstacles")
    declared = doc.get("planar")
    if declared is not None:
        boolean(src, "planar", declared)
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
    dim = len(vector(src, f"{pre}.{dim_field}", raw, (2, 3)))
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
    position = point(vector(src, f"{pre}.position", item["position"], (dim,)))
    if kind == SPHERE or (kind == CYLINDER and dim == 2):
        radius = positive(src, f"{pre}.radius", _require(src, item, pre, "radius", kind,
                                                          "radius and position"))
        if dim == 2:  # a disk: a z-axis cylinder through the whole planar slab
            return (Obstacle(name, CYLINDER, (radius, 2 * PLANAR_HALF_HEIGHT), position),
                    dim, dim_field)
        return Obstacle(name, SPHERE, (radius,), position), dim, dim_field
    quat = _orientation(src, pre, item, dim)
    if kind in (CYLINDER, CAPSULE):
        needs = "radius, length and position"
        radius = positive(src, f"{pre}.radius", _require(src, item, pre, "radius", kind, needs))
        length = positive(src, f"{pre}.length", _require(src, item, pre, "length", kind, needs))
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
        scale = vector(src, f"{pre}.scale", scale_raw, (3,))
        for k, s in enumerate(scale):
            positive(src, f"{pre}.scale[{k}]", s)
    else:
        s = positive(src, f"{pre}.scale", scale_raw)
        scale = (s, s, s)
    return (mesh_from_file(src, f"{pre}.file", name, mesh_path, scale, position, quat),
            dim, dim_field)


def _parse_box(src: str, pre: str, name: str, item: Mapping[str, Any], dim: int) -> Obstacle:
    corners = "min" in item or "max" in item
    if corners:
        for key in ("size", "position", "rpy", "quat", "yaw"):
            if key in item:
                raise ConfigError(src, f"{pre}.{key}", "a box given by min/max is axis-aligned; give "
                                                       "either min and max, or size and position "
                                                       "(with an optional orientation)")
        needs = "min and max, or size and position"
        lo = vector(src, f"{pre}.min", _require(src, item, pre, "min", BOX, needs), (dim,))
        hi = vector(src, f"{pre}.max", _require(src, item, pre, "max", BOX, needs), (dim,))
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
        size = vector(src, f"{pre}.size", raw, (dim,))
        for k, s in enumerate(size):
            positive(src, f"{pre}.size[{k}]", s)
        centre = vector(src, f"{pre}.position", item["position"], (dim,))
        quat = _orientation(src, pre, item, dim)
    if dim == 2:
        size = (*size, 2 * PLANAR_HALF_HEIGHT)
    return Obstacle(name, BOX, size, point(centre), quat)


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
        return quat_from_rpy(0.0, 0.0, number(src, f"{pre}.yaw", item["yaw"]))
    if key == "rpy":
        r, p, y = vector(src, f"{pre}.rpy", item["rpy"], (3,))
        if dim == 2 and (r != 0.0 or p != 0.0):
            raise ConfigError(src, f"{pre}.rpy", "a planar scene allows rotation about z only "
                                                 "(roll and pitch must be 0; or give yaw)")
        return quat_from_rpy(r, p, y)
    return unit_quaternion(src, f"{pre}.quat", vector(src, f"{pre}.quat", item["quat"], (4,)))
