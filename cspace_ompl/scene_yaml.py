"""Our scene YAML format: a top-level ``obstacles:`` list (field reference in
:func:`cspace_ompl.scene.load_scene`), in 3-D or planar (2-D coordinates lifted to 3-D)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .errors import ConfigError
from .fields import boolean, number, positive, require, unit_quaternion, vector
from .scene import (
    _IDENTITY,
    BOX,
    CAPSULE,
    CYLINDER,
    MESH,
    OBSTACLE_TYPES,
    PLANAR_HALF_HEIGHT,
    SPHERE,
    Obstacle,
    Quat,
    Scene,
    finite,
    mesh_from_file,
    mesh_scale,
    point,
    quat_from_rpy,
)


def _require(src: str, item: Mapping[str, Any], pre: str, key: str, kind: str, needs: str) -> Any:
    return require(src, item, pre, key, f"a {kind} needs {needs}")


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


def parse_ours(doc: Mapping[str, Any], src: str, base: Path) -> Scene:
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
        finite(src, pre, obstacle)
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
    scale = mesh_scale(src, f"{pre}.scale", item.get("scale", 1.0))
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
        size = tuple(b - a for a, b in zip(lo, hi))
        centre = tuple((a + b) / 2 for a, b in zip(lo, hi))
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
