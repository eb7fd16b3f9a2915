"""Problems: a robot, a scene, and optionally a start and a goal configuration.

Two sources:

* our problem YAML (``configs/problems/*.yaml``)::

      robot: ../robots/planar_2r.yaml   # example-robot-data name, robot YAML or URDF
      scene: ../scenes/seed_2r.yaml     # relative to this file
      joints: [joint1, joint2]          # optional planning joints
      fixed: {joint3: 0.0}              # optional values of the other joints [rad or m]
      self_collision: false             # optional
      srdf: panda.srdf                  # optional SRDF (URDF / example-robot-data robots)
      group: panda_arm                  # optional SRDF group: the planning joints
      start: [2.4, 0.3]                 # optional, one value per planning joint [rad or m]
      goal: [-0.7, -0.5]
      backend: planar                   # optional: coal | fcl | planar
      clearance: 0.0856                 # optional: known C-space clearance of a solution [rad]

* a MotionBenchMaker ``requestNNNN.yaml`` (a MoveIt ``MotionPlanRequest``) with its
  ``sceneNNNN.yaml`` beside it (:func:`load_mbm_problem`).
"""

from __future__ import annotations

import hashlib
import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .attached import fit_robot
from .errors import ConfigError, ConfigurationError, UnknownRobot
from .fields import boolean, name_list, number, positive, read_yaml, sequence, string
from .robot import Robot, load_robot
from .robot_yaml import file_field, fixed_values
from .scene import Scene, load_scene

#: Exact distance backends a problem file may name.
BACKENDS = ("coal", "fcl", "planar")

#: Robot used for MotionBenchMaker requests unless told otherwise.
MBM_DEFAULT_ROBOT = "panda_collision"

#: Tolerance [rad or m] within which an out-of-limits MotionBenchMaker value is clipped into the
#: limits; a value farther out is an error.
MBM_CLIP_TOLERANCE = 1e-6

_FIELDS = ("robot", "scene", "joints", "fixed", "self_collision", "srdf", "group", "start", "goal",
           "backend", "clearance")


@dataclass(frozen=True, eq=False)
class Problem:
    """A planning problem.

    Attributes:
        name: The problem file's stem (``seed_2r``, ``request0001``).
        robot: The robot, with its planning joints selected.
        scene: The obstacles.
        start: Start planning configuration (robot.n,) [rad or m], read-only, or None.
        goal: Goal planning configuration (robot.n,) [rad or m], read-only, or None.
        source: Path of the problem file.
        backend: Exact distance backend the file asks for (``coal``, ``fcl``, ``planar``), or None.
        clearance: Known C-space clearance of a solution path [rad; m for prismatic joints], for
            benchmarks: the largest distance to the collision set that some start-goal path keeps
            everywhere. None when unknown (or when no path exists).
    """

    name: str
    robot: Robot
    scene: Scene
    start: np.ndarray | None
    goal: np.ndarray | None
    source: str
    backend: str | None = None
    clearance: float | None = None

    def content_hash(self) -> str:
        """Hash of the robot and the scene (hex, 16 chars): what a map built for them depends on."""
        h = hashlib.sha256((self.robot.content_hash() + self.scene.content_hash()).encode())
        return h.hexdigest()[:16]


# ====================================================================== our format
def load_problem(path: str | os.PathLike, *, robot: str | Robot | None = None) -> Problem:
    """Read a problem file, ours or a MotionBenchMaker request (detected from its keys).

    Args:
        path: A problem YAML, or a MotionBenchMaker ``requestNNNN.yaml`` (a file with
            ``start_state`` / ``goal_constraints``).
        robot: Use this robot instead of the file's: a name, a path relative to the current
            folder, or an already loaded :class:`Robot` (used as is: the file's ``joints``,
            ``fixed`` and ``self_collision`` are then ignored). For a MotionBenchMaker request the
            default is :data:`MBM_DEFAULT_ROBOT`.

    Raises:
        ConfigError: Missing file, malformed YAML, unknown or invalid field, or a start/goal of the
            wrong length, non-finite or outside the joint limits; the message names the file and
            the field.
        UnknownRobot: ``robot`` (the argument) names no robot.
    """
    p = Path(path)
    doc = read_yaml(p)
    if "start_state" in doc or "goal_constraints" in doc:
        return load_mbm_problem(p, robot=robot or MBM_DEFAULT_ROBOT)
    src = str(p)
    unknown = [k for k in doc if k not in _FIELDS]
    if unknown:
        raise ConfigError(src, str(unknown[0]), f"unknown field; valid: {', '.join(_FIELDS)}")

    joints = doc.get("joints")
    if joints is not None:
        joints = list(name_list(src, "joints", joints, "a list of joint names"))
    fixed = None if doc.get("fixed") is None else fixed_values(src, "fixed", doc["fixed"])
    self_collision = doc.get("self_collision")
    if self_collision is not None:
        boolean(src, "self_collision", self_collision)
    srdf = None if doc.get("srdf") is None else file_field(src, "srdf", doc["srdf"], p.parent)
    group = None if doc.get("group") is None else string(src, "group", doc["group"])
    if group is not None and joints is not None:
        raise ConfigError(src, "group", "give either group or joints, not both")
    backend = doc.get("backend")
    if backend is not None and backend not in BACKENDS:
        raise ConfigError(src, "backend", f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}")
    clearance = doc.get("clearance")
    if clearance is not None:
        clearance = positive(src, "clearance", clearance)

    rob: Robot | None = robot if isinstance(robot, Robot) else None
    base_dir: Path | None = None
    if robot is not None:
        spec = str(robot)
    else:
        named = doc.get("robot")
        if not isinstance(named, str) or not named:
            raise ConfigError(src, "robot", "missing: an example-robot-data name (panda_collision, "
                                            "ur5, ...) or a robot YAML / URDF path")
        spec, base_dir = named, p.parent
    try:
        if rob is None:
            rob = load_robot(spec, joints=joints, fixed=fixed, self_collision=self_collision,
                             base_dir=base_dir, srdf=srdf, group=group)
    except UnknownRobot as exc:
        if robot is not None:
            raise
        raise ConfigError(src, "robot", str(exc)) from exc
    except ConfigError as exc:
        # Errors about the joint selection name the robot, not a file: point at the problem file.
        if exc.field in ("joints", "fixed", "group", "srdf", "self_collision") and \
                not Path(exc.path).is_file():
            raise ConfigError(src, exc.field, exc.why) from exc
        raise

    scene_spec = doc.get("scene")
    if not isinstance(scene_spec, str) or not scene_spec:
        raise ConfigError(src, "scene", "missing: a scene YAML path, relative to this file")
    scene_path = Path(scene_spec)
    if not scene_path.is_absolute():
        scene_path = p.parent / scene_path
    scene = load_scene(scene_path)
    rob = fit_robot(rob, scene)

    if backend == "planar":
        if rob.planar is None:
            raise ConfigError(src, "backend", f"the planar backend needs a planar robot "
                                              f"(planar_arm or disk YAML); {rob.name} is not")
        if not scene.planar:
            raise ConfigError(src, "backend", "the planar backend needs a planar (2-D) scene")

    start = _configuration(src, "start", doc.get("start"), rob)
    goal = _configuration(src, "goal", doc.get("goal"), rob)
    return Problem(p.stem, rob, scene, start, goal, src, backend, clearance)


def _configuration(src: str, field: str, value: Any, robot: Robot) -> np.ndarray | None:
    """A start or goal from the file, validated by the robot; errors name the file and field."""
    if value is None:
        return None
    sequence(src, field, value, f"a list of {robot.n} numbers ({', '.join(robot.joint_names)})")
    q = [number(src, f"{field}[{k}]", v) for k, v in enumerate(value)]
    try:
        arr = robot.check_configuration(q, what=field)
    except ConfigurationError as exc:
        raise ConfigError(src, field, str(exc)) from exc
    arr = np.array(arr, dtype=np.float64)
    arr.setflags(write=False)
    return arr


# ====================================================================== MotionBenchMaker
def load_mbm_problem(request_path: str | Path, *,
                     robot: str | Robot = MBM_DEFAULT_ROBOT) -> Problem:
    """Read a MotionBenchMaker problem: ``requestNNNN.yaml`` and the ``sceneNNNN.yaml`` beside it.

    The start is ``start_state.joint_state`` (matched to the planning joints by name), the goal
    ``goal_constraints[0].joint_constraints``; other joints in the request (the Panda's fingers,
    0.065 m in the benchmark's model) are ignored, the robot holds them at its own fixed values.
    The benchmark's robot model is not the one used here, so values are not checked strictly: a
    value within :data:`MBM_CLIP_TOLERANCE` outside a joint limit is clipped, a continuous joint's
    value is wrapped into [-pi, pi).

    Args:
        request_path: The request file.
        robot: Robot name or path (relative to the current folder), or an already loaded
            :class:`Robot` (saves reloading it for each of a benchmark's problems).

    Raises:
        ConfigError: A misnamed request, a missing scene, a planning joint missing from the
            request, or a value outside the joint limits (beyond the tolerance).
    """
    p = Path(request_path)
    src = str(p)
    m = re.fullmatch(r"request(\d+)(\.ya?ml)", p.name)
    if m is None:
        raise ConfigError(src, "", "expected a MotionBenchMaker file named requestNNNN.yaml "
                                   "(its scene is sceneNNNN.yaml beside it)")
    doc = read_yaml(p)
    rob = robot if isinstance(robot, Robot) else load_robot(robot)
    scene = load_scene(p.parent / f"scene{m.group(1)}{m.group(2)}")
    rob = fit_robot(rob, scene)

    # Start: start_state.joint_state {name: [...], position: [...]}
    js = doc.get("start_state", {}) or {}
    js = js.get("joint_state") if isinstance(js, Mapping) else None
    if not isinstance(js, Mapping):
        raise ConfigError(src, "start_state.joint_state", "missing")
    names = name_list(src, "start_state.joint_state.name", js.get("name"))
    positions = sequence(src, "start_state.joint_state.position", js.get("position"))
    if len(names) != len(positions):
        raise ConfigError(src, "start_state.joint_state",
                          "expected lists `name` and `position` of equal length")
    start_by_name = {n: (k, v) for k, (n, v) in enumerate(zip(names, positions))}
    start = []
    for j in rob.planning_joints:
        if j.name not in start_by_name:
            raise ConfigError(src, "start_state.joint_state.name",
                              f"no value for planning joint {j.name!r} of robot {rob.name}")
        k, v = start_by_name[j.name]
        start.append(_mbm_value(src, f"start_state.joint_state.position[{k}]", v, j, rob))

    # Goal: goal_constraints[0].joint_constraints [{joint_name, position}, ...]
    gcs = doc.get("goal_constraints")
    if not isinstance(gcs, list) or not gcs or not isinstance(gcs[0], Mapping):
        raise ConfigError(src, "goal_constraints", "expected a non-empty list of constraints")
    jcs = gcs[0].get("joint_constraints")
    if not isinstance(jcs, list):
        raise ConfigError(src, "goal_constraints[0].joint_constraints", "missing")
    goal_by_name: dict[str, tuple[int, Any]] = {}
    for k, c in enumerate(jcs):
        cpre = f"goal_constraints[0].joint_constraints[{k}]"
        if not isinstance(c, Mapping) or "joint_name" not in c or "position" not in c:
            raise ConfigError(src, cpre, "expected joint_name and position")
        jn = string(src, f"{cpre}.joint_name", c["joint_name"])
        if jn in goal_by_name:
            raise ConfigError(src, f"{cpre}.joint_name", f"joint {jn!r} is constrained twice")
        goal_by_name[jn] = (k, c["position"])
    goal = []
    for j in rob.planning_joints:
        if j.name not in goal_by_name:
            raise ConfigError(src, "goal_constraints[0].joint_constraints",
                              f"no constraint for planning joint {j.name!r} of robot {rob.name}")
        k, v = goal_by_name[j.name]
        goal.append(_mbm_value(src, f"goal_constraints[0].joint_constraints[{k}].position", v, j,
                               rob))

    start_arr, goal_arr = np.array(start), np.array(goal)
    start_arr.setflags(write=False)
    goal_arr.setflags(write=False)
    return Problem(p.stem, rob, scene, start_arr, goal_arr, src, None, None)


def _mbm_value(src: str, field: str, v: Any, joint, robot: Robot) -> float:
    """One joint value of a request: wrapped (continuous), clipped within tolerance, or an error."""
    x = number(src, field, v)
    if joint.wraps:
        return (x + math.pi) % (2 * math.pi) - math.pi
    if joint.lower - MBM_CLIP_TOLERANCE <= x <= joint.upper + MBM_CLIP_TOLERANCE:
        return min(max(x, joint.lower), joint.upper)
    raise ConfigError(src, field, f"joint {joint.name} = {x:.6g} is outside the limits "
                                  f"[{joint.lower:.6g}, {joint.upper:.6g}] of robot {robot.name}")
