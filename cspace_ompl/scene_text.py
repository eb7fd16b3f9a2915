"""MoveIt ``.scene`` text files (``PlanningScene::saveGeometryToStream``) -> :class:`Scene`.

The format: a name line, then per object ``* <id>``, (newer format) the object pose, the shape
count, per shape its type line (``box`` x y z, ``sphere`` r, ``cylinder`` radius length, ``plane``
a b c d, ``mesh`` with the vertex and triangle counts, then one vertex or triangle per line), its
pose (``x y z`` then ``qx qy qz qw``) and colour (ignored), then (newer format) the subframes
(ignored); a line ``.`` ends the file. As MoveIt does, the line after the first ``*`` tells the
formats apart (numbers separated by spaces: the newer format's object pose). Poses compose as in
:mod:`cspace_ompl.moveit`; planes are half-spaces; errors name the line.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import ConfigError
from .fields import number, positive, unit_quaternion
from .meshes import is_closed
from .moveit import ObjectRecord, ShapeRecord, object_obstacles, plane_shape
from .scene import BOX, CYLINDER, MESH, SPHERE, Obstacle, Pose, Scene


class _Tokens:
    """Whitespace-separated tokens of a ``.scene`` file with their line numbers; a line starting
    with ``*`` is one token pair (marker, object id)."""

    def __init__(self, src: str, lines: list[str]) -> None:
        self.src = src
        self.items: list[tuple[str, int]] = []
        self.ids: dict[int, str] = {}
        for n, line in enumerate(lines[1:], start=2):
            s = line.strip()
            if s.startswith("*") and (len(s) == 1 or s[1].isspace()):
                self.ids[len(self.items)] = s[1:].strip()
                self.items.append(("*", n))
            else:
                self.items.extend((t, n) for t in s.split())
        self.pos = 0

    def line(self) -> str:
        n = self.items[min(self.pos, len(self.items) - 1)][1] if self.items else 1
        return f"line {n}"

    def next(self, what: str) -> str:
        if self.pos >= len(self.items):
            raise ConfigError(self.src, self.line(), f"file ends early, expected {what} (and a "
                                                     "final line '.')")
        tok = self.items[self.pos][0]
        self.pos += 1
        return tok

    def number(self, what: str) -> float:
        tok = self.next(what)
        try:
            v = float(tok)
        except ValueError:
            raise ConfigError(self.src, self._at(), f"expected {what}, got {tok!r}") from None
        return number(self.src, self._at(), v)

    def positive(self, what: str) -> float:
        v = self.number(what)
        return positive(self.src, self._at(), v)

    def count(self, what: str) -> int:
        tok = self.next(what)
        if not tok.isdigit():
            raise ConfigError(self.src, self._at(), f"expected {what} (a count), got {tok!r}")
        return int(tok)

    def index(self, n: int) -> int:
        i = self.count("a vertex index")
        if i >= n:
            raise ConfigError(self.src, self._at(), f"vertex index {i} out of range ({n} vertices)")
        return i

    def _at(self) -> str:
        return f"line {self.items[self.pos - 1][1]}"

    def pose(self) -> Pose:
        p = tuple(self.number("a position coordinate") for _ in range(3))
        q = tuple(self.number("a quaternion component (x y z w)") for _ in range(4))
        return (p[0], p[1], p[2]), unit_quaternion(self.src, self._at(), q)


def parse_scene_text(text: str, *, source: str = "<scene>", base_dir: str | Path | None = None
                     ) -> Scene:
    """A MoveIt ``.scene`` file (module docstring) -> :class:`Scene`."""
    src = source
    lines = text.splitlines()
    if not lines:
        raise ConfigError(src, "", "empty file, expected a MoveIt .scene (a name line, objects, "
                                   "'.')")
    tok = _Tokens(src, lines)
    # MoveIt's rule: the line after the first object marker holds the object pose (new format,
    # numbers separated by spaces) or the shape count (old format).
    first = next((k for k, (t, _) in enumerate(tok.items) if t == "*"), None)
    new_format = False
    if first is not None and first + 1 < len(tok.items):
        n = tok.items[first + 1][1]
        new_format = " " in lines[n - 1].strip()
    live: dict[str, ObjectRecord] = {}
    while True:
        marker = tok.next("'* <object id>' or '.'")
        if marker == ".":
            break
        if marker != "*":
            raise ConfigError(src, tok._at(), f"unknown marker {marker!r}; expected '* <object "
                                              "id>' or '.'")
        oid = tok.ids[tok.pos - 1]
        pre = f"{tok._at()} (object {oid!r})"
        if not oid:
            raise ConfigError(src, tok._at(), "an object needs an id after '*'")
        pose = tok.pose() if new_format else None
        shapes = []
        for k in range(tok.count("the number of shapes")):
            shapes.append(_text_shape(tok, f"{pre} shape {k}"))
        if new_format:
            for _ in range(tok.count("the number of subframes")):
                tok.next("a subframe name")
                tok.pose()
        if oid in live:
            raise ConfigError(src, pre, f"object {oid!r} is given twice")
        live[oid] = ObjectRecord(oid, pose, shapes, pre)
    obstacles: list[Obstacle] = []
    for o in live.values():
        obstacles.extend(object_obstacles(src, o))
    names = [o.name for o in obstacles]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise ConfigError(src, "", f"obstacle name {dup!r} arises twice")
    return Scene(tuple(obstacles), planar=False, source=src)


def _text_shape(tok: _Tokens, pre: str) -> ShapeRecord:
    src = tok.src
    kind = tok.next("a shape type (box, sphere, cylinder, plane, mesh)")
    where = tok._at()
    shape: tuple[str, tuple[float, ...], dict]
    if kind == "box":
        shape = (BOX, tuple(tok.positive("a box size") for _ in range(3)), {})
    elif kind == "sphere":
        shape = (SPHERE, (tok.positive("a sphere radius"),), {})
    elif kind == "cylinder":
        r = tok.positive("a cylinder radius")
        shape = (CYLINDER, (r, tok.positive("a cylinder length")), {})
    elif kind == "plane":
        coef = [tok.number("a plane coefficient") for _ in range(4)]
        shape = plane_shape(src, where, coef)
    elif kind == "mesh":
        nv, nt = tok.count("the vertex count"), tok.count("the triangle count")
        if nv + nt > len(tok.items) - tok.pos:
            raise ConfigError(src, where, f"a mesh of {nv} vertices and {nt} triangles, but the "
                                          "file ends before them")
        V = np.array([[tok.number("a vertex coordinate") for _ in range(3)] for _ in range(nv)],
                     dtype=np.float64).reshape(-1, 3)
        F = np.array([[tok.index(nv) for _ in range(3)] for _ in range(nt)],
                     dtype=np.int64).reshape(-1, 3)
        if not nt:
            raise ConfigError(src, where, "a mesh needs at least one triangle")
        shape = (MESH, (1.0, 1.0, 1.0), {
            "vertices": tuple(tuple(float(c) for c in v) for v in V),
            "triangles": tuple(tuple(int(i) for i in t) for t in F), "closed": is_closed(V, F)})
    elif kind == "cone":
        raise ConfigError(src, where, "cone shapes are not supported; valid: box, sphere, "
                                      "cylinder, plane, mesh")
    else:
        raise ConfigError(src, where, f"unknown shape type {kind!r}; valid: box, sphere, "
                                      "cylinder, plane, mesh")
    pose = tok.pose()
    for _ in range(4):
        tok.number("a colour component (r g b a)")
    return ShapeRecord(shape[0], shape[1], pose, f"{pre} ({where})", shape[2])
