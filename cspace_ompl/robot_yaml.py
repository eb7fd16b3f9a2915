"""Robot YAML files: planar arms, disks, and URDF robots with their SRDF.

Three ``type`` s (lengths [m], angles [rad]; unknown fields are refused):

* ``planar_arm``: ``links`` (lengths), ``radius`` (link half-thickness, default 0: segments),
  ``continuous`` (true: the joints wrap around; default false), ``limits`` (one ``[lower,
  upper]`` per joint, default [-pi, pi]; not with continuous joints), ``self_collision``.
  A serial chain of revolute joints about z, link i a capsule along its x axis.
* ``disk``: ``radius``, ``bounds`` ``[[xmin, xmax], [ymin, ymax]]``, ``self_collision``.
  Two prismatic joints carrying a sphere in the z = 0 plane.
* ``urdf``: ``urdf`` (file, relative to the YAML), optional ``srdf`` (file), ``group`` (an SRDF
  group naming the planning joints), ``joints`` (planning joint names, instead of ``group``),
  ``fixed`` (values of the other joints), ``self_collision`` (default true).

:func:`read_robot_yaml` validates the file and builds the planar models; URDF models are built by
:func:`cspace_ompl.robot.load_robot`.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from .errors import ConfigError
from .fields import (
    boolean,
    check_keys,
    interval,
    mapping,
    name_list,
    nonnegative,
    number,
    positive,
    read_yaml,
    sequence,
    string,
)

ROBOT_TYPES = ("planar_arm", "disk", "urdf")

_FIELDS = {
    "planar_arm": ("type", "links", "radius", "continuous", "limits", "self_collision"),
    "disk": ("type", "radius", "bounds", "self_collision"),
    "urdf": ("type", "urdf", "srdf", "group", "joints", "fixed", "self_collision"),
}


@dataclass(frozen=True)
class RobotFile:
    """A validated robot YAML.

    Attributes:
        kind: One of :data:`ROBOT_TYPES`.
        source_hash: sha256 (hex) of the YAML's bytes (and of the URDF's, for ``urdf``).
        model, geom_model: The Pinocchio model and collision geometry (planar kinds; None for urdf).
        links: Link lengths [m] (planar_arm), radius: link half-thickness or disk radius [m].
        self_collision: The file's ``self_collision``, None when absent.
        urdf, srdf: Absolute paths (urdf kind; srdf optional), else None.
        group: SRDF group of the planning joints, or None.
        joints: Planning joint names, or None.
        fixed: Values of non-planning joints [rad or m], or None.
    """

    kind: str
    source_hash: str
    model: Any = None
    geom_model: Any = None
    links: tuple[float, ...] = ()
    radius: float = 0.0
    self_collision: bool | None = None
    urdf: Path | None = None
    srdf: Path | None = None
    group: str | None = None
    joints: tuple[str, ...] | None = None
    fixed: dict[str, float] | None = None


def read_robot_yaml(path: Path) -> RobotFile:
    """Read and validate a robot YAML (module docstring); ConfigError naming the file and field."""
    src = str(path)
    doc = read_yaml(path)
    kind = doc.get("type")
    if not isinstance(kind, str) or kind not in _FIELDS:
        what = "missing" if kind is None else f"unknown robot type {kind!r}"
        raise ConfigError(src, "type", f"{what}; valid: {', '.join(ROBOT_TYPES)}")
    check_keys(src, "", doc, _FIELDS[kind])
    h = hashlib.sha256(path.read_bytes())
    sc = doc.get("self_collision")
    sc = None if sc is None else boolean(src, "self_collision", sc)
    if kind == "urdf":
        urdf = file_field(src, "urdf", doc.get("urdf"), path.parent)
        h.update(urdf.read_bytes())
        srdf = doc.get("srdf")
        srdf = None if srdf is None else file_field(src, "srdf", srdf, path.parent)
        group = None if doc.get("group") is None else string(src, "group", doc["group"])
        joints = doc.get("joints")
        joints = None if joints is None else name_list(src, "joints", joints,
                                                       "a list of joint names")
        if group is not None and joints is not None:
            raise ConfigError(src, "joints", "give either group or joints, not both")
        fixed = None if doc.get("fixed") is None else fixed_values(src, "fixed", doc["fixed"])
        return RobotFile(kind, h.hexdigest(), self_collision=sc, urdf=urdf, srdf=srdf,
                         group=group, joints=joints, fixed=fixed)
    if kind == "planar_arm":
        links = sequence(src, "links", doc.get("links"), "a non-empty list of link lengths [m]")
        if not links:
            raise ConfigError(src, "links", "expected a non-empty list of link lengths [m]")
        lengths = tuple(positive(src, f"links[{i}]", v) for i, v in enumerate(links))
        radius = nonnegative(src, "radius", doc.get("radius", 0.0))
        continuous = boolean(src, "continuous", doc.get("continuous", False))
        limits = None
        if doc.get("limits") is not None:
            if continuous:
                raise ConfigError(src, "limits", "continuous joints have no limits")
            raw = sequence(src, "limits", doc["limits"],
                           f"a list of {len(lengths)} pairs [lower, upper] [rad]")
            if len(raw) != len(lengths):
                raise ConfigError(src, "limits", f"expected {len(lengths)} pairs [lower, upper] "
                                                 f"[rad] (one per link), got {len(raw)}")
            limits = [interval(src, f"limits[{i}]", v) for i, v in enumerate(raw)]
        model, gm = _build_planar_arm(lengths, radius, continuous, limits)
        return RobotFile(kind, h.hexdigest(), model, gm, lengths, radius, sc)
    radius = positive(src, "radius", doc.get("radius"))
    bounds = sequence(src, "bounds", doc.get("bounds"), "[[xmin, xmax], [ymin, ymax]]")
    if len(bounds) != 2:
        raise ConfigError(src, "bounds", "expected [[xmin, xmax], [ymin, ymax]]")
    b = [interval(src, f"bounds[{i}]", v) for i, v in enumerate(bounds)]
    model, gm = _build_disk(radius, b)
    return RobotFile(kind, h.hexdigest(), model, gm, (), radius, sc)


def file_field(src: str, name: str, v: Any, base: Path) -> Path:
    """A path field naming an existing file, relative to ``base``; the absolute path."""
    p = Path(string(src, name, v))
    if not p.is_absolute():
        p = base / p
    if not p.is_file():
        raise ConfigError(src, name, f"{'is a directory' if p.is_dir() else 'file not found'}: {p}")
    return p.resolve()


def fixed_values(src: str, name: str, v: Any) -> dict[str, float]:
    """A mapping joint name -> finite value [rad or m]."""
    m: Mapping = mapping(src, name, v, "a mapping joint name -> value [rad or m]")
    out = {}
    for k, x in m.items():
        if not isinstance(k, str) or not k:
            raise ConfigError(src, f"{name}.{k}", "joint names must be non-empty strings")
        out[k] = number(src, f"{name}.{k}", x)
    return out


def _build_planar_arm(lengths, radius, continuous, limits) -> tuple[Any, Any]:
    """A serial chain of revolute joints about z, link i a capsule (radius 0: a segment) along x."""
    model = pin.Model()
    gm = pin.GeometryModel()
    parent = 0
    offset = 0.0
    for i, length in enumerate(lengths):
        jm = pin.JointModelRUBZ() if continuous else pin.JointModelRZ()
        placement = pin.SE3(np.eye(3), np.array([offset, 0.0, 0.0]))
        jid = model.addJoint(parent, jm, placement, f"joint{i + 1}")
        if not continuous:
            lo, hi = limits[i] if limits is not None else (-math.pi, math.pi)
            model.lowerPositionLimit[model.idx_qs[jid]] = lo
            model.upperPositionLimit[model.idx_qs[jid]] = hi
        model.appendBodyToJoint(jid, pin.Inertia.Random(), pin.SE3.Identity())
        # coal capsules lie along their local z axis: rotate z onto x, centre at mid-link.
        rot = pin.utils.rotate("y", math.pi / 2)
        gplace = pin.SE3(rot, np.array([length / 2, 0.0, 0.0]))
        shape = coal.Capsule(radius, length)
        gm.addGeometryObject(pin.GeometryObject(f"link{i + 1}", jid, gplace, shape))
        parent, offset = jid, length
    return model, gm


def _build_disk(radius: float, bounds) -> tuple[Any, Any]:
    """Two prismatic joints (x then y) carrying a sphere of the disk's radius in the z = 0 plane."""
    model = pin.Model()
    gm = pin.GeometryModel()
    jx = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "x")
    jy = model.addJoint(jx, pin.JointModelPY(), pin.SE3.Identity(), "y")
    for jid, (lo, hi) in zip((jx, jy), bounds):
        model.lowerPositionLimit[model.idx_qs[jid]] = lo
        model.upperPositionLimit[model.idx_qs[jid]] = hi
    model.appendBodyToJoint(jy, pin.Inertia.Random(), pin.SE3.Identity())
    gm.addGeometryObject(pin.GeometryObject("disk", jy, pin.SE3.Identity(), coal.Sphere(radius)))
    return model, gm
