"""Certified segment checks: thin obstacles are never missed, certified segments are free."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cspace_ompl.bounds import DisplacementBound
from cspace_ompl.distance import ExactDistance
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import PLANAR_HALF_HEIGHT, Obstacle, Scene
from cspace_ompl.segment import (REASON_CERTIFIED, REASON_MIDPOINT, REASON_MIN_LENGTH,
                                 REASON_START, DistanceCache, certify_segment,
                                 discrete_segment_check, discrete_steps, ompl_max_extent)

H = 2 * PLANAR_HALF_HEIGHT


def box2d(name, xlo, xhi, ylo, yhi) -> Obstacle:
    return Obstacle(name, "box", (xhi - xlo, yhi - ylo, H), ((xlo + xhi) / 2, (ylo + yhi) / 2, 0.0))


@pytest.fixture(scope="module")
def arm():
    return load_robot("configs/robots/planar_2r.yaml")


@pytest.fixture(scope="module")
def seed_scene():
    return Scene((box2d("upper", -0.3, 0.3, 0.5, 0.8), box2d("right", 0.6, 1.0, -0.2, 0.1)),
                 planar=True)


@pytest.fixture(scope="module")
def plate_scene():
    # A 2 mm plate lying radially at y = 0.02, x in [1.3, 1.6]: with the arm stretched
    # (q2 = 0) only a window of about 3 mrad of q1 around atan(0.02 / 1.45) touches it.
    return Scene((box2d("plate", 1.3, 1.6, 0.019, 0.021),), planar=True)


def dense_collisions(dist: ExactDistance, qa, qb, step=1e-3) -> np.ndarray:
    """Collision flags along the segment at `step` rad of max-abs joint motion (independent)."""
    dq = dist.robot.difference(qa, qb)
    k = max(1, int(math.ceil(np.abs(dq).max() / step)))
    t = np.linspace(0.0, 1.0, k + 1)
    return dist.in_collision_batch(np.asarray(qa)[None, :] + t[:, None] * dq[None, :])


@pytest.mark.parametrize("backend", ["planar", "coal"])
def test_thin_plate_missed_by_discrete_caught_by_certified(arm, plate_scene, backend):
    dist = ExactDistance(arm, plate_scene, backend)
    bound = DisplacementBound.build(arm, dist.pairs, "link")
    qa, qb = np.array([-0.5, 0.0]), np.array([0.5, 0.0])
    # The discrete check at 0.05 rad tests q1 = -0.5, -0.45, ..., 0.5 and sees nothing.
    disc = discrete_segment_check(dist, qa, qb, 0.05)
    assert disc.valid and disc.queries == 21
    # So does OMPL's default (1% of the torus' extent 2 pi: 0.0628 rad).
    assert discrete_segment_check(dist, qa, qb, None, fraction=0.01).valid
    # The dense check shows the segment really collides.
    assert dense_collisions(dist, qa, qb, 1e-4).any()
    res = certify_segment(dist, bound, qa, qb)
    assert not res.certified
    assert res.reason == REASON_MIDPOINT
    # It collides at q1 = 1/64 rad (t = 33/64): the arm's second link crosses the plate there.
    assert res.collision_at == pytest.approx([1 / 64, 0.0])
    assert res.t == pytest.approx(33 / 64)
    assert dist.in_collision(res.collision_at)
    assert abs(math.atan2(0.02, 1.45) - res.collision_at[0]) < 3e-3


def test_random_segments_agree_with_dense_check(arm, seed_scene):
    dist = ExactDistance(arm, seed_scene, "planar")
    bound = DisplacementBound.build(arm, dist.pairs, "link")
    rng = np.random.default_rng(7)
    n_cert = n_coll = 0
    for i in range(60):
        qa = rng.uniform(-math.pi, math.pi, 2)
        # Mix long segments (up to the whole torus) and short ones.
        qb = qa + rng.uniform(-1, 1, 2) * (math.pi if i % 2 else 0.4)
        qb = arm.wrap(qb)
        res = certify_segment(dist, bound, qa, qb)
        dense = dense_collisions(dist, qa, qb)
        if res.certified:
            n_cert += 1
            assert not dense.any(), f"certified segment {qa} -> {qb} collides"
        else:
            assert res.reason != REASON_CERTIFIED
        if dense.any():
            n_coll += 1
            assert not res.certified
            # A colliding segment is reported with an actual collision on it.
            assert res.collision_at is not None and dist.in_collision(res.collision_at)
        elif not res.certified:
            # Free but not proven: only possible by grazing within min_length of an obstacle.
            assert res.reason == REASON_MIN_LENGTH
    assert n_cert > 10 and n_coll > 10  # both outcomes are exercised


@pytest.mark.parametrize("kind", ["global", "joint"])
def test_coarser_bounds_stay_sound(arm, seed_scene, kind):
    dist = ExactDistance(arm, seed_scene, "planar")
    bound = DisplacementBound.build(arm, dist.pairs, kind)
    rng = np.random.default_rng(3)
    for _ in range(20):
        qa = rng.uniform(-math.pi, math.pi, 2)
        qb = arm.wrap(qa + rng.uniform(-1, 1, 2))
        res = certify_segment(dist, bound, qa, qb)
        if res.certified:
            assert not dense_collisions(dist, qa, qb).any()


def test_wraparound_segment_goes_the_short_way(arm):
    # An obstacle on the far side (q1 near 0, arm pointing along +x) must not matter for a
    # segment from q1 = 3.0 to q1 = -3.0, which crosses pi (arm pointing along -x).
    scene = Scene((box2d("east", 1.1, 1.3, -0.1, 0.1),), planar=True)
    dist = ExactDistance(arm, scene, "planar")
    bound = DisplacementBound.build(arm, dist.pairs, "link")
    res = certify_segment(dist, bound, np.array([3.0, 0.0]), np.array([-3.0, 0.0]))
    assert res.certified
    # The long way (through q1 = 0) would collide.
    assert dist.in_collision(np.array([0.0, 0.0]))


def test_endpoint_collision_and_min_length(arm, seed_scene):
    dist = ExactDistance(arm, seed_scene, "planar")
    bound = DisplacementBound.build(arm, dist.pairs, "link")
    q_bad = np.array([math.pi / 2, 0.0])  # the arm points straight through the upper box
    res = certify_segment(dist, bound, q_bad, np.array([-math.pi / 2, 0.0]))
    assert not res.certified and res.reason == REASON_START
    assert res.collision_at == pytest.approx(q_bad)
    # A segment that touches a box tangentially: free everywhere except at one point where the
    # distance is 0 within rounding, so it cannot be certified.
    touch = Scene((box2d("t", -1.0, 1.0, 1.7, 2.0),), planar=True)  # the tip reaches y = 1.7
    dt = ExactDistance(arm, touch, "planar")
    bt = DisplacementBound.build(arm, dt.pairs, "link")
    r = certify_segment(dt, bt, np.array([math.pi / 2 - 0.3, 0.0]), np.array([math.pi / 2 + 0.3, 0.0]))
    assert not r.certified


def test_cache_reuses_endpoints(arm, seed_scene):
    dist = ExactDistance(arm, seed_scene, "planar")
    bound = DisplacementBound.build(arm, dist.pairs, "link")
    cache = DistanceCache()
    qa, qb, qc = np.array([-1.0, 0.5]), np.array([-1.2, 0.6]), np.array([-1.4, 0.4])
    r1 = certify_segment(dist, bound, qa, qb, cache=cache)
    r2 = certify_segment(dist, bound, qb, qc, cache=cache)
    assert r1.certified and r2.certified
    assert r1.queries == 2 and r2.queries == 1 and cache.hits == 1
    zero = certify_segment(dist, bound, qa, qa, cache=cache)
    assert zero.certified and zero.queries == 0


def test_discrete_steps_rules(arm):
    qa, qb = np.array([0.0, 0.0]), np.array([0.1, -0.25])
    off, step = discrete_steps(arm, qa, qb, resolution=0.05)
    assert step == 0.05 and off.shape == (5, 2) and off[-1] == pytest.approx(qb)
    off, step = discrete_steps(arm, qa, qb, fraction=0.01)
    assert step == pytest.approx(0.01 * ompl_max_extent(arm)) == pytest.approx(0.02 * math.pi)
    assert off.shape[0] == math.ceil(0.35 / step)
    with pytest.raises(ValueError):
        discrete_steps(arm, qa, qb)
