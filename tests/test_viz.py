"""Pictures: every plot writes a non-empty PNG; wrap-around lines break at +-pi."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from cspace_ompl.distance import ExactDistance
from cspace_ompl.errors import ConfigError
from cspace_ompl.maps.cells import make_certifier
from cspace_ompl.maps.grid import UniformGrid
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import PLANAR_HALF_HEIGHT, Obstacle, Scene
from cspace_ompl.viz import break_wraps, densify, plot_map, plot_plan
from scene_helpers import planar_box

PNG = b"\x89PNG\r\n\x1a\n"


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


# ---------------------------------------------------------------------------------- 3-D workspace
def _gcf_count() -> int:
    from matplotlib._pylab_helpers import Gcf

    return len(Gcf.get_all_fig_managers())


@pytest.fixture(scope="module")
def panda_problem():
    from cspace_ompl.problem import load_problem

    return load_problem("configs/problems/panda_table_shelf.yaml")


def _through(problem, mid_fraction=0.5, lift=0.3):
    """start -> a lifted midpoint -> goal (a three-waypoint path inside the joint limits)."""
    s, g = np.asarray(problem.start), np.asarray(problem.goal)
    mid = s + mid_fraction * (g - s)
    mid[1] = np.clip(mid[1] - lift, problem.robot.lower[1], problem.robot.upper[1])
    return np.array([s, mid, g])


def test_plot_plan_spatial_panda_and_ur5_keep_matplotlib_state(panda_problem, tmp_path):
    import matplotlib

    from cspace_ompl.problem import load_problem

    # dict.copy reads the stored values: RcParams' own item access would resolve the "auto"
    # backend (importing pyplot), which is the kind of change this test looks for.
    before, figs = dict.copy(matplotlib.rcParams), _gcf_count()
    out = plot_plan(panda_problem, None, _through(panda_problem), tmp_path / "panda3d.png")
    assert_png(out)
    assert out.stat().st_size > 40000  # two panels with a 3-D scene, not an empty canvas
    ur5 = load_problem("configs/problems/ur5_shelf.yaml")
    out = plot_plan(ur5, None, _through(ur5), tmp_path / "ur5_3d.png")
    assert_png(out)
    assert out.stat().st_size > 40000
    # A single configuration is a valid (degenerate) path.
    assert_png(plot_plan(ur5, None, np.asarray(ur5.start)[None, :], tmp_path / "one.png"))
    assert dict.copy(matplotlib.rcParams) == before
    assert _gcf_count() == figs  # no pyplot figure manager was created, so none is left open


def test_workspace_3d_panel_draws_scene_robot_and_equal_aspect(panda_problem):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from cspace_ompl.viz import _workspace_3d_panel

    fig = Figure(figsize=(6, 6))
    ax = fig.add_subplot(projection="3d")
    dense = densify(panda_problem.robot, _through(panda_problem))
    _workspace_3d_panel(ax, panda_problem, dense)
    FigureCanvasAgg(fig).draw()  # 3-D collections project their polygons at draw time
    polys = [c for c in ax.collections if isinstance(c, Poly3DCollection)]
    # Every obstacle of the table/shelf scene is a box near the arm: six faces each.
    assert sum(len(c.get_paths()) for c in polys) == 6 * len(panda_problem.scene.obstacles)
    assert len(ax.lines) >= 2 * 8 + 1  # a stick figure and its joints per pose, and the trace
    lo = np.array([ax.get_xlim()[0], ax.get_ylim()[0], ax.get_zlim()[0]])
    hi = np.array([ax.get_xlim()[1], ax.get_ylim()[1], ax.get_zlim()[1]])
    # The table top and the shelf top are inside the view.
    for name in ("table_top", "shelf_top"):
        o = next(o for o in panda_problem.scene.obstacles if o.name == name)
        half = np.asarray(o.size) / 2
        assert np.all(lo <= np.asarray(o.position) - half) and np.all(np.asarray(o.position) + half <= hi)
    # Equal aspect: the box's edge ratios are the data ranges' ratios.
    aspect = np.asarray(ax.get_box_aspect())
    assert np.allclose(aspect / aspect.max(), (hi - lo) / (hi - lo).max(), rtol=1e-6)


def test_panda_tip_sits_between_the_fingertips(panda_problem):
    from cspace_ompl.viz import _arm_sketch, _pose_3d

    robot = panda_problem.robot
    q = np.asarray(panda_problem.start)
    tip = _pose_3d(robot, _arm_sketch(robot), q).sticks[-1]
    # Independently: the far end points of the two finger capsules, from the geometry placements.
    hand, ends = None, []
    for g, M in zip(robot.geom_model.geometryObjects, robot.geometry_placements(q)):
        if g.name == "panda_hand_capsule_0":
            hand = np.asarray(M.translation)
        if "finger_capsule" in g.name:
            axis = np.asarray(M.rotation)[:, 2] * float(g.geometry.halfLength)
            t = np.asarray(M.translation)
            ends.append(max((t - axis, t + axis), key=lambda p: np.linalg.norm(p - hand)))
    assert len(ends) == 2
    # The tip averages the carried points within 10% of the farthest one (finger spheres too).
    assert np.linalg.norm(tip - np.mean(ends, axis=0)) < 0.005


def test_obstacle_surfaces_lie_on_the_shapes():
    from cspace_ompl.distance.shapes import quat_to_matrix
    from cspace_ompl.scene import quat_from_rpy
    from cspace_ompl.viz import _obstacle_faces

    quat = quat_from_rpy(0.3, -0.5, 1.1)
    centre = np.array([0.2, -0.1, 0.7])
    R = quat_to_matrix(quat)
    box = Obstacle("b", "box", (0.4, 0.2, 0.1), tuple(centre), quat)
    local = np.vstack(_obstacle_faces(box)) - centre
    local = local @ R  # back to the box frame
    assert np.allclose(np.abs(local), [0.2, 0.1, 0.05])
    sphere = Obstacle("s", "sphere", (0.15,), tuple(centre))
    assert np.allclose(np.linalg.norm(np.vstack(_obstacle_faces(sphere)) - centre, axis=1), 0.15)
    cyl = Obstacle("c", "cylinder", (0.05, 0.6), tuple(centre), quat)
    V = (np.vstack(_obstacle_faces(cyl)) - centre) @ R
    assert np.allclose(np.hypot(V[:, 0], V[:, 1]), 0.05) and np.allclose(np.abs(V[:, 2]), 0.3)
    cap = Obstacle("k", "capsule", (0.06, 0.3), tuple(centre), quat)
    V = (np.vstack(_obstacle_faces(cap)) - centre) @ R
    nearest = np.column_stack([np.zeros((len(V), 2)), np.clip(V[:, 2], -0.15, 0.15)])
    assert np.allclose(np.linalg.norm(V - nearest, axis=1), 0.06)
    assert V[:, 2].max() == pytest.approx(0.21) and V[:, 2].min() == pytest.approx(-0.21)


def test_workspace_3d_clips_a_huge_floor(panda_problem):
    from matplotlib.figure import Figure

    from cspace_ompl.viz import _workspace_3d_panel

    floor = Obstacle("floor", "box", (40.0, 40.0, 0.02), (0.0, 0.0, -0.41))
    problem = SimpleNamespace(name="floor", robot=panda_problem.robot,
                              scene=Scene(panda_problem.scene.obstacles + (floor,)))
    ax = Figure().add_subplot(projection="3d")
    _workspace_3d_panel(ax, problem, densify(problem.robot, _through(panda_problem)))
    assert ax.get_xlim()[1] - ax.get_xlim()[0] < 4.0  # the floor is cut to the region around the arm
    assert ax.get_zlim()[0] < -0.4  # but still shown
