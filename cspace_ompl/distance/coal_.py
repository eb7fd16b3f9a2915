"""The coal backend: Pinocchio's GeometryModel and ``pin.computeDistances``.

Robot geometries and obstacles (attached to the universe joint) share one GeometryModel whose
collision pairs are exactly :func:`~cspace_ompl.distance.base.build_pairs`, in that order, so
``geom_data.distanceResults[k]`` is pair k. coal's GJK/EPA run with tolerances of 1e-9 and
``enable_signed_distance``: for convex primitives a negative result is minus the penetration depth.
For triangle meshes a negative result is not a depth (a mesh is a surface), which
``Pair.depth_exact`` records.
"""

from __future__ import annotations

import numpy as np

from ..robot import Robot
from ..scene import Scene
from .base import DistanceBackend
from .shapes import coal_shape, obstacle_placement

import pinocchio as pin  # noqa: E402

#: GJK / EPA stopping tolerance handed to coal.
GJK_TOLERANCE = 1e-9


class CoalBackend(DistanceBackend):
    """Signed pair distances through Pinocchio + coal.

    ``tolerance`` (1e-6 m) bounds the difference between coal's answer and the exact distance; it
    was measured against the exact planar backend (tests/test_distance.py) to stay below 1e-8 for
    primitives and is kept two orders of magnitude wider as the certification margin.
    """

    name = "coal"
    tolerance = 1e-6

    def __init__(self, robot: Robot, scene: Scene) -> None:
        super().__init__(robot, scene)
        gm = pin.GeometryModel(robot.geom_model)
        gm.removeAllCollisionPairs()
        n_robot = len(robot.geom_model.geometryObjects)
        for o in scene.obstacles:
            gm.addGeometryObject(pin.GeometryObject(f"obstacle:{o.name}", 0, obstacle_placement(o),
                                                    coal_shape(o)))
        for p in self.pairs:
            b = p.b if p.self_pair else n_robot + p.b
            gm.addCollisionPair(pin.CollisionPair(p.a, b))
        self.geom_model = gm
        self.geom_data = pin.GeometryData(gm)
        for req in self.geom_data.distanceRequests:
            req.gjk_tolerance = GJK_TOLERANCE
            req.epa_tolerance = GJK_TOLERANCE
            req.enable_signed_distance = True
        self.data = robot.model.createData()
        self._results = self.geom_data.distanceResults

    def _pair_distances(self, Q: np.ndarray) -> np.ndarray:
        model, data, gm, gd = self.robot.model, self.data, self.geom_model, self.geom_data
        qs = self.robot.to_pin_batch(Q)
        out = np.empty((Q.shape[0], len(self.pairs)))
        results = self._results
        for k in range(Q.shape[0]):
            pin.computeDistances(model, data, gm, gd, qs[k])
            out[k] = [r.min_distance for r in results]
        return out
