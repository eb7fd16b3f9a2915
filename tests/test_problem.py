"""Problems: every shipped problem loads and is what its comment says; MotionBenchMaker requests;
bad inputs; and the narrow-passage clearance derivation re-checked by brute force.

The planar checks use an exact segment-versus-box test written here in numpy, independent of the
package's distance backends; the 3-D checks call coal directly.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy import ndimage

from cspace_ompl.errors import ConfigError, UnknownRobot
from cspace_ompl.problem import MBM_CLIP_TOLERANCE, Problem, load_mbm_problem, load_problem
from cspace_ompl.scene import Scene

REPO = Path(__file__).resolve().parents[1]
PROBLEMS = REPO / "configs" / "problems"
ROBOTS = REPO / "configs" / "robots"


def _mbm_root() -> Path | None:
    for cand in (Path(__file__).resolve().parents[2] / "shared" / "mbm", Path("/work/shared/mbm")):
        if cand.is_dir():
            return cand
    return None


# ============================================================================ exact planar geometry
def _boxes(scene: Scene) -> list[tuple[float, float, float, float]]:
    """Axis-aligned planar boxes as (xmin, ymin, xmax, ymax) [m]."""
    out = []
    for o in scene.obstacles:
        assert o.kind == "box" and o.quat == (0.0, 0.0, 0.0, 1.0), o
        (x, y, _), (sx, sy, _) = o.position, o.size
        out.append((x - sx / 2, y - sy / 2, x + sx / 2, y + sy / 2))
    return out


def seg_box_hit(p0: np.ndarray, p1: np.ndarray, box) -> np.ndarray:
    """Whether the closed segments p0-p1 (..., 2) meet the closed box (Liang-Barsky clipping)."""
    d = p1 - p0
    lo_t = np.zeros(p0.shape[:-1])
    hi_t = np.ones(p0.shape[:-1])
    ok = np.ones(p0.shape[:-1], dtype=bool)
    for k, (lo, hi) in enumerate(((box[0], box[2]), (box[1], box[3]))):
        dk, pk = d[..., k], p0[..., k]
        par = np.abs(dk) < 1e-15
        ok &= ~(par & ((pk < lo) | (pk > hi)))
        with np.errstate(divide="ignore", invalid="ignore"):
            ta, tb = (lo - pk) / dk, (hi - pk) / dk
        lo_t = np.maximum(lo_t, np.where(par, -np.inf, np.minimum(ta, tb)))
        hi_t = np.minimum(hi_t, np.where(par, np.inf, np.maximum(ta, tb)))
    return ok & (lo_t <= hi_t)


def point_box_dist(p: np.ndarray, box) -> np.ndarray:
    dx = np.maximum(np.maximum(box[0] - p[..., 0], p[..., 0] - box[2]), 0.0)
    dy = np.maximum(np.maximum(box[1] - p[..., 1], p[..., 1] - box[3]), 0.0)
    return np.hypot(dx, dy)


def _point_seg_dist(c: np.ndarray, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    d = p1 - p0
    t = np.clip(((c - p0) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-300), 0.0, 1.0)
    return np.linalg.norm(p0 + t[..., None] * d - c, axis=-1)


def seg_box_dist(p0: np.ndarray, p1: np.ndarray, box) -> np.ndarray:
    """Distance [m] between segments and a box: 0 if they meet, else the least of the endpoint-box
    and corner-segment distances (exact for a segment and a convex polygon in the plane)."""
    d = np.minimum(point_box_dist(p0, box), point_box_dist(p1, box))
    for corner in ((box[0], box[1]), (box[0], box[3]), (box[2], box[1]), (box[2], box[3])):
        d = np.minimum(d, _point_seg_dist(np.array(corner), p0, p1))
    return np.where(seg_box_hit(p0, p1, box), 0.0, d)


def arm_points(Q: np.ndarray, links) -> list[np.ndarray]:
    """Base, joints and tip (..., 2) of a planar serial arm at configurations Q (..., n)."""
    pts = [np.zeros(Q.shape[:-1] + (2,))]
    a = np.zeros(Q.shape[:-1])
    for i, length in enumerate(links):
        a = a + Q[..., i]
        pts.append(pts[-1] + length * np.stack([np.cos(a), np.sin(a)], -1))
    return pts


def arm_hits(Q: np.ndarray, links, boxes) -> np.ndarray:
    pts = arm_points(Q, links)
    hit = np.zeros(Q.shape[:-1], dtype=bool)
    for b in boxes:
        for a, c in zip(pts[:-1], pts[1:]):
            hit |= seg_box_hit(a, c, b)
    return hit


def arm_distance(Q: np.ndarray, links, radius, boxes) -> np.ndarray:
    pts = arm_points(Q, links)
    d = np.full(Q.shape[:-1], np.inf)
    for b in boxes:
        for a, c in zip(pts[:-1], pts[1:]):
            d = np.minimum(d, seg_box_dist(a, c, b))
    return d - radius


# ============================================================================ torus grids
def torus_grid(n: int) -> tuple[np.ndarray, float]:
    """Cell centres (n, n, 2) of an n x n grid on [-pi, pi)^2 and the step h [rad]."""
    t = -math.pi + (np.arange(n) + 0.5) * 2 * math.pi / n
    return np.stack(np.meshgrid(t, t, indexing="ij"), -1), 2 * math.pi / n


def cell(q, n: int, lo: float = -math.pi, step: float | None = None) -> tuple[int, ...]:
    step = 2 * math.pi / n if step is None else step
    return tuple(int(np.floor((v - lo) / step)) % n for v in q)


def torus_labels(free: np.ndarray) -> np.ndarray:
    """Connected components (4-connectivity) of a boolean grid whose edges wrap around."""
    lab, count = ndimage.label(free)
    parent = np.arange(count + 1)

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for a, b in [*zip(lab[0], lab[-1]), *zip(lab[:, 0], lab[:, -1])]:
        if a and b:
            parent[find(int(a))] = find(int(b))
    roots = np.array([find(i) for i in range(count + 1)])
    return roots[lab]


def torus_clearance(coll: np.ndarray, h: float, metric: str, pad: int = 64) -> np.ndarray:
    """Distance [rad] from each cell centre to the nearest colliding cell centre, on the torus."""
    padded = np.pad(~coll, pad, mode="wrap")
    if metric == "max":
        d = ndimage.distance_transform_cdt(padded, metric="chessboard").astype(float)
    else:
        d = ndimage.distance_transform_edt(padded)
    return d[pad:-pad, pad:-pad] * h


def connected(free: np.ndarray, a: tuple[int, ...], b: tuple[int, ...], wrap: bool = True) -> bool:
    lab = torus_labels(free) if wrap else ndimage.label(free)[0]
    return bool(lab[a]) and lab[a] == lab[b]


# ============================================================================ every problem
EXPECTED = {
    "seed_2r": ("planar_2r", 2, "planar"),
    "narrow_2r": ("planar_2r", 2, "planar"),
    "enclosed_2r": ("planar_2r", 2, "planar"),
    "three_link": ("planar_3r", 3, "planar"),
    "disk_maze": ("disk", 2, "planar"),
    "panda_table_shelf": ("panda_collision", 7, "coal"),
    "ur5_shelf": ("ur5_limited", 6, "coal"),
}


@pytest.fixture(scope="module")
def problems() -> dict[str, Problem]:
    return {f.stem: load_problem(f) for f in sorted(PROBLEMS.glob("*.yaml"))}


def test_every_problem_loads(problems):
    assert set(EXPECTED) <= set(problems)
    for name, p in problems.items():
        assert p.name == name and p.source.endswith(f"{name}.yaml")
        assert p.start is not None and p.goal is not None
        assert p.start.shape == p.goal.shape == (p.robot.n,)
        assert not p.start.flags.writeable
        assert len(p.content_hash()) == 16
        if name in EXPECTED:
            robot, n, backend = EXPECTED[name]
            assert (p.robot.name, p.robot.n, p.backend) == (robot, n, backend)
            assert p.scene.planar == (backend == "planar")
    assert problems["narrow_2r"].clearance == pytest.approx(0.085637, abs=1e-6)
    assert problems["disk_maze"].clearance == 0.15
    assert problems["enclosed_2r"].clearance is None
    # The UR5 variant used has the narrower limits.
    assert np.all(problems["ur5_shelf"].robot.upper <= math.pi + 1e-12)


def test_content_hash_depends_on_robot_and_scene(problems):
    assert problems["narrow_2r"].content_hash() != problems["enclosed_2r"].content_hash()
    assert problems["narrow_2r"].content_hash() == load_problem(PROBLEMS / "narrow_2r.yaml").content_hash()


# ============================================================================ planar problems
_GRIDS: dict[tuple[str, int], tuple[np.ndarray, float]] = {}


def _torus_2r(p: Problem, n: int) -> tuple[np.ndarray, float]:
    """Collision grid (n, n) of a 2R problem on the torus (cached per problem) and its step [rad]."""
    key = (p.source, n)
    if key not in _GRIDS:
        Q, h = torus_grid(n)
        _GRIDS[key] = (arm_hits(Q, p.robot.planar.links, _boxes(p.scene)), h)
    return _GRIDS[key]


def test_seed_problem(problems):
    p = problems["seed_2r"]
    assert p.robot.planar.links == (1.0, 0.7) and p.robot.wraps.all()
    n = 512
    coll, h = _torus_2r(p, n)
    s, g = cell(p.start, n), cell(p.goal, n)
    dist = torus_clearance(coll, h, "max")
    assert dist[s] > 0.25 and dist[g] > 0.25
    assert connected(~coll, s, g)
    # the short way round (the straight segment on the torus) is blocked
    lam = np.linspace(0.0, 1.0, 2001)[:, None]
    seg = p.start + lam * p.robot.difference(p.start, p.goal)
    assert arm_hits(seg, (1.0, 0.7), _boxes(p.scene)).any()


def _narrow_constants():
    w1 = math.atan2(0.18, 0.06)
    c = (-0.55, 1.0)
    rc, psi = math.hypot(*c), math.atan2(c[1], c[0])
    t1_lo = psi - math.acos((rc**2 + 1.0 - 0.49) / (2 * rc))
    return w1, math.pi - w1, c, t1_lo


def test_narrow_passage_derivation_premises(problems):
    """Each step of the derivation in configs/problems/narrow_2r.yaml, checked by sampling."""
    p = problems["narrow_2r"]
    boxes = dict(zip((o.name for o in p.scene.obstacles), _boxes(p.scene)))
    w1, w2, c, t1_lo = _narrow_constants()
    assert p.clearance == pytest.approx((t1_lo - w1) / 2, abs=1e-6)
    assert (t1_lo - w1) / 2 == pytest.approx(0.085637, abs=1e-6)
    # (1) posts within 0.3 m of the base: link 2 never reaches them; blocks outside the unit circle.
    for name in ("post_right", "post_left"):
        b = boxes[name]
        assert max(math.hypot(x, y) for x in b[::2] for y in b[1::2]) < 0.3
    for name in ("door_left", "block_right"):
        assert point_box_dist(np.zeros(2), boxes[name]) > 1.0
    assert (boxes["door_left"][2], boxes["door_left"][1]) == pytest.approx(c, abs=1e-12)  # (xmax, ymin)
    # Band edges of link 1 (any theta2): hit just inside, free just outside.
    origin = np.zeros((1, 2))

    def link1_hits(t1: float, box) -> bool:
        e = np.array([[math.cos(t1), math.sin(t1)]])
        return bool(seg_box_hit(origin, e, box)[0])

    eps = 1e-6
    assert link1_hits(w1 - eps, boxes["post_right"]) and not link1_hits(w1 + eps, boxes["post_right"])
    assert link1_hits(w2 + eps, boxes["post_left"]) and not link1_hits(w2 - eps, boxes["post_left"])
    for t1 in np.linspace(w1 + eps, w2 - eps, 200):
        assert not any(link1_hits(t1, b) for b in boxes.values())
    # (2)-(3) door_left's collision set starts at t1_lo: sweep theta2 densely just below/above it.
    t2 = np.linspace(-math.pi, math.pi, 40001)

    def door_hit(t1: float) -> bool:
        Q = np.stack([np.full_like(t2, t1), t2], -1)
        return bool(arm_hits(Q, (1.0, 0.7), [boxes["door_left"]]).any())

    assert not door_hit(t1_lo - 1e-4) and door_hit(t1_lo + 1e-4)
    for t1 in np.linspace(w1, t1_lo - 1e-4, 25):
        assert not door_hit(t1)
    # ... and pointing at C is a collision all the way to W2, with theta2 in (0, pi).
    for t1 in np.linspace(t1_lo, w2, 25):
        e = np.array([math.cos(t1), math.sin(t1)])
        assert np.linalg.norm(np.array(c) - e) <= 0.7 + 1e-12
        beta = (math.atan2(c[1] - e[1], c[0] - e[0]) - t1) % (2 * math.pi)
        assert 0 < beta < math.pi
    # (4) block_right's corner P is in reach from the whole sector, clockwise of link 1.
    pc = (0.35, 1.0)
    assert math.atan2(pc[1], pc[0]) < w1
    for t1 in np.linspace(w1, w2, 25):
        e = np.array([math.cos(t1), math.sin(t1)])
        assert np.linalg.norm(np.array(pc) - e) <= 0.7
        beta = (math.atan2(pc[1] - e[1], pc[0] - e[0]) - t1) % (2 * math.pi)
        assert math.pi < beta < 2 * math.pi


@pytest.mark.parametrize("metric", ["max", "euclidean"])
def test_narrow_passage_clearance_brute_force(problems, metric):
    """Start and goal connect in the free space shrunk by clearance - 3h, not by clearance + 3h."""
    p = problems["narrow_2r"]
    n = 1024
    coll, h = _torus_2r(p, n)
    s, g = cell(p.start, n), cell(p.goal, n)
    dist = torus_clearance(coll, h, metric)
    c = p.clearance
    assert dist[s] > c + 3 * h and dist[g] > c + 3 * h
    assert connected(dist > c - 3 * h, s, g)
    assert not connected(dist > c + 3 * h, s, g)


def test_enclosed_has_no_path(problems):
    p = problems["enclosed_2r"]
    boxes = dict(zip((o.name for o in p.scene.obstacles), _boxes(p.scene)))
    w1, w2 = math.atan(3.0), math.pi - math.atan(3.0)
    # The argument of the file's comment: both corners are in reach from the whole sector ...
    for corner, side in (((-0.36, 1.0), +1), ((0.35, 1.0), -1)):
        assert point_box_dist(np.array(corner), boxes["door_left" if side > 0 else "block_right"]) == 0
        for t1 in np.linspace(w1, w2, 50):
            e = np.array([math.cos(t1), math.sin(t1)])
            assert np.linalg.norm(np.array(corner) - e) <= 0.7
            beta = (math.atan2(corner[1] - e[1], corner[0] - e[0]) - t1) % (2 * math.pi)
            assert (0 < beta < math.pi) if side > 0 else (math.pi < beta < 2 * math.pi)
    # ... and the brute-force picture agrees: start and goal are free but not connected.
    n = 512
    coll, _ = _torus_2r(p, n)
    s, g = cell(p.start, n), cell(p.goal, n)
    assert not coll[s] and not coll[g]
    assert not connected(~coll, s, g)


def test_three_link_problem(problems):
    p = problems["three_link"]
    links, radius = p.robot.planar.links, p.robot.planar.radius
    boxes = _boxes(p.scene)
    for q in (p.start, p.goal):
        assert arm_distance(np.asarray(q)[None], links, radius, boxes)[0] > 0.15
    lam = np.linspace(0.0, 1.0, 2001)[:, None]
    assert (arm_distance(p.start + lam * (p.goal - p.start), links, radius, boxes) < 0).any()
    # link 1 (with its radius) never reaches the boxes: the arm can always pass by folding
    for b in boxes:
        assert point_box_dist(np.zeros(2), b) > links[0] + radius


def test_disk_maze_clearance(problems):
    p = problems["disk_maze"]
    r = p.robot.planar.radius
    step = 0.02
    xs = np.arange(0.0, 10.0 + 1e-9, step)
    P = np.stack(np.meshgrid(xs, xs, indexing="ij"), -1)
    d = np.min([point_box_dist(P, b) for b in _boxes(p.scene)], axis=0) - r
    s = tuple(int(round(v / step)) for v in p.start)
    g = tuple(int(round(v / step)) for v in p.goal)
    assert d[s] > 0.5 and d[g] > 0.5
    assert connected(d > p.clearance - 0.03, s, g, wrap=False)
    assert not connected(d > p.clearance + 0.03, s, g, wrap=False)


# ============================================================================ 3-D problems
def _coal_distances(robot, scene, q) -> tuple[float, float]:
    """(least robot-obstacle distance, least self-collision distance) [m] at q, computed with coal."""
    import coal
    import pinocchio as pin

    from cspace_ompl.scene import BOX

    def tf(M):
        return coal.Transform3s(M.rotation, M.translation)

    placements = robot.geometry_placements(q)
    geoms = robot.geom_model.geometryObjects
    obs = []
    for o in scene.obstacles:
        assert o.kind == BOX
        x, y, z, w = o.quat
        R = pin.Quaternion(w, x, y, z).toRotationMatrix()
        obs.append((coal.Box(*o.size), coal.Transform3s(R, np.array(o.position))))
    req = coal.DistanceRequest()
    d_obs = min(coal.distance(g.geometry, tf(M), shape, T, req, coal.DistanceResult())
                for g, M in zip(geoms, placements) for shape, T in obs)
    d_self = min((coal.distance(geoms[a].geometry, tf(placements[a]), geoms[b].geometry,
                                tf(placements[b]), req, coal.DistanceResult())
                  for a, b in robot.self_pairs), default=math.inf)
    return d_obs, d_self


@pytest.mark.parametrize("name, margin", [("panda_table_shelf", 0.08), ("ur5_shelf", 0.05)])
def test_3d_start_and_goal_are_free(problems, name, margin):
    p = problems[name]
    for q in (p.start, p.goal):
        d_obs, d_self = _coal_distances(p.robot, p.scene, q)
        assert d_obs > margin and d_self > 0.01


def test_panda_ready_pose_clear_of_table_and_shelf(problems):
    p = problems["panda_table_shelf"]
    ready = np.array([0, -0.785, 0, -2.356, 0, 1.571, 0.785])
    assert _coal_distances(p.robot, p.scene, ready)[0] > 0.2


# ============================================================================ MotionBenchMaker
@pytest.fixture(scope="module")
def panda(problems):
    return problems["panda_table_shelf"].robot


@pytest.fixture(scope="module")
def mbm_table() -> Path:
    root = _mbm_root()
    if root is None:
        pytest.skip("MotionBenchMaker data not found (../shared/mbm)")
    return root / "panda" / "table_pick_panda"


def test_load_mbm_problem(mbm_table):
    req = mbm_table / "request0001.yaml"
    p = load_mbm_problem(req)
    doc = yaml.safe_load(req.read_text())
    js = doc["start_state"]["joint_state"]
    expect_start = [v for n, v in zip(js["name"], js["position"]) if "finger" not in n]
    goal = {c["joint_name"]: c["position"] for c in doc["goal_constraints"][0]["joint_constraints"]}
    assert p.name == "request0001" and p.source == str(req)
    assert p.robot.name == "panda_collision" and p.robot.n == 7
    np.testing.assert_allclose(p.start, expect_start)
    np.testing.assert_allclose(p.goal, [goal[f"panda_joint{i}"] for i in range(1, 8)])
    assert len(p.scene.obstacles) == 12 and p.backend is None and p.clearance is None
    # fingers held at 0.04 m, not the request's 0.065
    model = p.robot.model
    for f in ("panda_finger_joint1", "panda_finger_joint2"):
        assert p.robot.q_fixed[model.idx_qs[model.getJointId(f)]] == pytest.approx(0.04)
    # load_problem recognises the request; an already loaded robot can be passed in
    q = load_problem(req, robot=p.robot)
    np.testing.assert_array_equal(q.start, p.start)
    assert q.robot is p.robot and q.content_hash() == p.content_hash()


def _mbm_copy(tmp_path: Path, mbm_table: Path, edit) -> Path:
    shutil.copy(mbm_table / "scene0001.yaml", tmp_path / "scene0001.yaml")
    doc = yaml.safe_load((mbm_table / "request0001.yaml").read_text())
    edit(doc)
    out = tmp_path / "request0001.yaml"
    out.write_text(yaml.safe_dump(doc))
    return out


def test_mbm_values_clipped_within_tolerance(tmp_path, mbm_table, panda):
    def nudge(doc):  # panda_joint4 upper limit is -0.0698
        for c in doc["goal_constraints"][0]["joint_constraints"]:
            if c["joint_name"] == "panda_joint4":
                c["position"] = -0.0698 + 0.5 * MBM_CLIP_TOLERANCE

    p = load_mbm_problem(_mbm_copy(tmp_path, mbm_table, nudge), robot=panda)
    assert p.goal[3] == pytest.approx(p.robot.upper[3], abs=0) and p.goal[3] <= p.robot.upper[3]


@pytest.mark.parametrize("edit, field, why", [
    (lambda d: d["goal_constraints"][0]["joint_constraints"][0].update(position=3.5),
     "goal_constraints[0].joint_constraints[0].position", "outside the limits"),
    (lambda d: d["start_state"]["joint_state"]["position"].__setitem__(3, 0.01),
     "start_state.joint_state.position[3]", "outside the limits"),
    (lambda d: d["goal_constraints"][0]["joint_constraints"].pop(0),
     "goal_constraints[0].joint_constraints", "no constraint for planning joint 'panda_joint1'"),
    (lambda d: d["start_state"]["joint_state"].update(name=["a"], position=[0.0]),
     "start_state.joint_state.name", "no value for planning joint"),
    (lambda d: d.pop("goal_constraints"), "goal_constraints", "non-empty list"),
])
def test_mbm_errors(tmp_path, mbm_table, panda, edit, field, why):
    path = _mbm_copy(tmp_path, mbm_table, edit)
    with pytest.raises(ConfigError) as ei:
        load_mbm_problem(path, robot=panda)
    msg = str(ei.value)
    assert str(path) in msg and f": {field}:" in msg and why in msg, msg


def test_mbm_needs_its_scene(tmp_path, mbm_table, panda):
    shutil.copy(mbm_table / "request0001.yaml", tmp_path / "request0001.yaml")
    with pytest.raises(ConfigError, match="scene0001.yaml: file not found"):
        load_problem(tmp_path / "request0001.yaml", robot=panda)
    shutil.copy(mbm_table / "request0001.yaml", tmp_path / "req.yaml")
    with pytest.raises(ConfigError, match="requestNNNN.yaml"):
        load_mbm_problem(tmp_path / "req.yaml", robot=panda)


# ============================================================================ bad problem files
_SCENE_2D = "obstacles: [{type: box, min: [0.6, -0.2], max: [1.0, 0.1]}]\n"
_SCENE_3D = "obstacles: [{type: box, min: [0.6, -0.2, -1], max: [1.0, 0.1, 1]}]\n"


def _problem(tmp_path: Path, body: str) -> Path:
    (tmp_path / "s2.yaml").write_text(_SCENE_2D)
    (tmp_path / "s3.yaml").write_text(_SCENE_3D)
    p = tmp_path / "prob.yaml"
    p.write_text(body)
    return p


_R2 = f"robot: {ROBOTS / 'planar_2r.yaml'}\n"
_R3 = f"robot: {ROBOTS / 'planar_3r.yaml'}\n"
BAD_PROBLEMS = [
    (_R2 + "scene: s2.yaml\nstrat: [0, 0]\n", "strat", "unknown field; valid: robot, scene"),
    ("scene: s2.yaml\n", "robot", "missing"),
    ("robot: not_a_robot\nscene: s2.yaml\n", "robot", "unknown robot 'not_a_robot'"),
    (_R2, "scene", "missing"),
    (_R2 + "scene: s2.yaml\nstart: [0, 0, 0]\n", "start", "has 3 values"),
    (_R2 + "scene: s2.yaml\ngoal: 1.0\n", "goal", "expected a list of 2 numbers"),
    (_R2 + "scene: s2.yaml\nstart: [0, .nan]\n", "start[1]", "finite number"),
    (_R2 + "scene: s2.yaml\nstart: [0, zero]\n", "start[1]", "finite number"),
    (_R3 + "scene: s2.yaml\ngoal: [0, 4.0, 0]\n", "goal", "joint joint2 = 4 is outside its limits"),
    (_R2 + "scene: s2.yaml\nbackend: bullet\n", "backend", "valid: coal, fcl, planar"),
    (_R2 + "scene: s3.yaml\nbackend: planar\n", "backend", "planar (2-D) scene"),
    (_R2 + "scene: s2.yaml\nclearance: -0.1\n", "clearance", "positive"),
    (_R2 + "scene: s2.yaml\njoints: joint1\n", "joints", "list of joint names"),
    (_R2 + "scene: s2.yaml\njoints: [joint9]\n", "joints", "unknown joint 'joint9'"),
    (_R2 + "scene: s2.yaml\nfixed: [1]\n", "fixed", "mapping"),
    (_R2 + "scene: s2.yaml\nself_collision: maybe\n", "self_collision", "true or false"),
]


@pytest.mark.parametrize("body, field, why", BAD_PROBLEMS)
def test_bad_problem_names_file_and_field(tmp_path, body, field, why):
    path = _problem(tmp_path, body)
    with pytest.raises(ConfigError) as ei:
        load_problem(path)
    msg = str(ei.value)
    assert str(path) in msg and f": {field}:" in msg and why in msg, msg


def test_problem_file_errors(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        load_problem(tmp_path / "none.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("robot: [unclosed\n")
    with pytest.raises(ConfigError, match="malformed YAML"):
        load_problem(bad)
    path = _problem(tmp_path, _R2 + "scene: missing_scene.yaml\n")
    with pytest.raises(ConfigError, match="missing_scene.yaml: file not found"):
        load_problem(path)
    path = _problem(tmp_path, "robot: ../nowhere.yaml\nscene: s2.yaml\n")
    with pytest.raises(ConfigError, match="robot file not found"):
        load_problem(path)


def test_robot_keyword_overrides_the_file(tmp_path):
    path = _problem(tmp_path, _R2 + "scene: s2.yaml\nstart: [0.1, 0.2, 0.3]\n")
    with pytest.raises(ConfigError):
        load_problem(path)
    p = load_problem(path, robot=str(ROBOTS / "planar_3r.yaml"))
    assert p.robot.name == "planar_3r" and p.start.tolist() == [0.1, 0.2, 0.3]
    with pytest.raises(UnknownRobot):
        load_problem(path, robot="not_a_robot")


def test_problem_without_start_and_goal(tmp_path):
    p = load_problem(_problem(tmp_path, _R2 + "scene: s2.yaml\n"))
    assert p.start is None and p.goal is None and p.backend is None and p.clearance is None


def test_problem_with_srdf_and_group(tmp_path):
    data = Path(__file__).parent / "data" / "urdf"
    (tmp_path / "s.yaml").write_text("obstacles: [{type: sphere, radius: 0.05, position: [0.5, 0.5, 0.9]}]\n")
    (tmp_path / "p.yaml").write_text(f"robot: {data / 'arm3.urdf'}\nscene: s.yaml\n"
                                     f"srdf: {data / 'arm3.srdf'}\ngroup: wrist\nstart: [0.1]\n")
    p = load_problem(tmp_path / "p.yaml")
    assert p.robot.joint_names == ("j3",) and p.start.tolist() == [0.1]
    (tmp_path / "q.yaml").write_text(f"robot: {data / 'arm3.urdf'}\nscene: s.yaml\n"
                                     f"srdf: {data / 'arm3.srdf'}\ngroup: elbow\n")
    with pytest.raises(ConfigError) as ei:
        load_problem(tmp_path / "q.yaml")
    assert ei.value.path == str(tmp_path / "q.yaml") and ei.value.field == "group"
