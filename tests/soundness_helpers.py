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


def dense_free(problem, path, step: float = 1e-3, backend: str | None = None) -> bool:
    """Independent check of a path: exact collision tests every ``step`` rad (max-abs joint
    motion) along every segment, with a distance object of its own."""
    robot = problem.robot
    dist = ExactDistance(robot, problem.scene, backend or problem.backend)
    for qa, qb in zip(path[:-1], path[1:]):
        dq = robot.difference(qa, qb)
        k = max(1, int(math.ceil(np.abs(dq).max() / step)))
        t = np.linspace(0.0, 1.0, k + 1)[:, None]
        if dist.in_collision_batch(qa[None, :] + t * dq[None, :]).any():
            return False
    return True


def angle_gap(a, b) -> np.ndarray:
    """|a - b| on the circle [rad]."""
    d = np.abs(np.asarray(a) - np.asarray(b)) % (2 * math.pi)
    return np.minimum(d, 2 * math.pi - d)


def ball_boundary_probes(cov, rng, per_ball: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Points at 1 - 1e-9 of each certified ball's radius (a :class:`SampleCovering`'s), along
    each axis and random directions, within the joint limits, and their balls' labels."""
    C, R, L, _ = cov.balls()
    robot = cov.robot
    W = cov.ball_weights()
    pts, lab = [], []
    for i in np.flatnonzero(L != UNK):
        w = W[i]
        for k in range(per_ball):
            if k < 2 * robot.n and k < per_ball // 2:
                v = np.zeros(robot.n)
                v[k % robot.n] = 1.0 if k < robot.n else -1.0
            else:
                v = rng.normal(size=robot.n)
            v = v / (np.abs(v) @ w) if cov.metric == "l1" else v / (w[0] * np.linalg.norm(v))
            x = C[i] + v * R[i] * (1 - 1e-9)
            if np.all(x >= robot.lower) and np.all(x <= robot.upper):
                pts.append(x)
                lab.append(L[i])
    return np.array(pts), np.array(lab)
