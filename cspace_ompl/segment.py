"""Certified straight-segment checks (no OMPL), and the discrete baseline they replace.

:func:`certify_segment` proves that a whole straight C-space segment is collision-free from a
finite number of exact distance queries, or finds a configuration on it that collides, or says it
cannot decide (the segment passes closer to an obstacle than the backend can resolve).
:func:`discrete_segment_check` is what OMPL's ``DiscreteMotionValidator`` does: test states at a
fixed spacing and hope nothing lies between them.

The segment from ``qa`` to ``qb`` is ``q(t) = qa + t * robot.difference(qa, qb)``, t in [0, 1]: on
continuous joints it goes the short way round (through +-pi when that is shorter), exactly like
OMPL's SO2 interpolation. Coordinates on continuous joints are not re-wrapped along the segment;
distances only depend on cos/sin of them.
"""

from __future__ import annotations

import logging
import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from .bounds import DisplacementBound
from .distance import ExactDistance

log = logging.getLogger(__name__)

#: Relative floating-point slack per coordinate (a few ulps) added to every sub-segment's joint
#: offsets before bounding its displacement; see :func:`certify_segment`, step 4 of the proof.
_FP_SLACK = 8 * np.finfo(np.float64).eps

#: How :func:`certify_segment` uses the local radii of a ``link`` bound that carries them
#: (``bound.local``; step 2b): ``"piece"`` (the radii of each piece from its own two ends:
#: one forward kinematics per evaluated configuration that needs them; fewest queries),
#: ``"whole"`` (the radii of the whole segment from its two ends, reused by every piece:
#: two forward kinematics per segment) or ``"off"``. scripts/bench_local_bounds.py measures
#: all three.
LOCAL_SEGMENT_MODE = "piece"

#: States tested per batched call by :func:`discrete_segment_check`.
_DISCRETE_CHUNK = 32

REASON_CERTIFIED = "certified"
REASON_START = "start in collision"
REASON_END = "end in collision"
REASON_MIDPOINT = "collision at a bisection point"
REASON_MIN_LENGTH = "uncertifiable below min_length"
REASON_NONFINITE = "non-finite configuration"
REASON_LIMITS = "outside the joint limits"

#: Slack [rad or m] on the joint limits of the segment's ends, as in ``Robot.check_configuration``.
_LIMIT_SLACK = 1e-12


@dataclass(frozen=True)
class SegmentResult:
    """Outcome of a certified segment check.

    Attributes:
        certified: True only when every configuration of the segment is proven collision-free.
        collision_at: A configuration (n,) of the segment found in collision (distance <= 0), or
            None.
        queries: Exact distance queries spent (configurations evaluated; cache hits excluded).
        reason: ``"certified"``, ``"start in collision"``, ``"end in collision"``,
            ``"collision at a bisection point"``, ``"uncertifiable below min_length"``,
            ``"non-finite configuration"`` (an end with a NaN or infinite coordinate) or
            ``"outside the joint limits"`` (an end beyond a bounded joint's limits).
        t: Segment parameter in [0, 1] of ``collision_at`` (or of the uncertifiable piece), or None.
    """

    certified: bool
    collision_at: np.ndarray | None
    queries: int
    reason: str
    t: float | None = None


class DistanceCache:
    """A bounded memo of pair distances per configuration, shared between segment checks.

    Consecutive segments of a path, and the many motions a tree planner tries from one node, share
    endpoints; the cache turns those repeats into free lookups. Keys are the exact float64 bytes of
    the configuration, so only bit-identical configurations hit.

    Args:
        maxsize: Entries kept (oldest evicted first).
    """

    def __init__(self, maxsize: int = 4096) -> None:
        self.maxsize = maxsize
        self._d: OrderedDict[bytes, np.ndarray] = OrderedDict()
        self._aux: OrderedDict[bytes, np.ndarray] = OrderedDict()
        self.hits = 0

    def get(self, q: np.ndarray) -> np.ndarray | None:
        row = self._d.get(q.tobytes())
        if row is not None:
            self.hits += 1
        return row

    def put(self, q: np.ndarray, row: np.ndarray) -> None:
        key = q.tobytes()
        self._d[key] = row
        if len(self._d) > self.maxsize:
            self._d.popitem(last=False)

    def get_aux(self, q: np.ndarray) -> np.ndarray | None:
        """The axis distances stored for q by :meth:`put_aux` (local bounds), or None."""
        return self._aux.get(q.tobytes())

    def put_aux(self, q: np.ndarray, row: np.ndarray) -> None:
        key = q.tobytes()
        self._aux[key] = row
        if len(self._aux) > self.maxsize:
            self._aux.popitem(last=False)

    def __len__(self) -> int:
        return len(self._d)


def _endpoint_distances(distance: ExactDistance, Q: np.ndarray,
                        cache: DistanceCache | None) -> tuple[np.ndarray, int]:
    """Pair distances (m, P) of configurations Q, through the cache; returns (D, new queries)."""
    rows: list[np.ndarray | None] = [cache.get(q) if cache is not None else None for q in Q]
    missing = [i for i, r in enumerate(rows) if r is None]
    if missing:
        D = distance.pair_distances_batch(Q[missing])
        for k, i in enumerate(missing):
            rows[i] = D[k]
            if cache is not None:
                cache.put(Q[i], D[k])
    return np.stack(rows), len(missing)  # type: ignore[arg-type]


def certify_segment(distance: ExactDistance, bound: DisplacementBound, qa: np.ndarray,
                    qb: np.ndarray, *, min_length: float = 1e-4,
                    cache: DistanceCache | None = None) -> SegmentResult:
    """Prove the straight segment qa -> qb collision-free, or find a collision on it.

    Algorithm. Query the pair distances D_a, D_b at both ends. A piece [t0, t1] of the segment is
    *certified* when every pair p satisfies D_p(t0) > tol, D_p(t1) > tol and
    D_p(t0) + D_p(t1) - 2 tol > B_p(|Delta|) (+ a floating-point slack, step 4), with Delta the
    joint offsets of the piece and B_p the pair's displacement bound
    (:func:`cspace_ompl.bounds.certify_segment_pairs`). With a ``link`` bound that carries local
    radii (``bound.local``; by default for mesh robots, see
    :data:`cspace_ompl.bounds.LOCAL_RADII_DEFAULT`) a piece whose ends are clear but that fails
    with the configuration-free B_p is tested again with its local bound B_p^loc (step 2b,
    :data:`LOCAL_SEGMENT_MODE`), which needs a forward kinematics at each piece end (computed
    only for such pieces, once per configuration; the segment's ends go through ``cache``).
    Pieces that are not certified are halved:
    one new distance query at the midpoint, the two ends reused. All midpoints of one bisection
    level are evaluated in a single batched call; the pending pieces are an explicit work list,
    not recursion. The check stops with

    * not certified, ``collision_at`` = the midpoint, when a midpoint has distance <= 0 (the
      earliest one along the segment within that level);
    * not certified, reason ``"uncertifiable below min_length"``, when a piece that still cannot be
      certified is shorter than ``min_length`` in the max-abs joint norm
      max_j |Delta_j| [rad, or m for prismatic joints]: the segment passes within about the
      backend tolerance plus B(min_length) of an obstacle, and nothing is claimed;
    * certified, when every piece is certified.

    Soundness (certified => every configuration of the segment is collision-free, however thin the
    obstacles are).

    0. Only segments between configurations within the joint limits (+1e-12, the slack of
       ``Robot.check_configuration``) on bounded joints are considered: the joint radii of
       prismatic joints' travel hold there (bounds.py, item 1; beyond the limits a prismatic joint
       below a revolute one moves the body farther from that axis than the radius allows), and
       every such segment is finite. Ends with a NaN or infinite coordinate are refused too.

    1. Bisection partitions [0, 1] into pieces [t_k, t_{k+1}] whose ends are exactly the evaluated
       parameters; certified = every piece of the final partition is certified. So it suffices to
       show that a certified piece is free.
    2. Take a certified piece and any t in it, s = (t - t0) / (t1 - t0). Every point of robot body g
       moves by at most sum_j R[g, j] |dq_j| along a straight C-space motion dq (bounds.py, item
       1), so a pair's distance, being 1-Lipschitz in the displacement of both bodies, satisfies
       d_p(q(t)) >= D_p(t0) - tol - s B_p(|Delta|) and d_p(q(t)) >= D_p(t1) - tol - (1 - s) B_p(|Delta|)
       (B_p is linear in |Delta| for the ``link`` and ``joint`` kinds and positively homogeneous
       for ``global``). The larger of the two right-hand sides is at least their mean
       (D_p(t0) + D_p(t1) - 2 tol - B_p(|Delta|)) / 2 > 0 by the certification test.
    2b. Local radii (bounds.py, item 4, "Two centres"). Step 2 only uses, for every body point
       and joint j, a bound on dist(p, axis_j) along the straight motions it integrates over: from
       either piece end to q(t), and (self pairs, bounds.py item 2) to the configurations with the
       shared joints reset to that end. Every coordinate of each of these configurations is a
       coordinate of c0 = q~(t0), c1 = q~(t1) or q(t), so they and the motions between them lie
       in Q, the box spanned by c0, c1 and the exact piece: convex, within the joint limits
       (step 0), containing c0 and c1, and inside Box(c0, dq) and Box(c1, dq) for
       dq = |Delta| + 2e (step 4; at t = 1, c1 = qb is qa + dq up to e and whole turns, which
       forward kinematics does not see). So the local radii from A = min(A(c0), A(c1)) and dq
       bound dist(p, axis_j) on Q, and the ``link`` pair rule with them, B_p^loc, replaces B_p
       in step 2 (it is linear in the offsets for fixed radii, as step 2 needs). Mode
       ``"piece"`` does this for every piece; mode ``"whole"`` uses c = qa, qb with
       dq = |qb - qa| + 2e for every piece (Q for the whole segment contains every piece's Q)
       and scales that bound to the piece's offsets. A piece is certified when the test passes
       with B_p or with B_p^loc: either is a valid bound.
    3. The argument uses only the distance function, never the obstacle's shape or size: a
       2 mm plate, a wire or a point obstacle has a distance like any other body, and if the piece
       crossed it, d_p would reach 0 somewhere on the piece, contradicting step 2. Nothing about
       the spacing of the evaluated configurations enters the proof, which is where a discrete
       check (test every r rad) misses an obstacle thinner than the motion between two tests.
    4. Floating point: the evaluated configurations are q~(t) = fl(qa + t dq) (and qb itself at
       t = 1, the same configuration as qa + dq up to rounding and whole turns of continuous
       joints), within e_j = 8 eps (|qa_j| + |qb_j| + |dq_j|) of the exact q(t) (t is a dyadic
       rational, so t dq is exact up to one rounding). The |qb_j| term covers dq itself:
       computing qb - qa and wrapping it (a reduction modulo fl(2 pi), 2.4e-16 rad short of 2 pi
       per turn) errs by under 2 eps (|qa_j| + |qb_j| + pi), so qb is within e_j of qa + dq
       (mod 2 pi); without it a far-off qb (1e15 rad on a continuous joint: 0.04 rad of
       wrapping error) let D_p(qb) stand in for a configuration it is not.
       Bounding a piece's displacement with |Delta| + 2e instead of |Delta| covers
       the exact segment between the exact endpoints: d_p(q(t)) >= D_p(q~(t0)) - tol -
       B_p(|q(t) - q~(t0)|) and |q(t) - q~(t0)| <= s |Delta| + 2e. The pair bound B_p is increasing
       in every coordinate, so the inequality of step 2 only gets stricter.
    5. Termination: every piece shorter than ``min_length`` stops the check, so at most
       2 max_j |dq_j| / min_length + 1 midpoints are ever queried.

    Args:
        distance: The exact distance object (robot + scene + backend); its ``tolerance`` [m] is
            the backend's absolute error.
        bound: The displacement bound for the same robot and pair list.
        qa: Segment start (n,) [rad or m].
        qb: Segment end (n,) [rad or m]; continuous joints are reached the short way round.
        min_length: Smallest piece [rad or m, max-abs joint norm] that is still bisected.
        cache: Optional :class:`DistanceCache` shared between calls (endpoint reuse).

    Returns:
        The :class:`SegmentResult`.
    """
    robot = distance.robot
    tol = float(distance.tolerance)
    qa = np.asarray(qa, dtype=np.float64).reshape(-1)
    q_end = np.asarray(qb, dtype=np.float64).reshape(-1)
    # q_end is the same configuration as qa + dq (equal mod 2 pi on continuous joints, equal up
    # to rounding elsewhere); querying it as given lets consecutive segments share cache entries.
    if not (np.all(np.isfinite(qa)) and np.all(np.isfinite(q_end))):
        return SegmentResult(False, None, 0, REASON_NONFINITE, None)  # and no endless bisection
    # Step 0: the joint radii hold inside the limits (prismatic travel, bounds.py item 1), and a
    # bounded segment keeps the bisection finite (step 5).
    bounded = ~robot.wraps
    lo, hi = robot.lower - _LIMIT_SLACK, robot.upper + _LIMIT_SLACK
    for q in (qa, q_end):
        if np.any(bounded & ((q < lo) | (q > hi))):
            return SegmentResult(False, None, 0, REASON_LIMITS, None)
    dq = robot.difference(qa, q_end)
    slack = 2 * _FP_SLACK * (np.abs(qa) + np.abs(q_end) + np.abs(dq))  # step 4
    abs_dq = np.abs(dq)
    span = float(abs_dq.max()) if abs_dq.size else 0.0

    D_ends, queries = _endpoint_distances(distance, np.stack([qa, q_end]), cache)
    if D_ends.shape[1] and D_ends[0].min() <= 0.0:
        return SegmentResult(False, qa.copy(), queries, REASON_START, 0.0)
    if D_ends.shape[1] and D_ends[1].min() <= 0.0:
        return SegmentResult(False, q_end.copy(), queries, REASON_END, 1.0)

    local = bound.local if D_ends.shape[1] and LOCAL_SEGMENT_MODE != "off" else None
    per_piece = LOCAL_SEGMENT_MODE == "piece"
    B_whole = None  # "whole": the local bounds of the whole segment for |dq| and for the slack
    # "piece": evaluated configurations (Qs; 0 and 1 are the ends) and their axis distances
    # (bounds.py, item 4), computed only when a piece ending there needs its local bound.
    Qs: list[np.ndarray] = [qa, q_end]
    A_row: dict[int, int] = {}  # configuration index -> row of A_store
    A_store = np.empty((0, 0, 0))

    # Work list of pieces: parallel arrays of their start parameter, end distances and the
    # indices of their end configurations in Qs; all pieces of a level have the same width.
    t0 = np.array([0.0])
    width = 1.0
    D0 = D_ends[0:1]
    D1 = D_ends[1:2]
    i0 = np.array([0])
    i1 = np.array([1])
    while t0.size:
        h = abs_dq * width + slack
        B = bound.pair_bounds(h)  # (1, P): every piece of a level is equal
        if D0.shape[1]:
            ends_clear = np.all((D0 > tol) & (D1 > tol), axis=1)
            S = D0 + D1 - 2 * tol
            ok = ends_clear & np.all(S > B, axis=1)
            retry = np.flatnonzero(ends_clear & ~ok) if local is not None else ()
            if len(retry) and not per_piece:  # step 2b: radii of the whole segment
                if B_whole is None:
                    A_ends = _end_axis_distances(local, qa, q_end, cache)
                    Rw = local.radii(np.minimum(A_ends[0], A_ends[1])[None], abs_dq + slack)
                    # Linear in the offsets for fixed radii: B(h) = width B(|dq|) + B(slack).
                    B_whole = local.pair_bounds_with(np.concatenate([Rw, Rw]),
                                                     np.stack([abs_dq, slack]))
                ok[retry] = np.all(S[retry] > width * B_whole[0] + B_whole[1], axis=1)
            elif len(retry):  # step 2b: radii of each piece from its own two ends
                e0, e1 = i0[retry].tolist(), i1[retry].tolist()
                need = sorted(set(e0 + e1).difference(A_row))
                if need:
                    ends = [k for k in need if k < 2]
                    mids = [Qs[k] for k in need if k >= 2]
                    parts = [_end_axis_distances(local, qa, q_end, cache)[ends]] if ends else []
                    if mids:
                        parts.append(local.axis_distances(np.stack(mids)))
                    A_row.update((k, A_store.shape[0] + r) for r, k in enumerate(need))
                    A_store = np.concatenate(parts if not A_store.size else [A_store] + parts)
                A = np.minimum(A_store[[A_row[k] for k in e0]], A_store[[A_row[k] for k in e1]])
                ok[retry] = np.all(S[retry] > local.pair_bounds(A, h), axis=1)
        else:
            ok = np.ones(t0.size, dtype=bool)
        bad = ~ok
        if not bad.any():
            return SegmentResult(True, None, queries, REASON_CERTIFIED, None)
        if span * width < min_length:
            t_bad = float(t0[bad][0] + width / 2)
            log.debug("segment uncertifiable below min_length near t=%.6g", t_bad)
            return SegmentResult(False, None, queries, REASON_MIN_LENGTH, t_bad)
        t0, D0, D1, i0, i1 = t0[bad], D0[bad], D1[bad], i0[bad], i1[bad]
        half = width / 2
        tm = t0 + half
        Qm = qa[None, :] + tm[:, None] * dq[None, :]
        Dm = distance.pair_distances_batch(Qm)
        queries += tm.size
        if Dm.shape[1]:
            hit = np.flatnonzero(Dm.min(axis=1) <= 0.0)
            if hit.size:
                k = int(hit[0])  # t0 is kept sorted, so this is the earliest along the segment
                return SegmentResult(False, Qm[k].copy(), queries, REASON_MIDPOINT, float(tm[k]))
        im = np.arange(len(Qs), len(Qs) + tm.size)
        if per_piece and local is not None:
            Qs.extend(Qm)
        # Children in segment order: [t0, tm] then [tm, t0 + width] for each piece.
        t0 = _interleave(t0, tm)
        D0, D1 = _interleave(D0, Dm), _interleave(Dm, D1)
        i0, i1 = _interleave(i0, im), _interleave(im, i1)
        width = half
    return SegmentResult(True, None, queries, REASON_CERTIFIED, None)  # pragma: no cover


def _end_axis_distances(local, qa: np.ndarray, qb: np.ndarray,
                        cache: DistanceCache | None) -> np.ndarray:
    """Axis distances A (2, G, n) at the segment's ends (bounds.py, item 4), through the cache."""
    rows = [cache.get_aux(q) if cache is not None else None for q in (qa, qb)]
    missing = [i for i, r in enumerate(rows) if r is None]
    if missing:
        A = local.axis_distances(np.stack([(qa, qb)[i] for i in missing]))
        for k, i in enumerate(missing):
            rows[i] = A[k]
            if cache is not None:
                cache.put_aux((qa, qb)[i], A[k])
    return np.stack(rows)  # type: ignore[arg-type]


def _interleave(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rows a[0], b[0], a[1], b[1], ... (a and b of equal shape)."""
    out = np.empty((2 * a.shape[0],) + a.shape[1:], dtype=a.dtype)
    out[0::2], out[1::2] = a, b
    return out


# ====================================================================== discrete baseline
@dataclass(frozen=True)
class DiscreteResult:
    """Outcome of a discrete (sampled) segment check: no guarantee between the samples.

    Attributes:
        valid: True when no tested state collides.
        collision_at: The first tested state in collision, or None.
        queries: States tested.
        step: Spacing used [rad, in the metric that ``mode`` names].
    """

    valid: bool
    collision_at: np.ndarray | None
    queries: int
    step: float


def ompl_metric(robot, dq: np.ndarray) -> float:
    """Length of the joint offset dq in the metric of :func:`cspace_ompl.ompl.spaces.make_space`.

    Without continuous joints the space is one ``RealVectorStateSpace``: Euclidean norm. With
    continuous joints it is a compound space of one subspace per joint, weights 1: the sum of the
    per-joint distances (|dq_j|, the short way round for SO2).
    """
    dq = np.abs(np.asarray(dq, dtype=np.float64))
    if robot.wraps.any():
        return float(dq.sum())
    return float(np.linalg.norm(dq))


def ompl_max_extent(robot) -> float:
    """``getMaximumExtent()`` of :func:`cspace_ompl.ompl.spaces.make_space` [rad or m].

    RealVector: the Euclidean diagonal of the joint box. Compound: the sum of the subspaces'
    extents (pi for SO2, upper - lower for a bounded joint).
    """
    ext = robot.upper - robot.lower
    if robot.wraps.any():
        return float(np.where(robot.wraps, math.pi, ext).sum())
    return float(np.linalg.norm(ext))


def discrete_steps(robot, qa: np.ndarray, qb: np.ndarray, resolution: float | None = None,
                   fraction: float | None = None) -> tuple[np.ndarray, float]:
    """The offsets (k, n) from qa that a discrete check tests (excluding qa), and the step used.

    ``resolution`` [rad]: states every ``resolution`` of max-abs joint motion,
    ceil(max_j |dq_j| / resolution) intervals. ``fraction``: OMPL's rule, intervals =
    ceil(ompl_metric(dq) / (fraction * ompl_max_extent)) (OMPL's default fraction is 0.01, the
    space's ``longestValidSegmentFraction``). Exactly one of the two must be given.
    """
    dq = robot.difference(qa, qb)
    if (resolution is None) == (fraction is None):
        raise ValueError("give exactly one of resolution [rad] and fraction")
    if resolution is not None:
        if not resolution > 0:
            raise ValueError(f"resolution must be positive, got {resolution}")
        step = float(resolution)
        length = float(np.abs(dq).max()) if dq.size else 0.0
    else:
        if not fraction > 0:
            raise ValueError(f"fraction must be positive, got {fraction}")
        step = float(fraction) * ompl_max_extent(robot)
        length = ompl_metric(robot, dq)
    k = max(1, int(math.ceil(length / step - 1e-12)))
    t = np.arange(1, k + 1, dtype=np.float64) / k
    return t[:, None] * dq[None, :], step


def discrete_segment_check(distance: ExactDistance, qa: np.ndarray, qb: np.ndarray,
                           resolution: float | None = 0.01, *, fraction: float | None = None,
                           include_start: bool = True) -> DiscreteResult:
    """OMPL-style discrete motion check: exact collision tests at evenly spaced states.

    Proves nothing between the tested states: an obstacle thinner than the robot's motion between
    two tests is missed (see tests/test_segment.py). This is the baseline that
    :func:`certify_segment` replaces.

    Args:
        distance: The exact distance object.
        qa: Segment start (n,).
        qb: Segment end (n,) (the short way round on continuous joints).
        resolution: Spacing [rad] of max-abs joint motion between tested states; pass None to use
            ``fraction`` instead.
        fraction: OMPL's rule: spacing = fraction * the space's maximum extent, measured in the
            space's metric (OMPL's default: 0.01).
        include_start: Also test qa (OMPL's validator assumes the start is valid and skips it).
    """
    qa = np.asarray(qa, dtype=np.float64).reshape(-1)
    if fraction is not None:
        resolution = None
    offsets, step = discrete_steps(distance.robot, qa, qb, resolution, fraction)
    Q = qa[None, :] + offsets
    if include_start:
        Q = np.vstack([qa[None, :], Q])
    tested = 0
    for lo in range(0, Q.shape[0], _DISCRETE_CHUNK):  # chunks: stop soon after a collision
        chunk = Q[lo:lo + _DISCRETE_CHUNK]
        tested += chunk.shape[0]
        hit = np.flatnonzero(distance.in_collision_batch(chunk))
        if hit.size:
            return DiscreteResult(False, chunk[int(hit[0])].copy(), tested, step)
    return DiscreteResult(True, None, tested, step)


__all__ = ["DiscreteResult", "DistanceCache", "REASON_CERTIFIED", "REASON_END", "REASON_LIMITS",
           "REASON_MIDPOINT", "REASON_MIN_LENGTH", "REASON_NONFINITE", "REASON_START",
           "SegmentResult", "certify_segment", "discrete_segment_check", "discrete_steps",
           "ompl_max_extent", "ompl_metric"]
