"""Witness depths: certified penetration lower bounds from closed-form point distances, no EPA.

Iterative penetration depths (coal's and fcl's EPA) cannot certify OCCUPIED cells: coal 3.0.3 was
measured returning -10.02 m for a pair whose true depth is 0.06 m. A *witness* replaces the depth
by a quantity computed exactly, in closed form, at one world point x.

Notation. A closed solid K (box, sphere, cylinder, capsule) has the signed distance
sd_K(x) = dist(x, K) for x outside K and -dist(x, R^3 \\ K) inside (closed forms in
:func:`signed_distance_local`). Its inradius s*_K = max_x -sd_K(x) is r for spheres and capsules,
min(r, h) for a cylinder of half-length h, the smallest half-extent for a box.

1. Ball-pair lemma. Let a in A, b in B and s, e >= 0 with the open balls U(a, s) in A and
   U(b, e) in B (U(p, 0) := {p}). Let every point of A move by at most rho_A and every point of B
   by at most rho_B under rigid motions T_A, T_B. If s + e - |a - b| > rho_A + rho_B then the
   moved bodies intersect. Proof: rigid motions map balls to balls, so U(a', s) is in A' and
   U(b', e) in B' with a' = T_A(a), b' = T_B(b), and
   |a' - b'| <= |a' - a| + |a - b| + |b - b'| <= rho_A + |a - b| + rho_B < s + e.
   The point z = a' + s / (s + e) (b' - a') (s + e > 0 since the left side is positive) has
   |z - a'| = s |a' - b'| / (s + e) < s when s > 0 (z = a' when s = 0) and likewise
   |z - b'| < e when e > 0 (z = b' when e = 0), so z is in A' and in B'.

2. Point witness. For any point x in R^3 let
       w(x) = -(sd_A(x) + sd_B(x)).
   Then w(x) - tol > rho_A + rho_B proves the moved bodies intersect (tol >= 0 covers rounding).
   Proof: for K in {A, B} pick k = x, radius -sd_K(x), when sd_K(x) <= 0 (the open ball of radius
   dist(x, complement) is inside K), and otherwise k = the nearest point of K, radius 0, at
   |x - k| = sd_K(x). In both cases k in K with radius max(-sd_K(x), 0) and |x - k| =
   max(sd_K(x), 0). With max(-u, 0) - max(u, 0) = -u,
       s + e - |a - b| >= s + e - |a - x| - |x - b| = -sd_A(x) - sd_B(x) = w(x),
   and lemma 1 applies. No convexity is used, only a closed-form sd of each body. For convex A, B
   the translation argument of lemma 1 (translate A by any t with |t| < w(x)) also shows
   w(x) <= PD(A, B): a witness never overstates the penetration depth.

3. Cells. For a robot-obstacle pair over a cell, rho_B = 0 and rho_A is the pair bound B_pair of
   :class:`~cspace_ompl.bounds.DisplacementBound`; for a self pair the relative pose depends only
   on the joints that move exactly one of the bodies, so (bounds.py item 2) B_pair = rho_A + rho_B
   with the shared joints fixed at the centre, and intersection is invariant under the common
   rigid motion. Hence, with x the witness at the cell centre,
       w(x) - tol > B_pair(delta)  =>  every configuration of the cell is in collision.
   Since w(x) <= s*_A + s*_B, a pair with s*_A + s*_B - tol <= B_pair can never certify: it is
   skipped without computing anything (:attr:`WitnessDepth.cap`).

4. Where x comes from. Any x is sound (item 2); the search only decides how much is recovered.
   w is concave: signed distances of convex sets are convex functions. If A is *round* (a sphere
   or capsule: its core segment S_A, radius r_A, with sd_A(x) = dist(x, S_A) - r_A), the maximum
   of w is attained on S_A: for p the projection of x on S_A, sd_A(p) = -r_A and, sd_B being
   1-Lipschitz, sd_B(p) <= sd_B(x) + |x - p|, so w(p) >= w(x). Therefore
   * round-round: w_max = r_A + r_B - dist(S_A, S_B), attained at the closest point of S_A to
     S_B (closed-form segment-segment closest points); this is the exact penetration depth of two
     capsules whose axes do not cross;
   * round-flat (box or cylinder): w restricted to the core segment is a concave function of one
     variable, maximised by a 9-point scan followed by golden-section search (the maximum over a
     segment is found to ~1e-9 of its length);
   * flat-flat: the same line search along three segments (centre to centre, and each body's
     deepest core segment); not optimal in general, but sound.
   Whatever the search returns, the reported depth is w evaluated afresh at the returned point with
   the closed-form signed distances, so the search itself carries no soundness burden. Meshes and
   other shapes (convex polytopes, ellipsoids, cones) have no witness: their pairs get depth 0.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from ..robot import Robot
from ..scene import BOX, CAPSULE, CYLINDER, SPHERE, Scene
from .base import Pair, build_pairs
from .shapes import obstacle_placement

logger = logging.getLogger(__name__)

__all__ = ["WITNESS_TOLERANCE", "Witness", "WitnessDepth", "signed_distance_local",
           "witness_depths", "witness_depths_batch"]

#: Bound [m] on the floating-point error of a witness depth near the origin (forward kinematics
#: and the closed forms below at metre scale are accurate to ~1e-14 m); each pair's tolerance
#: adds 2^-40 M_p for coordinates of magnitude M_p (:attr:`WitnessDepth.tolerance`).
WITNESS_TOLERANCE = 1e-9

#: Shape codes. Parameters per code (local frame, axes along local z):
#: sphere (r, 0, 0), capsule (r, half-length, 0), cylinder (r, half-length, 0), box (half extents).
_NONE, _SPHERE, _CAPSULE, _CYLINDER, _BOX = -1, 0, 1, 2, 3
_ROUND = (_SPHERE, _CAPSULE)
#: Largest |R^T R - I| entry accepted for an obstacle rotation (its R^T is used as the inverse).
_ORTHONORMAL_TOL = 1e-12
_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
_SCAN = 9          # evenly spaced points scanned before the golden-section search
_GOLDEN_STEPS = 40  # bracket 2/8 * 0.618^40 ~ 1.1e-9 of the segment


@dataclass(frozen=True)
class Witness:
    """One pair's witness at one configuration.

    Attributes:
        depth: Certified depth w(x) = depth_a + depth_b [m], clipped at 0 (0: no certificate).
        point: The witness point x (3,) in the world frame [m].
        depth_a: -sd_A(x) [m]: depth of x inside the robot geometry (negative: outside).
        depth_b: -sd_B(x) [m]: depth of x inside the obstacle or other geometry.
    """

    depth: float
    point: np.ndarray
    depth_a: float
    depth_b: float


# ============================================================================ closed forms
def signed_distance_local(code: np.ndarray, par: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Exact signed distance [m] of points to primitive solids, in the solids' local frames.

    Args:
        code: (N,) shape codes (sphere 0, capsule 1, cylinder 2, box 3).
        par: (N, 3) parameters [m] (module constants above).
        p: (N, 3) points in each solid's local frame [m].

    Returns:
        (N,) sd(p): distance to the solid outside, minus the distance to its complement inside.

    Formulas (each exact): sphere |p| - r. Capsule dist(p, segment z in [-h, h]) - r: the capsule
    is the segment inflated by r, and inflation by r lowers the signed distance by exactly r.
    Cylinder with radial u = |(p_x, p_y)| - r, axial v = |p_z| - h: outside,
    |(max(u, 0), max(v, 0))| (the nearest point is on the side, the rim or a cap); inside, the
    nearest boundary point is on the side (distance -u) or a cap (-v), so sd = max(u, v). Box with
    q = |p| - half: |max(q, 0)| outside and max_i q_i inside (nearest face), written as
    |max(q, 0)| + min(max_i q_i, 0).
    """
    out = np.full(code.shape[0], np.inf)
    m = code == _SPHERE
    if m.any():
        out[m] = np.linalg.norm(p[m], axis=1) - par[m, 0]
    m = code == _CAPSULE
    if m.any():
        pm = p[m]
        zc = np.clip(pm[:, 2], -par[m, 1], par[m, 1])
        out[m] = np.sqrt(pm[:, 0] ** 2 + pm[:, 1] ** 2 + (pm[:, 2] - zc) ** 2) - par[m, 0]
    m = code == _CYLINDER
    if m.any():
        pm = p[m]
        u = np.hypot(pm[:, 0], pm[:, 1]) - par[m, 0]
        v = np.abs(pm[:, 2]) - par[m, 1]
        outside = np.hypot(np.maximum(u, 0.0), np.maximum(v, 0.0))
        out[m] = np.where((u <= 0.0) & (v <= 0.0), np.maximum(u, v), outside)
    m = code == _BOX
    if m.any():
        q = np.abs(p[m]) - par[m]
        out[m] = np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
    return out


def _inradius(code: int, par: np.ndarray) -> float:
    """s*_K = max_x -sd_K(x) [m] (module docstring), 0 for unsupported shapes."""
    if code in (_SPHERE, _CAPSULE):
        return float(par[0])
    if code == _CYLINDER:
        return float(min(par[0], par[1]))
    if code == _BOX:
        return float(np.min(par))
    return 0.0


def _core_local(code: int, par: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """End points (local frame) of a segment of deepest points of the solid.

    Round bodies: their core segment (a point for a sphere). Cylinder: the axis points at depth
    min(r, h). Box: along its longest axis, the points at depth min(half).
    """
    z = np.zeros(3)
    if code == _CAPSULE:
        e = np.array([0.0, 0.0, par[1]])
    elif code == _CYLINDER:
        e = np.array([0.0, 0.0, max(par[1] - par[0], 0.0)])
    elif code == _BOX:
        k = int(np.argmax(par))
        e = np.zeros(3)
        e[k] = par[k] - float(np.min(par))
    else:
        e = z
    return -e, e


def _geometry_code(shape) -> tuple[int, np.ndarray]:
    kind = type(shape).__name__
    if kind == "Sphere":
        return _SPHERE, np.array([shape.radius, 0.0, 0.0])
    if kind == "Capsule":
        return _CAPSULE, np.array([shape.radius, shape.halfLength, 0.0])
    if kind == "Cylinder":
        return _CYLINDER, np.array([shape.radius, shape.halfLength, 0.0])
    if kind == "Box":
        return _BOX, np.asarray(shape.halfSide, dtype=np.float64).copy()
    return _NONE, np.zeros(3)


def _obstacle_code(o) -> tuple[int, np.ndarray]:
    if o.kind == SPHERE:
        return _SPHERE, np.array([o.size[0], 0.0, 0.0])
    if o.kind == CAPSULE:
        return _CAPSULE, np.array([o.size[0], o.size[1] / 2.0, 0.0])
    if o.kind == CYLINDER:
        return _CYLINDER, np.array([o.size[0], o.size[1] / 2.0, 0.0])
    if o.kind == BOX:
        return _BOX, np.asarray(o.size, dtype=np.float64) / 2.0
    return _NONE, np.zeros(3)  # meshes: a surface, no inner depth


def _segment_closest(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Parameters s (N,) in [0, 1] of the point of [p1, q1] closest to the segment [p2, q2].

    The standard clamped solution of the 2x2 normal equations (degenerate and parallel segments
    included). Only a candidate: the caller re-evaluates w at p1 + s (q1 - p1).
    """
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    b = np.einsum("ij,ij->i", d1, d2)
    c = np.einsum("ij,ij->i", d1, r)
    f = np.einsum("ij,ij->i", d2, r)
    eps = 1e-300
    a_ok, e_ok = a > eps, e > eps
    denom = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(a_ok & e_ok & (denom > 1e-14 * np.maximum(a * e, eps)),
                     (b * f - c * e) / denom, 0.0)
        s = np.clip(np.nan_to_num(s), 0.0, 1.0)
        t = np.where(e_ok, (b * s + f) / np.where(e_ok, e, 1.0), 0.0)
        clamped = (t < 0.0) | (t > 1.0) | ~e_ok
        t = np.clip(t, 0.0, 1.0)
        # When t was clamped, s is re-projected for the clamped t.
        s_re = np.where(a_ok, np.clip((b * t - c) / np.where(a_ok, a, 1.0), 0.0, 1.0), 0.0)
    return np.where(clamped, s_re, s)


# ============================================================================ the evaluator
class WitnessDepth:
    """Witness depths of a robot's pairs (module docstring), batched over configurations.

    Args:
        robot: The robot.
        scene: The obstacles.
        pairs: The pair list whose indices the answers use (default :func:`build_pairs`; pass a
            backend's ``pairs`` to share its column order).

    Attributes:
        pairs: The pairs.
        supported: (P,) True where both bodies are primitives with closed-form depths.
        cap: (P,) s*_A + s*_B [m]: no witness of the pair can exceed it (module docstring, item 3).
        tolerance: (P,) [m] the floating-point allowance of each pair's witness depth,
            WITNESS_TOLERANCE + 2^-40 M_p (M_p the pair's magnitude,
            :mod:`cspace_ompl.distance.tolerances`: forward kinematics, the world-to-local
            transforms and the closed forms are a few dozen operations on coordinates of norm at
            most M_p, each rounding by eps of them); certifiers subtract at least this.
    """

    def __init__(self, robot: Robot, scene: Scene, pairs: tuple[Pair, ...] | None = None) -> None:
        self.robot = robot
        self.scene = scene
        self.pairs = tuple(build_pairs(robot, scene) if pairs is None else pairs)
        geoms = robot.geom_model.geometryObjects
        gc = [_geometry_code(g.geometry) for g in geoms]
        oc = [_obstacle_code(o) for o in scene.obstacles]
        for i, o in enumerate(scene.obstacles):
            R = np.asarray(obstacle_placement(o).rotation)
            if oc[i][0] != _NONE and np.max(np.abs(R.T @ R - np.eye(3))) > _ORTHONORMAL_TOL:
                # A non-unit quaternion makes the collision libraries see a sheared solid, for which
                # the closed forms do not hold (scene files normalise; code-built scenes may not).
                logger.warning("obstacle %s: quaternion %s is not a unit quaternion; no witness "
                               "depths for its pairs", o.name, o.quat)
                oc[i] = (_NONE, np.zeros(3))
        self._g_code = np.array([c for c, _ in gc], dtype=np.int64)
        self._g_par = np.array([p for _, p in gc]).reshape(-1, 3)
        self._o_code = np.array([c for c, _ in oc], dtype=np.int64)
        self._o_par = np.array([p for _, p in oc]).reshape(-1, 3)
        self._o_R = np.array([np.asarray(obstacle_placement(o).rotation) for o in scene.obstacles]
                             ).reshape(-1, 3, 3)
        self._o_t = np.array([np.asarray(o.position, dtype=np.float64) for o in scene.obstacles]
                             ).reshape(-1, 3)
        P = len(self.pairs)
        self._a = np.array([p.a for p in self.pairs], dtype=np.int64)
        self._b = np.array([p.b for p in self.pairs], dtype=np.int64)
        self._self = np.array([p.self_pair for p in self.pairs], dtype=bool)
        self._code_a = np.array([self._g_code[p.a] for p in self.pairs], dtype=np.int64)
        self._code_b = np.array([self._g_code[p.b] if p.self_pair else self._o_code[p.b]
                                 for p in self.pairs], dtype=np.int64)
        self.supported = (self._code_a != _NONE) & (self._code_b != _NONE)
        cap = np.zeros(P)
        for k in range(P):
            if self.supported[k]:
                pa = self._g_par[self._a[k]]
                pb = self._g_par[self._b[k]] if self._self[k] else self._o_par[self._b[k]]
                cap[k] = _inradius(int(self._code_a[k]), pa) + _inradius(int(self._code_b[k]), pb)
        self.cap = cap
        from .tolerances import ROUNDING, pair_bounds

        M = pair_bounds(robot, scene, self.pairs, meshes=False).magnitude  # meshes: no witness
        self.tolerance = WITNESS_TOLERANCE + ROUNDING * np.where(np.isfinite(M), M, 0.0)
        # Local core segments of every geometry and obstacle.
        self._g_core = np.array([np.stack(_core_local(c, p)) for c, p in gc]).reshape(-1, 2, 3)
        self._o_core = np.array([np.stack(_core_local(c, p)) for c, p in oc]).reshape(-1, 2, 3)

    # ---------------------------------------------------------------- public
    def depths_batch(self, Q: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        """Certified witness depths [m] (m, P) at configurations Q (m, n).

        Args:
            Q: Planning configurations (m, n).
            mask: (m, P) bool, the entries to evaluate (default: every supported pair).

        Returns:
            (m, P) best certified depth found per entry, 0 where none (or not evaluated).
        """
        depth, _, _, _ = self._evaluate(Q, mask)
        return depth

    def witnesses(self, q: np.ndarray, pair_indices) -> list[Witness]:
        """Witness (point and depths) of each requested pair at one configuration q (n,)."""
        idx = np.asarray(pair_indices, dtype=np.int64).reshape(-1)
        mask = np.zeros((1, len(self.pairs)), dtype=bool)
        mask[0, idx] = True
        depth, X, da, db = self._evaluate(np.asarray(q, dtype=np.float64).reshape(1, -1), mask)
        return [Witness(float(depth[0, k]), X[0, k].copy(), float(da[0, k]), float(db[0, k]))
                for k in idx]

    # ---------------------------------------------------------------- internals
    def _placements(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (m, G, 3, 3) and translations (m, G, 3) of every robot geometry."""
        G = len(self.robot.geom_model.geometryObjects)
        R = np.empty((Q.shape[0], G, 3, 3))
        t = np.empty((Q.shape[0], G, 3))
        for i, q in enumerate(Q):
            for g, M in enumerate(self.robot.geometry_placements(q)):
                R[i, g] = M.rotation
                t[i, g] = M.translation
        return R, t

    def _evaluate(self, Q: np.ndarray, mask: np.ndarray | None):
        Q = np.asarray(Q, dtype=np.float64).reshape(-1, self.robot.n)
        m, P = Q.shape[0], len(self.pairs)
        depth = np.zeros((m, P))
        X = np.full((m, P, 3), np.nan)
        da = np.full((m, P), -np.inf)
        db = np.full((m, P), -np.inf)
        sel = np.broadcast_to(self.supported[None, :], (m, P)).copy()
        if mask is not None:
            sel &= np.asarray(mask, dtype=bool).reshape(m, P)
        rows, cols = np.nonzero(sel)
        if rows.size == 0:
            return depth, X, da, db
        used = np.unique(rows)
        Rg_u, tg_u = self._placements(Q[used])
        slot = np.empty(m, dtype=np.int64)
        slot[used] = np.arange(used.size)
        r = slot[rows]
        a, b, sp = self._a[cols], self._b[cols], self._self[cols]
        # Body A: robot geometry a. Body B: geometry b (self pairs) or obstacle b.
        ca, pa = self._g_code[a], self._g_par[a]
        Ra, ta = Rg_u[r, a], tg_u[r, a]
        core_a = self._g_core[a]
        bo = np.where(sp, 0, b)
        bg = np.where(sp, b, 0)
        if self._o_code.size:
            cb = np.where(sp, self._g_code[bg], self._o_code[bo])
            pb = np.where(sp[:, None], self._g_par[bg], self._o_par[bo])
            Rb = np.where(sp[:, None, None], Rg_u[r, bg], self._o_R[bo])
            tb = np.where(sp[:, None], tg_u[r, bg], self._o_t[bo])
            core_b = np.where(sp[:, None, None], self._g_core[bg], self._o_core[bo])
        else:
            cb, pb, Rb, tb, core_b = self._g_code[bg], self._g_par[bg], Rg_u[r, bg], tg_u[r, bg], \
                self._g_core[bg]
        body_a = (ca, pa, Ra, ta)
        body_b = (cb, pb, Rb, tb)
        A0, A1 = _to_world(Ra, ta, core_a[:, 0]), _to_world(Ra, ta, core_a[:, 1])
        B0, B1 = _to_world(Rb, tb, core_b[:, 0]), _to_world(Rb, tb, core_b[:, 1])
        round_a, round_b = np.isin(ca, _ROUND), np.isin(cb, _ROUND)
        x = np.empty((rows.size, 3))
        # round-round: closest point of S_A to S_B (optimal, item 4).
        k = round_a & round_b
        if k.any():
            s = _segment_closest(A0[k], A1[k], B0[k], B1[k])
            x[k] = A0[k] + s[:, None] * (A1[k] - A0[k])
        # round-flat: line search along the round body's core (optimal up to the search).
        for k, P0, P1 in ((round_a & ~round_b, A0, A1), (~round_a & round_b, B0, B1)):
            if k.any():
                x[k], _ = _line_max(_sub(body_a, k), _sub(body_b, k), P0[k], P1[k])
        # flat-flat: best of three line searches.
        k = ~round_a & ~round_b
        if k.any():
            ba, bb = _sub(body_a, k), _sub(body_b, k)
            best_x, best_f = None, None
            for P0, P1 in ((ta[k], tb[k]), (A0[k], A1[k]), (B0[k], B1[k])):
                xi, fi = _line_max(ba, bb, P0, P1)
                if best_f is None or best_x is None:  # (both set together)
                    best_x, best_f = xi, fi
                else:
                    better = fi > best_f
                    best_x = np.where(better[:, None], xi, best_x)
                    best_f = np.maximum(fi, best_f)
            x[k] = best_x
        # Item 2: the certified value is w evaluated afresh at x.
        sa = _sd_world(body_a, x)
        sb = _sd_world(body_b, x)
        w = -(sa + sb)
        depth[rows, cols] = np.maximum(w, 0.0)
        X[rows, cols] = x
        da[rows, cols] = -sa
        db[rows, cols] = -sb
        return depth, X, da, db


def _to_world(R: np.ndarray, t: np.ndarray, p: np.ndarray) -> np.ndarray:
    return np.einsum("nij,nj->ni", R, p) + t


def _sub(body, k):
    return tuple(v[k] for v in body)


def _sd_world(body, X: np.ndarray) -> np.ndarray:
    code, par, R, t = body
    local = np.einsum("nji,nj->ni", R, X - t)  # R^T (X - t)
    return signed_distance_local(code, par, local)


def _line_max(body_a, body_b, P0: np.ndarray, P1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Maximise the concave w(P0 + t (P1 - P0)) over t in [0, 1] (scan, then golden section).

    Returns the best point found (N, 3) and its w (N,). Every evaluated point is a valid witness;
    the best one is kept.
    """
    D = P1 - P0

    def f(t: np.ndarray) -> np.ndarray:
        X = P0 + t[:, None] * D
        return -(_sd_world(body_a, X) + _sd_world(body_b, X))

    N = P0.shape[0]
    grid = np.linspace(0.0, 1.0, _SCAN)
    F = np.stack([f(np.full(N, g)) for g in grid], axis=1)
    i = np.argmax(F, axis=1)
    best_t, best_f = grid[i], F[np.arange(N), i]
    lo = grid[np.maximum(i - 1, 0)]
    hi = grid[np.minimum(i + 1, _SCAN - 1)]
    x1 = hi - _GOLDEN * (hi - lo)
    x2 = lo + _GOLDEN * (hi - lo)
    f1, f2 = f(x1), f(x2)
    for _ in range(_GOLDEN_STEPS):
        right = f1 < f2  # the maximum lies in [x1, hi]
        lo = np.where(right, x1, lo)
        hi = np.where(right, hi, x2)
        new_x1 = np.where(right, x2, hi - _GOLDEN * (hi - lo))
        new_x2 = np.where(right, lo + _GOLDEN * (hi - lo), x1)
        xn = np.where(right, new_x2, new_x1)
        fn = f(xn)
        f1, f2 = np.where(right, f2, fn), np.where(right, fn, f1)
        x1, x2 = new_x1, new_x2
        better = fn > best_f
        best_t = np.where(better, xn, best_t)
        best_f = np.where(better, fn, best_f)
    return P0 + best_t[:, None] * D, best_f


# ============================================================================ module functions
_CACHE: dict[tuple[int, int], WitnessDepth] = {}
_CACHE_SIZE = 8


def _evaluator(robot: Robot, scene: Scene) -> WitnessDepth:
    """A cached :class:`WitnessDepth` (the cache holds the objects, so their ids stay unique)."""
    key = (id(robot), id(scene))
    ev = _CACHE.get(key)
    if ev is None or ev.robot is not robot or ev.scene is not scene:
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        ev = WitnessDepth(robot, scene)
        _CACHE[key] = ev
    return ev


def witness_depths(robot: Robot, scene: Scene, q: np.ndarray, pair_indices) -> np.ndarray:
    """Certified witness depth [m] of each requested pair at one configuration.

    Args:
        robot: The robot.
        scene: The obstacles.
        q: Planning configuration (n,).
        pair_indices: Indices into :func:`~cspace_ompl.distance.base.build_pairs` (robot, scene).

    Returns:
        (len(pair_indices),) depth per requested pair, 0 when no witness is found (or the pair
        involves a mesh). A depth w proves: if every point of the pair's bodies moves by at most
        rho_A, rho_B with w - tol > rho_A + rho_B, the bodies still intersect, tol the pair's
        :attr:`WitnessDepth.tolerance` (WITNESS_TOLERANCE near the origin).
    """
    ev = _evaluator(robot, scene)
    idx = np.asarray(pair_indices, dtype=np.int64).reshape(-1)
    mask = np.zeros((1, len(ev.pairs)), dtype=bool)
    mask[0, idx] = True
    return ev.depths_batch(np.asarray(q, dtype=np.float64).reshape(1, -1), mask)[0, idx]


def witness_depths_batch(robot: Robot, scene: Scene, Q: np.ndarray,
                         mask: np.ndarray | None = None) -> np.ndarray:
    """Certified witness depths [m] (m, P) for configurations Q (m, n); ``mask`` (m, P) selects
    the entries to evaluate (default all). Pair columns follow ``build_pairs(robot, scene)``."""
    return _evaluator(robot, scene).depths_batch(Q, mask)
