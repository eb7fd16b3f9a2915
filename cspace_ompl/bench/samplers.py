"""Random inputs shared by the benchmark scripts (one seed gives every script the same inputs)."""

from __future__ import annotations

import numpy as np

from ..distance import ExactDistance

__all__ = ["random_free_segments"]


def random_free_segments(dist: ExactDistance, count: int, seed: int = 1,
                         reach: float = 1.0) -> list[tuple[np.ndarray, np.ndarray]]:
    """``count`` random segments with collision-free ends: qa uniform in the joint box, qb within
    ``reach`` [rad] of it per joint (clipped to the limits).

    Args:
        dist: The exact distance of the robot and scene; its ``in_collision`` decides the ends.
        count: Segments to return.
        seed: Seed of the generator (``numpy.random.default_rng``).
        reach: Largest offset of qb from qa per joint [rad or m].
    """
    robot = dist.robot
    rng = np.random.default_rng(seed)
    segs: list[tuple[np.ndarray, np.ndarray]] = []
    while len(segs) < count:
        qa = rng.uniform(robot.lower, robot.upper)
        if dist.in_collision(qa):
            continue
        qb = np.clip(qa + rng.uniform(-reach, reach, robot.n), robot.lower, robot.upper)
        if dist.in_collision(qb):
            continue
        segs.append((qa, qb))
    return segs
