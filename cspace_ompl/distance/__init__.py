"""Exact workspace distance between a robot and a scene, through one of several backends.

:class:`ExactDistance` is the object the rest of cspace_ompl talks to: ``distance(q)``,
``in_collision(q)``, per-link distances and the closest pair, each with a batched form over
(m, n) arrays of planning configurations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..robot import Robot
from ..scene import Scene
from .base import DistanceBackend, Pair, build_pairs
from .registry import BACKENDS, default_backend_name, make_backend

__all__ = ["BACKENDS", "ClosestPair", "DistanceBackend", "ExactDistance", "Pair", "build_pairs",
           "default_backend_name", "make_backend"]


@dataclass(frozen=True)
class ClosestPair:
    """The pair that decides the distance at one configuration.

    Attributes:
        distance: Signed distance [m] (negative: in collision).
        link: Robot geometry name.
        other: Obstacle name, or robot geometry name for a self-collision pair.
        self_collision: True for a robot-robot pair.
        depth_exact: True when a negative ``distance`` is a true penetration depth.
    """

    distance: float
    link: str
    other: str
    self_collision: bool
    depth_exact: bool


class ExactDistance:
    """Exact signed distance of a robot to a scene (and to itself).

    Args:
        robot: The robot.
        scene: The obstacles.
        backend: ``"coal"``, ``"fcl"``, ``"planar"`` or None for the robot's default.
    """

    def __init__(self, robot: Robot, scene: Scene, backend: str | None = None) -> None:
        self.robot = robot
        self.scene = scene
        self.backend: DistanceBackend = make_backend(backend, robot, scene)
        self.pairs = self.backend.pairs
        n_geoms = len(robot.geom_model.geometryObjects)
        # link_of_pair[k, g] is True when robot geometry g takes part in pair k.
        self._link_mask = np.zeros((len(self.pairs), n_geoms), dtype=bool)
        for k, p in enumerate(self.pairs):
            self._link_mask[k, p.a] = True
            if p.self_pair:
                self._link_mask[k, p.b] = True

    @property
    def name(self) -> str:
        return self.backend.name

    @property
    def tolerance(self) -> float:
        """Absolute error bound [m] of every pair distance returned: the largest of
        :attr:`pair_tolerance`."""
        return self.backend.tolerance

    @property
    def pair_tolerance(self) -> np.ndarray:
        """(P,) error bound [m] of each pair's distance on the FREE side (it grows with the
        coordinates: :mod:`.tolerances`); what the certificates subtract pair by pair."""
        return self.backend.pair_tolerance

    @property
    def queries(self) -> int:
        """Configurations evaluated by the backend so far."""
        return self.backend.queries

    # --------------------------------------------------------------- batched forms
    def pair_distances_batch(self, Q: np.ndarray) -> np.ndarray:
        """Signed distance [m] of every pair, (m, P)."""
        return self.backend.pair_distances_batch(Q)

    def distance_batch(self, Q: np.ndarray) -> np.ndarray:
        """Signed distance [m] (minimum over pairs), (m,)."""
        return self.backend.min_distance_batch(Q)

    def in_collision_batch(self, Q: np.ndarray, stop_at_first: bool = False) -> np.ndarray:
        """Collision verdicts (m,): True when some pair is at distance <= 0 (touching counts;
        a backend's collision-only fast path may differ on exact contact, a set of measure zero).
        A configuration with a non-finite coordinate, or whose distance is NaN, counts as in
        collision: nothing proves it free. With ``stop_at_first`` the backend may stop at the
        first configuration in collision (use it to ask whether any collides)."""
        Q = np.asarray(Q, dtype=np.float64).reshape(-1, self.robot.n)
        finite = np.all(np.isfinite(Q), axis=1)
        if not finite.all():
            return ~finite | self.backend.collision_batch(np.where(finite[:, None], Q, 0.0))
        return np.asarray(self.backend.collision_batch(Q, stop_at_first), dtype=bool)

    def collision_filter_batch(self, Q: np.ndarray, stop_at_first: bool = False) -> np.ndarray:
        """Fast collision verdicts (m,) for filters whose answers are certified afterwards (the
        backend's ``collision_filter_batch``: may miss contacts; non-finite rows count as
        collisions)."""
        Q = np.asarray(Q, dtype=np.float64).reshape(-1, self.robot.n)
        finite = np.all(np.isfinite(Q), axis=1)
        if not finite.all():
            return ~finite | self.backend.collision_filter_batch(np.where(finite[:, None], Q, 0.0))
        return np.asarray(self.backend.collision_filter_batch(Q, stop_at_first), dtype=bool)

    def link_distances_batch(self, Q: np.ndarray) -> np.ndarray:
        """Per robot geometry: minimum signed distance [m] over the pairs it takes part in, (m, G)."""
        D = self.pair_distances_batch(Q)
        big = np.where(self._link_mask[None, :, :], D[:, :, None], np.inf)
        return big.min(axis=1)

    # --------------------------------------------------------------- single configuration
    def pair_distances(self, q: np.ndarray) -> np.ndarray:
        return self.backend.pair_distances(q)

    def distance(self, q: np.ndarray) -> float:
        """Signed distance [m] at planning configuration q."""
        return float(self.distance_batch(np.asarray(q, dtype=np.float64).reshape(1, -1))[0])

    def in_collision(self, q: np.ndarray) -> bool:
        """True when q is at distance <= 0, has a non-finite coordinate or a NaN distance."""
        q = np.asarray(q, dtype=np.float64)
        return not (bool(np.all(np.isfinite(q))) and self.distance(q) > 0.0)

    def link_distances(self, q: np.ndarray) -> np.ndarray:
        return self.link_distances_batch(np.asarray(q, dtype=np.float64).reshape(1, -1))[0]

    def closest(self, q: np.ndarray) -> ClosestPair | None:
        """The pair with the smallest signed distance at q (None when there are no pairs)."""
        d = self.pair_distances(q)
        if d.size == 0:
            return None
        k = int(np.argmin(d))
        p = self.pairs[k]
        geoms = self.robot.geom_model.geometryObjects
        other = geoms[p.b].name if p.self_pair else self.scene.obstacles[p.b].name
        exact = bool(self.backend.depth_exact[k])
        return ClosestPair(float(d[k]), geoms[p.a].name, other, p.self_pair, exact)
