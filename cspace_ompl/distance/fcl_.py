"""The python-fcl backend: an independent second collision library, for cross-checking coal.

Robot geometries (read from the robot's coal ``GeometryModel``) and obstacles are converted to
python-fcl ``CollisionObject`` s once. Per configuration, Pinocchio places the robot geometries
(``oMg = oMi[parentJoint] * placement``), their fcl transforms are updated, and every pair of
:func:`~cspace_ompl.distance.base.build_pairs` is evaluated in that order.

What fcl gives, measured on this machine (python-fcl 0.7.0.11, libccd solver), against closed
forms and the support-function characterisation (1) below (``scripts/bench_distance.py
--accuracy`` repeats the measurement):

* Separated pairs, ``fcl.distance`` without signed distance: closed forms for sphere-sphere,
  sphere-box, sphere-capsule, capsule-capsule and box-box pairs (error ~1e-14 m). Every other pair
  (box-capsule, anything with a cylinder, meshes against primitives) goes through libccd's GJK,
  which stops when its progress stalls, not on a duality gap: it **over-estimates** the distance,
  by up to 6.4e-4 m (3.7 % relative) over 3000 random box-capsule poses, and by 1.7e-2 m for a
  capsule next to a 20 m tall cylinder (a lifted 2-D disk). Over-estimating a distance is the
  unsound direction for a FREE certificate, so no fcl separation is returned unchecked (below).
* ``enable_signed_distance=True`` on a separated pair is worse (GJK even for sphere-sphere, errors
  up to 4e-2 m): the signed query is only made for pairs already found in collision.
* Pairs in collision, signed distance (libccd EPA), spheres, boxes, capsules and cylinders: minus
  the penetration depth, the depth never over-stated by more than 3e-9 m (within the accuracy of
  the reference) and under-stated by at most 1e-6 m, except that EPA fails on some shallow
  contacts and returns a positive value (seen: a sphere-capsule pair 9e-5 m deep). Under-stating
  a depth is the conservative direction. (coal 3.0.3 over-states cylinder depths by up to 0.5 m
  and sometimes returns -DBL_MAX: see :mod:`.coal_`.)
* Triangle meshes in contact: the unsigned query returns -1.0, which is no depth, and sometimes
  an uninitialised value (8.2e-322, with garbage nearest points, for a Panda hand mesh 3.8 mm
  into a sphere): its sign cannot be trusted. So pairs with a mesh (or a coal ``Convex``) first
  ask ``fcl.collide``; in contact they are returned as -1.0, "in collision" only. They have
  ``depth_exact`` False, so nothing reads the number as a depth (fcl's EPA on polytopes was not
  measured either).

The separating-axis check. For convex bodies A, B with support functions
``h_X(n) = max_{x in X} n . x``, every unit vector n gives ::

    lo(n) = -(h_A(n) + h_B(-n)) <= sd(A, B)                                   (1)

(for a in A, b in B: |b - a| >= n . (b - a) >= min_B n . b - max_A n . a = lo(n), so a
separation distance is >= lo(n); when A and B overlap, the penetration depth, the distance from
the origin to the boundary of A - B, is min_n h_{A-B}(n) = min_n (h_A(n) + h_B(-n)) <= -lo(n)).
For a non-convex mesh, h is the support function of its vertices' convex hull, which contains the
mesh, so (1) still bounds the mesh distance from below. The support functions are analytic
(sphere ``r|n|``, box ``sum_i h_i |n_i|``, capsule ``l |n_z| + r|n|``, cylinder
``l |n_z| + r |(n_x, n_y)|``, point sets ``max_v n . v``, plus ``n . t`` for the placement), so
(1) does not depend on fcl; fcl only proposes directions. lo is the best of (1) over, in stages:
fcl's witness direction ``n = (p2 - p1) / |p2 - p1|`` from its nearest points; then the
separating-axis candidates of the pair's straight and flat features (box face normals, capsule
and cylinder axes; n with its component along each axis removed; cross products of an axis of one
body with an axis of the other); then a pattern search over directions that can follow the ridges
of (1) (:meth:`FclBackend._refine`). Each direction is tried with both signs, each is a valid
bound, and a stage runs only for pairs the previous one left short of ``v - T``.

With ``v`` fcl's value and ``T`` = :data:`TOLERANCE` (1e-6 m) the value returned for a pair is

* fcl says separated (``v > 0``) and ``lo >= v - T``, ``lo > 0``: ``v``. Then
  ``v - T <= lo <= sd``: over by at most ``T``, proved.
* fcl says separated, ``0 < lo < v - T``: ``lo`` (GJK over-estimated; lo is a proved lower bound,
  and after the search within 1e-10 m of the exact distance in every case measured: the 3-link arm
  against tall cylinders and boxes, the Panda against coal).
* fcl says separated, ``lo <= 0``: ``min(v, T)``: "not in collision" by fcl's word, and
  ``value - T <= 0`` certifies nothing free (this is also what a mesh nested inside another
  mesh's hull gets: fcl sees two surfaces apart, (1) cannot prove the solids apart).
* fcl says collision, ``depth_exact`` pair: ``min(max(v_signed, lo), 0)`` where ``v_signed`` is the
  EPA signed distance; raising it to ``lo`` only removes depth that (1) says cannot exist (and
  ``lo`` itself if it is positive: (1) proves the pair apart, fcl's contact verdict was wrong).
* fcl says collision, other pair: ``min(v, 0)`` (-1.0 for a mesh), "in collision".

So the FREE side (``sd >= value - T``) is proved for every separated pair, whatever GJK did. The
OCCUPIED side (``sd <= value + T``) would rest on the EPA measurement above (over-statement
<= 3e-9 m against ``T`` = 1e-6 m); by the project's rule (``DistanceBackend.trusts_depth``, False
here as for coal) no iterative depth certifies OCCUPIED anyway, and ``Pair.depth_exact`` only says
that the negative number is fcl's depth estimate. ``FclBackend.clamped`` counts the pair
evaluations where fcl's separation was not confirmed.

Half-spaces (MoveIt planes; python-fcl 0.7 crashes in ``fcl.distance`` on ``Halfspace`` and
``Plane``) are never asked of fcl. For a body A and the half-space B = {x : n . x + d <= 0} (unit
n, world frame) the signed distance is, in closed form, ::

    sd(A, B) = min_{a in A} (n . a + d) = d - h_A(-n)                                     (2)

(a point a is at distance max(n . a + d, 0) from B; a convex A overlapping B must move by
-(min n . a + d) along n to leave it, and no shorter translation does, since every translation t
raises min n . a by at most |t|). For a mesh, h_A is its vertices' support function: the minimum
of a linear function over triangles is attained at a vertex, so (2) is exact for the surface too
(a negative value then only says "in collision"). Octrees (MoveIt's octomap) are python-fcl
``OcTree`` s built from binary OctoMap data; their support points are the hull vertices of their
occupied cells, so (1) bounds the distance to that hull (sound, and loose where the robot reaches
into the hull: there fcl's separation is returned only up to ``T``, which certifies nothing).

Cost (``scripts/bench_distance.py``, Panda ``panda_collision``, 197 pairs): python-fcl's own
queries take ~0.8 ms per configuration from Python; the checks add ~0.6 ms per configuration in
batches of hundreds, several ms for a single configuration (the pattern search is vectorised over
rows, not fast per row). This backend is the cross-check, not the fast path.

Note on python-fcl's ``DistanceRequest``: its ``gjk_solver_type`` argument is passed to the C++
constructor's third parameter, which in fcl 0.7 is ``rel_err``, not the solver type. It is left at
its default 0 here (libccd solver, ``rel_err = 0``).
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass
from typing import Any

import fcl
import numpy as np
import pinocchio as pin

from ..errors import ConfigError
from ..octomap import encode_binary, voxels_to_leaves
from ..robot import Robot
from ..scene import BOX, CAPSULE, CYLINDER, HALFSPACE, MESH, OCTREE, SPHERE, Obstacle, Scene
from .base import DistanceBackend
from .shapes import allowed_pairs, check_fitted, coal_shape, quat_to_matrix
from .solids import ClosedMeshes
from .tolerances import pair_bounds, pair_tolerances

log = logging.getLogger(__name__)

#: Absolute error bound [m] of this backend's distances (see the module docstring).
TOLERANCE = 1e-6


@dataclass(frozen=True)
class FclShape:
    """One body converted for fcl, with its support function.

    A primitive's support function in its own frame is, for a direction m,
    ``h(m) = half . |m| + ball |m| + disk |(m_x, m_y)|`` (componentwise ``|m|`` in the first term):
    sphere ``(0, 0, 0), r, 0``; box ``(hx, hy, hz), 0, 0``; capsule ``(0, 0, l), r, 0``; cylinder
    ``(0, 0, l), 0, r`` (l the half length). A mesh or polytope uses ``max_v m . v`` over its
    vertices.

    Attributes:
        geometry: The python-fcl collision geometry (local frame).
        half: Half extents along the local axes [m] (see above).
        ball: Radius of the ball term [m].
        disk: Radius of the disk term (in the local x-y plane) [m].
        axes: (3,) bool, the local axes that carry straight or flat features (candidate directions).
        points: Vertices (k, 3) [m] of a mesh or convex polytope, else None (an octree: the
            vertices of the convex hull of its occupied cells).
        primitive: True for spheres, boxes, capsules and cylinders (fcl's depth was measured).
        halfspace: (nx, ny, nz, d) of a half-space {x : n . x + d <= 0} (local frame), else None.
    """

    geometry: Any
    half: tuple[float, float, float]
    ball: float
    disk: float
    axes: tuple[bool, bool, bool]
    points: np.ndarray | None
    primitive: bool
    halfspace: tuple[float, float, float, float] | None = None


def _sphere(r: float) -> FclShape:
    return FclShape(fcl.Sphere(r), (0.0, 0.0, 0.0), r, 0.0, (False, False, False), None, True)


def _box(size) -> FclShape:
    hx, hy, hz = (0.5 * float(v) for v in size)
    return FclShape(fcl.Box(*(float(v) for v in size)), (hx, hy, hz), 0.0, 0.0,
                    (True, True, True), None, True)


def _capsule(r: float, length: float) -> FclShape:
    return FclShape(fcl.Capsule(r, length), (0.0, 0.0, 0.5 * length), r, 0.0,
                    (False, False, True), None, True)


def _cylinder(r: float, length: float) -> FclShape:
    return FclShape(fcl.Cylinder(r, length), (0.0, 0.0, 0.5 * length), 0.0, r,
                    (False, False, True), None, True)


def _triangles(shape) -> np.ndarray:
    n = shape.num_tris if hasattr(shape, "num_tris") else shape.num_polygons
    get = shape.tri_indices if hasattr(shape, "tri_indices") else shape.polygons
    tris = np.empty((n, 3), dtype=np.int64)
    for i in range(n):
        t = get(i)
        tris[i] = (t[0], t[1], t[2])
    return tris


def _points_shape(geometry, pts: np.ndarray) -> FclShape:
    return FclShape(geometry, (0.0, 0.0, 0.0), 0.0, 0.0, (False, False, False), pts, False)


def fcl_shape(shape, what: str) -> FclShape:
    """Convert a coal collision geometry to :class:`FclShape`.

    Args:
        shape: coal ``Sphere``, ``Box``, ``Capsule``, ``Cylinder``, ``Convex`` or ``BVHModel*``.
        what: Name used in error messages.

    Raises:
        ConfigError: For other coal shapes, or shapes inflated by a swept-sphere radius.
    """
    kind = type(shape).__name__
    swept = shape.getSweptSphereRadius() if hasattr(shape, "getSweptSphereRadius") else 0.0
    if swept != 0.0:
        raise ConfigError("<robot>", what, f"swept-sphere radius {swept:g} is not supported by fcl")
    if kind == "Sphere":
        return _sphere(shape.radius)
    if kind == "Box":
        return _box(2.0 * np.asarray(shape.halfSide))
    if kind == "Capsule":
        return _capsule(shape.radius, 2.0 * shape.halfLength)
    if kind == "Cylinder":
        return _cylinder(shape.radius, 2.0 * shape.halfLength)
    if kind == "Convex":
        pts = np.array(shape.points(), dtype=np.float64)
        tris = _triangles(shape)
        faces = np.concatenate([np.full((len(tris), 1), 3), tris], axis=1).ravel().tolist()
        return _points_shape(fcl.Convex(pts, len(tris), faces), pts)
    if kind.startswith("BVHModel"):
        pts = np.array(shape.vertices(), dtype=np.float64)
        tris = _triangles(shape)
        mesh = fcl.BVHModel()
        mesh.beginModel(len(tris), len(pts))
        mesh.addSubModel(pts, tris)
        mesh.endModel()
        return _points_shape(mesh, pts)
    raise ConfigError("<robot>", what, f"geometry type {kind} is not supported by the fcl backend; "
                      "valid: Sphere, Box, Capsule, Cylinder, Convex, BVHModel")


def obstacle_fcl_shape(o: Obstacle) -> FclShape:
    """The :class:`FclShape` of an obstacle, in its local frame (sizes as in :class:`Obstacle`)."""
    if o.kind == BOX:
        return _box(o.size)
    if o.kind == SPHERE:
        return _sphere(float(o.size[0]))
    if o.kind == CAPSULE:
        return _capsule(float(o.size[0]), float(o.size[1]))
    if o.kind == CYLINDER:
        return _cylinder(float(o.size[0]), float(o.size[1]))
    if o.kind == MESH:
        return fcl_shape(coal_shape(o), o.name)  # coal loads and scales the file
    if o.kind == HALFSPACE:
        n = np.asarray(o.size[:3], dtype=np.float64)
        return FclShape(fcl.Halfspace(n, -float(o.size[3])), (0.0, 0.0, 0.0), 0.0, 0.0,
                        (False, False, False), None, False,
                        (float(o.size[0]), float(o.size[1]), float(o.size[2]), float(o.size[3])))
    if o.kind == OCTREE:
        return _octree(o)
    raise ConfigError("<scene>", o.name, f"unsupported obstacle type {o.kind!r}")


def _octree(o: Obstacle) -> FclShape:
    """python-fcl's OcTree (built from binary OctoMap data) of an octree obstacle; its support
    points are the hull vertices of the occupied cells' corners (bound (1) then bounds the
    distance to the cells' convex hull, a lower bound of the distance to the cells)."""
    from scipy.spatial import ConvexHull, QhullError

    res = float(o.size[0])
    V = np.asarray(o.voxels, dtype=np.float64).reshape(-1, 4)
    data = encode_binary(voxels_to_leaves(V, res))
    tree = fcl.OcTree(res, data=[b - 256 if b > 127 else b for b in data])
    signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], dtype=float)
    corners = (V[:, None, :3] + 0.5 * V[:, None, 3:4] * signs[None]).reshape(-1, 3)
    try:
        corners = corners[ConvexHull(corners).vertices]
    except QhullError:  # flat or tiny sets: keep every corner (still a valid support)
        corners = np.unique(corners, axis=0)
    return _points_shape(tree, corners)


#: Pattern-search iterations of :meth:`FclBackend._refine` (each halves or doubles the step).
_REFINE_ITERATIONS = 50
#: First and smallest pattern-search step [rad].
_REFINE_FIRST_STEP = 1e-2
_REFINE_MIN_STEP = 1e-5
#: (configuration, pair) rows processed at once by the vectorised bound.
_CHUNK = 4096

#: Candidate directions per pair: fcl's n; per body 3 axes and 3 projections; 9 cross products.
_N_CANDIDATES = 1 + 2 * 6 + 9


class FclBackend(DistanceBackend):
    """Signed pair distances through python-fcl, checked by support functions (module docstring).

    A separation is over-estimated by at most 1e-6 m, by construction (bound (1) of the module
    docstring); penetration depths of primitive pairs were measured never over-stated by more
    than 3e-9 m (not used to certify: ``trusts_depth`` is False). Separations fcl's GJK
    over-estimated are replaced by the proved bound (conservative).

    Solids and scale. Robot meshes are measured as their convex hulls
    (``robot.solid_geometry()``, :mod:`.base`), pairs with a closed obstacle mesh get the inside
    test of :mod:`.solids`, and the tolerance is per pair, T_p = 1e-6 + 2^-40 M_p
    (:mod:`.tolerances`): the rule of the module docstring checks fcl's value against the fixed
    1e-6 m, and the bound (1) itself is computed from coordinates of magnitude at most M_p in a
    few dozen floating-point operations, so it errs by less than 2^-40 M_p: every value returned
    minus T_p is at most the bound (1) in exact arithmetic, hence at most the solids' distance.
    """

    name = "fcl"
    base_tolerance = TOLERANCE

    def __init__(self, robot: Robot, scene: Scene) -> None:
        check_fitted(robot, scene)
        super().__init__(robot, scene)
        self.pairs = allowed_pairs(self.pairs, robot, scene)
        geoms = robot.geom_model.geometryObjects
        n_robot = len(geoms)
        solids = [g.geometry for g in robot.solid_geometry().geometryObjects]
        shapes = [fcl_shape(s, g.name) for s, g in zip(solids, geoms)]
        shapes += [obstacle_fcl_shape(o) for o in scene.obstacles]
        self._shapes = shapes
        self._objects = [fcl.CollisionObject(s.geometry, fcl.Transform()) for s in shapes]
        # World placements of every body: robot geometries are updated per configuration.
        self._R = np.repeat(np.eye(3)[None], len(shapes), axis=0)
        self._t = np.zeros((len(shapes), 3))
        for i, o in enumerate(scene.obstacles):
            R, t = quat_to_matrix(o.quat), np.asarray(o.position, dtype=np.float64)
            self._objects[n_robot + i].setTransform(fcl.Transform(R, t))
            self._R[n_robot + i], self._t[n_robot + i] = R, t
        # Support-function parameters per body.
        self._half = np.array([s.half for s in shapes])
        self._ball = np.array([s.ball for s in shapes])
        self._disk = np.array([s.disk for s in shapes])
        self._axes = np.array([s.axes for s in shapes], dtype=np.float64)  # (G, 3) 0/1 mask
        self._point_bodies = [g for g, s in enumerate(shapes) if s.points is not None]
        # Depth flags: only pairs of primitives keep a certified depth (fcl's EPA was measured
        # on those); meshes and polytopes report collision without a depth.
        pairs = []
        body_a, body_b = [], []
        for p in self.pairs:
            b = p.b if p.self_pair else n_robot + p.b
            body_a.append(p.a)
            body_b.append(b)
            exact = p.depth_exact and shapes[p.a].primitive and (
                shapes[b].primitive or shapes[b].halfspace is not None)
            pairs.append(dataclasses.replace(p, depth_exact=exact) if exact != p.depth_exact else p)
        self.pairs = tuple(pairs)
        self.set_tolerances(pair_tolerances(pair_bounds(robot, scene, self.pairs, solid=True),
                                            self.base_tolerance, 0.0))
        self.closed = ClosedMeshes(robot, scene, self.pairs, solids)
        self._body_a = np.array(body_a, dtype=np.int64)
        self._body_b = np.array(body_b, dtype=np.int64)
        self._exact = [p.depth_exact for p in self.pairs]
        self._exact_mask = np.array(self._exact, dtype=bool)
        self._pair_objects = [(self._objects[a], self._objects[b]) for a, b in zip(body_a, body_b)]
        self._contact_first = [not (shapes[a].primitive and shapes[b].primitive)
                               for a, b in zip(body_a, body_b)]
        # Half-space pairs: closed form (2) of the module docstring, never asked of fcl.
        hs = [k for k, b in enumerate(body_b) if shapes[b].halfspace is not None]
        self._hs_pairs = np.array(hs, dtype=np.int64)
        self._hs_mask = np.zeros(len(self.pairs), dtype=bool)
        self._hs_mask[hs] = True
        self._hs_local = np.array([shapes[body_b[k]].halfspace for k in hs]).reshape(-1, 4)
        self._unsigned = fcl.DistanceRequest(enable_nearest_points=True)
        self._signed = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
        self._geom_data = pin.GeometryData(robot.geom_model)
        self._data = robot.model.createData()
        self._n_robot = n_robot
        #: Pair evaluations whose fcl separation was lowered (not confirmed within the tolerance).
        self.clamped = 0

    # ------------------------------------------------------------------ fcl
    def _place_robot(self, q_pin: np.ndarray) -> None:
        pin.updateGeometryPlacements(self.robot.model, self._data, self.robot.geom_model,
                                     self._geom_data, q_pin)
        for i in range(self._n_robot):
            M = self._geom_data.oMg[i]
            R, t = M.rotation, M.translation
            self._objects[i].setTransform(fcl.Transform(R, t))
            self._R[i], self._t[i] = R, t

    def _raw(self, vals: np.ndarray, dirs: np.ndarray) -> None:
        """fcl's value into vals (P,) and the direction p2 - p1 between its nearest points into
        dirs (P, 3), for the current placement.

        Unsigned query first (closed forms where fcl has them); the signed query (EPA) only for
        ``depth_exact`` pairs found in collision. Pairs with a mesh or polytope ask fcl's contact
        test first: for a mesh in contact ``fcl.distance`` returns -1.0 or, sometimes, an
        uninitialised number (seen: 8.2e-322 for a hand mesh 3.8 mm into a sphere).
        """
        dist, unsigned, signed, exact = fcl.distance, self._unsigned, self._signed, self._exact
        collide, contact_first = fcl.collide, self._contact_first
        hs = self._hs_mask
        if self._hs_pairs.size:
            vals[self._hs_pairs] = self._halfspace_values()
            dirs[self._hs_pairs] = 0.0
        for k, (oa, ob) in enumerate(self._pair_objects):
            if hs[k]:
                continue
            if contact_first[k] and collide(oa, ob, fcl.CollisionRequest(), fcl.CollisionResult()):
                vals[k] = -1.0  # a mesh in contact: "in collision", no depth
                dirs[k] = 0.0
                continue
            res = fcl.DistanceResult()
            d = dist(oa, ob, unsigned, res)
            if d <= 0.0 and exact[k]:
                res = fcl.DistanceResult()
                d = min(dist(oa, ob, signed, res), 0.0)  # never contradict the contact verdict
            vals[k] = d
            p1, p2 = res.nearest_points
            dirs[k] = 0.0 if p1 is None else p2 - p1

    def _halfspace_values(self) -> np.ndarray:
        """Closed form (2) for the half-space pairs at the current placement, (h,)."""
        ga, gb = self._body_a[self._hs_pairs], self._body_b[self._hs_pairs]
        Rb, tb = self._R[gb], self._t[gb]
        n_w = np.einsum("kij,kj->ki", Rb, self._hs_local[:, :3])
        d_w = self._hs_local[:, 3] - np.einsum("ki,ki->k", n_w, tb)
        h = self._support(self._R[ga], self._t[ga], ga, n_w[:, None, :])
        return d_w - h[:, 0, 1]

    # ------------------------------------------------------------------ bound (1)
    def _support(self, R: np.ndarray, t: np.ndarray, g: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Support values (k, C, 2) of bodies g (k,) placed at (R, t) in directions +d and -d."""
        m = d @ R  # rows R^T d: the directions in each body's frame, (k, C, 3)
        tn = (d @ t[:, :, None])[..., 0]
        sym = ((np.abs(m) @ self._half[g][:, :, None])[..., 0]
               + self._ball[g][:, None] * np.sqrt(np.einsum("...j,...j->...", m, m))
               + self._disk[g][:, None] * np.sqrt(m[..., 0] ** 2 + m[..., 1] ** 2))
        h = np.empty(sym.shape + (2,))
        h[..., 0] = tn + sym
        h[..., 1] = sym - tn
        for body in self._point_bodies:  # point sets are not centrally symmetric
            rows = np.flatnonzero(g == body)
            points = self._shapes[body].points
            assert points is not None  # set for every point body
            if rows.size:
                proj = m[rows] @ points.T  # (r, C, V)
                h[rows, :, 0] = tn[rows] + proj.max(axis=2)
                h[rows, :, 1] = -tn[rows] - proj.min(axis=2)
        return h

    def _bounds(self, rows: _Rows, d: np.ndarray) -> np.ndarray:
        """Bound (1) in unit directions d (k, C, 3), best of both signs, (k, C); -inf for zero d."""
        k = len(rows.ga)
        h = self._support(np.concatenate([rows.Ra, rows.Rb]), np.concatenate([rows.ta, rows.tb]),
                          np.concatenate([rows.ga, rows.gb]), np.concatenate([d, d]))
        hA, hB = h[:k], h[k:]
        lo = np.maximum(-(hA[..., 0] + hB[..., 1]), -(hA[..., 1] + hB[..., 0]))
        lo[~np.any(d != 0.0, axis=2)] = -np.inf
        return lo

    def _world_axes(self, R: np.ndarray, g: np.ndarray) -> np.ndarray:
        """World feature axes (k, 3, 3) of bodies g: rows are axes, zero rows for absent ones."""
        return np.swapaxes(R, 1, 2) * self._axes[g][:, :, None]

    def _candidates(self, rows: _Rows, n: np.ndarray) -> np.ndarray:
        """Unit candidate directions (k, C, 3) (zero rows where a candidate degenerates)."""
        k = n.shape[0]
        ax_a = self._world_axes(rows.Ra, rows.ga)
        ax_b = self._world_axes(rows.Rb, rows.gb)
        cand = np.empty((k, _N_CANDIDATES, 3))
        cand[:, 0] = n
        cand[:, 1:4] = ax_a
        cand[:, 4:7] = ax_b
        cand[:, 7:10] = n[:, None, :] - np.einsum("ki,kai->ka", n, ax_a)[:, :, None] * ax_a
        cand[:, 10:13] = n[:, None, :] - np.einsum("ki,kai->ka", n, ax_b)[:, :, None] * ax_b
        cand[:, 13:] = _cross(ax_a[:, :, None, :], ax_b[:, None, :, :]).reshape(k, 9, 3)
        return _unit(cand)

    def _refine(self, rows: _Rows, n: np.ndarray, lo: np.ndarray,
                target: np.ndarray) -> np.ndarray:
        """Raise bound (1) by a pattern search over unit directions, (k,).

        From the best candidate n, try n + step m for the moves m = +-u, +-w (u, w orthonormal to
        n) and +-(a x n)/|a x n| for every feature axis a of the two bodies (these follow the ridges
        of the bound, e.g. the knife edge ``n . z = 0`` of a tall cylinder, which no fixed star of
        moves can climb); keep an improvement and double the step, else halve it; stop at
        ``target``, at a step of :data:`_REFINE_MIN_STEP` or after :data:`_REFINE_ITERATIONS`.
        Every direction tried is a valid bound, so the search only affects tightness.
        """
        n, lo = n.copy(), lo.copy()
        step = np.full(len(n), _REFINE_FIRST_STEP)
        axes = np.concatenate([self._world_axes(rows.Ra, rows.ga),
                               self._world_axes(rows.Rb, rows.gb)], axis=1)  # (k, 6, 3)
        for _ in range(_REFINE_ITERATIONS):
            act = np.flatnonzero((step > _REFINE_MIN_STEP) & (lo < target))
            if not act.size:
                break
            na = n[act]
            e = np.eye(3)[np.argmin(np.abs(na), axis=1)]
            u = _unit(_cross(na, e))
            w = _cross(na, u)
            # a x n keeps n . a: a direction orthogonal to a feature axis (a lateral or edge
            # contact) stays orthogonal to it.
            ridge = _unit(_cross(axes[act], na[:, None, :]))
            moves = np.concatenate([u[:, None], w[:, None], ridge], axis=1)
            moves = np.concatenate([moves, -moves], axis=1)  # (a, 16, 3)
            trial = _unit(na[:, None, :] + step[act][:, None, None] * moves)
            val = self._bounds(rows.take(act), trial)
            j = val.argmax(axis=1)
            v = val[np.arange(len(act)), j]
            up = v > lo[act]
            better = act[up]
            n[better] = trial[np.flatnonzero(up), j[up]]
            lo[better] = v[up]
            step[better] *= 2.0
            step[act[~up]] *= 0.5
        return lo

    def _lower_bounds(self, rows: _Rows, dirs: np.ndarray,
                      target: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Bound (1) of the signed distance of every row, (k,), first two stages.

        fcl's direction first; rows whose bound stays below ``target`` then try every candidate
        (:meth:`_candidates`). Returns the bounds (-inf where no direction exists), the rows still
        below ``target`` and their best directions, for :meth:`_refine`.
        """
        n = _unit(dirs)
        lo = self._bounds(rows, n[:, None, :])[:, 0]
        short = np.flatnonzero(lo < target)
        if not short.size:
            return lo, short, np.zeros((0, 3))
        sub = rows.take(short)
        cand = self._candidates(sub, n[short])
        lo_c = self._bounds(sub, cand)
        best = lo_c.argmax(axis=1)
        lo[short] = np.maximum(lo[short], lo_c[np.arange(len(short)), best])
        still = np.flatnonzero(np.isfinite(lo[short]) & (lo[short] < target[short]))
        return lo, short[still], cand[still, best[still]]

    # ------------------------------------------------------------------ evaluation
    def _pair_distances(self, Q: np.ndarray) -> np.ndarray:
        m, P = Q.shape[0], len(self.pairs)
        qs = self.robot.to_pin_batch(Q)
        vals: np.ndarray = np.empty((m, P))
        dirs: np.ndarray = np.empty((m, P, 3))
        R_all = np.empty((m,) + self._R.shape)
        t_all = np.empty((m,) + self._t.shape)
        for k in range(m):
            self._place_robot(qs[k])
            self._raw(vals[k], dirs[k])
            R_all[k], t_all[k] = self._R, self._t
        vals, dirs = vals.reshape(-1), dirs.reshape(-1, 3)
        T = self.base_tolerance  # the check's own allowance (module docstring, Solids and scale)
        hs = np.tile(self._hs_mask, m)  # closed form (2): exact already
        out = np.where(hs, vals, np.minimum(vals, 0.0))  # else "in collision" only, no depth
        sep = (vals > 0.0) & ~hs
        pen = ~sep & ~hs & np.tile(self._exact_mask, m)
        todo = np.flatnonzero(sep | pen)
        lo = np.full(vals.shape, -np.inf)
        target = np.where(sep, vals - T, -np.inf)

        def rows_of(idx: np.ndarray) -> _Rows:
            cfg, pair = np.divmod(idx, P)
            ga, gb = self._body_a[pair], self._body_b[pair]
            return _Rows(R_all[cfg, ga], t_all[cfg, ga], ga, R_all[cfg, gb], t_all[cfg, gb], gb)

        short_parts: list[np.ndarray] = []
        n_short: list[np.ndarray] = []
        for c in range(0, todo.size, _CHUNK):
            idx = todo[c:c + _CHUNK]
            lo[idx], still, n_best = self._lower_bounds(rows_of(idx), dirs[idx], target[idx])
            short_parts.append(idx[still])
            n_short.append(n_best)
        short = np.concatenate(short_parts) if short_parts else np.zeros(0, dtype=np.int64)
        for c in range(0, short.size, _CHUNK):  # the pattern search, all rows at once
            idx = short[c:c + _CHUNK]
            n0 = np.concatenate(n_short)[c:c + _CHUNK]
            lo[idx] = self._refine(rows_of(idx), n0, lo[idx], target[idx])
        confirmed = sep & (lo > 0.0) & (lo >= vals - T)  # fcl's value, over by <= T
        out[confirmed] = vals[confirmed]
        lowered = sep & (lo > 0.0) & ~confirmed  # fcl over-estimated: the proven bound
        out[lowered] = lo[lowered]
        unproven = sep & (lo <= 0.0)
        out[unproven] = np.minimum(vals[unproven], T)
        # In collision by fcl: its depth, never deeper than (1) allows; if (1) proves the pair
        # apart after all, the proved separation.
        out[pen] = np.where(lo[pen] > 0.0, lo[pen], np.minimum(np.maximum(vals[pen], lo[pen]), 0.0))
        changed = int(np.count_nonzero(lowered | unproven))
        if changed:
            log.debug("fcl: %d of %d separations not confirmed by bound (1)", changed, int(sep.sum()))
        self.clamped += changed
        out = out.reshape(m, P)
        if self.closed:
            self.closed.apply(out, R_all, t_all)
        return out

    def raw_pair_distances(self, q: np.ndarray) -> np.ndarray:
        """fcl's own answers (P,) at planning configuration q, before the separating-axis check.

        For measuring fcl (tests, ``scripts/bench_distance.py``); not for certification.
        """
        P = len(self.pairs)
        vals, dirs = np.empty(P), np.empty((P, 3))
        self._place_robot(self.robot.to_pin(np.asarray(q, dtype=np.float64)))
        self._raw(vals, dirs)
        return vals


@dataclass(frozen=True)
class _Rows:
    """Placements of the two bodies of k (configuration, pair) rows: rotations (k, 3, 3),
    translations (k, 3) and body indices (k,)."""

    Ra: np.ndarray
    ta: np.ndarray
    ga: np.ndarray
    Rb: np.ndarray
    tb: np.ndarray
    gb: np.ndarray

    def take(self, idx: np.ndarray) -> _Rows:
        return _Rows(self.Ra[idx], self.ta[idx], self.ga[idx], self.Rb[idx], self.tb[idx],
                     self.gb[idx])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (broadcasting), without np.cross's overhead."""
    return a[..., _ROLL1] * b[..., _ROLL2] - a[..., _ROLL2] * b[..., _ROLL1]


_ROLL1, _ROLL2 = np.array([1, 2, 0]), np.array([2, 0, 1])


def _unit(v: np.ndarray) -> np.ndarray:
    """v normalised over the last axis; (near-)zero vectors become exactly zero."""
    norm = np.sqrt(np.einsum("...j,...j->...", v, v))
    good = norm > 1e-9
    scale = np.divide(1.0, norm, out=np.zeros_like(norm), where=good)
    return v * scale[..., None]
