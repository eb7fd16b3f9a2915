"""Compiled (numba) evaluation of :class:`~.primitive.PrimitiveBounds`, one configuration at a time.

The numpy evaluation of :mod:`.primitive` spends most of a small batch in the fixed cost of a
hundred array operations, and a large one in temporaries. The kernels here compute the same
bounds in one compiled loop per call: for each configuration the forward kinematics of
:mod:`.batch_fk`, the first stage of every pair, the closed forms of :mod:`.segment_bounds`
where ``refine_below`` asks for them, the clean-up of :meth:`~.primitive.PrimitiveBounds._evaluate`.
The numpy code stays the reference (tests/test_primitive.py compares the two); each function here
mirrors one there, formula for formula, and is named after it:

=============================  =================================================================
here                           numpy reference
=============================  =================================================================
:func:`_frames`, `_place`      :meth:`.BatchKinematics.frames`, :meth:`~.BatchKinematics.apply`
:func:`_allowance`             :meth:`.PrimitiveBounds._allowance` (``error_bound``, ``reach_of``)
:func:`_tangent` ...          :func:`.box_gap`, :func:`.cylinder_gap`, :func:`.tangent`,
:func:`_segment_pair`          :func:`.two_line_min`, :func:`.box_search`,
                               :func:`.tangent_search`, :func:`.box_bounds`,
                               :func:`.cylinder_bounds`, :func:`.segment_pair`
:func:`_worth`                 :func:`.primitive._worth_refining`
:func:`pair_bounds`            :meth:`.PrimitiveBounds._evaluate`
:func:`verdicts`               :meth:`.PrimitiveBounds.verdicts`
:func:`motion_verdicts`        :meth:`.PrimitiveBounds.motion_verdicts` (the states of a motion)
:func:`linear_motion_verdicts` :meth:`.PrimitiveBounds.linear_motion_verdicts` (states and order
                               generated here: ``LazyMotionValidator.check_q``, ``bisection_order``)
=============================  =================================================================

Soundness. The proofs in :mod:`.primitive` (items 1-4) and :mod:`.segment_bounds` (items 1-5) are
about the values computed, not about how they are vectorised, so they apply to these loops as long
as the operations are the same. Floating point:

* the same elementary operations on the same inputs, each rounded once (IEEE double, no
  ``fastmath``: no reassociation, no approximate division or square root, NaN and inf kept);
* the k-term dot products (4 per joint motion entry and per 4x4 product entry, 4 per obstacle
  frame coordinate, 3 per geometry axis and per gap product) are summed left to right here, in
  whatever order BLAS, ``matmul`` or ``einsum`` chooses there. The error counts behind
  :data:`~.batch_fk.FK_ULPS` and :data:`~.primitive.EVAL_ULPS` use gamma_k = k eps / (1 - k eps)
  per k-term sum of products, which holds for every summation order (and with fused
  multiply-adds, which only remove roundings), so the allowance is the same count: nothing to
  re-derive;
* ``error_model="numpy"``: x / 0 is inf or NaN as in numpy (``box_search`` relies on it for
  a_k = 0), never an exception; :func:`_max`, :func:`_min`, :func:`_clip` propagate NaN as
  ``np.maximum``, ``np.minimum`` and ``np.clip`` do, so a NaN ends as -inf / +inf exactly where
  the reference puts one.

The two implementations agree to rounding (the tests allow 1e-12 m); they may differ in the last
bits, where a different summation order moves a value or a branch point (the minimiser of
:func:`_box_search`, which only decides tightness: item 2 of :mod:`.segment_bounds`).

Tables. A numba call costs about half a microsecond per array argument, so the constant tables
that :class:`~.primitive.PrimitiveBounds` builds travel as two flat arrays, one of floats and one
of integers (:func:`pack`; :func:`evaluate` slices them once per call).
Functions are compiled on first use and cached on disk (``cache=True``): a second process loads
them instead of compiling. The cache lives in the package's ``__pycache__`` where that is
writable, else in numba's user-wide cache (``$XDG_CACHE_HOME/numba``, or ``NUMBA_CACHE_DIR``),
so an installation in a read-only folder caches too (scripts/bench_primitive.py, ``compile``:
about 20 s to compile, 1-1.5 s to load, on this machine).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["evaluate", "linear_motion_verdicts", "motion_verdicts", "pack"]

#: Stored :class:`~.primitive.Verdict` values (int8), fixed there.
_UNKNOWN, _FREE, _COLLIDING = 0, 1, 2

_jit = njit(cache=True, error_model="numpy", nogil=True)
#: Helpers that take arrays are inlined into the kernels at compile time (numba IR): a call
#: would count references to every array argument, which costs more than the helper's work.
_inline = njit(cache=True, error_model="numpy", nogil=True, inline="always")

#: The layout of the packed tables (:func:`pack`; :func:`evaluate` slices them): the integer
#: counts, the float scalars, then the integer and the float arrays, all flat (row-major).
#: Shapes: fk_cols, fk_anchor (n,) Q column and anchor slot of each planning joint (slot order);
#: prism_cols (n_prism,) prismatic Q columns; fk_blocks (n, 4, 12): rows 0-2 of P0, Pc, Ps, Pq
#: (:mod:`.batch_fk`); g_slot (G,) frame slot, g_cen, g_hax (G, 3) anchor-frame core centre and
#: half-axis, g_r, g_h (G,) radius and half-length of each robot sphere / capsule; W (Of, 12)
#: world -> obstacle frame (rows of [R^T | -R^T t]) and par (Of, 3) of the boxes (the first
#: n_box) and cylinders; flat_cols (G Of,) the pair column of (g, o) at g Of + o, -1 for none;
#: seg_a (E,), seg_b (S,), seg_cols (E,), obs_c, obs_a (E - S, 3), seg_rr, seg_hh (E,): segment
#: entries, the S self pairs first; g_cap (G,), seg_cap (E,) added to every upper bound (0, or
#: +inf for an enclosed robot body: item 5 of :mod:`.primitive`).
INT_HEAD = ("n", "G", "Of", "n_box", "E", "S", "steps", "all_supported", "n_prism")
FLOAT_HEAD = ("reach0", "k_fk", "k_eval", "mag", "settle_gap")
INT_ARRAYS = ("fk_cols", "fk_anchor", "prism_cols", "g_slot", "flat_cols", "seg_a", "seg_b",
              "seg_cols")
FLOAT_ARRAYS = ("fk_blocks", "g_cen", "g_hax", "g_r", "g_h", "W", "par", "obs_c", "obs_a",
                "seg_rr", "seg_hh", "g_cap", "seg_cap")
_I0 = len(INT_HEAD)  # the offsets of the integer arrays follow the counts,
_F0 = _I0 + len(INT_ARRAYS) + 1  # then those of the float arrays


def pack(**fields) -> tuple[np.ndarray, np.ndarray]:
    """(ftab, itab): the fields named in :data:`INT_HEAD` ... :data:`FLOAT_ARRAYS` (keyword
    arguments) in two flat arrays; itab holds the counts, then the start offsets of the arrays."""
    ints = [int(fields[k]) for k in INT_HEAD]
    floats = [float(fields[k]) for k in FLOAT_HEAD]
    i_arrays = [np.ascontiguousarray(fields[k], dtype=np.int64).ravel() for k in INT_ARRAYS]
    f_arrays = [np.ascontiguousarray(fields[k], dtype=np.float64).ravel() for k in FLOAT_ARRAYS]
    i_off = np.cumsum([_F0 + len(f_arrays) + 1] + [a.size for a in i_arrays])
    f_off = np.cumsum([len(floats)] + [a.size for a in f_arrays])
    itab = np.concatenate([np.array(ints, dtype=np.int64), i_off, f_off, *i_arrays])
    return np.concatenate([np.array(floats), *f_arrays]), itab


# ============================================================================ numpy's semantics
@_jit
def _max(a, b):
    """np.maximum: NaN if either is NaN (written as selects: no data-dependent branch)."""
    return a if (a > b) | (a != a) else b


@_jit
def _min(a, b):
    """np.minimum: NaN if either is NaN."""
    return a if (a < b) | (a != a) else b


@_jit
def _clip(x, lo, hi):
    """np.clip = minimum(maximum(x, lo), hi)."""
    return _min(_max(x, lo), hi)


@_jit
def _dot(u, v):
    """u . v of two 3-tuples, summed left to right."""
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


@_inline
def _vec(X, k):
    """Row k of a flat (K, 3) table as a 3-tuple."""
    return X[3 * k], X[3 * k + 1], X[3 * k + 2]


# ============================================================================ kinematics
@_jit
def _configure(q, fk_cols, fk_blocks, fk_anchor, g_slot, g_cen, g_hax, F, Xc, Xa):
    """World cores of configuration q: centres Xc and half-axes Xa (flat (G, 3)), through the
    frames F (flat (n + 1, 12), rows 0-2 of each planning joint's frame, the last row scratch):
    :meth:`.BatchKinematics.frames` then :meth:`~.BatchKinematics.apply`."""
    n = fk_cols.size
    for s in range(n):
        x = q[fk_cols[s]]
        c, sn = math.cos(x), math.sin(x)
        b, f = 48 * s, 12 * s
        for e in range(12):
            F[f + e] = (1.0 * fk_blocks[b + e] + c * fk_blocks[b + 12 + e]
                        + sn * fk_blocks[b + 24 + e] + x * fk_blocks[b + 36 + e])
        a = fk_anchor[s]
        if a:  # F_s = F_a C_s X_s; anchors come first, so F_a is final
            p, t = 12 * (a - 1), 12 * n
            for r in range(3):
                for k in range(4):
                    v = (F[p + 4 * r] * F[f + k] + F[p + 4 * r + 1] * F[f + 4 + k]
                         + F[p + 4 * r + 2] * F[f + 8 + k])
                    F[t + 4 * r + k] = v + F[p + 4 * r + 3] if k == 3 else v
            for e in range(12):
                F[f + e] = F[t + e]
    for g in range(g_slot.size):
        s = g_slot[g]
        for r in range(3):
            if s == 0:  # fixed in the world
                Xc[3 * g + r], Xa[3 * g + r] = g_cen[3 * g + r], g_hax[3 * g + r]
            else:
                f = 12 * (s - 1) + 4 * r
                Xc[3 * g + r] = (F[f] * g_cen[3 * g] + F[f + 1] * g_cen[3 * g + 1]
                                 + F[f + 2] * g_cen[3 * g + 2] + F[f + 3])
                Xa[3 * g + r] = (F[f] * g_hax[3 * g] + F[f + 1] * g_hax[3 * g + 1]
                                 + F[f + 2] * g_hax[3 * g + 2])


@_jit
def _allowance(q, prism_cols, reach0, k_fk, k_eval, mag):
    """Item 4's allowance [m] of :mod:`.primitive`, or NaN for a row with a non-finite entry:
    4 delta + EVAL_ULPS eps (1 + reach + M), delta = FK_ULPS (depth + 1) eps (1 + reach)
    (``k_fk``, ``k_eval`` the constant factors, ``reach0`` the reach without the prismatic
    offsets)."""
    for x in q:
        if not math.isfinite(x):
            return np.nan
    extra = 0.0
    for j in prism_cols:
        extra += abs(q[j])
    reach = reach0 + extra
    return 4.0 * (k_fk * (1.0 + reach)) + k_eval * (1.0 + reach + mag)


# ============================================================================ closed forms
@_jit
def _tangent(cyl, c, a, p, s):
    """f(s) and the tangent line (s, alpha, beta) of f at s: :func:`.tangent` with the gap
    vector v of :func:`.box_gap` (cyl False) or :func:`.cylinder_gap` (cyl True)."""
    x = (c[0] + s * a[0], c[1] + s * a[1], c[2] + s * a[2])
    if cyl:
        rad = math.sqrt(x[0] * x[0] + x[1] * x[1])
        scale = _max(rad - p[0], 0.0)
        if rad > 0.0:
            scale = scale / rad
        v0, v1 = x[0] * scale, x[1] * scale
    else:
        v0 = math.copysign(_max(abs(x[0]) - p[0], 0.0), x[0])
        v1 = math.copysign(_max(abs(x[1]) - p[1], 0.0), x[1])
    v = (v0, v1, math.copysign(_max(abs(x[2]) - p[2], 0.0), x[2]))
    f = math.sqrt(_dot(v, v))
    beta = _dot(v, a) / f if f > 0.0 else 0.0
    return f, (s, f - beta * s, beta)


@_jit
def _two_line_min(left, right):
    """:func:`.two_line_min` (its docstring holds the proof)."""
    al, bl = left[1], left[2]
    ar, br = right[1], right[2]
    env = _min(_max(al - bl, ar - br), _max(al + bl, ar + br))
    if (bl < 0.0 and br > 0.0) or (bl > 0.0 and br < 0.0):
        u = _clip((al - ar) / (br - bl), -1.0, 1.0)
        env = _min(env, _min(al + bl * u, ar + br * u))
    return env


@_jit
def _box_slope(c, a, e, t):
    """g(t) = v(t) . a, v(t) = x(t) - clip(x(t), -e, e), of :func:`.box_search`."""
    x0, x1, x2 = c[0] + t * a[0], c[1] + t * a[1], c[2] + t * a[2]
    return _dot((x0 - _clip(x0, -e[0], e[0]), x1 - _clip(x1, -e[1], e[1]),
                 x2 - _clip(x2, -e[2], e[2])), a)


@_jit
def _box_minimiser(c, a, e):
    """The evaluation point t* of :func:`.box_search`: the minimiser of f over [-1, 1] (a
    candidate only; any t gives a valid tangent)."""
    t_lo, t_hi = -1.0, 1.0
    for j in range(8):
        if j < 6:
            k = j % 3
            t = ((e[k] if j < 3 else -e[k]) - c[k]) / a[k]
            t = -1.0 if t != t else _clip(t, -1.0, 1.0)  # a_k = 0: nan -> -1, +-inf -> +-1
        else:
            t = -1.0 if j == 6 else 1.0
        g = _box_slope(c, a, e, t)
        if g <= 0.0:
            t_lo = _max(t_lo, t)
        if g >= 0.0:
            t_hi = _min(t_hi, t)
    g_lo, g_hi = _box_slope(c, a, e, t_lo), _box_slope(c, a, e, t_hi)
    if g_lo < 0.0 and g_hi > 0.0:
        return _clip(t_lo - g_lo * (t_hi - t_lo) / (g_hi - g_lo), t_lo, t_hi)
    return t_lo if g_lo >= 0.0 else t_hi


@_jit
def _core_bounds(cyl, c, a, p, steps, settle_gap):
    """(lower, upper) of :func:`.box_bounds` (cyl False) or :func:`.cylinder_bounds`: the centre
    and end tangents, then, where they leave more than settle_gap (1 + upper), the exact box
    search or ``steps`` cutting-plane steps of :func:`.tangent_search` (continued from the same
    two tangents, which is what it computes), keeping the better of both."""
    f0, l0 = _tangent(cyl, c, a, p, 0.0)
    right = l0[2] < 0.0  # the minimiser lies in [0, 1]
    fe, le = _tangent(cyl, c, a, p, 1.0 if right else -1.0)
    left, rght = (l0, le) if right else (le, l0)
    upper = _min(f0, fe)
    lo, up = _two_line_min(left, rght), upper
    if not up - lo > settle_gap * (1.0 + up):
        return lo, up
    if not cyl:  # box_search: the tangent at the minimiser, min over [-1, 1] of its line
        f, line = _tangent(cyl, c, a, p, _box_minimiser(c, a, p))
        return _max(lo, _two_line_min(line, line)), _min(up, f)
    for _ in range(steps):
        sl, al, bl = left
        sr, ar, br = rght
        if bl < 0.0 and br > 0.0:
            s = _clip((al - ar) / (br - bl), sl, sr)
        elif bl >= 0.0:
            s = sl
        else:
            s = sr
        fs, ls = _tangent(cyl, c, a, p, s)
        upper = _min(upper, fs)
        if ls[2] >= 0.0:  # the minimiser lies left of s: s becomes the right end
            rght = ls
        else:
            left = ls
    return _max(lo, _two_line_min(left, rght)), _min(up, upper)


@_jit
def _segment_pair(c1, a1, c2, a2):
    """(lower, upper) of :func:`.segment_pair` (its docstring holds the proof)."""
    r = (c1[0] - c2[0], c1[1] - c2[1], c1[2] - c2[2])
    A, B, C, D, E = _dot(a1, a1), _dot(a1, a2), _dot(a2, a2), _dot(a1, r), _dot(a2, r)
    den = A * C - B * B
    s = _clip((B * E - C * D) / den if den > 1e-12 * A * C else 0.0, -1.0, 1.0)
    t = _clip((E + s * B) / C if C > 0.0 else 0.0, -1.0, 1.0)
    s = _clip((B * t - D) / A if A > 0.0 else 0.0, -1.0, 1.0)
    t = _clip((E + s * B) / C if C > 0.0 else 0.0, -1.0, 1.0)
    v = (r[0] + s * a1[0] - t * a2[0], r[1] + s * a1[1] - t * a2[1],
         r[2] + s * a1[2] - t * a2[2])
    dist = math.sqrt(_dot(v, v))
    n = (v[0] / dist, v[1] / dist, v[2] / dist) if dist > 0.0 else (0.0, 0.0, 0.0)
    return _dot(n, r) - abs(_dot(n, a1)) - abs(_dot(n, a2)), dist


# ============================================================================ pairs
@_jit
def _worth(lo, thr, reach):
    """:func:`.primitive._worth_refining` for one entry."""
    top = lo + reach
    return lo < thr and (top >= thr or thr == np.inf or (lo <= 0.0 and top > 0.0))


@_inline
def _in_frame(W, o, x, w):
    """Point (w True: the homogeneous x_4 = 1) or direction (w False) x in obstacle o's frame."""
    k = 12 * o
    y0 = W[k] * x[0] + W[k + 1] * x[1] + W[k + 2] * x[2]
    y1 = W[k + 4] * x[0] + W[k + 5] * x[1] + W[k + 6] * x[2]
    y2 = W[k + 8] * x[0] + W[k + 9] * x[1] + W[k + 10] * x[2]
    if w:
        return y0 + W[k + 3], y1 + W[k + 7], y2 + W[k + 11]
    return y0, y1, y2


@_jit
def _point_distance(cyl, x, p):
    """|x - pi(x)| of a point to a box or cylinder: :func:`.box_distance`,
    :func:`.cylinder_distance`."""
    if cyl:
        wr = _max(math.sqrt(x[0] * x[0] + x[1] * x[1]) - p[0], 0.0)
        wz = _max(abs(x[2]) - p[2], 0.0)
        return math.sqrt(wr * wr + wz * wz)
    w = (_max(abs(x[0]) - p[0], 0.0), _max(abs(x[1]) - p[1], 0.0), _max(abs(x[2]) - p[2], 0.0))
    return math.sqrt(_dot(w, w))


@_jit
def _distance(u, v):
    d = (u[0] - v[0], u[1] - v[1], u[2] - v[2])
    return math.sqrt(_dot(d, d))


@_jit
def _all_positive(lo):
    """Every pair's bound > 0 (unsupported pairs hold -inf)."""
    for v in lo:
        if not v > 0.0:
            return False
    return True


# ============================================================================ the kernel
@_jit
def evaluate(Q, rb, ftab, itab, out, verdict):
    """:meth:`.PrimitiveBounds.bounds` (``verdict`` empty) or :meth:`~.PrimitiveBounds.verdicts`.

    Per configuration: the allowance, frames and world cores; the first stage of every pair
    (item 2) with its upper bound (item 3); the closed forms where refine_below asks for them;
    the clean-up (a lower bound is > 0 or -inf, a NaN upper bound becomes +inf). For verdicts,
    refine_below is 0 for the configurations the first stage leaves undecided (numpy's
    ``decide``), and a configuration stops at its first collision proof: FREE and COLLIDING
    cannot both hold (each is a proof), so stopping early changes no verdict.

    Args:
        Q: Configurations (m, n), C order; rows with a non-finite entry get -inf / +inf
            (UNKNOWN).
        rb: refine_below thresholds (1, P) (one row for every configuration) or (m, P).
        ftab, itab: :func:`pack`'s tables.
        out: (2, m, P) lower and upper bounds, filled; for verdicts (2, 1, P) scratch.
        verdict: (m,) int8 :class:`~.primitive.Verdict` values, filled; (0,) for bounds.
    """
    G, Of, n_box, E, S, steps = itab[1], itab[2], itab[3], itab[4], itab[5], itab[6]
    io, fo = itab[_I0:_F0], itab[_F0:]
    fk_cols, fk_anchor = itab[io[0]:io[1]], itab[io[1]:io[2]]
    prism_cols, g_slot, flat_cols = itab[io[2]:io[3]], itab[io[3]:io[4]], itab[io[4]:io[5]]
    seg_a, seg_b, seg_cols = itab[io[5]:io[6]], itab[io[6]:io[7]], itab[io[7]:io[8]]
    reach0, k_fk, k_eval, mag, settle_gap = ftab[0], ftab[1], ftab[2], ftab[3], ftab[4]
    fk_blocks, g_cen, g_hax = ftab[fo[0]:fo[1]], ftab[fo[1]:fo[2]], ftab[fo[2]:fo[3]]
    g_r, g_h, W, par = ftab[fo[3]:fo[4]], ftab[fo[4]:fo[5]], ftab[fo[5]:fo[6]], ftab[fo[6]:fo[7]]
    obs_c, obs_a = ftab[fo[7]:fo[8]], ftab[fo[8]:fo[9]]
    seg_rr, seg_hh = ftab[fo[9]:fo[10]], ftab[fo[10]:fo[11]]
    g_cap, seg_cap = ftab[fo[11]:fo[12]], ftab[fo[12]:fo[13]]

    decide = verdict.size > 0
    out[0].fill(-np.inf)  # unsupported pairs keep these
    out[1].fill(np.inf)
    F, Xc, Xa = np.empty(12 * (fk_cols.size + 1)), np.empty(3 * G), np.empty(3 * G)
    for i in range(Q.shape[0]):
        allow = _allowance(Q[i], prism_cols, reach0, k_fk, k_eval, mag)
        if allow != allow:  # a non-finite coordinate: nothing is known
            if decide:
                verdict[i] = _UNKNOWN
            continue
        _configure(Q[i], fk_cols, fk_blocks, fk_anchor, g_slot, g_cen, g_hax, F, Xc, Xa)
        two = 2.0 * allow
        lo, up = out[0, 0 if decide else i], out[1, 0 if decide else i]
        thr = rb[0] if decide or rb.shape[0] == 1 else rb[i]
        # first stage (item 2) and its upper bound (item 3)
        hit = False
        for g in range(G):
            shift, xc = g_r[g] + allow, _vec(Xc, g)
            for o in range(Of):
                col = flat_cols[g * Of + o]
                if col >= 0:
                    f = _point_distance(o >= n_box, _in_frame(W, o, xc, True), _vec(par, o))
                    lo[col], up[col] = f - (shift + g_h[g]), f - (shift - two) + g_cap[g]
                    hit |= up[col] < 0.0
            if decide and hit:
                break
        for e in range(0 if decide and hit else E):
            col = seg_cols[e]
            if col >= 0:
                shift = seg_rr[e] + allow
                cb = _vec(Xc, seg_b[e]) if e < S else _vec(obs_c, e - S)
                d = _distance(_vec(Xc, seg_a[e]), cb)
                lo[col], up[col] = d - (shift + seg_hh[e]), d - (shift - two) + seg_cap[e]
                hit |= up[col] < 0.0
                if decide and hit:
                    break
        if decide and (hit or _all_positive(lo)):  # decided by the first stage
            verdict[i] = _COLLIDING if hit else _FREE
            continue
        # the closed forms where refine_below asks for them (0 for verdicts; items 1-3)
        for g in range(G):
            if not g_h[g] > 0.0:
                continue
            shift = g_r[g] + allow
            for o in range(Of):
                col = flat_cols[g * Of + o]
                if col >= 0 and _worth(lo[col], 0.0 if decide else thr[col], g_h[g] + two):
                    lc, uc = _core_bounds(o >= n_box, _in_frame(W, o, _vec(Xc, g), True),
                                          _in_frame(W, o, _vec(Xa, g), False), _vec(par, o),
                                          steps, settle_gap)
                    lo[col] = _max(lo[col], lc - shift)
                    up[col] = _min(up[col], uc - shift + two + g_cap[g])
                    hit |= up[col] < 0.0
            if decide and hit:
                break
        for e in range(0 if decide and hit else E):
            col = seg_cols[e]
            if col >= 0 and seg_hh[e] > 0.0 and _worth(lo[col], 0.0 if decide else thr[col],
                                                        seg_hh[e] + two):
                shift = seg_rr[e] + allow
                if e < S:
                    cb, ab = _vec(Xc, seg_b[e]), _vec(Xa, seg_b[e])
                else:
                    cb, ab = _vec(obs_c, e - S), _vec(obs_a, e - S)
                lc, uc = _segment_pair(_vec(Xc, seg_a[e]), _vec(Xa, seg_a[e]), cb, ab)
                lo[col] = _max(lo[col], lc - shift)
                up[col] = _min(up[col], uc - shift + two + seg_cap[e])
                hit |= up[col] < 0.0
                if decide and hit:
                    break
        if decide:
            verdict[i] = _COLLIDING if hit else _FREE if _all_positive(lo) else _UNKNOWN
            continue
        for col in range(lo.size):  # a lower bound is > 0 or -inf; a NaN upper bound says nothing
            if not lo[col] > 0.0:
                lo[col] = -np.inf
            if up[col] != up[col]:
                up[col] = np.inf


@_jit
def motion_verdicts(qa, dq, qb, t, ftab, itab, Q, scratch, verdict):
    """:meth:`.PrimitiveBounds.motion_verdicts`: the verdicts of the states ``qa + t_j dq`` (row 0
    is ``qb`` as given) in the order of t, up to the first COLLIDING one.

    Args:
        qa, dq, qb: The motion's start, its difference and its end (n,).
        t: (k,) parameters of the states, in the order they are tested.
        ftab, itab: :func:`pack`'s tables.
        Q: (k, n) filled with the states evaluated (the callers' exact filter reads them).
        scratch: (2, 1, P) scratch of :func:`evaluate`.
        verdict: (k,) int8, filled for the states evaluated.

    Returns:
        How many states were evaluated: the last one is the first COLLIDING state, or all k.
    """
    n = qa.size
    for j in range(t.size):
        if j == 0:
            for c in range(n):
                Q[0, c] = qb[c]
        else:
            for c in range(n):
                Q[j, c] = qa[c] + t[j] * dq[c]
        evaluate(Q[j:j + 1], scratch[0, :, :0], ftab, itab, scratch, verdict[j:j + 1])
        if verdict[j] == _COLLIDING:
            return j + 1
    return t.size


@_jit
def _bisection_order(k, out):
    """``cspace_ompl.ompl.motion.bisection_order(k)`` into out[1:k] (interior indices 1..k-1,
    middle first, then the middles of both halves, breadth first); out[0] = k."""
    out[0] = k
    if k < 2:
        return
    lo_q, hi_q = np.empty(k, dtype=np.int64), np.empty(k, dtype=np.int64)
    lo_q[0], hi_q[0] = 1, k - 1
    head, tail, n = 0, 1, 1
    while head < tail:
        lo, hi = lo_q[head], hi_q[head]
        head += 1
        mid = (lo + hi) // 2
        out[n] = mid
        n += 1
        if lo < mid:
            lo_q[tail], hi_q[tail] = lo, mid - 1
            tail += 1
        if hi > mid:
            lo_q[tail], hi_q[tail] = mid + 1, hi
            tail += 1


@_jit
def linear_motion_verdicts(ends, step, ftab, itab, scratch):
    """:meth:`.PrimitiveBounds.linear_motion_verdicts`: the lazy filter's states of the straight
    motion ends[0] -> ends[1] (no wrapping joints: dq = ends[1] - ends[0]), k = max(1,
    ceil(|dq|_2 / step - 1e-12)) intervals, tested in the order t = 1 (ends[1] as given), then
    j / k in bisection order, up to the first COLLIDING verdict.

    Returns:
        (Q, verdict, c, unknown): the k states (k, n) and their int8 verdicts, of which the first
        c were evaluated, ``unknown`` of them UNKNOWN.
    """
    n = ends.shape[1]
    dq = np.empty(n)
    length2 = 0.0
    for i in range(n):
        dq[i] = ends[1, i] - ends[0, i]
        length2 += dq[i] * dq[i]
    # A non-finite end: one state, UNKNOWN here (the caller's exact filter counts it a collision).
    k = max(1, int(math.ceil(math.sqrt(length2) / step - 1e-12))) if length2 < np.inf else 1
    order = np.empty(k, dtype=np.int64)
    _bisection_order(k, order)
    Q = np.empty((k, n))
    verdict = np.empty(k, dtype=np.int8)
    unknown = 0
    for j in range(k):
        if j == 0:
            for i in range(n):
                Q[0, i] = ends[1, i]
        else:
            t = order[j] / k
            for i in range(n):
                Q[j, i] = ends[0, i] + t * dq[i]
        evaluate(Q[j:j + 1], scratch[0, :, :0], ftab, itab, scratch, verdict[j:j + 1])
        if verdict[j] == _COLLIDING:
            return Q, verdict, j + 1, unknown
        if verdict[j] == _UNKNOWN:
            unknown += 1
    return Q, verdict, k, unknown
