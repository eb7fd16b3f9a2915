"""The planning filter (cspace_ompl/distance/filters.py) and the closed forms' lower-bound source
on small batches (cspace_ompl/distance/lower.py), against coal's exact collision checks."""

from __future__ import annotations

import numpy as np
import pytest

from cspace_ompl.attached import fit_robot
from cspace_ompl.distance import ExactDistance
from cspace_ompl.distance.filters import VerdictFilter, collision_filter
from cspace_ompl.distance.lower import PrimitiveLowerBounds, closed_forms, lower_bound_source

from test_primitive import MBM_SETS, _configs, mbm_scene, shared_robot

pytest.importorskip("cspace_ompl.distance.primitive_kernels")


@pytest.fixture(scope="module", params=MBM_SETS)
def panda_scene(request):
    scene = mbm_scene(request.param)
    robot = fit_robot(shared_robot("panda_collision"), scene)
    return ExactDistance(robot, scene, "coal")


def test_the_filter_is_the_exact_collision_check_where_the_closed_forms_decide(panda_scene):
    """1000 random configurations: the compiled filter's answers equal coal's exact collision
    check (its verdicts are proofs both ways), with both answers present, also when it stops at
    the first colliding slice; a NaN row (UNKNOWN to the closed forms) goes to coal's filter,
    which counts it as a collision."""
    dist = panda_scene
    f = collision_filter(dist)
    assert isinstance(f, VerdictFilter) and collision_filter(dist) is f
    Q = _configs(dist.robot, 1000, 60)
    hit = f(Q)
    want = dist.in_collision_batch(Q)
    assert np.array_equal(hit, want) and 50 < want.sum() < 950
    for k in range(0, 1000, 37):  # stop_at_first: the same answer per batch, no later hit
        part, full = f(Q[k:k + 37], stop_at_first=True), want[k:k + 37]
        assert part.any() == full.any() and not np.any(part & ~full)
    Q[3, 2] = np.nan
    before = f.fallbacks
    assert f(Q[:5])[3] and f.fallbacks == before + 1


def test_mesh_robots_keep_the_backends_filter():
    """A robot with mesh geometry (UR5) has no closed forms: the backend's own filter serves."""
    scene = mbm_scene(MBM_SETS[0])
    dist = ExactDistance(fit_robot(shared_robot("ur5"), scene), scene, "coal")
    assert closed_forms(dist) is None
    assert collision_filter(dist) == dist.collision_filter_batch


def test_single_configurations_use_the_closed_forms(panda_scene):
    """With the kernels, batches of one are bounded by the closed forms (no exact fallback on
    decided configurations), the source is shared with the filter, and every lower bound is
    below coal's distance."""
    dist = panda_scene
    src = lower_bound_source(dist)
    assert isinstance(src, PrimitiveLowerBounds) and src.primitive is closed_forms(dist)
    Q = _configs(dist.robot, 40, 61)
    D = dist.pair_distances_batch(Q)
    for i in range(Q.shape[0]):
        ev = src.evaluate(Q[i:i + 1], need=0.05)
        assert np.all(ev.lower[0] <= np.maximum(D[i], 0.0) + 1e-8)
        assert ev.collides[0] == (D[i].min() <= 0.0)
    assert src.exact_fallbacks == 0
