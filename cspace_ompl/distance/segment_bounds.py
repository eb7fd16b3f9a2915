"""Closed-form bounds on the distance from a segment to a box, a solid cylinder or a segment.

A capsule is a *core* segment S = {c + t a : t in [-1, 1]} inflated by its radius, a sphere the
same with a = 0; the distance of two such bodies is the distance of their cores minus the radii
(when positive). The functions here bound core distances, vectorised over N entries held
coordinate first, (3, N): against boxes (half extents e) and solid cylinders (radius rho,
half-length l, axis z) in the obstacle's own frame, and between two segments.
:mod:`.primitive` applies them to a robot and a scene.

1. Plane lemma. For a convex body K with support function h_K(n) = max_{y in K} n . y (a box:
   sum_k e_k |n_k|; a cylinder: rho |(n_x, n_y)| + l |n_z|; a segment {c' + t a'}: n . c' +
   |n . a'|), every vector n with |n| <= 1 and all x in S, y in K:
       |x - y| >= n . (x - y) >= min_{z in S} n . z - h_K(n) = n . c - |n . a| - h_K(n).
   So dist(S, K) is at least the right side for *any* such n; how n is chosen only decides how
   tight the bound is.

2. Lines. For one point x(t) = c + t a the lemma says that every n with |n| <= 1 gives an affine
   function l_n(t) = n . x(t) - h_K(n) <= f(t) := dist(x(t), K) for every t. Hence for any two
   such lines min_{t in [-1, 1]} f(t) >= min_{t in [-1, 1]} max(l_1(t), l_2(t)), which
   :func:`two_line_min` bounds from below (l_1 = l_2 allowed). With
   n = (x(s) - pi_K(x(s))) / |x(s) - pi_K(x(s))| (pi_K the nearest point of K, closed form:
   :func:`box_gap`, :func:`cylinder_gap`) l_n is the tangent of the convex f at s, equal to f(s)
   there. Which s only decides the tightness: :func:`box_search` takes the exact minimiser of f
   (f^2 is piecewise quadratic for a box), so its one tangent gives the exact distance
   (:func:`box_bounds` only runs it where two cheaper tangents leave a gap);
   :func:`tangent_search` (cylinders) takes two tangents that bracket the minimiser and close in
   on it, the gap exact - bound shrinking about fourfold per step near contact (measured:
   <= |a|^2 / (8 4^steps d) at distance d).

3. Segment pairs. The lemma with K a segment and n = (x - y) / |x - y| for x, y the closest
   points of the two segments (closed form, :func:`segment_pair`) is the exact distance; any
   other candidate points still give a valid bound.

4. Upper bounds. f at any evaluated point, or |x - y| for any candidate pair, is >= the minimum
   distance: every function here returns such an upper bound with its lower bound.

5. Floating point (what :mod:`.primitive` budgets for). The closed forms only use the computed
   gap vector v: for a box v_k = sign(x_k) max(fl(|x_k| - e_k), 0) (one rounding, exact in sign),
   and n = v / |v| gives n . x - h_K(n) = |v| in exact arithmetic on v, so the tangent's
   coefficients (alpha, beta) = (f - beta s, (v . a) / f) are those of a valid line up to a few
   eps (f + |a| + |x| + |e|); a cylinder's radial part rounds |(x, y)| too, 2 eps |x|
   absolute. :func:`two_line_min` and :func:`segment_pair` add a few eps per term. Nothing in a
   bound depends on how accurately the evaluation points (s, t*, closest points) were found.
"""

from __future__ import annotations

from functools import partial

import numpy as np

__all__ = ["SETTLE_GAP", "box_bounds", "box_distance", "box_gap", "box_search",
           "cylinder_bounds", "cylinder_distance", "cylinder_gap", "dot3", "segment_pair",
           "tangent", "tangent_search", "two_line_min"]

#: Relative gap [1 + upper, m] between the two tangents' bounds above which :func:`box_bounds` and
#: :func:`cylinder_bounds` run their search (tightness only: both bounds are valid).
SETTLE_GAP = 1e-9


def dot3(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Dot products over the leading coordinate axis: (3, ...) x (3, ...) -> (...)."""
    return np.einsum("k...,k...->...", u, v)


def box_distance(x: np.ndarray, e: np.ndarray) -> np.ndarray:
    """|x - pi(x)| of points x (3, ...) to boxes of half extents e (3, ...), in the boxes'
    frames: |max(|x| - e, 0)|."""
    w = np.abs(x)
    w -= e
    np.maximum(w, 0.0, out=w)
    return np.sqrt(dot3(w, w))


def cylinder_distance(x: np.ndarray, par: np.ndarray) -> np.ndarray:
    """|x - pi(x)| of points x (3, ...) to solid cylinders par = (radius, radius, half-length)
    (3, ...), in their frames: |(max(|(x, y)| - radius, 0), max(|z| - half-length, 0))|."""
    wr = np.sqrt(dot3(x[:2], x[:2]))
    wr -= par[0]
    np.maximum(wr, 0.0, out=wr)
    wz = np.abs(x[2])
    wz -= par[2]
    np.maximum(wz, 0.0, out=wz)
    return np.sqrt(wr * wr + wz * wz)


def box_gap(x: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(v, |v|), v = x - pi(x) = sign(x) max(|x| - e, 0), for points x (3, N) in the frames of
    boxes of half extents e (3, N)."""
    v = np.abs(x)
    v -= e
    np.maximum(v, 0.0, out=v)
    np.copysign(v, x, out=v)
    return v, np.sqrt(dot3(v, v))


def cylinder_gap(x: np.ndarray, par: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(v, |v|), v = x - pi(x), for points x (3, N) in the frames of solid cylinders
    par = (radius, radius, half-length) (3, N): the radial excess max(|(x, y)| - radius, 0)
    along (x, y) / |(x, y)|, and sign(z) max(|z| - half-length, 0) along z."""
    v = np.empty_like(x)
    rad = np.sqrt(x[0] * x[0] + x[1] * x[1])
    scale = np.maximum(rad - par[0], 0.0)
    np.divide(scale, rad, out=scale, where=rad > 0.0)
    np.multiply(x[:2], scale, out=v[:2])
    np.copysign(np.maximum(np.abs(x[2]) - par[2], 0.0), x[2], out=v[2])
    return v, np.sqrt(dot3(v, v))


def tangent(gap, c: np.ndarray, a: np.ndarray, par: np.ndarray,
             s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """f(s) (N,) and the tangent line (s, alpha, beta) (3, N) of f at s: f(t) >= alpha + beta t
    (item 2; n = v / |v|, beta = n . a, alpha = f(s) - beta s)."""
    x = c + s * a
    v, f = gap(x, par)
    beta = np.divide(dot3(v, a), f, out=np.zeros_like(f), where=f > 0.0)
    return f, np.stack([s, f - beta * s, beta])


def two_line_min(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """A lower bound on min_{t in [-1, 1]} max(l_1(t), l_2(t)) for any two lines
    l_i(t) = alpha_i + beta_i t, given as rows (s, alpha, beta) (3, N).

    g = max(l_1, l_2) is convex. If the slopes do not have strictly opposite signs, g is monotone
    on [-1, 1] (both lines non-decreasing, or both non-increasing) and its minimum is
    min(g(-1), g(1)). If they do, the minimum of g over the whole line is its value v at the
    crossing t*, and for every u: if u <= t* the increasing line is <= v at u, if u >= t* the
    decreasing one is, so min(l_1(u), l_2(u)) <= v <= min_{[-1, 1]} g. The returned
    min(g(-1), g(1), [opposite signs: min(l_1(u), l_2(u))]) is therefore never above the minimum,
    whatever u is (u = the computed crossing, clipped into [-1, 1], makes it equal in exact
    arithmetic when the crossing lies in [-1, 1], as it does for the tangents of a convex function
    at two points of [-1, 1]; beyond, it is the lower line at the nearer end: still a bound).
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


def _box_slope(c: np.ndarray, a: np.ndarray, e: np.ndarray, t: np.ndarray) -> np.ndarray:
    """g(t) = v(t) . a, v(t) = x(t) - clip(x(t), -e, e), x(t) = c + t a, for t (N,)."""
    x = c + t * a
    return dot3(x - np.clip(x, -e, e), a)


def box_search(c: np.ndarray, a: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) bounds on min_{t in [-1, 1]} dist(c + t a, box) for N cores (3, N) in the
    frames of boxes of half extents e (3, N).

    The minimiser (a candidate only). F(t) = f(t)^2 / 2 is convex and C^1 with the derivative
    g(t) = v(t) . a, v(t) = x(t) - clip(x(t), -e, e): piecewise linear, non-decreasing, with
    kinks only where a coordinate crosses a face plane, t = (+-e_k - c_k) / a_k. Among these
    (clipped into [-1, 1]) and the ends, let t_lo be the largest with g <= 0 and t_hi the
    smallest with g >= 0; no kink lies strictly between them, so g is linear there and its root
    t* = t_lo - g_lo (t_hi - t_lo) / (g_hi - g_lo) minimises f (t* = -1 when g > 0 everywhere,
    1 when g < 0 everywhere). The bound is the tangent at t*, min over [-1, 1] of its line
    (:func:`two_line_min` of the line with itself, item 2): the exact distance up to rounding,
    since the line's slope f'(t*) vanishes at an interior minimiser and has the right sign at an
    end. The upper bound is f(t*) (item 4).
    """
    N = c.shape[1]
    T = np.empty((8, N))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        np.divide(e - c, a, out=T[0:3])
        np.divide(-e - c, a, out=T[3:6])  # a_k = 0: inf or nan
    np.clip(np.nan_to_num(T[:6], nan=-1.0), -1.0, 1.0, out=T[:6])
    T[6], T[7] = -1.0, 1.0
    X = np.empty((8, 3, N))  # explicit layout: a broadcast product would pick a strided one
    np.multiply(T[:, None, :], a, out=X)
    X += c
    V = np.clip(X, -e, e)
    np.subtract(X, V, out=V)
    G = np.einsum("jkn,kn->jn", V, a)
    t_lo = np.where(G <= 0.0, T, -1.0).max(axis=0)  # g(-1) > 0: the minimiser is -1
    t_hi = np.where(G >= 0.0, T, 1.0).min(axis=0)  # g(1) < 0: it is 1
    g_lo, g_hi = _box_slope(c, a, e, t_lo), _box_slope(c, a, e, t_hi)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = t_lo - g_lo * (t_hi - t_lo) / (g_hi - g_lo)
    t = np.where((g_lo < 0.0) & (g_hi > 0.0), np.clip(t, t_lo, t_hi),
                 np.where(g_lo >= 0.0, t_lo, t_hi))
    f, line = tangent(box_gap, c, a, e, t)
    return two_line_min(line, line), f


def _settle(first, rest_search, c: np.ndarray, a: np.ndarray, par: np.ndarray,
            gap: float) -> tuple[np.ndarray, np.ndarray]:
    """``first`` bounds everywhere, ``rest_search`` where they are more than gap (1 + upper)
    apart; both valid, so the larger lower and the smaller upper bound are kept."""
    lo, up = first(c, a, par)
    rest = np.flatnonzero(up - lo > gap * (1.0 + up))
    if rest.size:
        lo_r, up_r = rest_search(c[:, rest], a[:, rest], par[:, rest])
        lo[rest] = np.maximum(lo[rest], lo_r)
        up[rest] = np.minimum(up[rest], up_r)
    return lo, up


def box_bounds(c: np.ndarray, a: np.ndarray, e: np.ndarray,
               gap: float = SETTLE_GAP) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) bounds on min_{t in [-1, 1]} dist(c + t a, box) (shapes as
    :func:`box_search`): the centre and end tangents first (:func:`tangent_search` without a
    step), already exact wherever the closest feature is a face or an end (their lower bound
    then meets the upper one), then :func:`box_search` where they leave more than ``gap``
    (1 + upper) (about a tenth of random Panda-sized pairs: edges and corners)."""
    return _settle(partial(tangent_search, box_gap, steps=0), box_search, c, a, e, gap)


def cylinder_bounds(c: np.ndarray, a: np.ndarray, par: np.ndarray, steps: int,
                    gap: float = SETTLE_GAP) -> tuple[np.ndarray, np.ndarray]:
    """The same for solid cylinders (par as :func:`cylinder_gap`): the two tangents, then
    ``steps`` cutting-plane steps (:func:`tangent_search`) where they leave a gap."""
    return _settle(partial(tangent_search, cylinder_gap, steps=0),
                   partial(tangent_search, cylinder_gap, steps=steps), c, a, par, gap)


def tangent_search(gap, c: np.ndarray, a: np.ndarray, par: np.ndarray,
                    steps: int) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) bounds on min_{t in [-1, 1]} dist(c + t a, K) for N cores (3, N) in the
    frames of their convex bodies K with parameters par (3, N) and closed-form gap vectors
    ``gap`` (:func:`cylinder_gap`; :func:`box_gap` works too, tests compare the two searches).

    Tangents at the centre and at the end its slope points to bracket the minimiser of the
    convex f; each step adds the tangent at the crossing of the bracket's two lines and keeps
    the two lines whose slopes still have opposite signs (a cutting-plane search; the gap shrinks
    about fourfold per step near contact, item 2). The lower bound is :func:`two_line_min` of
    the final two lines (valid for any lines, item 2); the upper bound the smallest f evaluated
    (item 5). Only the tightness depends on f being convex.
    """
    N = c.shape[1]
    f0, l0 = tangent(gap, c, a, par, np.zeros(N))
    right = l0[2] < 0.0  # the minimiser lies in [0, 1]
    fe, le = tangent(gap, c, a, par, np.where(right, 1.0, -1.0))
    left, rght = np.where(right, l0, le), np.where(right, le, l0)
    upper = np.minimum(f0, fe)
    for _ in range(steps):
        (sl, al, bl), (sr, ar, br) = left, rght
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.clip((al - ar) / (br - bl), sl, sr)
        s = np.where((bl < 0.0) & (br > 0.0), u, np.where(bl >= 0.0, sl, sr))
        fs, ls = tangent(gap, c, a, par, s)
        upper = np.minimum(upper, fs)
        go = ls[2] >= 0.0  # the minimiser lies left of s: s becomes the right end
        left, rght = np.where(go, left, ls), np.where(go, ls, rght)
    return two_line_min(left, rght), upper


def segment_pair(c1: np.ndarray, a1: np.ndarray, c2: np.ndarray,
                  a2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) bounds on the distance between segments {c_i + t a_i : t in [-1, 1]}
    (3, N) each.

    Closest points (a candidate only): phi(s, t) = |r + s a1 - t a2|^2, r = c1 - c2, is a convex
    quadratic; its stationary point s = (B E - C D) / (A C - B^2) (A = a1.a1, B = a1.a2,
    C = a2.a2, D = a1.r, E = a2.r), clipped into [-1, 1], then exact minimisation in t, in s and
    in t again (each a clipped projection, (E + s B) / C and (B t - D) / A), never increase phi.
    upper = |x - y| (item 4); lower = item 3's plane bound with n = (x - y) / |x - y|.
    """
    r = c1 - c2
    A, B, C = dot3(a1, a1), dot3(a1, a2), dot3(a2, a2)
    D, E = dot3(a1, r), dot3(a2, r)
    den = A * C - B * B
    zero = np.zeros_like(A)
    s = np.clip(np.divide(B * E - C * D, den, out=zero.copy(), where=den > 1e-12 * A * C), -1, 1)
    t = np.clip(np.divide(E + s * B, C, out=zero.copy(), where=C > 0.0), -1.0, 1.0)
    s = np.clip(np.divide(B * t - D, A, out=zero.copy(), where=A > 0.0), -1.0, 1.0)
    t = np.clip(np.divide(E + s * B, C, out=zero.copy(), where=C > 0.0), -1.0, 1.0)
    v = r + s * a1 - t * a2
    dist = np.sqrt(dot3(v, v))
    n = np.divide(v, dist, out=np.zeros_like(v), where=dist > 0.0)
    return dot3(n, r) - np.abs(dot3(n, a1)) - np.abs(dot3(n, a2)), dist
