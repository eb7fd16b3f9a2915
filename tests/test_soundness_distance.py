"""Red-team soundness tests of the distance layer: the backends' tolerances cover what they accept.

Each bug the red team found has a regression test (named after what was unsound); the other
tests are adversarial checks that found nothing, kept so that they keep finding nothing.
Shared fixtures (arm2, thick3, the Panda problem) live in conftest.py.
"""

from __future__ import annotations

import math

import numpy as np

from cspace_ompl.distance import ExactDistance
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import Obstacle, Scene
from scene_helpers import planar_box


# ============================================================================ bug: planar tilt
def test_planar_tolerance_covers_accepted_out_of_plane_tilts():
    """BUG (fixed): the planar backend accepts boxes tilted out of the plane by |quat x|,
    |quat y| <= 1e-9 and computes the untilted box; for a tall box whose centre is off the plane
    that is 1e-8 - 2e-8 m off coal's (correct) distances, 20x the 1e-9 m tolerance that FREE
    certificates subtract. The tolerance now includes the model error (planar_model_error)."""
    robot = load_robot("configs/robots/planar_3r.yaml")
    th = 2e-9
    rng = np.random.default_rng(6)
    Q = rng.uniform(robot.lower, robot.upper, (4000, robot.n))
    for zc in (0.0, 5.0, 9.9):
        o = Obstacle("wall", "box", (0.2, 2.0, 20.0), (1.2, 0.0, zc),
                     (math.sin(th / 2), 0.0, 0.0, math.cos(th / 2)))
        scene = Scene((o,), planar=True)
        pl, co = ExactDistance(robot, scene, "planar"), ExactDistance(robot, scene, "coal")
        Dp, Dc = pl.pair_distances_batch(Q), co.pair_distances_batch(Q)
        sep = (Dp > 0) & (Dc > 0)
        assert np.max(np.abs(Dp - Dc)[sep]) <= pl.tolerance, (zc, pl.tolerance)
    flat = Scene((planar_box("b", 0.9, 1.2, 0.3, 0.7),), planar=True)
    flat_tol = ExactDistance(robot, flat, "planar").tolerance  # flat scenes: no model error
    assert 1e-9 < flat_tol < 1e-9 + 2.0 ** -40 * 100
