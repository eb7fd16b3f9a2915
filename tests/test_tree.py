"""CellTree: soundness of every certified leaf, budgets, resumable builds, lazy refinement, walks."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

from cspace_ompl.bounds import DisplacementBound
from cspace_ompl.distance import ExactDistance
from cspace_ompl.errors import ConfigError, MapMismatch
from cspace_ompl.maps.cells import Certifier, Label
from cspace_ompl.maps.tree import CellTree, segment_pieces
from cspace_ompl.problem import load_problem
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import Obstacle, Scene

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "configs" / "problems"


def problem_certifier(name: str, bound: str = "link") -> Certifier:
    prob = load_problem(PROBLEMS / f"{name}.yaml")
    dist = ExactDistance(prob.robot, prob.scene, prob.backend)
    return Certifier(dist, DisplacementBound.build(prob.robot, dist.pairs, bound))


def panda_table_certifier() -> Certifier:
    """panda_collision (7 joints, self-collision on) over a small table with two boxes on it."""
    robot = load_robot("panda_collision")
    scene = Scene(obstacles=(
        Obstacle("table", "box", (0.6, 1.0, 0.04), (0.65, 0.0, 0.28)),
        Obstacle("box1", "box", (0.15, 0.15, 0.2), (0.55, 0.25, 0.4)),
        Obstacle("box2", "box", (0.1, 0.1, 0.3), (0.6, -0.3, 0.45)),
    ))
    dist = ExactDistance(robot, scene, "coal")
    return Certifier(dist, DisplacementBound.build(robot, dist.pairs, "link"))


@pytest.fixture(scope="module")
def seed_cert() -> Certifier:
    return problem_certifier("seed_2r")


@pytest.fixture(scope="module")
def seed_tree(seed_cert) -> CellTree:
    return CellTree.start(seed_cert, r_min=0.02).build()


def box_probes(lo: np.ndarray, hi: np.ndarray, rng: np.random.Generator, corners: int = 8,
               interior: int = 4) -> np.ndarray:
    """Centre, the 2n face centres, corners (all when 2^n <= corners, else random ones) and
    random interior points of the box [lo, hi]."""
    n = lo.shape[0]
    c = 0.5 * (lo + hi)
    pts = [c]
    for j in range(n):
        for v in (lo[j], hi[j]):
            p = c.copy()
            p[j] = v
            pts.append(p)
    if 2 ** n <= corners:
        bits = (np.arange(2 ** n)[:, None] >> np.arange(n)) & 1
    else:
        bits = rng.integers(0, 2, size=(corners, n))
    pts.extend(np.where(bits == 1, hi, lo))
    pts.extend(lo + rng.random((interior, n)) * (hi - lo))
    return np.array(pts)


def assert_leaves_sound(tree: CellTree, cert: Certifier, rng: np.random.Generator,
                        max_leaves: int | None = None) -> tuple[int, int]:
    lo, hi, lab = tree.leaves()
    counts = []
    for want in (Label.FREE, Label.OCCUPIED):
        ids = np.flatnonzero(lab == want)
        if max_leaves is not None and ids.size > max_leaves:
            ids = rng.choice(ids, max_leaves, replace=False)
        if ids.size == 0:
            counts.append(0)
            continue
        P = np.vstack([box_probes(lo[i], hi[i], rng) for i in ids])
        d = cert.distance.distance_batch(P)
        if want == Label.FREE:
            assert np.all(d > 0.0), f"FREE leaf holds a colliding configuration (d = {d.min():.3g})"
        else:
            assert np.all(d <= 0.0), f"OCCUPIED leaf holds a free configuration (d = {d.max():.3g})"
        counts.append(int(ids.size))
    return counts[0], counts[1]


# ---------------------------------------------------------------------------- soundness
def test_seed_2r_leaves_sound(seed_tree, seed_cert):
    nf, no = assert_leaves_sound(seed_tree, seed_cert, np.random.default_rng(0))
    assert nf > 100 and no > 100
    vf = seed_tree.volume_fractions()
    assert vf.free > 0.6 and vf.occupied > 0.2
    assert vf.queries == seed_tree.queries == seed_tree.node_count


@pytest.mark.parametrize("bound", ["global", "joint"])
def test_seed_2r_other_bounds_sound(bound):
    cert = problem_certifier("seed_2r", bound)
    tree = CellTree.start(cert, r_min=0.05, budget=3000).build()
    assert_leaves_sound(tree, cert, np.random.default_rng(1), max_leaves=300)


@pytest.mark.parametrize("split", ["binary", "full"])
def test_three_link_leaves_sound(split):
    cert = problem_certifier("three_link")
    tree = CellTree.start(cert, r_min=0.05, split=split, budget=4000).build()
    nf, _ = assert_leaves_sound(tree, cert, np.random.default_rng(2), max_leaves=400)
    assert nf > 0
    assert tree.queries <= 4000


def test_labels_agree_with_exact_distance(seed_tree, seed_cert):
    rng = np.random.default_rng(3)
    Q = rng.uniform(-np.pi, np.pi, size=(5000, 2))
    lab = seed_tree.labels(Q)
    d = seed_cert.distance.distance_batch(Q)
    assert np.all(d[lab == Label.FREE] > 0.0)
    assert np.all(d[lab == Label.OCCUPIED] <= 0.0)
    assert np.mean(lab != Label.UNKNOWN) > 0.9
    single = np.array([int(seed_tree.label(q)) for q in Q[:500]])
    np.testing.assert_array_equal(single, lab[:500])
    clear = seed_tree.clearances(Q[:500])
    free = lab[:500] == Label.FREE
    assert np.all(clear[free] > 0.0) and np.all(clear[free] <= d[:500][free])
    assert np.all(np.isneginf(clear[~free]))


def test_split_plane_points(seed_tree, seed_cert):
    """Points exactly on leaf faces and corners get a sound label (the upper-child rule)."""
    lo, hi, lab = seed_tree.leaves()
    P = np.vstack([lo, hi, np.c_[lo[:, 0], hi[:, 1]]])
    P = P[np.all(P < np.pi, axis=1)]
    got = seed_tree.labels(P)
    d = seed_cert.distance.distance_batch(P)
    assert np.all(d[got == Label.FREE] > 0.0)
    assert np.all(d[got == Label.OCCUPIED] <= 0.0)


def test_wraparound_lookup(seed_tree):
    rng = np.random.default_rng(4)
    Q = rng.uniform(-np.pi, np.pi, size=(500, 2))
    shift = rng.integers(-2, 3, size=(500, 2)) * 2 * np.pi
    np.testing.assert_array_equal(seed_tree.labels(Q), seed_tree.labels(Q + shift))
    for q, s in zip(Q[:50], shift[:50]):
        assert seed_tree.label(q) == seed_tree.label(q + s)
    assert seed_tree.label([np.pi, 0.3]) == seed_tree.label([-np.pi, 0.3])


# ---------------------------------------------------------------------------- budgets, resume
def test_budget_stops_and_volume_is_monotone(seed_cert):
    free, occ = [], []
    for budget in (100, 300, 1000, 3000):
        tree = CellTree.start(seed_cert, r_min=0.02, budget=budget)
        while not tree.build_step(64):
            pass
        assert tree.queries <= budget
        assert tree.queries >= budget - 1  # binary splits cost 2: at most one query left over
        vf = tree.volume_fractions()
        free.append(vf.free)
        occ.append(vf.occupied)
    assert free == sorted(free) and occ == sorted(occ)
    assert free[-1] > free[0]


def _same_arrays(a: dict, b: dict) -> bool:
    if a.keys() != b.keys():
        return False
    return all(np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f") for k in a)


def test_interrupted_build_is_bit_identical(seed_cert):
    ref = CellTree.start(seed_cert, r_min=0.02, budget=2500).build(step=10_000)
    tree = CellTree.start(seed_cert, r_min=0.02, budget=2500)
    tree.build_step(3)
    for step in (7, 64, 2, 500):
        tree = CellTree.from_arrays(tree.to_arrays(), seed_cert)
        tree.build_step(step)
    while not tree.build_step(33):
        pass
    assert _same_arrays(ref.to_arrays(), tree.to_arrays())
    lo, up = tree.build_progress()
    assert lo == up == 2500


def test_unbudgeted_build_is_step_independent(seed_cert):
    a = CellTree.start(seed_cert, r_min=0.1).build(step=5)
    b = CellTree.start(seed_cert, r_min=0.1).build(step=100_000)
    assert _same_arrays(a.to_arrays(), b.to_arrays())
    done, total = a.build_progress()
    assert done == total == a.queries


def test_arrays_are_plain_and_load_without_pickle(seed_tree, seed_cert):
    arrays = seed_tree.to_arrays()
    assert all(v.dtype.kind in "biufU" for v in arrays.values())
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    buf.seek(0)
    with np.load(buf, allow_pickle=False) as f:
        loaded = {k: f[k] for k in f.files}
    back = CellTree.from_arrays(loaded, seed_cert)
    Q = np.random.default_rng(5).uniform(-np.pi, np.pi, size=(300, 2))
    np.testing.assert_array_equal(back.labels(Q), seed_tree.labels(Q))


def test_from_arrays_refuses_another_scene(seed_tree):
    other = problem_certifier("narrow_2r")
    with pytest.raises(MapMismatch):
        CellTree.from_arrays(seed_tree.to_arrays(), other)


def test_parameter_errors(seed_cert):
    with pytest.raises(ConfigError):
        CellTree.start(seed_cert, r_min=0.0)
    with pytest.raises(ConfigError):
        CellTree.start(seed_cert, split="quad")
    with pytest.raises(ConfigError):
        CellTree.start(seed_cert).build_step(1)
    with pytest.raises(ConfigError):
        CellTree.lazy(panda_table_certifier(), split="full")


# ---------------------------------------------------------------------------- segments
def dense(robot, qa, qb, k=600) -> np.ndarray:
    t = np.linspace(0.0, 1.0, k)[:, None]
    return np.asarray(qa) + t * robot.difference(qa, qb)


def test_segment_pieces_cover_the_short_way(seed_cert):
    robot = seed_cert.robot
    qa, qb = np.array([3.0, -3.0]), np.array([-3.0, 3.0])  # both joints cross +-pi
    pieces = segment_pieces(robot, qa, qb)
    assert len(pieces) == 2
    assert pieces[0][2] == 0.0 and pieces[-1][3] == 1.0
    for a, d, t0, t1 in pieces:
        for t in np.linspace(t0, t1, 7):
            x = a + t * d
            assert np.all(x >= -np.pi - 1e-12) and np.all(x <= np.pi + 1e-12)
            np.testing.assert_allclose(robot.wrap(x), robot.wrap(qa + t * d), atol=1e-12)


def test_segment_walks_sound(seed_tree, seed_cert):
    robot = seed_cert.robot
    rng = np.random.default_rng(6)
    inner = outer_hits = 0
    for _ in range(250):
        qa = rng.uniform(-np.pi, np.pi, 2)
        qb = qa + rng.normal(scale=0.4, size=2)
        P = dense(robot, qa, qb)
        if seed_tree.segment_in_inner(qa, qb):
            inner += 1
            assert np.all(seed_tree.labels(P) == Label.FREE)
            assert np.all(seed_cert.distance.distance_batch(P) > 0.0)
            assert seed_tree.segment_in_outer(qa, qb)
        if not seed_tree.segment_in_outer(qa, qb):
            outer_hits += 1
            assert seed_cert.distance.distance_batch(dense(robot, qa, qb, 4000)).min() < 0.01
    assert inner > 30 and outer_hits > 30


def test_segment_across_the_seam(seed_tree, seed_cert):
    """theta1 = pi is free in the seed scene: a short segment through +-pi stays inside."""
    qa, qb = np.array([np.pi - 0.05, 0.3]), np.array([-np.pi + 0.05, 0.35])
    assert seed_cert.distance.distance_batch(dense(seed_cert.robot, qa, qb)).min() > 0.05
    assert seed_tree.segment_in_inner(qa, qb)
    assert seed_tree.segment_in_inner(qb, qa)
    assert not seed_tree.segment_in_inner(np.array([1.5, 0.0]), np.array([1.6, 0.0]))


# ---------------------------------------------------------------------------- lazy
def test_lazy_2r_matches_and_learns(seed_cert):
    tree = CellTree.lazy(seed_cert, r_min=0.02)
    assert tree.queries == 0
    rng = np.random.default_rng(7)
    Q = rng.uniform(-np.pi, np.pi, size=(40, 2))
    lab = np.array([int(tree.label(q)) for q in Q])
    spent = tree.queries
    assert spent > 0
    d = seed_cert.distance.distance_batch(Q)
    assert np.all(d[lab == Label.FREE] > 0.0) and np.all(d[lab == Label.OCCUPIED] <= 0.0)
    np.testing.assert_array_equal(tree.labels(Q), lab)  # already learned: no new query
    assert tree.queries == spent
    assert_leaves_sound(tree, seed_cert, rng)
    qa, qb = np.array([2.4, 0.3]), np.array([2.9, 0.5])
    tree.segment_in_inner(qa, qb)
    assert tree.queries > spent


def test_lazy_panda_table():
    cert = panda_table_certifier()
    robot = cert.robot
    tree = CellTree.lazy(cert, r_min=0.02)
    rng = np.random.default_rng(8)
    Q = rng.uniform(robot.lower, robot.upper, size=(12, 7))
    lab = tree.labels(Q)
    d = cert.distance.distance_batch(Q)
    assert np.all(d[lab == Label.FREE] > 0.0)
    assert np.all(d[lab == Label.OCCUPIED] <= 0.0)
    assert np.any(lab == Label.FREE)
    spent = tree.queries
    assert tree.label(Q[int(np.argmax(lab == Label.FREE))]) == Label.FREE
    assert tree.queries == spent
    nf, _ = assert_leaves_sound(tree, cert, rng, max_leaves=60)
    assert nf > 0


def test_segment_along_joint_limits():
    """Revolute limits of the 3-link arm: a segment on the box boundary is walked, not refused."""
    cert = problem_certifier("three_link")
    tree = CellTree.start(cert, r_min=0.05, budget=3000).build()
    robot = cert.robot
    prob = load_problem(PROBLEMS / "three_link.yaml")
    qa = prob.start.copy()
    qa[0] = robot.upper[0]
    qb = qa.copy()
    qb[1] += 0.05
    lab_a, lab_b = tree.label(qa), tree.label(qb)
    if lab_a == Label.FREE and lab_b == Label.FREE:
        assert tree.segment_in_inner(qa, qb) == bool(np.all(tree.labels(dense(robot, qa, qb)) == Label.FREE))
    assert not tree.segment_in_inner(qa, qa + np.array([0.1, 0.0, 0.0]))  # leaves the box


def test_promise_order_certifies_panda_free_leaves_where_volume_order_certifies_none():
    """Largest-first refinement in 7-D halves every box about equally and certifies nothing in a
    few thousand queries; splitting by promise dives to certifiable boxes. 40 FREE leaves are
    audited with the independent fcl backend (centre, face centres, corners, interior points;
    scripts/bench_tree.py audits all of them at 20000 queries)."""
    from cspace_ompl.maps.tree import ORDERS

    assert ORDERS == ("promise", "volume")
    trees = {}
    for order in ORDERS:
        cert = panda_table_certifier()
        trees[order] = CellTree.start(cert, r_min=1e-3, budget=4000, order=order).build(step=512)
    lo, hi, lab = trees["volume"].leaves()
    assert not (lab == Label.FREE).any()
    lo, hi, lab = trees["promise"].leaves()
    free = np.flatnonzero(lab == Label.FREE)
    assert free.size >= 200
    oracle = ExactDistance(cert.robot, cert.distance.scene, "fcl")
    rng = np.random.default_rng(4)
    audit = rng.choice(free, 40, replace=False)
    P = np.vstack([box_probes(lo[k], hi[k], rng, corners=8, interior=2) for k in audit])
    assert np.all(oracle.distance_batch(P) > 0.0)


def test_rounds_keep_the_build_identical_across_chunks_and_resumes_in_both_orders(seed_cert):
    for order in ("promise", "volume"):
        ref = CellTree.start(seed_cert, r_min=0.01, budget=1500, order=order).build(step=10_000)
        tree = CellTree.start(seed_cert, r_min=0.01, budget=1500, order=order)
        for step in (2, 5, 130, 3):
            tree.build_step(step)
            tree = CellTree.from_arrays(tree.to_arrays(), seed_cert)
        tree.build(step=17)
        assert tree.order == order and _same_arrays(ref.to_arrays(), tree.to_arrays())


def test_promise_order_beats_volume_order_on_the_three_link_arm():
    """Same budget, more certified FREE volume (scripts/bench_tree.py measures the ratio to the
    uniform grid)."""
    cert = problem_certifier("three_link")
    free = {order: CellTree.start(cert, r_min=1e-3, budget=2000, order=order).build()
            .volume_fractions().free for order in ("promise", "volume")}
    assert free["promise"] > 1.15 * free["volume"]


def test_each_node_is_certified_as_a_box_that_holds_it_and_keeps_its_batch_results():
    """CellTree._certify sends node [lo, hi] as Box(c, h) with c - h <= lo and c + h >= hi in
    exact arithmetic (h rounded up by one ulp: at most two ulps beyond the larger exact
    distance from c to a face),
    one query per node, and stores the batch's label, margin and promise unchanged (the lists
    that single-point lookups read included). Cells of [-pi, pi] split at non-dyadic edges, so
    the rounding of c and h shows."""
    from fractions import Fraction

    cert = problem_certifier("seed_2r")
    tree = CellTree.start(cert, r_min=0.05, budget=600)
    calls: list = []
    certify_boxes, certify_nodes = cert.certify_boxes, tree._certify

    def record_boxes(c, h):
        batch = certify_boxes(c, h)
        calls[-1].append((np.array(c, copy=True), np.array(h, copy=True), batch))
        return batch

    def record_nodes(idx):
        calls.append([np.array(idx, copy=True)])
        certify_nodes(idx)

    cert.certify_boxes = record_boxes  # type: ignore[method-assign]
    tree._certify = record_nodes  # type: ignore[method-assign]
    tree.build(step=64)
    calls = [c for c in calls if len(c[0])]
    assert calls and all(len(c) == 2 for c in calls)
    idx = np.concatenate([c[0] for c in calls])
    C = np.vstack([c[1][0] for c in calls])
    H = np.vstack([c[1][1] for c in calls])
    assert len(np.unique(idx)) == idx.size == tree.queries == tree.node_count
    lo, hi = tree._lo[idx], tree._hi[idx]
    uneven = 0
    for ci, hi_, lo_, up_ in zip(C.ravel().tolist(), H.ravel().tolist(), lo.ravel().tolist(),
                                  hi.ravel().tolist()):
        c, h, a, b = Fraction(ci), Fraction(hi_), Fraction(lo_), Fraction(up_)
        assert c - h <= a and c + h >= b
        assert h - max(b - c, c - a) <= 2 * Fraction(np.spacing(hi_))
        uneven += (up_ - ci) != (ci - lo_)
    assert uneven > 0  # the test reaches cells whose float centre is off the exact one
    labels = np.concatenate([c[1][2].labels for c in calls])
    np.testing.assert_array_equal(tree._label[idx], labels)
    assert tree._label.dtype == np.uint8
    assert [tree._label_l[i] for i in idx.tolist()] == labels.astype(int).tolist()
    assert all(type(tree._label_l[i]) is int for i in idx.tolist())
    np.testing.assert_array_equal(tree._margin[idx], np.concatenate([c[1][2].margin for c in calls]))
    np.testing.assert_array_equal(tree._promise[idx],
                                  np.concatenate([c[1][2].promise for c in calls]))
    assert tree._cert[idx].all() and all(tree._cert_l[i] is True for i in idx.tolist())
    assert (Label.FREE in labels) and (Label.OCCUPIED in labels)
