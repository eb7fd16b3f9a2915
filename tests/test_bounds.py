"""The displacement bounds: constants, soundness against sampling and finite differences, order."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cspace_ompl.bounds import (FREE, OCCUPIED, UNKNOWN, DisplacementBound, certified_margin,
                                certify_segment_pairs,
                                classify_cells, joint_radii, sampled_max_displacement,
                                segment_ends_clear)
from cspace_ompl.distance import ExactDistance, build_pairs
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import Obstacle, Scene

ROBOTS = ["configs/robots/planar_2r.yaml", "configs/robots/planar_3r.yaml",
          "configs/robots/disk.yaml", "panda_collision", "ur5"]


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return load_robot(request.param)


def test_2r_constants_and_the_euclidean_lipschitz_constant():
    r = load_robot("configs/robots/planar_2r.yaml")
    R = joint_radii(r)
    np.testing.assert_allclose(R, [[1.0, 0.0], [1.7, 0.7]])
    b = DisplacementBound.build(r, build_pairs(r, Scene(())), "global")
    assert b.L == pytest.approx(math.sqrt(1.7 ** 2 + 0.7 ** 2))  # not l1 + l2 = 1.7


def test_disk_prismatic_radius_is_one():
    r = load_robot("configs/robots/disk.yaml")
    np.testing.assert_allclose(joint_radii(r), [[1.0, 1.0]])


def _probe_world(robot, q):
    from cspace_ompl.bounds import _probe_points, _world_points

    local = [_probe_points(g.geometry) for g in robot.geom_model.geometryObjects]
    return _world_points(robot, q, local)


def test_point_speed_never_exceeds_joint_radius(robot):
    """Finite differences: moving joint j by eps moves no probe point by more than R[g, j] eps."""
    rng = np.random.default_rng(7)
    R = joint_radii(robot)
    eps = 1e-6
    worst = 0.0
    for _ in range(30):
        q = rng.uniform(robot.lower, robot.upper)
        base = _probe_world(robot, q)
        for j in range(robot.n):
            dq = np.zeros(robot.n)
            dq[j] = eps
            moved = _probe_world(robot, q + dq)
            for g, (a, b) in enumerate(zip(base, moved)):
                speed = float(np.max(np.linalg.norm(b - a, axis=1))) / eps
                assert speed <= R[g, j] * (1 + 1e-4) + 1e-6, (g, j, speed, R[g, j])
                if R[g, j] > 0:
                    worst = max(worst, speed / R[g, j])
    print(f"{robot.name}: largest speed / R ratio {worst:.3f}")
    assert worst > 0.9  # the probes reach the bound: it is tested where it is tight


def test_sampled_displacement_within_rho(robot):
    rng = np.random.default_rng(3)
    R = joint_radii(robot)
    ratios = []
    for _ in range(15):
        c = rng.uniform(robot.lower, robot.upper)
        h = rng.uniform(0.005, 0.25, robot.n) * (robot.upper - robot.lower) / 2
        found = sampled_max_displacement(robot, c, h, 40, rng)
        rho = R @ h
        assert np.all(found <= rho + 1e-9), (found, rho)
        moved = rho > 0
        ratios.extend((found[moved] / rho[moved]).tolist())
    print(f"{robot.name}: tightness (sampled max displacement / rho) median {np.median(ratios):.2f}, "
          f"max {np.max(ratios):.2f}")
    assert np.max(ratios) > 0.5  # the samples come near the bound somewhere


def test_link_joint_global_order():
    r = load_robot("panda_collision")
    pairs = build_pairs(r, Scene((Obstacle("b", "box", (0.5, 0.5, 0.5), (0.6, 0, 0.3)),)))
    rng = np.random.default_rng(0)
    dq = rng.uniform(0, 0.3, (200, r.n))
    bl = DisplacementBound.build(r, pairs, "link").pair_bounds(dq)
    bj = DisplacementBound.build(r, pairs, "joint").pair_bounds(dq)
    bg = DisplacementBound.build(r, pairs, "global").pair_bounds(dq)
    assert np.all(bl <= bj + 1e-12) and np.all(bj <= bg + 1e-12)


def test_pair_distance_is_lipschitz_under_the_bound():
    """The property the certificates rest on: |D_p(q) - D_p(c)| <= B_p(|q - c|) (+ tolerance),
    for obstacle and self-collision pairs of panda_collision (convex: signed distances)."""
    r = load_robot("panda_collision")
    scene = Scene((Obstacle("table", "box", (1.0, 1.2, 0.05), (0.55, 0.0, 0.25)),
                   Obstacle("ball", "sphere", (0.1,), (0.4, 0.35, 0.6)),
                   Obstacle("post", "cylinder", (0.05, 0.8), (0.3, -0.4, 0.4))))
    exact = ExactDistance(r, scene, "coal")
    bound = DisplacementBound.build(r, exact.pairs, "link")
    exact_mask = exact.backend.depth_exact
    rng = np.random.default_rng(11)
    C = rng.uniform(r.lower, r.upper, (40, r.n))
    H = rng.uniform(0.0, 0.15, (40, r.n))
    Dc = exact.pair_distances_batch(C)
    for k in range(len(C)):
        Q = C[k] + rng.uniform(-1, 1, (25, r.n)) * H[k]
        Dq = exact.pair_distances_batch(Q)
        B = bound.pair_bounds(np.abs(Q - C[k]))
        tol = 2 * exact.tolerance
        assert np.all(Dq >= Dc[k] - B - tol)
        assert np.all((Dq <= Dc[k] + B + tol) | ~exact_mask)


def test_classify_cells_rules():
    D = np.array([[0.5, 0.3], [-0.5, 0.3], [-0.5, 0.3], [0.05, 0.3]])
    B = np.full((4, 2), 0.1)
    exact = np.array([True, True])
    labels = classify_cells(D, B, 1e-9, exact)
    assert labels.tolist() == [FREE, OCCUPIED, OCCUPIED, UNKNOWN]
    # without a true penetration depth a cell is never OCCUPIED
    labels = classify_cells(D, B, 1e-9, np.array([False, True]))
    assert labels.tolist() == [FREE, UNKNOWN, UNKNOWN, UNKNOWN]


def test_segment_certificate_rule():
    Da = np.array([[0.2, 0.5]])
    Db = np.array([[0.2, 0.5]])
    assert certify_segment_pairs(Da, Db, np.array([[0.39, 0.9]]), 0.0)[0]
    assert not certify_segment_pairs(Da, Db, np.array([[0.41, 0.9]]), 0.0)[0]
    assert not certify_segment_pairs(-Da, Db, np.array([[0.0, 0.0]]), 0.0)[0]


def test_segment_rule_is_strict_to_the_ulp():
    """The piece test of the certified segment check (segment.py, step 2): both ends clear and
    Da + Db - 2 tol > B, strictly; one ulp short is a rejection."""
    tol = 1e-9
    Da = np.array([[0.3, 0.05, 0.7]])
    Db = np.array([[0.2, 0.45, 0.1]])
    S = Da + Db - 2 * tol  # as the rule computes it
    below, above = np.nextafter(S, -np.inf), np.nextafter(S, np.inf)
    assert certify_segment_pairs(Da, Db, below, tol)[0]
    assert not certify_segment_pairs(Da, Db, S, tol)[0]  # equality does not certify
    for p in range(3):  # one pair one ulp short is enough to refuse
        B = below.copy()
        B[0, p] = above[0, p]
        assert not certify_segment_pairs(Da, Db, B, tol)[0], p
    # Ends clear means every pair strictly above tol at both ends, whatever the sum.
    big = np.full((1, 3), 10.0)
    for Dx in (np.array([[tol, 1.0, 1.0]]), np.array([[1.0, 1.0, np.nextafter(tol, 0)]])):
        assert not segment_ends_clear(Dx, big, tol)[0] and not segment_ends_clear(big, Dx, tol)[0]
        assert not certify_segment_pairs(Dx, big, np.zeros((1, 3)), tol)[0]
        assert not certify_segment_pairs(big, Dx, np.zeros((1, 3)), tol)[0]
    just = np.array([[np.nextafter(tol, 1.0)] * 3])
    assert segment_ends_clear(just, big, tol)[0] and certify_segment_pairs(just, big, big - 1, tol)[0]
    # Rows are pieces; a (P,) bound is shared by every row; no pairs: nothing to refute.
    rows = certify_segment_pairs(np.vstack([Da, Da]), np.vstack([Db, Db * 0]), below[0], tol)
    assert rows.tolist() == [True, False]
    assert certify_segment_pairs(np.zeros((4, 0)), np.zeros((4, 0)), np.zeros(0), tol).all()


# ------------------------------------------------------------------ the rules, exactly
def test_rules_are_strict_at_their_boundaries():
    """FREE needs D - tol > B, OCCUPIED -D - tol > B, a segment Da + Db - 2 tol > B: equality
    proves only d >= 0, and touching is a collision. Exactly representable numbers."""
    depth = np.array([True])
    assert classify_cells(np.array([[1.5]]), np.array([[1.0]]), 0.5, depth)[0] == UNKNOWN
    assert classify_cells(np.array([[1.5 + 2 ** -40]]), np.array([[1.0]]), 0.5, depth)[0] == FREE
    assert classify_cells(np.array([[-1.5]]), np.array([[1.0]]), 0.5, depth)[0] == UNKNOWN
    assert classify_cells(np.array([[-1.5 - 2 ** -40]]), np.array([[1.0]]), 0.5, depth)[0] == OCCUPIED
    one = np.array([[1.0]])
    assert not certify_segment_pairs(one, one, np.array([[1.0]]), 0.5)[0]
    assert certify_segment_pairs(one, one, np.array([[1.0 - 2 ** -40]]), 0.5)[0]
    assert not segment_ends_clear(np.array([[0.5]]), np.array([[2.0]]), 0.5)[0]


def test_rules_keep_their_types_and_shapes():
    """Labels are uint8 (the cell-file values), verdicts bool; no pair at all certifies FREE
    with an infinite margin; the segment rules take any leading shape (..., P), one pair
    vector (P,) included."""
    rng = np.random.default_rng(0)
    D, B = rng.uniform(-1, 1, (5, 3)), rng.uniform(0, 0.5, (5, 3))
    assert classify_cells(D, B, 0.1, np.ones(3, bool)).dtype == np.uint8
    empty = classify_cells(np.zeros((4, 0)), np.zeros((4, 0)), 0.1, np.ones(0, bool))
    assert empty.dtype == np.uint8 and np.all(empty == FREE)
    np.testing.assert_array_equal(certified_margin(np.zeros((4, 0)), np.zeros((4, 0)), 0.1),
                                  np.full(4, np.inf))
    np.testing.assert_allclose(certified_margin(D, B, 0.1), (D - 0.1 - B).min(axis=1))
    Da, Db = rng.uniform(0, 2, (2, 3, 4)), rng.uniform(0, 2, (2, 3, 4))
    Bs = rng.uniform(0, 0.6, (2, 3, 4))
    Da[1, 2, 0], Bs[0, 1, 3] = 0.05, 10.0  # an end not clear, a bound too large
    got = certify_segment_pairs(Da, Db, Bs, 0.1)
    want = ((Da > 0.1) & (Db > 0.1) & (Da + Db - 0.2 > Bs)).all(axis=-1)
    assert got.dtype == bool and got.shape == (2, 3) and np.array_equal(got, want)
    assert want.any() and not want.all()
    assert np.array_equal(segment_ends_clear(Da, Db, 0.1), ((Da > 0.1) & (Db > 0.1)).all(axis=-1))
    assert certify_segment_pairs(Da[0, 0], Db[0, 0], Bs[0, 0], 0.1) == want[0, 0]
    none = certify_segment_pairs(np.zeros((3, 0)), np.zeros((3, 0)), np.zeros((3, 0)), 0.1)
    assert none.dtype == bool and none.shape == (3,) and none.all()
    assert certify_segment_pairs(np.zeros(0), np.zeros(0), np.zeros(0), 0.1).shape == ()
