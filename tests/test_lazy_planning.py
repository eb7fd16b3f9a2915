"""Lazy certification: plan with a collision filter, certify the returned path, repair it.

What plan() returns in motion "lazy" (the default where no grid is used) must be certified
segment by segment, however thin the obstacles the filter steps over; the repair loop must never
hand back an uncertified path. Independent oracle: exact collision tests every 1e-3 rad.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import cspace_ompl.planning as planning
from cspace_ompl.distance import ExactDistance
from cspace_ompl.planning import plan, verify
from cspace_ompl.problem import Problem, load_mbm_problem
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import Scene
from cspace_ompl.segment import SegmentReason
from scene_helpers import planar_box
from soundness_helpers import dense_free

#: The shared MotionBenchMaker sets: at /work/shared (where CI's clean clone finds them too), or
#: beside the checkout.
MBM = next((c for c in (Path("/work/shared/mbm/panda"),
                        Path(__file__).resolve().parents[2] / "shared" / "mbm" / "panda")
            if c.is_dir()), Path("/work/shared/mbm/panda"))




@pytest.fixture(scope="module")
def plate_problem():
    """The 2R arm, links straight (theta2 = 0), and a 4 mm plate along the ray at theta1 = 0.03
    rad between r = 0.5 and 1.5 m: the straight motion theta1 = -0.5 -> 0.5 passes through it,
    and a filter testing states 0.0625 rad apart (OMPL's default spacing on this torus) steps
    over it (no tested state puts link 1 within 4 mm of the plate)."""
    robot = load_robot("configs/robots/planar_2r.yaml")
    c, s = math.cos(0.03), math.sin(0.03)
    from cspace_ompl.scene import Obstacle, PLANAR_HALF_HEIGHT

    plate = Obstacle("plate", "box", (1.0, 0.004, 2 * PLANAR_HALF_HEIGHT), (c, s, 0.0),
                     (0.0, 0.0, math.sin(0.015), math.cos(0.015)))
    scene = Scene((plate, planar_box("far", -1.6, -1.3, -0.1, 0.1)), planar=True)
    return Problem("plate", robot, scene, np.array([-0.5, 0.0]), np.array([0.5, 0.0]), "<plate>",
                   "planar")


def test_the_filter_steps_over_the_plate_and_the_certificate_does_not(plate_problem):
    p = plate_problem
    dist = ExactDistance(p.robot, p.scene, "planar")
    t = np.linspace(0.0, 1.0, 17)[:, None]
    tested = p.start + t * (p.goal - p.start)
    assert not dist.in_collision_batch(tested).any()  # the discrete filter sees nothing
    assert not dense_free(p, np.stack([p.start, p.goal]))  # the motion collides
    v = verify(p, np.stack([p.start, p.goal]))
    assert not v.certified and v.reason == SegmentReason.MIDPOINT


def test_repair_replaces_the_segment_through_the_plate(plate_problem):
    """The planner's path (here: the straight motion the filter let through) fails its
    certificate; the repair plans a detour, certifies it, and what comes back is certified and
    densely free."""
    p = plate_problem
    request = planning._validate(p, "exact", "RRTConnect", 5.0, None)
    W = np.stack([p.start, p.goal])
    path, verification, repairs, message = planning._certify_lazy_path(
        p, request, W, W, 1e-4, planning._time.monotonic() + 10.0, 0)
    assert repairs >= 1 and path is not None, message
    assert verification.certified
    assert np.allclose(path[0], p.start) and np.allclose(path[-1], p.goal)
    assert dense_free(p, path)
    assert verify(p, path).certified


def test_a_failed_repair_returns_no_path_not_an_uncertified_one(plate_problem, monkeypatch):
    p = plate_problem
    monkeypatch.setattr(planning, "_detour", lambda *a, **k: None)
    request = planning._validate(p, "exact", "RRTConnect", 5.0, None)
    W = np.stack([p.start, p.goal])
    path, verification, repairs, message = planning._certify_lazy_path(
        p, request, W, W, 1e-4, planning._time.monotonic() + 10.0, 0)
    assert path is None and not verification.certified and repairs == 1
    assert "no certified path" in message


@pytest.mark.parametrize("seed", range(6))
def test_lazy_plans_on_the_plate_scene_are_certified_and_free(plate_problem, seed):
    r = plan(plate_problem, approx="exact", seed=seed, time=5.0)
    assert r.found and r.verification.certified
    assert dense_free(plate_problem, r.path)


def _mbm(name: str, i: int):
    req = MBM / name / f"request{i:04d}.yaml"
    if not req.is_file():
        pytest.skip(f"MotionBenchMaker data not present: {req}")
    return load_mbm_problem(req)


@pytest.mark.parametrize("name,i", [("table_pick_panda", 1), ("bookshelf_small_panda", 1),
                                    ("box_panda", 3)])
def test_default_panda_planning_is_lazy_certified_and_free(name, i):
    p = _mbm(name, i)
    r = plan(p, time=10.0, seed=0)
    assert r.found and r.map is None  # inner mode on 7 joints plans without a map
    assert r.verification.certified and r.verification.queries > 0
    assert dense_free(p, r.path, step=2e-3)
    assert verify(p, r.path).certified
