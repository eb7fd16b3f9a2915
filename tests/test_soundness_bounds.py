"""Red-team soundness tests of the displacement bounds: exact pair distances never move faster than
the bounds say.

Each bug the red team found has a regression test (named after what was unsound); the other
tests are adversarial checks that found nothing, kept so that they keep finding nothing.
Shared fixtures (arm2, thick3, the Panda problem) live in conftest.py.
"""

from __future__ import annotations


import numpy as np
import pytest

from cspace_ompl.bounds import DisplacementBound


@pytest.mark.parametrize("kind", ["link", "joint", "global"])
def test_displacement_bounds_hold_for_exact_pair_distances(thick3, kind):
    """|D_p(q') - D_p(q)| <= B_p(|q' - q|) + 2 tol for every pair (self pairs included), signed
    planar distances (exact depths too), random and single-joint moves of 1e-3 .. 0.5 of the
    range; the worst ratio is close to 1 (the link bound is nearly tight), never above."""
    robot, scene, planar, _ = thick3
    b = DisplacementBound.build(robot, planar.pairs, kind)
    rng = np.random.default_rng(1)
    m = 20000
    Q = rng.uniform(robot.lower, robot.upper, (m, robot.n))
    dq = rng.normal(size=(m, robot.n)) * 10 ** rng.uniform(-3, -0.3, (m, 1)) * (robot.upper - robot.lower)
    single = rng.random(m) < 0.3
    dq[single] *= np.eye(robot.n)[rng.integers(0, robot.n, single.sum())]
    Q2 = np.clip(Q + dq, robot.lower, robot.upper)
    D1, D2 = planar.pair_distances_batch(Q), planar.pair_distances_batch(Q2)
    B = b.pair_bounds(np.abs(Q2 - Q))
    excess = np.abs(D2 - D1) - B - 2 * planar.tolerance
    assert excess.max() <= 0.0, planar.pairs[int(np.argmax(excess.max(axis=0)))].name
    ratio = np.abs(D2 - D1)[B > 1e-9] / B[B > 1e-9]
    if kind == "link":
        assert ratio.max() > 0.9  # the test has teeth: near-tight moves were found
