"""plan() and verify(): inner paths are always certified and densely collision-free."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from cspace_ompl.distance import ExactDistance
from cspace_ompl.distance.lower import closed_forms
from cspace_ompl.errors import ConfigError, PlanningError
from cspace_ompl.maps.selection import MapOptions
from cspace_ompl.planning import (NO_SO2_PLANNERS, PLANNERS, PlanResult, load_path, plan, save_path, verify)
from cspace_ompl.problem import load_problem
from soundness_helpers import dense_free


@pytest.fixture(scope="module")
def seed():
    return load_problem("configs/problems/seed_2r.yaml")


@pytest.fixture(scope="module")
def narrow():
    return load_problem("configs/problems/narrow_2r.yaml")




def check_inner(problem, seeds, **kw):
    found = 0
    for s in seeds:
        r = plan(problem, approx="inner", seed=s, time=5.0, **kw)
        if not r.found:
            continue
        found += 1
        assert r.verification.certified, r.verification
        assert np.allclose(r.path[0], problem.start) and np.allclose(r.path[-1], problem.goal)
        assert dense_free(problem, r.path)
        again = verify(problem, r.path)
        assert again.certified and again.queries > 0
    assert found == len(seeds)


def test_inner_paths_seed_2r(seed):
    check_inner(seed, [0, 1, 2, 3])


def test_inner_paths_seed_2r_simplified(seed):
    check_inner(seed, [5, 6], simplify=True)


def test_inner_paths_three_link():
    check_inner(load_problem("configs/problems/three_link.yaml"), [0, 1])


@pytest.mark.heavy
def test_inner_paths_panda(panda_problem):
    check_inner(panda_problem, [0, 1, 2])


def test_inner_path_panda_one_seed(panda_problem):
    problem = panda_problem
    r = plan(problem, approx="inner", seed=0, time=10.0)
    assert r.found and r.verification.certified
    assert dense_free(problem, r.path, step=5e-3)  # 5 mrad keeps the default run fast


def test_narrow_passage_outer_vs_inner(narrow):
    assert narrow.clearance == pytest.approx(0.085637)
    # 16 cells per joint: cells 0.39 rad wide, more than four times the passage's clearance.
    coarse_inner = plan(narrow, approx="inner", map_options=MapOptions(resolution=16), time=1.0, seed=0)
    assert not coarse_inner.found
    assert "no path in the inner approximation at resolution 16" in coarse_inner.message
    coarse_outer = plan(narrow, approx="outer", map_options=MapOptions(resolution=16), time=2.0, seed=0)
    assert coarse_outer.found  # complete at this resolution; the path may collide
    if coarse_outer.verification.certified:  # outer paths carry no guarantee, but a certificate does
        assert dense_free(narrow, coarse_outer.path)
    fine = plan(narrow, approx="inner", map_options=MapOptions(resolution=256), time=5.0, seed=0)
    assert fine.found and fine.verification.certified and dense_free(narrow, fine.path)


@pytest.mark.parametrize("planner", PLANNERS)
def test_each_planner_runs(seed, planner):
    if planner in NO_SO2_PLANNERS:
        with pytest.raises(PlanningError, match="SO2"):
            plan(seed, planner=planner)
        problem = load_problem("configs/problems/three_link.yaml")  # bounded joints
        r = plan(problem, approx="inner", planner=planner, time=0.5, seed=1)
    else:
        r = plan(seed, approx="inner", planner=planner, time=2.0, seed=1)
    assert r.planner == planner
    assert r.found, r.message
    assert r.verification.certified


@pytest.mark.parametrize("planner", ["KPIECE1", "BKPIECE1", "LBKPIECE1", "NoSuchPlanner"])
def test_unsafe_or_unknown_planners_refused(seed, planner):
    with pytest.raises(PlanningError, match="RRTConnect"):
        plan(seed, planner=planner)


def test_wraparound_across_pi(seed):
    # Both configurations point the arm left; the short way between them crosses theta1 = pi.
    p = dataclasses.replace(seed, start=np.array([3.0, 0.0]), goal=np.array([-3.0, 0.0]))
    r = plan(p, approx="inner", seed=0, time=2.0)
    assert r.found and r.verification.certified and dense_free(p, r.path)
    raw = np.abs(np.diff(r.path[:, 0]))
    assert np.any(raw > math.pi)  # some segment's coordinates jump: it crosses +-pi
    assert r.length < 3.0  # near the short way (0.28 rad), not around the torus (> 5.7 rad)


def test_exact_mode_and_counters(seed):
    r = plan(seed, approx="exact", seed=2, time=2.0)
    assert r.found and r.verification.certified and r.map_hash is None
    assert r.validity_checks > 0 and r.motion_checks > 0
    # The lazy filter answers from the compiled closed forms where they decide
    # (cspace_ompl/distance/filters.py): the exact backend is then asked nothing while planning.
    pb = closed_forms(ExactDistance(seed.robot, seed.scene, seed.backend))
    assert (r.distance_queries == 0) if pb is not None and pb.compiled else r.distance_queries > 0


def test_start_or_goal_in_collision(seed):
    bad = dataclasses.replace(seed, goal=np.array([math.pi / 2, 0.0]))  # through the upper box
    with pytest.raises(PlanningError, match=r"goal configuration is in collision: link1 / "):
        plan(bad)


def test_discrete_motions_never_raise(seed):
    """A discrete motion check (0.2 rad) proves nothing, so its path goes through the certified
    verification, whose verdict agrees with an independent dense check (coal): certified paths
    are free; otherwise it names a segment, and a collision it reports is one."""
    r = plan(seed, approx="exact", motion=0.2, seed=0, time=2.0)
    assert r.found
    v = r.verification
    if v.certified:
        assert v.first_bad_segment is None and dense_free(seed, r.path, backend="coal")
    else:
        assert 0 <= v.first_bad_segment < len(r.path) - 1
        if v.collision_at is not None:
            assert ExactDistance(seed.robot, seed.scene, "coal").in_collision(v.collision_at)


def test_verify_reports_the_bad_segment(seed):
    path = np.array([seed.start, [2.4, -0.3], [math.pi / 2, 0.0], seed.goal])
    v = verify(seed, path)
    assert not v.certified and v.first_bad_segment == 1
    assert v.collision_at is not None
    one = verify(seed, np.array([seed.start]))
    assert one.certified


def test_path_file_round_trip(seed, tmp_path):
    r = plan(seed, seed=0, time=2.0)
    assert isinstance(r, PlanResult) and r.found
    f = tmp_path / "p.json"
    save_path(f, r, seed)
    names, W, meta = load_path(f, problem=seed)
    assert names == list(seed.robot.joint_names) and np.array_equal(W, r.path)
    assert meta["certified"] is True and meta["approximation"] == "inner"
    assert meta["planner"] == "RRTConnect" and meta["seed"] == 0 and meta["map_hash"]
    assert meta["problem"]["hash"] and "cspace_ompl_version" in meta
    doc = json.loads(f.read_text())
    doc["waypoints"][1][0] = float("nan")
    f.write_text(json.dumps(doc))
    with pytest.raises(ConfigError, match=r"waypoints\[1\]\[0\]"):
        load_path(f)
    doc["waypoints"][1][0] = 0.0
    doc["joint_names"] = ["a", "b"]
    f.write_text(json.dumps(doc))
    with pytest.raises(ConfigError, match="joint_names"):
        load_path(f, problem=seed)


def test_same_seed_same_path(seed):
    a = plan(seed, seed=7, time=2.0)
    b = plan(seed, seed=7, time=2.0)
    assert a.found and b.found and np.array_equal(a.path, b.path)
