"""Scenes: the obstacles, from our YAML, a MoveIt PlanningScene YAML or a MoveIt ``.scene`` file.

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
import sys
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
import pinocchio as pin

from .errors import ConfigError, OpenMeshWarning
from .fields import positive, read_text, read_yaml, vector
from .meshes import is_closed, load_mesh_file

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
        table, d = self._tables()
        if key in table:
            return table[key]
        given = [d[n] for n in (a, b) if n in d]
        return bool(given) and all(given)

    def _tables(self) -> tuple[dict[tuple[str, str], bool], dict[str, bool]]:
        """The entries and the defaults as dictionaries (built on first use)."""
        t = self.__dict__.get("_t")
        if t is None:
            t = ({(a, b): v for a, b, v in self.entries}, dict(self.defaults))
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
        attached: Objects attached to robot links (MoveIt's
            ``robot_state.attached_collision_objects``); a robot carries them after
            :func:`cspace_ompl.attached.fit_robot`.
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
    with np.errstate(all="ignore"):  # huge inputs overflow to inf: the loaders refuse those
        t = np.asarray(a[0], dtype=np.float64) + qa.toRotationMatrix() @ np.asarray(b[0], float)
    q = qa * _pin_quat(b[1])
    q.normalize()
    return (float(t[0]), float(t[1]), float(t[2])), _from_pin(q)


# ====================================================================== loading
def load_scene(path: str | Path) -> Scene:
    """Read a scene file: our obstacle YAML, a MoveIt ``PlanningScene`` YAML or a ``.scene`` file.

    A file ending in ``.scene`` is MoveIt's scene text export (:mod:`cspace_ompl.scene_text`).
    Otherwise the YAML format is detected from the content. A ``world:`` mapping (or a bare
    top-level ``collision_objects:``) is a MoveIt scene
    (:func:`cspace_ompl.moveit.parse_planning_scene`), e.g. a MotionBenchMaker ``sceneNNNN.yaml``.
    A top-level ``obstacles:`` list is our format (:mod:`cspace_ompl.scene_yaml`), one mapping
    per obstacle with an optional ``name`` (default ``<type><index>``, unique) and a ``type``
    (lengths [m], angles [rad]):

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
        from .scene_text import parse_scene_text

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
        from .scene_yaml import parse_ours

        return parse_ours(doc, source, base)
    if "world" in doc or "collision_objects" in doc:
        from .moveit import parse_planning_scene

        return parse_planning_scene(doc, source, base)
    raise ConfigError(source, "", "not a scene: expected a top-level `obstacles:` list (cspace_ompl "
                                  "scene) or `world: collision_objects:` (MoveIt PlanningScene)")


def mesh_scale(src: str, field: str, raw: Any) -> Vec3:
    """A mesh ``scale``: one positive number for all axes, or three."""
    if isinstance(raw, (list, tuple)):
        scale = vector(src, field, raw, (3,))
        for k, s in enumerate(scale):
            positive(src, f"{field}[{k}]", s)
        return (scale[0], scale[1], scale[2])
    s = positive(src, field, raw)
    return (s, s, s)


def mesh_from_file(src: str, field: str, name: str, path: Path, scale: Vec3, position: Vec3,
                   quat: Quat, group: str = "") -> Obstacle:
    """A mesh obstacle read from a file (loaded now, to tell closed from open: see
    :func:`warn_if_open`)."""
    V, F = load_mesh_file(src, field, path, scale)
    o = Obstacle(name, MESH, scale, position, quat, str(path.resolve()), closed=is_closed(V, F),
                 group=group)
    warn_if_open(src, field, o)
    return o


def finite(src: str, field: str, o: Obstacle) -> Obstacle:
    """``o``, after checking that its numbers stayed finite (a min/max box or a composed pose of
    huge but finite numbers can overflow)."""
    nums = [*o.size, *o.position]
    if o.voxels is not None:
        nums.extend(c for v in o.voxels for c in v)
    if o.vertices is not None:
        nums.extend(c for v in o.vertices for c in v)
    if not all(math.isfinite(c) for c in nums):
        raise ConfigError(src, field, f"obstacle {o.name!r}: its size or pose overflows (numbers "
                                      "too large to combine)")
    return o


def warn_if_open(src: str, field: str, o: Obstacle) -> None:
    """Warn (:class:`~cspace_ompl.errors.OpenMeshWarning`) that an open mesh is a thin shell."""
    if o.closed is False:
        warnings.warn(f"{src}: {field}: mesh {o.name!r} is open (not watertight): it is a thin "
                      "shell, a body inside it or passing through a hole touches nothing",
                      OpenMeshWarning, stacklevel=_caller_level())


def _caller_level() -> int:
    """``stacklevel`` that makes a warning point at the first frame outside cspace_ompl."""
    package = str(Path(__file__).resolve().parent)
    level = 1
    frame: FrameType | None = sys._getframe(1)  # warn_if_open, the caller of warnings.warn
    while frame is not None and frame.f_code.co_filename.startswith(package):
        frame, level = frame.f_back, level + 1
    return level


def point(v: tuple[float, ...]) -> Vec3:
    """A 3-D point from 3 coordinates, or a 2-D one lifted to z = 0."""
    return (v[0], v[1], v[2] if len(v) > 2 else 0.0)
