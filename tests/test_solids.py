"""Meshes are solids: robot meshes certified as their hulls, closed obstacle meshes with an inside
test (cspace_ompl/distance/solids.py, Robot.solid_geometry).

The oracles are independent of the code under test: a ray-parity point-in-mesh test and
point-triangle distances written here in numpy (the library uses winding numbers, coal and fcl),
and closed forms for boxes and spheres.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from cspace_ompl.distance import ExactDistance
from cspace_ompl.distance.solids import INSIDE, inside_solid, winding_numbers
from cspace_ompl.maps.cells import Label, make_certifier
from cspace_ompl.maps.covering import SampleCovering
from cspace_ompl.maps.tree import CellTree
from cspace_ompl.problem import load_problem
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import MESH, SPHERE, Obstacle, Scene
from cspace_ompl.segment import certify_segment
from cspace_ompl.bounds import DisplacementBound

BACKENDS_3D = ("coal", "fcl")


# ====================================================================== independent oracles
def mesh_arrays(shape) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (v, 3) and triangles (t, 3) of a coal BVH mesh."""
    V = np.asarray(shape.vertices(), dtype=np.float64)
    F = np.array([[shape.tri_indices(i)[k] for k in range(3)] for i in range(shape.num_tris)])
    return V, F


def ray_parity_inside(P: np.ndarray, V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Points inside a closed mesh by the parity of ray crossings (Moeller-Trumbore), the majority
    of three skew directions: independent of the winding numbers of cspace_ompl.distance.solids."""
    T = V[F]
    e1, e2 = T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]
    votes = np.zeros(P.shape[0], dtype=int)
    for d in (np.array([0.5377, 0.8622, 0.0318]), np.array([-0.3121, 0.1471, 0.9386]),
              np.array([0.7071, -0.6020, 0.3710])):
        d = d / np.linalg.norm(d)
        h = np.cross(d, e2)
        a = np.einsum("fi,fi->f", e1, h)
        ok = np.abs(a) > 1e-14
        f = np.where(ok, 1.0 / np.where(ok, a, 1.0), 0.0)
        s = P[:, None, :] - T[None, :, 0]
        u = f * np.einsum("kfi,fi->kf", s, h)
        q = np.cross(s, e1[None])
        v = f * np.einsum("i,kfi->kf", d, q)
        t = f * np.einsum("fi,kfi->kf", e2, q)
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        votes += hit.sum(axis=1) % 2
    return votes >= 2


def point_mesh_distance(P: np.ndarray, V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Exact distance of points (k, 3) to the triangles of a mesh (independent of coal): the
    nearest point of a triangle is the projection onto its plane when that falls inside it,
    else the nearest point of one of its edges."""
    T = V[F]
    a, b, c = T[:, 0], T[:, 1], T[:, 2]
    n = np.cross(b - a, c - a)
    nn = np.einsum("fi,fi->f", n, n)
    X = P[:, None, :]
    h = np.einsum("kfi,fi->kf", X - a, n) / np.where(nn > 0, nn, 1.0)
    foot = X - h[..., None] * n
    inside = np.ones(h.shape, dtype=bool)
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("kfi,fi->kf", np.cross(v - u, foot - u), n) >= 0
    plane = np.where(inside & (nn > 0), np.abs(h) * np.sqrt(nn), np.inf)
    best = plane
    for u, v in ((a, b), (b, c), (c, a)):
        e = v - u
        ee = np.einsum("fi,fi->f", e, e)
        t = np.clip(np.einsum("kfi,fi->kf", X - u, e) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(X - (u + t[..., None] * e), axis=2))
    return best.min(axis=1)


def box_mesh(half=(0.5, 0.5, 0.5)) -> tuple[tuple, tuple]:
    """A closed, outward-oriented box mesh (12 triangles) about the origin."""
    hx, hy, hz = half
    V = [(sx * hx, sy * hy, sz * hz) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    F = [(0, 2, 3), (0, 3, 1), (4, 5, 7), (4, 7, 6), (0, 1, 5), (0, 5, 4), (2, 6, 7), (2, 7, 3),
         (0, 4, 6), (0, 6, 2), (1, 3, 7), (1, 7, 5)]
    return tuple(V), tuple(F)


# ====================================================================== winding numbers
def test_winding_numbers_of_a_closed_box_and_of_a_cavity():
    V, F = box_mesh((1.0, 1.0, 1.0))
    T = np.asarray(V)[np.asarray(F)]
    P = np.array([[0.0, 0.0, 0.0], [0.9, -0.9, 0.5], [1.1, 0.0, 0.0], [0.0, 0.0, -3.0]])
    np.testing.assert_allclose(np.abs(winding_numbers(P, T)), [1, 1, 0, 0], atol=1e-12)
    # A cavity: the inner box's triangles reversed (pointing into the cavity).
    Vi, Fi = box_mesh((0.5, 0.5, 0.5))
    Ti = np.asarray(Vi)[np.asarray(Fi)][:, ::-1]
    both = np.concatenate([T, Ti])
    assert inside_solid(np.array([[0.75, 0.0, 0.0]]), both)[0]
    assert not inside_solid(np.array([[0.1, 0.0, 0.0]]), both)[0]  # in the cavity
    np.testing.assert_array_equal(inside_solid(P, T), ray_parity_inside(P, np.asarray(V),
                                                                        np.asarray(F)))


# ====================================================================== robot meshes as hulls
@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_hulls_contain_every_mesh_vertex_and_keep_primitives(name):
    robot = load_robot(name)
    solid = robot.solid_geometry()
    assert robot.solid_geometry() is solid  # cached
    for g, h in zip(robot.geom_model.geometryObjects, solid.geometryObjects):
        if "BVH" not in type(g.geometry).__name__:
            assert type(h.geometry).__name__ == type(g.geometry).__name__
            continue
        assert type(h.geometry).__name__ == "Convex"
        V, _ = mesh_arrays(g.geometry)
        # Every vertex lies in the hull: a point set's hull is the intersection of the
        # half-spaces of its facets (scipy's own hull, independent of coal's).
        from scipy.spatial import ConvexHull

        P = np.asarray(h.geometry.points())
        eq = ConvexHull(P).equations
        assert np.max(V @ eq[:, :3].T + eq[:, 3]) <= 1e-9
        assert np.all(np.isin(np.round(P, 12), np.round(V, 12)).all(axis=1))


@pytest.fixture(scope="module")
def ur5_case():
    """The issue's case: the UR5 at its start configuration and a 1 cm sphere at the centre of
    the forearm mesh's bounding box (physically inside the forearm)."""
    p = load_problem("configs/problems/ur5_shelf.yaml")
    robot, q = p.robot, np.asarray(p.start, dtype=np.float64)
    k = robot.geometry_names.index("forearm_link_0")
    V, F = mesh_arrays(robot.geom_model.geometryObjects[k].geometry)
    c_local = 0.5 * (V.min(axis=0) + V.max(axis=0))
    assert ray_parity_inside(c_local[None], V, F)[0]  # the oracle: inside the forearm's solid
    M = robot.geometry_placements(q)[k]
    c = np.asarray(M.rotation) @ c_local + np.asarray(M.translation)
    return robot, Scene((Obstacle("ball", SPHERE, (0.01,), tuple(c)),)), q


@pytest.mark.parametrize("backend", BACKENDS_3D)
def test_sphere_inside_the_ur5_forearm_is_never_free(ur5_case, backend):
    """The reproduction of the issue: coal said +0.0256 m and the covering labelled it FREE."""
    robot, scene, q = ur5_case
    dist = ExactDistance(robot, scene, backend)
    assert dist.in_collision(q)
    assert dist.distance(q) <= 0.0
    cert = make_certifier(robot, scene, "link", backend, dist)
    assert SampleCovering.lazy(cert).query_or_add(q) != Label.FREE
    assert CellTree.lazy(cert, r_min=0.05).query_or_add(q) != Label.FREE
    bound = DisplacementBound.build(robot, dist.pairs, "link")
    qb = q + 0.01
    assert not certify_segment(dist, bound, q, qb).certified


def test_coal_and_fcl_agree_on_the_forearm_case(ur5_case):
    robot, scene, q = ur5_case
    d = {b: ExactDistance(robot, scene, b).pair_distances(q) for b in BACKENDS_3D}
    assert np.array_equal(d["coal"] <= 0, d["fcl"] <= 0)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow],
          phases=[Phase.explicit, Phase.reuse, Phase.generate])
@given(link=st.sampled_from(["upper_arm_link_0", "forearm_link_0", "wrist_1_link_0"]),
       seed=st.integers(0, 10_000), radius=st.floats(0.001, 0.01),
       backend=st.sampled_from(BACKENDS_3D))
def test_hypothesis_small_obstacles_inside_links_are_never_certified_free(link, seed, radius,
                                                                          backend):
    """A small sphere at a random interior point of a link's mesh solid (ray-parity oracle), at a
    random configuration: the configuration is in collision for both backends and no FREE ball
    of a lazy covering grown around it holds a configuration where the oracle finds the sphere
    inside the link or touching its surface."""
    robot = load_robot("ur5_limited", self_collision=False)
    rng = np.random.default_rng(seed)
    k = robot.geometry_names.index(link)
    V, F = mesh_arrays(robot.geom_model.geometryObjects[k].geometry)
    lo, hi = V.min(axis=0), V.max(axis=0)
    cand = lo + rng.random((200, 3)) * (hi - lo)
    inside = cand[ray_parity_inside(cand, V, F)]
    assert inside.size
    p_local = inside[0]
    q = rng.uniform(robot.lower, robot.upper)
    M = robot.geometry_placements(q)[k]
    c = np.asarray(M.rotation) @ p_local + np.asarray(M.translation)
    scene = Scene((Obstacle("speck", SPHERE, (radius,), tuple(c)),))
    dist = ExactDistance(robot, scene, backend)
    assert dist.in_collision(q)
    cert = make_certifier(robot, scene, "link", backend, dist)
    cov = SampleCovering.lazy(cert)
    assert cov.query_or_add(q) != Label.FREE
    near = q + rng.uniform(-0.3, 0.3, (40, robot.n))
    near = np.clip(near, robot.lower, robot.upper)
    for x in near:
        cov.query_or_add(x)
    C, R, L, _ = cov.balls()
    W = cov.ball_weights()
    for i in np.flatnonzero(L == Label.FREE)[:10]:
        # Points of the ball: its centre and points along every axis out to 0.99 of its extent.
        pts = [C[i]]
        for j in range(robot.n):
            for s in (-1, 1):
                e = np.zeros(robot.n)
                e[j] = s * 0.99 * R[i] / W[i][j]
                pts.append(np.clip(C[i] + e, robot.lower, robot.upper))
        pts += list(np.clip(C[i] + rng.uniform(-1, 1, (8, robot.n)) * (R[i] / W[i]) / robot.n,
                            robot.lower, robot.upper))
        for x in pts:
            Mx = robot.geometry_placements(x)[k]
            local = np.asarray(Mx.rotation).T @ (c - np.asarray(Mx.translation))
            assert not ray_parity_inside(local[None], V, F)[0]
            assert point_mesh_distance(local[None], V, F)[0] > radius - 1e-9


# ====================================================================== closed obstacle meshes
def disk_robot(tmp_path, lo=0.0, hi=10.0):
    path = tmp_path / "disk.yaml"
    path.write_text(f"type: disk\nradius: 0.2\nbounds: [[{lo!r}, {hi!r}], [{lo!r}, {hi!r}]]\n")
    return load_robot(path)


def mesh_obstacle(name, half, position, quat=(0.0, 0.0, 0.0, 1.0), drop: int | None = None):
    V, F = box_mesh(half)
    from cspace_ompl.meshes import is_closed

    if drop is not None:
        F = F[:drop] + F[drop + 1:]
    closed = is_closed(np.asarray(V), np.asarray(F))
    return Obstacle(name, MESH, (1.0, 1.0, 1.0), position, quat, vertices=V, triangles=F,
                    closed=closed)


def sphere_box_distance(c: np.ndarray, r: float, half, position, R: np.ndarray) -> float:
    """Closed form: signed distance of a sphere to a solid box (independent oracle)."""
    p = R.T @ (c - np.asarray(position))
    d = np.abs(p) - np.asarray(half)
    outside = float(np.linalg.norm(np.maximum(d, 0.0)))
    return outside + min(float(d.max()), 0.0) - r


@pytest.mark.parametrize("backend", BACKENDS_3D)
def test_disk_inside_a_closed_mesh_is_in_collision_and_an_open_one_is_a_shell(tmp_path, backend):
    robot = disk_robot(tmp_path)
    q = np.array([5.0, 5.0])
    closed = mesh_obstacle("crate", (1.0, 1.0, 1.0), (5.0, 5.0, 0.0))
    assert closed.closed
    d = ExactDistance(robot, Scene((closed,)), backend)
    assert d.pair_distances(q)[0] == INSIDE and d.in_collision(q)
    assert d.distance(q) == INSIDE
    cert = make_certifier(robot, Scene((closed,)), "link", backend, d)
    assert SampleCovering.lazy(cert).query_or_add(q) == Label.OCCUPIED  # an exact contact
    assert CellTree.lazy(cert, r_min=0.05).query_or_add(q) != Label.FREE
    # The same crate without its lid is a thin shell: the disk inside touches nothing.
    shell = mesh_obstacle("shell", (1.0, 1.0, 1.0), (5.0, 5.0, 0.0), drop=4)
    assert shell.closed is False
    ds = ExactDistance(robot, Scene((shell,)), backend)
    assert not ds.in_collision(q)
    # coal measures the shell; fcl's check bounds it by its vertices' hull, which holds the disk,
    # so fcl keeps "apart" without a certifiable distance (fcl_.py, the separating-axis check).
    assert ds.pair_distances(q)[0] > (0.5 if backend == "coal" else 0.0)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow],
          phases=[Phase.explicit, Phase.reuse, Phase.generate])
@given(x=st.floats(2.0, 8.0), y=st.floats(2.0, 8.0), hx=st.floats(0.3, 1.5),
       hy=st.floats(0.3, 1.5), yaw=st.floats(-math.pi, math.pi),
       backend=st.sampled_from(BACKENDS_3D))
def test_hypothesis_disks_inside_closed_meshes_are_never_certified_free(tmp_path_factory, x, y, hx,
                                                                        hy, yaw, backend):
    """A closed box mesh of random size and yaw; lazy maps queried on a grid of configurations,
    then every FREE ball and FREE leaf audited at its centre, corners and random points with the
    closed-form sphere-box distance of the solid box."""
    robot = disk_robot(tmp_path_factory.mktemp("disk"))
    quat = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    o = mesh_obstacle("crate", (hx, hy, 1.0), (x, y, 0.0), quat)
    R = np.array([[math.cos(yaw), -math.sin(yaw), 0.0], [math.sin(yaw), math.cos(yaw), 0.0],
                  [0.0, 0.0, 1.0]])
    scene = Scene((o,))
    dist = ExactDistance(robot, scene, backend)
    cert = make_certifier(robot, scene, "link", backend, dist)
    cov = SampleCovering.lazy(cert)
    tree = CellTree.lazy(cert, r_min=0.05)
    g = np.linspace(0.0, 10.0, 9)
    Q = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    Q = np.vstack([Q, [[x, y]]])
    for q in Q:
        lab_c, lab_t = cov.query_or_add(q), tree.query_or_add(q)
        if sphere_box_distance(np.array([*q, 0.0]), 0.2, (hx, hy, 1.0), (x, y, 0.0), R) <= 0:
            assert lab_c != Label.FREE and lab_t != Label.FREE
    rng = np.random.default_rng(0)
    C, Rad, L, _ = cov.balls()
    W = cov.ball_weights()
    for i in np.flatnonzero(L == Label.FREE):
        w = W[i]
        pts = C[i] + np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1]]) * 0.999 * Rad[i] / w
        pts = np.vstack([pts, C[i] + rng.uniform(-0.5, 0.5, (4, 2)) * Rad[i] / w])
        for p in np.clip(pts, 0.0, 10.0):
            assert sphere_box_distance(np.array([*p, 0.0]), 0.2, (hx, hy, 1.0), (x, y, 0.0), R) > 0
    lo, hi, lab = tree.leaves()
    for k in np.flatnonzero(lab == Label.FREE):
        corners = np.array([[a, b] for a in (lo[k, 0], hi[k, 0]) for b in (lo[k, 1], hi[k, 1])])
        for p in np.vstack([corners, 0.5 * (lo[k] + hi[k])]):
            assert sphere_box_distance(np.array([*p, 0.0]), 0.2, (hx, hy, 1.0), (x, y, 0.0), R) > 0


@pytest.mark.parametrize("backend", BACKENDS_3D)
def test_ur5_wrist_inside_a_closed_mesh_is_in_collision(backend):
    """A link (its hull, a convex body) wholly inside a closed obstacle mesh."""
    p = load_problem("configs/problems/ur5_shelf.yaml")
    robot, q = p.robot, np.asarray(p.start, dtype=np.float64)
    k = robot.geometry_names.index("wrist_2_link_0")
    M = robot.geometry_placements(q)[k]
    o = mesh_obstacle("cage", (0.3, 0.3, 0.3), tuple(np.asarray(M.translation)))
    dist = ExactDistance(robot, Scene((o,)), backend)
    D = dist.pair_distances(q)
    col = [i for i, pr in enumerate(dist.pairs) if pr.a == k][0]
    assert D[col] == INSIDE
    assert dist.in_collision(q) and dist.distance(q) <= INSIDE
