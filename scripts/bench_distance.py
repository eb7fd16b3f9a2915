"""Benchmark: exact distances through cspace_ompl against calling Pinocchio directly.

The Panda (example-robot-data ``panda_collision``: capsules and spheres) in a table scene. In the
same run, on the same configurations and the same coal GeometryModel:

* ``pin.computeDistances`` in a Python loop, results not read: the floor any Python caller pays;
* the same loop reading every pair's result through ``geom_data.distanceResults`` (what the coal
  backend did before: ``[r.min_distance for r in results]``);
* ``ExactDistance.pair_distances_batch`` (coal backend): every pair's signed distance, (m, P);
* the reads alone (``np.fromiter(map(getter, cached_results))``, no computation): the part of the
  previous line a Python caller cannot avoid with these bindings;
* ``CoalBackend.min_distance_batch``: the minimum only, one result read per configuration;
* ``pin.computeCollisions`` stopping at the first collision: collision-only reference;
* the fcl backend (``pair_distances_batch``) and python-fcl's raw answers, for the second library.

Timing alternates the methods block by block (``--block`` configurations) so that the shared
machine's disturbances hit them alike; the ratio to the direct loop is the median over blocks of
the paired ratio on the same configurations (:func:`time_blocks`). Also printed: how far the
fcl and coal backends agree. ``--accuracy`` adds the measurement behind the fcl backend's
docstring: python-fcl against closed forms on random primitive pairs.

Usage::

    python scripts/bench_distance.py                    # table
    python scripts/bench_distance.py --json out.json    # and a JSON record
    python scripts/bench_distance.py --scene configs/scenes/panda_table_shelf.yaml --accuracy
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import coal
import fcl
import numpy as np
import pinocchio as pin

from cspace_ompl.distance import ExactDistance
from cspace_ompl.distance.coal_ import GJK_TOLERANCE
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import Obstacle, Scene, load_scene


def table_scene() -> Scene:
    """A table, a wall, a crate, a shelf board and a post: five boxes, two of them turned."""
    def yaw(a: float) -> tuple[float, float, float, float]:
        return (0.0, 0.0, math.sin(a / 2), math.cos(a / 2))
    return Scene((
        Obstacle("table", "box", (0.6, 1.0, 0.04), (0.65, 0.0, 0.23)),
        Obstacle("wall", "box", (0.04, 0.8, 0.8), (-0.45, 0.2, 0.4), yaw(0.3)),
        Obstacle("crate", "box", (0.2, 0.2, 0.2), (0.5, -0.4, 0.35), yaw(0.7)),
        Obstacle("board", "box", (0.3, 0.6, 0.02), (0.0, 0.6, 0.6)),
        Obstacle("post", "box", (0.05, 0.05, 0.8), (0.3, 0.5, 0.4)),
    ), source="bench_distance.table_scene")


def _geometry_data(gm, distance: bool):
    gd = pin.GeometryData(gm)
    for req in gd.distanceRequests:
        req.gjk_tolerance = GJK_TOLERANCE
        req.epa_tolerance = GJK_TOLERANCE
        req.enable_signed_distance = True
    return gd


def time_blocks(methods: dict[str, tuple[Callable[[np.ndarray], object], np.ndarray]],
                baseline: str, block: int, rounds: int) -> dict:
    """Per-configuration cost of every method, interleaved block by block.

    Each method runs on its configurations in blocks of ``block`` (fewer configurations: a tenth
    of that); within a round the methods alternate block by block, so a disturbance on the shared
    machine hits them alike. Reported, in microseconds per configuration: the median and the best
    block; and the ratio to ``baseline``: the median over blocks of (method / baseline) on the same
    configurations in the same round where the blocks match, else the ratio of the medians.
    """
    samples: dict[str, dict[tuple[int, int, int], float]] = {k: {} for k in methods}
    for r in range(rounds):
        i = 0
        while True:
            ran = False
            for name, (fn, Q) in methods.items():
                size = block if len(Q) >= 10 * block else max(1, block // 10)
                Qb = Q[i * size:(i + 1) * size]
                if not len(Qb):
                    continue
                ran = True
                t = time.perf_counter()
                fn(Qb)
                samples[name][(r, i, size)] = (time.perf_counter() - t) / len(Qb)
            if not ran:
                break
            i += 1
    base = samples[baseline]
    out = {}
    for name, v in samples.items():
        paired = [t / base[key] for key, t in v.items() if key in base]
        ratio = statistics.median(paired) if paired else \
            statistics.median(v.values()) / statistics.median(base.values())
        out[name] = {"median_us": 1e6 * statistics.median(v.values()),
                     "best_us": 1e6 * min(v.values()), "ratio": ratio,
                     "configs": len(methods[name][1])}
    return out


def run(args: argparse.Namespace) -> dict:
    robot = load_robot("panda_collision")
    scene = load_scene(args.scene) if args.scene else table_scene()
    coal_d = ExactDistance(robot, scene, "coal")
    fcl_d = ExactDistance(robot, scene, "fcl")
    backend = coal_d.backend
    gm = backend.geom_model  # the same GeometryModel: robot + obstacles + the same pairs
    gd_all = _geometry_data(gm, True)  # every pair active (the coal backend skips constant ones)
    gd_col = pin.GeometryData(gm)
    data = robot.model.createData()
    model = robot.model
    rng = np.random.default_rng(args.seed)
    Q = rng.uniform(robot.lower, robot.upper, size=(args.configs, robot.n))
    Qf = Q[: args.fcl_configs]
    results_all = gd_all.distanceResults

    def direct(Qb: np.ndarray) -> None:
        for q in robot.to_pin_batch(Qb):
            pin.computeDistances(model, data, gm, gd_all, q)

    def direct_read_naive(Qb: np.ndarray) -> np.ndarray:
        out = np.empty((len(Qb), len(coal_d.pairs)))
        for k, q in enumerate(robot.to_pin_batch(Qb)):
            pin.computeDistances(model, data, gm, gd_all, q)
            out[k] = [r.min_distance for r in results_all]
        return out

    cached = list(results_all)
    getter = type(cached[0]).min_distance.fget

    def reads_only(Qb: np.ndarray) -> None:
        for _ in range(len(Qb)):
            np.fromiter(map(getter, cached), np.float64, len(cached))

    def collisions(Qb: np.ndarray) -> None:
        for q in robot.to_pin_batch(Qb):
            pin.computeCollisions(model, data, gm, gd_col, q, True)

    def fcl_raw(Qb: np.ndarray) -> None:
        for q in Qb:
            fcl_d.backend.raw_pair_distances(q)

    methods = {
        "pin.computeDistances loop (no reads)": (direct, Q),
        "  + read all via distanceResults": (direct_read_naive, Q),
        "ExactDistance.pair_distances_batch (coal)": (coal_d.pair_distances_batch, Q),
        "  reads alone: fromiter(map(getter, list))": (reads_only, Q),
        "CoalBackend.min_distance_batch": (backend.min_distance_batch, Q),
        "pin.computeCollisions, stop at first": (collisions, Q),
        "ExactDistance.pair_distances_batch (fcl)": (fcl_d.pair_distances_batch, Qf),
        "python-fcl raw (no check)": (fcl_raw, Qf),
    }
    timing = time_blocks(methods, "pin.computeDistances loop (no reads)", args.block, args.rounds)
    # Agreement between the two libraries on the fcl configurations.
    C, F = coal_d.pair_distances_batch(Qf), fcl_d.pair_distances_batch(Qf)
    sep = C > 0
    naive = direct_read_naive(Qf)
    agreement = {
        "configs": len(Qf),
        "pairs": len(coal_d.pairs),
        "self_pairs": sum(p.self_pair for p in coal_d.pairs),
        "verdict_mismatches": int(np.count_nonzero((C <= 0) != (F <= 0))),
        "max_abs_diff_separated_m": float(np.abs(F - C)[sep].max()) if sep.any() else 0.0,
        "max_abs_diff_in_collision_m": float(np.abs(F - C)[~sep].max()) if (~sep).any() else 0.0,
        "coal_backend_vs_direct_max_abs_m": float(np.abs(C - naive).max()),
        "fcl_clamped_pair_evaluations": int(fcl_d.backend.clamped),
        "colliding_configurations": float(np.mean(C.min(axis=1) <= 0)),
    }
    return {
        "robot": robot.name, "robot_hash": robot.content_hash(), "scene": scene.source or "table",
        "scene_hash": scene.content_hash(), "obstacles": len(scene.obstacles),
        "pairs": len(coal_d.pairs), "constant_pairs": int(backend.constant_pairs.size),
        "seed": args.seed, "rounds": args.rounds, "timing": timing, "agreement": agreement,
        "versions": {"python": platform.python_version(), "pinocchio": pin.__version__,
                     "coal": coal.__version__, "python-fcl": fcl.__version__,
                     "numpy": np.__version__},
    }


# ====================================================================== fcl accuracy
def _pt_box(p: np.ndarray, h: np.ndarray) -> float:
    return float(np.linalg.norm(np.maximum(np.abs(p) - h, 0.0)))


def _seg_box(a: np.ndarray, b: np.ndarray, h: np.ndarray) -> float:
    """Segment-box distance by golden-section search (point-box distance is convex along it)."""
    lo, hi = 0.0, 1.0
    g = (math.sqrt(5) - 1) / 2
    f = lambda s: _pt_box(a + s * (b - a), h)
    for _ in range(200):
        m1, m2 = hi - g * (hi - lo), lo + g * (hi - lo)
        if f(m1) < f(m2):
            hi = m2
        else:
            lo = m1
    return min(f(0.5 * (lo + hi)), f(0.0), f(1.0))


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def accuracy(samples: int, seed: int) -> dict:
    """python-fcl against closed forms: sphere-sphere (both requests) and box-capsule separation,
    sphere-cylinder penetration."""
    rng = np.random.default_rng(seed)
    unsigned, signed = fcl.DistanceRequest(), fcl.DistanceRequest(enable_signed_distance=True)
    eye = np.eye(3)
    out: dict[str, dict[str, float]] = {}
    e_u, e_s = [], []
    for _ in range(samples):
        ra, rb = rng.uniform(0.05, 0.3, 2)
        t = rng.uniform(-0.8, 0.8, 3)
        exact = float(np.linalg.norm(t)) - ra - rb
        a = fcl.CollisionObject(fcl.Sphere(ra), fcl.Transform())
        b = fcl.CollisionObject(fcl.Sphere(rb), fcl.Transform(eye, t))
        if exact > 0:
            e_u.append(fcl.distance(a, b, unsigned, fcl.DistanceResult()) - exact)
        e_s.append(fcl.distance(a, b, signed, fcl.DistanceResult()) - exact)
    out["sphere-sphere, unsigned, separated"] = {"n": len(e_u), "max": max(e_u),
                                                 "min": min(e_u)}
    out["sphere-sphere, signed request"] = {"n": len(e_s), "max": max(e_s),
                                            "min": min(e_s)}
    e = []
    while len(e) < samples:
        h = rng.uniform(0.05, 0.5, 3) / 2
        r, length = rng.uniform(0.0, 0.1), rng.uniform(0.1, 0.6)
        R, t = _random_rotation(rng), rng.uniform(-1, 1, 3)
        d = _seg_box(t + R[:, 2] * length / 2, t - R[:, 2] * length / 2, h) - r
        if d <= 1e-3:
            continue
        a = fcl.CollisionObject(fcl.Box(*(2 * h)), fcl.Transform())
        b = fcl.CollisionObject(fcl.Capsule(r, length), fcl.Transform(R, t))
        e.append(fcl.distance(a, b, unsigned, fcl.DistanceResult()) - d)
    out["box-capsule, unsigned, separated"] = {"n": len(e), "max": max(e),
                                               "min": min(e)}
    e = []
    while len(e) < samples:
        R0, L = rng.uniform(0.05, 0.3), rng.uniform(0.1, 0.6)
        rs, c = rng.uniform(0.02, 0.3), rng.uniform(-0.5, 0.5, 3)
        dr, dz = math.hypot(c[0], c[1]) - R0, abs(c[2]) - L / 2
        pd = max(dr, dz) if dr <= 0 and dz <= 0 else math.hypot(max(dr, 0), max(dz, 0))
        exact = pd - rs
        if exact >= 0:
            continue
        a = fcl.CollisionObject(fcl.Cylinder(R0, L), fcl.Transform())
        b = fcl.CollisionObject(fcl.Sphere(rs), fcl.Transform(eye, c))
        e.append(fcl.distance(a, b, signed, fcl.DistanceResult()) - exact)
    out["sphere-cylinder, signed, penetrating"] = {"n": len(e), "max": max(e),
                                                   "min": min(e)}
    return out


# ====================================================================== output
def print_report(rec: dict) -> None:
    print(f"{rec['robot']} in {rec['scene']}: {rec['obstacles']} obstacles, {rec['pairs']} pairs "
          f"({rec['agreement']['self_pairs']} self-collision, {rec['constant_pairs']} constant), "
          f"{rec['rounds']} rounds of interleaved blocks")
    print(f"{'method (per configuration)':45s} {'configs':>7s} {'median us':>10s} {'best us':>9s} "
          f"{'ratio':>7s}")
    for name, v in rec["timing"].items():
        print(f"{name:45s} {v['configs']:7d} {v['median_us']:10.1f} {v['best_us']:9.1f} "
              f"{v['ratio']:7.2f}")
    a = rec["agreement"]
    print(f"coal vs fcl on {a['configs']} configurations: {a['verdict_mismatches']} verdict "
          f"mismatches, max |diff| {a['max_abs_diff_separated_m']:.2e} m separated, "
          f"{a['max_abs_diff_in_collision_m']:.2e} m in collision; coal backend vs direct reads "
          f"{a['coal_backend_vs_direct_max_abs_m']:.1e} m; {a['colliding_configurations']:.0%} "
          "of configurations collide")
    if "accuracy" in rec:
        print(f"{'python-fcl value - exact [m]':45s} {'n':>7s} {'min':>10s} {'max':>10s}")
        for name, v in rec["accuracy"].items():
            print(f"{name:45s} {v['n']:7d} {v['min']:10.2e} {v['max']:10.2e}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", help="scene YAML (default: a built-in table with five boxes)")
    ap.add_argument("--configs", type=int, default=2000, help="configurations for coal [2000]")
    ap.add_argument("--fcl-configs", type=int, default=200, help="configurations for fcl [200]")
    ap.add_argument("--rounds", type=int, default=3, help="timing rounds [3]")
    ap.add_argument("--block", type=int, default=100, help="configurations per timed block [100]")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--accuracy", action="store_true", help="also measure python-fcl's accuracy")
    ap.add_argument("--accuracy-samples", type=int, default=2000)
    ap.add_argument("--json", metavar="OUT", help="write the record as JSON")
    args = ap.parse_args(argv)
    rec = run(args)
    if args.accuracy:
        rec["accuracy"] = accuracy(args.accuracy_samples, args.seed)
    print_report(rec)
    if args.json:
        Path(args.json).write_text(json.dumps(rec, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
