"""OMPL adapters: spaces and converters, checkers, motion validators, the drop-in install()."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ompl import base as ob, geometric as og

import cspace_ompl.ompl as cso
from cspace_ompl.bounds import DisplacementBound
from cspace_ompl.distance import ExactDistance
from cspace_ompl.maps.cells import Certifier
from cspace_ompl.maps.grid import UniformGrid
from cspace_ompl.maps.tree import CellTree
from cspace_ompl.ompl.motion import (CertifiedMotionValidator, DiscreteMotionValidator,
                                     MapWalkValidator, bisection_order)
from cspace_ompl.ompl.spaces import make_converters, make_space
from cspace_ompl.ompl.validity import ExactChecker, InnerChecker, make_checker
from cspace_ompl.problem import load_problem
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import PLANAR_HALF_HEIGHT, Obstacle, Scene
from cspace_ompl.segment import ompl_max_extent, ompl_metric


@pytest.fixture(scope="module")
def seed():
    return load_problem("configs/problems/seed_2r.yaml")


@pytest.fixture(scope="module")
def seed_grid(seed):
    dist = ExactDistance(seed.robot, seed.scene, "planar")
    bound = DisplacementBound.build(seed.robot, dist.pairs, "link")
    return UniformGrid.build(Certifier(dist, bound), 64)


def _si(robot):
    space = make_space(robot)
    ss = og.SimpleSetup(space)
    return space, ss, ss.getSpaceInformation()


def test_spaces_layout_and_metric():
    arm = load_robot("configs/robots/planar_2r.yaml")  # continuous joints: compound of SO2
    three = load_robot("configs/robots/planar_3r.yaml")  # bounded joints: RealVector
    rng = np.random.default_rng(0)
    for robot, compound in ((arm, True), (three, False)):
        space = make_space(robot)
        assert space.isCompound() == compound and space.getDimension() == robot.n
        assert space.getMaximumExtent() == pytest.approx(ompl_max_extent(robot))
        read, write = make_converters(robot)
        a, b = space.allocState(), space.allocState()
        for _ in range(10):
            qa = rng.uniform(robot.lower, robot.upper)
            qb = rng.uniform(robot.lower, robot.upper)
            write(qa.tolist(), a)
            write(qb.tolist(), b)
            assert read(a) == pytest.approx(qa.tolist())
            assert space.distance(a, b) == pytest.approx(ompl_metric(robot, robot.difference(qa, qb)))


def test_so2_interpolation_matches_short_way():
    arm = load_robot("configs/robots/planar_2r.yaml")
    space = make_space(arm)
    read, write = make_converters(arm)
    a, b, m = space.allocState(), space.allocState(), space.allocState()
    write([3.0, -0.2], a)
    write([-3.0, 0.2], b)
    space.interpolate(a, b, 0.25, m)
    expect = arm.wrap(np.array([3.0, -0.2]) + 0.25 * arm.difference([3.0, -0.2], [-3.0, 0.2]))
    assert read(m) == pytest.approx(expect.tolist())


def test_grid_checkers_agree_with_the_map(seed, seed_grid):
    space, ss, si = _si(seed.robot)
    read, write = make_converters(seed.robot)
    inner = make_checker(si, "inner", cmap=seed_grid)
    outer = make_checker(si, "outer", cmap=seed_grid)
    generic = InnerChecker(si, seed_grid)
    lookup = seed_grid.point_lookup(refine=False)
    assert type(inner) is InnerChecker and lookup is seed_grid.point_lookup(refine=True)
    rng = np.random.default_rng(1)
    st = space.allocState()
    for q in rng.uniform(-math.pi, math.pi, (400, 2)):
        write(q.tolist(), st)
        lab = int(seed_grid.label(q))
        assert inner.isValid(st) == (lab == 1) == generic.isValid(st)
        assert outer.isValid(st) == (lab != 2)
    assert inner.calls == 400 and outer.calls == 400 and generic.calls == 400
    # Certified free states really are free; the clearance is a lower bound on the distance.
    dist = ExactDistance(seed.robot, seed.scene, "planar")
    for q in rng.uniform(-math.pi, math.pi, (100, 2)):
        write(q.tolist(), st)
        if inner.isValid(st):
            assert not dist.in_collision(q)
            assert 0.0 < inner.clearance(st) <= dist.distance(q)


def test_exact_and_lazy_tree_checkers(seed):
    space, ss, si = _si(seed.robot)
    dist = ExactDistance(seed.robot, seed.scene, "planar")
    bound = DisplacementBound.build(seed.robot, dist.pairs, "link")
    exact = ExactChecker(si, dist)
    tree = CellTree.lazy(Certifier(ExactDistance(seed.robot, seed.scene, "planar"), bound),
                         r_min=0.01)
    lazy = make_checker(si, "inner", cmap=tree)
    read, write = make_converters(seed.robot)
    st = space.allocState()
    rng = np.random.default_rng(2)
    for q in rng.uniform(-math.pi, math.pi, (60, 2)):
        write(q.tolist(), st)
        free = not dist.in_collision(q)
        assert exact.isValid(st) == free
        if lazy.isValid(st):
            assert free  # inner never accepts a colliding state
    assert tree.queries > 0 and exact.calls == 60


def _plate():
    H = 2 * PLANAR_HALF_HEIGHT
    arm = load_robot("configs/robots/planar_2r.yaml")
    scene = Scene((Obstacle("plate", "box", (0.3, 0.002, H), (1.45, 0.02, 0.0)),), planar=True)
    return arm, scene


def test_motion_validators_on_a_thin_plate():
    arm, scene = _plate()
    space, ss, si = _si(arm)
    dist = ExactDistance(arm, scene, "planar")
    bound = DisplacementBound.build(arm, dist.pairs, "link")
    checker = ExactChecker(si, dist)
    ss.setStateValidityChecker(checker)
    cert = CertifiedMotionValidator(si, dist, bound, approx="exact")
    disc = DiscreteMotionValidator(si, arm, resolution=0.05, state_valid=checker.valid_q)
    disc_ompl = DiscreteMotionValidator(si, arm, fraction=0.01)  # through si.isValid
    read, write = make_converters(arm)
    a, b = space.allocState(), space.allocState()
    write([-0.5, 0.0], a)
    write([0.5, 0.0], b)
    assert not cert.checkMotion(a, b)
    assert cert.last.collision_at is not None and dist.in_collision(cert.last.collision_at)
    assert disc.checkMotion(a, b) and disc_ompl.checkMotion(a, b)  # the baseline misses it
    assert cert.checks == 1 and cert.valid == 0 and cert.queries == cert.last.queries > 2
    assert disc.queries == 20  # the end state, then 19 interior states
    write([0.2, 0.0], a)
    write([0.6, 0.1], b)
    assert cert.checkMotion(a, b) and cert.valid == 1


def test_map_walk_and_inner_end_state(seed, seed_grid):
    space, ss, si = _si(seed.robot)
    dist = ExactDistance(seed.robot, seed.scene, "planar")
    bound = DisplacementBound.build(seed.robot, dist.pairs, "link")
    checker = make_checker(si, "inner", cmap=seed_grid)
    walk = MapWalkValidator(si, seed_grid, approx="inner")
    cert = CertifiedMotionValidator(si, dist, bound, approx="inner", cmap=seed_grid,
                                    state_valid=checker.valid_q)
    read, write = make_converters(seed.robot)
    a, b = space.allocState(), space.allocState()
    rng = np.random.default_rng(4)
    agree = 0
    for _ in range(40):
        qa = rng.uniform(-math.pi, math.pi, 2)
        qb = seed.robot.wrap(qa + rng.uniform(-0.5, 0.5, 2))
        write(qa.tolist(), a)
        write(qb.tolist(), b)
        w = walk.checkMotion(a, b)
        c = cert.checkMotion(a, b)
        if w:
            assert c  # a walk inside FREE cells is certified without queries
            agree += 1
        if c:
            assert checker.valid_q(qb)  # inner motions end inside the inner approximation
    assert agree > 0 and cert.walk_hits == agree


def test_bisection_order_is_omplish():
    assert bisection_order(5) == [2, 1, 3, 4]
    assert sorted(bisection_order(17)) == list(range(1, 17))
    assert bisection_order(1) == []


def test_install_refuses_realvector_for_continuous_joints(seed):
    from cspace_ompl.errors import PlanningError

    space = ob.RealVectorStateSpace(2)
    b = ob.RealVectorBounds(2)
    b.setLow(-math.pi)
    b.setHigh(math.pi)
    space.setBounds(b)
    with pytest.raises(PlanningError, match="continuous joints"):
        cso.install(og.SimpleSetup(space), seed)
