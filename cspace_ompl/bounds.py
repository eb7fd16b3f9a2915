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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .distance.base import Pair
from .errors import ConfigError
from .robot import PRISMATIC, Robot

import pinocchio as pin  # noqa: E402

BOUND_KINDS = ("global", "joint", "link")

UNKNOWN, FREE, OCCUPIED = 0, 1, 2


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


@dataclass(frozen=True)
class DisplacementBound:
    """Pair displacement bounds for one robot, one pair list, one bound kind.

    Attributes:
        kind: ``"global"``, ``"joint"`` or ``"link"``.
        R: Per-geometry, per-joint radii (G, n), see :func:`joint_radii`.
        Rj: Per-joint radii max_g R[g, j], (n,).
        L: Global Lipschitz constant |Rj|_2 for the Euclidean joint metric.
        coeff: (P, n) coefficients: the pair bound is coeff @ |dq| (``link`` and ``joint``).
    """

    kind: str
    R: np.ndarray
    Rj: np.ndarray
    L: float
    coeff: np.ndarray

    @classmethod
    def build(cls, robot: Robot, pairs: tuple[Pair, ...], kind: str = "link") -> "DisplacementBound":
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
        return cls(kind, R, Rj, L, coeff)

    def pair_bounds(self, dq: np.ndarray) -> np.ndarray:
        """Displacement bound [m] of every pair, (m, P), for absolute joint offsets dq (m, n).

        For a cell pass its half-widths; for a segment pass |q_b - q_a|.
        """
        dq = np.abs(np.asarray(dq, dtype=np.float64)).reshape(-1, self.coeff.shape[1])
        if self.kind == "global":
            r = np.linalg.norm(dq, axis=1)
            return np.repeat((self.L * r)[:, None], self.coeff.shape[0], axis=1)
        return dq @ self.coeff.T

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


__all__ = ["BOUND_KINDS", "DisplacementBound", "FREE", "OCCUPIED", "UNKNOWN", "bounding_radius",
           "certified_margin", "certify_segment_pairs", "classify_cells", "joint_radii",
           "sampled_max_displacement"]

_ = pin  # Pinocchio is imported for its side effect of registering coal's shape types.
