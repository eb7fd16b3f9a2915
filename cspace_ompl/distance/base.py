"""The distance-backend interface shared by coal, python-fcl and the planar backend.

A backend answers one question, fast and in batches: for configurations Q (m, n) (planning
coordinates), the signed distance [m] of every *pair* the robot can collide in. A pair is a robot
geometry against an obstacle, or two robot geometries (self-collision). Every backend builds the
same pairs in the same order (:func:`build_pairs`), so their answers can be compared entry by entry
and the displacement bounds (:mod:`cspace_ompl.bounds`) can be applied pair by pair.

Sign convention: positive = separation distance; zero = touching; negative = in collision. Where
``Pair.depth_exact`` is True the negative number is minus the true translational penetration depth
of two convex solids; elsewhere (triangle meshes) a negative number only says "in collision" and
nothing downstream may read it as a depth.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ..robot import Robot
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
    """

    a: int
    b: int
    self_pair: bool
    depth_exact: bool
    name: str


def geometry_is_convex(shape) -> bool:
    """True for coal shapes that are convex solids (not triangle soups / BVH models)."""
    return "BVH" not in type(shape).__name__ and "Octree" not in type(shape).__name__ \
        and "HeightField" not in type(shape).__name__


def build_pairs(robot: Robot, scene: Scene) -> tuple[Pair, ...]:
    """Robot-obstacle pairs (geometry-major), then the robot's self-collision pairs."""
    geoms = robot.geom_model.geometryObjects
    convex = [geometry_is_convex(g.geometry) for g in geoms]
    out = []
    for a, g in enumerate(geoms):
        for b, o in enumerate(scene.obstacles):
            out.append(Pair(a, b, False, convex[a] and o.convex, f"{g.name} / {o.name}"))
    for a, b in robot.self_pairs:
        out.append(Pair(a, b, True, convex[a] and convex[b], f"{geoms[a].name} / {geoms[b].name}"))
    return tuple(out)


class DistanceBackend(ABC):
    """Signed distances of every pair, in batches.

    Attributes:
        name: Registry name (``"coal"``, ``"fcl"``, ``"planar"``).
        robot, scene: What the distances are between.
        pairs: The pairs, in the order of the columns returned.
        tolerance: Absolute error bound [m] on each returned distance; certification subtracts it.
    """

    name: str = ""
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
