"""Red-team soundness tests of certified segments: the segment certified is the one OMPL follows,
ends are refused where the radii do not hold, thin obstacles are never crossed.

Each bug the red team found has a regression test (named after what was unsound); the other
tests are adversarial checks that found nothing, kept so that they keep finding nothing.
Shared fixtures (arm2, thick3, the Panda problem) live in conftest.py.
"""

from __future__ import annotations

import math

import numpy as np

from cspace_ompl.bounds import DisplacementBound
from cspace_ompl.distance import ExactDistance
from cspace_ompl.ompl.spaces import make_converters, make_space
from cspace_ompl.problem import load_problem
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import Obstacle, Scene
from cspace_ompl.segment import certify_segment
from soundness_helpers import angle_gap, dense_min_distance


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


def test_far_continuous_end_does_not_stand_in_for_the_segment_end():
    """BUG (fixed): certify_segment queried qb as given but certified qa + t * difference(qa, qb);
    for qb ~ 1e15 rad the wrapped difference ends 0.155 rad away from qb's true angle, inside
    the obstacle, while D(qb) was large: the segment was certified although its end collides.
    The floating-point slack now grows with |qb| too (proof step 4)."""
    from cspace_ompl.planning import verify

    p = load_problem("configs/problems/seed_2r.yaml")
    dist = ExactDistance(p.robot, p.scene, "planar")
    bound = DisplacementBound.build(p.robot, dist.pairs, "link")
    qa, qb = np.array([-1.0, 0.0]), np.array([1204030000000020.0, 0.0])
    assert dense_min_distance(dist, qa, qb) < 0  # the segment as certify_segment defines it
    assert dist.distance(qb) > 0.09  # its end "qb" as queried is far from the obstacle
    assert not certify_segment(dist, bound, qa, qb).certified
    assert not verify(p, np.stack([qa, qb]), distance=dist).certified


# ============================================================================ bug: prismatic travel
SLIDER_URDF = """<?xml version="1.0"?>
<robot name="slider">
  <link name="base"/>
  <link name="arm"><inertial><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="slider"><inertial><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0 0 0"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <joint name="spin" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="1" velocity="1"/></joint>
  <joint name="slide" type="prismatic"><parent link="arm"/><child link="slider"/>
    <axis xyz="1 0 0"/><limit lower="0.0" upper="0.5" effort="1" velocity="1"/></joint>
</robot>
"""


def test_prismatic_slider_beyond_its_limits_is_not_certified(tmp_path):
    """BUG (fixed): the radius of a revolute joint bounds a prismatic joint below it by its
    travel max(|lower|, |upper|), valid only within the limits; certify_segment (and verify) took
    any configuration, so a slider pulled out to 1.5 m (limit 0.5 m) swept through an obstacle
    1.5 m from the axis in a certified motion. Ends beyond the limits are now refused."""
    from cspace_ompl.planning import verify
    from cspace_ompl.segment import SegmentReason

    path = tmp_path / "slider.urdf"
    path.write_text(SLIDER_URDF)
    robot = load_robot(str(path))
    scene = Scene((Obstacle("ball", "sphere", (0.05,), (1.5 * math.cos(0.5), 1.5 * math.sin(0.5), 0.0)),))
    dist = ExactDistance(robot, scene, "coal")
    bound = DisplacementBound.build(robot, dist.pairs, "link")
    qa, qb = np.array([0.0, 1.5]), np.array([1.0, 1.5])
    assert dense_min_distance(dist, qa, qb) < 0
    res = certify_segment(dist, bound, qa, qb)
    assert not res.certified and res.reason == SegmentReason.LIMITS
    prob = type("P", (), {"robot": robot, "scene": scene})()
    assert not verify(prob, np.stack([qa, qb]), distance=dist).certified
    # Within the limits the bound holds (finite differences of the exact distance) and a free
    # swing is certified.
    assert certify_segment(dist, bound, np.array([0.0, 0.5]), np.array([1.0, 0.5])).certified
    rng = np.random.default_rng(8)
    A = rng.uniform(robot.lower, robot.upper, (500, 2))
    Bq = np.clip(A + rng.normal(size=(500, 2)) * 0.3, robot.lower, robot.upper)
    dD = np.abs(dist.distance_batch(Bq) - dist.distance_batch(A))
    assert np.all(dD <= bound.pair_bounds(np.abs(Bq - A))[:, 0] + 2 * dist.tolerance)


def test_certified_segments_past_a_4mm_plate_are_free(thick3):
    """Random certified segments of the thick arm near a 4 mm plate: each certified segment is
    collision-free at 1e-4 rad spacing (a discrete 1e-2 check would step over the plate) by
    another planar object, and by coal at every segment's closest configuration; a reported
    collision is one for coal."""
    robot, scene, planar, coal = thick3
    oracle = ExactDistance(robot, scene, "planar")
    bound = DisplacementBound.build(robot, planar.pairs, "link")
    rng = np.random.default_rng(3)
    starts = rng.uniform(robot.lower, robot.upper, (3000, robot.n))
    starts = starts[planar.distance_batch(starts) > 0.01][:150]
    n_cert = 0
    for qa in starts:
        qb = np.clip(qa + rng.normal(size=robot.n) * 0.6, robot.lower, robot.upper)
        res = certify_segment(planar, bound, qa, qb)
        if res.certified:
            n_cert += 1
            dq = robot.difference(qa, qb)
            Q = qa + np.linspace(0.0, 1.0, int(np.abs(dq).max() / 1e-4) + 2)[:, None] * dq
            d = oracle.distance_batch(Q)
            assert d.min() > 0 and coal.distance(Q[int(np.argmin(d))]) > 0, (qa.tolist(), qb.tolist())
        elif res.collision_at is not None:
            assert coal.in_collision(res.collision_at)
    assert n_cert > 30
