"""Certified lower (and upper) bounds on pair distances from closed forms, many configurations at once.

The certified segment check (:func:`cspace_ompl.segment.certify_segment`) needs, at every
evaluated configuration, a number L_p <= d_p for each pair p (robot geometry against obstacle, and
self pairs; :func:`~cspace_ompl.distance.base.build_pairs` order), not the exact distance. This
module computes such lower bounds for primitive bodies in vectorised numpy after one batched
forward kinematics (:mod:`.batch_fk`), together with upper bounds that can prove a collision, so
that a caller can decide many configurations without asking coal.

Bodies. A robot sphere or capsule is a *core* segment S = {c + s a : s in [-1, 1]} (a = 0 for a
sphere; |a| the capsule's half-length along its local z) inflated by its radius r:
A = S + B(r). Obstacles: boxes and solid cylinders (convex solids K with the support functions
h_box(n) = sum_k e_k |n_k| and h_cyl(n) = rho |(n_x, n_y)| + l |n_z| in their own frames, e the
half extents, rho the radius, l the half-length), and spheres and capsules (core segment
S' + B(r')). Anything else (meshes, other robot shapes) is not supported: its pairs get -inf (a
valid lower bound that sends the caller to the exact backend) and +inf as upper bound.

1. Plane lemma. For any vector n with |n| <= 1, every x in A and y in K + B(r'):
       |x - y| >= n . (x - y) >= min_{z in S} n . z - r - h_K(n) - r',
   since n . x >= n . z - r |n| for the core point z within r of x, and n . y <= h_K(n) + r'.
   So when the right side is positive the bodies are disjoint and their signed distance (their
   separation distance) is at least the right side; n . z is linear along S, so its minimum over
   S is at an end. Any n gives a valid bound: how n is chosen only decides how tight it is.

2. Lines. Applied to the single core point x(s) = c + s a, the lemma says that for every n with
   |n| <= 1 the affine function l_n(s) = n . x(s) - h_K(n) satisfies
   f(s) := dist(x(s), K) >= l_n(s) for every s. Hence for any two such lines l_1, l_2
       min_{s in [-1, 1]} f(s) >= m(l_1, l_2) := min_{s in [-1, 1]} max(l_1(s), l_2(s)),
   and dist(A, K) >= m(l_1, l_2) - r (:func:`_two_line_min` evaluates m). Choosing
   n = (x(s_i) - pi_K(x(s_i))) / |x(s_i) - pi_K(x(s_i))| (pi_K the nearest point of K, closed form)
   makes l_n the tangent of the convex function f at s_i (l_n(s_i) = f(s_i) exactly:
   :func:`_box_gap`, :func:`_cylinder_gap`), so the bound converges to the exact distance as the
   two tangent points close in on the minimiser (:func:`_tangent_search`, a bracketing cutting-
   plane search). For a sphere (a = 0) one tangent gives f(0) exactly.

3. Segment pairs (robot capsule or sphere against an obstacle sphere or capsule, and self pairs):
   the lemma with K the other core segment {c' + t a'}, h_K(n) = n . c' + |n . a'|, so
   d >= n . (c - c') - |n . a| - |n . a'| - r - r', with n = (x - y) / |x - y| for closest points
   x, y of the two cores found by minimising |x - y|^2 in closed form (:func:`_segment_pair`);
   at the true closest points this is the exact distance.

4. First stage. Every pair first gets the bound of a ball around the core's centre:
   d(A, K) >= f(0) - |a| - r - r' (every core point is within |a| of c; for segment pairs
   |c - c'| - |a| - |a'| - r - r'). Exact for spheres. Only pairs whose first-stage bound is below
   the caller's ``refine_below`` go through items 2-3 (the first stage costs a quarter of them).

5. Upper bounds and collisions. A robot core point x and a point y of the obstacle's core
   (y = pi_K(x) for boxes and cylinders) give d(A, K) <= |x - y| - r - r' whenever that is
   >= 0: the points x + r u and y - r' u, u = (y - x) / |y - x|, lie in A and in K + B(r').
   When |x - y| < r + r' the point z of [x, y] at distance min(r, |x - y|) from x lies in A and
   within r' of y, so in K + B(r'): the bodies intersect (the point witness of :mod:`.witness`,
   item 2, with no motion). So an upper bound below 0 proves the configuration in collision.

6. Floating point. The computed world points differ from the exact ones by at most the forward
   kinematics bound delta (:meth:`~.batch_fk.BatchKinematics.error_bound`): core ends c +- a by
   2 delta; since both bounds are 1-Lipschitz in the positions of the bodies, moving them by
   2 delta (4 delta for a self pair) changes them by at most that. The map into an obstacle's
   frame (R^T x - R^T t_o, one 4-term dot product per coordinate, R from the obstacle's
   quaternion with |R^T R - I| <= omega, refused above 1e-12) errs by 4.01 eps (|x| + |t_o|)
   + 3 omega |x - t_o| per coordinate. The tangent line at s_i is evaluated as
   alpha + beta s with alpha = f(s_i) - beta s_i: in exact arithmetic on the computed gap vector
   w (rounded once from |x| - e, exact in sign) n = w / |w| gives n . x - h_K(n) = |w|, so alpha,
   beta are the coefficients of a valid line up to 8 eps (f + |a| + |x| + e); evaluating
   lines, the two-line minimum and the final subtractions of the radii adds 4 eps per term.
   Collecting the terms, every bound is within EVAL_ULPS eps (1 + M) of a valid one, with M the
   sum of the coordinate norms and lengths involved (robot reach + largest point, obstacle
   position + extent, radii); :data:`EVAL_ULPS` keeps a factor ~4 over the count. The lower
   bound is lowered, and the upper bound raised, by that allowance plus the kinematic term.
   A lower bound that is not > 0 afterwards becomes -inf (item 1 needs a positive right side: no
   closed form here is a penetration depth); configurations with a non-finite coordinate get
   -inf / +inf everywhere.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from ..robot import Robot
from ..scene import BOX, CAPSULE, CYLINDER, SPHERE, Scene
from .base import Pair, build_pairs
from .batch_fk import BatchKinematics
from .shapes import obstacle_placement

logger = logging.getLogger(__name__)

__all__ = ["EVAL_ULPS", "PairBounds", "PrimitiveBounds", "Verdict"]

_EPS = float(np.finfo(np.float64).eps)

#: Floating-point allowance of the closed forms [ulps per metre of the magnitudes involved]
#: (module docstring, item 6: about 40 counted, kept at ~4x).
EVAL_ULPS = 160.0

#: Configurations evaluated per slice of a large batch (the temporaries of a slice stay in cache;
#: scripts/bench_primitive.py shows the cost per configuration flattening out by m = 32-64).
_CHUNK = 64

#: Largest |R^T R - I| entry accepted for an obstacle rotation (R^T serves as its inverse).
_ORTHONORMAL_TOL = 1e-12

#: Cutting-plane steps of :func:`_tangent_search` (capsules against cylinders) after the centre
#: and end tangents. Measured on random segments and boxes (the same search), exact - lower
#: <= |a|^2 / (8 4^steps d) at distance d: near contact it shrinks only fourfold per step, so
#: boxes use the exact minimiser of :func:`_box_search` instead; tests/test_primitive.py and
#: scripts/bench_primitive.py measure both.
SEARCH_STEPS = 6


class Verdict(IntEnum):
    """Three-way collision verdict of one configuration (stored as int8, values fixed)."""

    UNKNOWN = 0  #: neither proof holds: ask the exact backend
    FREE = 1  #: every pair has a positive lower bound
    COLLIDING = 2  #: some pair's upper bound is negative: two bodies intersect


@dataclass(frozen=True)
class PairBounds:
    """Certified bounds on the signed distance [m] of every pair, (m, P) each.

    Attributes:
        lower: lower <= signed distance; either > 0 or -inf (unsupported, or not proved apart).
        upper: A value below 0 proves the pair in contact; a value >= 0 is an upper bound on the
            separation distance; +inf when nothing is known.
    """

    lower: np.ndarray
    upper: np.ndarray


# ============================================================================ closed forms
def _dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Dot products over the leading coordinate axis: (3, ...) x (3, ...) -> (...)."""
    return np.einsum("k...,k...->...", u, v)


def _box_distance(x: np.ndarray, e: np.ndarray) -> np.ndarray:
    """|x - pi(x)| of points x (3, ...) to boxes of half extents e (3, ...), in the boxes'
    frames: |max(|x| - e, 0)|."""
    w = np.abs(x)
    w -= e
    np.maximum(w, 0.0, out=w)
    return np.sqrt(_dot(w, w))


def _cylinder_distance(x: np.ndarray, par: np.ndarray) -> np.ndarray:
    """|x - pi(x)| of points x (3, ...) to solid cylinders par = (radius, radius, half-length)
    (3, ...), in their frames: |(max(|(x, y)| - radius, 0), max(|z| - half-length, 0))|."""
    wr = np.sqrt(_dot(x[:2], x[:2]))
    wr -= par[0]
    np.maximum(wr, 0.0, out=wr)
    wz = np.abs(x[2])
    wz -= par[2]
    np.maximum(wz, 0.0, out=wz)
    return np.sqrt(wr * wr + wz * wz)


def _box_gap(x: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(v, |v|), v = x - pi(x) = sign(x) max(|x| - e, 0), for points x (3, N) in the frames of
    boxes of half extents e (3, N)."""
    v = np.abs(x)
    v -= e
    np.maximum(v, 0.0, out=v)
    np.copysign(v, x, out=v)
    return v, np.sqrt(_dot(v, v))


def _cylinder_gap(x: np.ndarray, par: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(v, |v|), v = x - pi(x), for points x (3, N) in the frames of solid cylinders
    par = (radius, radius, half-length) (3, N): the radial excess max(|(x, y)| - radius, 0)
    along (x, y) / |(x, y)|, and sign(z) max(|z| - half-length, 0) along z."""
    v = np.empty_like(x)
    rad = np.sqrt(x[0] * x[0] + x[1] * x[1])
    scale = np.maximum(rad - par[0], 0.0)
    np.divide(scale, rad, out=scale, where=rad > 0.0)
    np.multiply(x[:2], scale, out=v[:2])
    np.copysign(np.maximum(np.abs(x[2]) - par[2], 0.0), x[2], out=v[2])
    return v, np.sqrt(_dot(v, v))


def _tangent(gap, c: np.ndarray, a: np.ndarray, par: np.ndarray,
             s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """f(s) (N,) and the tangent line (s, alpha, beta) (3, N) of f at s: f(t) >= alpha + beta t
    (module docstring, item 2; n = v / |v|, beta = n . a, alpha = f(s) - beta s)."""
    x = c + s * a
    v, f = gap(x, par)
    beta = np.divide(_dot(v, a), f, out=np.zeros_like(f), where=f > 0.0)
    return f, np.stack([s, f - beta * s, beta])


def _two_line_min(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """A lower bound on min_{t in [-1, 1]} max(l_1(t), l_2(t)) for any two lines
    l_i(t) = alpha_i + beta_i t, given as rows (s, alpha, beta) (3, N).

    g = max(l_1, l_2) is convex. If the slopes do not have strictly opposite signs, g is monotone
    on [-1, 1] (both lines non-decreasing, or both non-increasing) and its minimum is
    min(g(-1), g(1)). If they do, the minimum of g over the whole line is its value v at the
    crossing t*, and for every u: if u <= t* the increasing line is <= v at u, if u >= t* the
    decreasing one is, so min(l_1(u), l_2(u)) <= v <= min_{[-1, 1]} g. The returned
    min(g(-1), g(1), [opposite signs: min(l_1(u), l_2(u))]) is therefore never above the minimum,
    whatever u is (u = the computed crossing, clipped into [-1, 1], makes it equal in exact
    arithmetic).
    """
    _, al, bl = left
    _, ar, br = right
    env = np.minimum(np.maximum(al - bl, ar - br), np.maximum(al + bl, ar + br))
    opp = ((bl < 0.0) & (br > 0.0)) | ((bl > 0.0) & (br < 0.0))
    if opp.any():
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.clip((al - ar) / (br - bl), -1.0, 1.0)
        env = np.where(opp, np.minimum(env, np.minimum(al + bl * u, ar + br * u)), env)
    return env


def _box_search(c: np.ndarray, a: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) bounds on min_{t in [-1, 1]} dist(c + t a, box) for N cores (3, N) in the
    frames of boxes of half extents e (3, N).

    The minimiser (a candidate only). F(t) = f(t)^2 / 2 is convex and C^1 with the derivative
    g(t) = v(t) . a, v(t) = x(t) - clip(x(t), -e, e): piecewise linear, non-decreasing, with
    kinks only where a coordinate crosses a face plane, t = (+-e_k - c_k) / a_k. Among these
    (clipped into [-1, 1]) and the ends, let t_lo be the largest with g <= 0 and t_hi the
    smallest with g >= 0; no kink lies strictly between them, so g is linear there and its root
    t* = t_lo - g_lo (t_hi - t_lo) / (g_hi - g_lo) minimises f (t* = -1 when g > 0 everywhere,
    1 when g < 0 everywhere). The bound is the tangent at t*, min over [-1, 1] of its line
    (:func:`_two_line_min` of the line with itself, item 2): the exact distance up to rounding,
    since the line's slope f'(t*) vanishes at an interior minimiser and has the right sign at an
    end. The upper bound is f(t*) (item 5).
    """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        kinks = np.concatenate([(e - c) / a, (-e - c) / a])  # (6, N); a_k = 0: inf or nan
    kinks = np.clip(np.nan_to_num(kinks, nan=-1.0), -1.0, 1.0)
    N = c.shape[1]
    T = np.concatenate([kinks, -np.ones((1, N)), np.ones((1, N))])  # (8, N)
    X = c + T[:, None, :] * a  # (8, 3, N)
    V = X - np.clip(X, -e, e)
    G = np.einsum("jkn,kn->jn", V, a)
    cols = np.arange(N)
    j_lo = np.argmax(np.where(G <= 0.0, T, -np.inf), axis=0)
    j_hi = np.argmin(np.where(G >= 0.0, T, np.inf), axis=0)
    t_lo, g_lo, t_hi, g_hi = T[j_lo, cols], G[j_lo, cols], T[j_hi, cols], G[j_hi, cols]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(g_hi > g_lo, t_lo - g_lo * (t_hi - t_lo) / (g_hi - g_lo), t_lo)
    t = np.where(G[-2] > 0.0, -1.0, np.where(G[-1] < 0.0, 1.0, np.clip(t, -1.0, 1.0)))
    f, line = _tangent(_box_gap, c, a, e, t)
    return _two_line_min(line, line), f


def _tangent_search(gap, c: np.ndarray, a: np.ndarray, par: np.ndarray,
                    steps: int) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) bounds on min_{t in [-1, 1]} dist(c + t a, K) for N cores (3, N) in the
    frames of their convex bodies K with parameters par (3, N) and closed-form gap vectors
    ``gap`` (:func:`_cylinder_gap`; :func:`_box_gap` works too, tests compare the two searches).

    Tangents at the centre and at the end its slope points to bracket the minimiser of the
    convex f; each step adds the tangent at the crossing of the bracket's two lines and keeps
    the two lines whose slopes still have opposite signs (a cutting-plane search; the gap shrinks
    about fourfold per step, :data:`SEARCH_STEPS`). The lower bound is :func:`_two_line_min` of
    the final two lines (valid for any lines, item 2); the upper bound the smallest f evaluated
    (item 5). Only the tightness depends on f being convex.
    """
    N = c.shape[1]
    f0, l0 = _tangent(gap, c, a, par, np.zeros(N))
    right = l0[2] < 0.0  # the minimiser lies in [0, 1]
    fe, le = _tangent(gap, c, a, par, np.where(right, 1.0, -1.0))
    left, rght = np.where(right, l0, le), np.where(right, le, l0)
    upper = np.minimum(f0, fe)
    for _ in range(steps):
        (sl, al, bl), (sr, ar, br) = left, rght
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.clip((al - ar) / (br - bl), sl, sr)
        s = np.where((bl < 0.0) & (br > 0.0), u, np.where(bl >= 0.0, sl, sr))
        fs, ls = _tangent(gap, c, a, par, s)
        upper = np.minimum(upper, fs)
        go = ls[2] >= 0.0  # the minimiser lies left of s: s becomes the right end
        left, rght = np.where(go, left, ls), np.where(go, ls, rght)
    return _two_line_min(left, rght), upper


def _segment_pair(c1: np.ndarray, a1: np.ndarray, c2: np.ndarray,
                  a2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) bounds on the distance between segments {c_i + t a_i : t in [-1, 1]}
    (3, N) each.

    Closest points (a candidate only): phi(s, t) = |r + s a1 - t a2|^2, r = c1 - c2, is a convex
    quadratic; its stationary point s = (B E - C D) / (A C - B^2) (A = a1.a1, B = a1.a2,
    C = a2.a2, D = a1.r, E = a2.r), clipped into [-1, 1], then exact minimisation in t, in s and
    in t again (each a clipped projection, (E + s B) / C and (B t - D) / A), never increase phi.
    upper = |x - y| (item 5); lower = item 3's plane bound with n = (x - y) / |x - y|.
    """
    r = c1 - c2
    A, B, C = _dot(a1, a1), _dot(a1, a2), _dot(a2, a2)
    D, E = _dot(a1, r), _dot(a2, r)
    den = A * C - B * B
    zero = np.zeros_like(A)
    s = np.clip(np.divide(B * E - C * D, den, out=zero.copy(), where=den > 1e-12 * A * C), -1, 1)
    t = np.clip(np.divide(E + s * B, C, out=zero.copy(), where=C > 0.0), -1.0, 1.0)
    s = np.clip(np.divide(B * t - D, A, out=zero.copy(), where=A > 0.0), -1.0, 1.0)
    t = np.clip(np.divide(E + s * B, C, out=zero.copy(), where=C > 0.0), -1.0, 1.0)
    v = r + s * a1 - t * a2
    dist = np.sqrt(_dot(v, v))
    n = np.divide(v, dist, out=np.zeros_like(v), where=dist > 0.0)
    return _dot(n, r) - np.abs(_dot(n, a1)) - np.abs(_dot(n, a2)), dist


# ============================================================================ the evaluator
class PrimitiveBounds:
    """Certified bounds on every pair's signed distance from closed forms (module docstring).

    Args:
        robot: The robot.
        scene: The obstacles.
        pairs: The pair list whose columns the answers use (default :func:`build_pairs`; pass a
            backend's ``pairs`` to share its order).
        steps: Cutting-plane steps of the capsule-against-box/cylinder search (item 2).

    Attributes:
        pairs: The pairs.
        supported: (P,) True where both bodies are primitives this module bounds.
    """

    def __init__(self, robot: Robot, scene: Scene, pairs: tuple[Pair, ...] | None = None,
                 steps: int = SEARCH_STEPS) -> None:
        self.robot, self.scene = robot, scene
        self.pairs = tuple(build_pairs(robot, scene) if pairs is None else pairs)
        self.steps = int(steps)
        self.fk = BatchKinematics(robot)
        self._robot_cores()
        col = {(p.a, p.b, p.self_pair): k for k, p in enumerate(self.pairs)}
        usable = self._usable_obstacles()
        self._flat_obstacles(usable, col)
        self._segment_entries(usable, col)
        supported = np.zeros(len(self.pairs), dtype=bool)
        for cols in (self._flat_cols, self._seg_cols):
            supported[cols[cols >= 0]] = True
        self.supported = supported

    # ---------------------------------------------------------------- set-up
    def _robot_cores(self) -> None:
        """Centres and half-axes (anchor frames) of the robot's spheres and capsules."""
        gs, slots, cen, hax, rad = [], [], [], [], []
        for gi, g in enumerate(self.robot.geom_model.geometryObjects):
            kind = type(g.geometry).__name__
            if kind not in ("Sphere", "Capsule"):
                continue
            slot, A = self.fk.anchor_placement(g.parentJoint)
            M = A @ np.asarray(g.placement.homogeneous)
            h = float(g.geometry.halfLength) if kind == "Capsule" else 0.0
            gs.append(gi)
            slots.append(slot)
            cen.append(M[:, 3])
            hax.append(np.append(M[:3, 2] * h, 0.0))
            rad.append(float(g.geometry.radius))
        self._gs = np.array(gs, dtype=np.int64)
        self._local = {g: k for k, g in enumerate(gs)}
        self._r = np.array(rad, dtype=np.float64)
        self._h = np.array([np.linalg.norm(v[:3]) for v in hax], dtype=np.float64)
        self._long = self._h > 0.0
        slots_a = np.array(slots, dtype=np.int64)
        self._Zc, self._Z0c, norm_c = self.fk.operator(slots_a, np.array(cen).reshape(-1, 4))
        self._Za, self._Z0a, _ = self.fk.operator(slots_a, np.array(hax).reshape(-1, 4))
        self._point_norm = norm_c + float(self._h.max(initial=0.0))

    def _usable_obstacles(self) -> list[bool]:
        """Primitive obstacles with an orthonormal rotation (item 6), and the magnitude term."""
        usable, mags = [], [0.0]
        for o in self.scene.obstacles:
            R = np.asarray(obstacle_placement(o).rotation)
            omega = float(np.max(np.abs(R.T @ R - np.eye(3))))
            primitive = o.kind in (BOX, CYLINDER, SPHERE, CAPSULE)
            ok = primitive and omega <= _ORTHONORMAL_TOL
            if primitive and not ok:
                logger.warning("obstacle %s: quaternion %s is not a unit quaternion; its pairs "
                               "get no primitive bounds", o.name, o.quat)
            usable.append(ok)
            if ok:  # |t_o| + extent, and item 6's 3 omega |x - t_o| <= 3 omega (|x| + |t_o|)
                t = float(np.linalg.norm(o.position))
                mags.append(t + float(np.sum(o.size)) + 3.0 * omega / _EPS * (10.0 + 2 * t))
        self._mag = max(mags) + float(self._r.max(initial=0.0))
        return usable

    def _flat_obstacles(self, usable: list[bool], col: dict) -> None:
        """Boxes, then cylinders: the local-frame map W and the (geometry, obstacle) columns."""
        obs = self.scene.obstacles
        idx = [i for i, o in enumerate(obs) if usable[i] and o.kind == BOX]
        self._n_box = len(idx)
        idx += [i for i, o in enumerate(obs) if usable[i] and o.kind == CYLINDER]
        par = [np.asarray(obs[i].size, dtype=np.float64) / 2.0 if obs[i].kind == BOX else
               np.array([obs[i].size[0], obs[i].size[0], obs[i].size[1] / 2.0]) for i in idx]
        self._par = np.array(par, dtype=np.float64).reshape(-1, 3).T  # (3, Of)
        self._is_cyl = np.arange(len(idx)) >= self._n_box
        # Row (k Of + o) maps a homogeneous world point to coordinate k in obstacle o's frame.
        W = np.zeros((3, len(idx), 4))
        for j, i in enumerate(idx):
            pl = obstacle_placement(obs[i])
            R, t = np.asarray(pl.rotation), np.asarray(pl.translation)
            W[:, j, :3] = R.T
            W[:, j, 3] = -(R.T @ t)
        self._W = W.reshape(-1, 4)
        self._W3 = np.ascontiguousarray(self._W[:, :3])
        self._par_b = self._par[:, :self._n_box, None, None]
        self._par_c = self._par[:, self._n_box:, None, None]
        self._n_flat = len(idx)
        self._flat_cols = np.array([col.get((int(g), i, False), -1) for g in self._gs for i in idx],
                                   dtype=np.int64)

    def _segment_entries(self, usable: list[bool], col: dict) -> None:
        """Self pairs, then (geometry, obstacle sphere / capsule): core indices and columns."""
        obs = self.scene.obstacles
        self_pairs = [(k, self._local[p.a], self._local[p.b]) for k, p in enumerate(self.pairs)
                      if p.self_pair and p.a in self._local and p.b in self._local]
        rnd = [i for i, o in enumerate(obs) if usable[i] and o.kind in (SPHERE, CAPSULE)]
        G = len(self._gs)
        self._seg_a = np.array([a for _, a, _ in self_pairs] + [g for g in range(G) for _ in rnd],
                               dtype=np.int64)
        self._seg_b = np.array([b for _, _, b in self_pairs], dtype=np.int64)
        self._seg_cols = np.array([k for k, _, _ in self_pairs]
                                  + [col.get((int(self._gs[g]), i, False), -1)
                                     for g in range(G) for i in rnd], dtype=np.int64)
        oc = np.array([obs[i].position for i in rnd], dtype=np.float64).reshape(-1, 3)
        oa = np.array([np.asarray(obstacle_placement(obs[i]).rotation)[:, 2]
                       * (obs[i].size[1] / 2.0 if obs[i].kind == CAPSULE else 0.0) for i in rnd],
                      dtype=np.float64).reshape(-1, 3)
        self._obs_c = np.tile(oc, (G, 1)).T  # (3, G * Or), geometry-major like the columns
        self._obs_a = np.tile(oa, (G, 1)).T
        r_o = np.tile(np.array([obs[i].size[0] for i in rnd], dtype=np.float64), G)
        h_o = np.linalg.norm(self._obs_a, axis=0)
        a, b = self._seg_a, self._seg_b
        S = b.size
        self._seg_rr = self._r[a] + np.concatenate([self._r[b], r_o])
        self._seg_hh = self._h[a] + np.concatenate([self._h[b], h_o])
        self._seg_long = self._seg_hh > 0.0
        self._n_self = S

    # ---------------------------------------------------------------- public
    def lower_bounds(self, Q: np.ndarray, refine_below: float | np.ndarray = np.inf) -> np.ndarray:
        """Certified lower bounds [m] (m, P) on every pair's signed distance (> 0 or -inf);
        ``refine_below`` as in :meth:`bounds` (the upper bounds are not computed)."""
        return self._evaluate(Q, refine_below, want_upper=False).lower

    def bounds(self, Q: np.ndarray, refine_below: float | np.ndarray = np.inf) -> PairBounds:
        """Lower and upper bounds (m, P) for planning configurations Q (m, n).

        Args:
            Q: Configurations (m, n) [rad or m].
            refine_below: Pairs whose first-stage bound (item 4) is below this [m] (a number,
                or (P,) / (m, P)) get the tangent or closest-point bounds (items 2-3); the others
                keep their first-stage bound, valid but up to the cores' half-lengths looser.
                ``np.inf`` (default): refine every pair; 0: just enough for :meth:`verdicts`.
        """
        return self._evaluate(Q, refine_below, want_upper=True)

    def verdicts(self, Q: np.ndarray) -> np.ndarray:
        """(m,) int8 :class:`Verdict` per configuration: FREE when every pair's lower bound is
        positive (no pairs: FREE), COLLIDING when some pair's upper bound is negative (item 5),
        else UNKNOWN. Both can never hold at once (each is a proof)."""
        b = self.bounds(Q, refine_below=0.0)
        free = np.all(b.lower > 0.0, axis=1)
        hit = np.any(b.upper < 0.0, axis=1)
        out = np.full(free.shape, Verdict.UNKNOWN, dtype=np.int8)
        out[free] = Verdict.FREE
        out[hit & ~free] = Verdict.COLLIDING
        return out

    # ---------------------------------------------------------------- internals
    def _evaluate(self, Q: np.ndarray, refine_below, want_upper: bool) -> PairBounds:
        Q = np.asarray(Q, dtype=np.float64).reshape(-1, self.robot.n)
        m, P = Q.shape[0], len(self.pairs)
        if m > _CHUNK:  # keep the temporaries in cache: large batches run in slices
            rb = np.asarray(refine_below, dtype=np.float64)
            rb = np.broadcast_to(rb, (m, P)) if rb.ndim else rb
            parts = [self._evaluate(Q[k:k + _CHUNK], rb[k:k + _CHUNK] if rb.ndim else rb,
                                    want_upper) for k in range(0, m, _CHUNK)]
            return PairBounds(np.concatenate([b.lower for b in parts]),
                              np.concatenate([b.upper for b in parts]))
        lower = np.full((m, P), -np.inf)
        upper = np.full((m, P), np.inf) if want_upper else None
        if m == 0 or not self.supported.any():
            return PairBounds(lower, np.full((m, P), np.inf) if upper is None else upper)
        rb = np.asarray(refine_below, dtype=np.float64)
        if rb.ndim:
            rb = np.broadcast_to(rb, (m, P))
        allow = self._allowance(Q)
        H = self.fk.frames(Q)
        Xc = self.fk.apply(H, self._Zc, self._Z0c)  # (4, m, G) core centres
        Xa = self.fk.apply(H, self._Za, self._Z0a)  # (4, m, G) core half-axes (w = 0)
        if self._n_flat:
            self._flat_pairs(Xc, Xa, allow, rb, lower, upper)
        if self._seg_cols.size:
            self._segment_pairs(Xc, Xa, allow, rb, lower, upper)
        bad = ~np.all(np.isfinite(Q), axis=1)
        lower[bad] = -np.inf
        lower[~(lower > 0.0)] = -np.inf  # NaN and non-positive
        if upper is None:
            return PairBounds(lower, np.full((m, P), np.inf))
        upper[bad] = np.inf
        upper[np.isnan(upper)] = np.inf
        return PairBounds(lower, upper)

    def _allowance(self, Q: np.ndarray) -> np.ndarray:
        """(m,) item 6's allowance [m]: 4 delta (a self pair moves both bodies) + EVAL_ULPS eps
        (1 + M), M = the robot reach (prismatic offsets included) + the largest obstacle
        magnitude and radius."""
        reach = self.fk.reach_of(Q, self._point_norm)
        return 4.0 * self.fk.error_bound(Q, self._point_norm) + EVAL_ULPS * _EPS * (
            1.0 + reach + self._mag)

    @staticmethod
    def _store(out: np.ndarray, cols: np.ndarray, vals: np.ndarray) -> None:
        """out[:, cols] = vals (m, len(cols)) for the columns that are pairs (cols >= 0)."""
        keep = cols >= 0
        if keep.all():
            out[:, cols] = vals
        else:
            out[:, cols[keep]] = vals[:, keep]

    def _flat_pairs(self, Xc: np.ndarray, Xa: np.ndarray, allow: np.ndarray, rb,
                    lower: np.ndarray, upper: np.ndarray | None) -> None:
        """Robot cores against boxes and cylinders (items 2, 4, 5), in the obstacles' frames."""
        _, m, G = Xc.shape
        Of, nb, mG = self._n_flat, self._n_box, m * Xc.shape[2]
        C = (self._W @ Xc.reshape(4, mG)).reshape(3, Of, m, G)  # coordinate, obstacle, m, g
        f = np.empty((Of, m, G))
        if nb:
            f[:nb] = _box_distance(C[:, :nb], self._par_b)
        if nb < Of:
            f[nb:] = _cylinder_distance(C[:, nb:], self._par_c)
        shift = self._r + allow[:, None]  # (m, G): radius + allowance
        lo = f - (shift + self._h)  # item 4
        if np.ndim(rb) == 0:
            todo = np.flatnonzero(lo < np.where(self._long, float(rb), -np.inf))
        else:
            thr = rb[:, np.maximum(self._flat_cols, 0)].reshape(m, G, Of).transpose(2, 0, 1)
            todo = np.flatnonzero((lo < thr) & self._long)
        up = None if upper is None else f - (shift - 2.0 * allow[:, None])  # item 5
        if todo.size:
            o = todo // mG
            rest = todo - o * mG  # i G + g
            A = (self._W3 @ Xa[:3].reshape(3, mG)).reshape(3, -1)
            c, a, par = (np.take(C.reshape(3, -1), todo, axis=1), np.take(A, todo, axis=1),
                         np.take(self._par, o, axis=1))
            lo_n, up_n = np.empty(todo.size), np.empty(todo.size)
            box = o < nb
            if box.all():
                lo_n, up_n = _box_search(c, a, par)
            else:
                cyl = ~box
                lo_n[box], up_n[box] = _box_search(c[:, box], a[:, box], par[:, box])
                lo_n[cyl], up_n[cyl] = _tangent_search(_cylinder_gap, c[:, cyl], a[:, cyl],
                                                       par[:, cyl], self.steps)
            sh = np.take(shift, rest)
            lo_f = lo.reshape(-1)
            lo_f[todo] = np.maximum(lo_f[todo], lo_n - sh)  # both are valid bounds
            if up is not None:
                up_f = up.reshape(-1)
                up_f[todo] = np.minimum(up_f[todo], up_n - sh + 2.0 * np.take(allow, rest // G))
        self._store(lower, self._flat_cols, lo.transpose(1, 2, 0).reshape(m, G * Of))
        if up is not None:
            self._store(upper, self._flat_cols, up.transpose(1, 2, 0).reshape(m, G * Of))

    def _segment_pairs(self, Xc: np.ndarray, Xa: np.ndarray, allow: np.ndarray, rb,
                       lower: np.ndarray, upper: np.ndarray | None) -> None:
        """Self pairs and robot cores against obstacle spheres and capsules (items 3-5)."""
        m, S, E = Xc.shape[1], self._n_self, self._seg_cols.size
        ca, cb = self._partner_arrays(Xc, self._obs_c)  # (3, m, E) each
        d = ca - cb
        dist = np.sqrt(_dot(d, d))  # (m, E)
        shift = self._seg_rr + allow[:, None]  # radii + allowance
        lo = dist - (shift + self._seg_hh)  # item 4
        if np.ndim(rb) == 0:
            todo = np.flatnonzero(lo < np.where(self._seg_long, float(rb), -np.inf))
        else:
            todo = np.flatnonzero((lo < rb[:, np.maximum(self._seg_cols, 0)]) & self._seg_long)
        up = None if upper is None else dist - (shift - 2.0 * allow[:, None])
        if todo.size:
            aa, ab = self._partner_arrays(Xa, self._obs_a)

            def pick(X: np.ndarray) -> np.ndarray:
                return np.take(X.reshape(3, -1), todo, axis=1)

            lo_n, up_n = _segment_pair(pick(ca), pick(aa), pick(cb), pick(ab))
            sh = np.take(shift, todo)
            lo_f = lo.reshape(-1)
            lo_f[todo] = np.maximum(lo_f[todo], lo_n - sh)  # both are valid bounds
            if up is not None:
                up_f = up.reshape(-1)
                up_f[todo] = np.minimum(up_f[todo], up_n - sh + 2.0 * np.take(allow, todo // E))
        self._store(lower, self._seg_cols, lo)
        if up is not None:
            self._store(upper, self._seg_cols, up)

    def _partner_arrays(self, X: np.ndarray, obstacle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(first, second) body's vectors (3, m, E) of every segment entry: robot geometry a;
        robot geometry b (self pairs) or the obstacle's (``obstacle`` (3, E - S), constant)."""
        S = self._n_self
        first = np.take(X[:3], self._seg_a, axis=2)
        second = np.empty_like(first)
        second[:, :, :S] = np.take(X[:3], self._seg_b, axis=2)
        second[:, :, S:] = obstacle[:, None, :]
        return first, second
