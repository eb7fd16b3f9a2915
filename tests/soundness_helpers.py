"""Helpers shared by the soundness tests (pytest puts tests/ on sys.path)."""

from __future__ import annotations

import math

import numpy as np

from cspace_ompl.bounds import DisplacementBound
from cspace_ompl.distance import ExactDistance
from cspace_ompl.maps.cells import Certifier, Label
from cspace_ompl.scene import PLANAR_HALF_HEIGHT

FREE, OCC, UNK = int(Label.FREE), int(Label.OCCUPIED), int(Label.UNKNOWN)
#: Height [m] of a planar obstacle lifted as a 2-D scene file lifts it.
H = 2 * PLANAR_HALF_HEIGHT


def certifier(distance: ExactDistance, kind: str = "link") -> Certifier:
    """The certifier of ``distance`` with a bound of ``kind``."""
    return Certifier(distance, DisplacementBound.build(distance.robot, distance.pairs, kind))

def dense_min_distance(dist: ExactDistance, qa, qb, step: float = 1e-3) -> float:
    """Smallest exact distance along the segment qa -> qb (robot.difference), every ``step`` rad."""
    qa = np.asarray(qa, dtype=np.float64)
    dq = dist.robot.difference(qa, np.asarray(qb, dtype=np.float64))
    k = int(math.ceil(float(np.abs(dq).max()) / step)) + 1 if dq.size else 1
    T = np.linspace(0.0, 1.0, max(k, 2))
    return float(dist.distance_batch(qa + T[:, None] * dq).min())

def angle_gap(a, b) -> np.ndarray:
    """|a - b| on the circle [rad]."""
    d = np.abs(np.asarray(a) - np.asarray(b)) % (2 * math.pi)
    return np.minimum(d, 2 * math.pi - d)
