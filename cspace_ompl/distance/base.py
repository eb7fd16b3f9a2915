"""The distance-backend interface shared by coal, python-fcl and the planar backend.

A backend answers one question, fast and in batches: for configurations Q (m, n) (planning
coordinates), the signed distance [m] of every *pair* the robot can collide in. A pair is a robot
geometry against an obstacle, or two robot geometries (self-collision). Every backend builds the
same pairs in the same order (:func:`build_pairs`), so their answers can be compared entry by entry
and the displacement bounds (:mod:`cspace_ompl.bounds`) can be applied pair by pair.

Sign convention: positive = separation distance; zero = touching; negative = in collision. Where
``Pair.depth_exact`` is True the negative number is minus the true translational penetration depth
of two convex solids; elsewhere (triangle meshes) a negative number only says "in collision" and
nothing downstream may read it as a depth; and where ``Pair.contact_exact`` is False (a robot mesh,
certified as its convex hull) not even that: the hull may overlap where the mesh does not.

What the numbers mean: every body is a *solid*. A robot geometry given as a triangle mesh is
replaced by its convex hull (:meth:`cspace_ompl.robot.Robot.solid_geometry`), which contains the
solid the mesh bounds (every point of a bounded solid lies on a segment between two points of its
boundary, hence in the hull of the boundary), so its distance to anything is at most the solid's.
An obstacle given as a closed mesh is the solid it bounds (:mod:`.solids`: a body wholly inside it
gets a negative value although it is away from the surface); an open mesh is a thin shell, its
surface only. So for every pair, with d_p the separation of the two solids (<= 0 when they
intersect) and tol_p the pair's tolerance (:mod:`.tolerances`),

    d_p >= D_p - tol_p                                                                      (S)

which is all the FREE certificates use (bounds.py, item 3).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ..robot import Robot, per_robot
from ..scene import Scene


@dataclass(frozen=True)
class Pair:
    """A pair of bodies whose distance a backend reports.

    Attributes:
        a: Robot geometry index (into ``robot.geom_model.geometryObjects``).
        b: Obstacle index (into ``scene.obstacles``), or a robot geometry index when ``self_pair``.
        self_pair: True for robot-robot pairs.
            depth_exact: True when both bodies are convex solids, so a negative distance is minus the
            true penetration depth.
        name: ``"<geometry> / <obstacle or geometry>"``, for messages.
        contact_exact: False when a robot body is a mesh certified as its hull: then a negative
            distance does not prove a collision (module docstring).
    """

    a: int
    b: int
    self_pair: bool
    depth_exact: bool
    name: str
    contact_exact: bool = True


def geometry_is_mesh(shape) -> bool:
    """True for coal triangle meshes (BVH models), which the backends certify as their hulls."""
    return "BVH" in type(shape).__name__


def geometry_is_convex(shape) -> bool:
    """True for coal shapes that are convex solids (not triangle soups / BVH models)."""
    return "BVH" not in type(shape).__name__ and "Octree" not in type(shape).__name__ \
        and "HeightField" not in type(shape).__name__


def build_pairs(robot: Robot, scene: Scene) -> tuple[Pair, ...]:
    """Robot-obstacle pairs (geometry-major), then the robot's self-collision pairs."""
    names, convex, mesh, own = per_robot(_GEOMETRY_CACHE, robot, _robot_pairs)
    out = []
    for a, name in enumerate(names):
        for b, o in enumerate(scene.obstacles):
            out.append(Pair(a, b, False, convex[a] and o.convex, f"{name} / {o.name}",
                            not mesh[a]))
    return (*out, *own)


#: :func:`_robot_pairs` of recently used robots.
_GEOMETRY_CACHE: dict[str, tuple] = {}


def _robot_pairs(robot: Robot) -> tuple[tuple[str, ...], tuple[bool, ...], tuple[bool, ...],
                                        tuple[Pair, ...]]:
    """Per robot geometry its name, whether it is convex and whether it is a mesh; and the
    robot's self pairs (what :func:`build_pairs` reads of the robot, read once per robot)."""
    geoms = robot.geom_model.geometryObjects
    names = tuple(g.name for g in geoms)
    convex = tuple(geometry_is_convex(g.geometry) for g in geoms)
    mesh = tuple(geometry_is_mesh(g.geometry) for g in geoms)
    own = tuple(Pair(a, b, True, convex[a] and convex[b], f"{names[a]} / {names[b]}",
                     not (mesh[a] or mesh[b])) for a, b in robot.self_pairs)
    return names, convex, mesh, own


class DistanceBackend(ABC):
    """Signed distances of every pair, in batches.

    Attributes:
        name: Registry name (``"coal"``, ``"fcl"``, ``"planar"``).
        robot, scene: What the distances are between.
        pairs: The pairs, in the order of the columns returned.
        pair_tolerance: (P,) tol_p [m]: the bound (S) of the module docstring, per pair, scaled
            with the coordinates (:mod:`.tolerances`); the certificates subtract it.
        tolerance: max_p tol_p [m] (the backend's base allowance when there are no pairs): an
            upper bound on the error of every pair distance returned.
    """

    name: str = ""
    #: The backend's allowance [m] at robot scale (the ``base`` of :mod:`.tolerances`).
    base_tolerance: float = 0.0
    tolerance: float = 0.0
    #: True when the backend's negative distances for convex pairs are exact penetration depths
    #: (analytic). Iterative EPA depths are not: coal 3.0.3 was measured returning -10.02 m for a
    #: capsule crossing a tall cylinder whose true depth is 0.06 m, so coal and fcl depths are never
    #: used to certify OCCUPIED; only the planar backend's closed-form depths are.
    trusts_depth: bool = False

    def __init__(self, robot: Robot, scene: Scene) -> None:
        self.robot = robot
        self.scene = scene
        self.pairs = build_pairs(robot, scene)
        self.queries = 0  # configurations evaluated so far (distance queries)
        self.pair_tolerance = np.zeros(0)
        self.tolerance = self.base_tolerance

    def set_tolerances(self, tol: np.ndarray) -> None:
        """Install the per-pair tolerances (P,) [m] (after the pair list is final) and their
        maximum as ``tolerance``; refuse a scale without room (:func:`.tolerances.check_room`)."""
        from .tolerances import check_room

        tol = np.asarray(tol, dtype=np.float64).reshape(len(self.pairs))
        check_room(self.robot, self.scene, tol)
        self.pair_tolerance = tol
        self.tolerance = float(tol.max()) if tol.size else float(self.base_tolerance)

    @abstractmethod
    def _pair_distances(self, Q: np.ndarray) -> np.ndarray:
        """Signed distances (m, P) for planning configurations Q (m, n)."""

    def pair_distances_batch(self, Q: np.ndarray) -> np.ndarray:
        """Signed distance [m] of every pair, (m, P), for configurations Q (m, n)."""
        Q = np.asarray(Q, dtype=np.float64).reshape(-1, self.robot.n)
        self.queries += Q.shape[0]
        if not self.pairs:
            return np.full((Q.shape[0], 0), np.inf)
        return self._pair_distances(Q)

    def min_distance_batch(self, Q: np.ndarray) -> np.ndarray:
        """Signed distance [m] (minimum over pairs), (m,). Backends that can read the minimum
        alone override this."""
        D = self.pair_distances_batch(Q)
        return D.min(axis=1) if D.shape[1] else np.full(D.shape[0], np.inf)

    def collision_batch(self, Q: np.ndarray, stop_at_first: bool = False) -> np.ndarray:
        """Collision verdicts (m,): some pair at distance <= 0 (NaN counts as a collision).
        Backends with a cheaper collision-only test override this; ``stop_at_first`` lets them
        stop at the first configuration in collision (the verdicts after it are then False)."""
        return ~(self.min_distance_batch(Q) > 0.0)

    def collision_filter_batch(self, Q: np.ndarray, stop_at_first: bool = False) -> np.ndarray:
        """Collision verdicts (m,) for filters that never certify (a planner's cheap motion
        check): backends may answer faster and less reliably than :meth:`collision_batch`; by
        default the same."""
        return self.collision_batch(Q, stop_at_first)

    def pair_distances(self, q: np.ndarray) -> np.ndarray:
        """Signed distance [m] of every pair, (P,), at one configuration q (n,)."""
        return self.pair_distances_batch(np.asarray(q, dtype=np.float64).reshape(1, -1))[0]

    @property
    def depth_exact(self) -> np.ndarray:
        """(P,) mask: negative distances of these pairs are true penetration depths."""
        return np.array([p.depth_exact and self.trusts_depth for p in self.pairs], dtype=bool)

    @property
    def contact_exact(self) -> np.ndarray:
        """(P,) mask: a distance below -tol_p of these pairs proves the solids intersect."""
        return np.array([p.contact_exact for p in self.pairs], dtype=bool)
