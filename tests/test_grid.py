"""UniformGrid: soundness of every certified cell, lookup, volumes, segment walks, resumable build."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cspace_ompl.bounds import DisplacementBound
from cspace_ompl.distance import ExactDistance
from cspace_ompl.errors import ConfigError
from cspace_ompl.maps.cells import Certifier, Label
from cspace_ompl.maps.grid import UniformGrid
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import PLANAR_HALF_HEIGHT, Obstacle, Scene
from scene_helpers import planar_box, seed_scene

ROBOTS = "configs/robots"
FREE, OCC, UNK = int(Label.FREE), int(Label.OCCUPIED), int(Label.UNKNOWN)


# ----------------------------------------------------------------------------- fixtures
def planar(robot, scene) -> ExactDistance:
    """The planar backend (fast, exact); the soundness oracles below are coal, a second backend.
    No fallback: a robot or scene it refused would make an oracle compare coal with coal."""
    return ExactDistance(robot, scene, "planar")


def certifier(distance: ExactDistance, kind: str = "link") -> Certifier:
    return Certifier(distance, DisplacementBound.build(distance.robot, distance.pairs, kind))


@pytest.fixture(scope="module")
def r2():
    robot = load_robot(f"{ROBOTS}/planar_2r.yaml")
    scene = seed_scene()
    return robot, scene, planar(robot, scene), ExactDistance(robot, scene, "coal")


@pytest.fixture(scope="module")
def grid64(r2):
    robot, scene, dist, _ = r2
    return UniformGrid.build(certifier(dist), 64)


# ----------------------------------------------------------------------------- soundness
def probe_points(lo: np.ndarray, hi: np.ndarray, rng: np.random.Generator, n_random: int) -> np.ndarray:
    """Corners, face centres, centre and seeded random points of every cell, (m, p, n)."""
    m, n = lo.shape
    c = (lo + hi) / 2
    pts = []
    for corner in itertools.product((0, 1), repeat=n):
        sel = np.array(corner, dtype=bool)
        pts.append(np.where(sel, hi, lo))
    for j in range(n):
        for side in (lo, hi):
            p = c.copy()
            p[:, j] = side[:, j]
            pts.append(p)
    pts.append(c)
    u = rng.uniform(size=(m, n_random, n))
    return np.concatenate([np.stack(pts, axis=1), lo[:, None, :] + u * (hi - lo)[:, None, :]], axis=1)


def assert_cells_sound(grid: UniformGrid, oracle: ExactDistance, cells: np.ndarray, n_random: int,
                       seed: int) -> tuple[int, int]:
    """Every probe of every FREE cell is collision-free, of every OCCUPIED cell colliding."""
    rng = np.random.default_rng(seed)
    lab = grid.labels_flat[cells]
    checked = []
    for label, want_free in ((FREE, True), (OCC, False)):
        sel = cells[lab == label]
        if sel.size == 0:
            checked.append(0)
            continue
        lo, hi = grid.cell_bounds(sel)
        P = probe_points(lo, hi, rng, n_random)
        d = oracle.distance_batch(P.reshape(-1, grid.n)).reshape(P.shape[:2])
        if want_free:
            bad = np.argwhere(d <= 0.0)
        else:
            bad = np.argwhere(d >= 0.0)
        assert bad.size == 0, (f"{Label(label).name} cell {sel[bad[0, 0]]} has probe "
                               f"{P[bad[0, 0], bad[0, 1]]} at distance {d[bad[0, 0], bad[0, 1]]}")
        checked.append(sel.size)
    return checked[0], checked[1]


@pytest.mark.parametrize("N", [32, 64])
def test_2r_every_certified_cell_is_sound(r2, N):
    robot, scene, dist, coal = r2
    grid = UniformGrid.build(certifier(dist), N)
    n_free, n_occ = assert_cells_sound(grid, coal, np.arange(grid.total), 20, seed=N)
    assert n_free > 0.4 * grid.total and n_occ > 0.1 * grid.total


def test_3link_random_cells_are_sound():
    robot = load_robot(f"{ROBOTS}/planar_3r.yaml")
    # A thick block (occupied cells need a penetration depth above the cell's displacement bound).
    scene = Scene((planar_box("block", 0.3, 2.5, 0.3, 2.5), planar_box("wall", -2.5, -0.9, -0.5, 0.5),
                   Obstacle("post", "cylinder", (0.15, 2 * PLANAR_HALF_HEIGHT), (-0.4, -1.0, 0.0))),
                  planar=True)
    grid = UniformGrid.build(certifier(planar(robot, scene)), 16)
    rng = np.random.default_rng(3)
    certified = np.flatnonzero(grid.labels_flat != UNK)
    cells = rng.choice(certified, size=min(400, certified.size), replace=False)
    n_free, n_occ = assert_cells_sound(grid, ExactDistance(robot, scene, "coal"), cells, 20, seed=4)
    assert n_free > 20 and n_occ > 20


def test_panda_two_joint_slice_is_sound():
    fixed = {"panda_joint1": 0.0, "panda_joint3": 0.0, "panda_joint5": 0.0, "panda_joint6": 1.6,
             "panda_joint7": 0.8}
    robot = load_robot("panda_collision", joints=["panda_joint2", "panda_joint4"], fixed=fixed)
    scene = Scene((Obstacle("table", "box", (0.8, 1.2, 0.1), (0.65, 0.0, 0.15)),))
    grid = UniformGrid.build(certifier(ExactDistance(robot, scene, "coal")), 32)
    # The oracle is python-fcl (another backend than the one that certified; ~3 ms a query):
    # the 200 FREE cells with the smallest margins and the 100 OCCUPIED cells with the largest
    # (closest to the obstacles' surfaces).
    occ = np.flatnonzero(grid.labels_flat == OCC)
    free = np.flatnonzero(grid.labels_flat == FREE)
    tight = [free[np.argsort(grid.margins[free])[:200]], occ[np.argsort(-grid.margins[occ])[:100]]]
    n_free, n_occ = assert_cells_sound(grid, ExactDistance(robot, scene, "fcl"),
                                       np.concatenate(tight), 3, seed=5)
    # coal's EPA depths are never trusted: OCCUPIED cells here come only from closed-form witness
    # depths (capsules against a box).
    assert free.size > 100 and occ.size > 20 and n_free == 200 and n_occ == min(100, occ.size)


def test_unbuilt_cells_are_unknown(r2):
    robot, scene, dist, _ = r2
    grid = UniformGrid.start(certifier(dist), 16)
    grid.build_step(100)
    assert np.all(grid.labels_flat[100:] == UNK)
    assert np.all(np.isneginf(grid.margins[100:]))
    assert grid.build_progress() == (100, 256)


def test_build_steps_at_the_ends(r2):
    """No queries certify nothing (zero or a negative count); a finished grid answers True at
    once and certifies nothing more, with or without a certifier; an unfinished one without a
    certifier says why it cannot go on."""
    from cspace_ompl.errors import MapFileError

    robot, scene, dist, _ = r2
    grid = UniformGrid.start(certifier(dist), 8)
    for q in (0, -5):
        assert not grid.build_step(q) and grid.build_progress() == (0, 64)
    assert grid.build_step(10) is False and grid.build_progress() == (10, 64)
    keep = grid.certifier
    grid.certifier = None
    with pytest.raises(MapFileError, match="^this grid was loaded without a certifier and cannot be built further$"):
        grid.build_step(10)
    grid.certifier = keep
    assert grid.build_step(1000) is True
    before = dist.queries
    assert grid.build_step(10) is True and dist.queries == before
    grid.certifier = None
    assert grid.build_step(10) is True and grid.build_progress() == (64, 64)


# ----------------------------------------------------------------------------- cells and lookup
def test_cells_are_the_partition_not_linspace(r2):
    robot, scene, dist, _ = r2
    grid = UniformGrid.start(certifier(dist), 4)
    c = grid.centres(np.arange(4))[:, 1]
    h = 2 * math.pi / 4
    assert np.allclose(c, -math.pi + (np.arange(4) + 0.5) * h)
    lo, hi, lab = grid.leaves()
    assert lo.shape == (16, 2) and hi.shape == (16, 2) and lab.dtype == np.uint8
    assert np.allclose(lo.min(axis=0), robot.lower) and np.allclose(hi.max(axis=0), robot.upper)
    assert np.isclose(np.prod(hi - lo, axis=1).sum(), np.prod(robot.upper - robot.lower))


def test_bad_resolution_is_refused(r2):
    robot, scene, dist, _ = r2
    with pytest.raises(ConfigError):
        UniformGrid.start(certifier(dist), (4, 4, 4))
    with pytest.raises(ConfigError):
        UniformGrid.start(certifier(dist), 0)


def containing_cells(grid: UniformGrid, q: np.ndarray) -> list[int]:
    """Flat indices of every closed cell containing q, up to the certified overlap of NEAR cells
    (brute force over the grid): each of their certificates covers q."""
    qw = grid.robot.wrap(q)
    lo, hi, _ = grid.leaves()
    tol = grid.near * grid.h
    lo, hi = lo - tol, hi + tol
    inside = np.all((lo <= qw) & (qw <= hi), axis=1)
    # Continuous joints: pi and -pi are the same configuration.
    for j in np.flatnonzero(grid.robot.wraps):
        if math.isclose(qw[j], -math.pi, abs_tol=1e-12):
            alt = qw.copy()
            alt[j] = math.pi
            inside |= np.all((lo <= alt) & (alt <= hi), axis=1)
    return np.flatnonzero(inside).tolist()


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.one_of(st.floats(-math.pi, math.pi), st.integers(0, 64)), min_size=2, max_size=2),
       st.integers(0, 3))
def test_lookup_returns_a_containing_cells_label(grid64, coords, shift):
    """Random q, including q exactly on faces and corners (integers pick the face k h)."""
    grid = grid64
    q = np.array([-math.pi + c * grid.h[j] if isinstance(c, int) else c
                  for j, c in enumerate(coords)], dtype=np.float64)
    q = q + 2 * math.pi * (shift - 1)  # continuous joints: any representative of the angle
    cells = containing_cells(grid, q)
    assert cells, "every configuration of the torus lies in some cell"
    labels = {int(grid.labels_flat[c]) for c in cells}
    got = grid.label_of(q.tolist())
    assert got == int(grid.labels(q[None, :])[0]) == int(grid.label(q))
    if got == FREE:
        assert FREE in labels
    elif got == OCC:
        assert OCC in labels
    else:
        assert not (labels == {FREE} or labels == {OCC})
    if len(cells) == 1:
        assert got == labels.pop()


def test_face_point_uses_any_certifying_cell(grid64):
    """A point on the face between a FREE and an UNKNOWN cell is free (the closed FREE cell)."""
    grid = grid64
    L = grid.labels_array()
    pairs = np.argwhere((L[:-1, :] == FREE) & (L[1:, :] == UNK))
    assert pairs.size
    i, j = pairs[0]
    q = grid.lower + np.array([i + 1, j + 0.5]) * grid.h  # the shared face
    assert grid.label_of(q.tolist()) == FREE
    assert grid.clearance(q) > 0


def test_outside_box_is_unknown():
    robot = load_robot(f"{ROBOTS}/planar_3r.yaml")
    scene = Scene((planar_box("wall", 0.9, 1.3, -0.4, 0.5),), planar=True)
    grid = UniformGrid.build(certifier(planar(robot, scene)), 6)
    q = np.array([math.pi + 0.01, 0.0, 0.0])
    assert grid.label_of(q.tolist()) == UNK and grid.labels(q[None])[0] == UNK
    assert grid.label_of([math.nan, 0.0, 0.0]) == UNK
    assert np.isneginf(grid.clearance(q))
    # The upper limit itself is inside (closed cells).
    edge = np.array([math.pi, 0.1, 0.1])
    assert grid.label_of(edge.tolist()) == grid.labels(edge[None])[0]


def test_clearance_is_a_lower_bound(r2, grid64):
    robot, scene, dist, coal = r2
    rng = np.random.default_rng(11)
    Q = rng.uniform(-math.pi, math.pi, size=(3000, 2))
    c = grid64.clearances(Q)
    lab = grid64.labels(Q)
    assert np.all(np.isfinite(c) == (lab == FREE))
    d = coal.distance_batch(Q)
    assert np.all(d[lab == FREE] >= c[lab == FREE])


def test_bound_order_link_joint_global(r2):
    robot, scene, dist, _ = r2
    vf = {k: UniformGrid.build(certifier(dist, k), 48).volume_fractions() for k in ("global", "joint", "link")}
    assert vf["link"].free >= vf["joint"].free >= vf["global"].free
    assert vf["link"].occupied >= vf["joint"].occupied >= vf["global"].occupied
    assert vf["link"].free > vf["global"].free


def test_unknown_volume_shrinks_with_resolution(r2):
    robot, scene, dist, _ = r2
    unknown = [UniformGrid.build(certifier(dist), N).volume_fractions().unknown for N in (8, 16, 32, 64)]
    assert all(a > b for a, b in zip(unknown, unknown[1:])), unknown


# ----------------------------------------------------------------------------- segments
def dense(grid: UniformGrid, qa, qb, k: int = 4001) -> np.ndarray:
    d = grid.robot.difference(qa, qb)
    return grid.robot.wrap(np.asarray(qa) + np.linspace(0, 1, k)[:, None] * d)


def test_segment_inside_free_region(grid64):
    grid = grid64
    L = grid.labels_array()
    i, j = np.argwhere(L[2:-2, 2:-2] == FREE)[0] + 2
    # Within one free cell, and across a run of FREE cells along joint 2.
    row = L[i]
    run_end = j
    while run_end + 1 < min(64, j + 20) and row[run_end + 1] == FREE:
        run_end += 1
    qa = grid.lower + np.array([i + 0.5, j + 0.3]) * grid.h
    qb = grid.lower + np.array([i + 0.5, run_end + 0.7]) * grid.h
    assert grid.segment_in_inner(qa, qb) and grid.segment_in_outer(qa, qb)
    cells = grid.segment_cells(qa, qb)
    assert len(cells) == run_end - j + 1


def test_segment_across_occupied_cell(grid64):
    grid = grid64
    L = grid.labels_array()
    # FREE and OCCUPIED cells never share a face (the face would be both): find a FREE cell with
    # an OCCUPIED cell a few cells further along joint 2.
    i, j, gap = next((i, j, gap) for i, j in np.argwhere(L[:, :-8] == FREE) for gap in range(2, 8)
                     if L[i, j + gap] == OCC)
    qa = grid.lower + np.array([i + 0.5, j + 0.5]) * grid.h
    qb = grid.lower + np.array([i + 0.5, j + gap + 0.5]) * grid.h
    assert not grid.segment_in_inner(qa, qb)
    assert not grid.segment_in_outer(qa, qb)


def test_segment_crossing_pi_goes_the_short_way(grid64):
    grid = grid64
    qa = np.array([3.0, 0.1])
    qb = np.array([-3.0, 0.1])
    cells = grid.segment_cells(qa, qb)
    k0 = grid.cell_index(cells)[:, 0]
    # From cell floor((3 + pi) / h) up through 63, then 0, 1, ...: never the middle of the torus.
    assert set(k0.tolist()) <= set(range(58, 64)) | set(range(0, 6))
    assert 63 in k0 and 0 in k0
    lab_dense = grid.labels(dense(grid, qa, qb))
    assert grid.segment_in_inner(qa, qb) == bool(np.all(lab_dense == FREE))
    # A segment along the seam theta1 = +-pi is inside the cells on both sides of it.
    assert set(grid.segment_cells([math.pi, -1.0], [math.pi, 1.0]).tolist()) <= \
        set(np.flatnonzero(np.arange(grid.total) // 64 == 0).tolist())


def test_segment_walk_agrees_with_dense_samples(r2, grid64):
    """Random segments: inner => every dense sample is FREE and collision-free; a dense OCCUPIED
    sample => not outer; every dense sample's cell is among the walked cells."""
    robot, scene, dist, coal = r2
    grid = grid64
    rng = np.random.default_rng(7)
    n_inner = 0
    for _ in range(150):
        qa = rng.uniform(-math.pi, math.pi, 2)
        qb = qa + rng.normal(scale=0.4, size=2)
        P = dense(grid, qa, qb)
        lab = grid.labels(P)
        inner, outer = grid.segment_in_inner(qa, qb), grid.segment_in_outer(qa, qb)
        if inner:
            n_inner += 1
            assert np.all(lab == FREE)
            assert np.all(coal.distance_batch(P[::20]) > 0)
        if np.any(lab == OCC):
            assert not outer
        walked = set(grid.segment_cells(qa, qb).tolist())
        primary, _ = grid._candidates(P)
        assert set(primary.tolist()) <= walked
    assert n_inner > 20


def test_segment_through_a_corner_is_conservative(r2):
    robot, scene, dist, _ = r2
    grid = UniformGrid.start(certifier(dist), 8)
    grid.labels_flat[:] = FREE
    # Diagonal through the corner of cells (2,2)/(3,3): make the side cell (2,3) UNKNOWN.
    grid.labels_flat[2 * 8 + 3] = UNK
    qa = grid.lower + np.array([2.5, 2.5]) * grid.h
    qb = grid.lower + np.array([3.5, 3.5]) * grid.h
    assert not grid.segment_in_inner(qa, qb)  # in doubt: not inner
    grid.labels_flat[2 * 8 + 3] = OCC
    assert grid.segment_in_outer(qa, qb)  # touching an OCCUPIED cell only at a corner: outer
    grid.labels_flat[2 * 8 + 3] = FREE
    assert grid.segment_in_inner(qa, qb)


def test_segment_leaving_the_box(r2):
    robot = load_robot(f"{ROBOTS}/planar_3r.yaml")
    scene = Scene((planar_box("wall", 0.9, 1.3, -0.4, 0.5),), planar=True)
    grid = UniformGrid.start(certifier(planar(robot, scene)), 6)
    grid.labels_flat[:] = FREE
    qa = np.array([3.0, 0.0, 0.0])
    qb = np.array([3.3, 0.0, 0.0])  # beyond the joint limit pi: revolute joints do not wrap
    assert not grid.segment_in_inner(qa, qb)
    assert grid.segment_in_outer(qa, qb)
    edge = np.array([math.pi, 0.0, 0.0])
    assert grid.segment_in_inner(qa, edge)
    grid.labels_flat[:] = OCC
    assert not grid.segment_in_outer(qb, qa)
    assert grid.segment_in_outer(qb, qb + 0.1)


# ----------------------------------------------------------------------------- build and storage
def test_build_in_steps_is_bit_identical(r2):
    robot, scene, dist, _ = r2
    ref = UniformGrid.build(certifier(dist), 40, batch=4096).to_arrays()
    grid = UniformGrid.start(certifier(dist), 40, batch=97)
    steps = 0
    for size in itertools.cycle((1, 7, 250, 13)):
        steps += 1
        if grid.build_step(size):
            break
        if steps % 5 == 0:  # resume from the stored state now and then
            grid = UniformGrid.from_arrays(grid.to_arrays(), certifier(dist))
    out = grid.to_arrays()
    for k in ("labels", "margins", "next_cell", "resolution", "lower", "upper"):
        assert np.array_equal(out[k], ref[k]), k
    assert grid.queries == grid.total == 1600


def test_arrays_round_trip(grid64, r2):
    robot, scene, dist, _ = r2
    arrays = grid64.to_arrays()
    assert all(isinstance(v, np.ndarray) and v.dtype.kind in "iufbU" for v in arrays.values())
    back = UniformGrid.from_arrays(arrays, certifier(dist))
    assert np.array_equal(back.labels_flat, grid64.labels_flat)
    assert np.array_equal(back.margins, grid64.margins)
    assert back.volume_fractions() == grid64.volume_fractions()
    Q = np.random.default_rng(0).uniform(-4, 4, size=(100, 2))
    assert np.array_equal(back.labels(Q), grid64.labels(Q))


def test_vectorised_walk_equals_scalar_walk(grid64):
    """The numpy walk (long segments) visits exactly the scalar walk's cells, corners included."""
    grid = grid64
    rng = np.random.default_rng(13)
    for scale in (0.05, 0.5, 3.0):
        for _ in range(60):
            qa = rng.uniform(-3.3, 3.3, 2)
            qb = qa + rng.normal(scale=scale, size=2)
            t0, dt = grid._segment_units(qa, qb)
            main, extra = grid._walk_arrays(t0, dt)
            walked = list(grid._walk(t0, dt))
            assert main.tolist() == [f for f, m in walked if m]
            assert extra.tolist() == [f for f, m in walked if not m]
    # Exact diagonals through cell corners, forwards and backwards, and across the seam.
    for a, b in (((3, 3), (40, 40)), ((40, 40), (3, 3)), ((60, 10), (70, 20)), ((5, 60), (-7, 72))):
        qa, qb = grid.lower + np.array(a) * grid.h, grid.lower + np.array(b) * grid.h
        t0, dt = grid._segment_units(qa, qb)
        main, extra = grid._walk_arrays(t0, dt)
        walked = list(grid._walk(t0, dt))
        assert main.tolist() == [f for f, m in walked if m]
        assert sorted(extra.tolist()) == sorted(f for f, m in walked if not m)
        assert extra.size > 0


def test_walks_agree_in_three_dimensions():
    robot = load_robot(f"{ROBOTS}/planar_3r.yaml")
    scene = Scene((planar_box("wall", 0.9, 1.3, -0.4, 0.5),), planar=True)
    grid = UniformGrid.build(certifier(planar(robot, scene)), 20)
    rng = np.random.default_rng(17)
    for _ in range(80):
        qa = rng.uniform(-3.1, 3.1, 3)
        qb = np.clip(qa + rng.normal(scale=1.5, size=3), -math.pi, math.pi)
        t0, dt = grid._segment_units(qa, qb)
        main, extra = grid._walk_arrays(t0, dt)
        walked = list(grid._walk(t0, dt))
        assert main.tolist() == [f for f, m in walked if m]
        lab = grid.labels(dense(grid, qa, qb, 2001))
        if grid.segment_in_inner(qa, qb):
            assert np.all(lab == FREE)
        if np.any(lab == OCC):
            assert not grid.segment_in_outer(qa, qb)
