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
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from ompl import base as ob

from cspace_ompl.bounds import DisplacementBound
from cspace_ompl.distance import ExactDistance
from cspace_ompl.maps.cells import Certifier, Label
from cspace_ompl.maps.covering import SampleCovering
from cspace_ompl.maps.grid import UniformGrid
from cspace_ompl.maps.selection import MapOptions
from cspace_ompl.maps.tree import CellTree
from cspace_ompl.ompl.motion import CertifiedMotionValidator, MapWalkValidator
from cspace_ompl.ompl.spaces import make_converters, make_space
from cspace_ompl.ompl.validity import make_checker
from cspace_ompl.problem import load_problem
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import PLANAR_HALF_HEIGHT, Obstacle, Scene
from cspace_ompl.segment import certify_segment
from scene_helpers import planar_box

FREE, OCC, UNK = int(Label.FREE), int(Label.OCCUPIED), int(Label.UNKNOWN)
H = 2 * PLANAR_HALF_HEIGHT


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


# ============================================================================ bug: float32 input
def test_float32_configurations_are_looked_up_at_their_value(seed_grid):
    """BUG (fixed): UniformGrid.label_of / is_free_inner and the checkers' grid lookup did their index
    arithmetic in the input's type; with a numpy float32 configuration that is float32 (NumPy 2
    keeps float32 - python float in float32), up to ~1e-5 cells off: a point just beyond a FREE
    cell's certified (inflated) box came back FREE."""
    p, dist, grid = seed_grid
    lab = grid.labels_array()
    lookup = grid.point_lookup(refine=False)
    space = make_space(p.robot)
    checker = make_checker(ob.SpaceInformation(space), "inner", cmap=grid)
    faces = np.argwhere((lab[:-1, :] == FREE) & (lab[1:, :] != FREE))
    offsets = np.linspace(0.0, 4e-6, 41)
    Q = np.array([[grid.lower[0] + (i + 1) * grid.h[0] + o, grid.lower[1] + (k + 0.5) * grid.h[1]]
                  for i, k in faces for o in offsets])
    Q32 = Q.astype(np.float32)
    truth = grid.labels(Q32.astype(np.float64))
    fast = np.array([grid.label_of(q) for q in Q32])
    assert np.array_equal(fast, truth)
    assert not np.any((np.array([lookup(q) for q in Q32]) == FREE) & (truth != FREE))
    assert not np.any(np.array([grid.is_free_inner(q) or checker.valid_q(q) for q in Q32])
                      & (truth != FREE))
    # Other dtypes and layouts: integer arrays, Python ints, non-contiguous views, float16.
    rng = np.random.default_rng(2)
    P = rng.uniform(-4, 4, (400, 4))[:, ::2]  # non-contiguous
    assert np.array_equal(grid.labels(P), grid.labels(np.ascontiguousarray(P)))
    assert np.array_equal([grid.label_of(q) for q in P], grid.labels(P))
    Pi = rng.integers(-3, 4, (200, 2))
    assert np.array_equal(grid.labels(Pi), grid.labels(Pi.astype(np.float64)))
    assert np.array_equal([grid.label_of(q) for q in Pi], grid.labels(Pi.astype(np.float64)))
    assert np.array_equal([grid.label_of(q.tolist()) for q in Pi], grid.labels(Pi.astype(np.float64)))
    P16 = rng.uniform(-3, 3, (200, 2)).astype(np.float16)
    assert np.array_equal([grid.label_of(q) for q in P16], grid.labels(P16.astype(np.float64)))


# ============================================================================ bug: NaN, inf, huge
BAD_VALUES = (math.nan, math.inf, -math.inf, 1e300, -1e15)


@pytest.fixture(scope="module")
def three_link_maps():
    p = load_problem("configs/problems/three_link.yaml")
    dist = ExactDistance(p.robot, p.scene, "planar")
    cert = certifier(dist)
    return p, dist, (UniformGrid.build(cert, 12), CellTree.start(cert, r_min=0.2).build(),
                     SampleCovering.start(cert, samples=800).build())


def _assert_never_free(p, dist, maps):
    """Every entry point refuses configurations with a NaN, infinite or absurd coordinate."""
    robot = p.robot
    bound = DisplacementBound.build(robot, dist.pairs, "link")
    start = np.asarray(p.start, dtype=np.float64)
    space = make_space(robot)
    si = ob.SpaceInformation(space)
    for bad in BAD_VALUES:
        for j in range(robot.n):
            q = start.copy()
            q[j] = bad
            if not math.isfinite(bad):  # (a finite angle is a configuration, whatever its size)
                assert dist.in_collision(q) and bool(dist.in_collision_batch(q[None])[0]), (bad, j)
                assert not make_checker(si, "exact", distance=dist).valid_q(q.tolist())
            res = certify_segment(dist, bound, start, q)  # also: terminates (was an endless loop)
            assert not res.certified and not certify_segment(dist, bound, q, start).certified
            for m in maps:
                name = type(m).__name__
                assert m.label(q) != Label.FREE and not m.is_free_inner(q), (name, bad, j)
                assert m.labels(np.stack([q, start]))[0] != FREE, (name, bad, j)
                if hasattr(m, "query_or_add"):
                    assert m.query_or_add(q) != Label.FREE, (name, bad, j)
                for a, b in ((start, q), (q, start), (q, q)):
                    assert not m.segment_in_inner(a, b), (name, bad, j, a, b)
                assert not make_checker(si, "inner", cmap=m).valid_q(q.tolist()), (name, bad, j)
                if isinstance(m, UniformGrid):
                    assert m.label_of(q) != FREE and m.point_lookup(refine=False)(q) != FREE, (bad, j)


def test_nonfinite_and_huge_inputs_are_never_free_on_the_torus(arm2, arm2_maps):
    """BUG (fixed): on continuous joints, grid.segment_in_inner(start, [nan, ...]) and every
    tree walk with a NaN/inf end returned True; 1e300 rad was looked up wherever its
    floating-point wrap landed (FREE); certify_segment bisected a NaN/inf segment for ever;
    in_collision(NaN) was False (NaN <= 0 is False); the covering's lookup raised on NaN."""
    robot, scene, dist, _ = arm2
    p = type("P", (), {"robot": robot, "scene": scene, "start": [2.0, 0.3]})()
    _assert_never_free(p, dist, arm2_maps)


def test_nonfinite_inputs_are_never_free_with_bounded_joints(three_link_maps):
    p, dist, maps = three_link_maps
    _assert_never_free(p, dist, maps)


def test_huge_continuous_values_are_not_looked_up_at_a_wrong_angle(arm2, arm2_maps):
    """BUG (fixed): wrapping x into [-pi, pi) reduces modulo fl(2 pi); at |x| ~ 1e15 rad the
    result is ~0.04 rad off the angle forward kinematics evaluates, so colliding configurations
    were reported FREE by grid, tree and covering (hundreds in 20000 samples)."""
    robot, scene, dist, _ = arm2
    rng = np.random.default_rng(4)
    Q = np.stack([rng.uniform(1e14, 1e16, 4000), rng.uniform(-math.pi, math.pi, 4000)], axis=1)
    colliding = Q[dist.distance_batch(Q) <= 0]
    assert colliding.shape[0] > 100
    for m in arm2_maps:
        assert not np.any(m.labels(colliding) == FREE), type(m).__name__
        assert not any(m.is_free_inner(q) for q in colliding[:300]), type(m).__name__
    # Up to robot.WRAP_LIMIT, the wrapped value is the angle (checked against cos/sin).
    from cspace_ompl.robot import WRAP_LIMIT
    X = np.linspace(-WRAP_LIMIT, WRAP_LIMIT, 10001)
    W = robot.wrap(np.stack([X, X], axis=1))[:, 0]
    assert np.max(angle_gap(W, np.arctan2(np.sin(X), np.cos(X)))) < 1e-13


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


# ============================================================================ map files
def test_map_files_refuse_other_robots_selections_and_fixed_values(tmp_path):
    """Adversarial: every change that alters a certificate is refused at load (limits,
    thickness, self-collision, joint order, fixed joint values, scene, obstacle order)."""
    from cspace_ompl.errors import MapMismatch
    from cspace_ompl.maps.io import load_map, provenance_for, save_map

    base = "type: planar_arm\nlinks: [0.8, 0.6, 0.4]\nradius: 0.02\n"
    variants = {"base": base, "limits": base + "limits: [[-3, 3], [-3, 3], [-3, 3.1]]\n",
                "thick": base.replace("0.02", "0.03"), "self": base + "self_collision: true\n"}
    robots = {}
    for k, text in variants.items():
        (tmp_path / f"{k}.yaml").write_text(text)
        robots[k] = load_robot(str(tmp_path / f"{k}.yaml"))
    scene = Scene((planar_box("a", 0.9, 1.2, 0.3, 0.7), planar_box("b", -0.3, 0.1, 0.9, 1.3)), planar=True)
    dist = ExactDistance(robots["base"], scene, "planar")
    for kind, m in (("grid", UniformGrid.build(certifier(dist), 6)),
                    ("tree", CellTree.start(certifier(dist), r_min=0.5).build()),
                    ("samples", SampleCovering.start(certifier(dist), samples=64).build())):
        path = save_map(m, tmp_path / f"{kind}.npz",
                        provenance_for(robots["base"], scene, kind, {}, "link", "planar"))
        load_map(path, robot=robots["base"], scene=scene)  # the right robot loads
        for k in ("limits", "thick", "self"):
            with pytest.raises(MapMismatch):
                load_map(path, robot=robots[k], scene=scene)
        with pytest.raises(MapMismatch):
            load_map(path, robot=robots["base"], scene=Scene(scene.obstacles[::-1], planar=True))
        with pytest.raises(MapMismatch):
            load_map(path, robot=load_robot(str(tmp_path / "base.yaml"), joints=["joint2", "joint1", "joint3"]),
                     scene=scene)
        with pytest.raises(MapMismatch):
            load_map(path, robot=load_robot(str(tmp_path / "base.yaml"), joints=["joint1", "joint2"],
                                            fixed={"joint3": 0.5}), scene=scene)
    # Same planning joints, another fixed value of a held joint.
    two = load_robot(str(tmp_path / "base.yaml"), joints=["joint1", "joint2"], fixed={"joint3": 0.5})
    d2 = ExactDistance(two, scene, "planar")
    path = save_map(UniformGrid.build(certifier(d2), 8), tmp_path / "two.npz",
                    provenance_for(two, scene, "grid", {}, "link", "planar"))
    with pytest.raises(MapMismatch):
        load_map(path, robot=load_robot(str(tmp_path / "base.yaml"), joints=["joint1", "joint2"],
                                        fixed={"joint3": 0.6}), scene=scene)


# ============================================================================ no bug found: kept
def _face_points(grid: UniformGrid, rng: np.random.Generator, m: int) -> np.ndarray:
    """Cell faces and corners computed five ways, 0-3 ulps either side, mixed with random and
    2 pi-shifted coordinates."""
    n, lo, hi, N, h = grid.n, grid.lower, grid.upper, grid.resolution, grid.h
    k = rng.integers(0, N + 1, (m, n)).astype(float)
    way = rng.integers(0, 5, (m, n))
    forms = [lo + k * h, k * h + lo, lo + k * ((hi - lo) / N), lo + (hi - lo) * (k / N),
             hi - (N - k) * h]
    A = np.choose(way, forms)
    ulps = rng.integers(-3, 4, (m, n))
    for u in range(1, 4):
        A = np.where(ulps >= u, np.nextafter(A, np.inf), A)
        A = np.where(ulps <= -u, np.nextafter(A, -np.inf), A)
    A = np.where(rng.random((m, n)) < 0.3, rng.uniform(lo, hi, (m, n)), A)
    shift = rng.integers(-2, 3, (m, n)) * 2 * math.pi
    return np.where(grid.wraps & (rng.random((m, n)) < 0.2), A + shift, A)


@pytest.mark.parametrize("prob,res", [("seed_2r", 64), ("disk_maze", 100), ("three_link", 12)])
def test_fast_lookups_agree_with_labels_on_faces_and_corners(prob, res):
    """(e) UniformGrid.point_lookup (label_of, the one grid lookup) and the OMPL checkers against
    UniformGrid.labels on adversarial points: identical answers, also on faces and corners."""
    p = load_problem(f"configs/problems/{prob}.yaml")
    grid = UniformGrid.build(certifier(ExactDistance(p.robot, p.scene, "planar")), res)
    rng = np.random.default_rng(res)
    Q = np.vstack([_face_points(grid, rng, 20000),
                   rng.uniform(grid.lower - 0.01, grid.upper + 0.01, (6000, grid.n))])
    truth = grid.labels(Q)
    rows = Q.tolist()
    assert np.array_equal([grid.label_of(q) for q in rows], truth)
    lookup = grid.point_lookup(refine=False)
    assert np.array_equal([lookup(q) for q in rows], truth)
    space = make_space(p.robot)
    si = ob.SpaceInformation(space)
    _, write = make_converters(p.robot)
    state = space.allocState()
    inner, outer = make_checker(si, "inner", cmap=grid), make_checker(si, "outer", cmap=grid)
    in_box = np.all((Q >= grid.lower) & (Q <= grid.upper) | grid.wraps, axis=1)
    for q, t in zip(np.array(rows)[in_box][:6000], truth[in_box][:6000]):
        write(q.tolist(), state)
        assert inner.isValid(state) == (t == FREE) and outer.isValid(state) == (t != OCC)


@pytest.mark.parametrize("prob,res,count", [("seed_2r", 16, 500), ("three_link", 8, 250)])
def test_grid_walk_visits_every_cell_the_segment_meets(prob, res, count):
    """Both walks (scalar and numpy) list a cell containing each of 400 points of the segment
    (within 1e-9 cells), for random, face-aligned, corner-to-corner and short segments."""
    p = load_problem(f"configs/problems/{prob}.yaml")
    grid = UniformGrid.build(certifier(ExactDistance(p.robot, p.scene, "planar")), res)
    rng = np.random.default_rng(res)
    lo, hi, h = grid.lower, grid.upper, grid.h
    S = np.linspace(0.0, 1.0, 400)
    for it in range(count):
        qa, qb = rng.uniform(lo, hi), rng.uniform(lo, hi)
        mode = it % 4
        if mode in (1, 3):
            qa = lo + np.round((qa - lo) / h) * h
        if mode == 1:
            qb = lo + np.round((qb - lo) / h) * h
        elif mode == 2:
            qb = np.clip(qa + rng.normal(size=grid.n) * h * rng.uniform(0.1, 3), lo, hi)
        elif mode == 3:
            qb = np.clip(qa + h * rng.integers(-5, 6) * np.sign(rng.normal(size=grid.n)), lo, hi)
        t0, dt = grid._segment_units(qa, qb)
        main, extra = grid._walk_arrays(t0, dt)
        for cells in ({f for f, _ in grid._walk(t0, dt)}, set(main.tolist()) | set(extra.tolist())):
            T = np.asarray(t0)[None, :] + S[:, None] * np.asarray(dt)[None, :]
            for t in T:
                opts = []
                for j in range(grid.n):
                    N = int(grid.resolution[j])
                    ks = {math.floor(t[j] - 1e-9), math.floor(t[j] + 1e-9)}
                    opts.append({k % N if grid.wraps[j] else min(max(k, 0), N - 1) for k in ks})
                assert any(int(np.dot(c, grid.strides)) in cells for c in itertools.product(*opts)), \
                    (qa.tolist(), qb.tolist(), t.tolist())


@pytest.fixture(scope="module")
def thick3(tmp_path_factory):
    """A 3-link arm with thick links (8 cm), self-collision on, limits narrower than +-pi, among
    a 4 mm plate, a rotated block and a thin post."""
    d = tmp_path_factory.mktemp("thick3")
    (d / "thick3.yaml").write_text("type: planar_arm\nlinks: [0.8, 0.6, 0.5]\nradius: 0.08\n"
                                   "self_collision: true\n"
                                   "limits: [[-2.5, 2.0], [-3.0, 3.0], [-2.9, 2.9]]\n")
    robot = load_robot(str(d / "thick3.yaml"))
    scene = Scene((Obstacle("plate", "box", (0.004, 0.9, H), (1.0, 0.2, 0.0)),
                   Obstacle("blk", "box", (0.5, 0.5, H), (-1.1, -0.9, 0.0),
                            (0.0, 0.0, math.sin(math.pi / 8), math.cos(math.pi / 8))),
                   Obstacle("post", "cylinder", (0.05, H), (0.3, 1.3, 0.0))), planar=True)
    return robot, scene, ExactDistance(robot, scene, "planar"), ExactDistance(robot, scene, "coal")


def test_thick_self_colliding_arm_grid_is_sound_at_its_margins(thick3):
    """The certified cells closest to the obstacles (smallest margins) and a sample of OCCUPIED
    cells, probed at their corners, 5e-7 cells beyond them (the inflated certificate) and at
    random points, with the planar backend and with coal."""
    robot, scene, planar, coal = thick3
    assert robot.self_pairs == ((0, 2),)
    grid = UniformGrid.build(certifier(planar), 20)
    rng = np.random.default_rng(0)
    for label in (FREE, OCC):
        cells = np.flatnonzero(grid.labels_flat == label)
        assert cells.size > 100
        if label == FREE:
            cells = cells[np.argsort(grid.margins[cells])[:600]]
        else:
            cells = rng.choice(cells, 400, replace=False)
        lo, hi = grid.cell_bounds(cells)
        over = (hi - lo) * 4.9e-7
        P = [np.where(np.array(c, bool), hi + over, lo - over)
             for c in itertools.product((0, 1), repeat=3)]
        P += [lo + rng.random(lo.shape) * (hi - lo) for _ in range(4)]
        P = np.clip(np.concatenate(P), robot.lower, robot.upper)
        for oracle in (planar, coal):
            d = oracle.distance_batch(P)
            assert np.all(d > 0) if label == FREE else np.all(d < 0), (label, oracle.name)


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


def test_certified_segments_past_a_4mm_plate_are_free(thick3):
    """Random certified segments of the thick arm near a 4 mm plate: each certified segment is
    collision-free at 1e-4 rad spacing (a discrete 1e-2 check would step over the plate)."""
    robot, scene, planar, _ = thick3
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
            assert dense_min_distance(planar, qa, qb, step=1e-4) > 0, (qa.tolist(), qb.tolist())
        elif res.collision_at is not None:
            assert planar.distance(res.collision_at) <= 0
    assert n_cert > 30


@pytest.fixture(scope="module")
def panda():
    p = load_problem("configs/problems/panda_table_shelf.yaml")
    return p, ExactDistance(p.robot, p.scene, "coal")


def _ball_boundary_probes(cov: SampleCovering, rng, per_ball: int = 8):
    """Points at 1 - 1e-9 of each certified ball's radius, along each axis and random directions."""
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


def test_panda_covering_balls_hold_up_to_their_boundaries(panda):
    """A batched Panda covering (free balls, witness-certified occupied balls): probes at the
    balls' boundaries, coal and (for the tightest ones) python-fcl agree with every label."""
    p, coal = panda
    cov = SampleCovering.start(certifier(coal), samples=500, seed=3).build()
    P, lab = _ball_boundary_probes(cov, np.random.default_rng(0))
    assert (lab == FREE).sum() > 500 and (lab == OCC).sum() > 200
    d = coal.distance_batch(P)
    assert np.all(d[lab == FREE] > 0) and np.all(d[lab == OCC] <= 0)
    fcl = ExactDistance(p.robot, p.scene, "fcl")
    tight = np.concatenate([np.flatnonzero(lab == FREE)[np.argsort(d[lab == FREE])[:120]],
                            np.flatnonzero(lab == OCC)[np.argsort(-d[lab == OCC])[:120]]])
    df = fcl.distance_batch(P[tight])
    assert np.all(np.where(lab[tight] == FREE, df > 0, df <= 1e-6))


def test_panda_lazy_maps_and_their_walks_are_sound(panda):
    """query_or_add on random states and segment_in_inner on short segments (lazy covering, lazy
    tree): FREE states collide nowhere, certified walks are collision-free at 1e-3 rad."""
    p, coal = panda
    robot = p.robot
    rng = np.random.default_rng(5)
    Q = rng.uniform(robot.lower, robot.upper, (120, robot.n))
    D = coal.distance_batch(Q)
    for m in (SampleCovering.lazy(certifier(coal)), CellTree.lazy(certifier(coal), r_min=0.05)):
        labs = np.array([int(m.query_or_add(q)) for q in Q])
        assert not np.any((labs == FREE) & (D <= 0)) and not np.any((labs == OCC) & (D > 1e-6))
        free = Q[labs == FREE]
        n_in = 0
        for k in range(25):
            a = np.asarray(p.start, dtype=float) if k % 2 else free[k % len(free)]
            b = np.clip(a + rng.normal(size=robot.n) * 0.15, robot.lower, robot.upper)
            if m.segment_in_inner(a, b):
                n_in += 1
                assert dense_min_distance(coal, a, b) > 0, type(m).__name__
        assert n_in > 5


def test_panda_slice_witness_occupied_cells_collide_everywhere():
    """Joints 2 and 4 of the Panda over a table, a capsule post and a ball: OCCUPIED cells come
    only from closed-form witness depths; corners beyond the inflated box and random points of
    every certified cell agree with coal, a sample also with python-fcl."""
    fixed = {"panda_joint1": 0.0, "panda_joint3": 0.0, "panda_joint5": 0.0, "panda_joint6": 1.6,
             "panda_joint7": 0.8}
    robot = load_robot("panda_collision", joints=["panda_joint2", "panda_joint4"], fixed=fixed)
    scene = Scene((Obstacle("table", "box", (0.8, 1.2, 0.1), (0.65, 0.0, 0.15)),
                   Obstacle("post", "capsule", (0.06, 0.8), (0.45, 0.0, 0.5)),
                   Obstacle("ball", "sphere", (0.12,), (0.3, 0.0, 0.85))))
    coal = ExactDistance(robot, scene, "coal")
    grid = UniformGrid.build(certifier(coal), 32)
    fcl = ExactDistance(robot, scene, "fcl")
    rng = np.random.default_rng(1)
    for label in (FREE, OCC):
        cells = np.flatnonzero(grid.labels_flat == label)
        assert cells.size > 50
        lo, hi = grid.cell_bounds(cells)
        over = (hi - lo) * 4.9e-7
        P = [np.where(np.array(c, bool), hi + over, lo - over) for c in itertools.product((0, 1), repeat=2)]
        P += [lo + rng.random(lo.shape) * (hi - lo) for _ in range(3)]
        P = np.clip(np.concatenate(P), robot.lower, robot.upper)
        d = coal.distance_batch(P)
        assert np.all(d > 0) if label == FREE else np.all(d <= 0)
        sel = rng.choice(P.shape[0], 300, replace=False)
        df = fcl.distance_batch(P[sel])
        assert np.all(df > 0) if label == FREE else np.all(df <= 1e-6)


def test_plans_across_the_seam_are_collision_free_for_every_map_kind(tmp_path, monkeypatch):
    """(c) plan(approx="inner") on the 2R torus (paths swing through +-pi) with a grid, a lazy
    tree and a lazy covering, three planners, with and without simplification: every returned
    path is collision-free at 1e-3 rad with the exact planar backend."""
    from cspace_ompl.planning import plan

    monkeypatch.setenv("CSPACE_OMPL_CACHE", str(tmp_path))
    p = load_problem("configs/problems/seed_2r.yaml")
    oracle = ExactDistance(p.robot, p.scene, "planar")
    crossed = 0
    for method in ("grid", "tree", "covering"):
        for planner, simplify in (("RRTConnect", True), ("PRM", False), ("RRT", True)):
            options = MapOptions(method=method, resolution=64 if method == "grid" else None)
            res = plan(p, approx="inner", map_options=options, planner=planner, seed=1, time=2.0,
                       simplify=simplify)
            assert res.found and res.verification.certified, (method, planner)
            W = res.path
            assert min(dense_min_distance(oracle, a, b) for a, b in zip(W[:-1], W[1:])) > 0
            crossed += bool(np.any(np.abs(np.diff(W[:, 0])) > math.pi)
                            or np.any(np.abs(p.robot.difference(W[:-1], W[1:])[:, 0] + W[:-1, 0]) > math.pi))
    assert crossed > 0


# ============================================================================ bug: foreign maps
def test_plan_and_install_refuse_a_map_of_another_scene_or_robot(tmp_path, monkeypatch):
    """BUG (fixed): plan(map=...) and ompl.install(map=...) only compared joint names; a map of an
    empty scene (everything FREE) for the same arm made plan() raise its "soundness bug"
    AssertionError with certified motions, and with motion="walk" return a colliding path."""
    from ompl import geometric as og

    import cspace_ompl.ompl as cso
    from cspace_ompl.errors import MapMismatch
    from cspace_ompl.planning import plan

    monkeypatch.setenv("CSPACE_OMPL_CACHE", str(tmp_path))
    p = load_problem("configs/problems/seed_2r.yaml")
    empty = UniformGrid.build(certifier(ExactDistance(p.robot, Scene((), planar=True), "planar")), 32)
    for motion in ("certified", "walk"):
        for planner in ("RRTstar", "RRT"):
            with pytest.raises(MapMismatch, match="another scene"):
                plan(p, approx="inner", map=empty, motion=motion, planner=planner, time=0.5)
    with pytest.raises(MapMismatch, match="another scene"):
        cso.install(og.SimpleSetup(make_space(p.robot)), p, map=empty)
    (tmp_path / "long.yaml").write_text("type: planar_arm\nlinks: [1.0, 0.8]\nradius: 0.0\ncontinuous: true\n")
    other = load_robot(str(tmp_path / "long.yaml"))  # same joint names, longer forearm
    foreign = UniformGrid.build(certifier(ExactDistance(other, p.scene, "planar")), 32)
    with pytest.raises(MapMismatch, match="another robot"):
        plan(p, approx="inner", map=foreign, time=0.5)
    ok = UniformGrid.build(certifier(ExactDistance(p.robot, p.scene, "planar")), 32)
    assert plan(p, approx="inner", map=ok, time=1.0).found  # the right map works


# ============================================================================ hypothesis search
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow],
          derandomize=True)
@given(st.sampled_from(["arm", "disk"]), st.integers(8, 40), st.integers(1, 3),
       st.floats(0.0005, 0.05), st.data())
def test_hypothesis_thin_obstacles_on_cell_corners(robot_kind, N, n_obs, thickness, data):
    """Hypothesis picks a grid size and thin boxes placed so that, in C-space, their boundary
    passes through grid cell corners (for the disk: wall faces exactly on grid lines, corners on
    cell corners); every certified cell is then probed at its corners, at its centre and at
    points hypothesis chooses inside it, against the exact planar distance."""
    if robot_kind == "disk":
        robot = load_robot("configs/robots/disk.yaml")
        h = 10.0 / N
        obs = []
        for i in range(n_obs):
            kx = data.draw(st.integers(1, N - 2), label=f"kx{i}")
            ky = data.draw(st.integers(1, N - 2), label=f"ky{i}")
            # A C-space obstacle (wall grown by the disk radius 0.2) cornered at grid nodes.
            x0, y0 = kx * h + 0.2, ky * h + 0.2
            obs.append(planar_box(f"w{i}", x0, x0 + thickness, y0, y0 + data.draw(
                st.floats(0.05, 3.0), label=f"len{i}")))
    else:
        robot = load_robot("configs/robots/planar_2r.yaml")
        obs = []
        for i in range(n_obs):
            ang = data.draw(st.integers(0, N - 1), label=f"a{i}") * 2 * math.pi / N - math.pi
            rad = data.draw(st.floats(0.3, 1.6), label=f"r{i}")
            cx, cy = rad * math.cos(ang), rad * math.sin(ang)
            obs.append(Obstacle(f"p{i}", "box", (thickness, 0.3, H), (cx, cy, 0.0),
                                (0.0, 0.0, math.sin(ang / 2), math.cos(ang / 2))))
    scene = Scene(tuple(obs), planar=True)
    dist = ExactDistance(robot, scene, "planar")
    grid = UniformGrid.build(certifier(dist), N)
    cells = np.flatnonzero(grid.labels_flat != UNK)
    if cells.size == 0:
        return
    lo, hi = grid.cell_bounds(cells)
    u = np.array(data.draw(st.lists(st.floats(0.0, 1.0), min_size=2, max_size=2), label="u"))
    P = [np.where(np.array(c, bool), hi, lo) for c in itertools.product((0, 1), repeat=2)]
    P += [(lo + hi) / 2, lo + u * (hi - lo)]
    P = np.stack(P, axis=1)
    d = dist.distance_batch(P.reshape(-1, 2)).reshape(P.shape[:2])
    lab = grid.labels_flat[cells]
    assert np.all(d[lab == FREE] > 0) and np.all(d[lab == OCC] < 0)
