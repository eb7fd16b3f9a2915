"""Item 5 of cspace_ompl/distance/primitive.py: robot bodies other than spheres and capsules
bounded through an enclosing capsule (lower bounds only, never a collision proof).

Oracles: the enclosure is checked against the points it must contain (drawn here, not by the
code under test); the bounds against the analytic distance of each placed body to a floor
(tests/bodies.py: its support function) and against coal on the UR5's link hulls.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cspace_ompl.attached import fit_robot
from cspace_ompl.distance import ExactDistance
from cspace_ompl.distance.primitive import PrimitiveBounds, Verdict, enclosing_core
from cspace_ompl.scene import Obstacle, Scene

from bodies import cone_arm, cylinder_arm, support
from test_primitive import _configs, mbm_scene, shared_robot

#: The floor as a box whose top face is z = 0, far wider and deeper than the arms reach: its
#: signed distance to a body is the body's lowest z (tests/bodies.py ``floor_distance``).
FLOOR = Scene((Obstacle("floor", "box", (6.0, 6.0, 2.0), (0.0, 0.0, -1.0)),))


def _segment_distance(P: np.ndarray, c: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Distances of points P (k, 3) to [c - a, c + a], from the closest point's parameter."""
    aa = float(a @ a)
    s = np.clip(((P - c) @ a) / aa, -1.0, 1.0) if aa > 0 else np.zeros(len(P))
    return np.linalg.norm(P - (c + s[:, None] * a), axis=1)


@settings(max_examples=120, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 40), st.sampled_from(["blob", "rod", "flat", "line"]),
       st.floats(0.0, 0.1))
def test_the_enclosure_holds_every_point_of_the_hull(seed, k, shape, e):
    """Random point sets (round, elongated, flat, collinear; one point): every point of
    conv(P) + B(e) (the points, random convex combinations, and those moved by e in a random
    direction) lies in the capsule [c - a, c + a] + B(r); and r is never above the farthest
    point's distance from the segment's centre plus e (the segment is no worse than a ball)."""
    rng = np.random.default_rng(seed)
    scale = {"blob": (0.1, 0.1, 0.1), "rod": (0.4, 0.03, 0.02), "flat": (0.2, 0.15, 0.0),
             "line": (0.3, 0.0, 0.0)}[shape]
    R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    P = (rng.uniform(-1, 1, (k, 3)) * scale) @ R.T + rng.uniform(-1, 1, 3)
    c, a, r = enclosing_core(P, e)
    W = rng.dirichlet(np.ones(k), size=200) @ P if k > 1 else np.repeat(P, 200, axis=0)
    u = rng.normal(size=(200, 3))
    u *= e / np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-300)
    for X in (P, W, W + u):
        assert np.all(_segment_distance(X, c, a) <= r)
    assert r <= float(np.max(np.linalg.norm(P - c, axis=1))) + e + 1e-9


def _body_floor_distances(robot, Q: np.ndarray) -> np.ndarray:
    """(m, G) signed distance of every placed body to the floor (its lowest z)."""
    shapes = [g.geometry for g in robot.geom_model.geometryObjects]
    ez = np.array([0.0, 0.0, 1.0])
    out = np.empty((Q.shape[0], len(shapes)))
    for i, q in enumerate(Q):
        for g, (M, shape) in enumerate(zip(robot.geometry_placements(q), shapes)):
            R, t = np.asarray(M.rotation), np.asarray(M.translation)
            out[i, g] = t[2] - float(support(shape, -(R.T @ ez))[0])
    return out


@pytest.mark.parametrize("make", [cylinder_arm, cone_arm], ids=["cylinders", "cone"])
@pytest.mark.parametrize("compiled", [True, False], ids=["kernels", "numpy"])
def test_enclosed_bodies_get_lower_bounds_and_never_a_collision(make, compiled):
    """3000 random configurations above a floor: every supported pair's lower bound is at most
    the body's true distance (analytic oracle); enclosed bodies (cylinders, cones) have no upper
    bound, so a COLLIDING verdict comes only with an exact core (the sphere) in the floor; a
    body without a point set (the cone arm's ellipsoid) stays unsupported. Among the samples
    are configurations where an enclosure reaches into the floor but its body does not: a
    collision proof from the enclosure would be wrong there (this test fails without the cap)."""
    robot = make()
    pb = PrimitiveBounds(robot, FLOOR, compiled=compiled)
    kinds = [type(g.geometry).__name__ for g in robot.geom_model.geometryObjects]
    cols = {p.a: k for k, p in enumerate(pb.pairs)}
    Q = _configs(robot, 3000, 70)
    true = _body_floor_distances(robot, Q)
    b = pb.bounds(Q)
    verdict = pb.verdicts(Q)
    enclosed = [g for g, k in enumerate(kinds) if k in ("Cylinder", "Cone")]
    exact = [g for g, k in enumerate(kinds) if k in ("Sphere", "Capsule")]
    for g, kind in enumerate(kinds):
        col = cols[g]
        assert pb.supported[col] == (kind != "Ellipsoid")
        assert np.all(b.lower[:, col] <= true[:, g] + 1e-12)
        if g in enclosed:
            assert np.all(b.upper[:, col] == np.inf)
            assert np.mean(b.lower[:, col] > 0) > 0.5  # a useful bound, not only -inf
    colliding = verdict == Verdict.COLLIDING
    assert np.all(np.min(true[colliding][:, exact], axis=1, initial=np.inf) < 0)
    # The enclosure's reach into the floor where its body stays above it: the capsule of the
    # cylinder / cone's axis ends and radius reaches z = min over ends - r.
    near = np.zeros(len(Q), dtype=bool)
    for g in enclosed:
        shape = robot.geom_model.geometryObjects[g].geometry
        h, r = float(shape.halfLength), float(shape.radius)
        for i, q in enumerate(Q):
            M = robot.geometry_placements(q)[g]
            ends = np.asarray(M.translation)[2] + np.array([-h, h]) * np.asarray(M.rotation)[2, 2]
            if ends.min() - r < -1e-3 and true[i, g] > 1e-3 and np.min(true[i, exact], initial=1.0) > 0:
                near[i] = True
    assert near.sum() > 0 and not np.any(colliding[near])
    if make is cone_arm:  # the ellipsoid hand leaves configurations undecided
        assert not pb.supported.all()


def test_ur5_hull_bounds_stay_below_coal():
    """The UR5's link hulls and tool box, enclosed, in a MotionBenchMaker scene: on 1500 random
    configurations and on 300 within a millimetre of contact (bisected between a free and a
    colliding one), every lower bound is at most coal's distance plus its tolerance; no upper
    bound is finite; no configuration is proved in collision; most free ones are proved free."""
    scene = mbm_scene("table_pick")
    robot = fit_robot(shared_robot("ur5"), scene)
    dist = ExactDistance(robot, scene, "coal")
    pb = PrimitiveBounds(robot, scene, dist.pairs)
    assert pb.supported.all()
    Q = _configs(robot, 1500, 71)
    D = dist.pair_distances_batch(Q)
    hit = D.min(axis=1) <= 0
    free_q, hit_q = Q[~hit][:300], Q[hit][:300]
    lo, hi = np.zeros(len(free_q)), np.ones(len(free_q))
    for _ in range(30):  # bisect each free -> colliding segment to its first contact
        mid = 0.5 * (lo + hi)
        m_hit = dist.in_collision_batch(free_q + mid[:, None] * (hit_q - free_q))
        lo, hi = np.where(m_hit, lo, mid), np.where(m_hit, mid, hi)
    edge = free_q + lo[:, None] * (hit_q - free_q)
    for X in (Q, edge):
        DX = dist.pair_distances_batch(X)
        b = pb.bounds(X)
        assert np.all(b.lower <= DX + dist.pair_tolerance[None, :])
        assert np.all(b.upper == np.inf)
        assert not np.any(pb.verdicts(X) == Verdict.COLLIDING)
    v = pb.verdicts(Q)
    assert np.mean(v[~hit] == Verdict.FREE) > 0.7 and not np.any(v[hit] == Verdict.FREE)


def _exact_segment_distance_sq(p, c, a):
    """|p - [c - a, c + a]|^2 in exact rational arithmetic of the given floats."""
    from fractions import Fraction

    P, C, A = ([Fraction(float(v)) for v in x] for x in (p, c, a))
    d = [P[i] - C[i] for i in range(3)]
    aa = sum(v * v for v in A)
    s = max(Fraction(-1), min(Fraction(1), sum(d[i] * A[i] for i in range(3)) / aa)) if aa else 0
    return sum((d[i] - s * A[i]) ** 2 for i in range(3))


def test_the_measured_radius_is_rounded_up_past_the_exact_distances():
    """The enclosure's radius is a measurement in floating point, rounded up
    (ENCLOSURE_ROUND_UP): in exact rational arithmetic every point is within r - e of the
    stored segment, on 300 random point sets at coordinates up to 1e3 m (where one rounding is
    1e-13 m). Without the round-up the measured maximum falls short of the exact one."""
    from fractions import Fraction

    rng = np.random.default_rng(80)
    for trial in range(300):
        scale = 10.0 ** rng.uniform(-2, 3)
        P = rng.normal(size=(12, 3)) * scale * rng.uniform(0.05, 1, 3) + rng.uniform(-1, 1, 3) * scale
        e = float(rng.uniform(0, 0.01))
        c, a, r = enclosing_core(P, e)
        bound = (Fraction(r) - Fraction(e)) ** 2
        assert all(_exact_segment_distance_sq(p, c, a) <= bound for p in P), trial
