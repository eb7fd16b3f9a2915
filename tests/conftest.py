"""Test-session set-up and the fixtures several test files share."""

from __future__ import annotations

import math

import pytest

from cspace_ompl.distance import ExactDistance
from cspace_ompl.maps.covering import SampleCovering
from cspace_ompl.maps.grid import UniformGrid
from cspace_ompl.maps.tree import CellTree
from cspace_ompl.problem import load_problem
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import Obstacle, Scene
from scene_helpers import planar_box
from soundness_helpers import H, certifier


@pytest.fixture(autouse=True, scope="session")
def _isolated_map_cache(tmp_path_factory):
    """Maps that plan() builds or caches go to a temporary folder, never the user's cache."""
    mp = pytest.MonkeyPatch()
    mp.setenv("CSPACE_OMPL_CACHE", str(tmp_path_factory.mktemp("map_cache")))
    yield
    mp.undo()


@pytest.fixture(scope="session")
def arm2():
    """The 2R torus with a block on the +x axis: link 1 at theta1 = 0 collides, at pi does not.
    (robot, scene, planar distance, link bound)."""
    robot = load_robot("configs/robots/planar_2r.yaml")
    scene = Scene((planar_box("block", 0.4, 0.6, -0.05, 0.05),), planar=True)
    dist = ExactDistance(robot, scene, "planar")
    return robot, scene, dist, certifier(dist).bound


@pytest.fixture(scope="session")
def arm2_maps(arm2):
    """A grid, a tree and a covering of arm2, built from its planar distance."""
    robot, scene, dist, _ = arm2
    cert = certifier(dist)
    grid = UniformGrid.build(cert, 64)
    tree = CellTree.start(cert, r_min=0.02).build()
    cov = SampleCovering.start(cert, samples=1500, seed=1).build()
    return grid, tree, cov


@pytest.fixture(scope="session")
def thick3(tmp_path_factory):
    """A 3-link arm with thick links (8 cm), self-collision on, limits narrower than +-pi, among
    a 4 mm plate, a rotated block and a thin post: (robot, scene, planar, coal)."""
    d = tmp_path_factory.mktemp("thick3")
    (d / "thick3.yaml").write_text("type: planar_arm\nlinks: [0.8, 0.6, 0.5]\nradius: 0.08\n"
                                   "self_collision: true\n"
                                   "limits: [[-2.5, 2.0], [-3.0, 3.0], [-2.9, 2.9]]\n")
    robot = load_robot(str(d / "thick3.yaml"))
    scene = Scene((Obstacle("plate", "box", (0.004, 0.9, H), (1.0, 0.2, 0.0)),
                   Obstacle("blk", "box", (0.5, 0.5, H), (-1.1, -0.9, 0.0),
                            (0.0, 0.0, math.sin(math.pi / 8), math.cos(math.pi / 8))),
                   Obstacle("post", "cylinder", (0.05, H), (0.3, 1.3, 0.0))), planar=True)
    return robot, scene, ExactDistance(robot, scene, "planar"), ExactDistance(robot, scene, "coal")


@pytest.fixture(scope="session")
def panda():
    """example-robot-data's Panda with its collision capsules (loading costs seconds: once)."""
    return load_robot("panda_collision")


@pytest.fixture(scope="session")
def panda_problem():
    """configs/problems/panda_table_shelf.yaml (the Panda among a table and a shelf)."""
    return load_problem("configs/problems/panda_table_shelf.yaml")
