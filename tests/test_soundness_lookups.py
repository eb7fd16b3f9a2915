"""Red-team soundness tests of map lookups and walks: float32, NaN, infinite and huge inputs, cell
faces and corners computed several ways, map files of another robot or scene.

Each bug the red team found has a regression test (named after what was unsound); the other
tests are adversarial checks that found nothing, kept so that they keep finding nothing.
Shared fixtures (arm2, thick3, the Panda problem) live in conftest.py.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from ompl import base as ob

from cspace_ompl.bounds import DisplacementBound
from cspace_ompl.distance import ExactDistance
from cspace_ompl.maps.cells import Label
from cspace_ompl.maps.covering import SampleCovering
from cspace_ompl.maps.grid import UniformGrid
from cspace_ompl.maps.tree import CellTree
from cspace_ompl.ompl.spaces import make_converters, make_space
from cspace_ompl.ompl.validity import make_checker
from cspace_ompl.problem import load_problem
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import Scene
from cspace_ompl.segment import certify_segment
from scene_helpers import planar_box
from soundness_helpers import FREE, OCC, angle_gap, certifier


@pytest.fixture(scope="module")
def seed_grid():
    p = load_problem("configs/problems/seed_2r.yaml")
    dist = ExactDistance(p.robot, p.scene, "planar")
    return p, dist, UniformGrid.build(certifier(dist), 257)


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


@pytest.mark.parametrize("kind", ["grid", "tree"])
def test_walks_through_cell_corners_only_vouch_for_free_points(kind):
    """Segments through corners of FREE cells where a non-FREE cell meets them (touching the
    segment only at the corner when it is off the diagonal), both diagonals, both directions.
    The grid refuses every one (its documented rule: every cell touching a corner the segment
    passes through must be FREE). The tree certifies some: then every point of the segment (the
    corner itself and 1e-12 either side included) lies in the closed box of a FREE leaf (checked
    from the exported boxes, not by the walk's own lookup) and is free by coal."""
    p = load_problem("configs/problems/seed_2r.yaml")
    cert = certifier(ExactDistance(p.robot, p.scene, "planar"))
    m = UniformGrid.build(cert, 32) if kind == "grid" else CellTree.start(cert, r_min=0.05).build()
    coal = ExactDistance(p.robot, p.scene, "coal")
    lo, hi, lab = m.leaves()
    flo, fhi = lo[lab == FREE], hi[lab == FREE]
    free_corners = np.unique(np.vstack([np.where(np.array(c, bool), fhi, flo)
                                        for c in itertools.product((0, 1), repeat=2)]), axis=0)
    # corners a non-FREE cell meets: a point just off the corner (beyond the grid's near-face
    # band) is not FREE
    off = np.array(list(itertools.product((-1e-5, 1e-5), repeat=2)))
    near = np.stack([m.labels(free_corners + o) for o in off], axis=1)
    corners = free_corners[(near != FREE).any(axis=1) & (near == FREE).any(axis=1)]
    corners = corners[np.all((corners > p.robot.lower) & (corners < p.robot.upper), axis=1)]
    assert corners.shape[0] > 20
    rng = np.random.default_rng(1)
    S = np.concatenate([np.linspace(0.0, 1.0, 801), [0.5 - 1e-12, 0.5 + 1e-12]])
    certified = 0
    for c in corners[rng.permutation(corners.shape[0])[:60]]:
        for d in ((1.0, 1.0), (1.0, -1.0)):
            step = np.array(d) * 10 ** rng.uniform(-4, -1.5)
            for a, b in ((c - step, c + step), (c + step, c - step)):
                if not m.segment_in_inner(a, b):
                    continue
                certified += 1
                Q = a + S[:, None] * (b - a)
                slack = 1e-12
                held = ((Q[:, None, :] >= flo[None] - slack) & (Q[:, None, :] <= fhi[None] + slack)).all(axis=2)
                assert held.any(axis=1).all(), (kind, a.tolist(), b.tolist())
                assert not coal.in_collision_batch(Q).any(), (kind, a.tolist(), b.tolist())
    if kind == "grid":
        assert certified == 0
    else:
        assert certified > 10
