"""Red-team soundness tests of certified maps: cells, balls and walks probed at their margins and
boundaries against an independent oracle (another backend than the one that certified).

Each bug the red team found has a regression test (named after what was unsound); the other
tests are adversarial checks that found nothing, kept so that they keep finding nothing.
Shared fixtures (arm2, thick3, the Panda problem) live in conftest.py.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cspace_ompl.distance import ExactDistance
from cspace_ompl.maps.covering import SampleCovering
from cspace_ompl.maps.grid import UniformGrid
from cspace_ompl.maps.tree import CellTree
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import Obstacle, Scene
from scene_helpers import planar_box
from soundness_helpers import FREE, H, OCC, UNK, ball_boundary_probes, certifier


def test_thick_self_colliding_arm_grid_is_sound_at_its_margins(thick3):
    """The certified cells closest to the obstacles (smallest margins) and a sample of OCCUPIED
    cells, probed at their corners, 5e-7 cells beyond them (the inflated certificate) and at
    random points, with the planar backend and with coal."""
    robot, scene, planar, coal = thick3
    assert robot.self_pairs == ((0, 2),)
    grid = UniformGrid.build(certifier(planar), 20)
    rng = np.random.default_rng(0)
    for label in (FREE, OCC):
        cells = np.flatnonzero(grid.labels_flat == label)
        assert cells.size > 100
        if label == FREE:
            cells = cells[np.argsort(grid.margins[cells])[:600]]
        else:
            cells = rng.choice(cells, 400, replace=False)
        lo, hi = grid.cell_bounds(cells)
        over = (hi - lo) * 4.9e-7
        P = [np.where(np.array(c, bool), hi + over, lo - over)
             for c in itertools.product((0, 1), repeat=3)]
        P += [lo + rng.random(lo.shape) * (hi - lo) for _ in range(4)]
        P = np.clip(np.concatenate(P), robot.lower, robot.upper)
        for oracle in (planar, coal):
            d = oracle.distance_batch(P)
            assert np.all(d > 0) if label == FREE else np.all(d < 0), (label, oracle.name)


def test_panda_covering_balls_hold_up_to_their_boundaries(panda_problem):
    """A batched Panda covering (free balls, witness-certified occupied balls), certified from one
    coal object: probes at the balls' boundaries agree with every label by another coal object's
    collision test (coal's collide, not the distance the certificate read) and, for the 240
    tightest probes, by python-fcl's distances."""
    p = panda_problem
    cov = SampleCovering.start(certifier(ExactDistance(p.robot, p.scene, "coal")), samples=500,
                               seed=3).build()
    P, lab = ball_boundary_probes(cov, np.random.default_rng(0))
    assert (lab == FREE).sum() > 500 and (lab == OCC).sum() > 200
    oracle = ExactDistance(p.robot, p.scene, "coal")
    hit = oracle.in_collision_batch(P)
    assert not np.any(hit[lab == FREE]) and np.all(hit[lab == OCC])
    d = oracle.distance_batch(P)
    fcl = ExactDistance(p.robot, p.scene, "fcl")
    tight = np.concatenate([np.flatnonzero(lab == FREE)[np.argsort(d[lab == FREE])[:120]],
                            np.flatnonzero(lab == OCC)[np.argsort(-d[lab == OCC])[:120]]])
    df = fcl.distance_batch(P[tight])
    assert np.all(np.where(lab[tight] == FREE, df > 0, df <= 1e-6))


def _closest_on_segment(dist: ExactDistance, a, b, step: float = 1e-3):
    """(collides anywhere, the configuration of least distance) along a -> b every ``step`` rad."""
    dq = dist.robot.difference(a, b)
    T = np.linspace(0.0, 1.0, int(math.ceil(float(np.abs(dq).max()) / step)) + 2)
    Q = a + T[:, None] * dq
    return bool(dist.in_collision_batch(Q).any()), Q[int(np.argmin(dist.distance_batch(Q)))]


def test_panda_lazy_maps_and_their_walks_are_sound(panda_problem):
    """query_or_add on random states and segment_in_inner on short segments (lazy covering, lazy
    tree, certified from one coal object): FREE states and certified walks collide nowhere by
    another coal object's collision test (walks every 1e-3 rad), and python-fcl finds each
    walk's closest configuration free and each OCCUPIED state in collision."""
    p = panda_problem
    robot = p.robot
    coal = ExactDistance(robot, p.scene, "coal")
    oracle = ExactDistance(robot, p.scene, "coal")
    fcl = ExactDistance(robot, p.scene, "fcl")
    rng = np.random.default_rng(5)
    Q = rng.uniform(robot.lower, robot.upper, (120, robot.n))
    hit = oracle.in_collision_batch(Q)
    for m in (SampleCovering.lazy(certifier(coal)), CellTree.lazy(certifier(coal), r_min=0.05)):
        labs = np.array([int(m.query_or_add(q)) for q in Q])
        assert not np.any((labs == FREE) & hit) and np.all(hit[labs == OCC])
        assert (labs == FREE).sum() > 10 and (labs == OCC).sum() > 10
        assert np.all(fcl.distance_batch(Q[labs == OCC][:10]) <= 1e-6)
        free = Q[labs == FREE]
        closest = []
        for k in range(25):
            a = np.asarray(p.start, dtype=float) if k % 2 else free[k % len(free)]
            b = np.clip(a + rng.normal(size=robot.n) * 0.15, robot.lower, robot.upper)
            if m.segment_in_inner(a, b):
                collides, q_min = _closest_on_segment(oracle, a, b)
                assert not collides, type(m).__name__
                closest.append(q_min)
        assert len(closest) > 5
        assert np.all(fcl.distance_batch(np.array(closest)) > 0), type(m).__name__


def test_panda_slice_witness_occupied_cells_collide_everywhere():
    """Joints 2 and 4 of the Panda over a table, a capsule post and a ball: OCCUPIED cells come
    only from closed-form witness depths; corners beyond the inflated box and random points of
    every certified cell agree with coal, a sample also with python-fcl."""
    fixed = {"panda_joint1": 0.0, "panda_joint3": 0.0, "panda_joint5": 0.0, "panda_joint6": 1.6,
             "panda_joint7": 0.8}
    robot = load_robot("panda_collision", joints=["panda_joint2", "panda_joint4"], fixed=fixed)
    scene = Scene((Obstacle("table", "box", (0.8, 1.2, 0.1), (0.65, 0.0, 0.15)),
                   Obstacle("post", "capsule", (0.06, 0.8), (0.45, 0.0, 0.5)),
                   Obstacle("ball", "sphere", (0.12,), (0.3, 0.0, 0.85))))
    coal = ExactDistance(robot, scene, "coal")
    grid = UniformGrid.build(certifier(coal), 32)
    fcl = ExactDistance(robot, scene, "fcl")
    rng = np.random.default_rng(1)
    for label in (FREE, OCC):
        cells = np.flatnonzero(grid.labels_flat == label)
        assert cells.size > 50
        lo, hi = grid.cell_bounds(cells)
        over = (hi - lo) * 4.9e-7
        P = [np.where(np.array(c, bool), hi + over, lo - over) for c in itertools.product((0, 1), repeat=2)]
        P += [lo + rng.random(lo.shape) * (hi - lo) for _ in range(3)]
        P = np.clip(np.concatenate(P), robot.lower, robot.upper)
        d = coal.distance_batch(P)
        assert np.all(d > 0) if label == FREE else np.all(d <= 0)
        sel = rng.choice(P.shape[0], 300, replace=False)
        df = fcl.distance_batch(P[sel])
        assert np.all(df > 0) if label == FREE else np.all(df <= 1e-6)


# ============================================================================ hypothesis search
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow],
          derandomize=True)
@given(st.sampled_from(["arm", "disk"]), st.integers(8, 40), st.integers(1, 3),
       st.floats(0.0005, 0.05), st.data())
def test_hypothesis_thin_obstacles_on_cell_corners(robot_kind, N, n_obs, thickness, data):
    """Hypothesis picks a grid size and thin boxes placed so that, in C-space, their boundary
    passes through grid cell corners (for the disk: wall faces exactly on grid lines, corners on
    cell corners); every certified cell is then probed at its corners, at its centre and at
    points hypothesis chooses inside it, against the exact planar distance."""
    if robot_kind == "disk":
        robot = load_robot("configs/robots/disk.yaml")
        h = 10.0 / N
        obs = []
        for i in range(n_obs):
            kx = data.draw(st.integers(1, N - 2), label=f"kx{i}")
            ky = data.draw(st.integers(1, N - 2), label=f"ky{i}")
            # A C-space obstacle (wall grown by the disk radius 0.2) cornered at grid nodes.
            x0, y0 = kx * h + 0.2, ky * h + 0.2
            obs.append(planar_box(f"w{i}", x0, x0 + thickness, y0, y0 + data.draw(
                st.floats(0.05, 3.0), label=f"len{i}")))
    else:
        robot = load_robot("configs/robots/planar_2r.yaml")
        obs = []
        for i in range(n_obs):
            ang = data.draw(st.integers(0, N - 1), label=f"a{i}") * 2 * math.pi / N - math.pi
            rad = data.draw(st.floats(0.3, 1.6), label=f"r{i}")
            cx, cy = rad * math.cos(ang), rad * math.sin(ang)
            obs.append(Obstacle(f"p{i}", "box", (thickness, 0.3, H), (cx, cy, 0.0),
                                (0.0, 0.0, math.sin(ang / 2), math.cos(ang / 2))))
    scene = Scene(tuple(obs), planar=True)
    dist = ExactDistance(robot, scene, "planar")
    grid = UniformGrid.build(certifier(dist), N)
    cells = np.flatnonzero(grid.labels_flat != UNK)
    if cells.size == 0:
        return
    lo, hi = grid.cell_bounds(cells)
    u = np.array(data.draw(st.lists(st.floats(0.0, 1.0), min_size=2, max_size=2), label="u"))
    P = [np.where(np.array(c, bool), hi, lo) for c in itertools.product((0, 1), repeat=2)]
    P += [(lo + hi) / 2, lo + u * (hi - lo)]
    P = np.stack(P, axis=1)
    # Oracles: another planar object for every probe, coal for the 100 tightest of each label.
    oracle = ExactDistance(robot, scene, "planar")
    d = oracle.distance_batch(P.reshape(-1, 2)).reshape(P.shape[:2])
    lab = np.broadcast_to(grid.labels_flat[cells][:, None], d.shape)
    assert np.all(d[lab == FREE] > 0) and np.all(d[lab == OCC] < 0)
    flat, Pf = d.reshape(-1), P.reshape(-1, 2)
    tight = np.concatenate([np.flatnonzero(lab.reshape(-1) == FREE)[np.argsort(flat[lab.reshape(-1) == FREE])[:100]],
                            np.flatnonzero(lab.reshape(-1) == OCC)[np.argsort(-flat[lab.reshape(-1) == OCC])[:100]]])
    dc = ExactDistance(robot, scene, "coal").distance_batch(Pf[tight])
    assert np.all(np.where(lab.reshape(-1)[tight] == FREE, dc > 0, dc < 0))
