"""Regression: what the theory says about certified grids as the resolution grows.

Every test asserts a property that follows from the certification rules (cspace_ompl/bounds.py)
or from the problems' stated clearances, never a number copied from a run. Planning runs use fixed
seeds (common to all resolutions), few trials and short time limits; where planner randomness
enters, the slack is stated. The whole module runs in well under a minute on 2 cores.

Problems: configs/problems/narrow_2r.yaml (a narrow passage of known clearance
delta = 0.085637 rad in the max-norm) and configs/problems/seed_2r.yaml (the seed lesson's arm).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cspace_ompl.bench import clearance_prediction, completeness_sweep, grid_step
from cspace_ompl.bounds import DisplacementBound
from cspace_ompl.distance import ExactDistance
from cspace_ompl.maps.build import build_map
from cspace_ompl.planning import plan
from cspace_ompl.problem import load_problem

ROOT = Path(__file__).resolve().parents[2]
PROBLEMS = ROOT / "configs" / "problems"

#: Nested grids (each doubles the last), so labels can be compared cell by cell.
NARROW_RESOLUTIONS = (16, 32, 64, 128, 256, 512)
SEED_RESOLUTIONS = (8, 16, 32, 64)
TRIALS = 4
TIME = 1.0  # [s] per run
#: Planner randomness: success may drop by at most this many trials from one resolution to the next.
SLACK = 1


@pytest.fixture(scope="module")
def narrow():
    return load_problem(PROBLEMS / "narrow_2r.yaml")


@pytest.fixture(scope="module")
def seed_problem():
    return load_problem(PROBLEMS / "seed_2r.yaml")


@pytest.fixture(scope="module")
def narrow_sweep(narrow):
    runs: list = []
    maps: dict = {}
    rows = completeness_sweep(narrow, NARROW_RESOLUTIONS, ["link"], ["inner", "inner_walk", "outer"],
                              ["RRTConnect"], TRIALS, TIME, seed0=0, runs=runs, maps=maps)
    return rows, runs, maps


@pytest.fixture(scope="module")
def seed_sweep(seed_problem):
    runs: list = []
    rows = completeness_sweep(seed_problem, SEED_RESOLUTIONS, ["link"], ["inner", "inner_walk"],
                              ["RRTConnect"], 3, 0.5, seed0=100, runs=runs)
    return rows, runs


def _series(rows, approx):
    out = sorted((r for r in rows if r["approx"] == approx), key=lambda r: r["resolution"])
    assert out, f"no {approx} rows"
    return out


# ------------------------------------------------------------------------------- inner: soundness
@pytest.mark.parametrize("which", ["narrow", "seed"])
def test_inner_never_returns_a_path_that_fails_verification(which, narrow_sweep, seed_sweep):
    """Problem 1 of the seed: a path inside the inner approximation is collision-free. With
    certified motions plan() would raise on a violation; the sweep records that as a path that is
    found and not certified, so zero here means no inner path ever failed exact verification."""
    rows, runs = (narrow_sweep[0], narrow_sweep[1]) if which == "narrow" else seed_sweep
    inner_rows = [r for r in rows if r["approx"] in ("inner", "inner_walk")]
    assert sum(r["found"] for r in inner_rows) > 0, "the test needs some inner paths to check"
    for r in inner_rows:
        assert r["not_certified"] == 0, r
        assert r["colliding"] == 0, r
    for run in runs:
        if run.found and (" inner " in f" {run.key} " or "inner_walk" in run.key):
            assert run.certified, (run.key, run.seed, run.reason)
            assert run.reason == "certified"


# ------------------------------------------------------------------------------- inner: completeness
def test_inner_success_is_non_decreasing_in_resolution(narrow_sweep):
    """Refining a grid only adds FREE cells (test_labels_refine_monotonically), so the inner
    approximation grows with N; success may not fall by more than SLACK trials of planner luck."""
    rows = narrow_sweep[0]
    for approx in ("inner", "inner_walk"):
        found = [r["found"] for r in _series(rows, approx)]
        for a, b in zip(found, found[1:]):
            assert b >= a - SLACK, (approx, found)


def test_inner_is_complete_where_free_cells_connect(narrow_sweep):
    """Face-connected FREE cells joining start and goal contain an open start-goal channel, which a
    probabilistically complete planner restricted to FREE cells finds given time. Where the channel
    has just opened it is a few cells wide and a 1 s run may miss it (SLACK trials); at the finest
    grid it is wide and every seeded trial succeeds."""
    rows = narrow_sweep[0]
    connected = [r for r in rows if r["approx"] in ("inner", "inner_walk") and r["free_connected"]]
    assert connected, "no resolution tried connects start and goal through FREE cells"
    for r in connected:
        assert r["found"] >= r["trials"] - SLACK, r
    for approx in ("inner", "inner_walk"):
        finest = _series(rows, approx)[-1]
        assert finest["free_connected"] and finest["found"] == finest["trials"], finest


def test_free_connectivity_is_monotone_and_reached(narrow_sweep):
    """Once FREE cells connect start and goal they do at every finer (nested) grid, and as
    h -> 0 they do for any problem with a solution of positive workspace clearance (a cell is
    certified once h * sum_j coeff_pj < d_gamma - tol along the path: bench.clearance_prediction)."""
    rows = _series(narrow_sweep[0], "inner")
    flags = [bool(r["free_connected"]) for r in rows]
    for a, b in zip(flags, flags[1:]):
        assert b or not a, flags
    assert flags[-1], flags


def test_free_connectivity_respects_the_stated_clearance(narrow_sweep, narrow):
    """A face-connected chain of FREE cells of step h carries a path (centre -> shared face centre
    -> centre) keeping max-norm distance >= h / 2 from every collision; start and goal have more
    clearance than delta (narrow_2r.yaml). So FREE cells can connect only if h / 2 <= delta, i.e.
    N >= N* / 2: an earlier connection would mean a wrong clearance or an unsound FREE label."""
    pred = clearance_prediction(narrow)
    assert pred is not None and pred.norm == "max"
    for r in _series(narrow_sweep[0], "inner"):
        if r["free_connected"]:
            assert grid_step(narrow.robot, r["resolution"]) / 2 <= pred.clearance, r
            assert r["resolution"] >= pred.resolution / 2, r


# ------------------------------------------------------------------------------- maps
def _children(fine: np.ndarray, n: int) -> np.ndarray:
    """(N, ..., N, 2^n) view of the children of every parent cell of a (2N)^n label array."""
    N = fine.shape[0] // 2
    shape = []
    for _ in range(n):
        shape += [N, 2]
    x = fine.reshape(shape)
    axes = list(range(0, 2 * n, 2)) + list(range(1, 2 * n, 2))
    return x.transpose(axes).reshape((N,) * n + (2 ** n,))


@pytest.mark.parametrize("name,resolutions", [("narrow_2r", (8, 16, 32, 64, 128)),
                                              ("seed_2r", (8, 16, 32, 64, 128))])
def test_labels_refine_monotonically(name, resolutions):
    """Halving h keeps every certificate: a child centre c' is h/4 from its parent centre c, so
    d_p(c') >= d_p(c) - B_p(h/4) and, B_p being linear in the half-widths,
    d_p(c) - tol > B_p(h/2) gives d_p(c') - tol > B_p(h/4): FREE parents have FREE children; the
    same with the penetration depth for OCCUPIED. So FREE volume never falls, UNKNOWN never grows."""
    problem = load_problem(PROBLEMS / f"{name}.yaml")
    n = problem.robot.n
    maps = [build_map(problem.robot, problem.scene, method="grid", resolution=N, bound="link",
                      progress=False) for N in resolutions]
    for coarse, fine in zip(maps, maps[1:]):
        parent = coarse.labels_array()
        kids = _children(fine.labels_array(), n)
        for label in (1, 2):
            assert np.all(kids[parent == label] == label), (name, coarse.resolution, label)
        assert fine.volume_fractions().free >= coarse.volume_fractions().free
        assert fine.volume_fractions().unknown <= coarse.volume_fractions().unknown


@pytest.mark.parametrize("name", ["narrow_2r", "seed_2r"])
def test_free_volume_link_ge_joint_ge_global(name):
    """Pair by pair the link bound is at most the joint bound, which is at most the global bound
    (bounds.py, item 2), so each certifies FREE every cell the next one does."""
    problem = load_problem(PROBLEMS / f"{name}.yaml")
    for N in (8, 16, 32, 64, 128):
        labels = {b: build_map(problem.robot, problem.scene, method="grid", resolution=N, bound=b,
                               progress=False).labels_flat for b in ("link", "joint", "global")}
        assert np.all(labels["link"][labels["joint"] == 1] == 1), (name, N)
        assert np.all(labels["joint"][labels["global"] == 1] == 1), (name, N)
        free = {b: float(np.mean(v == 1)) for b, v in labels.items()}
        assert free["link"] >= free["joint"] >= free["global"], (name, N, free)


# ------------------------------------------------------------------------------- outer
def test_outer_paths_collide_by_at_most_the_cell_bound(narrow_sweep, narrow):
    """Outer states and motions avoid OCCUPIED cells. A configuration q of a non-OCCUPIED cell
    (centre c, |q - c|_j <= h_j / 2) has, for every convex pair, -d_p(c) - tol <= B_p(h/2), so
    d_p(q) >= d_p(c) - B_p(h/2) >= -(2 B_p(h/2) + tol) = -(h sum_j coeff_pj + tol): an outer path
    may collide, but never deeper than that, which falls to zero linearly with h. Checked on dense
    samples of every outer path of the sweep (sampling can only miss deeper points, never invent)."""
    rows, runs, maps = narrow_sweep
    dist = ExactDistance(narrow.robot, narrow.scene, narrow.backend)
    bound = DisplacementBound.build(narrow.robot, dist.pairs, "link")
    checked = 0
    for N in NARROW_RESOLUTIONS:
        cmap = maps[("link", N)]
        half = np.asarray(cmap.h) / 2 * (1 + 1e-6)
        limit = -(2 * bound.pair_bounds(half[None, :])[0] + dist.tolerance)  # (P,)
        # Only pairs with a true penetration depth can be certified OCCUPIED (bounds.py, item 3).
        limit = np.where(np.array([p.depth_exact for p in dist.pairs]), limit, -np.inf)
        for seed in range(TRIALS):
            res = plan(narrow, approx="outer", map=cmap, time=TIME, seed=seed)
            if not res.found:
                continue
            W = res.path
            dq = narrow.robot.difference(W[:-1], W[1:])
            t = np.linspace(0.0, 1.0, 201)
            Q = (W[:-1, None, :] + t[None, :, None] * dq[:, None, :]).reshape(-1, narrow.robot.n)
            D = dist.pair_distances_batch(Q)
            assert np.all(D >= limit[None, :] - 1e-12), (N, seed, float((D - limit).min()))
            checked += 1
    assert checked >= len(NARROW_RESOLUTIONS)


def test_outer_invalid_rate_falls_with_resolution(narrow):
    """The colliding configurations an outer planner may use lie in UNKNOWN cells, whose volume
    falls with h (test_labels_refine_monotonically) and whose depth falls linearly with h
    (test_outer_paths_collide_by_at_most_the_cell_bound). So the rate of returned outer paths that
    fail verification falls: non-increasing within a slack of 3 of 16 trials, and lower at the
    finest grid than at the coarsest. (It does NOT reach 0 at practical resolutions: outer paths
    graze the obstacles through the narrow passage.)"""
    trials = 16
    rows = completeness_sweep(narrow, (32, 256, 2048), ["link"], ["outer"], ["RRTConnect"],
                              trials, TIME, seed0=1000)
    series = _series(rows, "outer")
    assert all(r["found"] == trials for r in series), [r["found"] for r in series]
    bad = [r["not_certified"] for r in series]
    for a, b in zip(bad, bad[1:]):
        assert b <= a + 3, bad
    assert bad[-1] < bad[0], bad
