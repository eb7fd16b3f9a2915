"""Tolerances that scale with the coordinates (cspace_ompl/distance/tolerances.py).

The oracle is exact rational arithmetic (fractions): the signed distance of a disk to a box given
by its min/max corners, squared, so that no square root is taken.
"""

from __future__ import annotations

import math
from fractions import Fraction as Fr

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from cspace_ompl.bounds import DisplacementBound
from cspace_ompl.distance import ExactDistance
from cspace_ompl.distance.tolerances import ROUNDING, pair_bounds
from cspace_ompl.errors import ConfigError
from cspace_ompl.maps.cells import Label, make_certifier
from cspace_ompl.maps.covering import SampleCovering
from cspace_ompl.maps.tree import CellTree
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import parse_scene
from cspace_ompl.segment import certify_segment

BACKENDS = ("planar", "coal", "fcl")
X0 = 2.0 ** 26


def disk(tmp_path, x0: float, y0: float, span: float = 10.0, radius: float = 0.1):
    path = tmp_path / "disk.yaml"
    path.write_text(f"type: disk\nradius: {radius!r}\n"
                    f"bounds: [[{x0!r}, {x0 + span!r}], [{y0!r}, {y0 + span!r}]]\n")
    return load_robot(path)


def boxes(*corners) -> object:
    """A 2-D scene of boxes given by (min, max) corners, as a scene file gives them."""
    return parse_scene({"obstacles": [{"name": f"b{k}", "type": "box", "min": list(lo),
                                       "max": list(hi)} for k, (lo, hi) in enumerate(corners)]})


def exact_clear(q, r, lo, hi) -> Fr:
    """sign-carrying squared test: returns dist(centre, box)^2 as a Fraction (0 inside)."""
    dx = max(Fr(lo[0]) - Fr(q[0]), Fr(0), Fr(q[0]) - Fr(hi[0]))
    dy = max(Fr(lo[1]) - Fr(q[1]), Fr(0), Fr(q[1]) - Fr(hi[1]))
    return dx * dx + dy * dy


def certified_free_is_true(D: float, tol: float, q, r, lo, hi) -> bool:
    """(S): D - tol <= the true distance |centre - box| - r, checked exactly (squares)."""
    lower = Fr(D) - Fr(tol)
    if lower <= 0:
        return True
    return (lower + Fr(r)) ** 2 <= exact_clear(q, r, lo, hi)


# ====================================================================== the reproduction
#: A disk of radius 0.1 m at x ~ 2^26 m 6e-9 m into a box given by min/max: the stored centre
#: (min + max) / 2 rounds by 7.45e-9 m, and the planar backend said +1.5e-9 m.
CASE_LO, CASE_HI = (67108868.07207981, 4.0), (67108870.93343331, 6.0)
CASE_Q = (67108867.97207981, 5.0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_penetration_far_from_the_origin_is_never_free(tmp_path, backend):
    robot = disk(tmp_path, X0, 0.0, radius=0.1)
    scene = boxes((CASE_LO, CASE_HI))
    q = np.array(CASE_Q)
    assert Fr(CASE_LO[0]) - Fr(q[0]) - Fr(0.1) < 0  # a true penetration (exact)
    dist = ExactDistance(robot, scene, backend)
    D = dist.pair_distances(q)[0]
    tol = dist.pair_tolerance[0]
    assert D - tol <= 0.0
    assert certified_free_is_true(D, tol, q, 0.1, CASE_LO, CASE_HI)
    cert = make_certifier(robot, scene, "link", backend, dist)
    assert SampleCovering.lazy(cert).query_or_add(q) != Label.FREE
    assert CellTree.lazy(cert, r_min=0.01).query_or_add(q) != Label.FREE
    bound = DisplacementBound.build(robot, dist.pairs, "link")
    assert not certify_segment(dist, bound, q, q + np.array([0.0, 1e-3])).certified


def test_tolerance_grows_with_the_coordinates(tmp_path):
    near = ExactDistance(disk(tmp_path, 0.0, 0.0), boxes(((4.0, 4.0), (5.0, 6.0))), "planar")
    far = ExactDistance(disk(tmp_path, X0, 0.0), boxes(((X0 + 4, 4.0), (X0 + 5, 6.0))), "planar")
    assert near.tolerance < 1.1e-9
    assert far.tolerance > ROUNDING * X0
    # The span (translation-invariant) does not grow; the magnitude does.
    b_near = pair_bounds(near.robot, near.scene, near.pairs)
    b_far = pair_bounds(far.robot, far.scene, far.pairs)
    assert abs(b_far.span[0] - b_near.span[0]) < 1e-6
    assert b_far.magnitude[0] > X0


def test_lazy_tree_refuses_an_r_min_the_coordinates_cannot_resolve(tmp_path):
    """The issue's second case: a lazy tree with r_min = 1e-9 at x ~ 2^26 did not return within
    100 s (a box 1.5e-8 m wide has a midpoint equal to one of its ends)."""
    robot = disk(tmp_path, X0, 0.0, radius=0.1)
    scene = boxes((CASE_LO, CASE_HI))
    cert = make_certifier(robot, scene, "link", "planar")
    with pytest.raises(ConfigError, match="r_min"):
        CellTree.lazy(cert, r_min=1e-9)
    tree = CellTree.lazy(cert, r_min=1e-4)
    assert tree.query_or_add(np.array(CASE_Q)) != Label.FREE  # returns, and is sound


def test_scale_without_room_is_refused(tmp_path):
    far = 1e13
    with pytest.raises(ConfigError, match="no room"):
        ExactDistance(disk(tmp_path, far, 0.0), boxes(((far + 4, 4.0), (far + 5, 6.0))), "planar")


# ====================================================================== hypothesis
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow],
          phases=[Phase.explicit, Phase.reuse, Phase.generate])
@given(exponent=st.floats(3.0, 8.0), data=st.data(), backend=st.sampled_from(BACKENDS))
def test_hypothesis_translated_scenes_certify_nothing_that_collides(tmp_path_factory, exponent,
                                                                    data, backend):
    """A disk scene translated to 1e3 .. 1e8 m: every pair distance keeps (S) exactly, and the
    FREE balls of a lazy covering and the FREE leaves of a lazy tree, probed at their centres,
    corners and random points, hold no configuration the exact oracle finds colliding."""
    X = float(10.0 ** exponent)
    robot = disk(tmp_path_factory.mktemp("disk"), X, X, radius=0.25)
    corners = []
    for k in range(data.draw(st.integers(1, 3))):
        x = X + data.draw(st.floats(1.0, 8.0))
        y = X + data.draw(st.floats(1.0, 8.0))
        w = data.draw(st.floats(0.05, 1.5))
        h = data.draw(st.floats(0.05, 1.5))
        corners.append(((x, y), (float(x + w), float(y + h))))
    scene = boxes(*corners)
    dist = ExactDistance(robot, scene, backend)
    rng = np.random.default_rng(int(exponent * 1000))
    Q = rng.uniform(robot.lower, robot.upper, (60, 2))
    D = dist.pair_distances_batch(Q)
    tol = dist.pair_tolerance

    def free(q) -> bool:
        return all(exact_clear(q, 0.25, lo, hi) > Fr(0.25) ** 2 for lo, hi in corners)

    for q, row in zip(Q, D):
        for k, (lo, hi) in enumerate(corners):
            assert certified_free_is_true(row[k], tol[k], q, 0.25, lo, hi)
    cert = make_certifier(robot, scene, "link", backend, dist)
    cov = SampleCovering.lazy(cert)
    tree = CellTree.lazy(cert, r_min=0.05)
    for q in Q[:30]:
        cov.query_or_add(q)
        tree.query_or_add(q)
    C, R, L, _ = cov.balls()
    W = cov.ball_weights()
    for i in np.flatnonzero(L == Label.FREE):
        steps = np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1]]) * 0.999
        pts = C[i] + steps * R[i] / W[i]
        pts = np.vstack([pts, C[i] + rng.uniform(-0.5, 0.5, (3, 2)) * R[i] / W[i]])
        for p in np.clip(pts, robot.lower, robot.upper):
            assert free(p)
    lo, hi, lab = tree.leaves()
    for k in np.flatnonzero(lab == Label.FREE):
        for p in ([lo[k, 0], lo[k, 1]], [lo[k, 0], hi[k, 1]], [hi[k, 0], lo[k, 1]],
                  [hi[k, 0], hi[k, 1]], 0.5 * (lo[k] + hi[k])):
            assert free(p)


ARM_URDF = """<?xml version="1.0"?>
<robot name="far_arm">
  <link name="world"/>
  <link name="base"/>
  <joint name="mount" type="fixed"><parent link="world"/><child link="base"/>
    <origin xyz="{x} {y} 0"/></joint>
  <link name="l1"><collision><origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
    <geometry><cylinder radius="0.05" length="0.5"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-3.14" upper="3.14" effort="1" velocity="1"/></joint>
  <link name="l2"><collision><origin xyz="0.2 0 0"/>
    <geometry><box size="0.4 0.08 0.08"/></geometry></collision></link>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14" effort="1" velocity="1"/></joint>
</robot>
"""


@pytest.mark.parametrize("backend", ["coal", "fcl"])
@pytest.mark.parametrize("X", [1e3, 1e6, 1e8])
def test_a_3d_arm_far_from_the_origin_keeps_its_distances_within_tolerance(tmp_path, backend, X):
    """The same arm and boxes at the origin (reference) and translated by X: the far distances
    minus their tolerances never exceed the reference distances plus theirs."""
    for name, x in (("near", 0.0), ("far", X)):
        (tmp_path / f"{name}.urdf").write_text(ARM_URDF.format(x=repr(x), y=repr(x)))
    near, far = (load_robot(tmp_path / f"{n}.urdf", self_collision=False) for n in ("near", "far"))
    obs = [((0.6, 0.1), (0.9, 0.4)), ((-0.7, -0.5), (-0.4, -0.2))]

    def scene(x):
        return parse_scene({"obstacles": [
            {"name": f"b{k}", "type": "box", "size": [hi[0] - lo[0], hi[1] - lo[1], 0.5],
             "position": [x + (lo[0] + hi[0]) / 2, x + (lo[1] + hi[1]) / 2, 0.0]}
            for k, (lo, hi) in enumerate(obs)]})

    dn = ExactDistance(near, scene(0.0), backend)
    df = ExactDistance(far, scene(X), backend)
    Q = np.random.default_rng(1).uniform(near.lower, near.upper, (200, near.n))
    Dn, Df = dn.pair_distances_batch(Q), df.pair_distances_batch(Q)
    assert np.all(Df - df.pair_tolerance <= Dn + dn.pair_tolerance)
    assert np.all(df.pair_tolerance >= ROUNDING * X)


@pytest.mark.parametrize("name", ["panda_table_shelf", "ur5_shelf"])
def test_pair_spans_and_magnitudes_hold_at_sampled_configurations(name):
    """S_p bounds the distance of pair p's bodies and M_p the norm of their world points at every
    configuration within the limits (tolerances.pair_bounds): checked against coal's distances and
    against the bodies' own placements at 300 random configurations and the limits' corners, and
    tight enough to matter (some pair comes within a factor 3 of its span)."""
    import pinocchio as pin

    from cspace_ompl.examples import resolve_problem
    from cspace_ompl.problem import load_problem

    p = load_problem(resolve_problem(name))
    exact = ExactDistance(p.robot, p.scene, "coal")
    robot = p.robot
    rng = np.random.default_rng(0)
    Q = rng.uniform(robot.lower, robot.upper, size=(300, robot.n))
    Q = np.vstack([Q, robot.lower, robot.upper])
    solids = [g.geometry for g in robot.solid_geometry().geometryObjects]
    b = pair_bounds(robot, p.scene, exact.pairs, solids)
    D = exact.pair_distances_batch(Q)
    assert np.all(D <= b.span[None, :] + 1e-9)
    assert np.max(D / b.span[None, :]) > 1 / 3
    # Magnitudes: the bodies' frame origins (points of their bounding balls) stay within M_p.
    data = robot.model.createData()
    gd = pin.GeometryData(robot.geom_model)
    reach = np.zeros(len(exact.pairs))
    for q in Q:
        pin.framesForwardKinematics(robot.model, data, robot.to_pin(q))
        pin.updateGeometryPlacements(robot.model, data, robot.geom_model, gd)
        norms = [float(np.linalg.norm(gd.oMg[g].translation)) for g in range(len(solids))]
        for k, pair in enumerate(exact.pairs):
            reach[k] = max(reach[k], norms[pair.a])
    assert np.all(reach <= b.magnitude + 1e-9)
