"""MoveIt scenes as they come: ``PlanningScene`` messages in YAML.

``PlanningScene`` (YAML, e.g. a MotionBenchMaker ``sceneNNNN.yaml``, or a bare
``PlanningSceneWorld`` with top-level ``collision_objects``):

* ``world.collision_objects``: each object's ``primitives`` / ``primitive_poses`` (box
  ``[x, y, z]`` full extents, sphere ``[radius]``, cylinder ``[height, radius]`` along the local z;
  cones are refused), ``meshes`` / ``mesh_poses`` (``shape_msgs/Mesh``: inline ``vertices``
  ``[{x, y, z}]`` and ``triangles`` ``[{vertex_indices: [a, b, c]}]``, or a mesh file as
  ``{file: path, scale: s}``, relative to the scene file) and ``planes`` / ``plane_poses``
  (``coef: [a, b, c, d]``). A shape's world pose is the object's ``pose`` composed with the shape's
  pose (``pose * shape_pose``, as MoveIt does; messages without ``pose`` give shape poses directly).
  Shapes are named ``<id>`` (one shape) or ``<id>_<k>`` (k over primitives, then meshes, then
  planes). ``operation``: ``ADD`` (0, the default), ``REMOVE`` (1; of an object added earlier in
  the list), ``APPEND`` (2; adds shapes to an earlier object, or adds a new one) and ``MOVE`` (3;
  gives an earlier object a new ``pose``). Each object's ``header.frame_id`` is taken to be the
  world frame (the robot base), as in MotionBenchMaker.
* Planes become half-spaces: the plane ``a x + b y + c z + d = 0`` is the boundary, the solid is
  ``a x + b y + c z + d <= 0`` (behind the normal), so ``coef: [0, 0, 1, 0]`` is a floor at z = 0
  with everything below it occupied. MoveIt's FCL plugin makes a zero-thickness ``fcl::Plane``
  instead; a solid half-space is the conservative reading (a configuration free here is free of
  the plane, and a robot cannot sit unnoticed behind a wall), and coal and python-fcl both have
  convex half-spaces with exact distances.
* ``world.octomap`` (``octomap_msgs/OctomapWithPose``): the occupied leaves of the octree (binary
  or full data, :mod:`cspace_ompl.octomap`) are one obstacle named ``<octomap>`` (MoveIt's name
  for it, so an allowed-collision matrix entry for ``<octomap>`` applies), placed at ``origin``.
  An octomap with empty data is no obstacle, as in MoveIt.
* ``robot_state.attached_collision_objects``: objects attached to a robot link, with poses in the
  link's frame (``header.frame_id`` empty or the link); they move with the robot and collide with
  the world; the link and the ``touch_links`` may touch them (:mod:`cspace_ompl.attached`).
* ``allowed_collision_matrix``: ``entry_names``, ``entry_values`` (rows of booleans, or
  ``{enabled: [...]}``; the matrix must be symmetric), ``default_entry_names`` /
  ``default_entry_values``. Pairs it allows are not checked.
* ``link_padding`` / ``link_scale`` other than 0 / 1 are refused (they would change the robot's
  geometry); ``fixed_frame_transforms``, ``object_colors``, ``name``, ``robot_model_name`` and the
  robot state's joint values are not used.

MoveIt's ``.scene`` text files are read by :mod:`cspace_ompl.scene_text`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np

from .errors import ConfigError
from .fields import (
    boolean,
    check_keys,
    integer,
    mapping,
    name_list,
    number,
    positive,
    sequence,
    string,
    unit_quaternion,
    vector,
)
from .meshes import check_mesh, is_closed
from .octomap import decode
from .scene import (
    BOX,
    CYLINDER,
    HALFSPACE,
    IDENTITY_POSE,
    MESH,
    OCTREE,
    SPHERE,
    AllowedCollisions,
    AttachedObject,
    Obstacle,
    Pose,
    Scene,
    Vec3,
    canonical,
    compose,
    finite,
    mesh_from_file,
    mesh_scale,
    point,
    warn_if_open,
)

#: MoveIt ``shape_msgs/SolidPrimitive`` type constants.
_MOVEIT_TYPES = {1: "box", 2: "sphere", 3: "cylinder", 4: "cone"}
#: ``moveit_msgs/CollisionObject`` operations.
ADD, REMOVE, APPEND, MOVE = 0, 1, 2, 3
_OPERATIONS = {"ADD": ADD, "REMOVE": REMOVE, "APPEND": APPEND, "MOVE": MOVE}
#: MoveIt's name of the octomap obstacle.
OCTOMAP_NAME = "<octomap>"

_SCENE_FIELDS = ("name", "robot_model_name", "fixed_frame_transforms", "robot_state",
                 "allowed_collision_matrix", "link_padding", "link_scale", "object_colors",
                 "world", "is_diff")
_OBJECT_FIELDS = ("header", "pose", "id", "type", "primitives", "primitive_poses", "meshes",
                  "mesh_poses", "planes", "plane_poses", "subframe_names", "subframe_poses",
                  "operation")


@dataclass
class ShapeRecord:
    """One shape of an object, before naming: kind, size, pose in the object frame, extras."""

    kind: str
    size: tuple[float, ...]
    pose: Pose
    where: str
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass
class ObjectRecord:
    id: str
    pose: Pose | None
    shapes: list[ShapeRecord]
    field: str


# ====================================================================== PlanningScene YAML
def parse_planning_scene(doc: Mapping[str, Any], src: str, base: Path) -> Scene:
    """A MoveIt ``PlanningScene`` (or ``PlanningSceneWorld``) mapping -> :class:`Scene`."""
    if "world" in doc:
        check_keys(src, "", doc, _SCENE_FIELDS)
        world = doc["world"] if doc["world"] is not None else {}
        mapping(src, "world", world, "a mapping with collision_objects and octomap")
        check_keys(src, "world", world, ("collision_objects", "octomap"))
        pre = "world"
    else:
        check_keys(src, "", doc, ("collision_objects", "octomap"))
        world, pre = doc, ""
    diff = doc.get("is_diff")
    diff = False if diff is None else boolean(src, "is_diff", diff)
    _refuse_padding(src, doc)
    opre = f"{pre}.collision_objects" if pre else "collision_objects"
    objects = world.get("collision_objects") or []
    sequence(src, opre, objects, "a list of collision objects")
    live: dict[str, ObjectRecord] = {}
    for i, obj in enumerate(objects):
        _apply(src, f"{opre}[{i}]", obj, live, base, diff)
    obstacles: list[Obstacle] = []
    for o in live.values():
        obstacles.extend(object_obstacles(src, o))
    if world.get("octomap") is not None:
        octo = _octomap(src, f"{pre}.octomap" if pre else "octomap", world["octomap"])
        if octo is not None:
            obstacles.append(octo)
    names = [o.name for o in obstacles]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise ConfigError(src, opre, f"obstacle name {dup!r} arises twice (an id clashes with "
                                     "<id>_<k> of a multi-shape object)")
    attached = _attached(src, doc.get("robot_state"), base)
    acm = None
    if doc.get("allowed_collision_matrix") is not None:
        acm = _acm(src, "allowed_collision_matrix", doc["allowed_collision_matrix"])
    return Scene(tuple(obstacles), planar=False, source=src, attached=attached, acm=acm)


def _refuse_padding(src: str, doc: Mapping[str, Any]) -> None:
    for key, neutral, what in (("link_padding", 0.0, "padding"), ("link_scale", 1.0, "scale")):
        items = doc.get(key) or []
        sequence(src, key, items, f"a list of {{link_name, {what}}}")
        for k, item in enumerate(items):
            mapping(src, f"{key}[{k}]", item, f"a mapping {{link_name, {what}}}")
            v = number(src, f"{key}[{k}].{what}", item.get(what, neutral))
            if v != neutral:
                raise ConfigError(src, f"{key}[{k}].{what}", f"link {what} {v:g} is not supported "
                                  f"(it changes the robot's geometry); only {neutral:g}")


def _operation(src: str, pre: str, obj: Mapping[str, Any]) -> int:
    op = obj.get("operation", ADD)
    if isinstance(op, str) and op.upper() in _OPERATIONS:
        return _OPERATIONS[op.upper()]
    if isinstance(op, int) and not isinstance(op, bool) and op in _OPERATIONS.values():
        return op
    raise ConfigError(src, f"{pre}.operation", f"unknown operation {op!r}; valid: ADD (0), "
                                               "REMOVE (1), APPEND (2), MOVE (3)")


def _apply(src: str, pre: str, obj: Any, live: dict[str, ObjectRecord], base: Path,
           diff: bool) -> None:
    """Apply one CollisionObject message to the objects seen so far (in file order)."""
    mapping(src, pre, obj, "a collision object mapping")
    check_keys(src, pre, obj, _OBJECT_FIELDS)
    oid = string(src, f"{pre}.id", obj.get("id"))
    op = _operation(src, pre, obj)
    absent = ("" if not diff else " (a diff scene's objects must be in the same file: the scene "
              "it applies to is not known here)")
    if op == REMOVE:
        if oid not in live:
            raise ConfigError(src, f"{pre}.id", f"REMOVE of {oid!r}, which no earlier object "
                                                f"added{absent}")
        del live[oid]
        return
    if op == MOVE:
        if oid not in live:
            raise ConfigError(src, f"{pre}.id", f"MOVE of {oid!r}, which no earlier object "
                                                f"added{absent}")
        if obj.get("pose") is None:
            raise ConfigError(src, f"{pre}.pose", "missing: MOVE gives the object a new pose")
        live[oid].pose = pose_field(src, f"{pre}.pose", obj["pose"])
        return
    pose = None if obj.get("pose") is None else pose_field(src, f"{pre}.pose", obj["pose"])
    shapes = object_shapes(src, pre, obj, base, planes=True)
    if op == ADD:
        if oid in live:
            raise ConfigError(src, f"{pre}.id", f"duplicate id {oid!r} (also {live[oid].field}); "
                                                "use operation APPEND or MOVE to change it")
        live[oid] = ObjectRecord(oid, pose, shapes, pre)
    elif oid in live:  # APPEND to an existing object: shapes relative to its pose
        live[oid].shapes.extend(shapes)
    else:
        live[oid] = ObjectRecord(oid, pose, shapes, pre)


def object_shapes(src: str, pre: str, obj: Mapping[str, Any], base: Path, *,
                  planes: bool) -> list[ShapeRecord]:
    """The primitives, meshes and (if allowed) planes of a CollisionObject, poses unresolved."""
    out: list[ShapeRecord] = []
    for key, pkey, reader in (("primitives", "primitive_poses", _primitive),
                              ("meshes", "mesh_poses", _mesh),
                              ("planes", "plane_poses", _plane)):
        items = obj.get(key) or []
        poses = obj.get(pkey) or []
        sequence(src, f"{pre}.{key}", items)
        sequence(src, f"{pre}.{pkey}", poses)
        if items and not planes and key == "planes":
            raise ConfigError(src, f"{pre}.planes", "an attached object cannot hold planes "
                                                    "(a half-space cannot move with a link)")
        if len(poses) != len(items):
            raise ConfigError(src, f"{pre}.{pkey}", f"expected one pose per {key[:-1]} "
                                                    f"({len(items)}), got {len(poses)}")
        for k, (item, pose) in enumerate(zip(items, poses)):
            where = f"{pre}.{key}[{k}]"
            kind, size, extra = reader(src, where, item, base)
            shape_pose = pose_field(src, f"{pre}.{pkey}[{k}]", pose)
            out.append(ShapeRecord(kind, size, shape_pose, where, extra))
    return out


def object_obstacles(src: str, o: ObjectRecord) -> list[Obstacle]:
    """An object's shapes as world obstacles (poses composed, names given)."""
    out = []
    for k, sh in enumerate(o.shapes):
        name = o.id if len(o.shapes) == 1 else f"{o.id}_{k}"
        if o.pose is None:
            # No object pose: the shape pose is the world pose. (+0.0 turns -0.0 into 0.0, the
            # normal form that scenes have always hashed with.)
            pos = tuple(c + 0.0 for c in sh.pose[0])
            q = canonical(sh.pose[1])
        else:
            pos, q = compose(o.pose, sh.pose)
        out.append(_make(src, sh, name, pos, q, o.id))
    return out


def _make(src: str, sh: ShapeRecord, name: str, pos, q, group: str) -> Obstacle:
    if sh.kind == MESH and "file" in sh.extra:
        scale = cast("Vec3", sh.size)  # _mesh reads the scale as three numbers
        return finite(src, sh.where, mesh_from_file(src, sh.where, name, sh.extra["file"],
                                                    scale, pos, q, group))
    o = finite(src, sh.where, Obstacle(name, sh.kind, sh.size, pos, q, group=group, **sh.extra))
    warn_if_open(src, sh.where, o)
    return o


# ---------------------------------------------------------------------- shapes
def _primitive(src: str, pre: str, prim: Any, base: Path) -> tuple[str, tuple[float, ...], dict]:
    mapping(src, pre, prim, "a primitive mapping with type and dimensions")
    check_keys(src, pre, prim, ("type", "dimensions"))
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
    dims = vector(src, f"{pre}.dimensions", prim.get("dimensions"), (n,))
    for k, d in enumerate(dims):
        positive(src, f"{pre}.dimensions[{k}]", d)
    if kind == "box":
        return BOX, dims, {}
    if kind == "sphere":
        return SPHERE, dims, {}
    height, radius = dims
    return CYLINDER, (radius, height), {}


def _mesh(src: str, pre: str, mesh: Any, base: Path) -> tuple[str, tuple[float, ...], dict]:
    mapping(src, pre, mesh, "a mesh mapping (vertices and triangles, or file)")
    if "file" in mesh:
        check_keys(src, pre, mesh, ("file", "scale"))
        path = resolve_resource(src, f"{pre}.file", mesh["file"], base)
        return MESH, mesh_scale(src, f"{pre}.scale", mesh.get("scale", 1.0)), {"file": path}
    check_keys(src, pre, mesh, ("vertices", "triangles"))
    verts = sequence(src, f"{pre}.vertices", mesh.get("vertices"), "a list of vertices {x, y, z}")
    tris = sequence(src, f"{pre}.triangles", mesh.get("triangles"),
                    "a list of triangles {vertex_indices: [a, b, c]}")
    V = np.array([xyz(src, f"{pre}.vertices[{k}]", v, "xyz") for k, v in enumerate(verts)],
                 dtype=np.float64).reshape(-1, 3)
    F = np.array([_triangle(src, f"{pre}.triangles[{k}]", t) for k, t in enumerate(tris)],
                 dtype=np.int64).reshape(-1, 3)
    check_mesh(src, pre, V, F)
    extra = {"vertices": tuple(tuple(float(c) for c in v) for v in V),
             "triangles": tuple(tuple(int(i) for i in t) for t in F),
             "closed": is_closed(V, F)}
    return MESH, (1.0, 1.0, 1.0), extra


def _triangle(src: str, pre: str, t: Any) -> tuple[int, int, int]:
    if isinstance(t, Mapping):
        check_keys(src, pre, t, ("vertex_indices",))
        t = t.get("vertex_indices")
        pre = f"{pre}.vertex_indices"
    items = sequence(src, pre, t, "three vertex indices")
    if len(items) != 3:
        raise ConfigError(src, pre, f"expected 3 vertex indices, got {len(items)}")
    a, b, c = (integer(src, f"{pre}[{k}]", v, lo=0) for k, v in enumerate(items))
    return a, b, c


def _plane(src: str, pre: str, plane: Any, base: Path) -> tuple[str, tuple[float, ...], dict]:
    mapping(src, pre, plane, "a plane mapping {coef: [a, b, c, d]}")
    check_keys(src, pre, plane, ("coef",))
    return plane_shape(src, f"{pre}.coef", plane.get("coef"))


def plane_shape(src: str, pre: str, coef: Any) -> tuple[str, tuple[float, ...], dict]:
    """The half-space of plane coefficients a, b, c, d (module docstring), normal made unit."""
    a, b, c, d = vector(src, pre, coef, (4,))
    n = float(np.linalg.norm([a, b, c]))
    if not (np.isfinite(n) and n > 1e-12):
        raise ConfigError(src, pre, f"the normal (a, b, c) = ({a:g}, {b:g}, {c:g}) must be "
                                    "non-zero and finite")
    return HALFSPACE, (a / n, b / n, c / n, d / n), {}


def resolve_resource(src: str, pre: str, v: Any, base: Path) -> Path:
    """A mesh file given as a path (relative to the scene file), ``file://`` or ``package://``
    URI (``package://pkg/rest`` is looked up as ``<folder>/pkg/rest`` in the scene file's folder
    and its parents)."""
    text = string(src, pre, v)
    if text.startswith("file://"):
        candidates = [Path(text[len("file://"):])]
    elif text.startswith("package://"):
        rest = text[len("package://"):]
        candidates = [d / rest for d in (base.resolve(), *base.resolve().parents)]
    else:
        p = Path(text)
        candidates = [p if p.is_absolute() else base / p]
    for c in candidates:
        if c.is_file():
            return c
    raise ConfigError(src, pre, f"mesh file not found: {candidates[0]}")


# ---------------------------------------------------------------------- poses
def pose_field(src: str, pre: str, pose: Any) -> Pose:
    """A geometry_msgs/Pose: position [x, y, z] or {x, y, z}; orientation [x, y, z, w] or
    {x, ...} (normalised; identity when absent)."""
    mapping(src, pre, pose, "a pose mapping with position and orientation")
    check_keys(src, pre, pose, ("position", "orientation"))
    if pose.get("position") is None:
        raise ConfigError(src, f"{pre}.position", "missing")
    pos = point(xyz(src, f"{pre}.position", pose["position"], "xyz"))
    if pose.get("orientation") is None:
        return pos, IDENTITY_POSE[1]
    q = xyz(src, f"{pre}.orientation", pose["orientation"], "xyzw")
    return pos, unit_quaternion(src, f"{pre}.orientation", q)


def xyz(src: str, name: str, v: Any, keys: str) -> tuple[float, ...]:
    """Numbers named by the letters of ``keys``, from a mapping {x: .., y: ..} or a list."""
    if isinstance(v, Mapping):
        check_keys(src, name, v, tuple(keys))
        missing = [k for k in keys if k not in v]
        if missing:
            raise ConfigError(src, f"{name}.{missing[0]}", "missing")
        return tuple(number(src, f"{name}.{k}", v[k]) for k in keys)
    return vector(src, name, v, (len(keys),))


# ---------------------------------------------------------------------- octomap
def _octomap(src: str, pre: str, msg: Any) -> Obstacle | None:
    """``octomap_msgs/OctomapWithPose`` -> one octree obstacle (None for empty data)."""
    mapping(src, pre, msg, "an OctomapWithPose mapping {header, origin, octomap}")
    check_keys(src, pre, msg, ("header", "origin", "octomap"))
    om = msg.get("octomap")
    if om is None:
        return None
    mpre = f"{pre}.octomap"
    mapping(src, mpre, om, "an Octomap mapping {binary, id, resolution, data}")
    check_keys(src, mpre, om, ("header", "binary", "id", "resolution", "data"))
    data = _octomap_bytes(src, f"{mpre}.data", om.get("data"))
    if not data:
        return None
    binary = boolean(src, f"{mpre}.binary", om.get("binary", True))
    tree_id = string(src, f"{mpre}.id", om.get("id", "OcTree"))
    res = positive(src, f"{mpre}.resolution", om.get("resolution"))
    voxels = decode(src, f"{mpre}.data", data, res, binary=binary, tree_id=tree_id)
    if not len(voxels):
        return None
    pos, q = (IDENTITY_POSE if msg.get("origin") is None
              else pose_field(src, f"{pre}.origin", msg["origin"]))
    return finite(src, pre, Obstacle(OCTOMAP_NAME, OCTREE, (res,), pos, q,
                                     voxels=tuple((float(x), float(y), float(z), float(e))
                                                  for x, y, z, e in voxels)))


def _octomap_bytes(src: str, pre: str, data: Any) -> bytes:
    if data is None:
        return b""
    if isinstance(data, (bytes, bytearray)):
        return bytes(data)
    items = sequence(src, pre, data, "a list of bytes (int8 or uint8 values)")
    out = bytearray(len(items))
    for k, v in enumerate(items):
        if isinstance(v, bool) or not isinstance(v, int) or not -128 <= v <= 255:
            raise ConfigError(src, f"{pre}[{k}]", f"expected a byte (-128..255), got {v!r}")
        out[k] = v & 0xFF
    return bytes(out)


# ---------------------------------------------------------------------- attached objects
def _attached(src: str, state: Any, base: Path) -> tuple[AttachedObject, ...]:
    if state is None:
        return ()
    mapping(src, "robot_state", state, "a RobotState mapping")
    check_keys(src, "robot_state", state, ("joint_state", "multi_dof_joint_state",
                                           "attached_collision_objects", "is_diff"))
    items = state.get("attached_collision_objects") or []
    sequence(src, "robot_state.attached_collision_objects", items)
    out: list[AttachedObject] = []
    for i, item in enumerate(items):
        pre = f"robot_state.attached_collision_objects[{i}]"
        mapping(src, pre, item, "an AttachedCollisionObject mapping {link_name, object, ...}")
        check_keys(src, pre, item, ("link_name", "object", "touch_links", "detach_posture",
                                    "weight"))
        link = string(src, f"{pre}.link_name", item.get("link_name"))
        touch = name_list(src, f"{pre}.touch_links", item.get("touch_links") or [])
        opre = f"{pre}.object"
        obj = mapping(src, opre, item.get("object"), "a collision object mapping")
        check_keys(src, opre, obj, _OBJECT_FIELDS)
        oid = string(src, f"{opre}.id", obj.get("id"))
        if _operation(src, opre, obj) != ADD:
            raise ConfigError(src, f"{opre}.operation", "attached objects must be ADD (a scene "
                                                        "file describes the attached state)")
        header = mapping(src, f"{opre}.header", obj.get("header") or {}, "a Header mapping")
        frame = string(src, f"{opre}.header.frame_id", header.get("frame_id", ""),
                       allow_empty=True)
        if frame not in ("", link):
            raise ConfigError(src, f"{opre}.header.frame_id", f"poses of an object attached to "
                              f"{link!r} must be given in that link's frame, got {frame!r}")
        if any(a.id == oid for a in out):
            raise ConfigError(src, f"{opre}.id", f"duplicate attached object id {oid!r}")
        pose = None if obj.get("pose") is None else pose_field(src, f"{opre}.pose", obj["pose"])
        record = ObjectRecord(oid, pose, object_shapes(src, opre, obj, base, planes=False), opre)
        shapes = tuple(object_obstacles(src, record))
        out.append(AttachedObject(oid, link, touch, shapes, pre))
    return tuple(out)


# ---------------------------------------------------------------------- allowed collisions
def _acm(src: str, pre: str, m: Any) -> AllowedCollisions:
    mapping(src, pre, m, "an AllowedCollisionMatrix mapping")
    check_keys(src, pre, m, ("entry_names", "entry_values", "default_entry_names",
                             "default_entry_values"))
    names = name_list(src, f"{pre}.entry_names", m.get("entry_names") or [])
    rows = sequence(src, f"{pre}.entry_values", m.get("entry_values") or [])
    if len(rows) != len(names):
        raise ConfigError(src, f"{pre}.entry_values", f"expected {len(names)} rows (one per "
                                                      f"entry name), got {len(rows)}")
    matrix = []
    for i, row in enumerate(rows):
        rpre = f"{pre}.entry_values[{i}]"
        if isinstance(row, Mapping):
            check_keys(src, rpre, row, ("enabled",))
            row, rpre = row.get("enabled"), f"{rpre}.enabled"
        sequence(src, rpre, row, f"a list of {len(names)} booleans")
        if len(row) != len(names):
            raise ConfigError(src, rpre, f"expected {len(names)} booleans, got {len(row)}")
        matrix.append([boolean(src, f"{rpre}[{j}]", v) for j, v in enumerate(row)])
    entries = []
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            if matrix[i][j] != matrix[j][i]:
                raise ConfigError(src, f"{pre}.entry_values[{i}]", f"the matrix is not symmetric: "
                                  f"[{i}][{j}] is {matrix[i][j]} but [{j}][{i}] is {matrix[j][i]}")
            a, b = sorted((names[i], names[j]))
            entries.append((a, b, matrix[i][j]))
    dnames = name_list(src, f"{pre}.default_entry_names", m.get("default_entry_names") or [])
    dvals = sequence(src, f"{pre}.default_entry_values", m.get("default_entry_values") or [])
    if len(dvals) != len(dnames):
        raise ConfigError(src, f"{pre}.default_entry_values", f"expected {len(dnames)} booleans "
                                                              f"(one per default entry name)")
    defaults = tuple((n, boolean(src, f"{pre}.default_entry_values[{k}]", v))
                     for k, (n, v) in enumerate(zip(dnames, dvals)))
    return AllowedCollisions(tuple(sorted(entries)), tuple(sorted(defaults)))
