"""SampleCovering: soundness of every certified ball, exact index, walks, resume, lazy use."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest

from cspace_ompl.errors import ConfigError, MapMismatch
from cspace_ompl.maps.cells import Label
from cspace_ompl.maps.covering import REBUILD_MIN, SampleCovering

from test_tree import ROOT, dense, panda_table_certifier, problem_certifier


@pytest.fixture(scope="module")
def seed_cert():
    return problem_certifier("seed_2r")


@pytest.fixture(scope="module")
def seed_cov(seed_cert) -> SampleCovering:
    return SampleCovering.start(seed_cert, samples=2000, seed=3).build()


def ball_probes(cov: SampleCovering, c: np.ndarray, r: float, rng: np.random.Generator,
                k: int = 12, w: np.ndarray | None = None) -> np.ndarray:
    """Random points inside the ball, random points on its boundary shrunk by 1e-9, and the 2n
    vertices (L1) / axis points (L2) shrunk by 1e-9, in the ball's metric (L1: weights w, its
    own: ``cov.ball_weights()``)."""
    n = c.shape[0]
    shrink = 1.0 - 1e-9
    u = rng.normal(size=(k, n))
    if cov.metric == "l1":
        w = cov.weights if w is None else w
        u /= (np.abs(u) @ w)[:, None]
        axis = np.eye(n) / w[:, None]
    else:
        u /= (cov.weights[0] * np.linalg.norm(u, axis=1))[:, None]
        axis = np.eye(n) / cov.weights[0]
    inside = c + u * r * rng.random((k, 1)) ** (1.0 / n)
    boundary = c + u * r * shrink
    vertices = np.vstack([c + s * axis * r * shrink for s in (-1.0, 1.0)])
    return np.vstack([c[None, :], inside, boundary, vertices])


def assert_balls_sound(cov: SampleCovering, cert, rng, max_balls: int | None = None) -> tuple[int, int]:
    C, R, L, _ = cov.balls()
    W = cov.ball_weights()
    counts = []
    for want in (Label.FREE, Label.OCCUPIED):
        ids = np.flatnonzero((L == want) & (R > 0))
        if max_balls is not None and ids.size > max_balls:
            ids = rng.choice(ids, max_balls, replace=False)
        if ids.size == 0:
            counts.append(0)
            continue
        P = np.vstack([ball_probes(cov, C[i], R[i], rng, w=W[i]) for i in ids])
        P = cov.robot.wrap(P)
        inbox = np.all((P >= cov.lower) & (P <= cov.upper), axis=1)  # revolute limits
        d = cert.distance.distance_batch(P[inbox])
        if want == Label.FREE:
            assert np.all(d > 0.0), f"FREE ball holds a colliding configuration (d = {d.min():.3g})"
        else:
            assert np.all(d <= 0.0), f"OCCUPIED ball holds a free configuration (d = {d.max():.3g})"
        counts.append(int(ids.size))
    return counts[0], counts[1]


# ---------------------------------------------------------------------------- soundness
def test_seed_2r_balls_sound(seed_cov, seed_cert):
    nf, no = assert_balls_sound(seed_cov, seed_cert, np.random.default_rng(0))
    assert nf > 50 and no > 50


@pytest.mark.parametrize("bound", ["global", "joint"])
def test_seed_2r_other_bounds_sound(bound):
    cert = problem_certifier("seed_2r", bound)
    cov = SampleCovering.start(cert, samples=600, sequence="sobol", seed=1).build()
    assert cov.metric == ("l2" if bound == "global" else "l1")
    assert_balls_sound(cov, cert, np.random.default_rng(1), max_balls=200)


def test_three_link_balls_sound():
    cert = problem_certifier("three_link")
    cov = SampleCovering.start(cert, samples=800, sequence="uniform", seed=2).build()
    nf, _ = assert_balls_sound(cov, cert, np.random.default_rng(2), max_balls=300)
    assert nf > 0


def test_labels_exact_and_fast_path_agrees(seed_cov, seed_cert):
    rng = np.random.default_rng(3)
    Q = rng.uniform(-np.pi, np.pi, size=(4000, 2))
    lab = seed_cov.labels(Q)
    d = seed_cert.distance.distance_batch(Q)
    assert np.all(d[lab == Label.FREE] > 0.0)
    assert np.all(d[lab == Label.OCCUPIED] <= 0.0)
    assert np.mean(lab != Label.UNKNOWN) > 0.7
    single = np.array([int(seed_cov.label(q)) for q in Q[:400]])
    np.testing.assert_array_equal(single, lab[:400])
    # Brute force over every ball: the index neither misses nor invents a ball.
    C, R, L, _ = seed_cov.balls()
    diff = np.abs((Q[:400, None, :] - C[None, :, :] + np.pi) % (2 * np.pi) - np.pi)
    inside = np.einsum("qbj,bj->qb", diff, seed_cov.ball_weights()) < R[None, :]
    brute = np.where((inside & (L == Label.FREE)).any(1), 1, np.where((inside & (L == Label.OCCUPIED)).any(1), 2, 0))
    np.testing.assert_array_equal(brute, lab[:400])
    clear = seed_cov.clearances(Q[:300])
    free = lab[:300] == Label.FREE
    assert np.all(clear[free] >= 0.0) and np.all(clear[free] <= d[:300][free])
    assert np.all(np.isneginf(clear[~free]))


def test_wraparound(seed_cov):
    rng = np.random.default_rng(4)
    Q = rng.uniform(-np.pi, np.pi, size=(500, 2))
    shift = rng.integers(-2, 3, size=(500, 2)) * 2 * np.pi
    np.testing.assert_array_equal(seed_cov.labels(Q), seed_cov.labels(Q + shift))
    # A free ball centred next to theta1 = pi reaches across to -pi.
    C, R, L, _ = seed_cov.balls()
    w = seed_cov.ball_weights()[:, 0]
    near = np.flatnonzero((L == Label.FREE) & (np.pi - C[:, 0] < 0.3 * R / w))
    assert near.size
    i = int(near[0])
    q = C[i].copy()
    q[0] = q[0] + 0.6 * R[i] / w[i] - 2 * np.pi  # past the seam, inside the ball
    assert q[0] < -np.pi + 0.6 * R[i] / w[i]
    assert seed_cov.label(q) == Label.FREE


# ---------------------------------------------------------------------------- lazy use, index
def test_query_or_add_costs_one_query_when_uncovered(seed_cert):
    cov = SampleCovering.lazy(seed_cert)
    q = np.array([2.4, 0.3])
    assert cov.query_or_add(q) == Label.FREE
    assert cov.queries == 1
    assert cov.query_or_add(q + 1e-3) == Label.FREE
    assert cov.queries == 1
    q_occ = np.array([0.0, 0.0])  # link 1 along +x crosses the second box
    assert cov.query_or_add(q_occ) == Label.OCCUPIED
    assert cov.queries == 2
    assert cov.label(q_occ + 1e-4) == Label.OCCUPIED
    assert cov.queries == 2


def test_index_stays_exact_while_growing(seed_cert):
    cov = SampleCovering.lazy(seed_cert)
    rng = np.random.default_rng(5)
    probes = rng.uniform(-np.pi, np.pi, size=(300, 2))
    for k, q in enumerate(rng.uniform(-np.pi, np.pi, size=(3 * REBUILD_MIN + 50, 2))):
        cov.query_or_add(q)
        if k % 197 == 0 or k == 3 * REBUILD_MIN + 49:
            cov.refining = False
            lab = cov.labels(probes)
            cov.refining = True
            C, R, L, _ = cov.balls()
            diff = np.abs((probes[:, None, :] - C[None, :, :] + np.pi) % (2 * np.pi) - np.pi)
            inside = np.einsum("qbj,bj->qb", diff, cov.ball_weights()) < R[None, :]
            brute = np.where((inside & (L == 1)).any(1), 1, np.where((inside & (L == 2)).any(1), 2, 0))
            np.testing.assert_array_equal(lab, brute)
    assert cov._n_indexed > 0 and cov.queries <= 3 * REBUILD_MIN + 50


def test_lazy_panda_table():
    cert = panda_table_certifier()
    robot = cert.robot
    cov = SampleCovering.lazy(cert)
    rng = np.random.default_rng(6)
    Q = rng.uniform(robot.lower, robot.upper, size=(60, 7))
    lab = np.array([int(cov.query_or_add(q)) for q in Q])
    d = cert.distance.distance_batch(Q)
    assert np.all(d[lab == Label.FREE] > 0.0) and np.all(d[lab == Label.OCCUPIED] <= 0.0)
    assert cov.queries <= 60
    near = Q[lab == Label.FREE][:5]
    spent = cov.queries
    for q in near:
        assert cov.query_or_add(q + 1e-6) == Label.FREE
    assert cov.queries == spent
    nf, _ = assert_balls_sound(cov, cert, rng, max_balls=40)
    assert nf > 0


# ---------------------------------------------------------------------------- segments
def test_exit_parameter_is_exact(seed_cov):
    rng = np.random.default_rng(7)
    for _ in range(50):
        e = rng.normal(size=2) * 0.1
        d = rng.normal(size=2)
        r = float(np.abs(e) @ seed_cov.weights) + 0.2
        t = seed_cov._exit(e, d, r, 0.0)
        assert math.isfinite(t) and t > 0
        f = lambda s: float(np.abs(e + s * d) @ seed_cov.weights)  # noqa: E731
        assert f(t) == pytest.approx(r, rel=1e-9)
        assert f(t * (1 - 1e-6)) < r
        ts = np.linspace(-1.0, 2.0, 3001)
        sampled = min(f(s) for s in ts)
        exact = seed_cov._min_on(e, d, -1.0, 2.0)
        assert exact <= sampled + 1e-12
        assert exact >= sampled - float(np.abs(d) @ seed_cov.weights) * 1e-3


def test_segment_walks_sound(seed_cov, seed_cert):
    robot = seed_cert.robot
    rng = np.random.default_rng(8)
    inner = hits = 0
    for _ in range(250):
        qa = rng.uniform(-np.pi, np.pi, 2)
        qb = qa + rng.normal(scale=0.4, size=2)
        P = dense(robot, qa, qb)
        if seed_cov.segment_in_inner(qa, qb):
            inner += 1
            assert np.all(seed_cov.labels(P) == Label.FREE)
            assert np.all(seed_cert.distance.distance_batch(P) > 0.0)
            assert seed_cov.segment_in_outer(qa, qb)
        if not seed_cov.segment_in_outer(qa, qb):
            hits += 1
            assert seed_cert.distance.distance_batch(dense(robot, qa, qb, 4000)).min() < 0.01
    assert inner > 30 and hits > 30


def test_segment_across_the_seam(seed_cert):
    cov = SampleCovering.lazy(seed_cert)
    qa, qb = np.array([np.pi - 0.05, 0.3]), np.array([-np.pi + 0.05, 0.35])
    assert cov.segment_in_inner(qa, qb)  # refining: adds balls along the way
    spent = cov.queries
    assert 0 < spent < 10
    cov.refining = False
    assert cov.segment_in_inner(qb, qa)
    assert cov.queries == spent
    assert cov.segment_in_outer(qa, qb)


def test_leaves_are_inscribed(seed_cov, seed_cert):
    lo, hi, lab = seed_cov.leaves()
    assert lo.shape[0] == int(np.sum((seed_cov.balls()[2] != 0) & (seed_cov.balls()[1] > 0)))
    rng = np.random.default_rng(9)
    ids = rng.choice(lo.shape[0], 200, replace=False)
    corners = np.vstack([np.stack([lo[i], hi[i], [lo[i, 0], hi[i, 1]], [hi[i, 0], lo[i, 1]]]) for i in ids])
    got = np.repeat(lab[ids], 4)
    np.testing.assert_array_equal(seed_cov.labels(corners), got)
    d = seed_cert.distance.distance_batch(corners)
    assert np.all(d[got == Label.FREE] > 0.0) and np.all(d[got == Label.OCCUPIED] <= 0.0)


# ---------------------------------------------------------------------------- build, resume
def _same_arrays(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def test_interrupted_build_is_bit_identical(seed_cert):
    ref = SampleCovering.start(seed_cert, samples=900, seed=11, round_size=64).build()
    cov = SampleCovering.start(seed_cert, samples=900, seed=11, round_size=64)
    for step in (1, 5, 100, 37):
        cov.build_step(step)
        cov = SampleCovering.from_arrays(cov.to_arrays(), seed_cert)
    while not cov.build_step(29):
        pass
    assert _same_arrays(ref.to_arrays(), cov.to_arrays())
    done, total = cov.build_progress()
    assert done == total == 900
    assert ref.queries < 900  # covered candidates were skipped


def test_budget_and_estimates(seed_cert):
    small = SampleCovering.start(seed_cert, samples=2000, seed=2, budget=150).build()
    assert small.queries == 150
    big = SampleCovering.start(seed_cert, samples=2000, seed=2).build()
    vs, vb = small.volume_estimate(), big.volume_estimate()
    assert 0.0 < vs.free_stderr < 0.01
    assert vb.free > vs.free
    assert big.dispersion().value < small.dispersion().value
    vf = big.volume_fractions()
    assert vf.queries == big.queries and abs(vf.free + vf.occupied + vf.unknown - 1.0) < 1e-12


def test_arrays_plain_and_checked(seed_cov, seed_cert):
    arrays = seed_cov.to_arrays()
    assert all(v.dtype.kind in "biufU" for v in arrays.values())
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    buf.seek(0)
    with np.load(buf, allow_pickle=False) as f:
        back = SampleCovering.from_arrays({k: f[k] for k in f.files}, seed_cert)
    Q = np.random.default_rng(10).uniform(-np.pi, np.pi, size=(300, 2))
    np.testing.assert_array_equal(back.labels(Q), seed_cov.labels(Q))
    with pytest.raises(MapMismatch):
        SampleCovering.from_arrays(arrays, problem_certifier("narrow_2r"))
    with pytest.raises(ConfigError):
        SampleCovering.start(seed_cert, sequence="grid")


def test_panda_build_uses_witness_depths():
    """coal depths are not trusted; a batched build certifies OCCUPIED balls from witnesses."""
    cert = panda_table_certifier()
    cov = SampleCovering.start(cert, samples=96, seed=4, skip_covered=False).build()
    _, R, L, _ = cov.balls()
    assert np.any((L == Label.OCCUPIED) & (R > 0))
    nf, no = assert_balls_sound(cov, cert, np.random.default_rng(12), max_balls=25)
    assert nf > 0 and no > 0


def test_lazy_walk_grows_balls_along_a_free_segment(seed_cert):
    """Each ball ends on the segment where the next starts: the walk queries at the exit point."""
    cov = SampleCovering.lazy(seed_cert)
    qa, qb = np.array([2.2, 0.3]), np.array([3.0, 0.6])
    P = dense(seed_cert.robot, qa, qb, 2000)
    assert seed_cert.distance.distance_batch(P).min() > 0.05
    assert cov.segment_in_inner(qa, qb)
    assert cov.queries >= 2
    cov.refining = False
    assert np.all(cov.labels(P) == Label.FREE)
    cov.refining = True
    cov.segment_r_min = 10.0  # no ball is that large: a lazy walk on new ground gives up
    assert not cov.segment_in_inner(np.array([-2.0, 2.0]), np.array([-1.5, 2.5]))


def test_balls_at_the_rules_boundary_and_without_pairs(seed_cov):
    """The FREE ball needs every pair's lower bound D - tol > 0: a sample at exactly 0 (touching
    is a collision) gets no label, one just above gets a FREE ball; labels are uint8. With no
    pair at all every sample is FREE with the cap radius and an infinite margin."""
    from cspace_ompl.bounds import DisplacementBound
    from cspace_ompl.distance import ExactDistance
    from cspace_ompl.maps.cells import Certifier
    from cspace_ompl.scene import Scene

    cov = seed_cov
    tol = np.broadcast_to(cov._tol, (len(cov.certifier.distance.pairs),))
    D = np.tile(tol, (3, 1)) + np.array([[0.3], [0.3], [0.05]])
    D[0, 0] = tol[0]  # lower bound exactly 0 on one pair
    r, lab, margin = cov._balls(np.zeros((3, cov.n)), D, witnesses=False)
    assert lab.dtype == np.uint8 and r.shape == margin.shape == (3,)
    assert lab[0] != Label.FREE and r[0] == 0.0 and margin[0] == 0.0
    # The FREE radius is min_p (D_p - tol_p) / rho_p over the pairs a joint moves, capped.
    pos = cov._pos
    want = np.minimum(((D[1:] - tol)[:, pos] * cov._inv_rho).min(axis=1), cov._cap)
    assert lab[1:].tolist() == [Label.FREE] * 2 and 0.0 < r[2] < r[1]
    np.testing.assert_array_equal(r[1:], want)
    robot = cov.robot
    dist = ExactDistance(robot, Scene((), planar=True), "planar")
    assert len(dist.pairs) == 0
    empty = SampleCovering.start(Certifier(dist, DisplacementBound.build(robot, dist.pairs, "link")),
                                 samples=4, seed=0)
    r, lab, margin = empty._balls(np.zeros((3, robot.n)), np.zeros((3, 0)))
    np.testing.assert_array_equal(r, np.full(3, empty._cap))
    assert lab.dtype == np.uint8 and lab.tolist() == [Label.FREE] * 3
    np.testing.assert_array_equal(margin, np.full(3, np.inf))


def test_untrusted_depths_certify_no_occupied_ball_by_themselves():
    """coal's penetration depths are not trusted (docs/soundness.md): a sample in collision only
    by such pairs gets an OCCUPIED ball from a witness depth or not at all."""
    cert = panda_table_certifier()
    cov = SampleCovering.start(cert, samples=8, seed=4)
    assert cov._de_idx.size == 0  # no pair's depth is trusted
    P = len(cert.distance.pairs)
    D = np.full((2, P), 0.5)
    D[0] = -0.05  # every pair reported 5 cm deep
    r, lab, margin = cov._balls(np.zeros((2, cov.n)), D, witnesses=False)
    assert lab[0] != Label.OCCUPIED and r[0] == 0.0 and lab[1] == Label.FREE


def test_witness_balls_are_the_documented_depths():
    """Samples in collision (coal, untrusted depths): each pair in contact certifies its witness
    depth minus the witness tolerance, every other pair nothing, and the OCCUPIED radius is
    max_p depth_p / rho_p (capped); a witness depth is never rounded up."""
    cert = panda_table_certifier()
    cov = SampleCovering.start(cert, samples=8, seed=4)
    rng = np.random.default_rng(6)
    Q = rng.uniform(cov.lower, cov.upper, (400, cov.n))
    D = cert.distance.pair_distances_batch(Q)
    tol = np.broadcast_to(cov._tol, D.shape)
    Q, D, tol = Q[(D <= tol).any(axis=1)][:40], D[(D <= tol).any(axis=1)][:40], tol[:40]
    r, lab, margin = cov._balls(Q, D)
    cand = cov._wit_pairs[None, :] & (D <= tol)
    depth = np.where(cand, cert.witness.depths_batch(Q, cand) - cov._wit_tol, -np.inf)
    r_occ = np.minimum((depth[:, cov._pos] * cov._inv_rho).max(axis=1), cov._cap)
    occ = lab == Label.OCCUPIED
    assert occ.sum() > 0 and np.all(r_occ[~occ] <= 0.0)
    np.testing.assert_array_equal(r[occ], r_occ[occ])
    np.testing.assert_array_equal(margin[occ], depth[occ].max(axis=1))


def test_balls_of_pairs_no_joint_moves(seed_cert):
    """Pairs no joint moves (rho_p = 0, e.g. a robot's base near an obstacle), here all of them:
    a free sample's FREE ball and a sample with such a pair certified in collision's OCCUPIED
    ball are the whole cap (the pair's distance is the same everywhere); a sample touching one
    gets no ball."""
    cov = SampleCovering.start(seed_cert, samples=4, seed=0)
    P = len(seed_cert.distance.pairs)
    assert cov._de_idx.size == P  # the planar backend's depths are trusted
    cov._pos, cov._zero, cov._inv_rho = np.zeros(0, dtype=np.int64), np.arange(P), np.zeros(0)
    tol = np.broadcast_to(cov._tol, (P,))
    D = np.vstack([tol + 0.3, np.full(P, -0.1), tol + 0.3])
    D[2, 0] = tol[0]  # touching: lower bound exactly 0
    r, lab, margin = cov._balls(np.zeros((3, cov.n)), D, witnesses=False)
    assert lab.tolist() == [Label.FREE, Label.OCCUPIED, 0]
    np.testing.assert_array_equal(r, [cov._cap, cov._cap, 0.0])
    np.testing.assert_array_equal(margin, [0.3, (0.1 - tol).max(), 0.0])


def test_point_label_is_the_exact_verdict_at_the_rules_boundary(seed_cov):
    """_point_label (what query_or_add answers at an uncovered sample): FREE only if every pair is
    beyond tol_p (strictly: touching is a collision), OCCUPIED only if a pair whose negative values
    prove a contact is below -tol_p (strictly), else UNKNOWN; no pair at all is FREE. One-pair
    coverings (the disk and one wall) are checked too, and one with the pair marked as not
    proving contact (a robot mesh measured as its hull)."""
    import copy

    from cspace_ompl.bounds import DisplacementBound
    from cspace_ompl.distance import ExactDistance
    from cspace_ompl.maps.cells import Certifier
    from cspace_ompl.robot import load_robot
    from cspace_ompl.scene import Obstacle, Scene

    cov = seed_cov
    tol = np.broadcast_to(cov._tol, (len(cov.certifier.distance.pairs),)).copy()
    assert tol.size >= 2 and cov._contact_exact.all() and (tol > 0).all()
    free = tol + 0.1
    FREE, OCC, UNK = int(Label.FREE), int(Label.OCCUPIED), int(Label.UNKNOWN)

    def with_first(v: float) -> np.ndarray:
        D = free.copy()
        D[0] = v
        return D

    assert cov._point_label(free) == FREE
    assert cov._point_label(with_first(tol[0])) == UNK  # at exactly tol_p: not proved free
    assert cov._point_label(with_first(np.nextafter(tol[0], np.inf))) == FREE
    assert cov._point_label(with_first(0.0)) == UNK
    assert cov._point_label(with_first(-tol[0])) == UNK  # at exactly -tol_p: not proved a contact
    assert cov._point_label(with_first(np.nextafter(-tol[0], -np.inf))) == OCC
    assert cov._point_label(-free) == OCC
    hull = copy.copy(cov)
    hull._contact_exact = np.arange(tol.size) != 0  # pair 0 measured as a hull
    assert hull._point_label(with_first(-1.0)) == UNK
    assert hull._point_label(-free) == OCC

    robot = load_robot(ROOT / "configs" / "robots" / "disk.yaml")
    scene = Scene((Obstacle("wall", "box", (1.0, 1.0, 1.0), (5.0, 5.0, 0.0)),), planar=True)
    dist = ExactDistance(robot, scene, "planar")
    assert len(dist.pairs) == 1
    one = SampleCovering.start(Certifier(dist, DisplacementBound.build(robot, dist.pairs, "link")),
                               samples=4, seed=0)
    t = float(np.broadcast_to(one._tol, (1,))[0])
    assert one._point_label(np.array([-1.0])) == OCC
    assert one._point_label(np.array([t])) == UNK
    assert one._point_label(np.array([1.0])) == FREE
    assert one.query_or_add(np.array([5.0, 5.0])) == Label.OCCUPIED
    assert one.query_or_add(np.array([1.0, 1.0])) == Label.FREE
    no_pair = ExactDistance(robot, Scene((), planar=True), "planar")
    empty = SampleCovering.start(Certifier(no_pair, DisplacementBound.build(robot, (), "link")),
                                 samples=4, seed=0)
    assert empty._point_label(np.zeros(0)) == FREE


def test_certify_keeps_local_balls_and_witnesses_only_where_asked(seed_cov):
    """SampleCovering._certify: on the 2R arm (link bound, L1 metric) some FREE balls are the
    local ones (their own weights, more volume than the global ball at the same sample: what
    _local_free is given the labels for); witness depths are used by batched evaluation and by
    lazy samples only with ``lazy_witnesses`` (coal depths on the Panda are not trusted, so
    without witnesses no OCCUPIED ball has a positive radius)."""
    cov = seed_cov
    C, R, L, _ = cov.balls()
    W = cov.ball_weights()
    free = np.flatnonzero((L == Label.FREE) & (R > 0))
    local = free[np.any(W[free] != cov.weights, axis=1)]
    assert local.size > 0
    r, lab, margin, W2, _ = cov.evaluate(C[local])
    np.testing.assert_array_equal(W2, W[local])
    np.testing.assert_array_equal(r, R[local])
    r_glob, lab_glob, _ = cov._balls(C[local], cov.certifier.distance.pair_distances_batch(C[local]))
    assert (lab_glob == Label.FREE).all() and (r != r_glob).all()

    cert = panda_table_certifier()
    rng = np.random.default_rng(6)
    Q = rng.uniform(cert.robot.lower, cert.robot.upper, size=(40, 7))
    occ = {}
    for flag in (False, True):
        lazy = SampleCovering.lazy(cert)
        lazy.lazy_witnesses = flag
        for q in Q:
            lazy.query_or_add(q)
        _, R, L, _ = lazy.balls()
        occ[flag] = int(np.sum((L == Label.OCCUPIED) & (R > 0)))
    assert occ[False] == 0 and occ[True] > 0
    r, lab, _, _, _ = SampleCovering.lazy(cert).evaluate(Q)
    assert np.any((lab == Label.OCCUPIED) & (r > 0))
