"""Red-team soundness tests of planning: inner paths are collision-free across the seam, foreign
maps are refused.

Each bug the red team found has a regression test (named after what was unsound); the other
tests are adversarial checks that found nothing, kept so that they keep finding nothing.
Shared fixtures (arm2, thick3, the Panda problem) live in conftest.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cspace_ompl.distance import ExactDistance
from cspace_ompl.maps.grid import UniformGrid
from cspace_ompl.maps.selection import MapOptions
from cspace_ompl.ompl.spaces import make_space
from cspace_ompl.problem import load_problem
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import Scene
from soundness_helpers import certifier, dense_min_distance


def test_plans_across_the_seam_are_collision_free_for_every_map_kind(tmp_path, monkeypatch):
    """(c) plan(approx="inner") on the 2R torus (paths swing through +-pi) with a grid, a lazy
    tree and a lazy covering, three planners, with and without simplification: every returned
    path is collision-free at 1e-3 rad with the exact planar backend."""
    from cspace_ompl.planning import plan

    monkeypatch.setenv("CSPACE_OMPL_CACHE", str(tmp_path))
    p = load_problem("configs/problems/seed_2r.yaml")
    oracle = ExactDistance(p.robot, p.scene, "planar")
    crossed = 0
    for method in ("grid", "tree", "covering"):
        for planner, simplify in (("RRTConnect", True), ("PRM", False), ("RRT", True)):
            options = MapOptions(method=method, resolution=64 if method == "grid" else None)
            res = plan(p, approx="inner", map_options=options, planner=planner, seed=1, time=2.0,
                       simplify=simplify)
            assert res.found and res.verification.certified, (method, planner)
            W = res.path
            assert min(dense_min_distance(oracle, a, b) for a, b in zip(W[:-1], W[1:])) > 0
            crossed += bool(np.any(np.abs(np.diff(W[:, 0])) > math.pi)
                            or np.any(np.abs(p.robot.difference(W[:-1], W[1:])[:, 0] + W[:-1, 0]) > math.pi))
    assert crossed > 0


# ============================================================================ bug: foreign maps
def test_plan_and_install_refuse_a_map_of_another_scene_or_robot(tmp_path, monkeypatch):
    """BUG (fixed): plan(map=...) and ompl.install(map=...) only compared joint names; a map of an
    empty scene (everything FREE) for the same arm made plan() raise its "soundness bug"
    AssertionError with certified motions, and with motion="walk" return a colliding path."""
    from ompl import geometric as og

    import cspace_ompl.ompl as cso
    from cspace_ompl.errors import MapMismatch
    from cspace_ompl.planning import plan

    monkeypatch.setenv("CSPACE_OMPL_CACHE", str(tmp_path))
    p = load_problem("configs/problems/seed_2r.yaml")
    empty = UniformGrid.build(certifier(ExactDistance(p.robot, Scene((), planar=True), "planar")), 32)
    for motion in ("certified", "walk"):
        for planner in ("RRTstar", "RRT"):
            with pytest.raises(MapMismatch, match="another scene"):
                plan(p, approx="inner", map=empty, motion=motion, planner=planner, time=0.5)
    with pytest.raises(MapMismatch, match="another scene"):
        cso.install(og.SimpleSetup(make_space(p.robot)), p, map=empty)
    (tmp_path / "long.yaml").write_text("type: planar_arm\nlinks: [1.0, 0.8]\nradius: 0.0\ncontinuous: true\n")
    other = load_robot(str(tmp_path / "long.yaml"))  # same joint names, longer forearm
    foreign = UniformGrid.build(certifier(ExactDistance(other, p.scene, "planar")), 32)
    with pytest.raises(MapMismatch, match="another robot"):
        plan(p, approx="inner", map=foreign, time=0.5)
    ok = UniformGrid.build(certifier(ExactDistance(p.robot, p.scene, "planar")), 32)
    assert plan(p, approx="inner", map=ok, time=1.0).found  # the right map works
