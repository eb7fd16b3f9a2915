"""Red-team soundness tests: adversarial inputs against every certified answer.

Each bug found by the red team has a regression test here (named after what was unsound); the
other tests are the strongest adversarial checks that found nothing, kept so that they keep
finding nothing: lookups on cell faces and corners computed in several ways and 1 ulp either
side, the OMPL fast paths against ``UniformGrid.labels``, segment walks against dense exact
checks, the maps' certified regions probed at their boundaries.

Oracles: the exact planar backend for planar robots (every distance exact up to ~1e-15 m), coal
(and python-fcl) for the Panda. Everything is seeded; the file runs in well under 40 s.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from ompl import base as ob

from cspace_ompl.bounds import DisplacementBound
from cspace_ompl.distance import ExactDistance
from cspace_ompl.maps.cells import Certifier, Label
from cspace_ompl.maps.covering import SampleCovering
from cspace_ompl.maps.grid import UniformGrid
from cspace_ompl.maps.tree import CellTree
from cspace_ompl.ompl.motion import CertifiedMotionValidator, MapWalkValidator
from cspace_ompl.ompl.spaces import make_converters, make_space
from cspace_ompl.ompl.validity import grid_lookup, make_checker
from cspace_ompl.problem import load_problem
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import PLANAR_HALF_HEIGHT, Obstacle, Scene
from cspace_ompl.segment import certify_segment

FREE, OCC, UNK = int(Label.FREE), int(Label.OCCUPIED), int(Label.UNKNOWN)
H = 2 * PLANAR_HALF_HEIGHT


def planar_box(name: str, x0: float, x1: float, y0: float, y1: float) -> Obstacle:
    return Obstacle(name, "box", (x1 - x0, y1 - y0, H), ((x0 + x1) / 2, (y0 + y1) / 2, 0.0))


def certifier(distance: ExactDistance, kind: str = "link") -> Certifier:
    return Certifier(distance, DisplacementBound.build(distance.robot, distance.pairs, kind))


@pytest.fixture(scope="module")
def arm2():
    """The 2R torus with a block on the +x axis: link 1 at theta1 = 0 collides, at pi does not."""
    robot = load_robot("configs/robots/planar_2r.yaml")
    scene = Scene((planar_box("block", 0.4, 0.6, -0.05, 0.05),), planar=True)
    dist = ExactDistance(robot, scene, "planar")
    return robot, scene, dist, DisplacementBound.build(robot, dist.pairs, "link")


@pytest.fixture(scope="module")
def arm2_maps(arm2):
    robot, scene, dist, _ = arm2
    cert = certifier(dist)
    grid = UniformGrid.build(cert, 64)
    tree = CellTree.start(cert, r_min=0.02).build()
    cov = SampleCovering.start(cert, samples=1500, seed=1).build()
    return grid, tree, cov


@pytest.fixture(scope="module")
def seed_grid():
    p = load_problem("configs/problems/seed_2r.yaml")
    dist = ExactDistance(p.robot, p.scene, "planar")
    return p, dist, UniformGrid.build(certifier(dist), 257)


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


# ============================================================================ bug: antipodal arcs
def test_segment_direction_is_ompls_so2_interpolation(arm2):
    """BUG (fixed): robot.difference sent an antipodal pair (+pi exactly, e.g. -pi/2 -> pi/2) the
    -pi way while OMPL's SO2 interpolation goes the +pi way, so the certified motion and the motion
    OMPL (and a user interpolating the returned path) follows were different arcs."""
    robot = arm2[0]
    space = make_space(robot)
    read, write = make_converters(robot)
    s1, s2, s = space.allocState(), space.allocState(), space.allocState()
    rng = np.random.default_rng(11)
    pairs = []
    for _ in range(300):
        a = rng.uniform(-math.pi, math.pi, 2)
        kind = rng.integers(4)
        if kind == 0:
            b = rng.uniform(-math.pi, math.pi, 2)
        else:  # exactly or nearly antipodal, both ways, and the +-pi seam
            b = np.where(a < 0, a + math.pi, a - math.pi)
            if kind == 2:
                b = np.nextafter(b, rng.choice([-np.inf, np.inf], 2))
            if kind == 3:
                a, b = b, a
        pairs.append((a, b))
    pairs += [(np.array([-math.pi / 2, 0.0]), np.array([math.pi / 2, 0.0])),
              (np.array([math.pi, -math.pi]), np.array([0.0, 0.0])),
              (np.array([-math.pi, 0.0]), np.array([math.pi, 0.0]))]
    for a, b in pairs:
        write(a.tolist(), s1)
        write(b.tolist(), s2)
        dq = robot.difference(a, b)
        for t in (0.25, 0.5, 0.75):
            space.interpolate(s1, s2, t, s)
            assert np.all(angle_gap(read(s), a + t * dq) < 1e-12), (a, b, t, read(s), a + t * dq)
        # The reversed motion is the same arc.
        assert np.all(angle_gap(b + robot.difference(b, a) * 0.3, a + dq * 0.7) < 1e-12)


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
