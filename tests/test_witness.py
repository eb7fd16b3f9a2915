"""Witness depths: closed-form point distances, never above the true penetration depth, and the
OCCUPIED cells they certify collide everywhere (Panda slice with coal, planar arms vs the exact
planar backend)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import coal
import pinocchio as pin

from cspace_ompl.bounds import OCCUPIED, DisplacementBound
from cspace_ompl.distance import ExactDistance
from cspace_ompl.distance.base import build_pairs
from cspace_ompl.distance.shapes import coal_shape, obstacle_placement
from cspace_ompl.distance.witness import (WitnessDepth, signed_distance_local, witness_depths,
                                          witness_depths_batch)
from cspace_ompl.maps.cells import Certifier
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import Obstacle, Scene, quat_from_rpy
from scene_helpers import planar_box, seed_scene

ROBOTS = "configs/robots"
SPHERE, CAPSULE, CYLINDER, BOX = 0, 1, 2, 3


# ----------------------------------------------------------------------------- helpers
def panda_scene() -> Scene:
    """A table, a box, a cylinder and a sphere (plus a tilted capsule) around the Panda."""
    return Scene((
        Obstacle("table", "box", (1.2, 1.4, 0.06), (0.55, 0.0, 0.25)),
        Obstacle("crate", "box", (0.3, 0.25, 0.4), (0.35, -0.35, 0.55), quat_from_rpy(0.0, 0.0, 0.5)),
        Obstacle("post", "cylinder", (0.08, 0.9), (0.4, 0.35, 0.6)),
        Obstacle("ball", "sphere", (0.15,), (-0.3, 0.3, 0.7)),
        Obstacle("bar", "capsule", (0.05, 0.6), (0.0, -0.45, 0.8), quat_from_rpy(0.8, 0.0, 0.0)),
    ))


def _inside_local(code: int, par: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Containment predicate (..., 3) -> bool written from the definitions, not the sd formulas."""
    if code == SPHERE:
        return np.einsum("...i,...i->...", p, p) <= par[0] ** 2
    if code == CAPSULE:
        z = np.clip(p[..., 2], -par[1], par[1])
        return p[..., 0] ** 2 + p[..., 1] ** 2 + (p[..., 2] - z) ** 2 <= par[0] ** 2
    if code == CYLINDER:
        return (p[..., 0] ** 2 + p[..., 1] ** 2 <= par[0] ** 2) & (np.abs(p[..., 2]) <= par[1])
    return np.all(np.abs(p) <= par, axis=-1)


def _exit_distance(code: int, par: np.ndarray, p: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Distance from an inside point p along each unit direction to the boundary (bisection)."""
    lo = np.zeros(len(dirs))
    hi = np.full(len(dirs), 4.0 * float(np.max(par)) + 1.0)
    for _ in range(60):
        mid = (lo + hi) / 2
        ins = _inside_local(code, par, p[None, :] + mid[:, None] * dirs)
        lo, hi = np.where(ins, mid, lo), np.where(ins, hi, mid)
    return lo


def _coal_local_shape(code: int, par: np.ndarray):
    if code == SPHERE:
        return coal.Sphere(par[0])
    if code == CAPSULE:
        return coal.Capsule(par[0], 2 * par[1])
    if code == CYLINDER:
        return coal.Cylinder(par[0], 2 * par[1])
    return coal.Box(*(2 * par))


def _coal_distance(s1, M1, s2, M2, tol: float = 1e-8) -> float:
    req = coal.DistanceRequest()
    req.gjk_tolerance = tol
    req.epa_tolerance = tol
    req.enable_signed_distance = True
    res = coal.DistanceResult()
    coal.distance(s1, coal.Transform3s(M1.rotation, M1.translation),
                  s2, coal.Transform3s(M2.rotation, M2.translation), req, res)
    return float(res.min_distance)


def _coal_collide(s1, M1, s2, M2) -> bool:
    req = coal.CollisionRequest()
    res = coal.CollisionResult()
    return coal.collide(s1, coal.Transform3s(M1.rotation, M1.translation),
                        s2, coal.Transform3s(M2.rotation, M2.translation), req, res) > 0


def _point_probe() -> coal.Sphere:
    return coal.Sphere(1e-9)


def _body_shape_and_placement(robot, scene, placements, pair, which: str):
    """(coal shape, world SE3) of body A (robot geometry) or B (obstacle / other geometry)."""
    geoms = robot.geom_model.geometryObjects
    if which == "a":
        return geoms[pair.a].geometry, placements[pair.a]
    if pair.self_pair:
        return geoms[pair.b].geometry, placements[pair.b]
    o = scene.obstacles[pair.b]
    return coal_shape(o), obstacle_placement(o)


def _independent_sd(shape, M, x: np.ndarray) -> float:
    """Signed distance of a world point to a coal primitive, by an independent scalar route:
    outside, the distance to the clamped nearest point; inside, the smallest distance to a
    boundary feature, each written out per shape."""
    p = np.asarray(M.rotation).T @ (x - np.asarray(M.translation))
    kind = type(shape).__name__
    if kind == "Sphere":
        return math.sqrt(float(p @ p)) - shape.radius
    if kind == "Capsule":
        h = shape.halfLength
        foot = np.array([0.0, 0.0, min(max(p[2], -h), h)])
        return float(np.linalg.norm(p - foot)) - shape.radius
    if kind == "Cylinder":
        r, h = shape.radius, shape.halfLength
        rad = math.hypot(p[0], p[1])
        if rad <= r and abs(p[2]) <= h:
            return -min(r - rad, h - abs(p[2]))
        scale = min(1.0, r / rad) if rad > 0 else 1.0
        near = np.array([p[0] * scale, p[1] * scale, min(max(p[2], -h), h)])
        return float(np.linalg.norm(p - near))
    half = np.asarray(shape.halfSide)
    if np.all(np.abs(p) <= half):
        return -float(min(half[i] - abs(p[i]) for i in range(3)))
    return float(np.linalg.norm(p - np.clip(p, -half, half)))


# ----------------------------------------------------------------------------- point distances
PRIMS = [(SPHERE, np.array([0.3, 0.0, 0.0])), (CAPSULE, np.array([0.2, 0.35, 0.0])),
         (CYLINDER, np.array([0.25, 0.4, 0.0])), (CYLINDER, np.array([0.4, 0.1, 0.0])),
         (BOX, np.array([0.5, 0.2, 0.3]))]


@pytest.mark.parametrize("code,par", PRIMS)
def test_inner_depth_never_exceeds_exit_distance(code, par):
    """Inside: -sd(p) is at most the exit distance in every direction (the open ball of radius -sd
    is in the solid) and equals it in the nearest boundary feature's direction."""
    rng = np.random.default_rng(7 + code)
    dirs = rng.normal(size=(300, 3))
    dirs = np.vstack([dirs / np.linalg.norm(dirs, axis=1, keepdims=True), np.eye(3), -np.eye(3)])
    pts = rng.uniform(-1, 1, size=(400, 3)) * np.array([max(par[0], par[2]), max(par[0], par[1]),
                                                         max(par[1], par[2], par[0])]) * 1.1
    pts = pts[_inside_local(code, par, pts)][:40]
    assert len(pts) >= 10
    sd = signed_distance_local(np.full(len(pts), code), np.tile(par, (len(pts), 1)), pts)
    for p, s in zip(pts, sd):
        radial = np.array([p[0], p[1], 0.0]) if code == CYLINDER else p.copy()
        if code == CAPSULE:
            radial[2] -= np.clip(p[2], -par[1], par[1])
        extra = radial / np.linalg.norm(radial) if np.linalg.norm(radial) > 1e-12 else np.eye(3)[0]
        exits = _exit_distance(code, par, p, np.vstack([dirs, extra]))
        assert s <= 0.0
        assert -s <= exits.min() + 1e-12
        assert -s >= exits.min() - 1e-9


@settings(max_examples=60, deadline=None, derandomize=True)
@given(k=st.integers(0, len(PRIMS) - 1),
       p=st.tuples(*[st.floats(-1.5, 1.5, allow_nan=False)] * 3))
def test_outer_distance_matches_coal(k, p):
    """Outside: sd(p) is the Euclidean distance (coal's GJK distance of a tiny probe sphere)."""
    code, par = PRIMS[k]
    p = np.array(p)
    sd = float(signed_distance_local(np.array([code]), par[None, :], p[None, :])[0])
    if sd < 1e-3:
        return
    d = _coal_distance(_point_probe(), pin.SE3(np.eye(3), p),
                       _coal_local_shape(code, par), pin.SE3.Identity())
    assert abs(sd - d) < 1e-6


# ----------------------------------------------------------------------------- Panda, exact checks
@pytest.fixture(scope="module")
def panda():
    robot = load_robot("panda_collision")
    scene = panda_scene()
    return robot, scene, ExactDistance(robot, scene, "coal")


def test_panda_witness_below_true_depth_and_point_checks(panda):
    """Every witness depth e > 0 at random configurations: coal's signed distance (GJK/EPA at 1e-8)
    is <= -e + 1e-6, the witness point's depths re-derived independently add up to e, and where
    the point is claimed inside a body, coal's collision test agrees."""
    robot, scene, dist = panda
    for req in dist.backend.geom_data.distanceRequests:
        req.gjk_tolerance = req.epa_tolerance = 1e-8
    rng = np.random.default_rng(3)
    Q = rng.uniform(robot.lower, robot.upper, size=(60, robot.n))
    D = dist.pair_distances_batch(Q)
    wd = WitnessDepth(robot, scene, dist.pairs)
    assert wd.supported.all()
    W = wd.depths_batch(Q, D <= 1e-6)
    pos = W > 0
    assert pos.sum() > 100 and any(dist.pairs[k].self_pair for k in np.nonzero(pos)[1])
    assert np.all(D[pos] <= -W[pos] + 1e-6)
    kinds = set()
    for i in range(len(Q)):
        ks = np.flatnonzero(pos[i])
        if ks.size == 0:
            continue
        placements = robot.geometry_placements(Q[i])
        for k, w in zip(ks[:6], wd.witnesses(Q[i], ks[:6])):
            pair = dist.pairs[k]
            sa, Ma = _body_shape_and_placement(robot, scene, placements, pair, "a")
            sb, Mb = _body_shape_and_placement(robot, scene, placements, pair, "b")
            kinds.add((type(sa).__name__, type(sb).__name__))
            da, db = -_independent_sd(sa, Ma, w.point), -_independent_sd(sb, Mb, w.point)
            assert abs(da - w.depth_a) < 1e-9 and abs(db - w.depth_b) < 1e-9
            assert w.depth == pytest.approx(da + db, abs=1e-9) and w.depth == W[i, k]
            probe = pin.SE3(np.eye(3), w.point)
            for d, s, M in ((da, sa, Ma), (db, sb, Mb)):
                if d > 1e-6:
                    assert _coal_collide(_point_probe(), probe, s, M)
                if d < -1e-6:
                    assert not _coal_collide(_point_probe(), probe, s, M)
    assert {("Capsule", "Box"), ("Capsule", "Cylinder"), ("Capsule", "Capsule")} <= kinds


def test_panda_round_pairs_are_exact(panda):
    """Sphere/capsule pairs: the witness is r_A + r_B - dist(axes) (item 4), coal's analytic depth."""
    robot, scene, dist = panda
    rng = np.random.default_rng(11)
    Q = rng.uniform(robot.lower, robot.upper, size=(30, robot.n))
    D = dist.pair_distances_batch(Q)
    W = witness_depths_batch(robot, scene, Q, D <= 0.0)
    geoms = robot.geom_model.geometryObjects
    rnd = np.array([type(geoms[p.a].geometry).__name__ in ("Sphere", "Capsule") and
                    (p.self_pair and type(geoms[p.b].geometry).__name__ in ("Sphere", "Capsule")
                     or not p.self_pair and scene.obstacles[p.b].kind in ("sphere", "capsule"))
                    for p in dist.pairs])
    sel = (D < -1e-4) & rnd[None, :]
    assert sel.sum() > 20
    # Equality unless the axes cross (then the capsule depth exceeds r_A + r_B).
    cap = WitnessDepth(robot, scene, dist.pairs).cap
    crossing = np.broadcast_to(cap[None, :], W.shape)[sel] - W[sel] < 1e-9
    np.testing.assert_allclose(W[sel][~crossing], -D[sel][~crossing], atol=1e-7)


def test_single_and_batched_api_agree(panda):
    robot, scene, dist = panda
    rng = np.random.default_rng(5)
    q = rng.uniform(robot.lower, robot.upper)
    D = dist.pair_distances(q)
    ks = np.flatnonzero(D <= 0)
    assert ks.size
    single = witness_depths(robot, scene, q, ks)
    batch = witness_depths_batch(robot, scene, q[None, :])[0]
    np.testing.assert_array_equal(single, batch[ks])
    free_k = np.flatnonzero(D > 1e-3)
    assert np.all(witness_depths(robot, scene, q, free_k) == 0.0)


def test_non_unit_quaternion_is_normalised_so_the_witness_stays_sound():
    robot = load_robot(f"{ROBOTS}/planar_2r.yaml")
    scene = Scene((Obstacle("b", "box", (0.4, 0.2, 1.0), (0.6, 0.0, 0.0), (0.0, 0.0, 0.2588, 0.9659)),))
    assert abs(np.linalg.norm(scene.obstacles[0].quat) - 1.0) < 1e-15
    wd = WitnessDepth(robot, scene)
    assert wd.supported.all()


def test_mesh_pairs_have_no_witness(tmp_path):
    robot = load_robot(f"{ROBOTS}/planar_2r.yaml")
    scene = Scene((planar_box("b", 0.4, 0.8, -0.1, 0.1),
                   Obstacle("m", "mesh", (1.0, 1.0, 1.0), (0.5, 0.0, 0.0),
                            mesh_file=str(tmp_path / "x.stl"))))
    wd = WitnessDepth(robot, scene)
    assert [p.name.split(" / ")[1] for p in wd.pairs] == ["b", "m", "b", "m"]
    assert wd.supported.tolist() == [True, False, True, False]
    W = wd.depths_batch(np.array([[0.0, 0.0]]))
    assert W[0, 0] > 0.09 and W[0, 1] == 0.0 and W[0, 3] == 0.0


# ----------------------------------------------------------------------------- planar, exact depths
@pytest.mark.parametrize("name,scene_fn,self_collision", [
    ("planar_2r", seed_scene, False),
    ("planar_3r", lambda: Scene((planar_box("r", 0.9, 1.2, 0.3, 0.7),
                                 planar_box("t", -0.3, 0.1, 0.9, 1.3))), True),
])
def test_planar_witness_below_exact_depth(name, scene_fn, self_collision):
    """The planar backend's exact depths bound every witness: sd <= -e + 1e-9."""
    robot = load_robot(f"{ROBOTS}/{name}.yaml", self_collision=self_collision)
    scene = scene_fn()
    exact = ExactDistance(robot, scene, "planar")
    rng = np.random.default_rng(2)
    Q = rng.uniform(-math.pi, math.pi, size=(3000, robot.n))
    D = exact.pair_distances_batch(Q)
    W = witness_depths_batch(robot, scene, Q, D <= 0.0)
    assert (W > 0).sum() > 200
    assert np.all(D[W > 0] <= -W[W > 0] + 1e-9)
    if self_collision:
        sp = np.array([p.self_pair for p in exact.pairs])
        assert (W[:, sp] > 0).any()


# ----------------------------------------------------------------------------- certified cells
def _cell_probes(lo: np.ndarray, hi: np.ndarray, rng: np.random.Generator, k: int) -> np.ndarray:
    n = lo.size
    c = (lo + hi) / 2
    corners = [np.where(np.array(bits, bool), hi, lo) for bits in itertools.product((0, 1), repeat=n)]
    faces = []
    for j in range(n):
        for v in (lo[j], hi[j]):
            f = c.copy()
            f[j] = v
            faces.append(f)
    return np.vstack([c[None, :], np.array(corners), np.array(faces), rng.uniform(lo, hi, size=(k, n))])


def _grid(robot, res: int) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = robot.lower, robot.upper
    h = (hi - lo) / res
    axes = [lo[j] + (np.arange(res) + 0.5) * h[j] for j in range(robot.n)]
    C = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, robot.n)
    return C, h / 2


def test_panda_slice_witness_cells_collide():
    """Panda (joints 1, 2 planned, the rest fixed) and a big box, coal backend: cells certified
    OCCUPIED through witnesses collide at the centre, corners, face centres and random points."""
    robot = load_robot("panda_collision", joints=["panda_joint1", "panda_joint2"])
    scene = Scene((Obstacle("block", "box", (0.5, 1.6, 0.8), (0.75, 0.0, 0.45)),))
    dist = ExactDistance(robot, scene, "coal")
    assert not dist.backend.depth_exact.any()
    cert = Certifier(dist, DisplacementBound.build(robot, dist.pairs, "link"))
    C, half = _grid(robot, 24)
    batch = cert.certify_boxes(C, half)
    occ = np.flatnonzero(batch.labels == OCCUPIED)
    assert occ.size >= 20
    none = Certifier(dist, DisplacementBound.build(robot, dist.pairs, "link"), witnesses=False)
    assert not np.any(none.certify_boxes(C, half).labels == OCCUPIED)
    rng = np.random.default_rng(0)
    probes = np.vstack([_cell_probes(C[i] - half, C[i] + half, rng, 4) for i in occ])
    assert np.all(dist.in_collision_batch(probes))


def test_planar_2r_coal_witness_cells_agree_with_planar():
    """2R seed scene, coal backend: witness OCCUPIED cells collide everywhere sampled (planar
    backend), and are a subset of the planar backend's exact-depth OCCUPIED cells."""
    robot = load_robot(f"{ROBOTS}/planar_2r.yaml")
    scene = seed_scene()
    coal_d, planar_d = ExactDistance(robot, scene, "coal"), ExactDistance(robot, scene, "planar")
    bound = DisplacementBound.build(robot, coal_d.pairs, "link")
    C, half = _grid(robot, 32)
    lab_w = Certifier(coal_d, bound).certify_boxes(C, half).labels
    lab_p = Certifier(planar_d, bound).certify_boxes(C, half).labels
    occ = lab_w == OCCUPIED
    assert occ.sum() > 50
    assert np.all(lab_p[occ] == OCCUPIED)
    rng = np.random.default_rng(1)
    probes = np.vstack([_cell_probes(C[i] - half, C[i] + half, rng, 8) for i in np.flatnonzero(occ)])
    assert np.all(planar_d.in_collision_batch(probes))


def test_planar_backend_certifier_skips_witnesses():
    robot = load_robot(f"{ROBOTS}/planar_2r.yaml")
    cert = Certifier(ExactDistance(robot, seed_scene(), "planar"),
                     DisplacementBound.build(robot, build_pairs(robot, seed_scene()), "link"))
    assert cert.witness is None


# ----------------------------------------------------------------------------- the lemma itself
@settings(max_examples=80, deadline=None, derandomize=True)
@given(ka=st.integers(0, len(PRIMS) - 1), kb=st.integers(0, len(PRIMS) - 1),
       seed=st.integers(0, 2 ** 31 - 1))
def test_moved_bodies_still_intersect(ka, kb, seed):
    """Item 2 directly: w(x) = -(sd_A(x) + sd_B(x)) > rho_A + rho_B for random x and poses; every
    rigid motion moving A's points by <= rho_A and B's by <= rho_B leaves them intersecting."""
    rng = np.random.default_rng(seed)
    (ca, pa), (cb, pb) = PRIMS[ka], PRIMS[kb]
    Ma, Mb = pin.SE3.Random(), pin.SE3.Random()
    Ma.translation, Mb.translation = rng.uniform(-0.2, 0.2, 3), rng.uniform(-0.2, 0.2, 3)
    x = rng.uniform(-0.3, 0.3, 3)

    def sd(code, par, M):
        p = np.asarray(M.rotation).T @ (x - np.asarray(M.translation))
        return float(signed_distance_local(np.array([code]), par[None, :], p[None, :])[0])

    w = -(sd(ca, pa, Ma) + sd(cb, pb, Mb))
    if w <= 1e-3:
        return
    sa, sb = _coal_local_shape(ca, pa), _coal_local_shape(cb, pb)
    ra = float(np.max(np.abs(pa))) + np.linalg.norm(pa)  # >= bounding radius about the frame origin
    rb = float(np.max(np.abs(pb))) + np.linalg.norm(pb)
    for _ in range(10):
        budget = w * rng.uniform(0.5, 0.999)
        split = rng.uniform()
        moved = []
        for M, r, rho in ((Ma, ra, budget * split), (Mb, rb, budget * (1 - split))):
            # Rotation about the frame origin by angle th moves points within r by <= th r;
            # the translation takes the rest of the budget.
            th = rng.uniform(0, 0.5) * rho / r
            axis = rng.normal(size=3)
            dt = rng.normal(size=3)
            dt *= (rho - th * r) * rng.uniform(0.9, 1.0) / np.linalg.norm(dt)
            Rm = pin.exp3(axis / np.linalg.norm(axis) * th)
            moved.append(pin.SE3(np.asarray(M.rotation) @ Rm,
                                 np.asarray(M.translation) + dt))
        assert _coal_collide(sa, moved[0], sb, moved[1])


def test_inradius_and_core_are_the_deepest_points():
    """The skip cap s*_K = max_x -sd_K(x) (item 3) and the core searched along (item 4), for each
    solid: the core's ends are at depth exactly s*_K, no point is deeper, and the core is the
    whole segment of deepest points (just beyond its ends along it, a point is shallower).
    Unsupported shapes have no depth: cap 0."""
    from cspace_ompl.distance import witness as W

    rng = np.random.default_rng(12)
    solids = [(W._SPHERE, np.array([0.3, 0.0, 0.0])), (W._CAPSULE, np.array([0.2, 0.5, 0.0])),
              (W._CYLINDER, np.array([0.2, 0.5, 0.0])), (W._CYLINDER, np.array([0.4, 0.1, 0.0])),
              (W._BOX, np.array([0.1, 0.4, 0.25])), (W._BOX, np.array([0.3, 0.2, 0.6]))]
    for code, par in solids:
        s = W._inradius(code, par)
        lo, hi = W._core_local(code, par)

        def depth(P, code=code, par=par):
            P = np.atleast_2d(P)
            return -signed_distance_local(np.full(len(P), code), np.tile(par, (len(P), 1)), P)

        np.testing.assert_allclose(depth(np.stack([lo, hi])), [s, s], rtol=0, atol=1e-15)
        P = rng.uniform(-0.8, 0.8, (4000, 3))
        assert depth(P).max() <= s + 1e-15
        # A segment through 0 along the longest extent (one point: sphere, short cylinder).
        if code == W._SPHERE:
            length = 0.0
        elif code == W._CAPSULE:
            length = 2 * par[1]
        elif code == W._CYLINDER:
            length = 2 * max(par[1] - par[0], 0.0)
        else:
            length = 2 * (par.max() - par.min())
        assert np.linalg.norm(hi - lo) == pytest.approx(length) and np.allclose(lo, -hi)
        if np.any(hi != lo):
            u = (hi - lo) / np.linalg.norm(hi - lo)
            assert depth(np.stack([hi + 1e-3 * u, lo - 1e-3 * u])).max() < s - 1e-4
    assert W._inradius(W._NONE, np.zeros(3)) == 0.0
    sd = signed_distance_local(np.array([W._NONE, W._SPHERE]), np.array([[0.0] * 3, [0.3, 0, 0]]),
                               np.zeros((2, 3)))
    assert sd.dtype == np.float64 and sd.tolist() == [math.inf, -0.3]  # no depth in a mesh
