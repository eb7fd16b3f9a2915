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
import time
from collections import OrderedDict
from dataclasses import dataclass
from enum import StrEnum
from typing import NamedTuple, cast

import numpy as np

from .bounds import DisplacementBound, certify_segment_pairs, segment_ends_clear
from .distance import ExactDistance
from .distance.lower import Evaluation, ExactLowerBounds, PrimitiveLowerBounds
from .errors import ConfigError
from .robot import Robot, per_robot

#: What :func:`certify_segments` reads lower bounds from (:mod:`cspace_ompl.distance.lower`).
LowerBoundSource = ExactLowerBounds | PrimitiveLowerBounds

log = logging.getLogger(__name__)

#: Relative floating-point slack per coordinate (a few ulps): e_j = _FP_SLACK (|qa_j| + |qb_j| +
#: |dq_j|), added twice to every piece's joint offsets (:func:`rounding_slack`, step 4).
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


class SegmentReason(StrEnum):
    """Why :func:`certify_segment` answered as it did (:attr:`SegmentResult.reason`).

    A ``str`` enum: each member equals, prints and formats as its value, so comparisons with
    the strings and messages that show them are unchanged.
    """

    CERTIFIED = "certified"
    START = "start in collision"
    END = "end in collision"
    MIDPOINT = "collision at a bisection point"
    MIN_LENGTH = "uncertifiable below min_length"
    NONFINITE = "non-finite configuration"
    LIMITS = "outside the joint limits"
    DEADLINE = "time limit reached"


#: Smallest ``min_length`` [rad or m] a segment check accepts. A certified check of a segment of
#: max-abs length L queries at most 2 L / min_length - 1 midpoints and holds at most
#: L / min_length pending pieces (:meth:`_Pieces.too_short`), so min_length > 0 is what
#: makes it terminate and this floor is what keeps it bounded: a segment across a whole
#: revolute range (L = 2 pi) at 1e-6 is at most 1.3e7 midpoints.
MIN_LENGTH_FLOOR = 1e-6


def check_min_length(min_length: float) -> float:
    """``min_length`` as a float, refused unless finite and at least :data:`MIN_LENGTH_FLOOR`.

    Raises:
        ConfigError: ``<argument>: min_length: ...`` with the valid range.
    """
    try:
        value = float(min_length)
    except (TypeError, ValueError) as exc:
        raise ConfigError("<argument>", "min_length",
                          f"expected a number >= {MIN_LENGTH_FLOOR:g} [rad], got {min_length!r}") from exc
    if isinstance(min_length, bool) or not (math.isfinite(value) and value >= MIN_LENGTH_FLOOR):
        raise ConfigError("<argument>", "min_length",
                          f"expected a finite number >= {MIN_LENGTH_FLOOR:g} [rad] (the shortest "
                          f"piece still bisected), got {min_length!r}")
    return value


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
        reason: A :class:`SegmentReason` (a ``str``): ``"certified"``, ``"start in collision"``,
            ``"end in collision"``, ``"collision at a bisection point"``,
            ``"uncertifiable below min_length"``, ``"non-finite configuration"`` (an end with a
            NaN or infinite coordinate) or ``"outside the joint limits"`` (an end beyond a
            bounded joint's limits).
        t: Segment parameter in [0, 1] of ``collision_at`` (or of the uncertifiable piece), or None.
    """

    certified: bool
    collision_at: np.ndarray | None
    queries: int
    reason: SegmentReason
    t: float | None = None


class DistanceCache:
    """A bounded memo of what a lower-bound source said at each configuration, shared between
    segment checks.

    Consecutive segments of a path, and the many motions a tree planner tries from one node, share
    endpoints; the cache turns those repeats into free lookups. Keys are the exact float64 bytes of
    the configuration, so only bit-identical configurations hit. An entry is the configuration's
    row of lower bounds L_p [m] (:class:`cspace_ompl.distance.lower.Evaluation`) and whether a
    collision was found there; a cache belongs to one robot, scene and source.

    Args:
        maxsize: Entries kept (oldest evicted first).
    """

    def __init__(self, maxsize: int = 4096) -> None:
        self.maxsize = maxsize
        self._d: OrderedDict[bytes, tuple[np.ndarray, bool]] = OrderedDict()
        self._aux: OrderedDict[bytes, np.ndarray] = OrderedDict()
        self.hits = 0

    def get(self, q: np.ndarray) -> tuple[np.ndarray, bool] | None:
        entry = self._d.get(q.tobytes())
        if entry is not None:
            self.hits += 1
        return entry

    def put(self, q: np.ndarray, row: np.ndarray, collides: bool) -> None:
        key = q.tobytes()
        self._d[key] = (row, bool(collides))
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


def _cached_evaluation(source: LowerBoundSource, Q: np.ndarray,
                       cache: DistanceCache | None) -> tuple[Evaluation, int]:
    """The source's lower bounds (m, P) and collision reports (m,) at configurations Q, through
    the cache; returns them and the number of configurations the source evaluated."""
    entries = [cache.get(q) if cache is not None else None for q in Q]
    missing = [i for i, e in enumerate(entries) if e is None]
    if missing:
        ev = source.evaluate(Q[missing])
        for k, i in enumerate(missing):
            entries[i] = (ev.lower[k], bool(ev.collides[k]))
            if cache is not None:
                cache.put(Q[i], ev.lower[k], bool(ev.collides[k]))
    lower = np.stack([e[0] for e in entries])  # type: ignore[index]  # every entry is set now
    collides = np.array([e[1] for e in entries], dtype=np.bool_)  # type: ignore[index]  # (same)
    return Evaluation(lower, collides), len(missing)


def certify_segment(distance: ExactDistance, bound: DisplacementBound, qa: np.ndarray,
                    qb: np.ndarray, *, min_length: float = 1e-4,
                    cache: DistanceCache | None = None, source: LowerBoundSource | None = None,
                    deadline: float | None = None) -> SegmentResult:
    """Prove the straight segment qa -> qb collision-free, or find a collision on it.

    The one-segment case of :func:`certify_segments` (whose docstring holds the algorithm and
    the proof), with the exact backend's distances as lower bounds unless a ``source`` is given.

    Args:
        distance: The exact distance object (robot + scene + backend); its ``tolerance`` [m] is
            the backend's absolute error.
        bound: The displacement bound for the same robot and pair list.
        qa: Segment start (n,) [rad or m].
        qb: Segment end (n,) [rad or m]; continuous joints are reached the short way round.
        min_length: Smallest piece [rad or m, max-abs joint norm] that is still bisected.
        cache: Optional :class:`DistanceCache` shared between calls (endpoint reuse).
        source: The lower-bound source (default: ``ExactLowerBounds(distance)``).
        deadline: ``time.monotonic()`` value after which the check gives up (not certified).

    Returns:
        The :class:`SegmentResult`.
    """
    qa = np.asarray(qa, dtype=np.float64).reshape(1, -1)
    qb = np.asarray(qb, dtype=np.float64).reshape(1, -1)
    return certify_segments(source or ExactLowerBounds(distance), bound, qa, qb,
                            min_length=min_length, cache=cache, deadline=deadline)[0]


def certify_segments(source: LowerBoundSource, bound: DisplacementBound, starts: np.ndarray,
                     ends: np.ndarray, *, min_length: float = 1e-4,
                     cache: DistanceCache | None = None,
                     deadline: float | None = None) -> list[SegmentResult]:
    """Prove each straight segment starts[i] -> ends[i] collision-free, or find a collision on it.

    Algorithm. Evaluate lower bounds L_p <= d_p of every pair's distance at both ends of every
    segment (one batch, through ``cache``; :mod:`cspace_ompl.distance.lower`: an exact backend's
    D_p - tol, or closed forms). A piece [t0, t1] of a segment is *certified* when every pair p
    has L_p(t0) > 0, L_p(t1) > 0 and

        L_p(t0) + L_p(t1) > B_p(|Delta| + 2 e)

    (:func:`_certify_level`), with Delta = (t1 - t0) dq the piece's joint offsets, e the
    floating-point slack (:func:`rounding_slack`) and B_p the pair's displacement bound. With a
    ``link`` bound that carries local radii (``bound.local``; by default for mesh robots, see
    :data:`cspace_ompl.bounds.LOCAL_RADII_DEFAULT`) a piece whose ends are clear but that fails
    with the configuration-free B_p is tested again with a local bound (:data:`LOCAL_SEGMENT_MODE`),
    which needs a forward kinematics at the piece's ends (computed only for such pieces, once per
    configuration; the segments' ends go through ``cache``). Pieces that are not certified are
    halved: one new evaluation at the midpoint, the two ends reused. All midpoints of one
    bisection level, over every segment still undecided, are evaluated in a single batch; the
    pending pieces are an explicit work list (:class:`_Pieces`), not recursion. A segment stops
    with

    * not certified, ``collision_at`` = the point, when an end or a midpoint is reported in
      collision (the earliest midpoint along the segment within that level);
    * not certified, reason ``"uncertifiable below min_length"``, when a piece that still cannot be
      certified is shorter than ``min_length`` in the max-abs joint norm
      max_j |Delta_j| [rad, or m for prismatic joints]: the segment passes within about the
      backend tolerance plus B(min_length) of an obstacle, and nothing is claimed;
    * not certified, reason ``"time limit reached"``, when ``deadline`` passes first;
    * certified, when every piece is certified.

    Soundness (certified => every configuration of the segment is collision-free, however thin the
    obstacles are). Each step is proved in the docstring of the function that applies it:

    * Step 0. The ends are finite and within the joint limits, where the joint radii hold
      (:func:`check_ends`).
    * Step 1. The certified pieces of a segment partition [0, 1], with evaluated ends
      (:class:`_Pieces`), so it suffices that a certified piece is free. Pieces of different
      segments share nothing but the batch their points are evaluated in.
    * Step 2. A certified piece is free (:func:`_certify_level`, by the rule
      :func:`cspace_ompl.bounds.certify_segment_pairs`).
    * Step 2b. The local bound is a valid bound for the piece, in either mode
      (:func:`_local_retry`, :class:`_PieceRadii`, :class:`_WholeSegmentRadii`).
    * Step 3. Nothing else enters: the argument uses only lower bounds on the distance function,
      never the obstacle's shape or size. A 2 mm plate, a wire or a point obstacle has a distance
      like any other body, and if the piece crossed it, d_p would reach 0 on the piece,
      contradicting step 2. Nor does the spacing of the evaluated configurations enter the
      proof, which is where a discrete check (test every r rad) misses an obstacle thinner than
      the motion between two tests.
    * Step 4. The evaluated configurations are within e of the exact segment's
      (:func:`rounding_slack`).
    * Step 5. A segment's check terminates after at most 2 max_j |dq_j| / min_length - 1
      midpoints (:meth:`_Pieces.too_short`).

    Args:
        source: The lower-bound source (robot, pairs, ``evaluate``).
        bound: The displacement bound for the same robot and pair list.
        starts, ends: Segment ends (s, n) [rad or m]; continuous joints go the short way round.
        min_length: Smallest piece [rad or m, max-abs joint norm] that is still bisected
            (:func:`check_min_length`).
        cache: Optional :class:`DistanceCache` shared between calls (endpoint reuse).
        deadline: ``time.monotonic()`` value after which undecided segments give up.

    Returns:
        One :class:`SegmentResult` per segment (``queries``: the configurations evaluated for it;
        an evaluation shared by two segments counts for the first).
    """
    min_length = check_min_length(min_length)
    robot = source.robot
    starts = np.asarray(starts, dtype=np.float64).reshape(-1, robot.n)
    # An end is the same configuration as start + dq (equal mod 2 pi on continuous joints, equal
    # up to rounding elsewhere); evaluating it as given lets consecutive segments share cache
    # entries.
    ends = np.asarray(ends, dtype=np.float64).reshape(-1, robot.n)
    s = starts.shape[0]
    results: list[SegmentResult | None] = [None] * s
    queries = np.zeros(s, dtype=np.int64)
    live = []
    for i in range(s):
        refused = check_ends(robot, starts[i], ends[i])
        if refused is not None:
            results[i] = SegmentResult(False, None, 0, refused, None)
        else:
            live.append(i)
    if not live:
        return results  # type: ignore[return-value]  # every segment was refused: none is None
    live_arr = np.array(live)
    qa, qe = starts[live_arr], ends[live_arr]
    dq = robot.difference(qa, qe)
    slack = rounding_slack(qa, qe, dq)
    abs_dq = np.abs(dq)
    span = abs_dq.max(axis=1) if robot.n else np.zeros(len(live))

    # Ends of every live segment, interleaved: configuration 2k is segment k's start, 2k + 1 its end.
    ev, fresh = _cached_evaluation(source, _interleave(qa, qe), cache)
    queries[live_arr[0]] += fresh
    lower, collides = ev.lower.reshape(len(live), 2, -1), ev.collides.reshape(len(live), 2)
    pending = np.ones(len(live), dtype=bool)
    for k in range(len(live)):
        if collides[k, 0] or collides[k, 1]:
            end = int(collides[k, 0] == 0)
            results[live[k]] = SegmentResult(False, (qa, qe)[end][k].copy(), 0,
                                             (SegmentReason.START, SegmentReason.END)[end],
                                             float(end))
            pending[k] = False
    retry = _local_retry(bound, qa, qe, abs_dq, slack, cache) if lower.shape[2] else None
    pieces = _Pieces.whole(lower[:, 0], lower[:, 1]).keep(pending[np.arange(len(live))])
    while pieces.t0.size:
        ok = _certify_level(pieces, abs_dq[pieces.seg] * pieces.width + slack[pieces.seg], bound,
                            0.0, retry)
        certified = _segments_mask(pieces.seg, len(live)) & ~_segments_mask(pieces.seg[~ok], len(live))
        for k in np.flatnonzero(certified).tolist():
            results[live[k]] = SegmentResult(True, None, 0, SegmentReason.CERTIFIED, None)
        pieces = pieces.keep(~ok)
        short = pieces.too_short(span, min_length)
        stop = short | (deadline is not None and time.monotonic() >= deadline)
        stopped = _segments_mask(pieces.seg[stop], len(live))
        for k in np.flatnonzero(stopped).tolist():
            first = int(np.flatnonzero(pieces.seg == k)[0])
            t_bad = float(pieces.t0[first] + pieces.width / 2)
            reason = SegmentReason.MIN_LENGTH if short[first] else SegmentReason.DEADLINE
            log.debug("segment %d not certified (%s) near t=%.6g", live[k], reason, t_bad)
            results[live[k]] = SegmentResult(False, None, 0, reason, t_bad)
        pieces = pieces.keep(~stopped[pieces.seg])
        if not pieces.t0.size:
            break
        levels = _lookahead(source, pieces, bound, abs_dq, slack)
        tm = pieces.split_points(levels)  # (k, 2^levels - 1), piece by piece
        seg_of = np.repeat(pieces.seg, tm.shape[1])
        tm = tm.reshape(-1)
        Qm = qa[seg_of] + tm[:, None] * dq[seg_of]
        sub = abs_dq[seg_of] * (pieces.width / 2 ** levels) + slack[seg_of]
        ev = source.evaluate(Qm, need=bound.pair_bounds(sub) / 2)
        np.add.at(queries, live_arr[seg_of], 1)
        hit = _segments_mask(seg_of[ev.collides], len(live))
        hit_segs = np.flatnonzero(hit)
        for k in hit_segs.tolist():
            j = int(np.flatnonzero(ev.collides & (seg_of == k))[0])  # the earliest
            results[live[k]] = SegmentResult(False, Qm[j].copy(), 0, SegmentReason.MIDPOINT,
                                             float(tm[j]))
        if retry is not None:
            retry.add(Qm)
        pieces = pieces.split(levels, ev.lower)
        if hit_segs.size:
            pieces = pieces.keep(~hit[pieces.seg])
    decided = cast("list[SegmentResult]", results)  # every segment is decided by now
    return [r if r.queries == queries[i] else
            SegmentResult(r.certified, r.collision_at, int(queries[i]), r.reason, r.t)
            for i, r in enumerate(decided)]


def _segments_mask(seg: np.ndarray, s: int) -> np.ndarray:
    """(s,) bool: True for the segments that occur in ``seg``."""
    mask = np.zeros(s, dtype=bool)
    mask[seg] = True
    return mask


def check_ends(robot: Robot, qa: np.ndarray, q_end: np.ndarray) -> SegmentReason | None:
    """Step 0 of :func:`certify_segment`: why the segment qa -> q_end is refused, or None.

    Refused: an end with a NaN or infinite coordinate (``NONFINITE``: its distances mean
    nothing, and the bisection of an infinite segment would never reach min_length), and an end
    beyond a bounded joint's limits by more than 1e-12 (``LIMITS``; the slack of
    ``Robot.check_configuration``). Continuous joints have no limits.

    Why. The joint radii (bounds.py, item 1) hold only while every prismatic joint stays within
    its travel, the limits widened by 1e-6 (upper - lower) + 1e-12
    (:func:`cspace_ompl.bounds._prismatic_travel`): beyond them a prismatic joint below a
    revolute one moves the body farther from that axis than the radius allows. On a bounded joint
    q_j(t) = qa_j + t (qb_j - qa_j) lies between qa_j and qb_j, so with both ends within the
    limits + 1e-12 every configuration of the segment is, and the evaluated ones (step 4) are
    within e_j = 8 eps (|qa_j| + |qb_j| + |dq_j|), about 32 eps max(|lower_j|, |upper_j|), of it:
    inside the travel's margin of 1e-6 (upper_j - lower_j) unless a joint's range is below 1e-8
    of its limits' size. So the region every certificate integrates over is one where the radii
    hold, and every admitted segment is finite (step 5).
    """
    if not (np.all(np.isfinite(qa)) and np.all(np.isfinite(q_end))):
        return SegmentReason.NONFINITE
    lo, hi = per_robot(_ADMITTED, robot, _admitted_box)
    for q in (qa, q_end):
        if np.any((q < lo) | (q > hi)):
            return SegmentReason.LIMITS
    return None


#: :func:`_admitted_box` of recently used robots.
_ADMITTED: dict[str, tuple[np.ndarray, np.ndarray]] = {}


def _admitted_box(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) (n,) of :func:`check_ends`: the limits widened by 1e-12, -inf / +inf on
    continuous joints (read-only, shared)."""
    lo = np.where(robot.wraps, -np.inf, robot.lower - _LIMIT_SLACK)
    hi = np.where(robot.wraps, np.inf, robot.upper + _LIMIT_SLACK)
    lo.setflags(write=False)
    hi.setflags(write=False)
    return lo, hi


def rounding_slack(qa: np.ndarray, q_end: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """Step 4 of :func:`certify_segment`: 2 e [rad or m] (n,), added to every piece's offsets.

    e_j = 8 eps (|qa_j| + |qb_j| + |dq_j|), with dq = ``robot.difference(qa, qb)`` and the exact
    segment q(t) = qa + t dq in real arithmetic.

    The evaluated configurations are q~(t) = fl(qa + t dq) (:func:`segment_points`; and qb
    itself at t = 1, the same configuration as qa + dq up to rounding and whole turns of
    continuous joints), within e_j of the exact q(t): t is a dyadic rational, so t dq is exact
    up to one rounding, and the sum adds one more (together below eps (|qa_j| + |dq_j|), an
    eighth of e_j; the margin also absorbs the rounding of |Delta| + 2 e itself). The |qb_j|
    term covers dq itself: computing qb - qa and wrapping it (a reduction modulo fl(2 pi),
    2.4e-16 rad short of 2 pi per turn) errs by under 2 eps (|qa_j| + |qb_j| + pi), so qb is
    within e_j of qa + dq (mod 2 pi); without it a far-off qb (1e15 rad on a continuous joint:
    0.04 rad of wrapping error) would let D_p(qb) stand in for a configuration it is not.
    Forward kinematics reads continuous coordinates through cos and sin only, so a distance
    mod 2 pi is a distance between configurations.

    Consequence. For a piece [t0, t1] with Delta = (t1 - t0) dq and t = t0 + s (t1 - t0),

        |q(t) - q~(t0)| <= s |Delta| + e,    |q(t) - q~(t1)| <= (1 - s) |Delta| + e,

    the hypothesis of :func:`cspace_ompl.bounds.certify_segment_pairs` with c0 = q~(t0),
    c1 = q~(t1), a = |Delta|: the piece is tested with B_p(|Delta| + 2 e).
    """
    return 2 * _FP_SLACK * (np.abs(qa) + np.abs(q_end) + np.abs(dq))


def segment_points(qa: np.ndarray, dq: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The evaluated configurations q~(t) = fl(qa + t dq), (k, n), for parameters t (k,)."""
    return qa[None, :] + t[:, None] * dq[None, :]


class _Pieces(NamedTuple):
    """The work list of one bisection level: steps 1 and 5 of :func:`certify_segments`.

    Step 1. For every segment, the pieces [t0_k, t0_k + width] of the list that belong to it
    and its pieces certified so far partition [0, 1], and every piece end is an evaluated
    parameter: the list starts as the whole [0, 1] of every segment with both ends evaluated
    (:meth:`whole`); the certified pieces of a level leave it and the others stay (:meth:`keep`;
    a segment that stops leaves it whole); a piece that stays is replaced by its two halves once
    its midpoint is evaluated (:meth:`halve`). So when every piece of a segment is certified,
    every piece of a partition of its [0, 1] is, and it suffices to show that a certified piece is
    free (steps 2, 4). All pieces of a level have the same width, a power of 1/2, and are kept in
    (segment, parameter) order, so the first midpoint of a segment found in collision within a
    level is the earliest along it.

    Attributes:
        t0: Start parameters (k,), increasing within each segment.
        width: The common width in t.
        D0: Lower bounds on the pair distances at the pieces' starts (k, P) [m].
        D1: Lower bounds at the pieces' ends (k, P) [m].
        i0: Indices of the start configurations in evaluation order (2 j: segment j's start,
            2 j + 1: its end, then the midpoints as evaluated) (k,), for the local radii of
            step 2b.
        i1: Indices of the end configurations (k,).
        seg: The segment of each piece (k,).
        evaluated: Configurations evaluated so far (the next index).
    """

    t0: np.ndarray
    width: float
    D0: np.ndarray
    D1: np.ndarray
    i0: np.ndarray
    i1: np.ndarray
    seg: np.ndarray
    evaluated: int

    @classmethod
    def whole(cls, D_starts: np.ndarray, D_ends: np.ndarray | None = None) -> _Pieces:
        """The piece [0, 1] of each segment, from the lower bounds at its start and end (s, P)
        each; with one argument (2, P): one segment, its start and end."""
        if D_ends is None:
            D_starts, D_ends = D_starts[0:1], D_starts[1:2]
        s = D_starts.shape[0]
        k = np.arange(s)
        return cls(np.zeros(s), 1.0, D_starts, D_ends, 2 * k, 2 * k + 1, k, 2 * s)

    def keep(self, mask: np.ndarray) -> _Pieces:
        """The pieces where ``mask`` (k,) is True."""
        return _Pieces(self.t0[mask], self.width, self.D0[mask], self.D1[mask], self.i0[mask],
                       self.i1[mask], self.seg[mask], self.evaluated)

    def too_short(self, span: np.ndarray | float, min_length: float) -> np.ndarray:
        """Step 5: (k,) True for the pieces shorter than ``min_length``, which stops their
        segment's check.

        A piece's length in the max-abs joint norm is span * width, span = max_j |dq_j| of its
        segment (finite by step 0). Level l (l = 0, 1, ...) holds at most 2^l pieces of a segment,
        of width 2^-l, and its failing pieces are bisected only when span 2^-l >= min_length. So
        if L is the last level bisected, 2^L <= span / min_length, and at most
        1 + 2 + ... + 2^L = 2^(L+1) - 1 <= 2 span / min_length - 1 midpoints are queried for the
        segment: the check terminates for any min_length > 0 (:func:`certify_segments` refuses
        min_length <= 0).
        """
        return np.asarray(span)[self.seg] * self.width < min_length

    def halve(self, Dm: np.ndarray) -> _Pieces:
        """Every piece replaced by its two halves [t0, tm] and [tm, t0 + width], in order, from
        the lower bounds Dm (k, P) at the midpoints tm = t0 + width / 2."""
        return self.split(1, Dm)

    def split_points(self, levels: int) -> np.ndarray:
        """The parameters (k, 2^levels - 1) that cut every piece into 2^levels equal pieces:
        t0 + j width / 2^levels, j = 1 .. 2^levels - 1. Every parameter of the work list is a
        multiple of the current width, a power of 1/2, so these are exact dyadic rationals (no
        rounding: the pieces' ends are exactly the parameters evaluated)."""
        c = 2 ** levels
        return self.t0[:, None] + np.arange(1, c)[None, :] * (self.width / c)

    def split(self, levels: int, Dm: np.ndarray) -> _Pieces:
        """Every piece cut into 2^levels equal pieces (``levels`` bisection levels at once), in
        order, from the lower bounds Dm (k (2^levels - 1), P) at :meth:`split_points`, piece by
        piece. The partition of step 1 is preserved: each piece is replaced by pieces that
        partition it, whose ends are its own ends and the evaluated points."""
        k, c = self.t0.size, 2 ** levels
        P = self.D0.shape[1]
        nodes_D = np.concatenate([self.D0[:, None], Dm.reshape(k, c - 1, P), self.D1[:, None]],
                                 axis=1)  # (k, c + 1, P)
        im = self.evaluated + np.arange(k * (c - 1)).reshape(k, c - 1)
        nodes_i = np.concatenate([self.i0[:, None], im, self.i1[:, None]], axis=1)
        w = self.width / c
        t0 = (self.t0[:, None] + np.arange(c)[None, :] * w).reshape(-1)
        return _Pieces(t0, w, nodes_D[:, :-1].reshape(-1, P), nodes_D[:, 1:].reshape(-1, P),
                       nodes_i[:, :-1].reshape(-1), nodes_i[:, 1:].reshape(-1),
                       np.repeat(self.seg, c), self.evaluated + k * (c - 1))


#: Most bisection levels evaluated at once (:func:`_lookahead`).
MAX_LOOKAHEAD = 3


def _lookahead(source: LowerBoundSource, pieces: _Pieces, bound: DisplacementBound,
               abs_dq: np.ndarray, slack: np.ndarray) -> int:
    """How many bisection levels to evaluate at once for the failing pieces of a level.

    One for sources whose cost per configuration does not fall with the batch (an exact
    backend). For sources that batch well (the closed forms: a fifth of the cost per
    configuration at 64 configurations than at 4), the levels the median piece still needs:
    a piece whose ends' bounds sum to S_p against a bound B_p certifies, for every pair, once
    B_p halves below S_p, which takes about log2(max_p B_p / S_p) levels (B_p is linear in the
    piece's width); between 1 and :data:`MAX_LOOKAHEAD`. Only the number of configurations
    evaluated changes with it, never which pieces are certified by the rule.
    """
    if not source.batches_well or not pieces.D0.shape[1]:
        return 1
    B = bound.pair_bounds(abs_dq[pieces.seg] * pieces.width + slack[pieces.seg])
    S = pieces.D0 + pieces.D1
    with np.errstate(divide="ignore", invalid="ignore"):
        need = np.where(S > 0, B / S, np.inf).max(axis=1)
    need = need[np.isfinite(need)]
    if not need.size:
        return 1
    return int(np.clip(np.ceil(np.log2(max(float(np.median(need)), 1.0))), 1, MAX_LOOKAHEAD))


def _certify_level(pieces: _Pieces, h: np.ndarray, bound: DisplacementBound, tol: float,
                   retry: _PieceRadii | _WholeSegmentRadii | None) -> np.ndarray:
    """Steps 2 and 2b of :func:`certify_segments`: which pieces of a level are certified, (k,) bool.

    Step 2. A piece [t0, t1] is certified when :func:`cspace_ompl.bounds.certify_segment_pairs`
    accepts the numbers at its ends with B_p(h), h = |Delta| + 2 e. The numbers are lower bounds
    L_p <= d_p on the true distances (an exact backend's D_p - tol, or closed forms), so the rule
    is applied with tol = 0: every pair has L_p(t0) > 0, L_p(t1) > 0 and

        L_p(t0) + L_p(t1) > B_p(|Delta| + 2 e),

    the rule's test with tol = 0: its proof reads only d_p >= Da - tol and d_p >= Db - tol at
    the two ends, which lower bounds satisfy with tol = 0. By step 4 (:func:`rounding_slack`) the
    exact points q(t) of the piece satisfy that rule's hypothesis with c0 = q~(t0), c1 = q~(t1),
    a = |Delta|; every kind's B_p is at least a linear displacement bound valid within the joint
    limits (:meth:`DisplacementBound.pair_bounds`), and the motions stay there (step 0). So the
    rule's claim applies: every configuration of the exact piece is collision-free.

    Step 2b. A piece that fails but whose ends are clear (only there can another bound help) is
    tested again by the same rule with a local bound ``retry.bounds`` (:func:`_local_retry`).
    Each bound is valid on its own, so passing either certifies the piece.

    Args:
        pieces: The level's pieces.
        h: |Delta| + 2 e [rad or m] per piece (k, n) (or (n,), shared by every piece).
        bound: The configuration-free bound.
        tol: What to subtract from the numbers at the ends [m] (0 for lower bounds).
        retry: The local bound of step 2b, or None.
    """
    h = np.broadcast_to(np.asarray(h, dtype=np.float64), (pieces.t0.size, bound.R.shape[1]))
    ok = certify_segment_pairs(pieces.D0, pieces.D1, bound.pair_bounds(h), tol)
    if retry is not None:
        again = np.flatnonzero(~ok & segment_ends_clear(pieces.D0, pieces.D1, tol))
        if again.size:
            ok[again] = certify_segment_pairs(pieces.D0[again], pieces.D1[again],
                                              retry.bounds(pieces, again, h[again]), tol)
    return ok


def _local_retry(bound: DisplacementBound, qa: np.ndarray, q_end: np.ndarray, abs_dq: np.ndarray,
                 slack: np.ndarray, cache: DistanceCache | None
                 ) -> _PieceRadii | _WholeSegmentRadii | None:
    """Step 2b of :func:`certify_segments`: the local bound of :data:`LOCAL_SEGMENT_MODE`, or
    None (mode ``"off"``, or a bound without local radii). ``qa``, ``q_end``, ``abs_dq`` and
    ``slack`` are per segment, (s, n) (or (n,) for one segment).

    Why a local bound may replace B_p in step 2. Step 2 only uses, for every body point and
    joint j, a bound on dist(p, axis_j) along the straight motions it integrates over: from
    either piece end to q(t), and (self pairs, bounds.py item 2) to the configurations with the
    shared joints reset to that end. Every coordinate of each of these configurations is a
    coordinate of c0 = q~(t0), c1 = q~(t1) or q(t), so they and the motions between them lie in
    Q, the box spanned by c0, c1 and the exact piece: convex, within the joint limits (step 0),
    containing c0 and c1, and inside Box(c0, dq) and Box(c1, dq) for dq = |Delta| + 2 e (step 4;
    at t = 1, c1 = qb is qa + dq up to e and whole turns, which forward kinematics does not
    see). So the local radii from A = min(A(c0), A(c1)) and dq bound dist(p, axis_j) on Q
    (:class:`cspace_ompl.bounds.LocalRadii`, "Two centres"), and the ``link`` pair rule with
    them, B_p^loc, is linear in the offsets for fixed radii and valid on Q: the linear bound that
    :func:`cspace_ompl.bounds.certify_segment_pairs` needs.
    """
    local = bound.local if LOCAL_SEGMENT_MODE != "off" else None
    if local is None:
        return None
    n = bound.R.shape[1]
    qa, q_end = qa.reshape(-1, n), q_end.reshape(-1, n)
    if LOCAL_SEGMENT_MODE == "piece":
        return _PieceRadii(local, qa, q_end, cache)
    return _WholeSegmentRadii(local, qa, q_end, abs_dq.reshape(-1, n), slack.reshape(-1, n), cache)


class _PieceRadii:
    """Step 2b, mode ``"piece"``: the local bound of each piece from its own two ends.

    For a piece with evaluated ends c0, c1 and h = |Delta| + 2 e, the radii
    Rl = LocalRadii.radii(min(A(c0), A(c1)), h) and B_p^loc = the ``link`` rule with Rl for the
    offsets h (``LocalRadii.pair_bounds``): valid on the piece's Q by :func:`_local_retry`. One
    forward kinematics per configuration whose axis distances a retried piece needs, computed
    when first needed (a level's midpoints in one batch; the segments' ends through the cache)
    and kept for the pieces after it.
    """

    def __init__(self, local, qa: np.ndarray, q_end: np.ndarray,
                 cache: DistanceCache | None) -> None:
        self.local, self.cache = local, cache
        self.ends = _interleave(qa, q_end)  # configurations 0 .. 2 s - 1
        self.Qs: list[np.ndarray] = list(self.ends)  # evaluated configurations, by index
        self.rows: dict[int, int] = {}  # configuration index -> row of self.A
        self.A = np.empty((0, 0, 0))

    def add(self, Qm: np.ndarray) -> None:
        """Record a level's midpoints (k, n): they get the next indices (:class:`_Pieces`)."""
        self.Qs.extend(Qm)

    def bounds(self, pieces: _Pieces, which: np.ndarray, h: np.ndarray) -> np.ndarray:
        """B_p^loc (r, P) [m] of the pieces ``which`` (r,) of the level, offsets h (r, n)."""
        e0, e1 = pieces.i0[which].tolist(), pieces.i1[which].tolist()
        need = sorted(set(e0 + e1).difference(self.rows))
        if need:
            n_ends = self.ends.shape[0]
            ends = [k for k in need if k < n_ends]
            mids = [self.Qs[k] for k in need if k >= n_ends]
            parts = [_axis_distances_cached(self.local, self.ends[ends], self.cache)] if ends else []
            if mids:
                parts.append(self.local.axis_distances(np.stack(mids)))
            self.rows.update((k, self.A.shape[0] + r) for r, k in enumerate(need))
            self.A = np.concatenate(parts if not self.A.size else [self.A] + parts)
        A = np.minimum(self.A[[self.rows[k] for k in e0]], self.A[[self.rows[k] for k in e1]])
        return self.local.pair_bounds(A, h)


class _WholeSegmentRadii:
    """Step 2b, mode ``"whole"``: the local radii of a whole segment, reused by its pieces.

    Rw = LocalRadii.radii(min(A(qa), A(qb)), |dq| + 2 e) holds on the Q of the whole segment
    (:func:`_local_retry` with the single piece [0, 1]), which contains every piece's Q. The
    ``link`` rule with fixed radii is linear in the offsets, so a piece of width w gets
    B_p^loc(w |dq| + 2 e) = w B_p^loc(|dq|) + B_p^loc(2 e). Two forward kinematics per segment
    (its ends, through the cache), computed when a piece first needs them.
    """

    def __init__(self, local, qa: np.ndarray, q_end: np.ndarray, abs_dq: np.ndarray,
                 slack: np.ndarray, cache: DistanceCache | None) -> None:
        self.local, self.qa, self.q_end, self.cache = local, qa, q_end, cache
        self.abs_dq, self.slack = abs_dq, slack
        self.B: dict[int, np.ndarray] = {}  # segment -> (2, P): B^loc(|dq|) and B^loc(2 e)

    def add(self, Qm: np.ndarray) -> None:
        """Nothing to record: the bound only reads the segments' ends."""

    def bounds(self, pieces: _Pieces, which: np.ndarray, h: np.ndarray) -> np.ndarray:
        """B_p^loc (r, P) [m] of the pieces ``which`` (h unused: each piece's is its segment's
        bound scaled to the level's width)."""
        segs = pieces.seg[which]
        for k in set(segs.tolist()).difference(self.B):
            A_ends = _axis_distances_cached(self.local, np.stack([self.qa[k], self.q_end[k]]),
                                            self.cache)
            Rw = self.local.radii(np.minimum(A_ends[0], A_ends[1])[None],
                                  self.abs_dq[k] + self.slack[k])
            self.B[k] = self.local.pair_bounds_with(np.concatenate([Rw, Rw]),
                                                    np.stack([self.abs_dq[k], self.slack[k]]))
        B = np.stack([self.B[k] for k in segs.tolist()])
        return pieces.width * B[:, 0] + B[:, 1]


def _axis_distances_cached(local, Q: np.ndarray, cache: DistanceCache | None) -> np.ndarray:
    """Axis distances A (m, G, n) at configurations Q (``LocalRadii.axis_distances``), through
    the cache."""
    rows = [cache.get_aux(q) if cache is not None else None for q in Q]
    missing = [i for i, r in enumerate(rows) if r is None]
    if missing:
        A = local.axis_distances(Q[missing])
        for k, i in enumerate(missing):
            rows[i] = A[k]
            if cache is not None:
                cache.put_aux(Q[i], A[k])
    return np.stack(rows)  # type: ignore[arg-type]  # every row is set now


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
        assert fraction is not None  # exactly one of the two is given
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


__all__ = ["MIN_LENGTH_FLOOR", "DiscreteResult", "DistanceCache", "check_min_length", "SegmentReason",
           "SegmentResult", "certify_segment", "certify_segments", "check_ends",
           "discrete_segment_check", "discrete_steps", "ompl_max_extent", "ompl_metric",
           "rounding_slack", "segment_points"]
