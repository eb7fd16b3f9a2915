"""Closed obstacle meshes are solids: the inside test that completes a distance to their surface.

coal and python-fcl measure a triangle mesh as a set of triangles. For an obstacle O given as a
*closed* mesh (:func:`cspace_ompl.meshes.is_closed`: consistently oriented, no boundary) that
bounds a solid, a robot body wholly inside O is away from every triangle, so its distance looks
positive although the two solids intersect. The backends therefore complete the surface distance
of every pair (robot body g, closed mesh O) by this test; an *open* mesh is a thin shell
(:class:`cspace_ompl.errors.OpenMeshWarning` when loaded) and keeps its surface distance.

The solid. The winding number w(x) of the oriented surface about a point x off it (the sum of the
triangles' signed solid angles over 4 pi) is an integer, constant on each connected component of
the complement of the surface, 0 on the unbounded one. The solid bounded by the mesh is
O = {x : w(x) != 0} together with the surface (a mesh with a cavity, the cavity's triangles
oriented inwards, leaves w = 0 in the cavity).

Claim. Let g be a connected body (every robot body here is convex: a primitive, or the hull of a
mesh, :meth:`cspace_ompl.robot.Robot.solid_geometry`) whose distance to the surface of O is
positive, and x_g any point of g. If w(x_g) = 0 then g and O are disjoint and their separation is
the surface distance; otherwise g lies inside O (a collision).

Proof. g does not meet the surface, and it is connected, so it lies in one component of the
complement of the surface, where w is constant: w = w(x_g) on all of g. If that is 0, g misses
O's interior and its surface, so g and O are disjoint, and the point of O nearest to g is a
boundary point of O, on the surface: the separation is the surface distance. Otherwise every
point of g is in O.

So a backend that finds D > 0 for such a pair tests one point of the body (:meth:`ClosedMeshes.apply`)
and, inside, returns :data:`INSIDE` (< 0: "in collision", no depth), which is exact: the solids
intersect. Where D - tol_p <= 0 the surfaces may touch and the test may be wrong, but such a
value certifies nothing (bounds.py, item 3); where D - tol_p > 0 the surfaces are apart and the
claim applies, so the value satisfies (S) of :mod:`.base`. A point within floating-point reach of
the surface would have w near a half-integer: a winding number farther than 1/4 from every
integer counts as inside (conservative).

Cost. An axis-aligned box test in O's frame first (a point outside O's bounding box is outside
O); then one solid angle per triangle for the points inside the box, vectorised.
"""

from __future__ import annotations

import math

import numpy as np

from ..robot import Robot
from ..scene import MESH, Scene
from .base import Pair
from .shapes import obstacle_placement

#: The value of a pair whose robot body lies inside a closed obstacle mesh [m]: "in collision"
#: without a depth (as python-fcl's meshes in contact, :mod:`.fcl_`).
INSIDE = -1.0

#: Triangles per chunk of the winding-number sum (memory: points x chunk x 3 x 3 floats).
_CHUNK = 2048


def winding_numbers(P: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Winding numbers (k,) of the oriented triangles T (F, 3, 3) about points P (k, 3).

    Each triangle (a, b, c) seen from x subtends the signed solid angle
    2 atan2(det[a b c], |a||b||c| + (a.b)|c| + (b.c)|a| + (c.a)|b|) with a, b, c the vertices
    minus x (Van Oosterom and Strackee); their sum over 4 pi is the winding number.
    """
    P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
    out = np.zeros(P.shape[0])
    for s in range(0, T.shape[0], _CHUNK):
        Tc = T[s:s + _CHUNK]
        a = Tc[None, :, 0, :] - P[:, None, :]
        b = Tc[None, :, 1, :] - P[:, None, :]
        c = Tc[None, :, 2, :] - P[:, None, :]
        la, lb, lc = (np.sqrt(np.einsum("kfi,kfi->kf", v, v)) for v in (a, b, c))
        det = np.einsum("kfi,kfi->kf", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("kfi,kfi->kf", a, b) * lc
               + np.einsum("kfi,kfi->kf", b, c) * la + np.einsum("kfi,kfi->kf", c, a) * lb)
        out += 2.0 * np.arctan2(det, den).sum(axis=1)
    return out / (4.0 * math.pi)


def inside_solid(P: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(k,) True where a point is in the solid bounded by the closed triangles T (F, 3, 3), or
    too close to the surface for its winding number to be read (module docstring)."""
    w = winding_numbers(P, T)
    near = np.abs(w - np.round(w)) > 0.25
    return (np.abs(np.round(w)) >= 1) | near


def body_points(shape) -> np.ndarray:
    """Points (k, 3) of a robot body in its own frame: one per connected piece (module docstring).

    Convex polytopes (the hulls of meshes): the mean of their points (inside the hull). Triangle
    meshes kept as meshes (flat ones, which have no hull): every vertex (each piece has one).
    Primitives: their frame origin (every coal primitive is centred on it).
    """
    kind = type(shape).__name__
    if kind == "Convex" or hasattr(shape, "points"):
        pts = np.asarray(shape.points(), dtype=np.float64).reshape(-1, 3)
        return pts.mean(axis=0, keepdims=True)
    if hasattr(shape, "vertices"):
        return np.asarray(shape.vertices(), dtype=np.float64).reshape(-1, 3)
    return np.zeros((1, 3))


class ClosedMeshes:
    """The inside test of the pairs (robot body, closed obstacle mesh) (module docstring).

    Args:
        robot: The robot.
        scene: The obstacles.
        pairs: The backend's pair list.
        shapes: The robot bodies the backend measures (``robot.solid_geometry()`` shapes).

    Attributes:
        pairs: Indices (r,) of the pairs tested.
    """

    def __init__(self, robot: Robot, scene: Scene, pairs: tuple[Pair, ...], shapes) -> None:
        self._mesh: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
        for b, o in enumerate(scene.obstacles):
            if o.kind == MESH and o.closed:
                T = _triangles(o)
                M = obstacle_placement(o)
                V = T.reshape(-1, 3)
                self._mesh[b] = (T, V.min(axis=0), V.max(axis=0),
                                 np.asarray(M.rotation, dtype=np.float64),
                                 np.asarray(M.translation, dtype=np.float64))
        idx = [k for k, p in enumerate(pairs) if not p.self_pair and p.b in self._mesh]
        self.pairs = np.array(idx, dtype=np.int64)
        self._g = np.array([pairs[k].a for k in idx], dtype=np.int64)
        self._o = [pairs[k].b for k in idx]
        self._points = [body_points(s) for s in shapes]

    def __bool__(self) -> bool:
        return bool(self.pairs.size)

    @property
    def bodies(self) -> np.ndarray:
        """Robot geometry indices whose placements :meth:`apply` reads."""
        return np.unique(self._g)

    def inside(self, k: int, R: np.ndarray, t: np.ndarray) -> np.ndarray:
        """(m,) True where tested pair number k's body is inside its mesh (or undecided), for
        the body's world rotations R (m, 3, 3) and translations t (m, 3)."""
        T, lo, hi, Ro, to = self._mesh[self._o[k]]
        pts = self._points[int(self._g[k])]  # (c, 3) body frame
        world = np.einsum("mij,cj->mci", R, pts) + t[:, None, :]
        local = (world - to) @ Ro  # Ro^T (x - to), row vectors
        flat = local.reshape(-1, 3)
        out = np.zeros(flat.shape[0], dtype=bool)
        box = np.all((flat >= lo) & (flat <= hi), axis=1)
        if box.any():
            out[box] = inside_solid(flat[box], T)
        return np.asarray(out.reshape(world.shape[0], -1).any(axis=1))

    def apply(self, out: np.ndarray, R: np.ndarray, t: np.ndarray) -> None:
        """Set to :data:`INSIDE`, in place, the positive entries of ``out`` (m, P) whose body is
        inside its closed mesh; R (m, G, 3, 3), t (m, G, 3) the robot bodies' placements (only
        :attr:`bodies` need be filled)."""
        for k, (col, g) in enumerate(zip(self.pairs.tolist(), self._g.tolist())):
            rows = np.flatnonzero(out[:, col] > 0.0)
            if rows.size:
                hit = self.inside(k, R[rows, g], t[rows, g])
                out[rows[hit], col] = INSIDE

    def any_inside(self, R: np.ndarray, t: np.ndarray) -> np.ndarray:
        """(m,) True where some tested body is inside its mesh (collision verdicts)."""
        hit = np.zeros(R.shape[0], dtype=bool)
        for k, g in enumerate(self._g.tolist()):
            hit |= self.inside(k, R[:, g], t[:, g])
        return hit


def _triangles(o) -> np.ndarray:
    """Triangles (F, 3, 3) [m] of a mesh obstacle in its local frame (scale applied)."""
    if o.vertices is not None:
        V = np.asarray(o.vertices, dtype=np.float64).reshape(-1, 3)
        F = np.asarray(o.triangles, dtype=np.int64).reshape(-1, 3)
        return V[F]
    from pathlib import Path

    from ..meshes import load_mesh_file

    V, F = load_mesh_file("<scene>", o.name, Path(o.mesh_file), tuple(o.size))
    return V[F]


__all__ = ["INSIDE", "ClosedMeshes", "body_points", "inside_solid", "winding_numbers"]
