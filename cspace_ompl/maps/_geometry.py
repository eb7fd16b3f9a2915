"""Helpers shared by the map kinds: angles, segments cut at +-pi, clipping to the planning box.

Private to :mod:`cspace_ompl.maps`. A segment ``qa -> qb`` of planning configurations goes the short
way round on continuous joints (``robot.difference``, OMPL's SO2 interpolation); the maps store
continuous coordinates in [-pi, pi), so a walk over a map's cells follows the segment in pieces
that stay inside that range (:func:`segment_pieces`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

#: One turn [rad].
TWO_PI = 2.0 * math.pi

#: Segment parameters within this of a piece's ends count as the ends when clipping a segment to
#: the box: a segment between two in-box configurations is inside the (convex) box, and only
#: rounding of (limit - a) / d can put its computed clip a few ulps inside.
CLIP_SLACK = 1e-12


def wrap_angle(x: float) -> float:
    """x [rad] wrapped into [-pi, pi) (Python floats; same formula as ``Robot.wrap``)."""
    return (x + math.pi) % TWO_PI - math.pi


def segment_pieces(robot, qa: Sequence[float] | np.ndarray, qb: Sequence[float] | np.ndarray
                   ) -> list[tuple[np.ndarray, np.ndarray, float, float]]:
    """The segment qa -> qb (short way round on continuous joints) cut where it crosses +-pi.

    Returns pieces ``(a, d, t0, t1)``: for t in [t0, t1] the configurations ``a + t d`` are the
    segment's points with every continuous coordinate inside [-pi, pi] (``d`` is the same
    ``robot.difference(qa, qb)`` for all pieces, ``a`` is ``wrap(qa)`` shifted by multiples of
    2 pi on the joints already crossed). Zero-length pieces are dropped; the pieces cover [0, 1].
    """
    a = robot.wrap(np.asarray(qa, dtype=np.float64).reshape(-1))
    d = robot.difference(a, np.asarray(qb, dtype=np.float64).reshape(-1))
    events: list[tuple[float, int, float]] = []
    for j in np.flatnonzero(robot.wraps):
        dj, aj = float(d[j]), float(a[j])
        if dj > 0.0:
            t = (math.pi - aj) / dj
            if t < 1.0:
                events.append((t, int(j), -TWO_PI))
        elif dj < 0.0:
            t = (-math.pi - aj) / dj
            if t < 1.0:
                events.append((t, int(j), TWO_PI))
    events.sort()
    pieces = []
    shift = np.zeros_like(a)
    t_prev = 0.0
    for t, k, s in events:
        if t > t_prev:
            pieces.append((a + shift, d, t_prev, t))
        shift[k] += s
        t_prev = max(t_prev, t)
    if 1.0 > t_prev or not pieces:
        pieces.append((a + shift, d, t_prev, 1.0))
    return pieces


def clip_to_box(a: np.ndarray, d: np.ndarray, t0: float, t1: float, lower: np.ndarray,
                upper: np.ndarray, skip: np.ndarray) -> tuple[float, float]:
    """Sub-interval of [t0, t1] where ``a + t d`` lies in the box on the joints not in ``skip``.

    Returns (lo, hi) with lo > hi when the piece misses the box.
    """
    lo, hi = t0, t1
    for j in range(a.shape[0]):
        if skip[j]:
            continue
        aj, dj = float(a[j]), float(d[j])
        if dj == 0.0:
            if aj < lower[j] or aj > upper[j]:
                return 1.0, 0.0
            continue
        ta, tb = (lower[j] - aj) / dj, (upper[j] - aj) / dj
        if ta > tb:
            ta, tb = tb, ta
        lo, hi = max(lo, ta), min(hi, tb)
    return lo, hi
