"""Red-team soundness tests of the OMPL adapters: validators certify the arc OMPL interpolates.

Each bug the red team found has a regression test (named after what was unsound); the other
tests are adversarial checks that found nothing, kept so that they keep finding nothing.
Shared fixtures (arm2, thick3, the Panda problem) live in conftest.py.
"""

from __future__ import annotations

import math

import numpy as np
from ompl import base as ob

from cspace_ompl.ompl.motion import CertifiedMotionValidator, MapWalkValidator
from cspace_ompl.ompl.spaces import make_converters, make_space
from cspace_ompl.ompl.validity import make_checker
from cspace_ompl.segment import certify_segment
from soundness_helpers import dense_min_distance


def test_antipodal_motion_is_certified_along_ompls_arc_only(arm2, arm2_maps):
    """The +pi arc from theta1 = -pi/2 to pi/2 sweeps link 1 through the block (OMPL's arc); the
    -pi arc is free. No check may certify the motion, in either direction."""
    robot, scene, dist, bound = arm2
    qa, qb = np.array([-math.pi / 2, 0.0]), np.array([math.pi / 2, 0.0])
    assert dense_min_distance(dist, qa, qb) < 0  # the motion as defined collides
    for a, b in ((qa, qb), (qb, qa)):
        assert not certify_segment(dist, bound, a, b).certified
        for m in arm2_maps:
            assert not m.segment_in_inner(a, b), type(m).__name__
    # The OMPL validator sees the same arc as OMPL's interpolation.
    space = make_space(robot)
    si = ob.SpaceInformation(space)
    grid = arm2_maps[0]
    checker = make_checker(si, "inner", cmap=grid)
    val = CertifiedMotionValidator(si, dist, bound, approx="inner", cmap=grid,
                                   state_valid=checker.valid_q)
    walk = MapWalkValidator(si, grid)
    _, write = make_converters(robot)
    s1, s2 = space.allocState(), space.allocState()
    write(qa.tolist(), s1)
    write(qb.tolist(), s2)
    assert not val.checkMotion(s1, s2) and not val.checkMotion(s2, s1)
    assert not walk.checkMotion(s1, s2) and not walk.checkMotion(s2, s1)
