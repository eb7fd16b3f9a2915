"""Pictures: every plot writes a non-empty PNG; wrap-around lines break at +-pi."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from cspace_ompl.distance import ExactDistance
from cspace_ompl.errors import ConfigError
from cspace_ompl.maps.build import make_certifier
from cspace_ompl.maps.grid import UniformGrid
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import PLANAR_HALF_HEIGHT, Obstacle, Scene
from cspace_ompl.viz import break_wraps, densify, plot_map, plot_plan

PNG = b"\x89PNG\r\n\x1a\n"


def planar_box(name, x0, x1, y0, y1):
    return Obstacle(name, "box", (x1 - x0, y1 - y0, 2 * PLANAR_HALF_HEIGHT),
                    ((x0 + x1) / 2, (y0 + y1) / 2, 0.0))


def assert_png(path: Path) -> None:
    data = Path(path).read_bytes()
    assert data[:8] == PNG and len(data) > 5000


@pytest.fixture(scope="module")
def r2():
    robot = load_robot("configs/robots/planar_2r.yaml")
    scene = Scene((planar_box("upper", -0.3, 0.3, 0.5, 0.8), planar_box("right", 0.6, 1.0, -0.2, 0.1),
                   Obstacle("post", "cylinder", (0.1, 2 * PLANAR_HALF_HEIGHT), (-0.8, -0.8, 0.0))),
                  planar=True)
    grid = UniformGrid.build(make_certifier(robot, scene, "link", "planar"), 48)
    return SimpleNamespace(name="seed_2r", robot=robot, scene=scene), grid


def test_plot_map_with_exact_panel(r2, tmp_path):
    problem, grid = r2
    out = plot_map(grid, tmp_path / "map.png", exact=ExactDistance(problem.robot, problem.scene, "planar"))
    assert_png(out)


def test_plot_map_slice_of_a_3d_grid(tmp_path):
    robot = load_robot("configs/robots/planar_3r.yaml")
    scene = Scene((planar_box("wall", 0.9, 1.3, -0.4, 0.5),), planar=True)
    grid = UniformGrid.build(make_certifier(robot, scene, "link", "planar"), 8)
    assert_png(plot_map(grid, tmp_path / "slice.png", dims=(0, 2), slice_at=[0.0, 0.5, 0.0],
                        resolution=64))
    with pytest.raises(ConfigError):
        plot_map(grid, tmp_path / "bad.png", dims=(1, 1))
    with pytest.raises(ConfigError):
        plot_map(grid, tmp_path / "bad.png", slice_at=[0.0, 0.0])


def test_plot_map_of_a_tree(r2, tmp_path):
    tree_mod = pytest.importorskip("cspace_ompl.maps.tree")
    problem, _ = r2
    tree = tree_mod.CellTree.start(make_certifier(problem.robot, problem.scene, "link", "planar"),
                                   r_min=0.1)
    while not tree.build_step(2000):
        pass
    assert_png(plot_map(tree, tmp_path / "tree.png", resolution=128))


def test_plot_plan_planar_with_wraparound(r2, tmp_path):
    problem, grid = r2
    path = np.array([[2.4, 0.3], [3.0, 0.5], [-3.0, 0.3], [-1.5, -1.0], [-0.7, -0.5]])
    assert_png(plot_plan(problem, grid, path, tmp_path / "plan.png"))
    assert_png(plot_plan(problem, None, path, tmp_path / "plan_exact.png",
                         exact=ExactDistance(problem.robot, problem.scene, "planar")))


def test_plot_plan_three_link_and_spatial_robot(tmp_path):
    robot = load_robot("configs/robots/planar_3r.yaml")
    scene = Scene((planar_box("wall", 0.9, 1.3, -0.4, 0.5),
                   Obstacle("post", "cylinder", (0.1, 2 * PLANAR_HALF_HEIGHT), (-0.8, 0.8, 0.0))),
                  planar=True)
    problem = SimpleNamespace(name="three", robot=robot, scene=scene)
    assert_png(plot_plan(problem, None, np.array([[-0.6, 0.3, 0.3], [2.2, -0.4, -0.3]]),
                         tmp_path / "plan3.png"))
    panda = load_robot("panda_collision", joints=["panda_joint2", "panda_joint4"])
    problem = SimpleNamespace(name="panda", robot=panda,
                              scene=Scene((Obstacle("table", "box", (0.8, 1.2, 0.1), (0.65, 0.0, 0.15)),)))
    assert_png(plot_plan(problem, None, np.array([[0.0, -2.0], [0.5, -1.5], [1.0, -1.0]]),
                         tmp_path / "panda.png"))


def test_densify_and_break_wraps(r2):
    problem, _ = r2
    robot = problem.robot
    D = densify(robot, np.array([[3.0, 0.0], [-3.0, 0.0]]), step=0.05)
    # The short way round: through pi, never through 0.
    assert np.all(np.abs(D[:, 0]) > 2.9)
    assert np.all(D[:, 0] >= -math.pi) and np.all(D[:, 0] < math.pi)
    B = break_wraps(D, robot.wraps)
    assert np.isnan(B[:, 0]).sum() == 1
    finite = B[~np.isnan(B[:, 0])]
    assert finite.shape == D.shape
