"""Local joint radii (cspace_ompl/bounds.py, item 4): never below the truth, never above the
global radii, and the certified segment check stays sound with them."""

from __future__ import annotations

import math

import coal
import numpy as np
import pinocchio as pin
import pytest

import cspace_ompl.bounds as bounds_mod
import cspace_ompl.segment as segment_mod
from cspace_ompl.bounds import (_LOCAL_FP_SLACK, DisplacementBound, LocalRadii, _axis_bases,
                                _probe_points, hull_points, joint_radii, local_radii_pay)
from cspace_ompl.distance import ExactDistance, build_pairs
from cspace_ompl.robot import PRISMATIC, _finish, load_robot
from cspace_ompl.scene import PLANAR_HALF_HEIGHT, Obstacle, Scene
from cspace_ompl.segment import (DistanceCache, _local_retry, _Pieces, certify_segment,
                                 rounding_slack, segment_points)

H2 = 2 * PLANAR_HALF_HEIGHT


def _capsule_link(gm, jid, name, length, radius=0.03, along="x"):
    rot = pin.utils.rotate("y", math.pi / 2) if along == "x" else np.eye(3)
    offset = np.array([length / 2, 0, 0]) if along == "x" else np.array([0, 0, length / 2])
    gm.addGeometryObject(pin.GeometryObject(name, jid, pin.SE3(rot, offset),
                                            coal.Capsule(radius, length)))


def _tree_robot():
    """A kinematic tree: a base joint about z with two branches (joint ids interleave them)."""
    model, gm = pin.Model(), pin.GeometryModel()
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([0.1, 0, 0.2])), "base")
    ja = model.addJoint(j1, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0.3, 0.1, 0])), "a1")
    jb = model.addJoint(j1, pin.JointModelRX(), pin.SE3(np.eye(3), np.array([-0.2, 0, 0.1])), "b1")
    ja2 = model.addJoint(ja, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([0.4, 0, 0])), "a2")
    for jid in (j1, ja, jb, ja2):
        model.appendBodyToJoint(jid, pin.Inertia.Random(), pin.SE3.Identity())
        model.lowerPositionLimit[model.idx_qs[jid]] = -2.5
        model.upperPositionLimit[model.idx_qs[jid]] = 2.5
    _capsule_link(gm, j1, "hub", 0.2, along="z")
    _capsule_link(gm, ja, "arm_a", 0.4)
    _capsule_link(gm, jb, "arm_b", 0.3, along="z")
    _capsule_link(gm, ja2, "hand_a", 0.25)
    gm.addGeometryObject(pin.GeometryObject("box_a", ja2, pin.SE3(np.eye(3), np.array([0.3, 0.05, 0])),
                                            coal.Box(0.1, 0.06, 0.04)))
    return _finish("tree", model, gm, None, "tree", ["base", "b1", "a2", "a1"], None, True, None)


def _rpr_robot():
    """Revolute - prismatic - revolute: the prismatic joint lies between the two revolute ones."""
    model, gm = pin.Model(), pin.GeometryModel()
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "r1")
    j2 = model.addJoint(j1, pin.JointModelPX(), pin.SE3(np.eye(3), np.array([0.2, 0, 0])), "p")
    j3 = model.addJoint(j2, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0.1, 0, 0.05])), "r2")
    for jid, (lo, hi) in ((j1, (-3.0, 3.0)), (j2, (-0.3, 0.4)), (j3, (-2.0, 2.0))):
        model.appendBodyToJoint(jid, pin.Inertia.Random(), pin.SE3.Identity())
        model.lowerPositionLimit[model.idx_qs[jid]] = lo
        model.upperPositionLimit[model.idx_qs[jid]] = hi
    _capsule_link(gm, j2, "slider", 0.3)
    _capsule_link(gm, j3, "tool", 0.35)
    gm.addGeometryObject(pin.GeometryObject("ball", j3, pin.SE3(np.eye(3), np.array([0.35, 0, 0])),
                                            coal.Sphere(0.05)))
    return _finish("rpr", model, gm, None, "rpr", None, None, False, None)


def _continuous_arm(tmp_path_factory):
    path = tmp_path_factory.mktemp("robots") / "cont_3r.yaml"
    path.write_text("type: planar_arm\nlinks: [0.5, 0.4, 0.3]\nradius: 0.02\ncontinuous: true\n")
    return load_robot(str(path))


ROBOTS = ["configs/robots/planar_2r.yaml", "configs/robots/planar_3r.yaml",
          "configs/robots/disk.yaml", "panda_collision", "ur5", "tree", "rpr", "continuous"]


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request, tmp_path_factory):
    if request.param == "tree":
        return _tree_robot()
    if request.param == "rpr":
        return _rpr_robot()
    if request.param == "continuous":
        return _continuous_arm(tmp_path_factory)
    return load_robot(request.param)


def _body_probes(shape) -> np.ndarray:
    """Probe points that belong to the body: bounds._probe_points minus, for meshes, the frame
    origin (a mesh need not contain its frame's origin; primitives are centred on it)."""
    pts = _probe_points(shape)
    return pts[1:] if hasattr(shape, "vertices") and len(pts) > 1 else pts


def _local(robot, passes=2):
    return LocalRadii(robot, joint_radii(robot), build_pairs(robot, Scene(())), passes=passes)


def _samples(robot, c, box, rng, k):
    """k configurations of Box(c, box) within the joint limits (continuous joints unwrapped)."""
    Q = c + rng.uniform(-1.0, 1.0, (k, robot.n)) * box
    bounded = ~robot.wraps
    Q[:, bounded] = np.clip(Q[:, bounded], robot.lower[bounded], robot.upper[bounded])
    return Q


def _centres_and_boxes(robot, rng, k, scale=(0.01, 0.3)):
    C = rng.uniform(robot.lower, robot.upper, (k, robot.n))
    ext = np.where(robot.wraps, math.pi, (robot.upper - robot.lower) / 2)
    return C, rng.uniform(*scale, (k, robot.n)) * ext


def _axis_distances_brute(robot, q, pts):
    """dist(p, axis_j) (G, n, K) of world points pts[g] (K, 3) at q: cross products."""
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, robot.to_pin(q))
    out = np.zeros((len(pts), robot.n, max(len(p) for p in pts)))
    for j, pj in enumerate(robot.planning_joints):
        if pj.kind == PRISMATIC:
            continue
        M = data.oMi[pj.joint_id]
        u = np.asarray(M.rotation) @ np.asarray(pj.axis)
        o = np.asarray(M.translation)
        for g, P in enumerate(pts):
            out[g, j, :len(P)] = np.linalg.norm(np.cross(P - o, u), axis=1)
    return out


def _world(robot, q, local_pts):
    return [P @ np.asarray(M.rotation).T + np.asarray(M.translation)
            for M, P in zip(robot.geometry_placements(q), local_pts)]


def _exact_recursion(robot, R, A, box):
    """The distal-first recursion of item 4, body by body, in plain Python (the reference)."""
    jid = [p.joint_id for p in robot.planning_joints]
    ref = np.array(np.broadcast_to(R, A.shape))
    for m in range(A.shape[0]):
        for g, geom in enumerate(robot.geom_model.geometryObjects):
            chain = list(robot.model.supports[geom.parentJoint])
            s = 0.0
            for j in sorted((j for j in range(robot.n) if jid[j] in chain), key=lambda j: -jid[j]):
                if robot.planning_joints[j].kind != PRISMATIC:
                    ref[m, g, j] = min(R[g, j], A[m, g, j] + s)
                s += ref[m, g, j] * box[m, j]
    return ref


# ====================================================================== A, hulls, recursion
def test_axis_distances_bound_the_hull_exactly(robot):
    """A[g, j](c) is max over hull points of the point-axis distance plus e_g (+ 1e-9-ish)."""
    L = _local(robot)
    rng = np.random.default_rng(5)
    C = rng.uniform(robot.lower, robot.upper, (6, robot.n))
    A = L.axis_distances(C)
    geoms = robot.geom_model.geometryObjects
    hulls = [hull_points(g.geometry) for g in geoms]
    moves = joint_radii(robot) > 0
    for i, c in enumerate(C):
        d = _axis_distances_brute(robot, c, _world(robot, c, [h[0] for h in hulls])).max(axis=2)
        for g in range(len(geoms)):
            for j, pj in enumerate(robot.planning_joints):
                if pj.kind == PRISMATIC or not moves[g, j]:
                    continue
                exact = d[g, j] + hulls[g][1]
                assert exact <= A[i, g, j] <= exact + 1e-7, (g, j, exact, A[i, g, j])


def test_hull_contains_the_probe_points(robot):
    for g in robot.geom_model.geometryObjects:
        K, e = hull_points(g.geometry)
        lo, hi = K.min(axis=0), K.max(axis=0)
        # every probe point is within e of the hull's bounding box (the hulls are boxes,
        # segments or points here), a necessary condition for g in conv(K) + ball(e)
        P = _body_probes(g.geometry)
        gap = np.linalg.norm(np.maximum(0.0, np.maximum(lo - P, P - hi)), axis=1)
        assert np.all(gap <= e + 1e-12), g.name


@pytest.mark.parametrize("passes", [1, 2, 3])
def test_passes_never_beat_the_exact_recursion(robot, passes):
    """Every pass is at least the exact recursion (so valid whenever it is), and enough passes
    give it exactly; an unsorted planning-joint order (tree robot) is handled."""
    R = joint_radii(robot)
    rng = np.random.default_rng(2)
    C, box = _centres_and_boxes(robot, rng, 12)
    A = _local(robot).axis_distances(C)
    ref = _exact_recursion(robot, R, A, box)
    Rl = _local(robot, passes).radii(A, box)
    assert np.all(Rl >= ref - 1e-12)
    deep = _local(robot, robot.n + 1).radii(A, box)
    np.testing.assert_allclose(deep, ref, rtol=0, atol=1e-12)


def test_local_never_above_global(robot):
    R = joint_radii(robot)
    rng = np.random.default_rng(4)
    C, box = _centres_and_boxes(robot, rng, 40, (0.0, 0.3))
    L = _local(robot)
    Rl = L.radii(L.axis_distances(C), box)
    assert np.all(Rl <= R[None] + 1e-15)
    moved = R > 0
    ratio = (Rl / np.where(moved, R, 1.0))[:, moved]
    print(f"{robot.name}: local / global radius mean {ratio.mean():.2f}, median "
          f"{np.median(ratio):.2f}, min {ratio.min():.2f} (half-widths up to 30 % of the range)")
    if not robot.wraps.any() and robot.planning_joints[0].kind != PRISMATIC:
        assert ratio.mean() < 0.99  # the refinement does something on arms


# ====================================================================== the claim, sampled
def test_radius_claim_sampled(robot):
    """dist(p(q), axis_j(q)) <= Rl[g, j] for every probe point at sampled q in the box."""
    L = _local(robot)
    rng = np.random.default_rng(9)
    C, box = _centres_and_boxes(robot, rng, 10)
    Rl = L.radii(L.axis_distances(C), box)
    local_pts = [_body_probes(g.geometry) for g in robot.geom_model.geometryObjects]
    moves = joint_radii(robot) > 0  # the claim is about the joints that move the body
    worst = 0.0
    for i in range(len(C)):
        for q in _samples(robot, C[i], box[i], rng, 12):
            d = _axis_distances_brute(robot, q, _world(robot, q, local_pts)).max(axis=2) * moves
            assert np.all(d <= Rl[i] + 1e-9), (i, np.max(d - Rl[i]))
            pos = Rl[i] > 0
            if pos.any():
                worst = max(worst, float(np.max(d[pos] / Rl[i][pos])))
    print(f"{robot.name}: largest sampled distance-to-axis / Rl {worst:.2f}")
    if not all(j.kind == PRISMATIC for j in robot.planning_joints):  # no axis to measure from
        assert worst > 0.9  # the samples reach the radius: the claim is tested where it is tight


def test_point_speed_within_local_radius(robot):
    """Finite differences at sampled q in the box: joint j moves no probe point faster than
    Rl[g, j] (prismatic: 1)."""
    L = _local(robot)
    rng = np.random.default_rng(13)
    C, box = _centres_and_boxes(robot, rng, 8)
    Rl = L.radii(L.axis_distances(C), box)
    local_pts = [_body_probes(g.geometry) for g in robot.geom_model.geometryObjects]
    eps = 1e-6
    for i in range(len(C)):
        for q in _samples(robot, C[i], box[i], rng, 4):
            base = _world(robot, q, local_pts)
            for j in range(robot.n):
                qe = q.copy()
                qe[j] += eps if q[j] + eps <= robot.upper[j] or robot.wraps[j] else -eps
                moved = _world(robot, qe, local_pts)
                for g, (a, b) in enumerate(zip(base, moved)):
                    speed = float(np.max(np.linalg.norm(b - a, axis=1))) / eps
                    assert speed <= Rl[i, g, j] * (1 + 1e-4) + 1e-6, (g, j, speed, Rl[i, g, j])


def test_sampled_displacement_within_local_rho(robot):
    """The probe points' displacement from the centre stays below sum_j Rl[g, j] |q_j - c_j|."""
    L = _local(robot)
    rng = np.random.default_rng(17)
    C, box = _centres_and_boxes(robot, rng, 12)
    Rl = L.radii(L.axis_distances(C), box)
    R = joint_radii(robot)
    local_pts = [_body_probes(g.geometry) for g in robot.geom_model.geometryObjects]
    ratios_l, ratios_g = [], []
    for i in range(len(C)):
        ref = _world(robot, C[i], local_pts)
        for q in _samples(robot, C[i], box[i], rng, 15):
            d = np.abs(robot.difference(C[i], q)) if robot.wraps.any() else np.abs(q - C[i])
            rho_l, rho_g = Rl[i] @ d, R @ d
            for g, (a, b) in enumerate(zip(ref, _world(robot, q, local_pts))):
                disp = float(np.max(np.linalg.norm(b - a, axis=1)))
                assert disp <= rho_l[g] * (1 + 1e-9) + 1e-9, (g, disp, rho_l[g])
                if rho_g[g] > 1e-9:
                    ratios_l.append(disp / rho_l[g])
                    ratios_g.append(disp / rho_g[g])
    print(f"{robot.name}: sampled displacement / rho median, local {np.median(ratios_l):.2f} "
          f"vs global {np.median(ratios_g):.2f}")
    assert np.median(ratios_l) > 0.2 and np.median(ratios_l) >= np.median(ratios_g) - 1e-9


def test_two_centres_for_a_segment_piece(robot):
    """Radii from min(A(c0), A(c1)) with dq = |c1 - c0| hold on the box spanned by the piece."""
    L = _local(robot)
    rng = np.random.default_rng(21)
    local_pts = [_body_probes(g.geometry) for g in robot.geom_model.geometryObjects]
    for _ in range(8):
        c0 = rng.uniform(robot.lower, robot.upper)
        c1 = c0 + rng.uniform(-0.3, 0.3, robot.n) * np.where(robot.wraps, 1.0, robot.upper - robot.lower)
        bounded = ~robot.wraps
        c1[bounded] = np.clip(c1[bounded], robot.lower[bounded], robot.upper[bounded])
        A = L.axis_distances(np.stack([c0, c1]))
        Rl = L.radii(np.minimum(A[0], A[1])[None], np.abs(c1 - c0))[0]
        lo, hi = np.minimum(c0, c1), np.maximum(c0, c1)
        moves = joint_radii(robot) > 0
        for q in lo + rng.uniform(0, 1, (12, robot.n)) * (hi - lo):
            d = _axis_distances_brute(robot, q, _world(robot, q, local_pts)).max(axis=2) * moves
            assert np.all(d <= Rl + 1e-9)


# ====================================================================== pair bounds
def _panda_scene():
    return Scene((Obstacle("table", "box", (1.0, 1.2, 0.05), (0.55, 0.0, 0.25)),
                  Obstacle("ball", "sphere", (0.1,), (0.4, 0.35, 0.6)),
                  Obstacle("post", "cylinder", (0.05, 0.8), (0.3, -0.4, 0.4))))


@pytest.mark.parametrize("name", ["panda_collision", "ur5"])
def test_pair_distance_is_lipschitz_under_the_local_bound(name):
    """|D_p(q) - D_p(c)| <= B_p^loc(c, |q - c|) (+ tolerance): obstacle and self pairs."""
    r = load_robot(name)
    exact = ExactDistance(r, _panda_scene(), "coal")
    bound = DisplacementBound.build(r, exact.pairs, "link", local=True)
    rng = np.random.default_rng(11)
    C = rng.uniform(r.lower, r.upper, (20 if name == "ur5" else 40, r.n))
    H = rng.uniform(0.0, 0.15, (len(C), r.n))
    Dc = exact.pair_distances_batch(C)
    tol = 2 * exact.tolerance
    tighter = 0
    for k in range(len(C)):
        Q = C[k] + rng.uniform(-1, 1, (10 if name == "ur5" else 25, r.n)) * H[k]
        Q = np.clip(Q, r.lower, r.upper)
        Dq = exact.pair_distances_batch(Q)
        Bl = bound.local_pair_bounds(np.repeat(C[k][None], len(Q), 0), np.abs(Q - C[k]))
        Bg = bound.pair_bounds(np.abs(Q - C[k]))
        assert np.all(Bl <= Bg + 1e-12)
        tighter += int(np.sum(Bl < Bg - 1e-9))
        exact_depth = exact.backend.depth_exact
        # Signed distances (convex pairs): both directions. Meshes: a negative value only says
        # "in collision" (true distance 0), which is all the FREE certificate reads.
        lower = np.where(exact_depth, Dq, np.maximum(Dq, 0.0))
        check = exact_depth | (Dc[k] > 0)
        assert np.all((lower >= Dc[k] - Bl - tol) | ~check)
        assert np.all((Dq <= Dc[k] + Bl + tol) | ~exact_depth)
    assert tighter > 0


def test_self_pairs_use_the_symmetric_difference():
    """A self pair's local bound counts only joints moving exactly one of its two bodies."""
    r = load_robot("panda_collision")
    pairs = build_pairs(r, Scene(()))
    b = DisplacementBound.build(r, pairs, "link", local=True)
    rng = np.random.default_rng(1)
    C, box = _centres_and_boxes(r, rng, 5)
    A = b.axis_distances(C)
    Rl = b.local.radii(A, box)
    B = b.local_pair_bounds(C, box)
    moves = b.R > 0
    for k, p in enumerate(pairs):
        only_a, only_b = moves[p.a] & ~moves[p.b], moves[p.b] & ~moves[p.a]
        expect = (Rl[:, p.a] * only_a * box).sum(1) + (Rl[:, p.b] * only_b * box).sum(1)
        np.testing.assert_allclose(B[:, k], expect, rtol=1e-12, atol=1e-15)


def test_other_kinds_keep_their_meaning():
    r = load_robot("panda_collision")
    pairs = build_pairs(r, _panda_scene())
    rng = np.random.default_rng(0)
    C, dq = rng.uniform(r.lower, r.upper, (30, r.n)), rng.uniform(0, 0.3, (30, r.n))
    for kind in ("global", "joint"):
        b = DisplacementBound.build(r, pairs, kind, local=True)
        assert b.local is None
        np.testing.assert_array_equal(b.local_pair_bounds(C, dq), b.pair_bounds(dq))
    bl = DisplacementBound.build(r, pairs, "link", local=True)
    assert np.all(bl.local_pair_bounds(C, dq) <= bl.pair_bounds(dq) + 1e-12)


def test_default_policy():
    assert not local_radii_pay(load_robot("panda_collision"))  # capsules: cheap queries
    assert local_radii_pay(load_robot("ur5"))  # meshes
    r = load_robot("configs/robots/planar_2r.yaml")
    pairs = build_pairs(r, Scene(()))
    assert DisplacementBound.build(r, pairs, "link").local is None
    assert DisplacementBound.build(r, pairs, "link", local=True).local is not None


# ====================================================================== certified segments
def _box2d(name, xlo, xhi, ylo, yhi) -> Obstacle:
    return Obstacle(name, "box", (xhi - xlo, yhi - ylo, H2), ((xlo + xhi) / 2, (ylo + yhi) / 2, 0.0))


def _dense_collides(dist, qa, qb, step=1e-3) -> bool:
    dq = dist.robot.difference(qa, qb)
    k = max(1, int(math.ceil(np.abs(dq).max() / step)))
    t = np.linspace(0.0, 1.0, k + 1)
    return bool(dist.in_collision_batch(np.asarray(qa)[None] + t[:, None] * dq[None]).any())


@pytest.fixture(params=["piece", "whole"])
def segment_mode(request, monkeypatch):
    monkeypatch.setattr(segment_mod, "LOCAL_SEGMENT_MODE", request.param)
    return request.param


@pytest.mark.parametrize("robot_name,scene", [
    ("configs/robots/planar_3r.yaml",
     Scene((_box2d("upper", -0.3, 0.3, 0.5, 0.8), _box2d("right", 0.6, 1.0, -0.2, 0.1),
            _box2d("plate", 1.0, 1.3, 0.019, 0.021)), planar=True)),
    ("continuous", Scene((_box2d("east", 0.7, 0.9, -0.3, 0.3), _box2d("north", -0.2, 0.2, 0.8, 1.0)),
                         planar=True)),
])
def test_local_segments_sound_and_never_worse(robot_name, scene, segment_mode, tmp_path_factory):
    """With local radii a segment is certified whenever it is without them, with no more
    queries (the bisection tree is a subtree), and every certified segment is free."""
    arm = (_continuous_arm(tmp_path_factory) if robot_name == "continuous"
           else load_robot(robot_name))
    dist = ExactDistance(arm, scene, "planar")
    oracle = ExactDistance(arm, scene, "coal")  # not the backend that certified
    bg = DisplacementBound.build(arm, dist.pairs, "link", local=False)
    bl = DisplacementBound.build(arm, dist.pairs, "link", local=True)
    rng = np.random.default_rng(3)
    fewer = n_cert = 0
    for i in range(40):
        qa = rng.uniform(arm.lower, arm.upper)
        qb = arm.wrap(qa + rng.uniform(-1, 1, arm.n) * (2.5 if i % 2 else 0.6))
        qb = np.where(arm.wraps, qb, np.clip(qb, arm.lower, arm.upper))
        rg, rl = certify_segment(dist, bg, qa, qb), certify_segment(dist, bl, qa, qb)
        assert rl.queries <= rg.queries
        fewer += rl.queries < rg.queries
        if rg.certified:
            assert rl.certified
        if rl.certified:
            n_cert += 1
            assert not _dense_collides(oracle, qa, qb), (qa, qb)
        if rl.collision_at is not None:
            assert oracle.in_collision(rl.collision_at)
            np.testing.assert_array_equal(rl.collision_at, rg.collision_at)
    print(f"{arm.name} ({segment_mode}): {fewer} of 40 segments took fewer queries, "
          f"{n_cert} certified")
    assert n_cert >= 8


def test_local_segments_panda(segment_mode, panda_problem):
    """Panda segments: same verdicts as without local radii, never more queries, fewer overall."""
    problem = panda_problem
    r = problem.robot
    dist = ExactDistance(r, problem.scene, "coal")
    bg = DisplacementBound.build(r, dist.pairs, "link", local=False)
    bl = DisplacementBound.build(r, dist.pairs, "link", local=True)
    rng = np.random.default_rng(8)
    total_g = total_l = done = 0
    for _ in range(2000):  # rejection sampling of collision-free ends, bounded
        if done == 12:
            break
        qa = rng.uniform(r.lower, r.upper)
        qb = np.clip(qa + rng.uniform(-0.6, 0.6, r.n), r.lower, r.upper)
        if dist.in_collision(qa) or dist.in_collision(qb):
            continue
        done += 1
        rg, rl = certify_segment(dist, bg, qa, qb), certify_segment(dist, bl, qa, qb)
        assert rl.queries <= rg.queries and (rl.certified or not rg.certified)
        assert (rl.collision_at is None) == (rg.collision_at is None)
        total_g, total_l = total_g + rg.queries, total_l + rl.queries
    print(f"panda segments ({segment_mode}): {total_l} queries with local radii, {total_g} without")
    assert done == 12 and total_l < total_g


def test_end_axis_distances_are_cached(segment_mode):
    r = load_robot("configs/robots/planar_2r.yaml")
    scene = Scene((_box2d("upper", -0.3, 0.3, 0.5, 0.8),), planar=True)
    dist = ExactDistance(r, scene, "planar")
    bl = DisplacementBound.build(r, dist.pairs, "link", local=True)
    cache = DistanceCache(16)
    qa, qb = np.array([-1.0, 0.5]), np.array([0.5, -0.5])  # certified after a bisection
    first = certify_segment(dist, bl, qa, qb, cache=cache)
    assert first.certified and first.queries > 2
    assert cache.get_aux(qa) is not None and cache.get_aux(qb) is not None
    np.testing.assert_array_equal(cache.get_aux(qa), bl.axis_distances(qa[None])[0])
    again = certify_segment(dist, bl, qa, qb, cache=cache)
    assert again.certified == first.certified and again.queries < first.queries


def test_module_default_switch(monkeypatch):
    r = load_robot("panda_collision")
    pairs = build_pairs(r, Scene(()))
    monkeypatch.setattr(bounds_mod, "LOCAL_RADII_DEFAULT", True)
    assert DisplacementBound.build(r, pairs, "link").local is not None
    monkeypatch.setattr(bounds_mod, "LOCAL_RADII_DEFAULT", False)
    ur5 = load_robot("ur5")
    assert DisplacementBound.build(ur5, build_pairs(ur5, Scene(())), "link").local is None


# ====================================================================== LocalRadii's pieces
def test_axis_bases_span_the_plane_orthogonal_to_the_axis():
    rng = np.random.default_rng(6)
    axes = np.vstack([np.eye(3), -np.eye(3), rng.normal(size=(20, 3)) * rng.uniform(0.1, 5, (20, 1))])
    B = _axis_bases(axes)
    u = axes / np.linalg.norm(axes, axis=1, keepdims=True)
    np.testing.assert_allclose(np.einsum("nka,nkb->nab", B, B), np.broadcast_to(np.eye(2), (len(axes), 2, 2)),
                               atol=1e-14)
    np.testing.assert_allclose(np.einsum("nka,nk->na", B, u), 0.0, atol=1e-14)
    # So |B^T v| is the distance of v to the axis line through the origin.
    v = rng.normal(size=(len(axes), 3))
    along = np.einsum("nk,nk->n", v, u)[:, None] * u
    np.testing.assert_allclose(np.linalg.norm(np.einsum("nka,nk->na", B, v), axis=1),
                               np.linalg.norm(v - along, axis=1), rtol=1e-13)


def test_hull_matrix_gives_the_world_hull_points(robot):
    """The stacked planning-joint frames times the block matrix are the hull points placed by the
    robot's own forward kinematics (fixed joints between anchor and geometry included)."""
    L = _local(robot)
    hulls = [hull_points(g.geometry) for g in robot.geom_model.geometryObjects]
    rng = np.random.default_rng(12)
    data = robot.model.createData()
    for q in rng.uniform(robot.lower, robot.upper, (5, robot.n)):
        pin.forwardKinematics(robot.model, data, robot.to_pin(q))
        H = np.hstack([np.eye(4)] + [data.oMi[j].homogeneous for j in L._frames])  # [H_0 ... H_F]
        P = H @ L._Zbd  # (4, G K)
        for g, (M, (K, _)) in enumerate(zip(robot.geometry_placements(q), hulls)):
            world = K @ np.asarray(M.rotation).T + np.asarray(M.translation)
            got = P[:3, g * L._K:(g + 1) * L._K].T
            np.testing.assert_allclose(got, world[np.arange(L._K) % len(world)], atol=1e-12)
            np.testing.assert_array_equal(P[3, g * L._K:(g + 1) * L._K], 1.0)


def test_fp_allowance_reach_bounds_every_world_coordinate(robot):
    """reach (1e-9 per m of it is the allowance) is at least the norm of every joint origin and of
    every point of every hull (K_g plus e_g) at configurations within the limits."""
    L = _local(robot)
    reach = L._fp / _LOCAL_FP_SLACK - 1.0
    hulls = [hull_points(g.geometry) for g in robot.geom_model.geometryObjects]
    rng = np.random.default_rng(14)
    data = robot.model.createData()
    corners = np.array(np.meshgrid(*zip(robot.lower, robot.upper))).reshape(robot.n, -1).T
    worst = 0.0
    for q in np.vstack([corners, rng.uniform(robot.lower, robot.upper, (20, robot.n))]):
        pin.forwardKinematics(robot.model, data, robot.to_pin(q))
        worst = max([worst] + [float(np.linalg.norm(data.oMi[j].translation))
                               for j in range(robot.model.njoints)])
        for M, (K, e) in zip(robot.geometry_placements(q), hulls):
            world = K @ np.asarray(M.rotation).T + np.asarray(M.translation)
            worst = max(worst, float(np.linalg.norm(world, axis=1).max()) + e)
    assert worst <= reach, (worst, reach)


# ====================================================================== step 2b of segment.py
def _bisect(dist, bound, qa, qb, levels):
    """The pieces of a bisection level and the local retry object, built as certify_segment
    builds them (every piece halved, whatever its test says)."""
    dq = dist.robot.difference(qa, qb)
    slack = rounding_slack(qa, qb, dq)
    D_ends = dist.pair_distances_batch(np.stack([qa, qb]))
    retry = _local_retry(bound, qa, qb, np.abs(dq), slack, None)
    pieces = _Pieces.whole(D_ends)
    for _ in range(levels):
        Qm = segment_points(qa, dq, pieces.t0 + pieces.width / 2)
        retry.add(Qm)
        pieces = pieces.halve(dist.pair_distances_batch(Qm))
    return pieces, retry, dq, np.abs(dq) * pieces.width + slack


def test_step2b_local_bounds_are_the_documented_formula(segment_mode, tmp_path_factory):
    """retry.bounds equals its docstring's formula computed here from fresh axis distances:
    piece mode B^loc = LocalRadii.pair_bounds(min(A(c0), A(c1)), h) with c0, c1 each piece's
    own evaluated ends (qa and qb themselves at t = 0 and 1); whole mode w B^loc(|dq|) +
    B^loc(2 e) with the radii of min(A(qa), A(qb)) for |dq| + 2 e. Asked for one piece first,
    then for all (the rows of configurations already seen), several levels at once; continuous
    joints 1e6 rad out, so that the rounding allowance e shows at the comparison's precision."""
    robot = _continuous_arm(tmp_path_factory)
    scene = Scene((_box2d("east", 0.7, 0.9, -0.3, 0.3),), planar=True)
    dist = ExactDistance(robot, scene, "planar")
    bound = DisplacementBound.build(robot, dist.pairs, "link", local=True)
    local = bound.local
    rng = np.random.default_rng(12)
    for levels in (1, 3):
        qa = rng.uniform(-math.pi, math.pi, robot.n) + 2 * math.pi * 159155
        qb = qa + rng.uniform(-1.0, 1.0, robot.n)
        pieces, retry, dq, h = _bisect(dist, bound, qa, qb, levels)
        k = pieces.t0.size
        hk = np.broadcast_to(h, (k, robot.n))
        first = retry.bounds(pieces, np.array([k - 1]), hk[-1:])
        got = retry.bounds(pieces, np.arange(k), hk)
        np.testing.assert_array_equal(first[0], got[-1])
        slack = rounding_slack(qa, qb, dq)
        assert slack.min() > 1e-9
        if segment_mode == "piece":
            def at(t):
                return qa if t == 0.0 else qb if t == 1.0 else segment_points(qa, dq, np.array([t]))[0]
            C0 = np.stack([at(t) for t in pieces.t0])
            C1 = np.stack([at(t + pieces.width) for t in pieces.t0])
            A = np.minimum(local.axis_distances(C0), local.axis_distances(C1))
            want = local.pair_bounds(A, hk)
        else:
            A = local.axis_distances(np.stack([qa, qb]))
            Rw = local.radii(np.minimum(A[0], A[1])[None], np.abs(dq) + slack)
            B = local.pair_bounds_with(np.concatenate([Rw, Rw]), np.stack([np.abs(dq), slack]))
            want = np.broadcast_to(pieces.width * B[0] + B[1], got.shape)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=0)
        assert np.all(want > 0)


def _tree_scene():
    return Scene((Obstacle("ball", "sphere", (0.1,), (0.3, 0.2, 0.1)),
                  Obstacle("b", "box", (0.2, 0.2, 0.2), (-0.3, 0.1, 0.2))))


@pytest.mark.parametrize("robot_name", ["configs/robots/planar_3r.yaml", "continuous", "tree"])
def test_step2b_local_bound_holds_along_every_piece(robot_name, segment_mode, tmp_path_factory):
    """The local bound B^loc of a piece [t0, t1], in either mode, bounds how far every pair's
    distance falls along the exact piece from either end (the oracle: the exact distances at
    sampled points of the piece, planar backend, or coal with self pairs for the tree robot):
    d_p(q(t)) >= D_p(t0) - s B^loc and >= D_p(t1) - (1 - s) B^loc, s = (t - t0) / (t1 - t0).
    It is never above the configuration-free bound."""
    if robot_name == "tree":
        robot, scene, backend = _tree_robot(), _tree_scene(), "coal"
    else:
        robot = (_continuous_arm(tmp_path_factory) if robot_name == "continuous"
                 else load_robot(robot_name))
        scene = Scene((_box2d("upper", -0.3, 0.3, 0.5, 0.8), _box2d("right", 0.6, 1.0, -0.2, 0.1)),
                      planar=True)
        backend = "planar"
    dist = ExactDistance(robot, scene, backend)
    bound = DisplacementBound.build(robot, dist.pairs, "link", local=True)
    tol = 2 * dist.tolerance + 1e-12
    rng = np.random.default_rng(31)
    tight = 0.0
    for i in range(6):
        qa = rng.uniform(robot.lower, robot.upper)
        qb = qa + rng.uniform(-1, 1, robot.n) * (1.2 if i % 2 else 0.5)
        qb = np.where(robot.wraps, qb, np.clip(qb, robot.lower, robot.upper))
        for levels in (0, 1, 3):
            pieces, retry, dq, h = _bisect(dist, bound, qa, qb, levels)
            k = pieces.t0.size
            B = np.broadcast_to(retry.bounds(pieces, np.arange(k), h), (k, len(dist.pairs)))
            assert np.all(B <= bound.pair_bounds(h) + 1e-12)
            s = rng.uniform(0.0, 1.0, (k, 8))
            X = segment_points(qa, dq, (pieces.t0[:, None] + s * pieces.width).reshape(-1))
            D = dist.pair_distances_batch(X).reshape(k, 8, -1)
            ok = (pieces.D0 > 0)[:, None] & (pieces.D1 > 0)[:, None]  # drops start at d > 0
            fall0 = pieces.D0[:, None] - D  # how far each pair's distance fell from the start
            fall1 = pieces.D1[:, None] - D
            assert np.all((fall0 <= s[..., None] * B[:, None] + tol) | ~ok)
            assert np.all((fall1 <= (1 - s[..., None]) * B[:, None] + tol) | ~ok)
            with np.errstate(divide="ignore", invalid="ignore"):
                r = np.where(ok & (B[:, None] > 1e-6), fall0 / (s[..., None] * B[:, None]), 0.0)
            tight = max(tight, float(np.nanmax(r)))
    print(f"{robot_name} ({segment_mode}): largest fall / (s B_loc) {tight:.2f}")
    assert tight > 0.3  # the pieces are long enough for the bound to matter


def _ball_samples(c, u, rho, rng, k, robot):
    """The 2n vertices of the weighted-L1 ball {sum_j u_j |q_j - c_j| < rho} (shrunk by 1e-9)
    and k random points inside it, within the joint limits."""
    n = c.shape[0]
    axis = np.where(u > 0, 1.0 / np.where(u > 0, u, 1.0), 0.0)
    V = np.vstack([c + s * np.diag(axis) * rho * (1 - 1e-9) for s in (-1.0, 1.0)])
    d = rng.normal(size=(k, n))
    d /= (np.abs(d) @ u)[:, None]
    Q = np.vstack([V, c + d * rho * rng.random((k, 1)) ** (1.0 / n)])
    bounded = ~robot.wraps
    Q[:, bounded] = np.clip(Q[:, bounded], robot.lower[bounded], robot.upper[bounded])
    return Q


def test_ball_radii_claim_sampled(robot):
    """LocalRadii.ball_radii: dist(p(q), axis_j(q)) <= Rl[g, j] at the vertices of the ball
    {sum_j u_j |q_j - c_j| < rho} and inside it, with u = max_g Rl; and the pair ratios are at
    most 1 (what the covering's FREE ball rule reads)."""
    L = _local(robot)
    rng = np.random.default_rng(21)
    C = rng.uniform(robot.lower, robot.upper, (10, robot.n))
    rho = rng.uniform(0.01, 0.4, 10)
    Rl, u = L.ball_radii(L.axis_distances(C), rho)
    assert np.all(Rl <= joint_radii(robot)[None] + 1e-15)
    local_pts = [_body_probes(g.geometry) for g in robot.geom_model.geometryObjects]
    moves = joint_radii(robot) > 0
    for i in range(len(C)):
        for q in _ball_samples(C[i], u[i], rho[i], rng, 10, robot):
            d = _axis_distances_brute(robot, q, _world(robot, q, local_pts)).max(axis=2) * moves
            assert np.all(d <= Rl[i] + 1e-9), (i, np.max(d - Rl[i]))
    if L._rule.n_pairs:  # every ratio is at most 1: margins just above rho always pass
        Dm = np.repeat((rho * (1 + 1e-9))[:, None], L._rule.n_pairs, axis=1)
        ok, u2 = L.ball_free(Dm, L.axis_distances(C), rho[:, None])
        assert ok.all() and np.allclose(u2[:, 0], u)
        assert not L.ball_free(Dm * 0.0, L.axis_distances(C), rho[:, None])[0].any()
