"""The coal backend: Pinocchio's GeometryModel and ``pin.computeDistances``.

Robot geometries and obstacles (attached to the universe joint) share one GeometryModel whose
collision pairs are exactly :func:`~cspace_ompl.distance.base.build_pairs`, in that order, so
``geom_data.distanceResults[k]`` is pair k. coal's GJK/EPA run with tolerances of 1e-9 and
``enable_signed_distance``: for convex primitives a negative result is minus the penetration depth.
For triangle meshes a negative result is not a depth (a mesh is a surface), which
``Pair.depth_exact`` records. Half-spaces (MoveIt planes) and occupancy octrees are coal's
``Halfspace`` and ``OcTree``; pairs an allowed-collision matrix allows are dropped and robots
must carry the scene's attached objects (:mod:`.shapes`).

Solids (:mod:`.base`): robot meshes are measured as their convex hulls
(``robot.solid_geometry()``; ~75x cheaper than the meshes on the UR5), and pairs with a closed
obstacle mesh are completed by the inside test of :mod:`.solids` in every query path (pair
distances, the closest pair, collision verdicts).

Cylinders: coal 3.0.3's EPA over-states penetration depths involving a cylinder (checked against
closed forms and the support-function bound of :mod:`.fcl_`): a sphere of radius 0.1 m centred at
(0.1, 0.05, 0.12) in a cylinder of radius 0.2 m and length 0.4 m is 0.18 m deep, coal says
0.188; over random poses the excess reaches 0.48 m for capsule-cylinder pairs, and coal sometimes
returns -DBL_MAX. An over-stated depth could certify a cell OCCUPIED that contains free
configurations, so pairs with a cylinder (or a cone, same support structure, not measured) get
``depth_exact`` False here: their negative values mean "in collision" only (the project also
never certifies OCCUPIED from coal depths: ``DistanceBackend.trusts_depth``). Their values also
depend on the previous queries (GJK/EPA warm starts): the same configuration evaluated after
different ones gave depths 0.1 m apart. Separation distances of cylinder pairs agree with closed
forms to ~1e-9 m and are kept; other pairs vary by ~1e-9 m with the query history.

Speed (``scripts/bench_distance.py``, Panda, 197 pairs): reading ``min_distance`` by iterating the
Boost.Python vector ``geom_data.distanceResults`` costs ~0.5 us per pair, several times the
distance computation itself (``pin.computeDistances`` ~30 us for all pairs). The backend keeps a
Python list of the result objects (references into that vector, which never reallocates: its
size is fixed by the pair list) and reads them with ``np.fromiter(map(getter, results))``,
~75 ns per pair, which is the floor with these bindings: ``pair_distances_batch`` costs ~1.5x the
bare ``pin.computeDistances`` loop (was ~3.3x). Pairs whose distance cannot change (a robot
geometry no planning joint moves, against an obstacle) are computed once and deactivated.
:meth:`CoalBackend.min_distance_batch` reads only the pair ``pin.computeDistances`` reports as the
closest: ~1.0x.
"""

from __future__ import annotations

import dataclasses
import operator

import numpy as np
import pinocchio as pin

from ..robot import Robot
from ..scene import CYLINDER, Scene
from .base import DistanceBackend
from .shapes import allowed_pairs, check_fitted, coal_shape, obstacle_placement
from .solids import INSIDE, ClosedMeshes
from .tolerances import pair_bounds, pair_tolerances

#: GJK / EPA stopping tolerance handed to coal.
GJK_TOLERANCE = 1e-9

#: Allowance per metre of a pair's span for GJK's relative stopping rule (10 x GJK_TOLERANCE).
GJK_RELATIVE = 10 * GJK_TOLERANCE

#: coal shapes whose penetration depth coal's EPA gets wrong (module docstring).
_EPA_UNRELIABLE = ("Cylinder", "Cone")


class CoalBackend(DistanceBackend):
    """Signed pair distances through Pinocchio + coal.

    ``pair_tolerance`` bounds the difference between coal's answer and the solids' distance on the
    FREE side, per pair; ``tolerance`` is its maximum. Robot meshes are measured as their hulls,
    closed obstacle meshes completed by the inside test (module docstring, Solids).

    Tolerance (:mod:`.tolerances`): tol_p = 1e-6 + 1e-8 S_p + 2^-40 M_p. The 1e-6 m was measured
    against the exact planar backend (below 1e-8 m for primitives at robot scale) and kept two
    orders of magnitude wider; 1e-8 S_p covers GJK's stopping rule, a relative duality gap of
    ``GJK_TOLERANCE`` = 1e-9 (the distance it returns exceeds the true one by at most 1e-9 of
    itself: 1e-7 m at 100 m was measured), with a margin of ten; 2^-40 M_p the rounding of
    coordinates of magnitude M_p (the placements of bodies far from the origin).

    Attributes:
        constant_pairs: Indices of the pairs computed once (no planning joint moves them).
    """

    name = "coal"
    base_tolerance = 1e-6

    def __init__(self, robot: Robot, scene: Scene) -> None:
        check_fitted(robot, scene)
        super().__init__(robot, scene)
        self.pairs = allowed_pairs(self.pairs, robot, scene)
        solid = robot.solid_geometry()
        geoms = robot.geom_model.geometryObjects
        solids = [g.geometry for g in solid.geometryObjects]
        obstacle_shapes = [coal_shape(o) for o in scene.obstacles]
        # Depth flags: coal's EPA is not trusted with cylinders and cones.
        unreliable = [type(g.geometry).__name__ in _EPA_UNRELIABLE for g in geoms]
        pairs = []
        for p in self.pairs:
            bad = unreliable[p.a] or (unreliable[p.b] if p.self_pair
                                      else scene.obstacles[p.b].kind == CYLINDER)
            pairs.append(dataclasses.replace(p, depth_exact=False) if bad and p.depth_exact else p)
        self.pairs = tuple(pairs)
        self.set_tolerances(pair_tolerances(
            pair_bounds(robot, scene, self.pairs, None, obstacle_shapes, solid=True),
            self.base_tolerance, GJK_RELATIVE))
        self.closed = ClosedMeshes(robot, scene, self.pairs, solids)
        self._pool = None  # the broad phase of collision_batch, built on first use
        self._solid, self._obstacle_shapes = solid, obstacle_shapes

    #: Attributes :meth:`_build_model` sets: the coal collision model is built on the first
    #: query, not with the backend (a planner whose closed forms decide every query never needs
    #: it; building it is most of the backend's construction time).
    _MODEL_ATTRIBUTES = frozenset({"geom_model", "geom_data", "data", "_results", "_get",
                                   "constant_pairs", "_constant", "_varying",
                                   "_results_varying"})

    def __getattr__(self, name: str):
        # Called only for attributes not set yet: build the collision model once, then answer.
        if name in CoalBackend._MODEL_ATTRIBUTES and "_solid" in self.__dict__:
            self._build_model()
            return self.__dict__[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def _build_model(self) -> None:
        """The Pinocchio geometry model of the robot's solids, the obstacles and every pair; its
        data, with the distance requests' tolerances; the pairs no planning joint moves,
        computed once."""
        robot, scene = self.robot, self.scene
        gm = pin.GeometryModel(self.__dict__.pop("_solid"))
        gm.removeAllCollisionPairs()
        geoms = robot.geom_model.geometryObjects
        n_robot = len(geoms)
        for o, shape in zip(scene.obstacles, self.__dict__.pop("_obstacle_shapes")):
            gm.addGeometryObject(pin.GeometryObject(f"obstacle:{o.name}", 0, obstacle_placement(o),
                                                    shape))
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
        # Python references to the results (see the module docstring), and their getter.
        self._results = list(self.geom_data.distanceResults)
        self._get = (type(self._results[0]).min_distance.fget if self._results
                     else operator.attrgetter("min_distance"))  # (never called without results)
        # Pairs no planning joint moves: computed once at the fixed configuration.
        moved = [bool(robot.planning_ancestors(g.parentJoint)) for g in geoms]
        self.constant_pairs = np.array(
            [k for k, p in enumerate(self.pairs) if not p.self_pair and not moved[p.a]],
            dtype=np.int64)
        self._constant = np.empty(0)
        self._varying = np.arange(len(self.pairs))
        if self.constant_pairs.size:
            pin.computeDistances(robot.model, self.data, gm, self.geom_data, robot.q_fixed)
            const = np.array([[self._results[k].min_distance for k in range(len(self.pairs))]])
            if self.closed:
                self.closed.apply(const, *self._placements(1))
            self._constant = const[0, self.constant_pairs]
            for k in self.constant_pairs:
                self.geom_data.deactivateCollisionPair(int(k))
            self._varying = np.setdiff1d(self._varying, self.constant_pairs)
            self._results_varying = [self._results[k] for k in self._varying]

    def _placements(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        """Buffers (m, G, 3, 3), (m, G, 3) for the robot bodies' placements that the closed-mesh
        test reads, row 0 filled from the current ``geom_data`` when m == 1."""
        G = len(self.robot.geom_model.geometryObjects)
        R, t = np.zeros((m, G, 3, 3)), np.zeros((m, G, 3))
        if m == 1:
            self._read_placements(R[0], t[0])
        return R, t

    def _read_placements(self, R: np.ndarray, t: np.ndarray) -> None:
        oMg = self.geom_data.oMg
        for g in self.closed.bodies.tolist():
            M = oMg[g]
            R[g], t[g] = M.rotation, M.translation

    def _pair_distances(self, Q: np.ndarray) -> np.ndarray:
        model, data, gm, gd = self.robot.model, self.data, self.geom_model, self.geom_data
        qs = self.robot.to_pin_batch(Q)
        m, P = Q.shape[0], len(self.pairs)
        compute, get, fromiter = pin.computeDistances, self._get, np.fromiter
        closed = bool(self.closed)
        if closed:
            R, t = self._placements(m)
        constant = bool(self.constant_pairs.size)
        results = self._results_varying if constant else self._results
        nv = len(results)
        vals = np.empty((m, nv))
        for k in range(m):
            compute(model, data, gm, gd, qs[k])
            vals[k] = fromiter(map(get, results), np.float64, nv)
            if closed:
                self._read_placements(R[k], t[k])
        out = vals
        if constant:
            out = np.empty((m, P))
            out[:, self._varying] = vals
            out[:, self.constant_pairs] = self._constant
        if closed:
            self.closed.apply(out, R, t)
        return out

    def collision_batch(self, Q: np.ndarray, stop_at_first: bool = False) -> np.ndarray:
        """Collision verdicts (m,) through ``pin.computeCollisions`` (every pair, each stopping
        at contact; the loop stops at the first configuration in collision with
        ``stop_at_first``, the verdicts after it then False).

        About 2x cheaper than a distance query; used by ``ExactDistance.in_collision_batch`` and
        the exact-mode checker. A verdict, not a certificate: certificates always come from
        distances. Pairs no planning joint moves count through their stored distance.
        """
        return self._collisions(Q, stop_at_first, broadphase=False)

    def collision_filter_batch(self, Q: np.ndarray, stop_at_first: bool = False) -> np.ndarray:
        """Fast collision verdicts (m,) for filters, through Pinocchio's broad phase
        (``computeCollisionsInParallel`` over a one-thread ``BroadPhaseManagerPool``: bounding
        volume culling, then coal's test on the rest; several times cheaper than
        :meth:`collision_batch` on cluttered scenes). Not to be trusted as a verdict: it was
        seen to miss every contact of a zero-radius capsule (a planar arm's links) with a box.
        Planning's lazy filter uses it, whose paths are certified from distances afterwards."""
        return self._collisions(Q, stop_at_first, broadphase=True)

    def _collisions(self, Q: np.ndarray, stop_at_first: bool, broadphase: bool) -> np.ndarray:
        Q = np.asarray(Q, dtype=np.float64).reshape(-1, self.robot.n)
        self.queries += Q.shape[0]
        if not self.pairs:
            return np.zeros(Q.shape[0], dtype=bool)
        if self._constant.size and float(self._constant.min()) <= 0.0:
            return np.ones(Q.shape[0], dtype=bool)
        if self._varying.size == 0:
            return np.zeros(Q.shape[0], dtype=bool)
        qs = self.robot.to_pin_batch(Q)
        pool = self._broadphase() if broadphase else None
        if pool is not None:
            out = pin.computeCollisionsInParallel(1, pool, np.asfortranarray(qs.T), True,
                                                  bool(stop_at_first))
            return np.asarray(out, dtype=bool).reshape(Q.shape[0])
        model, data, gm, gd = self.robot.model, self.data, self.geom_model, self.geom_data
        collide = pin.computeCollisions
        # A body inside a closed obstacle mesh touches no triangle: the inside test decides
        # (:mod:`.solids`; computeCollisions has placed the bodies).
        if self.closed:
            R, t = self._placements(1)
        out = np.zeros(Q.shape[0], dtype=bool)
        for k, q in enumerate(qs):
            out[k] = collide(model, data, gm, gd, q, True)
            if not out[k] and self.closed:
                self._read_placements(R[0], t[0])
                out[k] = bool(self.closed.any_inside(R, t)[0])
            if out[k] and stop_at_first:
                break
        return out

    def _broadphase(self):
        """The one-thread broad-phase pool over this backend's geometry and pairs (built on first
        use), or None when an obstacle is an octree, a half-space or a closed mesh (whose inside
        test the broad phase does not make): :meth:`collision_batch`'s loop then serves the
        filter too."""
        if self._pool is None:
            kinds = {type(g.geometry).__name__ for g in self.geom_model.geometryObjects}
            if kinds & {"OcTree", "Halfspace", "Plane"} or self.closed:
                self._pool = False
            else:
                self._pool = pin.BroadPhaseManagerPool_DynamicAABBTreeCollisionManager(
                    self.robot.model, self.geom_model, 1)
        return self._pool or None

    def min_distance_batch(self, Q: np.ndarray) -> np.ndarray:
        """Signed distance [m] (minimum over pairs), (m,), reading one result per configuration.

        ``pin.computeDistances`` returns the index of the pair with the smallest distance, so only
        that result is read (the per-pair reads are what :meth:`pair_distances_batch` pays for).
        Equal to ``pair_distances_batch(Q).min(axis=1)``.
        """
        Q = np.asarray(Q, dtype=np.float64).reshape(-1, self.robot.n)
        self.queries += Q.shape[0]
        if not self.pairs:
            return np.full(Q.shape[0], np.inf)
        model, data, gm, gd = self.robot.model, self.data, self.geom_model, self.geom_data
        qs = self.robot.to_pin_batch(Q)
        out = np.empty(Q.shape[0])
        results, compute = self._results, pin.computeDistances
        floor = float(self._constant.min()) if self._constant.size else np.inf
        if self._varying.size == 0:
            out[:] = floor
            return out
        closed = bool(self.closed)
        if closed:
            R, t = self._placements(Q.shape[0])
        for k in range(Q.shape[0]):
            out[k] = results[compute(model, data, gm, gd, qs[k])].min_distance
            if closed:
                self._read_placements(R[k], t[k])
        if closed:  # a body inside a closed mesh (module docstring of .solids)
            out = np.where(self.closed.any_inside(R, t), np.minimum(out, INSIDE), out)
        return np.minimum(out, floor)
