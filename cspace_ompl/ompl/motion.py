"""OMPL motion validators: certified segments, map walks, and the discrete baseline.

* :class:`CertifiedMotionValidator`: a motion is valid iff :func:`cspace_ompl.segment.certify_segment`
  proves the whole straight segment collision-free (``inner`` and ``exact``; an uncertifiable
  segment is invalid). With a complete grid in ``inner`` mode the cheap map walk is tried first:
  a segment inside FREE cells is certified without a distance query. In ``outer`` mode it is the
  map walk ``segment_in_outer`` (nothing is certified there).
* :class:`MapWalkValidator`: valid iff the map's exact cell traversal says the segment lies in
  FREE cells (``inner``) or meets no OCCUPIED cell (``outer``). No distance queries at all.
* :class:`DiscreteMotionValidator`: OMPL's ``DiscreteMotionValidator`` rewritten in Python
  (the class is not bound in OMPL 2.0.1): the end state, then evenly spaced states in bisection
  order. No guarantee between the tested states.

OMPL 2.0.1's Python bindings only forward the two-argument ``checkMotion(s1, s2)``; planners that
call the three-argument form (KPIECE1, BKPIECE1, LBKPIECE1) get the two-argument answer with
``lastValid`` unfilled, which they then read: :mod:`cspace_ompl.planning` refuses those planners.
Every validator counts its own checks (``checks``, ``valid``) and distance queries (``queries``):
OMPL's ``getCheckedMotionCount()`` stays 0 for a Python validator.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from ompl import base as ob

from ..bounds import DisplacementBound
from ..distance import ExactDistance
from ..distance.filters import collision_filter
from ..errors import PlanningError
from ..maps.base import CertifiedMap
from ..robot import Robot
from ..segment import DistanceCache, SegmentResult, certify_segment, discrete_steps, ompl_max_extent
from .spaces import space_converters

Reader = Callable[[Any], list[float]]
Writer = Callable[[Sequence[float], Any], None]

#: Motion checks :func:`make_validator` builds (``"auto"``: :func:`resolve_motion`).
MOTIONS = ("auto", "certified", "lazy", "walk", "discrete")


def resolve_motion(motion: str | float, approx: str, cmap: CertifiedMap | None) -> str | float:
    """The motion check ``"auto"`` stands for.

    Outer mode: the map walk. With a map that answers its exact cell walk without distance
    queries (a complete uniform grid, or any complete map that does not refine): certified
    motions, whose walk pre-check makes most motions free. Otherwise (exact mode, lazy maps,
    no map): ``"lazy"``, a cheap collision filter while planning and certification of the path
    the planner returns (:class:`LazyMotionValidator`).
    """
    if motion != "auto":
        return motion
    if approx == "outer":
        return "walk"
    if cmap is not None and not cmap.refining and cmap.complete:
        return "certified"
    return "lazy"


class _Validator(ob.MotionValidator):
    """Shared plumbing: state conversion, counters, and a deadline.

    ``deadline`` (a ``time.monotonic()`` value, or None): past it every motion is answered
    invalid at once, without a check (sound: nothing is accepted unchecked). OMPL only checks its
    own time limit between iterations, so a validator that keeps certifying long motions past
    it would keep the planner running; ``plan`` sets the deadline to its time limit.
    """

    def __init__(self, si: ob.SpaceInformation, robot: Robot, read: Reader | None) -> None:
        super().__init__(si)
        self.robot = robot
        self._read = read if read is not None else space_converters(si.getStateSpace())[0]
        self.checks = 0
        self.valid = 0
        self.queries = 0
        self.deadline: float | None = None
        self.expired = 0

    def check_q(self, qa: Sequence[float], qb: Sequence[float]) -> bool:  # pragma: no cover
        raise NotImplementedError

    def checkMotion(self, s1, s2) -> bool:  # OMPL override
        if self.deadline is not None and time.monotonic() >= self.deadline:
            self.expired += 1
            return False
        ok = self.check_q(self._read(s1), self._read(s2))
        self.checks += 1
        if ok:
            self.valid += 1
        return ok


class CertifiedMotionValidator(_Validator):
    """Valid iff the straight segment is certified collision-free (inner / exact modes).

    Args:
        si: The OMPL space information (of :func:`cspace_ompl.ompl.spaces.make_space`).
        distance: The exact distance object.
        bound: The displacement bound for ``distance``'s pairs.
        approx: ``"inner"``, ``"exact"`` (certify) or ``"outer"`` (map walk ``segment_in_outer``).
        cmap: The certified map (required for ``outer``; in ``inner`` a complete grid's walk is
            tried before spending distance queries).
        min_length: Passed to :func:`certify_segment` [rad or m, max-abs joint norm].
        cache_size: Endpoint distances remembered between checks (tree planners extend from the
            same node many times); 0 disables the cache.
        state_valid: In ``inner`` mode, the state test of the end state (OMPL's convention: a
            motion is valid only if its end state is; s1 is assumed valid). Pass the inner
            checker's ``valid_q`` so that planners which never call ``isValid`` (RRT, RRT*) still
            keep every waypoint inside the inner approximation.
    """

    def __init__(self, si: ob.SpaceInformation, distance: ExactDistance,
                 bound: DisplacementBound, *, approx: str = "inner",
                 cmap: CertifiedMap | None = None, min_length: float = 1e-4,
                 cache_size: int = 4096,
                 state_valid: Callable[[Sequence[float]], bool] | None = None,
                 read: Reader | None = None) -> None:
        super().__init__(si, distance.robot, read)
        if approx not in ("inner", "outer", "exact"):
            raise PlanningError(f"unknown approximation {approx!r}; valid: inner, outer, exact")
        if approx == "outer" and cmap is None:
            raise PlanningError("outer-mode motion checks walk a map: pass cmap")
        self.distance = distance
        self.bound = bound
        self.approx = approx
        self.map = cmap
        self.min_length = float(min_length)
        self.cache = DistanceCache(cache_size) if cache_size > 0 else None
        self.walk_hits = 0
        self.state_valid = state_valid if approx == "inner" else None
        self.last: SegmentResult | None = None
        # A complete map that does not refine answers its exact cell walk without a distance
        # query: tried first, the certified check only where it fails.
        self._walk = None
        if approx == "inner" and cmap is not None and not cmap.refining and cmap.complete:
            self._walk = cmap.segment_in_inner

    def check_q(self, qa: Sequence[float], qb: Sequence[float]) -> bool:
        if self.approx == "outer":
            assert self.map is not None  # outer mode requires a map (checked in __init__)
            return bool(self.map.segment_in_outer(qa, qb))
        if self.state_valid is not None and not self.state_valid(qb):
            return False
        if self._walk is not None and self._walk(qa, qb):
            self.walk_hits += 1
            return True
        res = certify_segment(self.distance, self.bound, np.asarray(qa, dtype=np.float64),
                              np.asarray(qb, dtype=np.float64), min_length=self.min_length,
                              cache=self.cache)
        self.queries += res.queries
        self.last = res
        return res.certified


class MapWalkValidator(_Validator):
    """Valid iff the map's exact cell walk accepts the segment (no distance queries).

    Args:
        si: The OMPL space information.
        cmap: A map with ``segment_in_inner`` / ``segment_in_outer`` (uniform grids, trees).
        approx: ``"inner"`` (every point in FREE cells: certified) or ``"outer"`` (no point in an
            OCCUPIED cell).
    """

    def __init__(self, si: ob.SpaceInformation, cmap: CertifiedMap, *, approx: str = "inner",
                 read: Reader | None = None) -> None:
        super().__init__(si, cmap.robot, read)
        if approx not in ("inner", "outer"):
            raise PlanningError(f"a map walk is for approx inner or outer, not {approx!r}")
        self.map = cmap
        self.approx = approx
        self._walk = cmap.segment_in_inner if approx == "inner" else cmap.segment_in_outer

    def check_q(self, qa: Sequence[float], qb: Sequence[float]) -> bool:
        return bool(self._walk(qa, qb))


class DiscreteMotionValidator(_Validator):
    """OMPL's discrete motion check: test states at a fixed spacing (no guarantee in between).

    As in OMPL's C++ ``DiscreteMotionValidator::checkMotion(s1, s2)``: s1 is assumed valid, s2 is
    tested first, then the k - 1 interior states j / k (j = 1..k-1) in bisection order.

    Args:
        si: The OMPL space information.
        robot: The robot (for the metric and the short way round on continuous joints).
        resolution: Spacing [rad] of max-abs joint motion between tested states, or None.
        fraction: OMPL's rule when ``resolution`` is None: spacing = fraction * the space's maximum
            extent in its own metric (OMPL's default 0.01).
        state_valid: Test of one configuration (a list [rad or m]) -> bool; default: OMPL's
            ``si.isValid`` on an interpolated OMPL state (whatever checker is installed).
    """

    def __init__(self, si: ob.SpaceInformation, robot: Robot, *,
                 resolution: float | None = None, fraction: float | None = 0.01,
                 state_valid: Callable[[Sequence[float]], bool] | None = None,
                 read: Reader | None = None, write: Writer | None = None) -> None:
        super().__init__(si, robot, read)
        if resolution is None and fraction is None:
            raise PlanningError("give a resolution [rad] or a fraction of the space's extent")
        self.resolution = resolution
        self.fraction = None if resolution is not None else fraction
        if state_valid is None:
            space = si.getStateSpace()
            tmp = space.allocState()
            write = write if write is not None else space_converters(space)[1]

            def via_ompl(q: Sequence[float]) -> bool:
                write(q, tmp)
                space.enforceBounds(tmp)
                return bool(si.isValid(tmp))

            self._tmp = tmp  # keep the scratch state alive with the validator
            state_valid = via_ompl
        self.state_valid = state_valid

    def check_q(self, qa: Sequence[float], qb: Sequence[float]) -> bool:
        qa_arr = np.asarray(qa, dtype=np.float64)
        offsets, _ = discrete_steps(self.robot, qa_arr, np.asarray(qb, dtype=np.float64),
                                    self.resolution, self.fraction)
        k = offsets.shape[0]
        test = self.state_valid
        self.queries += 1
        if not test(list(qb)):
            return False
        for j in bisection_order(k):
            self.queries += 1
            if not test((qa_arr + offsets[j - 1]).tolist()):
                return False
        return True


class LazyMotionValidator(_Validator):
    """A cheap collision filter for planning whose returned path is certified afterwards.

    Motion ``"lazy"`` of :func:`cspace_ompl.planning.plan`: the planner's motions are checked
    for collision only, at discrete states (OMPL's rule: ``fraction`` of the space's maximum
    extent between states, the end state first, then the others in bisection order, as OMPL's
    ``DiscreteMotionValidator`` orders them), all in one batched collision query that stops at
    the first colliding state. Nothing is certified here: a motion accepted by this filter may
    still graze an obstacle between its states. ``plan`` certifies every segment of the path the
    planner returns (:func:`cspace_ompl.segment.certify_segments`) and repairs the segments that
    fail, so what it returns is certified all the same; only the work moves from the hundreds of
    motions a planner tries to the few it keeps.

    Args:
        si: The OMPL space information.
        distance: The exact distance object (its planning filter,
            :func:`cspace_ompl.distance.filters.collision_filter`).
        fraction: Spacing of the tested states, a fraction of the space's maximum extent in its
            own metric (OMPL's default 0.01).
    """

    def __init__(self, si: ob.SpaceInformation, distance: ExactDistance, *,
                 fraction: float = 0.01, read: Reader | None = None) -> None:
        super().__init__(si, distance.robot, read)
        self.distance = distance
        self._collides = collision_filter(distance)
        #: The filter's one-call motion test where it has one (VerdictFilter.motion_collides).
        self._motion = getattr(self._collides, "motion_collides", None)
        self._extent = ompl_max_extent(self.robot)
        self.fraction = fraction
        self._wraps = bool(self.robot.wraps.any())
        #: ... and, without continuous joints, the one that also generates the states.
        self._linear = None if self._wraps else getattr(self._collides, "linear_motion_collides",
                                                        None)

    @property
    def fraction(self) -> float:
        """Spacing of the tested states, a fraction of the space's maximum extent."""
        return self._fraction

    @fraction.setter
    def fraction(self, value: float) -> None:
        if not value > 0:
            raise PlanningError(f"the filter's spacing must be positive, got {value!r}")
        self._fraction = float(value)
        self._step = self._fraction * self._extent

    def _order(self, k: int) -> np.ndarray:
        """Parameters of the k states tested on a motion cut into k intervals: 1, then j / k in
        bisection order."""
        t = _ORDERS.get(k)
        if t is None:
            if len(_ORDERS) >= 4096:
                _ORDERS.clear()
            t = _ORDERS[k] = np.array([k] + bisection_order(k), dtype=np.float64) / k
        return t

    def check_q(self, qa: Sequence[float], qb: Sequence[float]) -> bool:
        if self._linear is not None:  # no continuous joint: states generated in the kernel
            collides, k = self._linear(np.array((qa, qb), dtype=np.float64), self._step)
            self.queries += k
            return not collides
        qa_arr = np.asarray(qa, dtype=np.float64)
        qb_arr = np.asarray(qb, dtype=np.float64)
        dq = self.robot.difference(qa_arr, qb_arr) if self._wraps else qb_arr - qa_arr
        length = float(np.abs(dq).sum()) if self._wraps else math.sqrt(float(dq @ dq))
        k = max(1, math.ceil(length / self._step - 1e-12))  # ompl_metric / step
        t = self._order(k)
        self.queries += k
        if self._motion is not None:
            return not self._motion(qa_arr, dq, qb_arr, t)
        Q = qa_arr[None, :] + t[:, None] * dq[None, :]
        Q[0] = qb_arr  # the end state as given
        return not bool(self._collides(Q, stop_at_first=True).any())


#: The tested parameters of a motion cut into k intervals (:meth:`LazyMotionValidator._order`),
#: shared by every validator (never written: the compiled filter reads them).
_ORDERS: dict[int, np.ndarray] = {}


def make_validator(si: ob.SpaceInformation, approx: str, motion: str | float,
                   read: Reader, write: Writer, *, distance: ExactDistance,
                   bound: DisplacementBound, cmap: CertifiedMap | None = None,
                   state_valid: Callable[[Sequence[float]], bool] | None = None,
                   min_length: float = 1e-4) -> _Validator:
    """The motion validator of one approximation and motion check.

    Args:
        si: The OMPL space information.
        approx: ``"inner"``, ``"outer"`` or ``"exact"``.
        motion: ``"auto"`` (:func:`resolve_motion`), ``"certified"`` (inner / exact:
            :class:`CertifiedMotionValidator`; outer: the map walk), ``"lazy"``
            (:class:`LazyMotionValidator`), ``"walk"`` (:class:`MapWalkValidator`),
            ``"discrete"`` (OMPL's baseline, 1% of the space's extent) or a number: discrete
            checks every that many rad.
        read, write: State <-> configuration list for the space in use.
        distance, bound: The exact distance object and the displacement bound of its pairs.
        cmap: The certified map (required for ``outer`` and ``walk``).
        state_valid: The state test of end states (the checker's ``valid_q``).
        min_length: Shortest piece a certified check still bisects [rad].

    Raises:
        PlanningError: Unknown motion check, or a walk without a map.
    """
    motion = resolve_motion(motion, approx, cmap)
    walk = motion == "walk" or (approx == "outer" and motion in ("certified", "lazy"))
    if walk:
        if cmap is None:
            raise PlanningError("a map walk needs a map (not available in exact mode)")
        return MapWalkValidator(si, cmap, approx="outer" if approx == "outer" else "inner",
                                read=read)
    if motion == "certified":
        return CertifiedMotionValidator(si, distance, bound, approx=approx, cmap=cmap,
                                        min_length=min_length, state_valid=state_valid, read=read)
    if motion == "lazy":
        return LazyMotionValidator(si, distance, read=read)
    if motion == "discrete" or (isinstance(motion, (int, float)) and not isinstance(motion, bool)):
        res = None if motion == "discrete" else float(motion)
        if res is not None and not res > 0:
            raise PlanningError(f"a discrete motion resolution must be positive, got {motion!r}")
        return DiscreteMotionValidator(si, distance.robot, resolution=res,
                                       fraction=0.01 if res is None else None,
                                       state_valid=state_valid, read=read, write=write)
    raise PlanningError(f"unknown motion check {motion!r}; valid: {', '.join(MOTIONS)} or a "
                        "resolution [rad]")


def bisection_order(k: int) -> list[int]:
    """Interior indices 1..k-1 in OMPL's order: middle first, then the middles of both halves."""
    out: list[int] = []
    if k < 2:
        return out
    queue = [(1, k - 1)]
    head = 0
    while head < len(queue):
        lo, hi = queue[head]
        head += 1
        mid = (lo + hi) // 2
        out.append(mid)
        if lo < mid:
            queue.append((lo, mid - 1))
        if hi > mid:
            queue.append((mid + 1, hi))
    return out


__all__ = ["CertifiedMotionValidator", "DiscreteMotionValidator", "MOTIONS", "MapWalkValidator",
           "bisection_order", "make_validator"]
