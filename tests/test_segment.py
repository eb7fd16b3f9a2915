"""Certified segment checks: thin obstacles are never missed, certified segments are free."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

import cspace_ompl.segment as segment_mod
from cspace_ompl.bounds import DisplacementBound, _prismatic_travel, certify_segment_pairs
from cspace_ompl.distance import ExactDistance
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import PLANAR_HALF_HEIGHT, Obstacle, Scene
from cspace_ompl.segment import (DistanceCache, SegmentReason, SegmentResult, _Pieces,
                                 certify_segment, check_ends, discrete_segment_check,
                                 discrete_steps, ompl_max_extent, rounding_slack, segment_points)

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
    assert res.reason == SegmentReason.MIDPOINT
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
            assert res.reason != SegmentReason.CERTIFIED
        if dense.any():
            n_coll += 1
            assert not res.certified
            # A colliding segment is reported with an actual collision on it.
            assert res.collision_at is not None and dist.in_collision(res.collision_at)
        elif not res.certified:
            # Free but not proven: only possible by grazing within min_length of an obstacle.
            assert res.reason == SegmentReason.MIN_LENGTH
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
    assert not res.certified and res.reason == SegmentReason.START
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


def test_reasons_are_strings():
    """SegmentReason members compare, print and format as the strings they replace."""
    assert SegmentReason.CERTIFIED == "certified" and f"{SegmentReason.MIN_LENGTH}" == (
        "uncertifiable below min_length")
    assert str(SegmentReason.LIMITS) == "outside the joint limits"
    assert {r.value for r in SegmentReason} == {
        "certified", "start in collision", "end in collision", "collision at a bisection point",
        "uncertifiable below min_length", "non-finite configuration", "outside the joint limits",
        "time limit reached"}


# ====================================================================== the proof's steps
# Each test checks one step's inequality directly (tests/test_local_bounds.py covers the local
# radii that step 2b relies on).

#: pi to 60 digits, for exact arithmetic modulo 2 pi.
PI = Fraction("3.14159265358979323846264338327950288419716939937510582097494459")


def _mod_2pi_gap(x: Fraction) -> Fraction:
    """Distance of the exact rational x to the nearest multiple of 2 pi."""
    r = x - 2 * PI * math.floor(x / (2 * PI))
    return min(r, 2 * PI - r)


def test_step0_refuses_non_finite_and_out_of_limit_ends(arm):
    r3 = load_robot("configs/robots/planar_3r.yaml")  # bounded revolute joints [-pi, pi]
    disk = load_robot("configs/robots/disk.yaml")  # prismatic joints [0, 10] m
    for robot in (r3, disk):
        q = (robot.lower + robot.upper) / 2
        assert check_ends(robot, q, q) is None
        for j in range(robot.n):
            for edge, out in ((robot.upper[j] + 1e-12, math.inf), (robot.lower[j] - 1e-12, -math.inf)):
                at = q.copy()
                at[j] = edge  # within the 1e-12 of Robot.check_configuration: admitted
                assert check_ends(robot, q, at) is None and check_ends(robot, at, q) is None
                at[j] = np.nextafter(edge, out)
                assert check_ends(robot, q, at) == SegmentReason.LIMITS
                assert check_ends(robot, at, q) == SegmentReason.LIMITS
            bad = q.copy()
            bad[j] = math.nan
            assert check_ends(robot, q, bad) == SegmentReason.NONFINITE
            bad[j] = -math.inf  # non-finite wins over the limits
            assert check_ends(robot, bad, q) == SegmentReason.NONFINITE
    # Continuous joints have no limits: any finite angle is a configuration.
    assert check_ends(arm, np.array([1e15, -3e14]), np.array([0.0, 0.0])) is None
    # Whatever step 0 admits keeps every prismatic joint within the travel the radii assume.
    travel = _prismatic_travel(disk)
    for p in disk.planning_joints:
        far = max(abs(p.lower - 1e-12), abs(p.upper + 1e-12))
        assert far < travel[p.joint_id]


@pytest.mark.parametrize("qa,qb", [
    ((1e15, 0.3), (0.3, -0.2)),                  # huge start, the end near 0
    ((-1.0, 0.0), (1204030000000020.0, 0.0)),    # huge end (0.04 rad of wrapping error)
    ((-3e14, 2.9), (7e14 + 0.5, -2.9)),          # both huge, a joint crossing +-pi
    ((0.1, -1.0), (3.0, 2.5)),                   # ordinary angles, a long segment
])
def test_step4_slack_covers_the_rounding_of_the_evaluated_configurations(arm, qa, qb):
    """q~(t) = fl(qa + t dq) is within e = slack / 2 of the exact qa + t dq at every dyadic t
    bisection can reach, and qb within e of qa + dq modulo 2 pi (exact rational arithmetic)."""
    qa, qb = np.array(qa), np.array(qb)
    dq = arm.difference(qa, qb)
    e = [Fraction(float(x)) for x in rounding_slack(qa, qb, dq) / 2]
    t = np.array([k / 2 ** 10 for k in range(1, 2 ** 10)] + [3 / 2 ** 30, 1 - 2 ** -30])
    Q = segment_points(qa, dq, t)
    for j in range(arm.n):
        a, d = Fraction(float(qa[j])), Fraction(float(dq[j]))
        worst = max(abs(Fraction(float(Q[i, j])) - (a + Fraction(float(t[i])) * d))
                    for i in range(len(t)))
        assert worst <= e[j], (j, float(worst), float(e[j]))
        assert _mod_2pi_gap(Fraction(float(qb[j])) - (a + d)) <= e[j], j


def test_step2_piece_test_is_the_tested_rule(arm, seed_scene, monkeypatch):
    """certify_segment decides every piece through bounds.certify_segment_pairs, the rule that
    tests/test_bounds.py tests; the local retry of step 2b goes through it too."""
    dist = ExactDistance(arm, seed_scene, "planar")
    qa, qb = np.array([-1.5, 0.3]), np.array([-0.5, -0.3])  # certified after two levels
    calls = []

    def spy(Da, Db, B, tol):
        calls.append(np.ndim(B))
        return certify_segment_pairs(Da, Db, B, tol)

    # Mode "whole": each level calls the rule once, and once more for its retried pieces.
    monkeypatch.setattr(segment_mod, "LOCAL_SEGMENT_MODE", "whole")
    for local in (False, True):
        bound = DisplacementBound.build(arm, dist.pairs, "link", local=local)
        plain = certify_segment(dist, bound, qa, qb)
        calls.clear()
        with monkeypatch.context() as m:
            m.setattr(segment_mod, "certify_segment_pairs", spy)
            spied = certify_segment(dist, bound, qa, qb)
        assert plain.certified and plain.queries == 4
        assert spied == SegmentResult(True, None, 4, SegmentReason.CERTIFIED, None)
        # one per level ([0, 1], its halves, the last quarters), plus the retries of step 2b
        assert len(calls) == 3 if not local else len(calls) > 3
        # A rule that accepts nothing leaves nothing certified.
        with monkeypatch.context() as m:
            m.setattr(segment_mod, "certify_segment_pairs",
                      lambda Da, Db, B, tol: np.zeros(Da.shape[:-1], dtype=bool))
            refused = certify_segment(dist, bound, qa, qb, min_length=0.05)
        assert not refused.certified and refused.reason == SegmentReason.MIN_LENGTH


def test_step1_pieces_partition_the_segment_with_evaluated_ends():
    """Through any sequence of keep / halve, the pending and the dropped (certified) pieces
    partition [0, 1], and each piece carries the distances and indices of its own two ends."""
    rng = np.random.default_rng(5)
    f = lambda t: np.stack([t, 2.0 - t], axis=-1)  # "distances" that encode the parameter
    pieces = _Pieces.whole(f(np.array([0.0, 1.0])))
    params = {0: 0.0, 1: 1.0}  # evaluation index -> parameter
    done = 0.0
    for _ in range(6):
        keep = rng.uniform(size=pieces.t0.size) < 0.7
        keep[0] = True
        done += pieces.width * np.count_nonzero(~keep)
        pieces = pieces.keep(keep)
        tm = pieces.t0 + pieces.width / 2
        params.update(zip(range(pieces.evaluated, pieces.evaluated + tm.size), tm))
        pieces = pieces.halve(f(tm))
        t1 = pieces.t0 + pieces.width
        assert np.all(np.diff(pieces.t0) > 0) and done + pieces.width * pieces.t0.size == 1.0
        np.testing.assert_array_equal(pieces.D0, f(pieces.t0))
        np.testing.assert_array_equal(pieces.D1, f(t1))
        assert [params[i] for i in pieces.i0] == pieces.t0.tolist()
        assert [params[i] for i in pieces.i1] == t1.tolist()


@pytest.mark.parametrize("min_length", [0.1, 0.03, 0.01])
def test_step5_bisection_stops_within_the_midpoint_bound(min_length):
    """The worst case: a disk sliding 5e-10 m under a wall (inside the backend's 1e-9 m
    tolerance) never clears a piece; the check still stops after at most
    2 span / min_length - 1 midpoints, and needs about that many."""
    disk = load_robot("configs/robots/disk.yaml")  # radius 0.2 m
    dist = ExactDistance(disk, Scene((box2d("wall", 0.0, 10.0, 5.2 + 5e-10, 6.0),), planar=True),
                         "planar")
    assert dist.tolerance >= 1e-9
    bound = DisplacementBound.build(disk, dist.pairs, "link")
    qa, qb = np.array([2.0, 5.0]), np.array([3.0, 5.0])  # span 1 m
    res = certify_segment(dist, bound, qa, qb, min_length=min_length)
    assert res.certified is False and res.reason == SegmentReason.MIN_LENGTH
    midpoints = res.queries - 2
    assert 1 / min_length - 1 <= midpoints <= 2 / min_length - 1
    # The parameter reported is the midpoint of the first piece too short to bisect: no piece
    # clears, so that is [0, w] for the first power of 1/2 below min_length (span 1 m).
    w = 1.0
    while w >= min_length:
        w /= 2
    assert res.t == w / 2


# ====================================================================== many segments at once
def test_certify_segments_gives_each_segment_its_own_answer(arm, seed_scene):
    """Batching the segments of a path changes nothing a segment is told: certified or not, the
    reason, the collision found (the pieces of different segments share only their batch)."""
    from cspace_ompl.distance.lower import ExactLowerBounds
    from cspace_ompl.segment import certify_segments

    dist = ExactDistance(arm, seed_scene, "planar")
    bound = DisplacementBound.build(arm, dist.pairs, "link")
    rng = np.random.default_rng(17)
    A = rng.uniform(-math.pi, math.pi, (60, 2))
    B = A + rng.uniform(-1.5, 1.5, (60, 2))
    together = certify_segments(ExactLowerBounds(dist), bound, A, B)
    alone = [certify_segment(dist, bound, a, b) for a, b in zip(A, B)]
    assert [r.certified for r in together] == [r.certified for r in alone]
    assert [r.reason for r in together] == [r.reason for r in alone]
    for r, s in zip(together, alone):
        assert (r.collision_at is None) == (s.collision_at is None)
        if r.collision_at is not None:
            np.testing.assert_array_equal(r.collision_at, s.collision_at)
    assert 10 < sum(r.certified for r in together) < 60


def test_collisions_at_the_ends_are_reported_as_given(arm, seed_scene):
    """A segment stopped at an end in collision reports that end (as a float64 configuration,
    whatever the dtype of the input) at t = 0 or 1; a refused segment is certified False with no
    configuration and no parameter."""
    from cspace_ompl.distance.lower import ExactLowerBounds
    from cspace_ompl.segment import certify_segments

    dist = ExactDistance(arm, seed_scene, "planar")
    bound = DisplacementBound.build(arm, dist.pairs, "link")
    q_bad, q_free = [math.pi / 2, 0.0], [-math.pi / 2, 0.0]  # through the upper box; clear
    for dtype in (np.float64, np.float32):
        A, B = np.array([q_bad, q_free], dtype=dtype), np.array([q_free, q_bad], dtype=dtype)
        start, end = certify_segments(ExactLowerBounds(dist), bound, A, B)
        assert (start.certified, start.reason, start.t) == (False, SegmentReason.START, 0.0)
        assert (end.certified, end.reason, end.t) == (False, SegmentReason.END, 1.0)
        for r, q in ((start, A[0]), (end, B[1])):
            assert r.collision_at is not None and r.collision_at.dtype == np.float64
            np.testing.assert_array_equal(r.collision_at, q.astype(np.float64))
            assert dist.in_collision(r.collision_at)
    for bad in ([math.nan, 0.0], [0.0, math.inf]):
        assert certify_segment(dist, bound, np.array(q_free), np.array(bad)) == SegmentResult(
            False, None, 0, SegmentReason.NONFINITE, None)


class _RecordingSource:
    """The exact backend's lower bounds, from a source that says it batches well (so
    certify_segments evaluates several bisection levels at once), recording every request."""

    batches_well = True

    def __init__(self, dist: ExactDistance) -> None:
        from cspace_ompl.distance.lower import ExactLowerBounds

        self.inner = ExactLowerBounds(dist)
        self.robot, self.pairs = dist.robot, dist.pairs
        self.calls: list[tuple[np.ndarray, object]] = []

    def evaluate(self, Q, need=None):
        self.calls.append((np.array(Q), need))
        return self.inner.evaluate(Q, need)


def test_lookahead_asks_each_midpoint_for_half_the_bound_of_its_sub_pieces():
    """With a source that batches well, several levels are evaluated at once, and each midpoint
    is asked for ``need`` = B_p(|dq| w + 2 e) / 2, w the width of the pieces it ends: above that,
    a pair's bound at both ends of a piece already certifies it, so a source may stop refining."""
    from cspace_ompl.segment import certify_segments

    disk = load_robot("configs/robots/disk.yaml")  # radius 0.2 m, translating
    # Along a wall 0.05 m away: the ends' bounds are small against B_p of the whole segment, so
    # the first levels are evaluated together.
    wall = box2d("wall", 0.0, 10.0, 1.25, 1.5)
    dist = ExactDistance(disk, Scene((wall,), planar=True), "planar")
    bound = DisplacementBound.build(disk, dist.pairs, "link")
    # qa and dq exact in binary: every midpoint qa + t dq is exact, so t can be read back.
    qa, qb = np.array([1.0, 1.0]), np.array([9.0, 1.0])
    source = _RecordingSource(dist)
    res = certify_segments(source, bound, qa[None], qb[None])[0]
    assert res.certified and not dense_collisions(dist, qa, qb, 1e-3).any()
    dq = qb - qa
    slack = rounding_slack(qa, qb, dq)
    assert source.calls[0][1] is None and len(source.calls[0][0]) == 2  # the ends
    widths = [Fraction(1)]
    for Q, need in source.calls[1:]:
        t = [Fraction(float(x)) for x in (Q[:, 0] - qa[0]) / dq[0]]
        np.testing.assert_array_equal(Q, qa + np.array([float(x) for x in t])[:, None] * dq)
        w = Fraction(1, max(x.denominator for x in t))  # the sub-pieces' width (t = t0 + w)
        np.testing.assert_array_equal(
            need, bound.pair_bounds(np.tile(np.abs(dq) * float(w) + slack, (len(Q), 1))) / 2)
        widths.append(w)
    assert max(a / b for a, b in zip(widths, widths[1:])) >= 4  # two levels at once, or more
    assert res.queries == sum(len(Q) for Q, _ in source.calls)


def test_split_keeps_the_partition_with_evaluated_ends():
    """Cutting every piece into 2^levels pieces at once (the look-ahead of sources that batch
    well) keeps step 1: the pieces partition [0, 1], their ends are evaluated parameters, exact
    dyadic rationals."""
    f = lambda t: np.stack([t, 2.0 - t], axis=-1)
    pieces = _Pieces.whole(f(np.array([0.0, 1.0])))
    params = {0: 0.0, 1: 1.0}
    for levels in (2, 1, 3):
        tm = pieces.split_points(levels).reshape(-1)
        params.update(zip(range(pieces.evaluated, pieces.evaluated + tm.size), tm))
        pieces = pieces.split(levels, f(tm))
        t1 = pieces.t0 + pieces.width
        assert np.all(np.diff(pieces.t0) > 0) and pieces.width * pieces.t0.size == 1.0
        np.testing.assert_array_equal(pieces.D0, f(pieces.t0))
        np.testing.assert_array_equal(pieces.D1, f(t1))
        assert [params[i] for i in pieces.i0] == pieces.t0.tolist()
        assert [params[i] for i in pieces.i1] == t1.tolist()


def test_a_passed_deadline_certifies_nothing_it_has_not_proved(arm, seed_scene):
    from cspace_ompl.distance.lower import ExactLowerBounds
    from cspace_ompl.segment import certify_segments

    dist = ExactDistance(arm, seed_scene, "planar")
    bound = DisplacementBound.build(arm, dist.pairs, "link")
    qa, qb = np.array([-1.5, 0.3]), np.array([-0.5, -0.3])  # certified after two levels
    assert certify_segment(dist, bound, qa, qb).certified
    late = certify_segments(ExactLowerBounds(dist), bound, qa[None], qb[None], deadline=0.0)[0]
    assert not late.certified and late.reason == SegmentReason.DEADLINE
    from cspace_ompl.errors import ConfigError

    for bad in (0.0, -1.0, float("nan"), 1e-9):
        with pytest.raises(ConfigError, match="min_length"):
            certify_segment(dist, bound, qa, qb, min_length=bad)


def test_rounding_slack_is_the_documented_allowance():
    """Step 4's 2 e_j = 16 eps (|qa_j| + |qb_j| + |dq_j|), every term with its own sign."""
    qa, qb = np.array([1.0, -3.0, 0.0]), np.array([-2.0, 1e15, 4.0])
    dq = np.array([0.5, -2.0, 3.0])
    eps = np.finfo(np.float64).eps
    np.testing.assert_array_equal(rounding_slack(qa, qb, dq),
                                  16 * eps * (np.abs(qa) + np.abs(qb) + np.abs(dq)))


def test_pieces_exactly_min_length_long_are_still_bisected():
    """Step 5 stops a segment at pieces *shorter* than min_length: one exactly that long is
    halved once more (powers of two: exact arithmetic)."""
    whole = _Pieces.whole(np.ones((1, 2)), np.ones((1, 2)))
    assert not whole.too_short(np.array([0.5]), 0.5)[0] and whole.too_short(np.array([0.5]), 0.75)[0]
    half = whole.halve(np.ones((1, 2)))
    np.testing.assert_array_equal(half.too_short(np.array([1.0]), 0.5), [False, False])
    np.testing.assert_array_equal(half.too_short(np.array([1.0]), 0.5 + 2 ** -40), [True, True])
