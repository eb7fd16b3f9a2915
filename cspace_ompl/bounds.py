"""Displacement bounds: how far any point of a robot body can move while q ranges over a cell.

This module is the soundness core of cspace_ompl. Everything certified (FREE and OCCUPIED cells,
free regions around samples, certified segments) is one distance query plus one of these bounds.
Each bound is derived in the docstring of the function that applies it, inequalities written out;
``docs/bounds.md`` is generated from those docstrings by ``scripts/make_bounds_doc.py``.

Notation. Planning joints j = 1..n (revolute and continuous: angles [rad]; prismatic: positions
[m]). Robot geometries (bodies) g, each rigidly attached to one Pinocchio joint k(g), its parent
joint; obstacles o. A *pair* p is a robot-obstacle pair (g, o) or a self pair (g, h); the distance
backends return its signed distance d_p(q) [m] (negative: minus the penetration depth, where the
pair is two convex solids) up to an error tol_p [m] on the FREE side: d_p >= D_p - tol_p for the
*solids* (meshes included: item 5), with tol_p growing with the coordinates (item 5). For a
planning configuration q, p_g(x, q) is the world position of the body point x. A *cell* is a box
Box(c, delta) = {q : |q_j - c_j| <= delta_j for every j} with centre c and half-widths
delta_j >= 0; a *segment* is the straight line from q_a to q_b. R[g, j] is the per-joint radius
(item 1) and B_p(dq) pair p's displacement bound for the joint offsets |dq| (item 2).

Index. Other docstrings cite these as "bounds.py, item N"; each proof is in the docstring named.

1. Per-joint radii R[g, j]: along a straight motion dq every point of g moves by at most
   sum_j R[g, j] |dq_j|. Proof: :func:`joint_radii`; the prismatic travel and its margin beyond
   the limits: :func:`_prismatic_travel`; the body radius: :func:`bounding_radius`.
2. Pair displacement bounds B_p (``link``, ``joint``, ``global``; self pairs):
   :func:`_pair_coefficients` and :meth:`DisplacementBound.pair_bounds`.
3. Certificates: FREE and OCCUPIED cells, :func:`classify_cells`; a free straight segment
   (SEGMENT), :func:`certify_segment_pairs`.
4. Local radii (the ``link`` kind refined around a configuration): :class:`LocalRadii` (the
   claim, its proof, two centres), its hulls (:func:`hull_points`), the pieces its constructor
   prepares (:func:`_anchor_frames`, :func:`_hull_matrix`, :func:`_axis_bases`,
   :func:`_fp_allowance`, :class:`_LinkPairRule`), the sum over the joints below
   (:meth:`LocalRadii.below_sum`), and the radii of weighted-L1 balls
   (:meth:`LocalRadii.ball_radii`, the covering's local FREE balls). Cells use them where the
   configuration-free bound leaves them UNKNOWN (``maps/cells.py``, ``Certifier``).
5. What the distances mean: solids (robot meshes as their hulls,
   ``cspace_ompl.robot.Robot.solid_geometry``; closed obstacle meshes with an inside test,
   ``cspace_ompl/distance/solids.py``) and tolerances that scale with the coordinates
   (``cspace_ompl/distance/tolerances.py``).

Applied elsewhere: the certified segment check, ``cspace_ompl/segment.py``
(:func:`~cspace_ompl.segment.certify_segment`, steps 0-5); the FREE and OCCUPIED balls of sample
coverings (module docstring of ``cspace_ompl/maps/covering.py``); witness depths
(``cspace_ompl/distance/witness.py``).

Not claimed. A sample covering used as an *outer* approximation is only one when every free
configuration lies within the covering radius of a sample (the samples' dispersion in the free
space is at most that radius), which finitely many samples cannot show: outer coverings are
heuristic and reported as such. The volume fractions of coverings are Monte Carlo estimates (each
label is exact; the volume of a union of balls is estimated).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .distance.base import Pair
from .distance.batch_fk import batch_kinematics
from .errors import ConfigError
from .robot import PRISMATIC, Robot, per_robot

BOUND_KINDS = ("global", "joint", "link")

UNKNOWN, FREE, OCCUPIED = 0, 1, 2

#: Whether ``link`` bounds carry local radii (item 4) when :meth:`DisplacementBound.build` is not
#: told: True, False, or None for :func:`local_radii_pay` (the default). The certified segment
#: check uses them when present. Sound either way: only the cost changes. Measured with
#: scripts/bench_local_bounds.py: a forward kinematics and the radii cost about one Panda
#: capsule distance query (~90 us), so they do not pay for primitive robots, but they save
#: 15-30 % of the queries of a mesh robot (UR5: ~6 ms per query).
LOCAL_RADII_DEFAULT: bool | None = None

#: Geometry types with closed-form (cheap) distances; anything else (BVH meshes, convex
#: polytopes) makes local radii worth their forward kinematics.
_PRIMITIVES = frozenset({"Sphere", "Capsule", "Box", "Cylinder", "Cone", "Ellipsoid"})


def local_radii_pay(robot: Robot) -> bool:
    """True when some robot geometry is a mesh: its distance queries cost milliseconds, against
    some 100 us for the local radii's forward kinematics (see :data:`LOCAL_RADII_DEFAULT`)."""
    return any(type(g.geometry).__name__ not in _PRIMITIVES
               for g in robot.geom_model.geometryObjects)


def bounding_radius(shape) -> float:
    """r = sup_{x in shape} |x| [m]: radius of the ball about the geometry's frame origin holding it.

    Exact for spheres (r), capsules (r + half length), boxes (half diagonal), cylinders and cones
    (hypot(r, half length)) and ellipsoids (largest radius). For triangle meshes and convex
    polytopes every point is a convex combination of vertices and |.| is convex, so the supremum
    is the largest vertex norm.
    """
    kind = type(shape).__name__
    if kind == "Sphere":
        return float(shape.radius)
    if kind == "Capsule":
        return float(shape.radius + shape.halfLength)
    if kind == "Box":
        return float(np.linalg.norm(np.asarray(shape.halfSide)))
    if kind in ("Cylinder", "Cone"):
        return float(math.hypot(shape.radius, shape.halfLength))
    if kind == "Ellipsoid":
        return float(np.max(np.asarray(shape.radii)))
    if hasattr(shape, "vertices"):
        # Every point of a triangle mesh or convex polytope is a convex combination of vertices,
        # and |.| is convex, so the supremum is attained at a vertex.
        v = np.asarray(shape.vertices())
        return float(np.max(np.linalg.norm(v, axis=1))) if v.size else 0.0
    raise ConfigError("<robot>", kind, "no bounding radius known for this geometry type")


#: joint_radii of recently used robots, by content hash (computing them loops over every body's
#: chain in Python: milliseconds for the Panda, paid once per robot rather than per plan).
_RADII_CACHE: dict[str, np.ndarray] = {}


def _cached_joint_radii(robot: Robot) -> np.ndarray:
    """:func:`joint_radii`, remembered per robot (:func:`~cspace_ompl.robot.per_robot`; a
    read-only array)."""
    return per_robot(_RADII_CACHE, robot, _read_only_joint_radii)


def _read_only_joint_radii(robot: Robot) -> np.ndarray:
    R = joint_radii(robot)
    R.setflags(write=False)
    return R


def joint_radii(robot: Robot) -> np.ndarray:
    """Item 1: the per-joint radii R[g, j], (G, n), for every robot geometry and planning joint.

    R[g, j] [m/rad] bounds the distance of geometry g's points to joint j's axis over every
    configuration whose prismatic joints are within their travel (:func:`_prismatic_travel`), for
    revolute and continuous j; R[g, j] = 1 [m/m] for a prismatic j moving g; R[g, j] = 0 when j
    does not move g.

    Claim. Along any straight C-space motion from q' to q (prismatic joints within their travel),
    every point x of g satisfies

        |p_g(x, q) - p_g(x, q')| <= sum_j R[g, j] |q_j - q'_j|.

    Proof. Along q(t) the point moves with velocity sum_j J_j(x, q) qdot_j. For a revolute joint
    J_j = u_j x (p - o_j) (u_j the unit axis, o_j a point on it), of norm dist(p, axis_j) <=
    R[g, j]; for a prismatic joint J_j is the unit axis, of norm 1; a joint that does not move g
    has J_j = 0. Integrating the speed along the straight motion gives the claim.

    Bounding dist(p, axis_j), revolute j. Let k = k(g) and j = m_0, m_1, ..., m_r = k the chain of
    joints from j down to k (Pinocchio ``supports``). The vector from o_j (joint j's frame origin)
    to p is the sum of the hops t_{m_1}, ..., t_{m_r} (joint placement translations, rotated by
    whatever the intermediate joints do; each has a fixed length), the travel s_m of the prismatic
    joints m of the chain (|s_m| <= travel_m), and finally t_g + R_g x (the geometry placement and
    the point in the geometry frame). dist(p, axis_j) = |P_j (p - o_j)| with P_j the projection
    orthogonal to the axis; P_j is a seminorm, so the triangle inequality splits the sum. The
    first vector (t_{m_1}, or t_g when j = k) is fixed in joint j's own frame, where the axis is
    fixed too, so its term is exactly |P_j t_first|; every later term is bounded by its full
    length. Hence

        R[g, j] = |P_j t_first| + sum_{later hops} |t_m| + sum_{prismatic m in chain} travel_m
                  + |t_g| (when j != k) + r_g,

    with r_g = sup_{x in g} |x| the body's bounding radius about its own frame origin
    (:func:`bounding_radius`).

    Example: the planar 2R arm (``configs/robots/planar_2r.yaml``, segments of length
    l1 = 1.0 m and l2 = 0.7 m) gets R[link1, 1] = l1, R[link2, 1] = l1 + l2, R[link2, 2] = l2.
    In the Euclidean joint metric its single Lipschitz constant is therefore
    |(l1 + l2, l2)|_2 = sqrt((l1 + l2)^2 + l2^2) = 1.838 m/rad (reached with the arm stretched),
    not l1 + l2 = 1.7, which is the constant of the L1 joint metric.
    """
    model = robot.model
    geoms = robot.geom_model.geometryObjects
    planning_by_id = {p.joint_id: col for col, p in enumerate(robot.planning_joints)}
    travel = _prismatic_travel(robot)
    R = np.zeros((len(geoms), robot.n))
    for g_idx, g in enumerate(geoms):
        k = g.parentJoint
        chain = list(model.supports[k])  # universe, ..., k
        r_g = bounding_radius(g.geometry)
        t_g = np.asarray(g.placement.translation, dtype=np.float64)
        for pos, jid in enumerate(chain):
            if jid not in planning_by_id:
                continue
            col = planning_by_id[jid]
            pj = robot.planning_joints[col]
            if pj.kind == PRISMATIC:
                R[g_idx, col] = 1.0
                continue
            axis = np.asarray(pj.axis)
            below = chain[pos + 1:]  # joints strictly between j and the body, down to k
            first = (np.asarray(model.jointPlacements[below[0]].translation)
                     if below else t_g)
            total = float(np.linalg.norm(first - axis * float(first @ axis)))
            if below:
                total += sum(float(np.linalg.norm(model.jointPlacements[m].translation))
                             for m in below[1:])
                total += float(np.linalg.norm(t_g))
            total += sum(travel.get(m, 0.0) for m in below)
            total += r_g
            R[g_idx, col] = total
    return R


def _prismatic_travel(robot: Robot) -> dict[int, float]:
    """travel_m [m], the largest |position| of every prismatic joint m, for :func:`joint_radii`.

    A fixed prismatic joint: |its value|. A planning prismatic joint:
    travel_m = max(|lower|, |upper|) + 1e-6 (upper - lower) + 1e-12, so item 1 holds for
    positions up to that margin beyond the limits, which covers the grid's inflated boundary
    cells and lookups (``maps/grid.py``: at most 5e-7 (upper - lower) beyond) and the 1e-12 that
    configuration checks allow. Beyond it the radius can be exceeded (a slider pulled out along a
    spinning link), so nothing may certify configurations farther out: the certified segment
    check refuses them (``segment.py``, step 0) and the maps answer UNKNOWN there.
    """
    model = robot.model
    planning = {p.joint_id: p for p in robot.planning_joints}
    out: dict[int, float] = {}
    for jid in range(1, model.njoints):
        if "JointModelP" not in model.joints[jid].shortname():
            continue
        iq = model.idx_qs[jid]
        if jid in planning:
            p = planning[jid]
            out[jid] = max(abs(p.lower), abs(p.upper)) + 1e-6 * (p.upper - p.lower) + 1e-12
        else:
            out[jid] = abs(float(robot.q_fixed[iq]))
    return out


#: Floating-point allowance of :class:`LocalRadii` [m per m of the coordinates involved].
_LOCAL_FP_SLACK = 1e-9


def hull_points(shape) -> tuple[np.ndarray, float]:
    """(K, e): points K (k, 3) [m] and a radius e [m] with shape inside conv(K) + ball(e).

    In the geometry's own frame, for the axis distances A of item 4 (:class:`LocalRadii`).
    Sphere: {0} and its radius. Capsule, cylinder, cone: the axis segment's ends {+-h e_z} and
    the radius r (every point lies within r of the axis segment). Box: its 8 corners and 0.
    Ellipsoid: {0} and its largest radius. Triangle meshes and convex polytopes: the 8 corners
    of their vertices' bounding box and 0 (every point is a convex combination of vertices, all
    inside that box). Any other shape: {0} and :func:`bounding_radius`.
    """
    kind = type(shape).__name__
    if kind == "Sphere":
        return np.zeros((1, 3)), float(shape.radius)
    if kind in ("Capsule", "Cylinder", "Cone"):
        h = float(shape.halfLength)
        return np.array([[0.0, 0.0, -h], [0.0, 0.0, h]]), float(shape.radius)
    if kind == "Box":
        hs = np.asarray(shape.halfSide, dtype=np.float64)
        signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], dtype=float)
        return signs * hs, 0.0
    if kind == "Ellipsoid":
        return np.zeros((1, 3)), float(np.max(np.asarray(shape.radii)))
    if hasattr(shape, "vertices"):
        v = np.asarray(shape.vertices(), dtype=np.float64)
        if v.size == 0:
            return np.zeros((1, 3)), 0.0
        lo, hi = v.min(axis=0), v.max(axis=0)
        corners = np.array([[(lo, hi)[a][0], (lo, hi)[b][1], (lo, hi)[c][2]]
                            for a in (0, 1) for b in (0, 1) for c in (0, 1)])
        return corners, 0.0
    return np.zeros((1, 3)), bounding_radius(shape)


class LocalRadii:
    """Item 4: configuration-local joint radii Rl[g, j] over a region around a centre c.

    R[g, j] (item 1) holds over every configuration; over a small region a much smaller number
    does. Two steps, so that callers can reuse the configuration-dependent part:
    :meth:`axis_distances` (one forward kinematics per centre: A[g, j](c)) and :meth:`radii` (the
    refinement passes with the offsets dq); :meth:`pair_bounds` applies item 2's ``link`` rule to
    the result. Vectorised over configurations; about 50-100 us per call on the Panda (numpy
    overhead dominates), which is why :data:`LOCAL_RADII_DEFAULT` keeps them for robots whose
    distance queries cost far more.

    Region. A convex set Q of configurations within the joint limits (where R holds, item 1),
    containing a centre c and contained in the box Box(c, dq) = {q : |q_k - c_k| <= dq_k for every
    k} (planning coordinates, continuous joints unwrapped: forward kinematics only reads cos and
    sin of them); for a cell, Q is the cell itself, Box(c, delta). For body g and planning joint j
    let below_g(j) be the planning joints of g's chain strictly distal to j: from j (exclusive)
    down to g's parent joint (inclusive; prismatic ones included); non-planning joints are held at
    their fixed values and never move. Let A[g, j](c) >= sup_{x in g} dist(p_g(x, c), axis_j(c))
    (:meth:`axis_distances`). Passes: rho^0 = R and, for revolute j,

        rho^{i+1}[g, j] = min(rho^i[g, j], A[g, j](c) + sum_{k in below_g(j)} rho^i[g, k] dq_k),

    other entries unchanged (1 for prismatic joints moving g, 0 for joints not moving g).

    Claim. If every rho^i[g, k] bounds dist(p_g(x, q), axis_k(q)) for all x in g and q in Q, so
    does every rho^{i+1}[g, j]. (rho^0 = R does, item 1; so every pass is valid, each at least as
    tight as the one before; after as many passes as g's chain is deep they are the distal-first
    recursion Rl[g, j] = min(R[g, j], A[g, j](c) + sum_k Rl[g, k] dq_k).)

    Proof. Let F_j(q) be joint j's frame in the world (after j's own motion) and
    y(x, q) = F_j(q)^{-1} p_g(x, q) the point in that frame. There the axis is the fixed line
    through the origin along u_j (the joint's own rotation maps it onto itself), and rigid motions
    preserve distances, so dist(p_g(x, q), axis_j(q)) = |P_j y(x, q)| with P_j the projection
    orthogonal to u_j. y is the product of the placements and joint motions of below_g(j), then
    the geometry placement, applied to x: a shorter kinematic chain rooted at frame j, depending
    on the coordinates of below_g(j) only (j's own coordinate and the joints above j only move
    frame j itself). Its joint axes are the world axes mapped by the same rigid motion
    F_j(q)^{-1}, so the speed of y due to joint k is dist(p_g(x, q), axis_k(q)) <= rho^i[g, k]
    for revolute k and 1 = rho^i[g, k] for prismatic k, exactly as in item 1. The straight path
    from c to q stays in the convex Q, so integrating the speed gives
    |y(x, q) - y(x, c)| <= sum_{k in below_g(j)} rho^i[g, k] |q_k - c_k|, and since P_j is linear
    with |P_j v| <= |v|,

        |P_j y(x, q)| <= |P_j y(x, c)| + sum_k rho^i[g, k] dq_k <= A[g, j](c) + sum_k rho^i[g, k] dq_k.

    rho^i[g, j] bounds the same quantity, hence the min.

    Consequences. Every rule of items 1-3 reads R only through a bound on dist(p, axis_j) along a
    straight motion from the centre to a configuration of the cell: item 1's integration, item 2's
    self pairs (the configuration with the shared joints set back to c is still in the box: each
    of its coordinates is one of c's or q's), the FREE, OCCUPIED and witness certificates. So Rl
    replaces R in all of them for a cell Box(c, delta), with A(c) and dq = delta.

    Two centres. If Q contains c0 and c1 and lies in Box(c0, dq) and in Box(c1, dq), running the
    claim on Q from both centres bounds dist(p, axis_j) on Q by A(c0) + sum rho dq and by
    A(c1) + sum rho dq: the claim holds with A = min(A(c0), A(c1)). A segment piece uses its two
    evaluated ends (``segment.py``, step 2b).

    ``global`` and ``joint`` keep their configuration-free meaning (items 1-2); only ``link``
    bounds carry local radii (:attr:`DisplacementBound.local`), and Rl <= R elementwise, so a
    local link bound is never looser than the link bound.

    Args:
        robot: The robot.
        R: Its global radii (G, n) from :func:`joint_radii`.
        pairs: The pair list that :meth:`pair_bounds` answers for.
        passes: Refinement passes of :meth:`radii` (every pass is a valid bound, and the chain's
            depth of passes reaches the exact recursion).
    """

    def __init__(self, robot: Robot, R: np.ndarray, pairs: tuple[Pair, ...] = (),
                 passes: int = 2) -> None:
        self.robot = robot
        self.R = np.asarray(R, dtype=np.float64)
        self.passes = int(passes)
        if self.passes < 1:
            raise ValueError(f"passes must be at least 1, got {passes}")
        self._fk = batch_kinematics(robot)
        G, n = self.R.shape
        self._G, self._n = G, n
        pjs = robot.planning_joints
        revolute = np.array([p.kind != PRISMATIC for p in pjs], dtype=bool)
        jid = np.array([p.joint_id for p in pjs], dtype=int)
        self._frames, self._pslot, self._jslot, placements = _anchor_frames(robot, jid)
        hulls = [hull_points(g.geometry) for g in robot.geom_model.geometryObjects]
        self._pts, self._Zbd = _hull_matrix(hulls, placements, self._pslot, len(self._frames) + 1)
        self._K = self._pts.shape[2]
        e = np.array([h[1] for h in hulls], dtype=np.float64)
        self._basis = _axis_bases(np.array([p.axis for p in pjs], dtype=np.float64).reshape(n, 3))
        self._eye = np.eye(4)
        self._fp = _fp_allowance(robot, self._pts, e)
        # Added to the hull distances: e_g + fp; +inf on prismatic columns so that
        # min(R, A + S) keeps R = 1 there. Revolute joints that do not move g have R = 0.
        self._add = np.where(revolute[None, :], e[:, None] + self._fp, np.inf)
        # The column order of increasing joint id, for below_sum.
        self._order = np.argsort(jid, kind="stable")
        self._sorted = bool(np.all(self._order == np.arange(n)))
        self._unorder = np.argsort(self._order)
        self._rule = _LinkPairRule.build(self.R > 0, pairs)
        # ball_radii: 1 where a column has planning joints below it in the geometry's chain
        # (below_sum of the "moves" mask counts them).
        self._has_below = (self.below_sum((self.R > 0).astype(np.float64)) > 0).astype(np.float64)

    def axis_distances(self, C: np.ndarray) -> np.ndarray:
        """A[g, j](c) [m], (m, G, n): a bound on sup_{x in g} dist(p_g(x, c), axis_j(c)).

        One forward kinematics per configuration: the world hull points of every body
        (:func:`_hull_matrix`, one matrix product for all) and their distances to every axis in
        the plane orthogonal to it (:func:`_axis_bases`). Each distance to a line is convex and
        1-Lipschitz, so the largest over a body's hull points K_g plus its radius e_g bounds the
        distance of every point of conv(K_g) + ball(e_g), which holds the body
        (:func:`hull_points`). Includes the floating-point allowance (:func:`_fp_allowance`);
        +inf on prismatic joints (whose radius stays 1).
        """
        C = np.asarray(C, dtype=np.float64).reshape(-1, self._n)
        m, G, n, K = C.shape[0], self._G, self._n, self._K
        H = np.empty((m, len(self._frames) + 1, 4, 4))
        H[:, 0] = self._eye
        # The planning joints' world frames in increasing joint id (the slots of
        # _anchor_frames), all configurations at once (:mod:`.distance.batch_fk`: within
        # 96 (depth + 1) eps (1 + reach) of the exact frames, far inside _fp_allowance; the
        # last row is exactly (0, 0, 0, 1)).
        H[:, 1:] = self._fk.frames(C).transpose(1, 0, 2, 3)
        # Every world hull point, homogeneous: (m, 4, G K) (the last row is exactly 1); one
        # product per configuration, so that a configuration's answer does not depend on the
        # batch it comes in (one (4 m, .) product lets BLAS round rows by their position).
        Ph = np.matmul(H.transpose(0, 2, 1, 3).reshape(m, 4, -1), self._Zbd)
        # Coordinates in the plane orthogonal to each axis: (R_j B_j)^T (p - o_j), as one
        # (2 n, 4) matrix per configuration acting on homogeneous points.
        Hj = H[:, self._jslot]
        RB = np.matmul(Hj[:, :, :3, :3], self._basis)  # (m, n, 3, 2)
        Mh = np.empty((m, n, 2, 4))
        Mh[:, :, :, :3] = RB.transpose(0, 1, 3, 2)
        Mh[:, :, :, 3] = -np.einsum("mnba,mnb->mna", RB, Hj[:, :, :3, 3])
        perp = np.matmul(Mh.reshape(m, 2 * n, 4), Ph).reshape(m, n, 2, G * K)
        d2 = np.einsum("mnag,mnag->mng", perp, perp).reshape(m, n, G, K).max(axis=3)
        return np.sqrt(d2).transpose(0, 2, 1) + self._add

    def below_sum(self, X: np.ndarray) -> np.ndarray:
        """S[..., g, j] = sum over k in below_g(j) of X[..., g, k], for X (..., G, n) that is
        zero wherever joint k does not move geometry g.

        Pinocchio numbers a parent joint before its children, so in the order of increasing joint
        id the planning joints of g's chain after j are exactly below_g(j) when j is in the chain;
        when it is not, R[g, j] = 0 and so Rl[g, j] = 0 whatever the sum; and a joint k outside
        g's chain has X[g, k] = 0 (R[g, k] = 0). So the sum is a reverse exclusive cumulative sum
        in that order, for any kinematic tree.
        """
        if not self._sorted:
            X = X[..., self._order]
        S = np.zeros_like(X)
        if X.shape[-1] > 1:
            S[..., :-1] = np.cumsum(X[..., :0:-1], axis=-1)[..., ::-1]
        return S if self._sorted else S[..., self._unorder]

    def radii(self, A: np.ndarray, box: np.ndarray) -> np.ndarray:
        """Rl [m/rad, or 1 for prismatic joints], (m, G, n), valid on Box(c, |box|).

        Args:
            A: :meth:`axis_distances` at the centre(s) c, (m, G, n) or (1, G, n).
            box: Half-widths (m, n) or (n,) [rad or m]; absolute values are used.

        Pass 1 sums the global R of the joints below; every later pass the previous pass's Rl
        (the passes of the class docstring: each is a valid bound, each at least as tight as the
        one before; as many passes as the chain is deep give the exact distal-first recursion).
        """
        box = np.abs(np.asarray(box, dtype=np.float64)).reshape(-1, 1, self._n)
        Rl = np.minimum(self.R, A + self.below_sum(self.R * box))
        for _ in range(self.passes - 1):
            Rl = np.minimum(Rl, A + self.below_sum(Rl * box))
        return Rl

    def pair_bounds(self, A: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Pair displacement bounds [m], (m, P), over Box(c, |dq|): item 2's ``link`` rule with
        Rl = :meth:`radii` (A, dq) in place of R."""
        dq = np.abs(np.asarray(dq, dtype=np.float64)).reshape(-1, self._n)
        return self.pair_bounds_with(self.radii(A, dq), dq)

    def ball_radii(self, A: np.ndarray, rho: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Local radii and weights of the weighted-L1 balls of radius rho about the centres c.

        Returns (Rl (m, G, n), u (m, n)) with Rl[g, j] = min(R[g, j], A[g, j](c) + rho) for a
        revolute j with planning joints below it in g's chain (A[g, j](c) otherwise, R[g, j] for
        prismatic j) and u_j = max_g Rl[g, j]: Rl holds on the ball
        E = {q : sum_j u_j |q_j - c_j| < rho} (intersected with the joint box).

        Proof. The class claim holds for any convex Q containing c, with sum_k rho^i[g, k] dq_k
        replaced by sup_{q in Q} sum_{k in below_g(j)} rho^i[g, k] |q_k - c_k| (that is what its
        integration along the straight path from c uses; for a box it is the sum). On E that
        supremum is rho max_{k in below_g(j)} rho^i[g, k] / u_k (a linear function's supremum on
        a cross-polytope is at a vertex, rho / u_k along one axis). Take rho^i = Rl itself: every
        Rl[g, k] <= u_k, so the supremum is at most rho, and Rl[g, j] <= A[g, j](c) + rho is
        the claim's bound; Rl <= R keeps the min. (A joint with u_j = 0 moves no body: E is
        unbounded along it, which nothing reads.) Then item 2's ``link`` rule with Rl gives
        coefficient rows coeff_l[p] (:meth:`ball_free` reads them), and for q in E,
        coeff_l[p] @ |q - c| <= rho max_j coeff_l[p, j] / u_j: the covering's FREE ball rule
        (``maps/covering.py``) with the ball's own metric u.

        Args:
            A: :meth:`axis_distances` at the centres (m, G, n).
            rho: Ball radii (m,) [m].
        """
        rho = np.asarray(rho, dtype=np.float64).reshape(-1, 1, 1)
        Rl = np.minimum(self.R, A + rho * self._has_below)  # A is +inf on prismatic columns
        return Rl, Rl.max(axis=1)

    def ball_free(self, Dm: np.ndarray, A: np.ndarray, rho: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
        """The covering's local FREE ball rule for candidate radii (``maps/covering.py``).

        For centres with margins Dm (k, P) = D_p - tol_p, axis distances A (k, G, n) and
        candidate radii rho (k, S): ok (k, S), True where every pair has
        rho max_j coeff_l[p, j] / u_j < Dm_p (coeff_l item 2's ``link`` rows for the radii of
        :meth:`ball_radii`, 0 / 0 read as 0), and the weights u (k, S, n). An obstacle pair's
        row is its geometry's, so the obstacle pairs are checked per geometry against their
        smallest margin.
        """
        k, S = rho.shape
        Rl, u = self.ball_radii(np.repeat(A, S, axis=0), rho.reshape(-1))
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = np.where(u > 0.0, 1.0 / u, 0.0)[:, None, :]
        rule = self._rule
        r = rho.reshape(-1, 1)
        ok = np.ones(k * S, dtype=bool)
        if rule.obs_cols.size:
            Dg = rule.geometry_margins(Dm)  # (k, G'), the geometries with obstacle pairs
            ratio = (Rl[:, rule.obs_geoms] * inv).max(axis=2)
            ok &= np.all(np.repeat(Dg, S, axis=0) - r * ratio > 0.0, axis=1)
        if rule.self_cols.size:
            rows = Rl[:, rule.self_a] * rule.mask_a + Rl[:, rule.self_b] * rule.mask_b
            ratio = (rows * inv).max(axis=2)
            ok &= np.all(np.repeat(Dm[:, rule.self_cols], S, axis=0) - r * ratio > 0.0, axis=1)
        return ok.reshape(k, S), u.reshape(k, S, -1)

    def pair_bounds_with(self, Rl: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Item 2's ``link`` rule [m], (m, P), for joint offsets |dq| (m, n) or (n,) with radii
        Rl (m, G, n) that hold on a region containing every motion the certificate integrates
        over (for instance :meth:`radii` of a larger box). Linear in |dq| for fixed radii."""
        dq = np.abs(np.asarray(dq, dtype=np.float64)).reshape(-1, self._n)
        return self._rule.apply(Rl * dq[:, None, :])  # Rl[g, j] |dq_j|


def _anchor_frames(robot: Robot, jid: np.ndarray) -> tuple[list[int], np.ndarray, np.ndarray,
                                                            list]:
    """The frames :meth:`LocalRadii.axis_distances` reads and each geometry's constant placement.

    After forward kinematics only the planning joints' frames are read (slot 0 is the universe,
    the identity; slot i + 1 the i-th planning joint in increasing id). A geometry hangs from its
    *anchor*, the nearest planning joint in its chain (or the universe). The joints between the
    anchor (exclusive) and the geometry's parent joint (inclusive) are not planning joints: they
    are held at their fixed values, so the anchor -> geometry placement
    oMi[anchor]^{-1} oMi[parent] placement_g is a constant, taken from the forward kinematics at
    ``robot.q_fixed`` (its value does not depend on the planning joints' values there).

    Args:
        robot: The robot.
        jid: Pinocchio joint ids of the planning joints (n,).

    Returns:
        (frames, pslot, jslot, placements): the planning joint ids in increasing order, the slot
        of each geometry's anchor (G,), the slot of each planning joint (n,), and the anchor ->
        geometry placements (G ``pin.SE3``).
    """
    model = robot.model
    planning = set(jid.tolist())
    frames = sorted(planning)
    slot = {j: i + 1 for i, j in enumerate(frames)}
    slot[0] = 0
    data0 = model.createData()
    pin.forwardKinematics(model, data0, robot.q_fixed)
    geoms = robot.geom_model.geometryObjects
    anchors = [max((j for j in model.supports[g.parentJoint] if j in planning), default=0)
               for g in geoms]
    placements = [data0.oMi[a].actInv(data0.oMi[g.parentJoint]) * g.placement
                  for a, g in zip(anchors, geoms)]
    pslot = np.array([slot[a] for a in anchors], dtype=int)
    jslot = np.array([slot[j] for j in jid], dtype=int)
    return frames, pslot, jslot, placements


def _hull_matrix(hulls: list[tuple[np.ndarray, float]], placements: list, pslot: np.ndarray,
                 slots: int) -> tuple[np.ndarray, np.ndarray]:
    """Hull points in their anchors' frames, and the block matrix mapping frames to world points.

    Each geometry's hull points K_g (:func:`hull_points`, geometry frame) are moved into its
    anchor's frame by the constant placement of :func:`_anchor_frames`, made homogeneous and
    padded by repetition to a common count K (a repeated point changes no maximum): pts (G, 4, K).
    The block matrix Zbd (4 slots, G K) holds them geometry-major, geometry g's block in the rows
    of its anchor's slot, so that the stacked frames [H_0 ... H_F] (4, 4 slots) times Zbd are all
    world points, H_slot(g) pts[g] for every g, in one matrix product.

    Returns:
        (pts, Zbd).
    """
    G = len(hulls)
    K = max((len(h[0]) for h in hulls), default=1)
    pts = np.ones((G, 4, K))
    for gi, ((H, _), M) in enumerate(zip(hulls, placements)):
        inanchor = H @ np.asarray(M.rotation).T + np.asarray(M.translation)
        pts[gi, :3] = inanchor[np.arange(K) % len(inanchor)].T
    Zbd = np.zeros((4 * slots, G * K))
    for gi in range(G):
        sl = int(pslot[gi])
        Zbd[4 * sl:4 * sl + 4, gi * K:(gi + 1) * K] = pts[gi]
    return pts, Zbd


def _axis_bases(axes: np.ndarray) -> np.ndarray:
    """An orthonormal basis (b1, b2) of the plane orthogonal to each joint axis, (n, 3, 2).

    In the joint's own frame (``axes`` (n, 3), unit or not). With R_j, o_j joint j's world
    rotation and origin, dist(p, axis_j) = |(R_j B_j)^T (p - o_j)|: the columns of R_j B_j are an
    orthonormal basis of the plane orthogonal to the world axis R_j u_j, and the length of a
    vector's projection onto that plane is its distance to the line through o_j. The basis is the
    last two right-singular vectors of the axis (1 x 3), orthonormal and orthogonal to it.
    """
    n = axes.shape[0]
    basis = np.zeros((n, 3, 2))
    for j in range(n):
        _, _, vt = np.linalg.svd(axes[j][None, :])
        basis[j] = vt[1:].T
    return basis


def _fp_allowance(robot: Robot, pts: np.ndarray, e: np.ndarray) -> float:
    """The floating-point allowance [m] added to every A[g, j](c): 1e-9 (1 + reach).

    Forward kinematics and the distance computation run in floating point, with errors of a few
    ulps of the coordinates involved (~1e-15 m on a 1 m arm). reach bounds every world coordinate
    norm involved: |p| and |o_j| are at most the sum of all joint placement lengths, prismatic
    travels (:func:`_prismatic_travel`) and the largest hull extent (hull point norm in the
    anchor frame plus its radius e_g); 1e-9 per m of reach leaves a margin of some 1e5 over the
    rounding.

    Args:
        robot: The robot.
        pts: Hull points in their anchors' frames (G, 4, K) (:func:`_hull_matrix`).
        e: Hull radii (G,) [m].
    """
    model = robot.model
    travel = _prismatic_travel(robot)
    reach = sum(float(np.linalg.norm(model.jointPlacements[j].translation))
                for j in range(1, model.njoints)) + sum(travel.values())
    reach += float(max((np.linalg.norm(pts[g, :3], axis=0).max() + e[g] for g in range(len(e))),
                       default=0.0))
    return _LOCAL_FP_SLACK * (1.0 + reach)


def _row_products(X: np.ndarray, coeff: np.ndarray) -> np.ndarray:
    """X @ coeff.T, (m, P), for X (m, n) and coeff (P, n), each entry summed over j in order:
    the same numbers for a row whatever batch it comes in (a BLAS product may round a row
    differently by its position in the batch; parallel map builds must equal serial ones bit
    for bit, :mod:`cspace_ompl.maps.parallel_build`)."""
    m, n = X.shape
    out = np.zeros((m, coeff.shape[0]))
    for j in range(n):
        out += X[:, j:j + 1] * coeff[None, :, j]
    return out


def _exclusive_joints(moves: np.ndarray, a, b) -> tuple[np.ndarray, np.ndarray]:
    """Item 2's self-pair masks (n,) bool: the joints moving geometry a but not b, and b but not a
    (``moves[g, j]``: joint j moves geometry g, i.e. R[g, j] > 0); for index arrays a, b (k,)
    the masks (k, n) of every pair."""
    return moves[a] & ~moves[b], moves[b] & ~moves[a]


@dataclass(frozen=True)
class _LinkPairRule:
    """Item 2's ``link`` rule for per-geometry displacements W[g, j] = rho[g, j] |dq_j|.

    An obstacle pair takes its geometry's sum_j W[g, j]; a self pair sums W over the joints moving
    exactly one of its two geometries (:func:`_exclusive_joints`). Gathers and masked sums, not
    one (G n, P) matrix product: BLAS threads on a product that size cost milliseconds on a busy
    machine.
    """

    n_pairs: int
    obs_cols: np.ndarray
    obs_g: np.ndarray
    self_cols: np.ndarray
    self_a: np.ndarray
    self_b: np.ndarray
    mask_a: np.ndarray
    mask_b: np.ndarray

    @classmethod
    def build(cls, moves: np.ndarray, pairs: tuple[Pair, ...]) -> _LinkPairRule:
        """The rule for ``pairs`` (:func:`cspace_ompl.distance.build_pairs` order), with
        ``moves`` (G, n): joint j moves geometry g."""
        n = moves.shape[1]
        slf = [pr for pr in pairs if pr.self_pair]
        masks = [_exclusive_joints(moves, pr.a, pr.b) for pr in slf]
        return cls(
            n_pairs=len(pairs),
            obs_cols=np.array([k for k, pr in enumerate(pairs) if not pr.self_pair], dtype=int),
            obs_g=np.array([pr.a for pr in pairs if not pr.self_pair], dtype=int),
            self_cols=np.array([k for k, pr in enumerate(pairs) if pr.self_pair], dtype=int),
            self_a=np.array([pr.a for pr in slf], dtype=int),
            self_b=np.array([pr.b for pr in slf], dtype=int),
            mask_a=np.array([m[0] for m in masks], dtype=np.float64).reshape(len(slf), n),
            mask_b=np.array([m[1] for m in masks], dtype=np.float64).reshape(len(slf), n))

    @property
    def obs_geoms(self) -> np.ndarray:
        """The geometries that have obstacle pairs, in increasing order (G',)."""
        return np.unique(self.obs_g)

    def geometry_margins(self, Dm: np.ndarray) -> np.ndarray:
        """Per geometry of :attr:`obs_geoms`, the smallest of its obstacle pairs' Dm (k, G')."""
        order = np.argsort(self.obs_g, kind="stable")
        g = self.obs_g[order]
        starts = np.flatnonzero(np.r_[True, g[1:] != g[:-1]])
        return np.minimum.reduceat(Dm[:, self.obs_cols[order]], starts, axis=1)

    def apply(self, W: np.ndarray) -> np.ndarray:
        """Pair bounds [m], (m, P), from W (m, G, n)."""
        out = np.empty((W.shape[0], self.n_pairs))
        if self.obs_cols.size:
            out[:, self.obs_cols] = W.sum(axis=2)[:, self.obs_g]
        if self.self_cols.size:
            out[:, self.self_cols] = ((W[:, self.self_a] * self.mask_a).sum(axis=2)
                                      + (W[:, self.self_b] * self.mask_b).sum(axis=2))
        return out


def _pair_coefficients(R: np.ndarray, Rj: np.ndarray, pairs: tuple[Pair, ...],
                       kind: str) -> np.ndarray:
    """Item 2: coefficient rows (P, n) [m/rad], the pair bound being B_p(dq) = coeff[p] @ |dq|.

    ``link``. Robot-obstacle pair (g, o): every point of g moves by at most
    rho_g = sum_j R[g, j] |dq_j| (item 1) and the obstacle does not move, so coeff[p] = R[g].
    Self pair (g, h): the relative pose of g and h, hence d_p, depends only on the joints that
    move exactly one of them (the symmetric difference of their ancestor sets A_g, A_h,
    :func:`_exclusive_joints`). So set the shared joints back to their values at the centre c:
    d_p is unchanged, and along the straight motion to that configuration g's points move by at
    most sum_{j in A_g \\ A_h} R[g, j] |dq_j| and h's by sum_{j in A_h \\ A_g} R[h, j] |dq_j|; the
    pair bound is their sum.

    ``joint`` and ``global``: every pair gets Rj = max_g R[g, j] on every joint, at least either
    ``link`` row (a self pair counts each joint of the symmetric difference once, with a radius
    <= Rj). ``global`` uses these rows only for :meth:`DisplacementBound.joint_weights`; its
    bound is L |dq|_2 (:meth:`DisplacementBound.pair_bounds`).
    """
    coeff = np.zeros((len(pairs), R.shape[1]))
    if kind != "link":
        coeff[:] = Rj
        return coeff
    if not pairs:
        return coeff
    moves = R > 0  # moves[g, j]: joint j moves geometry g
    a = np.fromiter((p.a for p in pairs), dtype=np.int64, count=len(pairs))
    b = np.fromiter((p.b for p in pairs), dtype=np.int64, count=len(pairs))
    own = np.fromiter((p.self_pair for p in pairs), dtype=bool, count=len(pairs))
    world = ~own
    coeff[world] = R[a[world]]
    if own.any():  # the rows of _exclusive_joints, all self pairs at once
        sa, sb = a[own], b[own]
        only_a, only_b = _exclusive_joints(moves, sa, sb)
        coeff[own] = np.where(only_a, R[sa], 0.0) + np.where(only_b, R[sb], 0.0)
    return coeff


@dataclass(frozen=True)
class DisplacementBound:
    """Pair displacement bounds for one robot, one pair list, one bound kind.

    Attributes:
        kind: ``"global"``, ``"joint"`` or ``"link"``.
        R: Per-geometry, per-joint radii (G, n), see :func:`joint_radii`.
        Rj: Per-joint radii max_g R[g, j], (n,).
        L: Global Lipschitz constant |Rj|_2 for the Euclidean joint metric.
        coeff: (P, n) coefficients: the pair bound is coeff @ |dq| (``link`` and ``joint``).
        local: The local refinement (``link`` only, else None): :meth:`local_pair_bounds`.
    """

    kind: str
    R: np.ndarray
    Rj: np.ndarray
    L: float
    coeff: np.ndarray
    local: LocalRadii | None = field(default=None, compare=False, repr=False)

    @classmethod
    def build(cls, robot: Robot, pairs: tuple[Pair, ...], kind: str = "link",
              local: bool | None = None) -> DisplacementBound:
        """The bound of ``kind`` for ``robot`` and ``pairs``.

        Args:
            robot: The robot.
            pairs: The pairs (:func:`cspace_ompl.distance.build_pairs` order).
            kind: ``"global"``, ``"joint"`` or ``"link"``.
            local: For ``link``, also prepare the local radii (item 4, :class:`LocalRadii`) that
                :meth:`local_pair_bounds` and the certified segment check use; ignored otherwise.
                None: :data:`LOCAL_RADII_DEFAULT` (by default :func:`local_radii_pay`).
        """
        if kind not in BOUND_KINDS:
            raise ConfigError("<argument>", "bound",
                              f"unknown bound {kind!r}; valid: {', '.join(BOUND_KINDS)}")
        R = _cached_joint_radii(robot)
        Rj = R.max(axis=0) if R.size else np.zeros(robot.n)
        L = float(np.linalg.norm(Rj))
        coeff = _pair_coefficients(R, Rj, pairs, kind)
        if local is None:
            local = local_radii_pay(robot) if LOCAL_RADII_DEFAULT is None else LOCAL_RADII_DEFAULT
        loc = LocalRadii(robot, R, pairs) if kind == "link" and local else None
        return cls(kind, R, Rj, L, coeff, loc)

    def pair_bounds(self, dq: np.ndarray) -> np.ndarray:
        """Item 2: the displacement bound B_p [m] of every pair, (m, P), for joint offsets |dq| (m, n).

        For a cell pass its half-widths; for a segment pass |q_b - q_a|. ``link`` and ``joint``:
        coeff @ |dq| (:func:`_pair_coefficients`). ``global``: L |dq|_2 with L = |(Rj)_j|_2,
        which is >= sum_j Rj |dq_j| by Cauchy-Schwarz: the classical rule d > L r with r the
        Euclidean radius (half-diagonal) of a cell. Consequently link <= joint <= global, pair by
        pair, and link certifies at least as much as joint, which certifies at least as much as
        global. Every kind is at least the ``joint`` bound sum_j Rj |dq_j|, which is linear in
        |dq| and bounds every pair's displacement (:func:`certify_segment_pairs` needs such a
        linear minorant).
        """
        dq = np.abs(np.asarray(dq, dtype=np.float64)).reshape(-1, self.coeff.shape[1])
        if self.kind == "global":
            r = np.linalg.norm(dq, axis=1)
            return np.repeat((self.L * r)[:, None], self.coeff.shape[0], axis=1)
        return _row_products(dq, self.coeff)

    def axis_distances(self, C: np.ndarray) -> np.ndarray | None:
        """A[g, j](c) (m, G, n) for :meth:`local_pair_bounds` (``link``), or None for the other kinds."""
        return self.local.axis_distances(C) if self.local is not None else None

    def local_pair_bounds(self, C: np.ndarray, dq: np.ndarray,
                          A: np.ndarray | None = None) -> np.ndarray:
        """Displacement bound [m] of every pair over the boxes Box(c, |dq|), (m, P): a bound on
        how far each pair's bodies move along any straight motion from c inside the box and the
        joint limits (a cell and its centre, say).

        ``link``: the local radii of item 4 (:class:`LocalRadii`; never above
        :meth:`pair_bounds`); ``global`` and ``joint``: :meth:`pair_bounds` (configuration-free).

        Args:
            C: Box centres (m, n) (ignored when ``A`` is given, and for ``global`` / ``joint``).
            dq: Box half-widths (m, n) or (n,) [rad or m], absolute values used.
            A: Precomputed :meth:`axis_distances` (m, G, n), e.g. the elementwise minimum over the
                two ends of a segment piece (item 4).
        """
        dq = np.abs(np.asarray(dq, dtype=np.float64)).reshape(-1, self.coeff.shape[1])
        if self.local is None:
            return self.pair_bounds(dq)
        if A is None:
            A = self.local.axis_distances(C)
        return self.local.pair_bounds(A, dq)

    def joint_weights(self) -> np.ndarray:
        """Per-joint weights w_j = max_p coeff[p, j] [m/rad]: sum_j w_j |dq_j| >= every pair's
        bound coeff[p] @ |dq| (``link`` and ``joint``; every coefficient is >= 0).

        Used for the weighted-L1 metric of sample coverings and for choosing split dimensions.
        """
        return self.coeff.max(axis=0) if self.coeff.size else self.Rj


def classify_cells(D: np.ndarray, B: np.ndarray, tol: float | np.ndarray,
                   depth_exact: np.ndarray) -> np.ndarray:
    """Item 3 (FREE, OCCUPIED): certified labels (m,) uint8 from centre distances D (m, P) and
    pair bounds B (m, P) over the cells' half-widths.

    FREE (1) when every pair has D - tol > B; OCCUPIED (2) when some pair with a true penetration
    depth (``depth_exact``) has -D - tol > B; UNKNOWN (0) otherwise. ``tol`` is a number or one
    per pair (P,), the pairs' tol_p (item 5).

    FREE. Distances are 1-Lipschitz in point displacement: if every point of g moves by at most
    rho_g and of h by at most rho_h, d(g', h') >= d(g, h) - rho_g - rho_h. Along the straight
    motion from the centre c to any configuration of the cell, B_p(delta) bounds rho_g + rho_h
    (items 1-2), so if for every pair

        d_p(c) - tol > B_p(delta)

    (tol: the pair's error bound tol_p, d_p >= D_p - tol_p for the solids, item 5), every
    configuration of the closed cell is collision-free.

    OCCUPIED. Let two convex bodies A, B have penetration depth PD at c and let every point of A
    move by at most rho_A and of B by at most rho_B (rigid motions keep them convex). If the moved
    bodies A', B' were disjoint, a hyperplane (n, beta) would separate them:
    h_{A'}(n) <= beta <= min_{y in B'} n.y; since each point moved by at most rho,
    h_A(n) <= beta + rho_A and min_{y in B} n.y >= beta - rho_B, so translating A by
    rho_A + rho_B along -n separates A and B: PD <= rho_A + rho_B. Contrapositive:

        PD - tol > B_p(delta)

    for one pair of convex solids means every configuration of the cell collides. Pairs without a
    true depth (triangle meshes) never certify OCCUPIED (UNKNOWN instead).
    """
    labels = np.zeros(D.shape[0], dtype=np.uint8)
    if D.shape[1] == 0:
        labels[:] = FREE
        return labels
    free = np.all(D - tol > B, axis=1)
    occ = np.any(depth_exact[None, :] & (-D - tol > B), axis=1)
    labels[free] = FREE
    labels[occ & ~free] = OCCUPIED
    return labels


def certified_margin(D: np.ndarray, B: np.ndarray, tol: float | np.ndarray) -> np.ndarray:
    """Certified clearance lower bound [m] over a cell: min over pairs of D - tol - B, (m,)
    (the FREE argument of :func:`classify_cells`: every configuration of the cell keeps at least
    that distance to everything)."""
    if D.shape[1] == 0:
        return np.full(D.shape[0], np.inf)
    return np.min(D - tol - B, axis=1)


def segment_ends_clear(Da: np.ndarray, Db: np.ndarray, tol: float) -> np.ndarray:
    """(m,) True where every pair has Da > tol and Db > tol: both ends of a segment resolved as
    free by the backend, the first condition of :func:`certify_segment_pairs`."""
    return np.asarray(((Da > tol) & (Db > tol)).all(axis=-1))


def certify_segment_pairs(Da: np.ndarray, Db: np.ndarray, B: np.ndarray, tol: float) -> np.ndarray:
    """Item 3 (SEGMENT): (m,) True where every pair has Da > tol, Db > tol and

        Da + Db - 2 tol > B,

    which proves every configuration of the segment (or piece) collision-free.

    Claim. Let c0, c1 be two configurations with computed pair distances Da, Db (each within tol
    of the true distance d_p), X a set of configurations and a, e >= 0 joint offsets such that
    every x in X has, for some s in [0, 1], |x - c0| <= s a + e and |x - c1| <= (1 - s) a + e
    (componentwise). Let l_p be a displacement bound for pair p that is linear in the joint
    offsets and holds along the straight motions from c0 and from c1 to every x, and let
    B_p >= l_p(a + 2 e). If the test passes for every pair, every x in X is collision-free. In
    particular (e = 0, a = |c1 - c0|, x = c0 + s (c1 - c0)): d_a + d_b - 2 tol > B_p(|q_b - q_a|)
    proves the whole straight segment free.

    Proof. For x in X with its s, the pair's distance is 1-Lipschitz in the displacement of both
    bodies and l_p is nondecreasing in every offset (its coefficients are >= 0), so

        d_p(x) >= Da - tol - l_p(s a + e) = Da - tol - s l_p(a) - l_p(e),
        d_p(x) >= Db - tol - l_p((1 - s) a + e) = Db - tol - (1 - s) l_p(a) - l_p(e).

    The larger of the two is at least their mean,
    (Da + Db - 2 tol - l_p(a + 2 e)) / 2 >= (Da + Db - 2 tol - B_p) / 2 > 0. The ends' own
    condition Da, Db > tol is not needed by this argument; it is part of the rule so that no
    certificate rests on an end the backend cannot resolve.

    The linear minorant. :meth:`DisplacementBound.pair_bounds` is linear for ``link`` and
    ``joint`` and at least the linear ``joint`` bound for ``global``, valid wherever the joint
    radii are (item 1); :meth:`LocalRadii.pair_bounds_with` is linear for fixed radii Rl, valid
    on the region where Rl holds (item 4).

    Floating point: the test itself is evaluated with one addition, one subtraction and the
    rounding of B (a few ulps of quantities of the order of the distances, ~1e-15 m at robot
    scale); the backends' tolerances are stated with margins far above that (1e-9 m for the
    planar backend's ~1e-15 m rounding; 1e-6 m for coal and fcl, measured below 1e-8 m), each
    plus 2^-40 per metre of the pair's coordinates and, for coal, 1e-8 of the pair's span
    (item 5). ``tol`` may be one number (their maximum) or one per pair.

    Args:
        Da: Pair distances at c0 (..., P) [m].
        Db: Pair distances at c1 (..., P) [m].
        B: Pair bounds (..., P) or (P,) [m].
        tol: The backend's absolute distance error [m].
    """
    if Da.shape[-1] == 0:
        return np.ones(Da.shape[:-1], dtype=bool)
    return segment_ends_clear(Da, Db, tol) & (Da + Db - 2 * tol > B).all(axis=-1)


def sampled_max_displacement(robot: Robot, centre: np.ndarray, half: np.ndarray, samples: int,
                             rng: np.random.Generator) -> np.ndarray:
    """Largest displacement [m] of each geometry's reference points found by sampling a cell.

    Reference points: the geometry frame origin and, for primitives, the points at the ends of its
    principal axes. Used to measure the tightness of :func:`joint_radii` (tests, benchmarks).
    """
    geoms = robot.geom_model.geometryObjects
    local = [_probe_points(g.geometry) for g in geoms]
    ref = _world_points(robot, centre, local)
    Q = centre + rng.uniform(-1.0, 1.0, size=(samples, robot.n)) * half
    worst = np.zeros(len(geoms))
    for q in Q:
        pts = _world_points(robot, q, local)
        for g in range(len(geoms)):
            worst[g] = max(worst[g], float(np.max(np.linalg.norm(pts[g] - ref[g], axis=1))))
    return worst


def _probe_points(shape) -> np.ndarray:
    kind = type(shape).__name__
    pts = [np.zeros(3)]
    if kind == "Capsule":
        h, r = shape.halfLength, shape.radius
        pts += [np.array([0, 0, s * (h + r)]) for s in (-1, 1)]
        pts += [np.array([s * r, 0, h]) for s in (-1, 1)] + [np.array([0, s * r, h]) for s in (-1, 1)]
    elif kind == "Sphere":
        r = shape.radius
        pts += [s * r * e for s in (-1, 1) for e in np.eye(3)]
    elif kind == "Box":
        hs = np.asarray(shape.halfSide)
        pts += [hs * np.array([a, b, c]) for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)]
    elif kind in ("Cylinder", "Cone"):
        h, r = shape.halfLength, shape.radius
        rims = (-h, h) if kind == "Cylinder" else (-h,)  # a cone's base rim and its apex at +h
        pts += [np.array([x, y, z]) for z in rims for x, y in ((r, 0), (-r, 0), (0, r), (0, -r))]
        pts += [np.array([0, 0, h])] if kind == "Cone" else []
    elif kind == "Ellipsoid":
        pts += [s * e for s in (-1, 1) for e in np.diag(np.asarray(shape.radii))]
    elif hasattr(shape, "vertices"):
        v = np.asarray(shape.vertices())
        if v.size:
            pts += list(v[np.argsort(-np.linalg.norm(v, axis=1))[:16]])
    return np.array(pts)


def _world_points(robot: Robot, q: np.ndarray, local: list[np.ndarray]) -> list[np.ndarray]:
    out = []
    for M, pts in zip(robot.geometry_placements(q), local):
        out.append(pts @ np.asarray(M.rotation).T + np.asarray(M.translation))
    return out


__all__ = ["BOUND_KINDS", "DisplacementBound", "FREE", "LOCAL_RADII_DEFAULT", "LocalRadii",
           "OCCUPIED", "UNKNOWN", "bounding_radius", "hull_points", "local_radii_pay",
           "certified_margin", "certify_segment_pairs", "classify_cells", "joint_radii",
           "sampled_max_displacement", "segment_ends_clear"]

_ = pin  # Pinocchio is imported for its side effect of registering coal's shape types.
