"""Tests of the exact planar backend (cspace_ompl/distance/planar.py).

Every formula is checked against something independent: dense sampling for separation distances,
a dense search over directions of the support-function gap for penetration depths, a parametric
(Liang-Barsky) clipping test for the sign, coal on the lifted 3-D scene, and hand-computed cases
(including the seed lesson's axis-parallel bug, errata item 2).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cspace_ompl.distance.planar import (
    PlanarBackend,
    capsule_box_signed_distance,
    capsule_capsule_signed_distance,
    capsule_disk_signed_distance,
    scalar_segment_box_sd,
)
from cspace_ompl.errors import ConfigError
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import PLANAR_HALF_HEIGHT, Obstacle, Scene

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ROOT / "configs" / "robots"

#: The seed lesson's obstacles, (xmin, xmax, ymin, ymax) [m].
SEED_BOXES = ((-0.3, 0.3, 0.5, 0.8), (0.6, 1.0, -0.2, 0.1))


# ====================================================================== helpers
def yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def box(name: str, cx: float, cy: float, hx: float, hy: float, yaw: float = 0.0,
        hz: float = PLANAR_HALF_HEIGHT, z: float = 0.0) -> Obstacle:
    """A box of half extents (hx, hy, hz) [m] centred at (cx, cy, z), rotated by yaw about z."""
    return Obstacle(name, "box", (2 * hx, 2 * hy, 2 * hz), (cx, cy, z), yaw_quat(yaw))


def aabb(name: str, xmin: float, xmax: float, ymin: float, ymax: float) -> Obstacle:
    return box(name, (xmin + xmax) / 2, (ymin + ymax) / 2, (xmax - xmin) / 2, (ymax - ymin) / 2)


def disk(name: str, cx: float, cy: float, r: float, hz: float = PLANAR_HALF_HEIGHT) -> Obstacle:
    return Obstacle(name, "cylinder", (r, 2 * hz), (cx, cy, 0.0))


def seed_scene() -> Scene:
    return Scene(tuple(aabb(f"box{i}", *b) for i, b in enumerate(SEED_BOXES)), planar=True)


def mixed_scene() -> Scene:
    return Scene((
        aabb("a", -0.3, 0.3, 0.5, 0.8),
        box("rot", 0.9, -0.4, 0.25, 0.1, yaw=0.7),
        disk("d", -0.8, -0.5, 0.2),
        Obstacle("s", "sphere", (0.15,), (0.2, -1.1, 0.0)),
        box("rot2", -0.6, 0.9, 0.05, 0.4, yaw=-2.3),
    ), planar=True)


@pytest.fixture(scope="module")
def arm2():
    return load_robot(ROBOTS / "planar_2r.yaml")


@pytest.fixture(scope="module")
def arm3():
    return load_robot(ROBOTS / "planar_3r.yaml")


@pytest.fixture(scope="module")
def disk_robot():
    return load_robot(ROBOTS / "disk.yaml")


def to_frame(p: np.ndarray, center: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """World points (..., 2) -> box-frame points (..., 2)."""
    c, s = np.cos(yaw)[..., None], np.sin(yaw)[..., None]
    r = p - center
    return np.concatenate([c * r[..., :1] + s * r[..., 1:], c * r[..., 1:] - s * r[..., :1]], -1)


def brute_distance(a, b, center, half, yaw, n: int = 2000) -> np.ndarray:
    """min over n points of the segment of the exact point-box distance (an upper bound)."""
    t = np.linspace(0.0, 1.0, n)[:, None, None]
    pts = a[None] + t * (b - a)[None]  # (n, k, 2)
    q = np.abs(to_frame(pts, center[None], yaw[None])) - half[None]
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1).min(axis=0)


def brute_depth(a, b, center, half, yaw, n: int = 3600) -> np.ndarray:
    """min over n directions u of h_S(u) + h_B(-u) (an upper bound on the penetration depth)."""
    th = yaw[:, None] + 2 * np.pi * np.arange(n)[None, :] / n  # the grid contains the box axes
    ux, uy = np.cos(th), np.sin(th)
    h_s = np.maximum(ux * a[:, :1] + uy * a[:, 1:], ux * b[:, :1] + uy * b[:, 1:])
    rel = th - yaw[:, None]  # u in the box frame
    h_b = -(ux * center[:, :1] + uy * center[:, 1:]) + np.abs(np.cos(rel)) * half[:, :1] \
        + np.abs(np.sin(rel)) * half[:, 1:]
    return (h_s + h_b).min(axis=1)


def clip_intersects(a, b, center, half, yaw) -> bool:
    """Segment-box intersection by parametric clipping (Liang-Barsky), parallel case included."""
    fa = to_frame(np.asarray(a, float), np.asarray(center, float), np.asarray(yaw, float))
    fb = to_frame(np.asarray(b, float), np.asarray(center, float), np.asarray(yaw, float))
    t0, t1 = 0.0, 1.0
    for i in range(2):
        p, d, h = fa[i], fb[i] - fa[i], half[i]
        if d == 0.0:
            if p < -h or p > h:
                return False
            continue  # parallel inside the slab: (t0, t1) unchanged (errata item 2)
        ta, tb = (-h - p) / d, (h - p) / d
        t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
        if t0 > t1:
            return False
    return True


def random_cases(rng: np.random.Generator, k: int, span: float = 1.0, cspan: float = 0.5,
                 hmax: float = 0.6):
    a = rng.uniform(-span, span, (k, 2))
    b = rng.uniform(-span, span, (k, 2))
    c = rng.uniform(-cspan, cspan, (k, 2))
    h = rng.uniform(0.05, hmax, (k, 2))
    yaw = rng.uniform(-np.pi, np.pi, k)
    yaw[: k // 4] = 0.0  # a quarter axis-aligned
    return a, b, c, h, yaw


# ====================================================================== the pure functions
def test_positive_distances_match_dense_sampling():
    rng = np.random.default_rng(1)
    a, b, c, h, yaw = random_cases(rng, 600)
    sd = capsule_box_signed_distance(a, b, 0.0, c, h, yaw)
    brute = brute_distance(a, b, c, h, yaw)
    out = sd > 0
    assert out.sum() > 200
    spacing = np.linalg.norm(b - a, axis=1) / (2000 - 1)
    err = brute[out] - sd[out]
    # Sampling only over-estimates, by at most half a sample spacing (point distance is 1-Lipschitz).
    assert err.min() >= -1e-12
    assert np.all(err <= spacing[out] / 2 + 1e-12)
    assert err.max() < 1e-3


def test_penetration_depth_matches_direction_search():
    rng = np.random.default_rng(2)
    a, b, c, h, yaw = random_cases(rng, 1500, span=0.5, cspan=0.25, hmax=0.4)
    sd = capsule_box_signed_distance(a, b, 0.0, c, h, yaw)
    inside = sd < 0
    assert inside.sum() > 200
    a, b, c, h, yaw, sd = a[inside], b[inside], c[inside], h[inside], yaw[inside], sd[inside]
    brute = brute_depth(a, b, c, h, yaw)
    err = brute - (-sd)
    # Every direction's support gap bounds PD from above; the grid's step bounds the excess.
    radius_p = np.maximum(np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)) \
        + np.linalg.norm(c, axis=1) + np.linalg.norm(h, axis=1)
    assert err.min() >= -1e-12
    assert np.all(err <= np.pi / 3600 * radius_p + 1e-12)
    assert err.max() < 1e-3


def test_vectorised_matches_textbook_scalar_form():
    rng = np.random.default_rng(3)
    a, b, c, h, yaw = random_cases(rng, 3000, span=1.5)
    b[:100] = a[:100]  # degenerate segments (points)
    b[100:200, 0] = a[100:200, 0]  # vertical segments
    b[200:300, 1] = a[200:300, 1]  # horizontal segments
    sd = capsule_box_signed_distance(a, b, 0.0, c, h, yaw)
    fa, fb = to_frame(a, c, yaw), to_frame(b, c, yaw)
    ref = np.array([scalar_segment_box_sd(*fa[i], *fb[i], *h[i]) for i in range(len(a))])
    np.testing.assert_allclose(sd, ref, rtol=0, atol=1e-12)


def test_capsule_radius_and_broadcasting():
    rng = np.random.default_rng(4)
    a = rng.uniform(-1, 1, (4, 1, 2))
    b = rng.uniform(-1, 1, (4, 1, 2))
    c = rng.uniform(-0.5, 0.5, (3, 2))
    h = rng.uniform(0.1, 0.5, (3, 2))
    yaw = rng.uniform(-3, 3, 3)
    r = np.array([0.0, 0.1, 0.25])
    sd = capsule_box_signed_distance(a, b, r, c, h, yaw)
    assert sd.shape == (4, 3)
    sd0 = capsule_box_signed_distance(a, b, 0.0, c, h, yaw)
    np.testing.assert_allclose(sd, sd0 - r, atol=1e-15)
    # Single values work too.
    one = capsule_box_signed_distance(a[0, 0], b[0, 0], 0.1, c[1], h[1], yaw[1])
    assert np.ndim(one) == 0 and one == pytest.approx(sd[0, 1])


def test_rotated_box_equals_swapped_axis_aligned_box():
    rng = np.random.default_rng(5)
    a, b = rng.uniform(-1, 1, (500, 2)), rng.uniform(-1, 1, (500, 2))
    c, h = np.array([0.1, -0.2]), np.array([0.4, 0.15])
    sd0 = capsule_box_signed_distance(a, b, 0.0, c, h, 0.0)
    sd90 = capsule_box_signed_distance(a, b, 0.0, c, h[::-1], np.pi / 2)
    sd180 = capsule_box_signed_distance(a, b, 0.0, c, h, np.pi)
    np.testing.assert_allclose(sd90, sd0, atol=1e-12)
    np.testing.assert_allclose(sd180, sd0, atol=1e-12)


def test_hand_computed_cases():
    c, h = np.array([0.0, 0.65]), np.array([0.3, 0.15])  # the seed's box x in [-0.3, 0.3], y in [0.5, 0.8]
    f = lambda a, b, r=0.0: float(capsule_box_signed_distance(a, b, r, c, h, 0.0))  # noqa: E731
    # Vertical segment through the box (errata item 2): sideways 0.3 is the cheapest escape
    # (up: 0.8, down: 1.7 - 0.5 = 1.2).
    assert f([0, 0], [0, 1.7]) == pytest.approx(-0.3, abs=1e-12)
    # Touching a face, a corner, with an endpoint: exactly zero.
    assert abs(f([-1, 0.5], [1, 0.5])) <= 1e-12
    assert abs(f([0.3, 0.0], [0.3, 2.0])) <= 1e-12
    assert abs(f([0.0, 0.0], [0.0, 0.5])) <= 1e-12
    assert abs(f([0.3 - 1, 0.8 + 1], [0.3 + 1, 0.8 - 1])) <= 1e-12  # through the corner (0.3, 0.8)
    # Separated: from a corner to the segment interior, from an endpoint to a face.
    assert f([0.4, 1.0], [1.0, 0.4]) == pytest.approx((1.4 - 1.1) / math.sqrt(2), abs=1e-12)
    assert f([0.0, 1.0], [0.0, 2.0]) == pytest.approx(0.2, abs=1e-12)
    assert f([0.5, 0.9], [0.9, 1.3]) == pytest.approx(math.hypot(0.2, 0.1), abs=1e-12)
    # Cutting off a corner: the escape along the segment normal, (0.3 + 0.8 - 1.0) / sqrt 2.
    assert f([-0.2, 1.2], [0.6, 0.4]) == pytest.approx(-0.1 / math.sqrt(2), abs=1e-12)
    # Wholly inside: the nearest face (top: 0.8 - 0.7 = 0.1; x: 0.3 - 0.1 = 0.2 ...).
    assert f([-0.1, 0.7], [0.1, 0.7]) == pytest.approx(-0.1, abs=1e-12)
    assert f([0.0, 0.6], [0.0, 0.6]) == pytest.approx(-0.1, abs=1e-12)  # a point
    # A capsule of radius r shifts everything by r.
    assert f([0, 0], [0, 1.7], 0.05) == pytest.approx(-0.35, abs=1e-12)
    assert f([0.0, 1.0], [0.0, 2.0], 0.05) == pytest.approx(0.15, abs=1e-12)


def test_capsule_disk():
    c = np.array([1.0, 0.5])
    assert float(capsule_disk_signed_distance([0, 0], [2, 0], 0.1, c, 0.2)) == pytest.approx(0.2)
    assert float(capsule_disk_signed_distance([0, 0], [2, 1], 0.1, c, 0.2)) == \
        pytest.approx(-0.3, abs=1e-12)  # through the centre: PD = R + r
    assert float(capsule_disk_signed_distance([0, 0], [0.5, 0], 0.0, c, 0.2)) == \
        pytest.approx(math.hypot(0.5, 0.5) - 0.2)
    # Segments anywhere (distinct coordinates everywhere) against dense sampling of |x(t) - c|.
    rng = np.random.default_rng(21)
    p0, p1, cs = (rng.uniform(-2.0, 2.0, (200, 2)) for _ in range(3))
    sd = capsule_disk_signed_distance(p0, p1, 0.05, cs, 0.3)
    t = np.linspace(0.0, 1.0, 20001)[:, None, None]
    dense = np.linalg.norm(p0 + t * (p1 - p0) - cs, axis=-1).min(axis=0) - 0.35
    assert np.all(sd <= dense + 1e-12) and np.all(sd >= dense - 6e-4)


def test_inputs_of_any_float_dtype_give_the_float64_distance():
    """float32 (or integer) inputs are the numbers they hold: the distances are computed in
    float64, as for the backend's own arrays (float32 arithmetic would round far beyond the
    backend's tolerance)."""
    rng = np.random.default_rng(22)
    a, b, c = (rng.uniform(-2, 2, (50, 2)).astype(np.float32) for _ in range(3))
    h, yaw = rng.uniform(0.1, 1, (50, 2)).astype(np.float32), rng.uniform(-3, 3, 50).astype(np.float32)
    f64 = [np.float64(x) if np.ndim(x) == 0 else x.astype(np.float64) for x in (a, b, c, h, yaw)]
    np.testing.assert_array_equal(capsule_box_signed_distance(a, b, 0.1, c, h, yaw),
                                  capsule_box_signed_distance(f64[0], f64[1], 0.1, f64[2], f64[3], f64[4]))
    np.testing.assert_array_equal(capsule_disk_signed_distance(a, b, 0.1, c, h[:, 0]),
                                  capsule_disk_signed_distance(f64[0], f64[1], 0.1, f64[2], f64[3][:, 0]))
    np.testing.assert_array_equal(capsule_capsule_signed_distance(a, b, c, h, 0.1, 0.2),
                                  capsule_capsule_signed_distance(*f64[:4], 0.1, 0.2))


def brute_segment_segment(a, b, c, e, n=2000):
    """min over n points of each segment of the exact distance to the other (an upper bound)."""
    def point_seg(p, s0, s1):
        d = s1 - s0
        t = np.clip((p - s0) @ d / (d @ d), 0.0, 1.0)
        return np.linalg.norm(p - s0 - t[:, None] * d, axis=1)

    t = np.linspace(0, 1, n)[:, None]
    return min(point_seg(a + t * (b - a), c, e).min(), point_seg(c + t * (e - c), a, b).min())


def brute_segment_segment_depth(a, b, c, e, n=3600):
    th = 2 * np.pi * np.arange(n) / n
    u = np.stack([np.cos(th), np.sin(th)], 1)
    return (np.maximum(u @ a, u @ b) - np.minimum(u @ c, u @ e)).min()


def test_capsule_capsule_against_brute_force():
    rng = np.random.default_rng(6)
    n_in = 0
    for _ in range(150):
        a, b, c, e = rng.uniform(-0.5, 0.5, (4, 2))
        sd = float(capsule_capsule_signed_distance(a, b, c, e, 0.0, 0.0))
        if sd > 0:
            brute = brute_segment_segment(a, b, c, e)
            assert -1e-12 <= brute - sd < 1e-3
        else:
            n_in += 1
            brute = brute_segment_segment_depth(a, b, c, e)
            assert -1e-12 <= brute + sd < 1e-3
    assert n_in > 10
    # Parallel: collinear with a gap, collinear overlapping (touching), side by side.
    z = np.zeros(2)
    assert float(capsule_capsule_signed_distance(z, [1, 0], [1.5, 0], [2, 0], 0, 0)) == \
        pytest.approx(0.5)
    assert float(capsule_capsule_signed_distance(z, [1, 0], [0.5, 0], [2, 0], 0, 0)) == 0.0
    assert float(capsule_capsule_signed_distance(z, [1, 0], [0.5, 0.3], [2, 0.3], 0.1, 0.05)) == \
        pytest.approx(0.15)
    assert float(capsule_capsule_signed_distance(z, z, [0, 0.3], [0, 0.3], 0.1, 0.0)) == \
        pytest.approx(0.2)  # two disks


# ====================================================================== properties
coord = st.floats(-2.0, 2.0, allow_nan=False, allow_infinity=False)
halfs = st.floats(0.0, 1.0, allow_nan=False, allow_infinity=False)
yaws = st.floats(-math.pi, math.pi, allow_nan=False, allow_infinity=False)


@settings(max_examples=300, deadline=None)
@given(coord, coord, coord, coord, coord, coord, halfs, halfs, yaws,
       st.sampled_from(["free", "vertical", "horizontal", "point", "axis"]))
def test_sign_agrees_with_clipping(ax, ay, bx, by, cx, cy, hx, hy, yaw, shape):
    if shape == "vertical":
        bx = ax
    elif shape == "horizontal":
        by = ay
    elif shape == "point":
        bx, by = ax, ay
    elif shape == "axis":
        yaw = 0.0
        bx = ax
    a, b, c, h = np.array([ax, ay]), np.array([bx, by]), np.array([cx, cy]), np.array([hx, hy])
    sd = float(capsule_box_signed_distance(a, b, 0.0, c, h, yaw))
    hit = clip_intersects(a, b, c, h, yaw)
    if hit:
        assert sd <= 1e-9
    else:
        assert sd >= -1e-9


@settings(max_examples=300, deadline=None)
@given(coord, coord, coord, coord, coord, coord, halfs, halfs, yaws,
       st.floats(-0.5, 0.5), st.floats(-0.5, 0.5))
def test_one_lipschitz_in_translation(ax, ay, bx, by, cx, cy, hx, hy, yaw, vx, vy):
    a, b, c, h = np.array([ax, ay]), np.array([bx, by]), np.array([cx, cy]), np.array([hx, hy])
    v = np.array([vx, vy])
    sd0 = float(capsule_box_signed_distance(a, b, 0.0, c, h, yaw))
    sd1 = float(capsule_box_signed_distance(a + v, b + v, 0.0, c, h, yaw))
    assert abs(sd1 - sd0) <= math.hypot(vx, vy) + 1e-9
    e0 = float(capsule_capsule_signed_distance(a, b, c, c + h, 0.0, 0.0))
    e1 = float(capsule_capsule_signed_distance(a + v, b + v, c, c + h, 0.0, 0.0))
    assert abs(e1 - e0) <= math.hypot(vx, vy) + 1e-9


# ====================================================================== the backend
def test_seed_lesson_bug_config(arm2):
    be = PlanarBackend(arm2, seed_scene())
    assert be.name == "planar"
    # 1e-9 m near the origin, plus 2^-40 per metre of the pairs' coordinates (tolerances.py).
    assert 1e-9 < be.tolerance < 1e-9 + 2.0 ** -40 * 100
    d = be.pair_distances([math.pi / 2, 0.0])
    # pairs: (link1, box0), (link1, box1), (link2, box0), (link2, box1)
    assert [p.name for p in be.pairs] == ["link1 / box0", "link1 / box1", "link2 / box0", "link2 / box1"]
    assert d[0] == pytest.approx(-0.3, abs=1e-12)  # link1 = (0,0)-(0,1) through the box
    assert d[2] == pytest.approx(0.2, abs=1e-12)  # link2 = (0,1)-(0,1.7), 0.2 above it
    assert d[1] == pytest.approx(0.6, abs=1e-12)
    assert d[3] == pytest.approx(math.hypot(0.6, 0.9), abs=1e-12)
    assert clip_intersects([0, 0], [0, 1.7], [0, 0.65], [0.3, 0.15], 0.0)


def test_backend_touching_and_inside(arm2):
    scene = Scene((aabb("top", 0.2, 0.6, 0.0, 0.2), aabb("tip", 1.7, 2.0, -0.5, 0.5),
                   aabb("big", -0.3, 1.3, -0.25, 0.35)))
    d = PlanarBackend(arm2, scene).pair_distances([0.0, 0.0])
    link1 = d[:3]
    assert abs(link1[0]) <= 1e-12  # lying on the box's bottom face
    assert link1[1] == pytest.approx(0.7, abs=1e-12)
    assert link1[2] == pytest.approx(-0.25, abs=1e-12)  # wholly inside: nearest escape is -y
    link2 = d[3:]
    assert abs(link2[1]) <= 1e-12  # tip touching the face x = 1.7
    assert link2[2] == pytest.approx(-0.25, abs=1e-12)  # crosses x = 1.3: still -y is cheapest


@pytest.mark.parametrize("which", ["arm2", "arm3", "disk_robot"])
def test_backend_matches_scalar_reference(which, request):
    robot = request.getfixturevalue(which)
    scene = mixed_scene()
    if which == "disk_robot":  # move the scene into the disk's square
        scene = Scene(tuple(dataclasses.replace(o, position=(o.position[0] * 3 + 5, o.position[1] * 3 + 5,
                                                             o.position[2]))
                            for o in scene.obstacles))
    be = PlanarBackend(robot, scene)
    rng = np.random.default_rng(7)
    Q = rng.uniform(robot.lower, robot.upper, (3001, robot.n))
    if which != "disk_robot":  # adversarial: links parallel to the axes and to each other
        grid = np.arange(-4, 4) * (np.pi / 4)
        G = np.stack(np.meshgrid(*[grid] * robot.n), -1).reshape(-1, robot.n)[:500]
        Q[: len(G)] = G
    be.chunk = 1000  # several chunks, a partial last one
    D = be.pair_distances_batch(Q)
    assert D.shape == (3001, len(be.pairs))
    ref = np.array([be.pair_distances_scalar(q) for q in Q[:600]])
    np.testing.assert_allclose(D[:600], ref, rtol=0, atol=1e-12)
    assert (D < 0).any() and (D > 0).any()
    assert be.queries == 3001


def test_backend_matches_pure_function(arm3):
    scene = mixed_scene()
    be = PlanarBackend(arm3, scene)
    rng = np.random.default_rng(8)
    Q = rng.uniform(-np.pi, np.pi, (2000, 3))
    D = be.pair_distances_batch(Q)
    phi = np.cumsum(Q, axis=1)
    L = np.array([0.8, 0.6, 0.4])
    pts = np.concatenate([np.zeros((2000, 1, 2)), np.cumsum(
        L[None, :, None] * np.stack([np.cos(phi), np.sin(phi)], -1), axis=1)], axis=1)
    n_obs = len(scene.obstacles)
    for j, o in enumerate(scene.obstacles):
        if o.kind != "box":
            continue
        yaw = 2 * math.atan2(o.quat[2], o.quat[3])
        for k in range(3):
            ref = capsule_box_signed_distance(pts[:, k], pts[:, k + 1], 0.02, o.position[:2],
                                              np.array(o.size[:2]) / 2, yaw)
            np.testing.assert_allclose(D[:, k * n_obs + j], ref, atol=1e-12)


def test_axis_aligned_fast_path_equals_rotated_path(arm3):
    scene0 = Scene(tuple(aabb(f"b{i}", *b) for i, b in enumerate(SEED_BOXES)))
    # yaw = 2 pi: the same boxes, but sin(yaw) != 0 exactly, so the general path runs.
    scene1 = Scene(tuple(dataclasses.replace(o, quat=yaw_quat(2 * math.pi)) for o in scene0.obstacles))
    be0, be1 = PlanarBackend(arm3, scene0), PlanarBackend(arm3, scene1)
    assert be0._baligned and not be1._baligned
    Q = np.random.default_rng(9).uniform(-np.pi, np.pi, (5000, 3))
    np.testing.assert_allclose(be0.pair_distances_batch(Q), be1.pair_distances_batch(Q), atol=1e-12)


def test_fixed_joints(arm3):
    part = load_robot(ROBOTS / "planar_3r.yaml", joints=["joint3", "joint1"], fixed={"joint2": 0.4})
    scene = mixed_scene()
    Q = np.random.default_rng(10).uniform(-np.pi, np.pi, (500, 2))
    full = np.column_stack([Q[:, 1], np.full(500, 0.4), Q[:, 0]])
    np.testing.assert_allclose(PlanarBackend(part, scene).pair_distances_batch(Q),
                               PlanarBackend(arm3, scene).pair_distances_batch(full), atol=1e-12)
    be = PlanarBackend(part, scene)
    np.testing.assert_allclose(be.pair_distances(Q[3]), be.pair_distances_scalar(Q[3]), atol=1e-12)


def test_self_collision_pairs():
    robot = load_robot(ROBOTS / "planar_3r.yaml", self_collision=True)
    assert robot.self_pairs == ((0, 2),)
    be = PlanarBackend(robot, seed_scene())
    assert len(be.pairs) == 3 * 2 + 1
    Q = np.random.default_rng(11).uniform(-np.pi, np.pi, (2000, 3))
    Q[0] = [0.0, math.pi - 0.1, math.pi - 0.1]  # folded back: link3 crosses link1
    D = be.pair_distances_batch(Q)
    phi = np.cumsum(Q, axis=1)
    L = np.array([0.8, 0.6, 0.4])
    pts = np.concatenate([np.zeros((2000, 1, 2)), np.cumsum(
        L[None, :, None] * np.stack([np.cos(phi), np.sin(phi)], -1), axis=1)], axis=1)
    ref = capsule_capsule_signed_distance(pts[:, 0], pts[:, 1], pts[:, 2], pts[:, 3], 0.02, 0.02)
    np.testing.assert_allclose(D[:, 6], ref, atol=1e-12)
    assert D[0, 6] < 0
    assert (D[:, 6] > 0).any()


def test_threads_get_their_own_buffers(arm3):
    from concurrent.futures import ThreadPoolExecutor

    be = PlanarBackend(arm3, mixed_scene())
    rng = np.random.default_rng(13)
    batches = [rng.uniform(-np.pi, np.pi, (20000, 3)) for _ in range(6)]
    serial = [be.pair_distances_batch(Q) for Q in batches]
    with ThreadPoolExecutor(3) as pool:
        threaded = list(pool.map(be.pair_distances_batch, batches))
    for a, b in zip(serial, threaded):
        np.testing.assert_array_equal(a, b)


def test_empty_and_single_batches(arm2):
    be = PlanarBackend(arm2, seed_scene())
    assert be.pair_distances_batch(np.zeros((0, 2))).shape == (0, 4)
    assert be.pair_distances(np.array([0.3, -0.2])).shape == (4,)
    none = PlanarBackend(arm2, Scene(()))
    assert none.pair_distances_batch(np.zeros((3, 2))).shape == (3, 0)


def test_nan_stays_nan(arm3, disk_robot):
    scene = mixed_scene()
    for robot in (arm3, disk_robot):
        q = np.full(robot.n, 0.5)
        q[0] = np.nan
        assert np.isnan(PlanarBackend(robot, scene).pair_distances(q)).all()


def test_disk_robot_cases(disk_robot):
    scene = Scene((aabb("b", 4.0, 6.0, 4.0, 5.0), disk("c", 2.0, 2.0, 0.5),
                   Obstacle("s", "sphere", (0.3,), (8.0, 8.0, 0.0))))
    be = PlanarBackend(disk_robot, scene)
    d = be.pair_distances_batch(np.array([[5.0, 4.5], [5.0, 3.0], [6.5, 5.5], [2.0, 2.0], [8.0, 8.6]]))
    assert d[0, 0] == pytest.approx(-0.5 - 0.2)  # centre of the box: nearest face 0.5 away
    assert d[1, 0] == pytest.approx(1.0 - 0.2)
    assert d[2, 0] == pytest.approx(math.hypot(0.5, 0.5) - 0.2)
    assert d[3, 1] == pytest.approx(-0.7)  # concentric: PD = R + r
    assert d[4, 2] == pytest.approx(0.6 - 0.3 - 0.2)


# ====================================================================== 2-D representability
@pytest.mark.parametrize("obstacle, match", [
    (Obstacle("tilt", "box", (1, 1, 1), (0, 0, 0), (0.1, 0.0, 0.0, 0.995)), "rotated out of the plane"),
    (Obstacle("cyl", "cylinder", (0.2, 1.0), (0, 0, 0), (0.0, 0.7071, 0.0, 0.7071)), "rotated out"),
    (Obstacle("high", "box", (1, 1, 1), (0, 0, 2.0)), "does not contain the plane"),
    (Obstacle("ball", "sphere", (0.2,), (0, 0, 0.1)), "not on the plane"),
    (Obstacle("cap", "capsule", (0.2, 1.0), (0, 0, 0)), "capsule"),
    (Obstacle("m", "mesh", (1, 1, 1), (0, 0, 0), mesh_file="/nonexistent.stl"), "mesh"),
])
def test_rejects_non_planar_obstacles(arm2, obstacle, match):
    with pytest.raises(ConfigError, match=match) as info:
        PlanarBackend(arm2, Scene((obstacle,), source="scene.yaml"))
    assert info.value.path == "scene.yaml" and info.value.field == "backend"


def test_rejects_non_planar_robot(arm2):
    with pytest.raises(ConfigError, match="not planar") as info:
        PlanarBackend(dataclasses.replace(arm2, planar=None), seed_scene())
    assert info.value.path == "<scene>"


def test_accepts_flat_tolerances(arm2):
    o = Obstacle("nearly", "box", (1, 1, 1), (0, 0, 0), (5e-10, -5e-10, 0.0, 1.0))
    PlanarBackend(arm2, Scene((o,)))


# ====================================================================== against coal, in 3-D
def coal_pair_distances(robot, scene, q) -> np.ndarray:
    coal = pytest.importorskip("coal")
    from cspace_ompl.distance.shapes import coal_shape, quat_to_matrix

    req = coal.DistanceRequest()
    req.enable_signed_distance = True
    # 1e-8: with 1e-9 or 1e-10, coal's EPA sometimes returns the z escape (-10.02 m) for a
    # capsule crossing a tall cylinder instead of the 0.06 m sideways one (seen with coal 3.x).
    req.gjk_tolerance = req.epa_tolerance = 1e-8
    out = []
    for g, M in zip(robot.geom_model.geometryObjects, robot.geometry_placements(q)):
        tf_g = coal.Transform3s(M.rotation, M.translation)
        for o in scene.obstacles:
            tf_o = coal.Transform3s(quat_to_matrix(o.quat), np.asarray(o.position, float))
            out.append(coal.distance(g.geometry, tf_g, coal_shape(o), tf_o, req, coal.DistanceResult()))
    return np.array(out)


def test_agrees_with_coal_on_the_lifted_scene(arm3):
    scene = Scene(mixed_scene().obstacles + (
        box("thin", 0.3, 0.3, 0.5, 0.4, yaw=0.3, hz=0.03),  # z faces closer than the planar escape
        box("offset", -0.4, -0.3, 0.3, 0.2, hz=0.05, z=0.02),
    ))
    be = PlanarBackend(arm3, scene)
    Q = np.random.default_rng(12).uniform(-np.pi, np.pi, (150, 3))
    D = be.pair_distances_batch(Q)
    C = np.array([coal_pair_distances(arm3, scene, q) for q in Q])
    assert (D < -0.05).any()
    np.testing.assert_allclose(D, C, atol=1e-6)
    # the thin box's z faces decide some depths: max(sd_2D, -0.03) - r
    assert np.isclose(D[:, 5::7], -0.03 - 0.02, atol=1e-12).any()
