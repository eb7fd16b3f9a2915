"""Collision filters for planning phases whose results are certified afterwards.

A lazy planner (motion ``"lazy"`` of :func:`cspace_ompl.planning.plan`) tests its states and
motions with a filter, then certifies the path it keeps (:mod:`cspace_ompl.segment`): a filter's
answer is never a certificate, so it may be wrong in either direction; a missed collision only
costs a repair of the path, a false one a detour. :func:`collision_filter` picks the cheapest
filter for a distance object:

* the three-way verdicts of the closed forms (:meth:`.PrimitiveBounds.verdicts`, compiled):
  COLLIDING and FREE are proofs, so where they decide the filter is exact; the configurations
  they leave UNKNOWN go to the exact backend's filter. A few microseconds per configuration
  against tens to hundreds for coal's broad phase (``scripts/bench_primitive.py``, ``motions``);
* otherwise the exact backend's ``collision_filter_batch`` (coal: its broad phase, which may miss
  contacts).
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable, Sequence

import numpy as np

from . import ExactDistance
from .lower import closed_forms
from .primitive import PrimitiveBounds, Verdict

#: A filter: configurations (m, n) and stop_at_first -> (m,) bool, True where it sees a collision.
Filter = Callable[..., np.ndarray]

#: Stored verdict values (plain ints: comparing with the enum's members costs microseconds).
_UNKNOWN, _COLLIDING = int(Verdict.UNKNOWN), int(Verdict.COLLIDING)

#: Rows of the first slice a ``stop_at_first`` call evaluates; each further slice is twice as
#: long (a motion's states come end first, then in bisection order: most colliding motions are
#: caught by the first few).
FIRST_SLICE = 4


class VerdictFilter:
    """The closed forms' verdicts, the exact backend's filter where they leave UNKNOWN.

    Args:
        distance: The exact distance object (the fallback).
        primitive: Its closed forms (every pair supported).
    """

    def __init__(self, distance: ExactDistance, primitive: PrimitiveBounds) -> None:
        self.distance = distance
        self.primitive = primitive
        self.fallbacks = 0

    def __call__(self, Q: np.ndarray, stop_at_first: bool = False) -> np.ndarray:
        """(m,) True where a collision is seen at configurations Q (m, n); non-finite rows count
        as collisions. ``stop_at_first``: rows are evaluated in slices (:data:`FIRST_SLICE`,
        doubling) and the call stops after the first slice with a collision (the verdicts
        after it are then False, as the exact filter's)."""
        Q = np.asarray(Q, dtype=np.float64).reshape(-1, self.distance.robot.n)
        m = Q.shape[0]
        if not stop_at_first or m <= FIRST_SLICE:
            return self._rows(Q)
        hit = np.zeros(m, dtype=bool)
        lo, size = 0, FIRST_SLICE
        while lo < m:
            part = hit[lo:lo + size]
            part[:] = self._rows(Q[lo:lo + size])
            if part.any():
                break
            lo, size = lo + size, 2 * size
        return hit

    def state_collides(self, q: Sequence[float] | np.ndarray) -> bool:
        """``self([q])[0]`` for one configuration (n,), without the batch's array work: the
        verdict of :meth:`.PrimitiveBounds.verdict_of`, the exact filter where it is UNKNOWN."""
        v = self.primitive.verdict_of(q)
        if v == _COLLIDING:
            return True
        if v != _UNKNOWN:
            return False
        self.fallbacks += 1
        Q = np.asarray(q, dtype=np.float64).reshape(1, self.distance.robot.n)
        return bool(self.distance.collision_filter_batch(Q)[0])

    def motion_collides(self, qa: np.ndarray, dq: np.ndarray, qb: np.ndarray,
                        t: np.ndarray) -> bool:
        """Whether a collision is seen at some state ``qa + t_j dq`` of a motion (the first,
        t = 1, is ``qb`` as given): the same answer as ``self(Q, stop_at_first=True).any()`` on
        those states (which is the OR over every state: the slices stop only at a collision),
        from one compiled call (:meth:`.PrimitiveBounds.motion_verdicts`) that stops at the
        first COLLIDING verdict; the exact filter then looks at the UNKNOWN states, if no
        verdict proved a collision. Arrays float64, (n,), (n,), (n,), (k,)."""
        got = self.primitive.motion_verdicts(qa, dq, qb, t)
        if got is None:
            Q = qa[None, :] + t[:, None] * dq[None, :]
            Q[0] = qb
            return bool(self(Q, stop_at_first=True).any())
        Q, verdict, c = got
        return self._motion_answer(Q, verdict, c, -1)

    def linear_motion_collides(self, ends: np.ndarray, step: float) -> tuple[bool, int]:
        """:meth:`motion_collides` for the lazy validator's states of the straight motion
        ends[0] -> ends[1] (no continuous joints; :meth:`.PrimitiveBounds.linear_motion_verdicts`
        generates them, k = max(1, ceil(|dq|_2 / step - 1e-12)) intervals, and tests them in one
        compiled call): (the same answer as :meth:`motion_collides` on those states, k)."""
        got = self.primitive.linear_motion_verdicts(ends, step)
        if got is None:  # the same states in another order: the same answer (an OR)
            qa, qb = ends[0], ends[1]
            k = max(1, math.ceil(math.sqrt(float((qb - qa) @ (qb - qa))) / step - 1e-12))
            t = np.arange(k, 0, -1, dtype=np.float64) / k
            return self.motion_collides(qa, qb - qa, qb, t), k
        Q, verdict, c, unknown = got
        return self._motion_answer(Q, verdict, c, unknown), Q.shape[0]

    def _motion_answer(self, Q: np.ndarray, verdict: np.ndarray, c: int, unknown: int) -> bool:
        """A motion's answer from the verdicts of its first c states (the last of them the first
        COLLIDING one, or c = k): a collision when proved, else the exact filter on the UNKNOWN
        states (``unknown`` of them; -1: not counted yet), in testing order, stopping at the
        first collision (enclosed bodies never prove one)."""
        if verdict[c - 1] == _COLLIDING:
            return True
        if unknown == 0:
            return False
        open_ = (verdict[:c] == _UNKNOWN).nonzero()[0]
        if open_.size == 0:
            return False
        self.fallbacks += open_.size
        return bool(self.distance.collision_filter_batch(Q[open_], stop_at_first=True).any())

    def _rows(self, Q: np.ndarray) -> np.ndarray:
        """Every row's answer: the verdicts, the exact filter on the UNKNOWN rows."""
        v = self.primitive.verdicts(Q)
        hit = v == _COLLIDING
        open_ = v == _UNKNOWN
        if open_.any():
            idx = np.flatnonzero(open_)
            self.fallbacks += idx.size
            hit[idx] = self.distance.collision_filter_batch(Q[idx])
        return hit


_FILTERS: weakref.WeakKeyDictionary[ExactDistance, Filter] = weakref.WeakKeyDictionary()


def collision_filter(distance: ExactDistance) -> Filter:
    """The planning filter of ``distance`` (module docstring): :class:`VerdictFilter` when the
    closed forms support every pair and evaluate compiled, else the backend's
    ``collision_filter_batch``; built once per distance object."""
    f = _FILTERS.get(distance)
    if f is None:
        primitive = closed_forms(distance)
        f = (VerdictFilter(distance, primitive) if primitive is not None and primitive.compiled
             else distance.collision_filter_batch)
        _FILTERS[distance] = f
    return f


__all__ = ["FIRST_SLICE", "Filter", "VerdictFilter", "collision_filter"]
