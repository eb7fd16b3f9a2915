"""Closed-form pair bounds (cspace_ompl/distance/primitive.py) and the batched forward kinematics
(cspace_ompl/distance/batch_fk.py).

Forward kinematics against Pinocchio and against a long-double evaluation (its stated error
bound); lower bounds never above the true distance, checked in exact rational arithmetic where
the geometry is known exactly (configuration 0 of any arm, any configuration of the disk robot),
against coal at a tight tolerance and python-fcl elsewhere (MotionBenchMaker scenes when present,
and scenes of random primitives built here); upper bounds and three-way verdicts against coal's
collision check; adversarial placements: touching, capsules parallel to box faces, capsule ends
on cylinder rims, zero-length capsules, parallel self capsules.
"""

from __future__ import annotations

import functools
import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import coal
import pinocchio as pin

from cspace_ompl.distance import ExactDistance
from cspace_ompl.distance.batch_fk import BatchKinematics
from cspace_ompl.distance.primitive import PrimitiveBounds, Verdict
from cspace_ompl.distance.segment_bounds import (box_bounds, box_gap, box_search, cylinder_bounds,
                                                 cylinder_gap, segment_pair, tangent_search,
                                                 two_line_min)
from cspace_ompl.attached import fit_robot
from cspace_ompl.robot import CONTINUOUS, _finish, load_robot
from cspace_ompl.scene import Obstacle, Scene, load_scene, quat_from_rpy

ROBOTS = "configs/robots"
MBM = Path("/work/shared/mbm/panda")
MBM_SETS = ("table_pick", "box")


# ============================================================================ helpers
def _configs(robot, m: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo = np.where(robot.wraps, -7.0, robot.lower)  # continuous joints: several turns
    hi = np.where(robot.wraps, 7.0, robot.upper)
    return rng.uniform(lo, hi, size=(m, robot.n))


def _tight(dist: ExactDistance, tol: float = 1e-10) -> ExactDistance:
    """coal at a GJK / EPA tolerance far below the bounds' 1e-8 test margin."""
    for req in dist.backend.geom_data.distanceRequests:
        req.gjk_tolerance = req.epa_tolerance = tol
    return dist


def _random_rotation(rng: np.random.Generator) -> tuple[float, float, float, float]:
    return quat_from_rpy(*rng.uniform(-math.pi, math.pi, size=3))


def random_primitive_scene(seed: int, n: int = 10) -> Scene:
    """Boxes, cylinders, spheres and capsules at random poses around the Panda."""
    rng = np.random.default_rng(seed)
    obs = []
    for i in range(n):
        kind = ("box", "cylinder", "sphere", "capsule")[i % 4]
        pos = tuple(rng.uniform([-0.8, -0.8, 0.0], [0.8, 0.8, 1.2]))
        if kind == "box":
            obs.append(Obstacle(f"b{i}", kind, tuple(rng.uniform(0.02, 0.5, 3)), pos,
                                _random_rotation(rng)))
        elif kind == "sphere":
            obs.append(Obstacle(f"s{i}", kind, (float(rng.uniform(0.02, 0.2)),), pos))
        else:
            obs.append(Obstacle(f"{kind[:2]}{i}", kind, (float(rng.uniform(0.01, 0.15)),
                                                         float(rng.uniform(0.05, 0.6))), pos,
                                _random_rotation(rng)))
    obs.append(Obstacle("table", "box", (1.4, 1.6, 0.05), (0.4, 0.0, -0.2)))
    return Scene(tuple(obs))


def mbm_scene(name: str) -> Scene:
    """The scene of a set's first MotionBenchMaker problem (skip when the data is absent)."""
    path = MBM / f"{name}_panda" / "scene0001.yaml"
    if not path.is_file():
        pytest.skip(f"MotionBenchMaker data not present: {path}")
    return load_scene(path)


@functools.lru_cache(maxsize=None)
def shared_robot(name: str):
    """example-robot-data robots, loaded once per session (loading takes seconds)."""
    return load_robot(name)


@pytest.fixture
def panda():
    return shared_robot("panda_collision")


# ============================================================================ forward kinematics
def _continuous_arm(tmp_path: Path):
    f = tmp_path / "arm.yaml"
    f.write_text("type: planar_arm\nlinks: [0.5, 0.4, 0.3]\nradius: 0.03\ncontinuous: true\n")
    return load_robot(str(f), self_collision=True)


@pytest.mark.parametrize("spec", ["panda_collision", "ur5", f"{ROBOTS}/planar_3r.yaml",
                                  f"{ROBOTS}/disk.yaml", "continuous"])
def test_batch_fk_matches_pinocchio(spec, tmp_path):
    """Frames of every planning joint and every geometry placement equal Pinocchio's to 1e-12:
    revolute, continuous (angles beyond +-pi), prismatic joints, and fixed joints at q_fixed
    (the Panda's fingers)."""
    if spec in ("panda_collision", "ur5"):
        robot = shared_robot(spec)
    else:
        robot = _continuous_arm(tmp_path) if spec == "continuous" else load_robot(spec)
    fk = BatchKinematics(robot)
    Q = _configs(robot, 20, 1)
    H = fk.frames(Q)
    geoms = robot.geom_model.geometryObjects
    slots, pts = [], []
    for g in geoms:
        slot, A = fk.anchor_placement(g.parentJoint)
        M = A @ np.asarray(g.placement.homogeneous)
        slots += [slot] * 2
        pts += [M[:, 3], M[:, 2] - M[:, 3] * 0.0]  # origin (w = 1) and z axis (w = 0)
    Z, Z0, _ = fk.operator(np.array(slots), np.array(pts))
    X = fk.apply(H, Z, Z0)
    data = robot.model.createData()
    worst = 0.0
    for i, q in enumerate(Q):
        pin.forwardKinematics(robot.model, data, robot.to_pin(q))
        for p in robot.planning_joints:
            worst = max(worst, np.abs(data.oMi[p.joint_id].homogeneous
                                      - H[fk.slot(p.joint_id) - 1, i]).max())
        for k, g in enumerate(geoms):
            M = (data.oMi[g.parentJoint] * g.placement).homogeneous
            worst = max(worst, np.abs(M[:, 3] - X[:, i, 2 * k]).max(),
                        np.abs(M[:, 2] - X[:, i, 2 * k + 1]).max())
    assert worst < 1e-12
    assert np.all(X[3, :, 0::2] == 1.0) and np.all(X[3, :, 1::2] == 0.0)


def _fk_longdouble(robot, q: np.ndarray) -> list[np.ndarray]:
    """World placement of every geometry in long double (~1e-19 relative), written from the
    model: jointPlacement X(q) per joint, Rodrigues for rotations, pinocchio's liMi at q_fixed
    for the other joints."""
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, robot.q_fixed)
    col = {p.joint_id: (c, p) for c, p in enumerate(robot.planning_joints)}
    L = np.longdouble
    oMi = [np.eye(4, dtype=L)]
    for j in range(1, model.njoints):
        if j in col:
            c, p = col[j]
            u = np.array(p.axis, dtype=L)
            th = L(q[c])
            X = np.eye(4, dtype=L)
            if p.kind == "prismatic":
                X[:3, 3] = u * th
            else:
                K = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]], dtype=L)
                X[:3, :3] = np.eye(3, dtype=L) + np.sin(th) * K + (1 - np.cos(th)) * (K @ K)
            local = np.asarray(model.jointPlacements[j].homogeneous).astype(L) @ X
        else:
            local = np.asarray(data.liMi[j].homogeneous).astype(L)
        oMi.append(oMi[model.parents[j]] @ local)
    return [oMi[g.parentJoint] @ np.asarray(g.placement.homogeneous).astype(L)
            for g in robot.geom_model.geometryObjects]


@pytest.mark.parametrize("spec", ["panda_collision", f"{ROBOTS}/disk.yaml", "continuous"])
def test_batch_fk_error_within_its_bound(spec, tmp_path):
    """|float64 - long double| of every placed point stays below ``error_bound`` (the bound the
    primitive bounds subtract); it is tens to hundreds of times the observed error."""
    if spec == "panda_collision":
        robot = shared_robot(spec)
    else:
        robot = _continuous_arm(tmp_path) if spec == "continuous" else load_robot(spec)
    fk = BatchKinematics(robot)
    Q = _configs(robot, 15, 2)
    if spec.endswith("disk.yaml"):
        Q = Q * 1e3  # prismatic offsets far beyond the limits: the bound grows with them
    geoms = robot.geom_model.geometryObjects
    slots, pts = [], []
    for g in geoms:
        slot, A = fk.anchor_placement(g.parentJoint)
        M = A @ np.asarray(g.placement.homogeneous)
        slots.append(slot)
        pts.append(M @ np.array([0.1, -0.2, 0.3, 1.0]))
    Z, Z0, norm = fk.operator(np.array(slots), np.array(pts))
    X = fk.apply(fk.frames(Q), Z, Z0)
    bound = fk.error_bound(Q, norm)
    for i, q in enumerate(Q):
        exact = _fk_longdouble(robot, q)
        for k in range(len(geoms)):
            e = exact[k] @ np.array([0.1, -0.2, 0.3, 1.0], dtype=np.longdouble)
            err = float(np.max(np.abs(X[:3, i, k].astype(np.longdouble) - e[:3])))
            assert err <= bound[i]


# ============================================================================ exact oracles
Fr = Fraction


def _fr(v) -> list[Fraction]:
    return [Fraction(float(x)) for x in v]


def _sub(a, b):
    return [x - y for x, y in zip(a, b)]


def _dotf(a, b):
    return sum(x * y for x, y in zip(a, b))


def exact_segment_box_sq(p, q, e) -> Fraction:
    """min over t in [0, 1] of dist(p + t (q - p), [-e, e])^2, exactly: the squared distance is
    a piecewise quadratic whose pieces end where a coordinate crosses +-e_k."""
    d = _sub(q, p)
    cuts = {Fr(0), Fr(1)}
    for k in range(3):
        if d[k] != 0:
            for s in (e[k], -e[k]):
                t = (s - p[k]) / d[k]
                if 0 < t < 1:
                    cuts.add(t)
    cuts = sorted(cuts)
    best = None
    for t0, t1 in zip(cuts[:-1], cuts[1:]):
        tm = (t0 + t1) / 2
        A = B = C = Fr(0)
        for k in range(3):
            x = p[k] + tm * d[k]
            if x > e[k]:
                off = p[k] - e[k]
            elif x < -e[k]:
                off = p[k] + e[k]
            else:
                continue
            A += d[k] * d[k]
            B += 2 * off * d[k]
            C += off * off
        cands = [t0, t1]
        if A > 0 and t0 < -B / (2 * A) < t1:
            cands.append(-B / (2 * A))
        v = min(A * t * t + B * t + C for t in cands)
        best = v if best is None else min(best, v)
    if best is None:  # p == q
        best = sum(max(abs(x) - ek, Fr(0)) ** 2 for x, ek in zip(p, e))
    return best


def exact_segment_segment_sq(p1, q1, p2, q2) -> Fraction:
    """min over s, t in [0, 1]^2 of |p1 + s d1 - p2 - t d2|^2, exactly: the interior stationary
    point when it lies in the square, else the best clipped 1-D minimiser along an edge."""
    d1, d2, r = _sub(q1, p1), _sub(q2, p2), _sub(p1, p2)
    A, B, C, D, E = _dotf(d1, d1), _dotf(d1, d2), _dotf(d2, d2), _dotf(d1, r), _dotf(d2, r)

    def phi(s, t):
        v = [r[k] + s * d1[k] - t * d2[k] for k in range(3)]
        return _dotf(v, v)

    def clip(x):
        return min(max(x, Fr(0)), Fr(1))

    cands = []
    den = A * C - B * B
    if den != 0:
        s, t = (B * E - C * D) / den, (A * E - B * D) / den
        if 0 <= s <= 1 and 0 <= t <= 1:
            cands.append((s, t))
    for s in (Fr(0), Fr(1)):
        cands.append((s, clip((E + s * B) / C) if C else Fr(0)))
    for t in (Fr(0), Fr(1)):
        cands.append((clip((t * B - D) / A) if A else Fr(0), t))
    return min(phi(s, t) for s, t in cands)


def lower_ok(lower: float, radii: Fraction, core_sq: Fraction) -> bool:
    """lower <= sqrt(core_sq) - radii, exactly (lower = -inf always holds)."""
    if not math.isfinite(lower):
        return lower < 0
    v = Fraction(lower) + radii
    return v <= 0 or v * v <= core_sq


def upper_ok(upper: float, radii: Fraction, core_sq: Fraction) -> bool:
    """upper < 0 only if the bodies meet (core distance <= radii); else upper >= the distance."""
    if upper == math.inf:
        return True
    if upper < 0:
        return core_sq <= radii * radii
    v = Fraction(upper) + radii
    return v * v >= core_sq


# ============================================================================ the closed forms
_coord = st.floats(-2.0, 2.0, allow_nan=False, allow_infinity=False)
_half = st.floats(1e-3, 1.0, allow_nan=False)


_segment = dict(c=st.tuples(_coord, _coord, _coord),
                a=st.tuples(*[st.floats(-0.5, 0.5, allow_nan=False)] * 3),
                e=st.tuples(_half, _half, _half))


def _exact_box(c3, a3, e3) -> float:
    return math.sqrt(exact_segment_box_sq(_fr(c3[:, 0] - a3[:, 0]), _fr(c3[:, 0] + a3[:, 0]),
                                          _fr(e3[:, 0])))


@settings(max_examples=150, deadline=None, derandomize=True)
@given(**_segment, flat=st.sampled_from(["none", "x", "xy", "face"]),
       search=st.sampled_from([box_search, box_bounds]))
def test_box_search_is_the_exact_segment_box_distance(c, a, e, flat, search):
    """lower <= exact <= upper and exact - lower < 1e-9 for the segment c + t a (t in [-1, 1])
    against the box [-e, e] (exact rational reference), including segments parallel to a face
    or axis and segments lying on a face plane; the exact search alone and behind the two
    tangents (box_bounds)."""
    c3, a3, e3 = (np.array(v, dtype=np.float64)[:, None] for v in (c, a, e))
    if flat in ("x", "xy"):
        a3[0] = 0.0
    if flat == "xy":
        a3[1] = 0.0
    if flat == "face":
        c3[2] = e3[2]
        a3[2] = 0.0
    lo, up = search(c3, a3, e3)
    exact = _exact_box(c3, a3, e3)
    scale = 1e-12 * (1 + np.abs(c3).sum() + np.abs(a3).sum())
    assert exact - 1e-9 <= lo[0] <= exact + scale
    assert up[0] >= exact - scale


def test_box_search_on_cores_pointing_at_a_box():
    """A core whose line runs into the box beyond the core's end (g = 0 there, on the line's
    extension): the bound is the distance from the end, not the line's minimum 0 (the candidates
    stay in [-1, 1])."""
    e3 = np.ones((3, 1))
    for k in range(3):
        for sign in (1.0, -1.0):
            c3, a3 = np.zeros((3, 1)), np.zeros((3, 1))
            c3[k], a3[k] = -2.5 * sign, sign  # the end at 1.5 from the centre, the face at 1
            lo, up = box_search(c3, a3, e3)
            assert lo[0] == pytest.approx(0.5, abs=1e-12) and up[0] == pytest.approx(0.5, abs=1e-12)
            # Its line meets the box at t = 1.5: 0.5 further out than 1, well within 2.
            c3[[j for j in range(3) if j != k][0]] = 0.3  # off the axis, inside the slab
            lo, up = box_search(c3, a3, e3)
            assert lo[0] == pytest.approx(_exact_box(c3, a3, e3), abs=1e-12)


def test_two_line_min_is_the_minimum_of_max_of_two_lines():
    """Item 2's envelope for any two lines (every sign of slope, zero slopes, equal lines,
    crossings inside and outside [-1, 1]): never above min_{[-1, 1]} max(l_1, l_2), the bound's
    soundness; and equal to it up to rounding, its tightness, unless the slopes have strictly
    opposite signs and the lines cross outside [-1, 1] (then it is the lower line at the end
    nearer the crossing: sound, not tight). The callers' lines are tangents of a convex f at two
    points of [-1, 1] (or one line twice), which cross between those points."""
    rng = np.random.default_rng(4)
    N = 4000
    al, ar = rng.uniform(-2.0, 2.0, N), rng.uniform(-2.0, 2.0, N)
    bl, br = rng.uniform(-2.0, 2.0, N), rng.uniform(-2.0, 2.0, N)
    bl[::5], br[1::7] = 0.0, 0.0  # flat lines
    ar[2::9], br[2::9] = al[2::9], bl[2::9]  # equal lines
    br[3::11] = -bl[3::11]  # opposite slopes of equal size
    lo = two_line_min(np.stack([np.zeros(N), al, bl]), np.stack([np.zeros(N), ar, br]))
    # The minimum of the convex max(l_1, l_2) is at an end or where the lines cross.
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = np.where(bl != br, (al - ar) / (br - bl), 0.0)
    t = np.stack([-np.ones(N), np.ones(N), np.clip(cross, -1.0, 1.0)])
    exact = np.maximum(al + bl * t, ar + br * t).min(axis=0)
    scale = 1e-12 * (1 + np.abs(al) + np.abs(ar) + np.abs(bl) + np.abs(br))
    assert np.all(lo <= exact + scale)
    tight = ~(((bl < 0) & (br > 0)) | ((bl > 0) & (br < 0))) | (np.abs(cross) <= 1.0)
    assert tight.sum() > N // 2 and np.all((lo >= exact - scale)[tight])


@settings(max_examples=100, deadline=None, derandomize=True)
@given(**_segment, steps=st.integers(0, 4))
def test_tangent_search_brackets_the_exact_segment_box_distance(c, a, e, steps):
    """The cutting-plane search (used for cylinders), run on boxes against the exact rational
    distance: lower <= exact <= upper, and as tight as documented at SEARCH_STEPS: exact -
    lower <= |a|^2 / (8 4^steps exact) (the two-tangent gap of a convex function, quartered per
    step; with a factor 1.5), and <= |a|."""
    c3, a3, e3 = (np.array(v, dtype=np.float64)[:, None] for v in (c, a, e))
    lo, up = tangent_search(box_gap, c3, a3, e3, steps)
    exact = _exact_box(c3, a3, e3)
    scale = 1e-12 * (1 + np.abs(c3).sum() + np.abs(a3).sum())
    assert lo[0] <= exact + scale
    assert up[0] >= exact - scale
    h = float(np.linalg.norm(a3))
    allowed = min(h, 1.5 * h * h / (8 * 4 ** steps * exact)) if exact > 0 else h
    assert lo[0] >= exact - allowed - scale


@settings(max_examples=100, deadline=None, derandomize=True)
@given(c=st.tuples(_coord, _coord, _coord),
       a=st.tuples(*[st.floats(-0.5, 0.5, allow_nan=False)] * 3), radius=_half, half=_half,
       settle=st.booleans())
def test_tangent_search_on_cylinders(c, a, radius, half, settle):
    """Segments against solid cylinders (the search alone, and behind the two tangents:
    cylinder_bounds): lower <= the minimum of a fine golden-section search of the closed-form
    distance (an upper estimate of the true minimum) + 1e-12, and within 1e-4 of it; upper >=
    that estimate - its resolution."""
    c3, a3 = (np.array(v, dtype=np.float64)[:, None] for v in (c, a))
    par = np.array([[radius], [radius], [half]])
    if settle:
        lo, up = cylinder_bounds(c3, a3, par, 6)
    else:
        lo, up = tangent_search(cylinder_gap, c3, a3, par, 6)

    def f(t: float) -> float:
        x = c3[:, 0] + t * a3[:, 0]
        rad = math.hypot(x[0], x[1])
        return math.hypot(max(rad - radius, 0.0), max(abs(x[2]) - half, 0.0))

    g = (math.sqrt(5) - 1) / 2
    lo_t, hi_t = -1.0, 1.0
    for _ in range(80):
        m1, m2 = hi_t - g * (hi_t - lo_t), lo_t + g * (hi_t - lo_t)
        lo_t, hi_t = (lo_t, m2) if f(m1) <= f(m2) else (m1, hi_t)
    est = min(f(lo_t), f(-1.0), f(1.0))
    assert lo[0] <= est + 1e-12
    assert up[0] >= est - 1e-9
    assert lo[0] >= est - 1e-4


@settings(max_examples=150, deadline=None, derandomize=True)
@given(c1=st.tuples(_coord, _coord, _coord), a1=st.tuples(_coord, _coord, _coord),
       c2=st.tuples(_coord, _coord, _coord), a2=st.tuples(_coord, _coord, _coord),
       degenerate=st.sampled_from(["none", "point1", "point2", "parallel", "both"]))
def test_segment_pair_matches_the_exact_segment_distance(c1, a1, c2, a2, degenerate):
    """lower <= exact <= upper for two segments, tight to 1e-9, including points (zero-length
    capsules) and parallel segments."""
    c1, a1, c2, a2 = (np.array(v, dtype=np.float64) for v in (c1, a1, c2, a2))
    if degenerate in ("point1", "both"):
        a1 = np.zeros(3)
    if degenerate in ("point2", "both"):
        a2 = np.zeros(3)
    if degenerate == "parallel":
        a2 = -0.5 * a1
    lo, up = segment_pair(c1[:, None], a1[:, None], c2[:, None], a2[:, None])
    exact = math.sqrt(exact_segment_segment_sq(_fr(c1 - a1), _fr(c1 + a1), _fr(c2 - a2),
                                               _fr(c2 + a2)))
    scale = 1e-12 * (1 + np.abs(np.concatenate([c1, a1, c2, a2])).sum())
    assert lo[0] <= exact + scale
    assert up[0] >= exact - scale
    # Tightness where it matters: a bound <= 0 is discarded (primitive.py, item 1), and at
    # contact the closest points' difference is rounding, so its direction is arbitrary.
    assert max(lo[0], 0.0) >= exact - 1e-9 * (1 + exact)


# ============================================================================ exact geometry
def _exact_cores(robot, pb: PrimitiveBounds):
    """Exact (rational) core end points of the supported geometries at configuration 0, where
    every joint motion is the identity (cos 0 = 1, sin 0 = 0): products of the model's float
    placements in exact arithmetic. Geometries below a non-planning joint are left out."""
    model = robot.model
    planning = {p.joint_id for p in robot.planning_joints}
    oMi = {0: [[Fr(int(i == j)) for j in range(4)] for i in range(4)]}

    def mul(A, B):
        return [[sum(A[i][k] * B[k][j] for k in range(4)) for j in range(4)] for i in range(4)]

    def frac(M):
        return [[Fraction(float(x)) for x in row] for row in np.asarray(M)]

    for j in range(1, model.njoints):
        if j in planning:
            oMi[j] = mul(oMi[model.parents[j]], frac(model.jointPlacements[j].homogeneous))
    cores = {}
    for k, gi in enumerate(pb._gs):
        g = robot.geom_model.geometryObjects[int(gi)]
        if g.parentJoint not in oMi:
            continue
        M = mul(oMi[g.parentJoint], frac(g.placement.homogeneous))
        h = Fraction(float(getattr(g.geometry, "halfLength", 0.0)))
        ends = []
        for z in (-h, h):
            ends.append([M[i][2] * z + M[i][3] for i in range(3)])
        cores[int(gi)] = (ends[0], ends[1], Fraction(float(g.geometry.radius)))
    return cores


def _touching_obstacles(cores, rng, count: int, scale: float = 1.0) -> list[Obstacle]:
    """Axis-aligned boxes, spheres and z capsules (sizes times ``scale``) whose nearest face or
    point is within [-1e-3, 1e-3] m of a random core's surface, along a random axis direction."""
    keys = sorted(cores)
    out = []
    for i in range(count):
        p, q, r = cores[keys[rng.integers(len(keys))]]
        end = [float(x) for x in (p if rng.random() < 0.5 else q)]
        axis = int(rng.integers(3))
        sign = 1.0 if rng.random() < 0.5 else -1.0
        gap = float(r) + float(rng.choice([0.0, 1e-12, 1e-9, 1e-6, 1e-3, -1e-6, -1e-3]))
        kind = ("box", "sphere", "capsule")[i % 3]
        pos = list(end)
        if kind == "box":
            half = rng.uniform(0.01, 0.3, 3) * scale
            pos[axis] += sign * (gap + half[axis])
            out.append(Obstacle(f"b{i}", "box", tuple(2 * half), tuple(pos)))
        else:
            rad = float(rng.uniform(0.01, 0.2)) * scale
            pos[axis] += sign * (gap + rad)
            size = (rad,) if kind == "sphere" else (rad, float(rng.uniform(0.0, 0.4)) * scale)
            if kind == "capsule" and axis == 2:
                pos[2] += sign * size[1] / 2
            out.append(Obstacle(f"{kind}{i}", kind, size, tuple(pos)))
    return out


def _check_exact(robot, scene, Q, cores_of) -> tuple[int, int]:
    """Every lower and upper bound against exact rational distances; returns (pairs checked,
    pairs with a finite lower bound)."""
    pb = PrimitiveBounds(robot, scene)
    b = pb.bounds(Q)
    checked = finite = 0
    for i in range(Q.shape[0]):
        cores = cores_of(i)
        for k, p in enumerate(pb.pairs):
            if p.a not in cores or (p.self_pair and p.b not in cores):
                continue
            a0, a1, ra = cores[p.a]
            if p.self_pair:
                b0, b1, rb = cores[p.b]
                sq = exact_segment_segment_sq(a0, a1, b0, b1)
            else:
                o = scene.obstacles[p.b]
                t = _fr(o.position)
                if o.kind == "box":
                    e = [Fraction(float(s)) / 2 for s in o.size]
                    sq, rb = exact_segment_box_sq(_sub(a0, t), _sub(a1, t), e), Fr(0)
                else:
                    hz = Fraction(float(o.size[1])) / 2 if o.kind == "capsule" else Fr(0)
                    b0, b1 = _sub(t, [0, 0, hz]), [t[0], t[1], t[2] + hz]
                    sq, rb = exact_segment_segment_sq(a0, a1, b0, b1), Fraction(float(o.size[0]))
            assert lower_ok(b.lower[i, k], ra + rb, sq), (p.name, b.lower[i, k])
            assert upper_ok(b.upper[i, k], ra + rb, sq), (p.name, b.upper[i, k])
            checked += 1
            finite += bool(np.isfinite(b.lower[i, k]))
    return checked, finite


def test_exact_bounds_panda_at_zero_with_touching_obstacles(panda):
    """Configuration 0 (exact forward kinematics), obstacles placed from exact core points to
    touch, overlap or clear a core's surface by 1e-12 ... 1e-3 m: every lower and upper bound
    holds in exact rational arithmetic (this is where the floating-point allowance matters:
    without it, rounding lifts tight bounds above the truth). Self pairs too."""
    pb0 = PrimitiveBounds(panda, Scene(()))
    cores = _exact_cores(panda, pb0)
    rng = np.random.default_rng(5)
    scene = Scene(tuple(_touching_obstacles(cores, rng, 45)))
    checked, finite = _check_exact(panda, scene, np.zeros((1, panda.n)), lambda i: cores)
    assert checked > 550 and finite > 450


@pytest.mark.parametrize("scale", [1.0, 1e5])
def test_exact_bounds_disk_robot_any_position(scale):
    """The disk robot's forward kinematics is exact at any position (x, y): a sphere touching
    boxes, spheres and capsules within 1e-12 ... 1e-3 m, all bounds exact-checked; with
    obstacles 1e5 times larger (centres 1e4 m away) the rounding of their frames and closed
    forms exceeds the kinematic allowance, so this case needs the evaluation allowance."""
    robot = load_robot(f"{ROBOTS}/disk.yaml")
    rng = np.random.default_rng(6)
    Q = rng.uniform(0.0, 10.0, size=(12, 2))
    r = Fraction(0.2)
    obs = []
    for i, (x, y) in enumerate(Q):
        cores = {0: ([Fr(x), Fr(y), Fr(0)], [Fr(x), Fr(y), Fr(0)], r)}
        obs += _touching_obstacles(cores, rng, 3, scale)
    scene = Scene(tuple(Obstacle(f"o{k}", o.kind, o.size, o.position) for k, o in enumerate(obs)))

    def cores_of(i):
        x, y = Q[i]
        return {0: ([Fr(x), Fr(y), Fr(0)], [Fr(x), Fr(y), Fr(0)], r)}

    checked, finite = _check_exact(robot, scene, Q, cores_of)
    assert checked == 12 * len(obs) and finite > 0


def test_point_cylinder_bounds_exact():
    """The disk's sphere against z cylinders placed to touch its side, its rim or its cap:
    lower <= the exact distance (compared through squares, exactly), upper < 0 only in contact."""
    robot = load_robot(f"{ROBOTS}/disk.yaml")
    rng = np.random.default_rng(8)
    obs, cases = [], []
    for k in range(60):
        x, y = rng.uniform(1.0, 9.0, 2)
        rad, half = float(rng.uniform(0.05, 0.5)), float(rng.uniform(0.05, 0.5))
        gap = 0.2 + float(rng.choice([0.0, 1e-12, 1e-9, 1e-6, 1e-3, -1e-6]))
        where = k % 3  # side, cap, rim
        ang = rng.uniform(0, 2 * math.pi)
        if where == 0:
            c = (x + (rad + gap) * math.cos(ang), y + (rad + gap) * math.sin(ang), 0.0)
        elif where == 1:
            c = (x + 0.5 * rad * math.cos(ang), y, -(half + gap))
        else:
            s = gap / math.sqrt(2)
            c = (x - (rad + s) * math.cos(ang), y - (rad + s) * math.sin(ang), -(half + s))
        obs.append(Obstacle(f"c{k}", "cylinder", (rad, 2 * half), c))
        cases.append((x, y))
    scene = Scene(tuple(obs))
    Q = np.array(cases)
    b = PrimitiveBounds(robot, scene).bounds(Q)
    for k, o in enumerate(scene.obstacles):
        px, py, pz = (Fraction(float(v)) - Fraction(float(t))
                      for v, t in zip((*Q[k], 0.0), o.position))
        R, Hh = Fraction(float(o.size[0])), Fraction(float(o.size[1])) / 2
        rho2 = px * px + py * py
        wz = max(abs(pz) - Hh, Fr(0))
        low, up = b.lower[k, k], b.upper[k, k]
        inside_xy = rho2 <= R * R
        if np.isfinite(low):
            T = (Fraction(low) + Fraction(0.2)) ** 2 - wz * wz
            if T > 0:
                assert not inside_xy
                lhs = rho2 - R * R - T
                assert lhs >= 0 and lhs * lhs >= 4 * R * R * T  # rho >= R + sqrt(T)
        if up < 0:  # the sphere meets the cylinder: dist(centre, cylinder) <= 0.2
            lim = Fraction(0.2) ** 2 - wz * wz
            assert lim >= 0
            lhs = rho2 - R * R - lim
            assert inside_xy or lhs <= 0 or lhs * lhs <= 4 * R * R * lim


@pytest.mark.parametrize("kind", ["box", "sphere", "capsule", "cylinder"])
@pytest.mark.parametrize("gap", [1e-4, 1e-7, 1e-10, 0.0, -1e-10, -1e-7, -1e-4])
def test_verdict_at_the_contact_boundary(kind, gap):
    """The disk robot (exact kinematics) at distance ``gap`` from one obstacle along x: FREE
    when apart, COLLIDING when overlapping, decided for |gap| >= 1e-10 m, and UNKNOWN (ask the
    exact backend) when touching: touching counts as a collision, and no closed form here proves
    it either way."""
    robot = load_robot(f"{ROBOTS}/disk.yaml")
    x, y = 3.25, 4.5
    size = {"box": (0.5, 0.3, 0.4), "sphere": (0.15,), "capsule": (0.15, 0.4),
            "cylinder": (0.15, 0.4)}[kind]
    half = size[0] / 2 if kind == "box" else size[0]
    scene = Scene((Obstacle("o", kind, size, (x + 0.2 + gap + half, y, 0.0)),))
    v = int(PrimitiveBounds(robot, scene).verdicts(np.array([[x, y]]))[0])
    expected = Verdict.FREE if gap > 0 else Verdict.COLLIDING if gap < 0 else Verdict.UNKNOWN
    assert v == expected


# ============================================================================ against coal, fcl
def _check_against(dist: ExactDistance, pb: PrimitiveBounds, Q: np.ndarray, margin: float = 1e-8):
    D = dist.pair_distances_batch(Q)
    b = pb.bounds(Q)
    L, U = b.lower, b.upper
    assert np.all(L <= np.maximum(D, 0.0) + margin)
    assert not np.any(np.isfinite(L) & (D < -margin))
    assert not np.any((U < 0) & (D > margin))
    sep = D > margin
    assert np.all(U[sep] >= D[sep] - margin)
    return D, L, U


@pytest.mark.parametrize("which", ["own-0", *MBM_SETS])
def test_panda_bounds_below_coal(panda, which):
    """800 random configurations: lower <= coal's distance (GJK at 1e-10) + 1e-8, no lower bound
    where coal finds contact, upper < 0 only where coal finds contact; tight: within 1e-6 m at the
    median and 1 mm at the 99.5th percentile for pairs closer than 0.1 m."""
    scene = random_primitive_scene(int(which[-1])) if which.startswith("own") else mbm_scene(which)
    panda = fit_robot(panda, scene)  # the scene's allowed-collision matrix drops a self pair
    dist = _tight(ExactDistance(panda, scene, "coal"))
    pb = PrimitiveBounds(panda, scene, dist.pairs)
    assert pb.supported.all()
    D, L, _ = _check_against(dist, pb, _configs(panda, 800, 11))
    near = (D > 0) & (D < 0.1)
    gap = (D - L)[near]
    assert near.sum() > 400 and np.isfinite(gap).all()
    assert np.median(gap) < 1e-6 and np.percentile(gap, 99.5) < 1e-3


@pytest.mark.parametrize("which", ["own-2", MBM_SETS[0]])
def test_panda_bounds_against_fcl(panda, which):
    """python-fcl as a second library, 60 configurations. Its raw GJK distances over-estimate
    the truth (up to 6e-4 m for box-capsule pairs) and the fcl backend's values, proved by
    support functions, may under-estimate it (1e-4 m seen for capsule-cylinder pairs; see
    cspace_ompl/distance/fcl_.py), so: lower <= fcl raw + 1e-8, no lower bound where fcl finds
    contact, and upper >= the backend's value - its tolerance, negative only in contact."""
    scene = random_primitive_scene(int(which[-1])) if which.startswith("own") else mbm_scene(which)
    panda = fit_robot(panda, scene)
    dist = ExactDistance(panda, scene, "fcl")
    tol = dist.tolerance + 1e-8
    pb = PrimitiveBounds(panda, scene, dist.pairs)
    Q = _configs(panda, 60, 12)
    D = dist.pair_distances_batch(Q)
    raw = np.array([dist.backend.raw_pair_distances(q) for q in Q])
    b = pb.bounds(Q)
    assert np.all(b.lower <= np.maximum(raw, 0.0) + 1e-8)
    assert not np.any(np.isfinite(b.lower) & (D <= 0.0))
    assert not np.any((b.upper < 0) & (D > tol))
    sep = D > tol
    assert sep.sum() > 5000 and np.all(b.upper[sep] >= D[sep] - tol)


@pytest.mark.parametrize("which", ["own-3", *MBM_SETS])
def test_verdicts_agree_with_coal_collision(panda, which):
    """FREE only where coal finds no contact, COLLIDING only where it does; on these scenes the
    verdict decides (almost) every configuration."""
    scene = random_primitive_scene(int(which[-1])) if which.startswith("own") else mbm_scene(which)
    panda = fit_robot(panda, scene)
    dist = ExactDistance(panda, scene, "coal")
    pb = PrimitiveBounds(panda, scene, dist.pairs)
    Q = _configs(panda, 1000, 13)
    v = pb.verdicts(Q)
    hit = dist.in_collision_batch(Q)
    assert not np.any((v == Verdict.FREE) & hit)
    assert not np.any((v == Verdict.COLLIDING) & ~hit)
    assert np.mean(v == Verdict.UNKNOWN) < 0.01
    assert (v == Verdict.FREE).sum() > 100 and (v == Verdict.COLLIDING).sum() > 100


# ============================================================================ adversarial
def _world_cores(robot, q):
    """Pinocchio's world end points (2, 3) and radius of every sphere / capsule geometry."""
    out = {}
    for k, (g, M) in enumerate(zip(robot.geom_model.geometryObjects, robot.geometry_placements(q))):
        if type(g.geometry).__name__ not in ("Sphere", "Capsule"):
            continue
        h = getattr(g.geometry, "halfLength", 0.0)
        z = np.asarray(M.rotation)[:, 2]
        out[k] = (M.translation - h * z, M.translation + h * z, g.geometry.radius)
    return out


def _own_pair_bounds(robot, q: np.ndarray, obs: list[Obstacle], geoms: list[int]):
    """(column, lower, upper, coal distance at 1e-10) of the pair of each obstacle j with the
    geometry geoms[j] it was placed for, at configuration q."""
    scene = Scene(tuple(obs))
    dist = _tight(ExactDistance(robot, scene, "coal"))
    b = PrimitiveBounds(robot, scene, dist.pairs).bounds(q[None])
    D = dist.pair_distances(q)
    cols = [k * len(obs) + j for j, k in enumerate(geoms)]
    return [(c, b.lower[0, c], b.upper[0, c], D[c]) for c in cols]


def _frame_with_x(n: np.ndarray) -> tuple[float, float, float, float]:
    """A unit quaternion whose rotation maps the local x axis onto the unit vector n."""
    R = np.zeros((3, 3))
    R[:, 0] = n
    helper = np.eye(3)[int(np.argmin(np.abs(n)))]
    R[:, 1] = np.cross(n, helper) / np.linalg.norm(np.cross(n, helper))
    R[:, 2] = np.cross(R[:, 0], R[:, 1])
    return tuple(pin.Quaternion(R).coeffs())


@pytest.mark.parametrize("delta", [1e-3, 1e-6, 1e-9, 0.0, -1e-6, -1e-3])
def test_capsule_parallel_to_a_box_face(panda, delta):
    """A box face parallel to a Panda capsule's axis at distance delta from its surface: the
    pair's lower bound is delta to 1e-9 (the plane bound is exact there) when delta > 0, -inf when
    touching or overlapping, and its upper bound is negative only when overlapping."""
    q = _configs(panda, 1, 21)[0]
    cores = _world_cores(panda, q)
    rng = np.random.default_rng(22)
    obs, pairs = [], []
    for k, (a, b, r) in cores.items():
        if np.linalg.norm(b - a) == 0:
            continue
        axis = (b - a) / np.linalg.norm(b - a)
        side = np.cross(axis, rng.normal(size=3))
        n = side / np.linalg.norm(side)
        half = (0.01, 1.0, 1.0)
        centre = (a + b) / 2 + n * (r + delta + half[0])
        obs.append(Obstacle(f"face{k}", "box", tuple(2 * np.array(half)), tuple(centre),
                            _frame_with_x(n)))
        pairs.append(k)
    for col, lower, upper, d in _own_pair_bounds(panda, q, obs, pairs):
        assert abs(d - delta) < 1e-8
        if delta > 0:
            assert delta - 1e-9 <= lower <= delta + 1e-12
        else:
            assert lower == -np.inf
        assert (upper < 0) == (delta < 0)
        assert upper >= delta - 1e-12


@pytest.mark.parametrize("delta", [1e-3, 1e-7, 0.0, -1e-4])
def test_capsule_end_on_a_cylinder_rim(panda, delta):
    """A Panda capsule whose end points at a cylinder's rim from outside, at distance delta from
    the rim (the closest feature is the rim circle): lower <= coal (1e-10) and tight to 1e-6,
    -inf in contact, upper < 0 only when overlapping."""
    q = _configs(panda, 1, 23)[0]
    cores = _world_cores(panda, q)
    obs, pairs = [], []
    for k, (a, b, r) in cores.items():
        if np.linalg.norm(b - a) == 0:
            continue
        w = (b - a) / np.linalg.norm(b - a)
        v = np.cross(w, [0.3, 0.5, 0.8])
        v /= np.linalg.norm(v)
        # Rim point P = b + (r + delta) w, with P - b in the rim's normal cone (spanned by the
        # cylinder's axis c and radial direction u at P): c + u = -sqrt(2) w.
        c_axis, u = -(w + v) / math.sqrt(2), -(w - v) / math.sqrt(2)
        radius, half = 0.05, 0.08
        centre = b + (r + delta) * w - half * c_axis - radius * u
        R = np.column_stack([u, np.cross(c_axis, u), c_axis])
        obs.append(Obstacle(f"cyl{k}", "cylinder", (radius, 2 * half), tuple(centre),
                            tuple(pin.Quaternion(R).coeffs())))
        pairs.append(k)
    for col, lower, upper, d in _own_pair_bounds(panda, q, obs, pairs):
        assert lower <= max(d, 0.0) + 1e-9
        if d > 1e-8:
            assert lower >= d - 1e-6
        else:
            assert lower == -np.inf
        assert not (upper < 0 and d > 1e-9)
        if delta < 0:
            assert upper < 0


def _three_link_robot(radii=(0.05, 0.04, 0.03), half=(0.2, 0.0, 0.15), offset=(0.12, 0.12, -0.36)):
    """Three revolute z joints; link 1 and link 3 carry z capsules (parallel at q = 0), link 2 a
    zero-length capsule (a ball): self pairs between links 1 and 3 and between the ball and the
    base capsule."""
    model, gm = pin.Model(), pin.GeometryModel()
    parent = 0
    for i, x in enumerate((0.0, 0.3, 0.3)):
        jid = model.addJoint(parent, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([x, 0, 0])),
                             f"j{i + 1}")
        model.appendBodyToJoint(jid, pin.Inertia.Random(), pin.SE3.Identity())
        shape = coal.Capsule(radii[i], 2 * half[i])
        gm.addGeometryObject(pin.GeometryObject(f"l{i + 1}", jid,
                                                pin.SE3(np.eye(3), np.array([offset[i], 0.0, 0.3])),
                                                shape))
        model.lowerPositionLimit[i], model.upperPositionLimit[i] = -math.pi, math.pi
        parent = jid
    base = pin.GeometryObject("base", 0, pin.SE3(np.eye(3), np.array([0.0, 0.4, 0.3])),
                              coal.Capsule(0.05, 0.3))
    gm.addGeometryObject(base)
    return _finish("three_link", model, gm, None, "test", None, None, True, None)


def test_parallel_self_capsules_and_zero_length_capsules():
    """Parallel self capsules (links 1 and 3 at q = 0), a zero-length capsule and a base
    capsule: exact rational check at q = 0, and lower <= coal, tight, on random configurations."""
    robot = _three_link_robot()
    assert robot.self_pairs  # links 1-3 and the base pairs
    pb0 = PrimitiveBounds(robot, Scene(()))
    assert pb0.supported.all()
    cores = _exact_cores(robot, pb0)
    scene = Scene((Obstacle("slab", "box", (0.2, 0.2, 0.02), (0.42, 0.0, 0.6)),
                   Obstacle("ball", "sphere", (0.05,), (0.25, 0.2, 0.3))))
    checked, _ = _check_exact(robot, scene, np.zeros((1, 3)), lambda i: cores)
    assert checked == len(PrimitiveBounds(robot, scene).pairs)
    dist = _tight(ExactDistance(robot, scene, "coal"))
    pb = PrimitiveBounds(robot, scene, dist.pairs)
    D, L, _ = _check_against(dist, pb, _configs(robot, 500, 31))
    seg = [k for k, p in enumerate(pb.pairs) if p.self_pair or p.b == 1]  # self and ball pairs
    Ds, Ls = D[:, seg], L[:, seg]
    sep = Ds > 0
    assert sep.sum() > 1000 and np.all(Ds[sep] - Ls[sep] < 1e-8)  # segment pairs are exact


# ============================================================================ interface
def test_unsupported_pairs_and_mask(tmp_path, panda):
    """A mesh obstacle's pairs get -inf / +inf and are masked out; the UR5's link hulls and box
    are enclosed (item 5): their pairs with a box are supported, with lower bounds only (upper
    +inf, never a COLLIDING verdict)."""
    ur5 = shared_robot("ur5")
    scene = Scene((Obstacle("b", "box", (0.2, 0.2, 0.2), (0.5, 0.0, 0.3)),
                   Obstacle("m", "mesh", (1.0, 1.0, 1.0), (0.0, 0.5, 0.3),
                            mesh_file=str(tmp_path / "x.stl"))))
    pb = PrimitiveBounds(ur5, scene)
    mesh_cols = [k for k, p in enumerate(pb.pairs) if not p.self_pair and p.b == 1]
    assert not pb.supported[mesh_cols].any() and pb.supported.sum() == len(pb.pairs) - len(mesh_cols)
    Q = _configs(ur5, 200, 1)
    b = pb.bounds(Q)
    assert np.all(b.lower[:, mesh_cols] == -np.inf) and np.all(b.upper == np.inf)
    assert np.isfinite(b.lower).any()
    assert not np.any(pb.verdicts(Q) == Verdict.COLLIDING)
    pb = PrimitiveBounds(panda, scene)
    mesh_cols = [k for k, p in enumerate(pb.pairs) if not p.self_pair and p.b == 1]
    assert not pb.supported[mesh_cols].any() and pb.supported.sum() == len(pb.pairs) - len(mesh_cols)
    b = pb.bounds(_configs(panda, 5, 2))
    assert np.all(b.lower[:, mesh_cols] == -np.inf) and np.all(b.upper[:, mesh_cols] == np.inf)


def test_non_finite_rows_refinement_and_pair_order(panda):
    """NaN / inf rows get -inf / +inf and UNKNOWN; refine_below as a number, (P,) or (m, P)
    gives valid bounds between the unrefined and fully refined ones; a permuted pair list
    permutes the columns; an empty batch is empty."""
    scene = random_primitive_scene(4)
    pb = PrimitiveBounds(panda, scene)
    Q = _configs(panda, 40, 3)
    Q[3, 2] = np.nan
    Q[5, 0] = np.inf
    full, first = pb.lower_bounds(Q), pb.lower_bounds(Q, -np.inf)
    assert np.all(full[[3, 5]] == -np.inf) and np.all(pb.bounds(Q).upper[[3, 5]] == np.inf)
    assert np.all(pb.verdicts(Q)[[3, 5]] == Verdict.UNKNOWN)
    assert np.all(first <= full)
    thr = np.random.default_rng(4).uniform(-0.1, 0.3, size=(Q.shape[0], len(pb.pairs)))
    for rb in (0.05, thr[0], thr):
        mid = pb.lower_bounds(Q, rb)
        assert np.all(first <= mid) and np.all(mid <= full)
    perm = np.random.default_rng(5).permutation(len(pb.pairs))
    pp = PrimitiveBounds(panda, scene, tuple(pb.pairs[k] for k in perm))
    assert np.array_equal(pp.lower_bounds(Q), full[:, perm])
    assert pb.bounds(np.zeros((0, panda.n))).lower.shape == (0, len(pb.pairs))
    assert CONTINUOUS  # the continuous kind is exercised by the kinematics tests
