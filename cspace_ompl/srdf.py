"""SRDF files (MoveIt's semantic robot description): planning groups and disabled collision pairs.

Two things are read from an SRDF:

* its ``<disable_collisions link1= link2=/>`` pairs, applied by Pinocchio's
  ``removeCollisionPairs`` when the robot's self-collision pairs are built
  (:func:`cspace_ompl.robot.load_robot`);
* its ``<group>`` elements, so that ``group: panda_arm`` picks the planning joints. As in MoveIt a
  group is the union of its ``<chain base_link= tip_link=/>`` (the joints on the path from the base
  link down to the tip link), its ``<joint name=/>`` elements, the joints that carry its
  ``<link name=/>`` elements, and its ``<group name=/>`` subgroups. Joints that Pinocchio merges
  away (URDF ``fixed`` joints) are skipped; the group's one-degree-of-freedom joints, in the
  model's order, are the planning joints.

Any fault (unreadable or malformed XML, an unknown group, link or joint, a subgroup cycle) is a
:class:`~cspace_ompl.errors.ConfigError` naming the SRDF file and the element.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pinocchio as pin

from .errors import ConfigError
from .fields import read_text


@dataclass(frozen=True)
class Group:
    """One ``<group>`` of an SRDF, as written (names only).

    Attributes:
        name: The group's name.
        chains: (base_link, tip_link) of each ``<chain>``.
        joints: Names of its ``<joint>`` elements.
        links: Names of its ``<link>`` elements.
        subgroups: Names of its ``<group>`` elements.
    """

    name: str
    chains: tuple[tuple[str, str], ...]
    joints: tuple[str, ...]
    links: tuple[str, ...]
    subgroups: tuple[str, ...]


@dataclass(frozen=True)
class Srdf:
    """An SRDF file: its path, groups and disabled link pairs."""

    path: str
    groups: dict[str, Group]
    disabled: tuple[tuple[str, str], ...]


def read_srdf(path: str | Path) -> Srdf:
    """Parse an SRDF file (groups and ``disable_collisions``); ConfigError on any fault."""
    src = str(path)
    text = read_text(path)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ConfigError(src, f"line {exc.position[0]}", f"malformed XML ({exc})") from exc
    if root.tag != "robot":
        raise ConfigError(src, root.tag, "not an SRDF: the root element must be <robot>")
    groups: dict[str, Group] = {}
    disabled: list[tuple[str, str]] = []
    for k, el in enumerate(root):
        if el.tag == "group":
            g = _group(src, f"group[{k}]", el)
            if g.name in groups:
                raise ConfigError(src, f"group[{k}].name", f"group {g.name!r} is defined twice")
            groups[g.name] = g
        elif el.tag == "disable_collisions":
            disabled.append((_attr(src, f"disable_collisions[{k}]", el, "link1"),
                             _attr(src, f"disable_collisions[{k}]", el, "link2")))
    return Srdf(src, groups, tuple(disabled))


def _attr(src: str, where: str, el: ET.Element, key: str) -> str:
    v = el.get(key)
    if not v:
        raise ConfigError(src, f"{where}.{key}", f"missing attribute {key!r} of <{el.tag}>")
    return v


def _group(src: str, where: str, el: ET.Element) -> Group:
    name = _attr(src, where, el, "name")
    chains, joints, links, subs = [], [], [], []
    for k, child in enumerate(el):
        w = f"{where}.{child.tag}[{k}]"
        if child.tag == "chain":
            chains.append((_attr(src, w, child, "base_link"), _attr(src, w, child, "tip_link")))
        elif child.tag == "joint":
            joints.append(_attr(src, w, child, "name"))
        elif child.tag == "link":
            links.append(_attr(src, w, child, "name"))
        elif child.tag == "group":
            subs.append(_attr(src, w, child, "name"))
    return Group(name, tuple(chains), tuple(joints), tuple(links), tuple(subs))


def group_joint_ids(srdf: Srdf, name: str, model: Any, asked_in: str = "") -> list[int]:
    """Pinocchio joint ids of SRDF group ``name`` (module docstring), sorted, each once.

    Args:
        srdf: The parsed SRDF.
        name: The group.
        model: The Pinocchio model the SRDF describes.
        asked_in: Where the group was asked for (an unknown group is an error there).

    Raises:
        ConfigError: Unknown group (listing the defined ones), a link or joint the model lacks,
            a chain whose base is not above its tip, or a subgroup cycle.
    """
    if name not in srdf.groups:
        valid = ", ".join(srdf.groups) or "(none defined)"
        raise ConfigError(asked_in or srdf.path, "group",
                          f"no group {name!r} in {srdf.path}; valid: {valid}")
    ids: set[int] = set()
    _collect(srdf, name, model, ids, ())
    return sorted(ids)


def _collect(srdf: Srdf, name: str, model: Any, ids: set[int], stack: tuple[str, ...]) -> None:
    if name in stack:
        raise ConfigError(srdf.path, f"group {stack[0]}", "subgroup cycle: "
                          + " -> ".join(stack + (name,)))
    if name not in srdf.groups:
        raise ConfigError(srdf.path, f"group {stack[-1]}", f"unknown subgroup {name!r}")
    g = srdf.groups[name]
    where = f"group {name}"
    for base, tip in g.chains:
        ids.update(_chain(srdf.path, where, model, base, tip))
    for jn in g.joints:
        if model.existJointName(jn):
            ids.add(model.getJointId(jn))
        elif not model.existFrame(jn, pin.FrameType.FIXED_JOINT):
            raise ConfigError(srdf.path, where, f"unknown joint {jn!r}")
    for ln in g.links:
        frame = model.frames[_link_frame(srdf.path, where, model, ln)]
        parent = model.frames[frame.parentFrame]
        if parent.type == pin.FrameType.JOINT:
            ids.add(parent.parentJoint)
    for sub in g.subgroups:
        _collect(srdf, sub, model, ids, stack + (name,))


def _link_frame(src: str, where: str, model: Any, link: str) -> int:
    if not model.existFrame(link, pin.FrameType.BODY):
        raise ConfigError(src, where, f"unknown link {link!r}")
    return model.getFrameId(link, pin.FrameType.BODY)


def _chain(src: str, where: str, model: Any, base: str, tip: str) -> list[int]:
    """Joint ids on the path from link ``base`` down to link ``tip``."""
    stop = _link_frame(src, where, model, base)
    f = _link_frame(src, where, model, tip)
    out = []
    while f != stop:
        if f == 0:
            raise ConfigError(src, where, f"chain: link {base!r} is not above link {tip!r}")
        frame = model.frames[f]
        if frame.type == pin.FrameType.JOINT:
            out.append(frame.parentJoint)
        f = frame.parentFrame
    return out
