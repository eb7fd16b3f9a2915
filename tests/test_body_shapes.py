"""Robot bodies other than capsules, spheres, boxes and meshes: cylinders, cones, ellipsoids.

Their bounding radii, hull points, joint and local radii are checked against points drawn from
the shapes' own parameters (tests/bodies.py), never against cspace_ompl's probe points; maps of
every kind and bound kind, and local-radii segments, built from distances one tolerance too far
(the adversarial backend) are checked against the closed-form distance to a floor.
"""

from __future__ import annotations

import itertools

import coal
import numpy as np
import pytest

from adversarial import perturbed
from bodies import (cone_arm, cylinder_arm, floor_distance, floor_scene, surface_samples,
                    world_samples)
from cspace_ompl.bounds import (DisplacementBound, LocalRadii, bounding_radius, hull_points,
                                joint_radii, sampled_max_displacement)
from cspace_ompl.distance import ExactDistance
from cspace_ompl.distance.tolerances import shape_radius
from cspace_ompl.maps.cells import make_certifier
from cspace_ompl.maps.covering import SampleCovering
from cspace_ompl.maps.grid import UniformGrid
from cspace_ompl.maps.tree import CellTree
from cspace_ompl.robot import PRISMATIC
from cspace_ompl.segment import certify_segment
from soundness_helpers import FREE, OCC, ball_boundary_probes

SHAPES = {
    "sphere": coal.Sphere(0.07),
    "box": coal.Box(0.3, 0.1, 0.06),
    "capsule": coal.Capsule(0.04, 0.3),
    "cylinder": coal.Cylinder(0.05, 0.4),
    "cone": coal.Cone(0.06, 0.36),
    "ellipsoid": coal.Ellipsoid(0.08, 0.04, 0.03),
}
ROBOTS = {"cone_arm": cone_arm, "cylinder_arm": cylinder_arm}


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def robot(request):
    return ROBOTS[request.param]()


# ---------------------------------------------------------------------------------- one shape
@pytest.mark.parametrize("name", sorted(SHAPES))
def test_bounding_radius_is_the_largest_norm(name):
    """bounding_radius (the joint radii) and tolerances.shape_radius hold every point of the
    shape, and bounding_radius is attained (exact)."""
    shape = SHAPES[name]
    P = surface_samples(shape, 4000, np.random.default_rng(1))
    norms = np.linalg.norm(P, axis=1)
    r = bounding_radius(shape)
    assert norms.max() <= r * (1 + 1e-12) and norms.max() >= r * (1 - 1e-9)
    assert shape_radius(shape) >= norms.max() * (1 - 1e-12)


def _distance_to_hull(P: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Distance of points P (m, 3) to conv(K): K one point, a segment or a box's 8 corners."""
    if len(K) == 1:
        return np.linalg.norm(P - K[0], axis=1)
    if len(K) == 2:
        a, b = K
        t = np.clip((P - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
        return np.linalg.norm(P - (a + t[:, None] * (b - a)), axis=1)
    lo, hi = K.min(axis=0), K.max(axis=0)
    assert len(K) == 8 and all(((K == lo) | (K == hi)).all(axis=1))
    return np.linalg.norm(P - np.clip(P, lo, hi), axis=1)


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_hull_points_hold_the_body(name):
    """Every point of the shape lies within e of conv(K), (K, e) = hull_points (the local
    radii's claim), and some point reaches e (the radius is not padded beyond need)."""
    shape = SHAPES[name]
    K, e = hull_points(shape)
    d = _distance_to_hull(surface_samples(shape, 4000, np.random.default_rng(2)), K)
    assert d.max() <= e * (1 + 1e-12) + 1e-15
    if e > 0 and name != "ellipsoid":  # an ellipsoid is held by its largest radius about 0
        assert d.max() >= e * (1 - 1e-9)


# ------------------------------------------------------------------------------- on a robot
def _local_samples(robot, m: int = 200) -> list[np.ndarray]:
    rng = np.random.default_rng(3)
    return [surface_samples(g.geometry, m, rng) for g in robot.geom_model.geometryObjects]


def test_bodies_reach_the_floor_where_coal_says(robot):
    """The oracle is sound: coal and the closed form agree on the floor distance."""
    Q = np.random.default_rng(0).uniform(robot.lower, robot.upper, (300, robot.n))
    coal_d = ExactDistance(robot, floor_scene(), "coal")
    D, F = coal_d.distance_batch(Q), floor_distance(robot, Q)
    assert (F > 0).sum() > 50 and (F <= 0).sum() > 50
    np.testing.assert_allclose(D[F > 0], F[F > 0], atol=coal_d.tolerance)


def test_joint_radii_bound_every_body_point(robot):
    """Finite differences: joint j moves no point of body g faster than R[g, j], and some point
    comes within 10 % of it (the radii of cylinders, cones and ellipsoids are tight)."""
    R = joint_radii(robot)
    local = _local_samples(robot)
    rng = np.random.default_rng(4)
    eps, worst = 1e-6, 0.0
    for _ in range(25):
        q = rng.uniform(robot.lower, robot.upper - 2 * eps)
        base = world_samples(robot, q, local)
        for j in range(robot.n):
            moved = world_samples(robot, q + eps * np.eye(robot.n)[j], local)
            for g, (a, b) in enumerate(zip(base, moved)):
                speed = float(np.linalg.norm(b - a, axis=1).max()) / eps
                assert speed <= R[g, j] * (1 + 1e-4) + 1e-6, (g, j, speed, R[g, j])
                if R[g, j] > 0:
                    worst = max(worst, speed / R[g, j])
    assert worst > 0.9


def test_sampled_displacement_reaches_the_bodies_extremes(robot):
    """sampled_max_displacement (bench_bounds.py's tightness figure) probes points of every body
    kind: with a cone or cylinder it finds displacements as large as the bodies' own samples."""
    rng = np.random.default_rng(5)
    R = joint_radii(robot)
    local = _local_samples(robot, 400)
    for _ in range(4):
        c = rng.uniform(robot.lower + 0.3, robot.upper - 0.3)
        h = np.full(robot.n, 0.2)
        found = sampled_max_displacement(robot, c, h, 30, np.random.default_rng(6))
        assert np.all(found <= R @ h + 1e-9)
        ref = world_samples(robot, c, local)
        exact = np.zeros(len(local))
        for q in c + np.random.default_rng(6).uniform(-1, 1, (30, robot.n)) * h:
            for g, (a, b) in enumerate(zip(ref, world_samples(robot, q, local))):
                exact[g] = max(exact[g], float(np.linalg.norm(b - a, axis=1).max()))
        assert np.all(found >= 0.9 * exact), (found, exact)


def _axis_distances(robot, q, pts):
    """dist(p, axis_j) (G, n) maxima over world points pts[g] at q, by cross products."""
    import pinocchio as pin

    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, robot.to_pin(q))
    out = np.zeros((len(pts), robot.n))
    for j, pj in enumerate(robot.planning_joints):
        if pj.kind == PRISMATIC:
            continue
        M = data.oMi[pj.joint_id]
        u, o = np.asarray(M.rotation) @ np.asarray(pj.axis), np.asarray(M.translation)
        for g, P in enumerate(pts):
            out[g, j] = np.linalg.norm(np.cross(P - o, u), axis=1).max()
    return out


def test_local_radii_hold_every_body_point(robot):
    """dist(p, axis_j(q)) <= Rl[g, j] for every sampled body point at configurations q of the
    box Box(c, delta) (LocalRadii, item 4), for the joints that move body g."""
    scene = floor_scene()
    L = LocalRadii(robot, joint_radii(robot), ExactDistance(robot, scene, "coal").pairs)
    moves = joint_radii(robot) > 0
    local = _local_samples(robot)
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(8):
        c = rng.uniform(robot.lower, robot.upper)
        box = rng.uniform(0.01, 0.4, robot.n)
        Rl = L.radii(L.axis_distances(c[None]), box[None])[0]
        for q in np.clip(c + rng.uniform(-1, 1, (10, robot.n)) * box, robot.lower, robot.upper):
            d = _axis_distances(robot, q, world_samples(robot, q, local)) * moves
            assert np.all(d <= Rl + 1e-9), np.max(d - Rl)
            worst = max(worst, float(np.max(d[Rl > 0] / Rl[Rl > 0])))
    assert worst > 0.7


# --------------------------------------------------------------------- certificates on them
def _box_probes(lo: np.ndarray, hi: np.ndarray, rng, k: int = 3) -> np.ndarray:
    """Corners and k random points of every box (m, n) -> (m, 2^n + k, n)."""
    n = lo.shape[1]
    P = [np.where(np.array(c, bool), hi, lo) for c in itertools.product((0, 1), repeat=n)]
    P += [lo + rng.random(lo.shape) * (hi - lo) for _ in range(k)]
    return np.stack(P, axis=1)


def _assert_cells_sound(robot, lo, hi, lab, rng, what, most: int = 150) -> int:
    """Probe up to ``most`` cells of each label (those lowest over the floor first: the
    smallest closed-form distance at their centres among 4 * most drawn); returns the number
    of FREE cells."""
    for label, want in ((FREE, True), (OCC, False)):
        sel = np.flatnonzero(lab == label)
        if sel.size > most:
            sel = rng.choice(sel, 4 * most, replace=False) if sel.size > 4 * most else sel
            centre = floor_distance(robot, (lo[sel] + hi[sel]) / 2)
            sel = sel[np.argsort(centre if want else -centre)[:most]]
        if not sel.size:
            continue
        P = _box_probes(lo[sel], hi[sel], rng)
        d = floor_distance(robot, P.reshape(-1, robot.n))
        assert np.all(d > 0) if want else np.all(d <= 0), (what, label)
    return int((lab == FREE).sum())


@pytest.mark.parametrize("bound", ["global", "joint", "link"])
def test_maps_on_the_bodies_are_sound(robot, bound):
    """Grid, tree and covering of every bound kind, certified from coal distances one tolerance
    too far: their exported cells (for coverings, the boxes inscribed in the balls, global
    bounds included) and the covering's balls at their boundaries agree with the floor's closed
    form."""
    scene = floor_scene()
    dist = perturbed(ExactDistance(robot, scene, "coal"))
    cert = make_certifier(robot, scene, bound, distance=dist)
    rng = np.random.default_rng(8)
    maps = {"grid": UniformGrid.build(cert, 14),
            "tree": CellTree.start(cert, r_min=0.05, budget=3000).build(),
            "covering": SampleCovering.start(cert, samples=300, seed=1).build()}
    n_free = {kind: _assert_cells_sound(robot, *m.leaves(), rng, (kind, bound))
              for kind, m in maps.items()}
    assert n_free["tree"] > 10 and n_free["covering"] > 10, n_free  # (a grid of 14 cells per
    # joint certifies nothing FREE for the cylinder arm with global or joint bounds)
    P, lab = ball_boundary_probes(maps["covering"], rng, per_ball=6)
    d = floor_distance(robot, P)
    assert (lab == FREE).sum() > 100
    assert np.all(d[lab == FREE] > 0) and np.all(d[lab == OCC] <= 0)


def test_local_radii_segments_on_the_bodies_are_sound(robot):
    """Random segments certified with local radii from coal distances one tolerance too far:
    each certified one is free at 2e-3 rad by the floor's closed form, and local radii are
    in use (fewer queries than without them on some segment)."""
    scene = floor_scene()
    dist = perturbed(ExactDistance(robot, scene, "coal"))
    local = DisplacementBound.build(robot, dist.pairs, "link", local=True)
    plain = DisplacementBound.build(robot, dist.pairs, "link", local=False)
    rng = np.random.default_rng(9)
    n_cert = fewer = 0
    for _ in range(30):
        qa = rng.uniform(robot.lower, robot.upper)
        qb = np.clip(qa + rng.normal(size=robot.n) * 0.5, robot.lower, robot.upper)
        res = certify_segment(dist, local, qa, qb)
        if res.certified:
            n_cert += 1
            T = np.linspace(0.0, 1.0, int(np.abs(qb - qa).max() / 2e-3) + 2)
            assert floor_distance(robot, qa + T[:, None] * (qb - qa)).min() > 0, (qa, qb)
            fewer += res.queries < certify_segment(dist, plain, qa, qb).queries
        elif res.collision_at is not None:
            assert floor_distance(robot, res.collision_at)[0] <= 0
    assert n_cert >= 5 and fewer >= 1
