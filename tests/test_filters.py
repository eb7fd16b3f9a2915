"""The planning filter (cspace_ompl/distance/filters.py) and the closed forms' lower-bound source
on small batches (cspace_ompl/distance/lower.py), against coal's exact collision checks."""

from __future__ import annotations

import numpy as np
import pytest

from cspace_ompl.attached import fit_robot
from cspace_ompl.distance import ExactDistance
from cspace_ompl.distance.filters import VerdictFilter, collision_filter
from cspace_ompl.distance.lower import PrimitiveLowerBounds, closed_forms, lower_bound_source

from test_primitive import MBM_SETS, _configs, mbm_scene, shared_robot

pytest.importorskip("cspace_ompl.distance.primitive_kernels")


@pytest.fixture(scope="module", params=MBM_SETS)
def panda_scene(request):
    scene = mbm_scene(request.param)
    robot = fit_robot(shared_robot("panda_collision"), scene)
    return ExactDistance(robot, scene, "coal")


def test_the_filter_is_the_exact_collision_check_where_the_closed_forms_decide(panda_scene):
    """1000 random configurations: the compiled filter's answers equal coal's exact collision
    check (its verdicts are proofs both ways), with both answers present, also when it stops at
    the first colliding slice; a NaN row (UNKNOWN to the closed forms) goes to coal's filter,
    which counts it as a collision."""
    dist = panda_scene
    f = collision_filter(dist)
    assert isinstance(f, VerdictFilter) and collision_filter(dist) is f
    Q = _configs(dist.robot, 1000, 60)
    hit = f(Q)
    want = dist.in_collision_batch(Q)
    assert np.array_equal(hit, want) and 50 < want.sum() < 950
    for k in range(0, 1000, 37):  # stop_at_first: the same answer per batch, no later hit
        part, full = f(Q[k:k + 37], stop_at_first=True), want[k:k + 37]
        assert part.any() == full.any() and not np.any(part & ~full)
    Q[3, 2] = np.nan
    before = f.fallbacks
    assert f(Q[:5])[3] and f.fallbacks == before + 1


def test_mesh_robots_filter_through_their_enclosures():
    """A robot with mesh geometry (UR5) gets the closed forms of its enclosures: they prove
    configurations free, never in collision, so the compiled filter answers as coal's exact
    check (free states decided by the closed forms, the rest by coal's filter), also for motions;
    a robot body without a point set (an ellipsoid) leaves the backend's own filter."""
    from cspace_ompl.ompl.motion import bisection_order

    scene = mbm_scene(MBM_SETS[0])
    dist = ExactDistance(fit_robot(shared_robot("ur5"), scene), scene, "coal")
    f = collision_filter(dist)
    assert isinstance(f, VerdictFilter)
    Q = _configs(dist.robot, 600, 66)
    want = dist.in_collision_batch(Q)
    before = f.fallbacks
    assert np.array_equal(f(Q), want) and 50 < want.sum() < 550
    assert want.sum() <= f.fallbacks - before < 600  # every collision, and few free states
    for i in range(0, 600, 2):
        qa, qb = Q[i], Q[i] + 0.1 * (Q[i + 1] - Q[i])
        t = np.array([8] + bisection_order(8), dtype=np.float64) / 8
        states = qa[None, :] + t[:, None] * (qb - qa)[None, :]
        states[0] = qb
        assert f.motion_collides(qa, qb - qa, qb, t) == bool(dist.in_collision_batch(states).any())


def test_single_configurations_use_the_closed_forms(panda_scene):
    """With the kernels, batches of one are bounded by the closed forms (no exact fallback on
    decided configurations), the source is shared with the filter, and every lower bound is
    below coal's distance."""
    dist = panda_scene
    src = lower_bound_source(dist)
    assert isinstance(src, PrimitiveLowerBounds) and src.primitive is closed_forms(dist)
    Q = _configs(dist.robot, 40, 61)
    D = dist.pair_distances_batch(Q)
    for i in range(Q.shape[0]):
        ev = src.evaluate(Q[i:i + 1], need=0.05)
        assert np.all(ev.lower[0] <= np.maximum(D[i], 0.0) + 1e-8)
        assert ev.collides[0] == (D[i].min() <= 0.0)
    assert src.exact_fallbacks == 0


def test_a_motions_one_call_answer_is_the_sliced_filters(panda_scene):
    """motion_collides (one compiled call that stops at the first COLLIDING state) answers as
    the sliced filter on the same states for 200 random motions, colliding and free, of 1 to 60
    states; with the exact fallback on a NaN state (UNKNOWN to the closed forms), which coal's
    filter counts as a collision; and its states are the ones the filter would test."""
    from cspace_ompl.ompl.motion import bisection_order

    dist = panda_scene
    f = collision_filter(dist)
    rng = np.random.default_rng(62)
    A, B = _configs(dist.robot, 200, 63), _configs(dist.robot, 200, 64)
    seen = set()
    for i in range(200):
        qa = A[i]
        qb = qa + (B[i] - qa) * rng.uniform(0.002, 0.3)
        k = 1 + i % 60
        t = np.array([k] + bisection_order(k), dtype=np.float64) / k
        dq = qb - qa
        Q = qa[None, :] + t[:, None] * dq[None, :]
        Q[0] = qb
        want = bool(f(Q, stop_at_first=True).any())
        assert f.motion_collides(qa, dq, qb, t) == want
        assert want == bool(dist.in_collision_batch(Q).any())
        seen.add(want)
        got = f.primitive.motion_verdicts(qa, dq, qb, t)
        assert got is not None
        Qk, verdict, c = got
        assert np.allclose(Qk[:c], Q[:c], rtol=0, atol=1e-12) and np.array_equal(Qk[0], qb)
        assert np.array_equal(verdict[:c], f.primitive.verdicts(Q[:c]))
    assert seen == {True, False}
    free = next(i for i in range(200) if not dist.in_collision_batch(A[i:i + 1])[0])
    qa = A[free]
    qb = qa.copy()
    qb[2] = np.nan
    t = np.array([1.0, 0.5])
    before = f.fallbacks
    assert f.motion_collides(qa, qb - qa, qb, t) and f.fallbacks == before + 2  # both NaN


def test_one_state_answers_are_the_batch_filters(panda_scene):
    """state_collides (kept buffers, one compiled call) answers as the batch filter on 300
    random configurations, lists and arrays alike, and sends a NaN state to coal's filter."""
    dist = panda_scene
    f = collision_filter(dist)
    Q = _configs(dist.robot, 300, 65)
    want = f(Q)
    assert [f.state_collides(q) for q in Q] == want.tolist()
    assert [f.state_collides(q.tolist()) for q in Q[:20]] == want[:20].tolist()
    assert [f.primitive.verdict_of(q) for q in Q] == f.primitive.verdicts(Q).tolist()
    q = Q[0].copy()
    q[1] = np.nan
    before = f.fallbacks
    assert f.state_collides(q) and f.fallbacks == before + 1


def test_the_kernels_motion_states_are_the_validators(panda_scene):
    """linear_motion_collides generates the lazy validator's states in the kernel (count k,
    bisection order, t = 1 first as given): on 300 random motions of 1 to ~80 states its answer
    and k equal the validator's numpy path (motion_collides on the states check_q builds), and
    the kernel's states and verdicts are those of motion_verdicts; the numpy fallback order
    answers alike."""
    import math

    from cspace_ompl.ompl.motion import bisection_order

    dist = panda_scene
    f = collision_filter(dist)
    rng = np.random.default_rng(67)
    A, B = _configs(dist.robot, 300, 68), _configs(dist.robot, 300, 69)
    step = 0.08
    seen = set()
    for i in range(300):
        qa = A[i]
        qb = qa + (B[i] - qa) * rng.uniform(0.0, 0.6)
        dq = qb - qa
        k = max(1, math.ceil(math.sqrt(float(dq @ dq)) / step - 1e-12))
        t = np.array([k] + bisection_order(k), dtype=np.float64) / k
        want = f.motion_collides(qa, dq, qb, t)
        ends = np.array((qa, qb))
        assert f.linear_motion_collides(ends, step) == (want, k)
        Q, verdict, c, unknown = f.primitive.linear_motion_verdicts(ends, step)
        Qr, vr, cr = f.primitive.motion_verdicts(qa, dq, qb, t)
        assert c == cr and Q.shape == (k, dist.robot.n) and np.array_equal(Q[0], qb)
        assert np.allclose(Q[:c], Qr[:c], rtol=0, atol=1e-12)
        assert np.array_equal(verdict[:c], vr[:c]) and unknown == int((vr[:c] == 0).sum())
        seen.add(want)
    assert seen == {True, False}


def test_without_the_kernels_the_motion_answer_is_the_same(panda_scene):
    """A VerdictFilter over the numpy closed forms (no kernels) answers linear motions from the
    same states in another order: the same answers and counts as the compiled one."""
    from cspace_ompl.distance.primitive import PrimitiveBounds

    dist = panda_scene
    f = collision_filter(dist)
    slow = VerdictFilter(dist, PrimitiveBounds(dist.robot, dist.scene, dist.pairs, compiled=False))
    A, B = _configs(dist.robot, 60, 72), _configs(dist.robot, 60, 73)
    answers = [f.linear_motion_collides(np.array((a, a + 0.2 * (b - a))), 0.1) for a, b in zip(A, B)]
    assert answers == [slow.linear_motion_collides(np.array((a, a + 0.2 * (b - a))), 0.1)
                       for a, b in zip(A, B)]
    assert {c for c, _ in answers} == {True, False}


def test_a_motion_with_a_non_finite_end_collides(panda_scene):
    """A NaN or infinite end (never a state OMPL hands over, but an input all the same): the
    kernel tests one state, UNKNOWN to the closed forms, and coal's filter counts it."""
    f = collision_filter(panda_scene)
    q = _configs(panda_scene.robot, 1, 74)[0]
    for bad in (np.nan, np.inf):
        qb = q.copy()
        qb[3] = bad
        assert f.linear_motion_collides(np.array((q, qb)), 0.05) == (True, 1)
