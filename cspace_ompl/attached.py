"""A robot as a MoveIt scene sees it: attached objects on its links, the allowed-collision matrix.

:func:`fit_robot` returns a copy of the robot whose collision ``GeometryModel`` also holds the
scene's attached objects (``Scene.attached``), each shape a geometry fixed to its link's frame
(so forward kinematics, distances, displacement bounds and self-collision treat it as part of the
robot), and whose self-collision pairs respect the scene's allowed-collision matrix
(``Scene.acm``). Robot-obstacle pairs the matrix allows are dropped by the distance backends
(:func:`cspace_ompl.distance.shapes.allowed_pairs`), which also refuse a robot that was not
fitted to a scene that needs it.

Self-collision pairs of an attached shape: every other robot geometry, except those on its own
link or on one of its ``touch_links``, the other shapes of the same object, pairs whose relative
pose no planning joint changes (a constant distance: one whose shapes overlap is refused here,
since MoveIt would report a collision at every configuration), and pairs the matrix allows. As in
MoveIt, adjacency of links exempts nothing for attached objects.
"""

from __future__ import annotations

import dataclasses
import hashlib

import coal
import pinocchio as pin

from .errors import ConfigError
from .robot import Robot
from .scene import Scene


def needs_fitting(robot: Robot, scene: Scene) -> bool:
    """True when the scene changes the robot: attached objects, or a matrix allowing one of its
    self-collision pairs."""
    if scene.attached:
        return True
    if scene.acm is None:
        return False
    names = robot.collision_names
    return any(scene.acm.allows(names[a], names[b]) for a, b in robot.self_pairs)


def fit_robot(robot: Robot, scene: Scene) -> Robot:
    """The robot carrying the scene's attached objects, its self pairs filtered by the scene's
    allowed-collision matrix (module docstring). The robot itself is returned when the scene
    changes nothing.

    Raises:
        ConfigError: An attached object names a link or touch link the robot lacks, a shape
            name clashes with a robot geometry, a shape overlaps a link it is rigidly fixed to
            (not in its touch links), or the robot was fitted to another scene already.
    """
    key = scene.content_hash()
    if robot.scene_key == key or not needs_fitting(robot, scene):
        return robot
    if robot.scene_key:
        raise ConfigError(scene.source, "", f"robot {robot.name} already carries another scene's "
                                            "attached objects; fit the robot as loaded")
    from .distance.shapes import coal_shape, obstacle_placement

    model = robot.model
    gm = pin.GeometryModel(robot.geom_model)
    ids = list(robot.attached_ids) or [""] * len(robot.geom_model.geometryObjects)
    taken = set(robot.geometry_names)
    h = hashlib.sha256(robot.source_hash.encode())
    for a in scene.attached:
        frame_id = _link(scene, robot, f"{a.field}.link_name", a.link)
        for k, link in enumerate(a.touch_links):
            _link(scene, robot, f"{a.field}.touch_links[{k}]", link)
        frame = model.frames[frame_id]
        h.update(repr((a.id, a.link, a.touch_links)).encode())
        for o in a.shapes:
            if o.name in taken:
                raise ConfigError(scene.source, f"{a.field}.object.id",
                                  f"attached shape {o.name!r} has the name of a robot geometry")
            taken.add(o.name)
            h.update(repr(o.geometry_key()).encode())
            placement = frame.placement * obstacle_placement(o)
            go = pin.GeometryObject(o.name, frame.parentJoint, placement, coal_shape(o))
            go.parentFrame = frame_id
            gm.addGeometryObject(go)
            ids.append(a.id)
    fitted = dataclasses.replace(robot, geom_model=gm, _data=None, attached_ids=tuple(ids),
                                 source_hash=h.hexdigest() if scene.attached else robot.source_hash)
    pairs = _pairs(fitted, scene)
    return dataclasses.replace(fitted, self_pairs=pairs, scene_key=key)


def _link(scene: Scene, robot: Robot, where: str, name: str) -> int:
    if not robot.model.existFrame(name, pin.FrameType.BODY):
        links = [f.name for f in robot.model.frames if f.type == pin.FrameType.BODY]
        raise ConfigError(scene.source, where, f"robot {robot.name} has no link {name!r}; "
                                               f"valid: {', '.join(links)}")
    return robot.model.getFrameId(name, pin.FrameType.BODY)


def _pairs(robot: Robot, scene: Scene) -> tuple[tuple[int, int], ...]:
    """Self pairs of a robot with attached geometries (module docstring)."""
    names = robot.collision_names
    acm = scene.acm
    allowed = (lambda a, b: False) if acm is None else (lambda a, b: acm.allows(names[a], names[b]))
    pairs = {p for p in robot.self_pairs if not allowed(*p)}
    on = robot.self_collision if robot.self_collision is not None else bool(robot.self_pairs)
    if not on:
        return tuple(sorted(pairs))
    model, geoms = robot.model, robot.geom_model.geometryObjects
    planning = {p.joint_id for p in robot.planning_joints}
    exempt = {a.id: {a.link, *a.touch_links} for a in scene.attached}
    ids = robot.attached_ids
    for i, aid in enumerate(ids):
        if not aid:
            continue
        for j in range(len(geoms)):
            if j == i or (ids[j] == aid) or (ids[j] and j < i):
                continue  # itself, its own object, or an attached pair already seen
            if names[j] in exempt[aid] or (ids[j] and names[i] in exempt[ids[j]]):
                continue
            if allowed(i, j):
                continue
            ja, jb = geoms[i].parentJoint, geoms[j].parentJoint
            if not (set(model.supports[ja]) ^ set(model.supports[jb])) & planning:
                _refuse_overlap(robot, scene, i, j)
                continue
            pairs.add((min(i, j), max(i, j)))
    return tuple(sorted(pairs))


def _refuse_overlap(robot: Robot, scene: Scene, i: int, j: int) -> None:
    """Refuse an attached shape rigidly overlapping a robot geometry (in collision everywhere)."""
    geoms = robot.geom_model.geometryObjects
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q_fixed)
    place = [data.oMi[geoms[k].parentJoint] * geoms[k].placement for k in (i, j)]
    tf = [coal.Transform3s(M.rotation, M.translation) for M in place]
    res = coal.CollisionResult()
    if coal.collide(geoms[i].geometry, tf[0], geoms[j].geometry, tf[1], coal.CollisionRequest(),
                    res):
        a = next(x for x in scene.attached if x.id == robot.attached_ids[i])
        other = robot.collision_names[j]
        raise ConfigError(scene.source, f"{a.field}.touch_links",
                          f"attached object {a.id!r} overlaps {other!r}, which it is fixed "
                          f"relative to (a collision at every configuration); add {other!r} to "
                          "its touch_links or move the object")
