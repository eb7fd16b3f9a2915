"""The compiled kernels (cspace_ompl/distance/primitive_kernels.py) against the numpy reference
they mirror (cspace_ompl/distance/primitive.py, segment_bounds.py) and against exact oracles.

The kernels are PrimitiveBounds' default evaluation, so the soundness tests of
tests/test_primitive.py (exact rational arithmetic, coal at a 1e-10 tolerance, python-fcl,
adversarial placements) run on them, several for both implementations. Here: the closed forms
one entry at a time (hypothesis, degenerate and parallel cores included) against numpy's and the
exact rational distances; whole evaluations on thousands of random Panda configurations in
primitive and MotionBenchMaker scenes, for every form of refine_below, against the numpy
reference (bounds within 1e-12 m, the same -inf / +inf entries, the same verdicts) and against
coal and python-fcl; touching obstacles, NaN and inf rows, empty batches; the numpy fallback.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from cspace_ompl.attached import fit_robot
from cspace_ompl.distance import ExactDistance
from cspace_ompl.distance import primitive
from cspace_ompl.distance.primitive import SEARCH_STEPS, PrimitiveBounds, Verdict
from cspace_ompl.distance.segment_bounds import SETTLE_GAP, box_bounds, cylinder_bounds, \
    segment_pair
from cspace_ompl.errors import ConfigError
from cspace_ompl.scene import Scene

from cspace_ompl.robot import load_robot

from test_primitive import (MBM_SETS, ROBOTS, _configs, _exact_cores, _fr, _tight, _touching_obstacles,
                            exact_segment_box_sq, exact_segment_segment_sq, mbm_scene,
                            random_primitive_scene, shared_robot)

K = pytest.importorskip("cspace_ompl.distance.primitive_kernels")

#: Largest |kernel - numpy| [m] allowed for a bound: the two differ only in summation order.
AGREE = 1e-12


@pytest.fixture
def panda():
    return shared_robot("panda_collision")


def _scene(which: str) -> Scene:
    return random_primitive_scene(int(which[4:])) if which.startswith("own") else mbm_scene(which)


def _pair(robot, scene, pairs=None) -> tuple[PrimitiveBounds, PrimitiveBounds]:
    """(numpy reference, kernels) for the same robot, scene and pairs."""
    ref = PrimitiveBounds(robot, scene, pairs, compiled=False)
    ker = PrimitiveBounds(robot, scene, pairs, compiled=True)
    assert ker.compiled and not ref.compiled
    return ref, ker


def assert_agree(a: np.ndarray, b: np.ndarray, what: str) -> None:
    """Same shape, the same non-finite entries (value and sign), finite ones within AGREE. A bound
    that rounding leaves just above 0 in one and not in the other (then -inf) is accepted only
    when it is below AGREE."""
    assert a.shape == b.shape
    fa, fb = np.isfinite(a), np.isfinite(b)
    both = fa & fb
    assert np.all(np.abs(a[both] - b[both]) <= AGREE), (what, np.max(np.abs(a[both] - b[both])))
    one = fa != fb
    assert np.all(np.where(fa, a, b)[one] <= AGREE), what
    assert np.array_equal(a[~fa & ~fb], b[~fa & ~fb]), what


# ============================================================================ closed forms
_coord = st.floats(-2.0, 2.0, allow_nan=False, allow_infinity=False)
_axis = st.floats(-0.5, 0.5, allow_nan=False)
_half = st.floats(1e-3, 1.0, allow_nan=False)
_flat = st.sampled_from(["none", "x", "xy", "xyz", "face"])


def _shape(c, a, flat: str):
    """The core (c, a) made degenerate: axis components zeroed (parallel to a face or an axis,
    or a point), or lying on the z face plane of a unit-height body."""
    c, a = list(c), list(a)
    for k, name in enumerate("xyz"):
        if name in flat and flat != "face":
            a[k] = 0.0
    if flat == "face":
        c[2], a[2] = 0.5, 0.0
    return tuple(float(x) for x in c), tuple(float(x) for x in a)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(c=st.tuples(_coord, _coord, _coord), a=st.tuples(_axis, _axis, _axis),
       e=st.tuples(_half, _half, _half), flat=_flat, cyl=st.booleans())
def test_core_bounds_match_numpy_and_the_exact_box_distance(c, a, e, flat, cyl):
    """The kernel's segment-against-box and segment-against-cylinder bounds equal numpy's
    box_bounds / cylinder_bounds within 1e-12 (relative to the coordinates), including cores
    parallel to faces and axes, points, and cores on a face plane; for boxes lower <= the exact
    rational distance <= upper and exact - lower < 1e-9."""
    c, a = _shape(c, a, flat)
    e = (0.5, 0.5, 0.5) if flat == "face" else e
    par = (e[0], e[0], e[2]) if cyl else e
    lo, up = K._core_bounds(cyl, c, a, par, SEARCH_STEPS, SETTLE_GAP)
    c3, a3, p3 = (np.array(v, dtype=np.float64)[:, None] for v in (c, a, par))
    if cyl:
        lo_n, up_n = cylinder_bounds(c3, a3, p3, SEARCH_STEPS)
    else:
        lo_n, up_n = box_bounds(c3, a3, p3)
    scale = 1e-12 * (1 + sum(map(abs, c + a + par)))
    assert abs(lo - lo_n[0]) <= scale and abs(up - up_n[0]) <= scale
    if not cyl:
        exact = math.sqrt(exact_segment_box_sq(_fr(c3[:, 0] - a3[:, 0]), _fr(c3[:, 0] + a3[:, 0]),
                                               _fr(p3[:, 0])))
        assert exact - 1e-9 <= lo <= exact + scale
        assert up >= exact - scale


@settings(max_examples=200, deadline=None, derandomize=True)
@given(c1=st.tuples(_coord, _coord, _coord), a1=st.tuples(_coord, _coord, _coord),
       c2=st.tuples(_coord, _coord, _coord), a2=st.tuples(_coord, _coord, _coord),
       degenerate=st.sampled_from(["none", "point1", "point2", "parallel", "both"]))
@example(c1=(1.6274925778461569, 0.0, 2.8352320322537526e-06), a1=(0.0, 1.0, 0.0),
         c2=(0.0, 1.0, 0.0), a2=(1.75, -2.0, 1e-09), degenerate="none")
def test_segment_pair_matches_numpy_and_the_exact_distance(c1, a1, c2, a2, degenerate):
    """Segment pairs (self pairs, obstacle spheres and capsules): lower <= the exact rational
    distance <= upper, for points, parallel and general segments; the kernel's upper bound
    equals numpy's within 1e-12, its lower bound within 1e-9 (segments a hair from parallel and
    from touching, as in the example, round differently in the two: both stay sound)."""
    if degenerate in ("point1", "both"):
        a1 = (0.0, 0.0, 0.0)
    if degenerate in ("point2", "both"):
        a2 = (0.0, 0.0, 0.0)
    if degenerate == "parallel":
        a2 = tuple(-0.5 * x for x in a1)
    lo, up = K._segment_pair(c1, a1, c2, a2)
    v = [np.array(x, dtype=np.float64) for x in (c1, a1, c2, a2)]
    lo_n, up_n = segment_pair(*(x[:, None] for x in v))
    scale = 1e-12 * (1 + float(np.abs(np.concatenate(v)).sum()))
    assert abs(lo - lo_n[0]) <= 1e3 * scale and abs(up - up_n[0]) <= scale
    exact = math.sqrt(exact_segment_segment_sq(_fr(v[0] - v[1]), _fr(v[0] + v[1]),
                                               _fr(v[2] - v[3]), _fr(v[2] + v[3])))
    assert lo <= exact + scale and up >= exact - scale


# ============================================================================ whole evaluations
def _thresholds(rng: np.random.Generator, m: int, P: int) -> list:
    """Every form of refine_below: numbers (all, near, none, verdict level), (P,), (m, P)."""
    return [np.inf, 0.05, -np.inf, 0.0, rng.uniform(-0.1, 0.3, P),
            rng.uniform(-0.1, 0.3, (m, P))]


@pytest.mark.parametrize("which", ["own-0", MBM_SETS[0], "bookshelf_small"])
def test_kernels_equal_the_numpy_reference(panda, which):
    """500 random configurations (plus NaN, inf and far-out rows): lower and upper bounds of
    the kernels equal numpy's for every form of refine_below, and so do the verdicts."""
    scene = _scene(which)
    robot = fit_robot(panda, scene)
    ref, ker = _pair(robot, scene)
    rng = np.random.default_rng(41)
    Q = _configs(robot, 500, 42)
    Q[7, 3], Q[8, 0], Q[9] = np.nan, -np.inf, 1e3  # non-finite rows, and angles far outside
    for rb in _thresholds(rng, Q.shape[0], len(ref.pairs)):
        a, b = ref.bounds(Q, rb), ker.bounds(Q, rb)
        assert_agree(a.lower, b.lower, f"lower, refine_below {np.shape(rb)}")
        assert_agree(a.upper, b.upper, f"upper, refine_below {np.shape(rb)}")
        assert np.array_equal(ker.lower_bounds(Q, rb), b.lower)
    assert np.all(ker.bounds(Q).lower[[7, 8]] == -np.inf)
    v_ref, v_ker = ref.verdicts(Q), ker.verdicts(Q)
    assert np.array_equal(v_ref, v_ker)
    assert (v_ker == Verdict.FREE).sum() > 20 and (v_ker == Verdict.COLLIDING).sum() > 20


@pytest.mark.parametrize("spec", ["panda_collision", f"{ROBOTS}/disk.yaml"])
def test_allowance_equals_the_reference(spec):
    """The kernel's floating-point allowance (primitive.py, item 4: 4 delta + EVAL_ULPS eps
    (1 + M)) is numpy's, term for term, prismatic offsets far outside the limits included; the
    exact-arithmetic tests of tests/test_primitive.py (which run on the kernels) fail without
    it, this one says which term went missing."""
    robot = shared_robot(spec) if spec == "panda_collision" else load_robot(spec)
    scene = random_primitive_scene(8)
    ker = PrimitiveBounds(robot, scene, compiled=True)
    Q = _configs(robot, 50, 51) * np.linspace(1.0, 1e4, 50)[:, None]
    want = ker._allowance(Q)
    ftab = ker._ftab
    reach0, k_fk, k_eval, mag = ftab[0], ftab[1], ftab[2], ftab[3]
    prism = np.flatnonzero(ker.fk._prismatic)
    got = np.array([K._allowance(q, prism, reach0, k_fk, k_eval, mag) for q in Q])
    assert np.allclose(got, want, rtol=1e-14, atol=0.0)
    assert np.isnan(K._allowance(np.full(robot.n, np.nan), prism, reach0, k_fk, k_eval, mag))


@pytest.mark.parametrize("which", ["own-1", *MBM_SETS])
def test_kernel_bounds_below_coal(panda, which):
    """1000 random configurations against coal at GJK tolerance 1e-10: lower <= coal + 1e-8
    (every pair, fully refined and at a 0.05 m threshold), no lower bound where coal finds
    contact, upper < 0 only where it does and >= the distance elsewhere; verdicts: FREE only
    where coal's collision check finds nothing, COLLIDING only where it finds a collision."""
    scene = _scene(which)
    robot = fit_robot(panda, scene)
    dist = _tight(ExactDistance(robot, scene, "coal"))
    ker = PrimitiveBounds(robot, scene, dist.pairs, compiled=True)
    Q = _configs(robot, 1000, 43)
    D = dist.pair_distances_batch(Q)
    for rb in (np.inf, 0.05):
        b = ker.bounds(Q, rb)
        assert np.all(b.lower <= np.maximum(D, 0.0) + 1e-8)
        assert not np.any(np.isfinite(b.lower) & (D < -1e-8))
        assert not np.any((b.upper < 0) & (D > 1e-8))
        sep = D > 1e-8
        assert np.all(b.upper[sep] >= D[sep] - 1e-8)
    v = ker.verdicts(Q)
    hit = dist.in_collision_batch(Q)
    assert not np.any((v == Verdict.FREE) & hit)
    assert not np.any((v == Verdict.COLLIDING) & ~hit)


@pytest.mark.parametrize("which", ["own-2", MBM_SETS[1]])
def test_kernel_bounds_against_fcl(panda, which):
    """python-fcl as a second library (as tests/test_primitive.py uses it, its raw GJK values
    for the lower bounds and the backend's certified values for the upper ones), 100
    configurations."""
    scene = _scene(which)
    robot = fit_robot(panda, scene)
    dist = ExactDistance(robot, scene, "fcl")
    tol = dist.tolerance + 1e-8
    ker = PrimitiveBounds(robot, scene, dist.pairs, compiled=True)
    Q = _configs(robot, 100, 44)
    D = dist.pair_distances_batch(Q)
    raw = np.array([dist.backend.raw_pair_distances(q) for q in Q])
    b = ker.bounds(Q)
    assert np.all(b.lower <= np.maximum(raw, 0.0) + 1e-8)
    assert not np.any(np.isfinite(b.lower) & (D <= 0.0))
    assert not np.any((b.upper < 0) & (D > tol))
    sep = D > tol
    assert sep.sum() > 5000 and np.all(b.upper[sep] >= D[sep] - tol)


def test_touching_obstacles_and_permuted_pairs(panda):
    """Obstacles touching, overlapping or clearing exact core surfaces by 1e-12 ... 1e-3 m
    (configuration 0, where the kinematics is exact, and random configurations), with the pair
    list permuted: kernels and numpy agree entry by entry, verdicts too."""
    cores = _exact_cores(panda, PrimitiveBounds(panda, Scene(())))
    scene = Scene(tuple(_touching_obstacles(cores, np.random.default_rng(45), 45)))
    pairs = PrimitiveBounds(panda, scene).pairs
    perm = np.random.default_rng(46).permutation(len(pairs))
    ref, ker = _pair(panda, scene, tuple(pairs[k] for k in perm))
    Q = np.vstack([np.zeros((1, panda.n)), _configs(panda, 300, 47)])
    for rb in (np.inf, 0.0):
        a, b = ref.bounds(Q, rb), ker.bounds(Q, rb)
        assert_agree(a.lower, b.lower, "lower")
        assert_agree(a.upper, b.upper, "upper")
    assert np.array_equal(ref.verdicts(Q), ker.verdicts(Q))


def test_empty_batches_unsupported_pairs_and_no_pairs(panda, tmp_path):
    """An empty batch, a scene whose pairs are all unsupported (a mesh obstacle, UR5 meshes) and
    a pair list with no pairs give what numpy gives."""
    ur5 = shared_robot("ur5")
    mesh = Scene((primitive_obstacle("m", "mesh", tmp_path),))
    for robot, scene, pairs in ((panda, random_primitive_scene(3), None), (ur5, mesh, None),
                                (panda, Scene(()), ())):
        ref, ker = _pair(robot, scene, pairs)
        for Q in (np.zeros((0, robot.n)), _configs(robot, 5, 48)):
            a, b = ref.bounds(Q), ker.bounds(Q)
            assert_agree(a.lower, b.lower, "lower")
            assert_agree(a.upper, b.upper, "upper")
            assert np.array_equal(ref.verdicts(Q), ker.verdicts(Q))


def primitive_obstacle(name: str, kind: str, tmp_path):
    from cspace_ompl.scene import Obstacle

    return Obstacle(name, kind, (1.0, 1.0, 1.0), (0.0, 0.5, 0.3),
                    mesh_file=str(tmp_path / "x.stl"))


def test_inputs_of_any_layout(panda):
    """Q as a list, a Fortran-ordered or read-only array, or a float32 array; refine_below as an
    int, a (1, P) or (m, 1) array: the same bounds as a C-ordered float64 batch."""
    scene = random_primitive_scene(6)
    ker = PrimitiveBounds(panda, scene, compiled=True)
    Q = _configs(panda, 20, 49)
    want = ker.bounds(Q, 0.05)
    ro = Q.copy()
    ro.flags.writeable = False
    for X in (Q.tolist(), np.asfortranarray(Q), ro, Q.T.copy().T):
        assert np.array_equal(ker.bounds(X, 0.05).lower, want.lower)
    P = len(ker.pairs)
    assert np.array_equal(ker.lower_bounds(Q, 0), ker.lower_bounds(Q, 0.0))
    assert np.array_equal(ker.lower_bounds(Q, np.full((1, P), 0.05)), want.lower)
    assert np.array_equal(ker.lower_bounds(Q, np.full((Q.shape[0], 1), 0.05)), want.lower)
    ref = PrimitiveBounds(panda, scene, compiled=False)
    assert_agree(ref.lower_bounds(Q.astype(np.float32)), ker.lower_bounds(Q.astype(np.float32)),
                 "float32")


def test_fallback_without_numba(panda, monkeypatch):
    """Without an importable numba the numpy evaluation serves (compiled False), and asking for
    the kernels explicitly is a ConfigError naming the field."""
    monkeypatch.setattr(primitive, "compiled_kernels", lambda: None)
    scene = random_primitive_scene(7)
    pb = PrimitiveBounds(panda, scene)
    assert not pb.compiled
    assert pb.bounds(_configs(panda, 3, 50)).lower.shape == (3, len(pb.pairs))
    with pytest.raises(ConfigError, match="compiled"):
        PrimitiveBounds(panda, scene, compiled=True)
