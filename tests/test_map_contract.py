"""The map contract (cspace_ompl.maps.base.CertifiedMap), checked on every registered map kind.

One parametrised suite: whatever a caller may use of a map (build, queries, the fast lookup,
walks, leaves, storage, identity) behaves the same way for the grid, the tree and the covering.
Soundness claims are checked against an independent oracle: the coal backend (Pinocchio + coal),
while the maps are certified with the vectorised planar backend.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cspace_ompl.distance import ExactDistance
from cspace_ompl.errors import MapMismatch
from cspace_ompl.maps.base import CertifiedMap, MapIdentity, check_identity
from cspace_ompl.maps.cells import Label, make_certifier
from cspace_ompl.maps.io import load_map, provenance_for, save_map
from cspace_ompl.maps.registry import MAP_KINDS, map_class, map_kinds
from cspace_ompl.problem import load_problem
from cspace_ompl.scene import Scene

FREE, OCC = int(Label.FREE), int(Label.OCCUPIED)

#: Small builds of each kind on the seed 2R problem (a few hundred queries each).
OPTIONS = {"grid": {"resolution": 24}, "tree": {"r_min": 0.05, "budget": 600},
           "covering": {"samples": 600, "budget": 600}}


@pytest.fixture(scope="module")
def seed():
    return load_problem("configs/problems/seed_2r.yaml")


@pytest.fixture(scope="module")
def oracle(seed):
    return ExactDistance(seed.robot, seed.scene, "coal")


@pytest.fixture(scope="module", params=sorted(MAP_KINDS))
def built(request, seed) -> CertifiedMap:
    cls = map_class(request.param)
    params = cls.build_params(seed.robot, **OPTIONS[request.param])
    m = cls.from_params(make_certifier(seed.robot, seed.scene, "link", "planar"), params)
    assert m.queries == 0 and not m.complete
    steps = 0
    while not m.build_step(97):
        steps += 1
        done, total = m.build_progress()
        assert 0 <= done <= total
    assert m.complete and steps > 0
    return m


def test_registry_names_each_kind_once():
    assert map_kinds() == tuple(MAP_KINDS) == ("grid", "tree", "covering")
    for name, cls in MAP_KINDS.items():
        assert cls.kind == name and issubclass(cls, CertifiedMap) and map_class(name) is cls
    assert map_class("samples") is MAP_KINDS["covering"]  # the 0.1.0 name, read from old files


def test_labels_label_and_the_fast_lookup_agree(built, seed):
    rng = np.random.default_rng(3)
    Q = rng.uniform(-math.pi, math.pi, (300, 2))
    labels = built.labels(Q)
    assert labels.dtype == np.uint8 and set(labels.tolist()) <= {0, 1, 2}
    fast = built.point_lookup(refine=False)
    for q, lab in zip(Q, labels):
        assert int(built.label(q)) == lab == fast(q.tolist())
        assert built.is_free_inner(q) == (lab == FREE) and built.is_free_outer(q) == (lab != OCC)
    assert FREE in labels.tolist()  # the test is about something


def test_certified_labels_hold_under_an_independent_oracle(built, oracle):
    """FREE points are free and OCCUPIED points collide, for the coal backend too (dense probes
    at cell/ball interiors and across the box)."""
    rng = np.random.default_rng(5)
    Q = rng.uniform(-math.pi, math.pi, (4000, 2))
    lab = built.labels(Q)
    d = oracle.distance_batch(Q)
    assert np.all(d[lab == FREE] > 0.0) and (lab == FREE).sum() > 100
    assert np.all(d[lab == OCC] <= oracle.tolerance)
    clear = built.clearances(Q[lab == FREE])
    assert np.all(clear > -oracle.tolerance) and np.all(clear <= d[lab == FREE] + oracle.tolerance)


def test_segments_in_inner_are_free_and_outer_walks_see_occupied(built, oracle, seed):
    rng = np.random.default_rng(9)
    robot = seed.robot
    accepted = 0
    for _ in range(120):
        a = rng.uniform(-math.pi, math.pi, 2)
        b = a + rng.uniform(-0.6, 0.6, 2)
        if built.segment_in_inner(a, b):
            accepted += 1
            t = np.linspace(0.0, 1.0, 200)[:, None]
            assert np.all(oracle.distance_batch(a + t * robot.difference(a, b)) > 0.0)
            assert built.segment_in_outer(a, b)
    assert accepted > 5
    occ = np.flatnonzero(built.labels(rng.uniform(-math.pi, math.pi, (2000, 2))) == OCC)
    if built.kind != "covering":  # a covering has OCCUPIED balls only where depths are exact
        assert occ.size > 0


def test_leaves_carry_the_labels_of_their_interiors(built):
    lo, hi, lab = built.leaves()
    assert lo.shape == hi.shape and lab.shape == (lo.shape[0],) and lab.dtype == np.uint8
    assert np.all(lo <= hi) and lo.shape[0] > 0
    rng = np.random.default_rng(1)
    pick = rng.choice(lo.shape[0], min(300, lo.shape[0]), replace=False)
    inside = lo[pick] + rng.uniform(0.05, 0.95, (pick.size, 2)) * (hi[pick] - lo[pick])
    certain = lab[pick] != 0
    assert np.array_equal(built.labels(inside)[certain], lab[pick][certain])


def test_arrays_and_files_round_trip_bit_for_bit(built, seed, tmp_path):
    arrays = built.to_arrays()
    assert all(np.asarray(v).dtype.kind in "biufU" for v in arrays.values())
    again = type(built).from_arrays(arrays, built.certifier)
    assert again.content_hash() == built.content_hash()
    prov = provenance_for(seed.robot, seed.scene, built.kind, {}, "link", "planar")
    back = load_map(save_map(built, tmp_path / "m.npz", prov), problem=seed)
    assert type(back) is type(built) and back.content_hash() == built.content_hash()
    assert back.source == str(tmp_path / "m.npz") and back.provenance["method"] == built.kind
    Q = np.random.default_rng(2).uniform(-4, 4, (300, 2))
    assert np.array_equal(back.labels(Q), built.labels(Q))
    assert isinstance(built.describe_resolution(), str) and built.describe_resolution()


def test_identity_refuses_another_scene_robot_or_bound(built, seed):
    mine = built.identity()
    assert mine == MapIdentity.of(built.certifier) and mine.joints == tuple(seed.robot.joint_names)
    check_identity(mine, MapIdentity.for_problem(seed.robot, seed.scene))  # fits its own problem
    with pytest.raises(MapMismatch, match="scene"):
        check_identity(mine, MapIdentity.for_problem(seed.robot, Scene((), planar=True)), "x.npz")
    with pytest.raises(MapMismatch, match="bound"):
        check_identity(mine, MapIdentity.of(make_certifier(seed.robot, seed.scene, "joint",
                                                            "planar")))
    arrays = dict(built.to_arrays(), scene_hash=np.array("0123456789abcdef"))
    with pytest.raises(MapMismatch, match="scene"):
        type(built).from_arrays(arrays, built.certifier)


def test_query_or_add_answers_a_label_and_refines_only_lazy_kinds(seed):
    q = np.array([2.4, 0.3])
    for name, cls in MAP_KINDS.items():
        cert = make_certifier(seed.robot, seed.scene, "link", "planar")
        if name == "grid":
            m = cls.from_params(cert, cls.build_params(seed.robot, resolution=8))
            assert m.query_or_add(q) == Label.UNKNOWN and m.queries == 0  # nothing built yet
            continue
        m = cls.lazy(cert)
        assert m.refining and m.queries == 0
        assert m.query_or_add(q) == Label.FREE and m.queries > 0
        assert m.point_lookup(refine=True)(q.tolist()) == FREE
