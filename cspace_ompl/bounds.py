"""Displacement bounds: how far any point of a robot body can move while q ranges over a cell.

This module is the soundness core of cspace_ompl. Everything certified (FREE and OCCUPIED cells,
free regions around samples, certified segments) is one distance query plus one of these bounds.
The proofs are written next to the code that applies them; ``docs/bounds.md`` collects them.

Notation. Planning joints j = 1..n, robot geometries (bodies) g. For a planning configuration q,
p_g(x, q) is the world position of the body point x. A *cell* is a box with centre c and
half-widths delta (delta_j >= 0); a *segment* is the straight line from q_a to q_b.

1. Per-joint radius (R[g, j]).
   If j is revolute, R[g, j] >= sup over all q and all x in g of dist(p_g(x, q), axis_j(q)).
   If j is prismatic, R[g, j] = 1. If j does not move g, R[g, j] = 0.
   Along any C-space path q(t), the body point moves with velocity
   sum_j J_j(x, q) qdot_j with |J_j| = dist(p, axis_j) <= R[g, j] (revolute) or |J_j| = 1
   (prismatic), so  |p_g(x, q) - p_g(x, q')| <= sum_j R[g, j] |q_j - q'_j|  along the straight
   segment from q' to q (integrate the speed; the segment is inside the cell, or is the segment).

   How R[g, j] is bounded (revolute j), with k the body's parent joint and j = m_0, m_1, ..., m_r = k
   the chain of joints from j down to k (Pinocchio ``supports``): the vector from a point o_j on
   the axis (the joint frame's origin) to p is the sum of the hops t_{m_1}, ..., t_{m_r} (joint
   placement translations, rotated by whatever the intermediate joints do; each has a fixed
   length), the travel s_m of prismatic joints in the chain (|s_m| <= travel_m, below), and
   finally t_g + R_g x (the geometry placement and the point in the geometry frame).
   dist(p, axis_j) = |P_j (p - o_j)| with P_j the projection orthogonal to the axis; P_j is a
   seminorm, so the triangle inequality splits the sum. The first vector (t_{m_1}, or t_g when
   j = k) is fixed in joint j's own frame, where the axis is fixed too, so its term is exactly
   |P_j t|; every later term is bounded by its full length. Hence
       R[g, j] = |P_j t_first| + sum_{later hops} |t_m| + sum_{prismatic m in chain} travel_m
                 + |t_g| (when j != k) + r_g,
   where r_g = sup_{x in g} |x| is the body's bounding radius about its own frame origin
   (:func:`bounding_radius`). For a planning prismatic joint m, travel_m = max(|lower|, |upper|)
   + 1e-6 (upper - lower) + 1e-12: the bound holds for positions up to that margin beyond the
   limits, which covers the grid's inflated boundary cells and lookups (grid.py: at most
   5e-7 (upper - lower) beyond) and the 1e-12 that configuration checks allow; beyond it the
   radius can be exceeded (a slider pulled out along a spinning link), so nothing may certify
   configurations farther out (segment.py refuses them; the maps answer UNKNOWN there).
   For the seed's 2R arm (segments of length l1, l2) this gives
   R[link1, 1] = l1, R[link2, 1] = l1 + l2, R[link2, 2] = l2: the per-joint constants of the
   errata (item 1).

2. Cell/segment displacement of a pair.
   Robot-obstacle pair (g, o): every point of g moves by at most rho_g = sum_j R[g, j] |dq_j|.
   Self pair (g, h): the relative pose of g and h depends only on the joints that move exactly one
   of them (the symmetric difference of their ancestor sets A_g, A_h), so fix the shared joints at
   c: then g's points move by at most sum_{j in A_g \\ A_h} R[g, j] |dq_j| and h's by
   sum_{j in A_h \\ A_g} R[h, j] |dq_j|; the pair bound is their sum.
   For the ``joint`` bound every pair uses Rj = max_g R[g, j] on all joints; for the ``global``
   bound every pair uses L * |dq|_2 with L = |(Rj)_j|_2, which is >= sum_j Rj |dq_j| by
   Cauchy-Schwarz (the seed's rule d > L r with r the Euclidean radius of the cell, and the
   errata's constant sqrt((l1 + l2)^2 + l2^2) for the 2R arm). A self pair never needs more than
   sum_j Rj |dq_j|, since each joint of the symmetric difference is counted once.
   Consequently link >= joint >= global in certified volume, pair by pair.

3. Certification (applied in :func:`classify_cells` and :func:`certify_segment_pairs`).
   FREE. Distances are 1-Lipschitz in point displacement: if every point of g moves by at most
   rho_g and of h by rho_h, d(g', h') >= d(g, h) - rho_g - rho_h. So if for every pair
   d(c) - tol > B_pair(delta), every configuration of the cell is collision-free (tol is the
   backend's absolute error).
   OCCUPIED. Let two convex bodies A, B have penetration depth PD at c and let every point of A
   move by at most rho_A and of B by at most rho_B (rigid motions keep them convex). If the moved
   bodies were disjoint, a hyperplane (n, beta) would separate them: h_{A'}(n) <= beta <=
   min_{B'} n.y, and since each point moved by at most rho, h_A(n) <= beta + rho_A and
   min_B n.y >= beta - rho_B, so translating A by (rho_A + rho_B) along -n separates A and B:
   PD <= rho_A + rho_B. Contrapositive: PD - tol > B_pair(delta) for one pair of convex solids
   means every configuration of the cell collides. Pairs without a true depth (meshes) never
   certify OCCUPIED.
   SEGMENT. On the segment q(t) = q_a + t (q_b - q_a), a pair's distance is at least
   max(d_a - t rho, d_b - (1 - t) rho) >= (d_a + d_b - rho) / 2 with rho the pair bound for
   |q_b - q_a|, so d_a + d_b - 2 tol > rho (with d_a, d_b > tol) proves the whole segment free.

4. Local radii (the ``link`` kind's configuration-local refinement, :class:`LocalRadii`).
   R[g, j] holds over every configuration; over a small region a much smaller number does.
   Region: a convex set Q of configurations within the joint limits (where R holds, item 1),
   containing a centre c and contained in the box Box(c, dq) = {q : |q_k - c_k| <= dq_k for
   every k} (planning coordinates, continuous joints unwrapped: forward kinematics only reads
   cos and sin of them); for a cell, Q is the cell itself, Box(c, delta). For body g
   and planning joint j let below_g(j) be the planning joints of g's chain strictly distal to j:
   from j (exclusive) down to g's parent joint (inclusive; prismatic ones included);
   non-planning joints are held at their fixed values and never move. Let
   A[g, j](c) >= sup_{x in g} dist(p_g(x, c), axis_j(c)). Passes: rho^0 = R and, for revolute j,
       rho^{i+1}[g, j] = min(rho^i[g, j], A[g, j](c) + sum_{k in below_g(j)} rho^i[g, k] dq_k),
   other entries unchanged (1 for prismatic joints moving g, 0 for joints not moving g).
   Claim: if every rho^i[g, k] bounds dist(p_g(x, q), axis_k(q)) for all x in g and q in Q,
   so does every rho^{i+1}[g, j]. (rho^0 = R does, item 1; so every pass is valid, each at
   least as tight as the one before; after as many passes as g's chain is deep they are the
   distal-first recursion Rl[g, j] = min(R[g, j], A[g, j](c) + sum_k Rl[g, k] dq_k).)
   Proof. Let F_j(q) be joint j's frame in the world (after j's own motion) and
   y(x, q) = F_j(q)^{-1} p_g(x, q) the point in that frame. There the axis is the fixed line
   through the origin along u_j (the joint's own rotation maps it onto itself), and rigid motions
   preserve distances, so dist(p_g(x, q), axis_j(q)) = |P_j y(x, q)| with P_j the projection
   orthogonal to u_j. y is the product of the placements and joint motions of below_g(j), then
   the geometry placement, applied to x: a shorter kinematic chain rooted at frame j, depending on
   the coordinates of below_g(j) only (j's own coordinate and the joints above j only move
   frame j itself). Its joint axes are the world axes mapped by the same rigid motion
   F_j(q)^{-1}, so the speed of y due to joint k is dist(p_g(x, q), axis_k(q)) <= rho^i[g, k]
   for revolute k and 1 = rho^i[g, k] for prismatic k, exactly as in item 1. The straight path
   from c to q stays in the convex Q, so integrating the speed gives
   |y(x, q) - y(x, c)| <= sum_{k in below_g(j)} rho^i[g, k] |q_k - c_k|, and since P_j is linear
   with |P_j v| <= |v|, |P_j y(x, q)| <= |P_j y(x, c)| + sum_k rho^i[g, k] dq_k
   <= A[g, j](c) + sum_k rho^i[g, k] dq_k. rho^i[g, j] bounds the same quantity, hence the min.
   The sum over below_g(j): Pinocchio numbers a parent joint before its children, so in the
   order of increasing joint id the planning joints of g's chain after j are exactly
   below_g(j); joints outside the chain have rho = R = 0 for g, and when j itself is outside
   the chain rho[g, j] = R[g, j] = 0 whatever the sum. So the sum is a reverse exclusive
   cumulative sum along that order, for any kinematic tree (:meth:`LocalRadii.below_sum`).
   A[g, j](c) is evaluated from a hull description of g: points K_g and a radius e_g with
   g inside conv(K_g) + ball(e_g) in the geometry frame (sphere {0}, r; capsule, cylinder, cone
   {+-h e_z}, r: every point lies within r of the axis segment; box: its 8 corners, 0; meshes and
   convex polytopes: the 8 corners of their vertices' bounding box, 0: every point is a convex
   combination of vertices; ellipsoid {0}, largest radius). The distance to a line is convex
   and 1-Lipschitz, so sup_{x in g} dist(p_g(x, c), axis_j(c)) <= max_{z in K_g} dist(p_g(z, c),
   axis_j(c)) + e_g. Forward kinematics runs in floating point (errors ~1e-15 m on a 1 m arm):
   A is raised by 1e-9 (1 + reach) [m], reach >= every world coordinate norm involved (the sum of
   all joint placement lengths, prismatic travels and the largest hull extent).
   Consequences. Every rule of items 1-3 reads R only through a bound on dist(p, axis_j) along a
   straight motion from the centre to a configuration of the cell: item 1's integration, item 2's
   self pairs (the configuration with the shared joints set back to c is still in the box: each
   of its coordinates is one of c's or q's), the FREE, OCCUPIED and witness certificates. So Rl
   replaces R in all of them for a cell Box(c, delta), with A(c) and dq = delta.
   Two centres. If Q contains c0 and c1 and lies in Box(c0, dq) and in Box(c1, dq), running
   the claim on Q from both centres bounds dist(p, axis_j) on Q by A(c0) + sum rho dq and by
   A(c1) + sum rho dq: the claim holds with A = min(A(c0), A(c1)). A segment piece uses its two
   evaluated ends (segment.py, certify_segment, step 2b).
   ``global`` and ``joint`` keep their configuration-free meaning (items 1-2); only ``link``
   bounds carry local radii (:attr:`DisplacementBound.local`), and Rl <= R elementwise, so a
   local link bound is never looser than the link bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .distance.base import Pair
from .errors import ConfigError
from .robot import PRISMATIC, Robot

import pinocchio as pin  # noqa: E402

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
    """sup_{x in shape} |x| [m]: radius of the ball about the geometry's frame origin holding it."""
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


def joint_radii(robot: Robot) -> np.ndarray:
    """R[g, j] of the module docstring, (G, n), for every robot geometry and planning joint.

    R[g, j] [m/rad] bounds the distance of geometry g's points to joint j's axis over every
    configuration (revolute and continuous joints); 1 [m/m] for prismatic joints moving g; 0 when
    j does not move g.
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
    """Largest |position| [m] of every prismatic joint (planning: over its bounds widened by the
    margin of the module docstring, item 1; fixed: its value)."""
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

    In the geometry's own frame; module docstring, item 4. Used by :class:`LocalRadii`.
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
    """Configuration-local joint radii Rl[g, j] over a box Box(c, dq) (module docstring, item 4).

    Two steps, so that callers can reuse the configuration-dependent part:
    :meth:`axis_distances` (one forward kinematics per centre: A[g, j](c)) and :meth:`radii`
    (the refinement passes with the offsets dq); :meth:`pair_bounds` applies item 2's ``link``
    rule to the result. Vectorised over configurations; about 50-100 us per call on the Panda
    (numpy overhead dominates), which is why :data:`LOCAL_RADII_DEFAULT` keeps them for robots
    whose distance queries cost far more.

    Args:
        robot: The robot.
        R: Its global radii (G, n) from :func:`joint_radii`.
        pairs: The pair list that :meth:`pair_bounds` answers for.
        passes: Refinement passes of :meth:`radii` (item 4; every pass is a valid bound, and
            the chain's depth of passes reaches the exact recursion).
    """

    def __init__(self, robot: Robot, R: np.ndarray, pairs: tuple[Pair, ...] = (),
                 passes: int = 2) -> None:
        self.robot = robot
        self.R = np.asarray(R, dtype=np.float64)
        self.passes = int(passes)
        if self.passes < 1:
            raise ValueError(f"passes must be at least 1, got {passes}")
        model = robot.model
        self._model = model
        self._data = model.createData()  # private: robot.data is shared with other callers
        geoms = robot.geom_model.geometryObjects
        G, n = self.R.shape
        self._G, self._n = G, n
        pjs = robot.planning_joints
        revolute = np.array([p.kind != PRISMATIC for p in pjs], dtype=bool)
        jid = np.array([p.joint_id for p in pjs], dtype=int)
        # Frames read after forward kinematics: the planning joints only (slot 0 is the
        # universe, the identity). A geometry hangs from its anchor, the nearest planning joint
        # in its chain (or the universe); the joints in between are held fixed, so the anchor ->
        # geometry placement is a constant, taken from the forward kinematics at q_fixed.
        planning = set(jid.tolist())
        self._frames = sorted(planning)
        slot = {j: i + 1 for i, j in enumerate(self._frames)}
        slot[0] = 0
        data0 = model.createData()
        pin.forwardKinematics(model, data0, robot.q_fixed)
        anchors = []
        for g in geoms:
            anchors.append(max((j for j in model.supports[g.parentJoint] if j in planning),
                               default=0))
        self._pslot = np.array([slot[a] for a in anchors], dtype=int)
        self._jslot = np.array([slot[j] for j in jid], dtype=int)
        # Hull points (item 4) in the anchor's frame, homogeneous, padded by repetition to a
        # common count K: (G, 4, K); radii e_g.
        hulls = [hull_points(g.geometry) for g in geoms]
        K = max((len(h[0]) for h in hulls), default=1)
        pts = np.ones((G, 4, K))
        for gi, (g, (H, _)) in enumerate(zip(geoms, hulls)):
            M = data0.oMi[anchors[gi]].actInv(data0.oMi[g.parentJoint]) * g.placement
            inanchor = H @ np.asarray(M.rotation).T + np.asarray(M.translation)
            pts[gi, :3] = inanchor[np.arange(K) % len(inanchor)].T
        self._pts, self._K = pts, K
        # All hull points in one block matrix, geometry-major (g, k) columns, so that one matrix
        # product maps the stacked frames [H_0 ... H_F] (4, 4 (F + 1)) to every world point.
        F1 = len(self._frames) + 1
        Zbd = np.zeros((4 * F1, G * K))
        for gi in range(G):
            sl = int(self._pslot[gi])
            Zbd[4 * sl:4 * sl + 4, gi * K:(gi + 1) * K] = pts[gi]
        self._Zbd = Zbd
        e = np.array([h[1] for h in hulls], dtype=np.float64)
        # An orthonormal basis (b1, b2) of the plane orthogonal to each axis, in the joint's own
        # frame: (n, 3, 2). dist(p, axis_j) = |(R_j B_j)^T (p - o_j)|.
        axis = np.array([p.axis for p in pjs], dtype=np.float64).reshape(n, 3)
        basis = np.zeros((n, 3, 2))
        for j in range(n):
            _, _, vt = np.linalg.svd(axis[j][None, :])
            basis[j] = vt[1:].T
        self._basis = basis
        self._eye = np.eye(4)
        # Floating-point allowance: 1e-9 (1 + reach) [m] with reach >= every world coordinate
        # norm involved (|p|, |o_j| <= the sum of all hop lengths, travels and hull extents).
        travel = _prismatic_travel(robot)
        reach = sum(float(np.linalg.norm(model.jointPlacements[j].translation))
                    for j in range(1, model.njoints)) + sum(travel.values())
        reach += float(max((np.linalg.norm(pts[g, :3], axis=0).max() + e[g] for g in range(G)),
                           default=0.0))
        self._fp = _LOCAL_FP_SLACK * (1.0 + reach)
        # Added to the hull distances: e_g + fp; +inf on prismatic columns so that
        # min(R, A + S) keeps R = 1 there. Revolute joints that do not move g have R = 0.
        self._add = np.where(revolute[None, :], e[:, None] + self._fp, np.inf)
        # Sums over below_g(j): in the column order of increasing joint id (Pinocchio numbers a
        # parent before its children) the planning joints of g's chain after j are exactly
        # below_g(j) when j is in the chain (when it is not, R[g, j] = 0 and so Rl[g, j] = 0),
        # and a joint outside g's chain contributes Rl[g, k] = R[g, k] = 0. So the sum is a
        # reverse exclusive cumulative sum in that order, for any kinematic tree.
        self._order = np.argsort(jid, kind="stable")
        self._sorted = bool(np.all(self._order == np.arange(n)))
        self._unorder = np.argsort(self._order)
        # Item 2's link rule: an obstacle pair takes its geometry's rho_g = sum_j Rl[g, j] |dq_j|;
        # a self pair sums Rl |dq| over the joints moving exactly one of its two geometries.
        # (Gathers and masked sums, not one (G n, P) matrix product: BLAS threads on a product
        # that size cost milliseconds on a busy machine.)
        moves = self.R > 0
        self._n_pairs = len(pairs)
        self._obs_cols = np.array([k for k, pr in enumerate(pairs) if not pr.self_pair], dtype=int)
        self._obs_g = np.array([pr.a for pr in pairs if not pr.self_pair], dtype=int)
        slf = [pr for pr in pairs if pr.self_pair]
        self._self_cols = np.array([k for k, pr in enumerate(pairs) if pr.self_pair], dtype=int)
        self._self_a = np.array([pr.a for pr in slf], dtype=int)
        self._self_b = np.array([pr.b for pr in slf], dtype=int)
        self._mask_a = np.array([moves[pr.a] & ~moves[pr.b] for pr in slf], dtype=np.float64
                                ).reshape(len(slf), n)
        self._mask_b = np.array([moves[pr.b] & ~moves[pr.a] for pr in slf], dtype=np.float64
                                ).reshape(len(slf), n)

    def axis_distances(self, C: np.ndarray) -> np.ndarray:
        """A[g, j](c) [m], (m, G, n): a bound on sup_{x in g} dist(p_g(x, c), axis_j(c)).

        One forward kinematics per configuration. Includes e_g and the floating-point allowance
        of the module docstring, item 4; +inf on prismatic joints (whose radius stays 1).
        """
        C = np.asarray(C, dtype=np.float64).reshape(-1, self._n)
        m, G, n, K = C.shape[0], self._G, self._n, self._K
        frames = self._frames
        H = np.empty((m, len(frames) + 1, 4, 4))
        H[:, 0] = self._eye
        model, data, fk = self._model, self._data, pin.forwardKinematics
        for i, qp in enumerate(self.robot.to_pin_batch(C)):
            fk(model, data, qp)
            oMi = data.oMi.tolist()
            H[i, 1:] = [oMi[j].homogeneous for j in frames]
        # Every world hull point, homogeneous: (m, 4, G K) (the last row is exactly 1).
        Ph = (H.transpose(0, 2, 1, 3).reshape(4 * m, -1) @ self._Zbd).reshape(m, 4, G * K)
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
        zero wherever joint k does not move geometry g (see __init__)."""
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
        (item 4: each is a valid bound, each at least as tight as the one before; as many
        passes as the chain is deep give the exact distal-first recursion).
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

    def pair_bounds_with(self, Rl: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Item 2's ``link`` rule [m], (m, P), for joint offsets |dq| (m, n) or (n,) with radii
        Rl (m, G, n) that hold on a region containing every motion the certificate integrates
        over (for instance :meth:`radii` of a larger box)."""
        dq = np.abs(np.asarray(dq, dtype=np.float64)).reshape(-1, self._n)
        W = Rl * dq[:, None, :]  # (m, G, n): Rl[g, j] |dq_j|
        out = np.empty((W.shape[0], self._n_pairs))
        if self._obs_cols.size:
            out[:, self._obs_cols] = W.sum(axis=2)[:, self._obs_g]
        if self._self_cols.size:
            out[:, self._self_cols] = ((W[:, self._self_a] * self._mask_a).sum(axis=2)
                                       + (W[:, self._self_b] * self._mask_b).sum(axis=2))
        return out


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
              local: bool | None = None) -> "DisplacementBound":
        """The bound of ``kind`` for ``robot`` and ``pairs``.

        Args:
            robot: The robot.
            pairs: The pairs (:func:`cspace_ompl.distance.build_pairs` order).
            kind: ``"global"``, ``"joint"`` or ``"link"``.
            local: For ``link``, also prepare the local radii (module docstring, item 4) that
                :meth:`local_pair_bounds` and the certified segment check use; ignored otherwise.
                None: :data:`LOCAL_RADII_DEFAULT` (by default :func:`local_radii_pay`).
        """
        if kind not in BOUND_KINDS:
            raise ConfigError("<argument>", "bound", f"unknown bound {kind!r}; valid: {', '.join(BOUND_KINDS)}")
        R = joint_radii(robot)
        Rj = R.max(axis=0) if R.size else np.zeros(robot.n)
        L = float(np.linalg.norm(Rj))
        coeff = np.zeros((len(pairs), robot.n))
        moves = R > 0  # moves[g, j]: joint j moves geometry g
        for k, p in enumerate(pairs):
            if kind == "link":
                if p.self_pair:
                    only_a = moves[p.a] & ~moves[p.b]
                    only_b = moves[p.b] & ~moves[p.a]
                    coeff[k] = np.where(only_a, R[p.a], 0.0) + np.where(only_b, R[p.b], 0.0)
                else:
                    coeff[k] = R[p.a]
            else:
                coeff[k] = Rj
        if local is None:
            local = local_radii_pay(robot) if LOCAL_RADII_DEFAULT is None else LOCAL_RADII_DEFAULT
        loc = LocalRadii(robot, R, pairs) if kind == "link" and local else None
        return cls(kind, R, Rj, L, coeff, loc)

    def pair_bounds(self, dq: np.ndarray) -> np.ndarray:
        """Displacement bound [m] of every pair, (m, P), for absolute joint offsets dq (m, n).

        For a cell pass its half-widths; for a segment pass |q_b - q_a|.
        """
        dq = np.abs(np.asarray(dq, dtype=np.float64)).reshape(-1, self.coeff.shape[1])
        if self.kind == "global":
            r = np.linalg.norm(dq, axis=1)
            return np.repeat((self.L * r)[:, None], self.coeff.shape[0], axis=1)
        return dq @ self.coeff.T

    def axis_distances(self, C: np.ndarray) -> np.ndarray | None:
        """A[g, j](c) (m, G, n) for :meth:`local_pair_bounds` (``link``), or None for the other kinds."""
        return self.local.axis_distances(C) if self.local is not None else None

    def local_pair_bounds(self, C: np.ndarray, dq: np.ndarray,
                          A: np.ndarray | None = None) -> np.ndarray:
        """Displacement bound [m] of every pair over the boxes Box(c, |dq|), (m, P): a bound on
        how far each pair's bodies move along any straight motion from c inside the box and the
        joint limits (a cell and its centre, say).

        ``link``: the local radii of the module docstring, item 4 (never above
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
        """Per-joint weights w_j [m/rad] with sum_j w_j |dq_j| >= every pair's bound (link/joint).

        Used for the weighted-L1 metric of sample coverings and for choosing split dimensions.
        """
        return self.coeff.max(axis=0) if self.coeff.size else self.Rj


def classify_cells(D: np.ndarray, B: np.ndarray, tol: float, depth_exact: np.ndarray) -> np.ndarray:
    """Certified labels (m,) uint8 from centre distances D (m, P) and pair bounds B (m, P).

    FREE (1) when every pair has D - tol > B; OCCUPIED (2) when some convex pair has a penetration
    depth -D - tol > B; UNKNOWN (0) otherwise. Proofs: module docstring, item 3.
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


def certified_margin(D: np.ndarray, B: np.ndarray, tol: float) -> np.ndarray:
    """Certified clearance lower bound [m] over a cell: min over pairs of D - tol - B, (m,)."""
    if D.shape[1] == 0:
        return np.full(D.shape[0], np.inf)
    return np.min(D - tol - B, axis=1)


def certify_segment_pairs(Da: np.ndarray, Db: np.ndarray, B: np.ndarray, tol: float) -> np.ndarray:
    """(m,) True where the whole segment is proven free: every pair has Da + Db - 2 tol > B
    with Da, Db > tol (module docstring, item 3, SEGMENT)."""
    if Da.shape[-1] == 0:
        return np.ones(Da.shape[:-1], dtype=bool)
    ok = (Da > tol) & (Db > tol) & (Da + Db - 2 * tol > B)
    return np.all(ok, axis=-1)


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
           "sampled_max_displacement"]

_ = pin  # Pinocchio is imported for its side effect of registering coal's shape types.
