"""Distance backends against each other, the errata's edge cases, and the ExactDistance API.

The exact planar backend is the reference for the planar robots; coal and python-fcl are two
independent 3-D collision libraries that must agree with it (and, on the Panda, with each other):
identical collision verdicts on every pair, equal distances within the backends' tolerances.
Known library defects are pinned down here too: coal's EPA over-states cylinder penetration depths
(such pairs are not ``depth_exact`` in the coal backend), and fcl's GJK over-estimates some
separations (the fcl backend never returns more than the separating-axis bound + tolerance).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from cspace_ompl.distance import ClosestPair, ExactDistance
from cspace_ompl.distance.fcl_ import FclBackend
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import PLANAR_HALF_HEIGHT, Obstacle, Scene, load_scene

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ROOT / "configs" / "robots"
SCENES = ROOT / "configs" / "scenes"
BACKENDS = ("planar", "coal", "fcl")
#: Both 3-D libraries are held to 1e-6 m (their ``tolerance``); planar is exact (1e-9).
TOL = 1e-6


# ====================================================================== helpers
def aabb(name: str, xmin: float, xmax: float, ymin: float, ymax: float) -> Obstacle:
    """A 2-D axis-aligned box lifted to 3-D, as a planar scene stores it."""
    return Obstacle(name, "box", (xmax - xmin, ymax - ymin, 2 * PLANAR_HALF_HEIGHT),
                    ((xmin + xmax) / 2, (ymin + ymax) / 2, 0.0))


def rotated_box(name: str, cx: float, cy: float, w: float, h: float, yaw: float) -> Obstacle:
    return Obstacle(name, "box", (w, h, 2 * PLANAR_HALF_HEIGHT), (cx, cy, 0.0),
                    (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)))


def disk(name: str, cx: float, cy: float, r: float) -> Obstacle:
    """A 2-D disk obstacle lifted to a z-axis cylinder."""
    return Obstacle(name, "cylinder", (r, 2 * PLANAR_HALF_HEIGHT), (cx, cy, 0.0))


def seed_scene() -> Scene:
    """The seed lesson's boxes, built directly: x in [-0.3, 0.3], y in [0.5, 0.8] ("upper") and
    x in [0.6, 1.0], y in [-0.2, 0.1] ("right")."""
    return Scene((aabb("upper", -0.3, 0.3, 0.5, 0.8), aabb("right", 0.6, 1.0, -0.2, 0.1)),
                 planar=True)


def arm2r():
    return load_robot(ROBOTS / "planar_2r.yaml")


def all_backends(robot, scene) -> dict[str, ExactDistance]:
    return {b: ExactDistance(robot, scene, b) for b in BACKENDS}


def exact_mask(dist: ExactDistance) -> np.ndarray:
    """Pairs whose backend reports a penetration depth (``Pair.depth_exact``). Certification
    additionally requires ``backend.trusts_depth`` (planar only), which is not at issue here."""
    return np.array([p.depth_exact for p in dist.pairs], dtype=bool)


# ====================================================================== planar robots: 3 backends
def _planar_cases():
    three = load_scene(SCENES / "three_link.yaml")
    three = Scene(three.obstacles + (disk("post", 0.2, -0.9, 0.15),
                                     rotated_box("slab", -0.8, -0.5, 0.3, 0.2, 0.6)), planar=True)
    maze = load_scene(SCENES / "maze_disk.yaml")
    maze = Scene(maze.obstacles + (disk("pillar", 3.0, 3.0, 0.5),
                                   rotated_box("tilted", 6.0, 7.0, 1.2, 0.3, 0.4)), planar=True)
    return [
        pytest.param("planar_2r.yaml", {}, load_scene(SCENES / "seed_2r.yaml"), 3000, id="seed_2r"),
        pytest.param("planar_2r.yaml", {}, seed_scene(), 2000, id="seed_2r_direct"),
        pytest.param("planar_3r.yaml", {"self_collision": True}, three, 1500, id="three_link"),
        pytest.param("disk.yaml", {}, maze, 3000, id="disk_maze"),
    ]


@pytest.mark.parametrize("robot_file, opts, scene, n", _planar_cases())
def test_backends_agree_on_planar_robots(robot_file, opts, scene, n):
    robot = load_robot(ROBOTS / robot_file, **opts)
    dist = all_backends(robot, scene)
    rng = np.random.default_rng(7)
    Q = rng.uniform(robot.lower, robot.upper, size=(n, robot.n))
    D = {b: d.pair_distances_batch(Q) for b, d in dist.items()}
    ref = D["planar"]
    pairs = dist["planar"].pairs
    assert [p.name for p in dist["coal"].pairs] == [p.name for p in pairs]
    assert [p.name for p in dist["fcl"].pairs] == [p.name for p in pairs]
    obstacle_pair = np.array([not p.self_pair for p in pairs])
    hits = ref <= 0.0
    assert hits.any() and (~hits).any()  # the sample sees both free and colliding pairs
    for b in ("coal", "fcl"):
        # Identical verdicts, pair by pair and configuration by configuration.
        np.testing.assert_array_equal(D[b] <= 0.0, hits, err_msg=b)
        # Separations: within the tolerance.
        err = np.abs(D[b] - ref)
        assert err[~hits].max() <= TOL, b
        # Depths of robot-obstacle pairs that both call exact. (Self pairs: the planar backend
        # gives the in-plane depth, the 3-D libraries the 3-D one; compared below.)
        both = hits & obstacle_pair[None, :] & exact_mask(dist[b])[None, :]
        if both.any():
            assert err[both].max() <= TOL, b
    # Self pairs in collision: coal and fcl give the same 3-D depth; the planar (in-plane) depth is
    # never smaller, since escaping along z is one more way out.
    self_hits = hits & ~obstacle_pair[None, :]
    if self_hits.any():
        assert np.abs(D["coal"] - D["fcl"])[self_hits].max() <= 2 * TOL
        assert np.all(ref[self_hits] <= D["coal"][self_hits] + TOL)


def test_fcl_backend_repairs_gjk_overestimates():
    """A capsule next to a tall cylinder: fcl's own GJK over-estimates the separation by far more
    than its tolerance; the backend's value never exceeds the exact distance + tolerance."""
    robot = load_robot(ROBOTS / "planar_3r.yaml")
    scene = Scene((disk("post", 0.2, -0.9, 0.15),), planar=True)
    fcl_dist = ExactDistance(robot, scene, "fcl")
    exact = ExactDistance(robot, scene, "planar")
    rng = np.random.default_rng(3)
    Q = rng.uniform(robot.lower, robot.upper, size=(300, robot.n))
    ref = exact.pair_distances_batch(Q)
    raw = np.array([fcl_dist.backend.raw_pair_distances(q) for q in Q])
    out = fcl_dist.pair_distances_batch(Q)
    sep = ref > 0
    assert (raw - ref)[sep].max() > 1e-4  # fcl alone is off by more than 0.1 mm
    assert (out - ref)[sep].max() <= fcl_dist.tolerance
    assert np.abs(out - ref)[sep].max() <= TOL
    assert fcl_dist.backend.clamped > 0


def test_coal_cylinder_depth_is_not_trusted():
    """coal 3.0.3 over-states the depth of a sphere in a cylinder: the coal backend marks every
    cylinder pair as not ``depth_exact``; planar and fcl give the exact depth.

    Disk robot (a sphere, r = 0.2 m) at (0.1, 0.05, 0) inside a cylinder of radius 0.2 m and length
    0.4 m centred at (0, 0, -0.12): the closest escape is along z, 0.2 - 0.12 = 0.08 m, so the
    signed distance is -(0.08 + 0.2) = -0.28 m (the radial escape would be 0.2 - |(0.1, 0.05)|
    = 0.088 m).
    """
    robot = load_robot(ROBOTS / "disk.yaml")
    scene = Scene((Obstacle("can", "cylinder", (0.2, 0.4), (5.0, 5.0, -0.12)),
                   Obstacle("block", "box", (1.0, 1.0, 1.0), (8.0, 8.0, 0.0))), planar=True)
    dist = all_backends(robot, scene)
    q = np.array([5.1, 5.05])
    for b in ("planar", "fcl"):
        d = dist[b].pair_distances(q)
        assert d[0] == pytest.approx(-0.28, abs=TOL), b
        assert dist[b].pairs[0].depth_exact
    coal_d = dist["coal"].pair_distances(q)
    assert coal_d[0] < 0.0  # the verdict holds, the depth is not used
    assert not dist["coal"].pairs[0].depth_exact
    assert dist["coal"].pairs[1].depth_exact  # the box pair keeps its depth


# ====================================================================== Panda: coal vs fcl
def table_scene() -> Scene:
    """A table with a few boxes (one turned about z, one tilted), a ball and a tilted can."""
    def rot(axis: str, a: float) -> tuple[float, float, float, float]:
        s, c = math.sin(a / 2), math.cos(a / 2)
        return {"x": (s, 0.0, 0.0, c), "z": (0.0, 0.0, s, c)}[axis]
    return Scene((
        Obstacle("table", "box", (0.6, 1.0, 0.04), (0.65, 0.0, 0.23)),
        Obstacle("wall", "box", (0.04, 0.8, 0.8), (-0.45, 0.2, 0.4), rot("z", 0.3)),
        Obstacle("crate", "box", (0.2, 0.2, 0.2), (0.5, -0.4, 0.35), rot("x", 0.5)),
        Obstacle("ball", "sphere", (0.1,), (0.45, 0.35, 0.45)),
        Obstacle("can", "cylinder", (0.06, 0.3), (0.55, 0.1, 0.4), rot("x", 0.4)),
    ))


def test_coal_and_fcl_agree_on_panda(panda):
    scene = table_scene()
    coal_d, fcl_d = ExactDistance(panda, scene, "coal"), ExactDistance(panda, scene, "fcl")
    pairs = coal_d.pairs
    assert sum(p.self_pair for p in pairs) > 50  # self-collision pairs are part of the check
    rng = np.random.default_rng(11)
    Q = rng.uniform(panda.lower, panda.upper, size=(1000, panda.n))
    C, F = coal_d.pair_distances_batch(Q), fcl_d.pair_distances_batch(Q)
    hits = C <= 0.0
    assert hits[:, [p.self_pair for p in pairs]].any() and (~hits).any()
    np.testing.assert_array_equal(F <= 0.0, hits)
    assert np.abs(F - C)[~hits].max() <= 2 * TOL
    # Depths where both backends call them exact (coal drops its cylinder pairs). fcl's EPA may
    # under-state a shallow depth (returning "touching", 0.0), never over-state one.
    both = hits & exact_mask(coal_d) & exact_mask(fcl_d)
    assert both.sum() > 500
    diff = F[both] - C[both]
    assert diff.min() >= -2 * TOL
    off = diff > 2 * TOL
    assert off.mean() < 0.01
    assert np.all(F[both][off] == 0.0) and np.all(C[both][off] > -1e-3)
    # Cylinder pairs in collision: fcl keeps the depth, and it is never deeper than coal's.
    cyl = np.array(["/ can" in p.name for p in pairs])
    assert exact_mask(fcl_d)[cyl].all() and not exact_mask(coal_d)[cyl].any()


def test_coal_min_distance_reads_one_result(panda):
    scene = table_scene()
    coal_d = ExactDistance(panda, scene, "coal")
    Q = np.random.default_rng(5).uniform(panda.lower, panda.upper, size=(50, panda.n))
    full = coal_d.pair_distances_batch(Q).min(axis=1)
    fast = coal_d.backend.min_distance_batch(Q)
    np.testing.assert_allclose(fast, full, atol=TOL)
    assert coal_d.backend.constant_pairs.size == len(scene.obstacles)  # link0 never moves


# ====================================================================== errata item 2 and friends
def _edge_cases():
    seed = seed_scene()
    touch = Scene((aabb("touch", 1.0, 1.2, -0.1, 0.1),), planar=True)
    inside = Scene((aabb("around", -0.1, 2.0, -0.2, 0.2),), planar=True)
    along = Scene((aabb("under", 0.2, 0.4, -0.3, 0.0),), planar=True)
    # (scene, theta, expected pair distances in build_pairs order (link1 x obstacles, link2 x ...))
    return [
        # Errata item 2: the vertical arm passes through the upper box; link 1 is 0.3 from either
        # vertical side (the segment spans the box's y range), link 2 is 0.2 above it.
        pytest.param(seed, (math.pi / 2, 0.0), (-0.3, 0.6, 0.2, math.hypot(0.6, 0.9)),
                     id="errata_vertical"),
        # Arm along +x: link 1 runs through the right box (escape 0.1 up), parallel to the upper
        # box's bottom side 0.5 below it; link 2 starts on the right box's far side (touching).
        pytest.param(seed, (0.0, 0.0), (0.5, -0.1, math.hypot(0.7, 0.5), 0.0), id="along_x"),
        # Link 2 horizontal at y = 1, parallel to the upper box's top side (0.2 above it).
        pytest.param(seed, (math.pi / 2, -math.pi / 2), (-0.3, 0.6, 0.2, 0.9), id="parallel_top"),
        # Touching: link 1 ends on the box's left side, link 2 runs up along it.
        pytest.param(touch, (0.0, math.pi / 2), (0.0, 0.0), id="touching"),
        # Link 1 lying on the box's top side (y = 0) over its whole width.
        pytest.param(along, (0.0, math.pi / 2), (0.0, 0.6), id="lying_on_side"),
        # Both links wholly inside a box: the nearest escape is 0.2 sideways.
        pytest.param(inside, (0.0, 0.0), (-0.2, -0.2), id="inside_box"),
    ]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("scene, theta, expected", _edge_cases())
def test_edge_cases(backend, scene, theta, expected):
    dist = ExactDistance(arm2r(), scene, backend)
    d = dist.pair_distances(np.array(theta))
    np.testing.assert_allclose(d, expected, atol=dist.tolerance + 1e-12)
    exp = np.array(expected)
    touching = np.abs(exp) < 1e-12
    if (exp[~touching] < 0).any():
        assert dist.in_collision(np.array(theta))
    elif touching.any():
        # Exact contact: every backend answers within its tolerance of 0, on either side (the
        # obstacle's own coordinates are rounded: x = 1.1 - 0.1 is not exactly 1.0).
        assert abs(dist.distance(np.array(theta))) <= dist.tolerance
    else:
        assert not dist.in_collision(np.array(theta))


# ====================================================================== ExactDistance API
@pytest.mark.parametrize("backend", BACKENDS)
def test_api_forms_are_consistent(backend):
    robot = load_robot(ROBOTS / "planar_3r.yaml", self_collision=True)
    # No cylinder here: coal's EPA answers for cylinder pairs in collision change from one call to
    # the next (test_coal_cylinder_depth_is_not_trusted).
    scene = Scene(load_scene(SCENES / "three_link.yaml").obstacles
                  + (rotated_box("slab", 0.3, -0.8, 0.3, 0.2, 0.6),), planar=True)
    dist = ExactDistance(robot, scene, backend)
    assert dist.name == backend and dist.tolerance > 0
    Q = np.random.default_rng(2).uniform(robot.lower, robot.upper, size=(40, robot.n))
    before = dist.queries
    D = dist.pair_distances_batch(Q)
    assert D.shape == (40, len(dist.pairs))
    assert dist.queries == before + 40
    # coal's GJK warm-starts from the previous query: repeated answers differ by ~1e-9 m.
    atol = 1e-8 if backend == "coal" else 0.0
    np.testing.assert_allclose(dist.distance_batch(Q), D.min(axis=1), atol=atol)
    np.testing.assert_array_equal(dist.in_collision_batch(Q), D.min(axis=1) <= 0)
    L = dist.link_distances_batch(Q)
    D = dist.pair_distances_batch(Q)
    geoms = robot.geometry_names
    assert L.shape == (40, len(geoms))
    for g in range(len(geoms)):
        cols = [k for k, p in enumerate(dist.pairs) if p.a == g or (p.self_pair and p.b == g)]
        np.testing.assert_array_equal(L[:, g], D[:, cols].min(axis=1))
    for i in (0, 7, 19):
        q = Q[i]
        np.testing.assert_allclose(dist.pair_distances(q), D[i], atol=atol + 1e-12)
        assert dist.distance(q) == pytest.approx(D[i].min(), abs=atol + 1e-12)
        assert dist.in_collision(q) == bool(D[i].min() <= 0)
        np.testing.assert_allclose(dist.link_distances(q), L[i], atol=atol + 1e-12)
        c = dist.closest(q)
        assert isinstance(c, ClosestPair)
        names = [p.name for p in dist.pairs]
        k = names.index(f"{c.link} / {c.other}")
        p = dist.pairs[k]
        assert c.distance == pytest.approx(D[i].min(), abs=atol + 1e-12)
        assert D[i, k] == pytest.approx(D[i].min(), abs=atol + 1e-12)
        assert c.self_collision == p.self_pair
        assert c.depth_exact == bool(dist.backend.depth_exact[k])


@pytest.mark.parametrize("backend", BACKENDS)
def test_api_without_pairs(backend):
    dist = ExactDistance(arm2r(), Scene((), planar=True), backend)
    Q = np.zeros((3, 2))
    assert dist.pair_distances_batch(Q).shape == (3, 0)
    assert np.all(np.isinf(dist.distance_batch(Q)))
    assert not dist.in_collision_batch(Q).any()
    assert dist.closest(Q[0]) is None


# ====================================================================== fcl conversion
def test_fcl_converts_meshes():
    """The Panda with triangle meshes (and a few boxes): BVH models, no depth claimed for a mesh,
    and fcl never above coal."""
    robot = load_robot("panda", self_collision=False)
    scene = Scene((Obstacle("table", "box", (0.6, 1.0, 0.04), (0.6, 0.0, 0.3)),
                   Obstacle("ball", "sphere", (0.08,), (0.3, 0.3, 0.6))))
    fcl_d, coal_d = ExactDistance(robot, scene, "fcl"), ExactDistance(robot, scene, "coal")
    assert isinstance(fcl_d.backend, FclBackend)
    mesh = np.array([type(robot.geom_model.geometryObjects[p.a].geometry).__name__.startswith("BVH")
                     for p in fcl_d.pairs])
    assert mesh.any() and not exact_mask(fcl_d)[mesh].any()
    Q = np.random.default_rng(4).uniform(robot.lower, robot.upper, size=(25, robot.n))
    F, C = fcl_d.pair_distances_batch(Q), coal_d.pair_distances_batch(Q)
    np.testing.assert_array_equal(F <= 0, C <= 0)
    sep = C > 0
    assert sep.any() and (~sep).any()
    assert (F - C)[sep].max() <= 2 * TOL  # proved: bound (1) over the vertices' hull
