"""Every proof margin, pinned: certificates built from a backend that errs by its full tolerance.

Each certificate (grid, tree and covering labels, their exported cells, their walks, certified
segments) is built on the slider of :mod:`adversarial` from a :class:`adversarial.PerturbedBackend`
that reports every distance its whole tolerance too far (towards clearance for FREE, towards
penetration for OCCUPIED), with the wall placed a fraction of a margin from a cell face. The
oracle is the closed form of the slider's distance, never the backend that certified:

* within the tolerance (factor 1) no certified claim is wrong: every margin the proofs subtract
  is there;
* beyond it (factor 4) a claim is wrong, and the oracle sees it: the geometry is tight enough that
  a missing margin would show.

Which test fails when which margin is removed from the code: docs/testing.md.
"""

from __future__ import annotations

import numpy as np
import pytest

import math

from adversarial import (SLIDER_TRAVEL, PerturbedBackend, SliderWall, dense_x, face_offsets,
                         grid_contact, perturbed)
from cspace_ompl.bounds import DisplacementBound
from cspace_ompl.distance import ExactDistance
from cspace_ompl.maps.cells import Label, make_certifier
from cspace_ompl.maps.covering import SampleCovering
from cspace_ompl.maps.grid import INFLATION, UniformGrid
from cspace_ompl.maps.tree import CellTree
import cspace_ompl.segment as segment_mod
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import Scene
from cspace_ompl.segment import certify_segment
from scene_helpers import planar_box

FREE, OCC = int(Label.FREE), int(Label.OCCUPIED)
BOUNDS = ("global", "joint", "link")
N = 100  #: grid cells along x
H = SLIDER_TRAVEL / N  #: cell width [m]
INFL = INFLATION * H  #: the grid's inflation of a cell, in metres
CELL = 60  #: the grid cell whose face the wall is placed against
BEYOND = 4.0  #: the broken backend's factor


def _tol() -> float:
    sw = SliderWall.at(SLIDER_TRAVEL / 2)
    return float(ExactDistance(sw.robot, sw.scene, "planar").pair_tolerance.max())


TOL = _tol()
#: Gaps [m] between the wall and a certified face: half a tolerance and one and a half inside
#: (the FREE rule's subtraction), then fractions of the grid's inflation outside (its rounding
#: inflation and the lookup's near-face band).
GAPS = (-1.5 * TOL, -0.5 * TOL, 0.05 * INFL, 0.6 * INFL)


def test_the_margins_are_resolved_by_the_slider():
    """The slider's geometry separates the margins: the tolerance is far above what its y travel
    and floating point add to a bound, and the inflation far above the planar backend's error."""
    assert 1e-10 < TOL < 1e-8 and 20 * 5e-15 < 0.05 * INFL < TOL


def test_perturbed_backend_moves_each_pair_by_its_own_tolerance():
    """The wrapper is what the tests say it is: every pair moved by factor * tol_p, both ways,
    through the batched, single and collision-only entry points."""
    from cspace_ompl.problem import load_problem

    p = load_problem("configs/problems/three_link.yaml")
    d = ExactDistance(p.robot, p.scene, "planar")
    Q = np.random.default_rng(0).uniform(p.robot.lower, p.robot.upper, (50, p.robot.n))
    D = d.pair_distances_batch(Q)
    tol = d.pair_tolerance
    for factor, sign in ((1.0, 1), (BEYOND, 1), (1.0, -1)):
        w = perturbed(d, factor, sign)
        assert isinstance(w.backend, PerturbedBackend) and w.backend.inner is d.backend
        np.testing.assert_allclose(w.pair_distances_batch(Q) - D, np.broadcast_to(sign * factor * tol, D.shape),
                                   rtol=0, atol=1e-15)
        np.testing.assert_array_equal(w.in_collision_batch(Q), ~((D + sign * factor * tol).min(axis=1) > 0))
        np.testing.assert_array_equal(w.pair_tolerance, tol)


# ------------------------------------------------------------------------------------------ maps
def _slider(contact: float, factor: float, sign: int = 1):
    sw = SliderWall.at(contact)
    return sw, perturbed(ExactDistance(sw.robot, sw.scene, "planar"), factor, sign)


def _grid(contact: float, factor: float, bound: str, sign: int = 1):
    sw, dist = _slider(contact, factor, sign)
    return sw, UniformGrid.build(make_certifier(sw.robot, sw.scene, bound, distance=dist), [N, 1])


def _tree(contact: float, factor: float, bound: str, sign: int = 1):
    sw, dist = _slider(contact, factor, sign)
    cert = make_certifier(sw.robot, sw.scene, bound, distance=dist)
    return sw, CellTree.start(cert, r_min=SLIDER_TRAVEL / 64).build()


def _covering(contact: float, factor: float, bound: str, sign: int = 1):
    sw, dist = _slider(contact, factor, sign)
    cert = make_certifier(sw.robot, sw.scene, bound, distance=dist)
    return sw, SampleCovering.start(cert, samples=64, seed=2).build()


def _points(x: np.ndarray) -> np.ndarray:
    return np.stack([x, np.zeros_like(x)], axis=1)


def _wrong_cells(sw: SliderWall, m) -> int:
    """Exported FREE cells that reach the wall and OCCUPIED cells that leave it (exact: the
    slider's distance is monotone in x, so a box's extreme faces decide); for a covering also
    its balls, probed along x at 1 - 1e-9 of their radii (its exported boxes are inscribed in
    them, half as wide along x)."""
    lo, hi, lab = m.leaves()
    wrong_free = (lab == FREE) & sw.box_collides(lo, hi)
    wrong_occ = (lab == OCC) & (sw.distance(lo[:, 0]) > 0)
    wrong = int(wrong_free.sum() + wrong_occ.sum())
    if isinstance(m, SampleCovering):
        C, R, L, _ = m.balls()
        reach = R / m.ball_weights()[:, 0] * (1 - 1e-9)
        near_x = np.clip(C[:, 0] + reach, 0.0, SLIDER_TRAVEL)  # towards the wall
        far_x = np.clip(C[:, 0] - reach, 0.0, SLIDER_TRAVEL)
        wrong += int(((L == FREE) & (sw.distance(near_x) <= 0)).sum()
                     + ((L == OCC) & (sw.distance(far_x) > 0)).sum())
    return wrong


def _wrong_lookups(sw: SliderWall, m, faces: np.ndarray, scale: float) -> int:
    """Lookups labelled wrongly at every face ± the margins' offsets and densely between, by the
    batched ``labels`` and (at the faces) by ``point_lookup``, the validity checkers' path."""
    near = (faces[:, None] + face_offsets(scale)[None, :]).ravel()
    near = near[(near >= 0) & (near <= SLIDER_TRAVEL)]
    X = np.concatenate([near, dense_x(0.0, SLIDER_TRAVEL, 4001)])
    lab = m.labels(_points(X))
    one = m.point_lookup(refine=False)
    lab_one = np.array([one([x, 0.0]) for x in near.tolist()])
    wrong = 0
    for x, lb in ((X, lab), (near, lab_one)):
        d = sw.distance(x)
        wrong += int(((lb == FREE) & (d <= 0)).sum() + ((lb == OCC) & (d > 0)).sum())
    return wrong


def _wrong_walks(sw: SliderWall, m) -> int:
    """Walks from every FREE cell's centre towards the wall, ending a margin either side of it,
    that the map certifies although they reach it."""
    lo, hi, lab = m.leaves()
    starts = ((lo + hi) / 2)[lab == FREE][:, 0]
    ends = sw.contact + np.array([-3 * TOL, -0.5 * TOL, 0.5 * TOL, 3 * TOL, 0.3 * INFL, 0.7 * INFL])
    ends = ends[ends <= SLIDER_TRAVEL]
    bad = 0
    for a in starts[::max(1, starts.size // 6)]:
        for b in ends:
            if sw.distance(max(a, b)) <= 0 and m.segment_in_inner(np.array([a, 0.0]), np.array([b, 0.0])):
                bad += 1
    return bad


def _faces(m, sw: SliderWall) -> np.ndarray:
    """The x of every exported cell face within three grid cells of the wall (where a margin
    decides a label; farther faces are decided by metres, not margins)."""
    lo, hi, _ = m.leaves()
    x = np.unique(np.concatenate([lo[:, 0], hi[:, 0]]))
    return x[np.abs(x - sw.contact) < 3 * H]


BUILDERS = {"grid": _grid, "tree": _tree, "covering": _covering}


def _contact_for(kind: str, gap: float) -> float:
    """Contact x [m] putting a certified face ``gap`` from the wall: the grid's cell face, the
    tree's dyadic face at 5/8 of the travel (r_min reaches 1/64), a covering ball is fitted to
    wherever the wall is."""
    if kind == "grid":
        return grid_contact(N, CELL, gap)
    return SLIDER_TRAVEL * 5 / 8 + gap


@pytest.mark.parametrize("bound", BOUNDS)
@pytest.mark.parametrize("kind", sorted(BUILDERS))
def test_maps_from_a_backend_at_its_tolerance_are_sound(kind, bound):
    """Every map kind and bound kind, built from distances that err by the full tolerance towards
    clearance (FREE's worst case) and towards penetration (OCCUPIED's): no exported cell, lookup
    (faces ± fractions of every margin) or walk is wrong."""
    for sign in (1, -1):
        for gap in GAPS:
            sw, m = BUILDERS[kind](_contact_for(kind, sign * gap), 1.0, bound, sign)
            labs = m.leaves()[2]
            assert (labs == FREE).any() and (labs == OCC).any()
            assert _wrong_cells(sw, m) == 0, (kind, bound, sign, gap)
            assert _wrong_lookups(sw, m, _faces(m, sw), INFL) == 0, (kind, bound, sign, gap)
            if sign == 1:  # walks only read FREE certificates
                assert _wrong_walks(sw, m) == 0, (kind, bound, sign, gap)


@pytest.mark.parametrize("kind", sorted(BUILDERS))
def test_maps_from_a_backend_beyond_its_tolerance_are_caught(kind):
    """The same maps from distances that err by four tolerances are wrong, both ways, and the
    oracle says so: the tests above would see a missing margin."""
    for sign in (1, -1):
        sw, m = BUILDERS[kind](_contact_for(kind, sign * GAPS[0]), BEYOND, "link", sign)
        assert _wrong_cells(sw, m) > 0 and _wrong_lookups(sw, m, _faces(m, sw), INFL) > 0, (kind, sign)
        if sign == 1:
            assert _wrong_walks(sw, m) > 0, kind


def test_grid_lookups_near_faces_stay_in_certified_boxes():
    """The grid's lookup answers a configuration near a face from the neighbour only inside the
    part of the neighbour's inflated box it certified: walls at 0.05 and 0.6 of the inflation
    past a FREE cell's face, probes at fractions of the inflation either side of it."""
    for gap in (0.05 * INFL, 0.6 * INFL):
        sw, g = _grid(grid_contact(N, CELL, gap), 1.0, "link")
        face = np.array([(CELL + 1) * H])
        assert _wrong_lookups(sw, g, face, INFL) == 0, gap
        assert g.labels(_points(face - 0.1 * INFL))[0] == (FREE if gap > 0.5 * INFL else int(Label.UNKNOWN))


# -------------------------------------------------------------------------------------- segments
@pytest.mark.parametrize("bound", BOUNDS)
def test_segments_from_a_backend_at_its_tolerance_never_reach_the_wall(bound):
    """Segments from x = 0 to the wall ± fractions of the tolerance, certified from distances one
    tolerance too far: none that reaches the wall is certified, those a margin short of it are
    (the check is not vacuous)."""
    sw, dist = _slider(SLIDER_TRAVEL / 2 + 1e-4, 1.0)
    b = DisplacementBound.build(sw.robot, dist.pairs, bound)
    for off in (-3.0, -1.5, -0.5, -0.01, 0.01, 0.5, 1.5, 3.0):
        end = sw.contact + off * TOL
        res = certify_segment(dist, b, np.zeros(2), np.array([end, 0.0]), min_length=1e-6)
        assert not (res.certified and sw.distance(end) <= 0), (bound, off)
        if off <= -1.5 and bound != "global":  # global: R |delta|_2 is not tight along x
            assert res.certified, (bound, off, res.reason)


def test_segments_from_a_backend_beyond_its_tolerance_are_caught():
    sw, dist = _slider(SLIDER_TRAVEL / 2 + 1e-4, BEYOND)
    b = DisplacementBound.build(sw.robot, dist.pairs, "link")
    res = certify_segment(dist, b, np.zeros(2), np.array([sw.contact + 1.5 * TOL, 0.0]))
    assert res.certified and sw.distance(sw.contact + 1.5 * TOL) < 0


# ------------------------------------------------------------------- local radii in segments
ELBOW = math.pi / 2
TIP = math.hypot(1.0, 0.7)  #: the 2R arm's tip radius about joint 1 at that elbow angle [m]
Q1_TIP_ON_X = -math.atan(0.7)  #: joint 1 putting the tip on the +x axis
SWEEPS = ((-0.3, 0.3), (-0.3, 0.1), (-0.05, 0.37), (-0.2, 0.013))


@pytest.mark.parametrize("mode", ["piece", "whole"])
def test_local_radii_segments_never_cross_a_post(mode, monkeypatch):
    """The 2R arm, elbow at pi/2, joint 1 sweeping the tip across a 2 cm post on the +x axis:
    the configuration-free bound (both lengths) fails there and the local radii (the tip's own
    radius, 1.22 m) decide, tightly (the tip moves straight at the post's side faces). A post
    0.1 mm or 1 mm into the tip's circle is never certified, and the oracle (an honest planar
    backend, every 1e-5 rad) finds the collision; 1 mm and 1 cm outside it every sweep is
    certified, with fewer queries than without local radii (so the local retry is what
    certified it). Distances one tolerance too far (the adversarial backend)."""
    monkeypatch.setattr(segment_mod, "LOCAL_SEGMENT_MODE", mode)
    robot = load_robot("configs/robots/planar_2r.yaml")
    for depth in (1e-4, 1e-3, -1e-3, -1e-2):
        scene = Scene((planar_box("post", TIP - depth, TIP + 0.2, -0.01, 0.01),), planar=True)
        honest = ExactDistance(robot, scene, "planar")
        dist = perturbed(ExactDistance(robot, scene, "planar"))
        local = DisplacementBound.build(robot, dist.pairs, "link", local=True)
        plain = DisplacementBound.build(robot, dist.pairs, "link", local=False)
        for lo, hi in SWEEPS:
            qa = np.array([Q1_TIP_ON_X + lo, ELBOW])
            qb = np.array([Q1_TIP_ON_X + hi, ELBOW])
            T = np.linspace(0.0, 1.0, int((hi - lo) / 1e-5) + 2)
            collides = bool((honest.distance_batch(qa + T[:, None] * (qb - qa)) <= 0).any())
            assert collides == (depth > 0)
            res = certify_segment(dist, local, qa, qb)
            assert not (res.certified and collides), (mode, depth, lo, hi)
            if not collides:
                assert res.certified, (mode, depth, lo, hi, res.reason)
                assert res.queries < certify_segment(dist, plain, qa, qb).queries
