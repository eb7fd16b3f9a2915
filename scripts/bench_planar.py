"""Throughput of the planar distance backend, against a plain-Python per-configuration baseline.

For each case (robot, scene) it times ``PlanarBackend.pair_distances_batch`` on m random
configurations (m = 1e4, 1e5, 1e6; best of ``--repeat`` runs) and, in the same run, a Python loop
calling the scalar reference ``pair_distances_scalar`` once per configuration (``--baseline``
configurations), and the latency of one ``pair_distances(q)`` call (what an OMPL ``isValid`` pays).

Usage:
    python scripts/bench_planar.py [--sizes 10000 100000 1000000] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from pathlib import Path

import numpy as np

from cspace_ompl.distance.planar import PlanarBackend
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import PLANAR_HALF_HEIGHT, Obstacle, Scene

ROOT = Path(__file__).resolve().parents[1]

#: The seed lesson's two axis-aligned boxes, (xmin, xmax, ymin, ymax) [m].
SEED_BOXES = ((-0.3, 0.3, 0.5, 0.8), (0.6, 1.0, -0.2, 0.1))


def seed_scene() -> Scene:
    """The seed lesson's scene, lifted as a 2-D scene would be."""
    obs = []
    for i, (x0, x1, y0, y1) in enumerate(SEED_BOXES):
        obs.append(Obstacle(f"box{i}", "box", (x1 - x0, y1 - y0, 2 * PLANAR_HALF_HEIGHT),
                            ((x0 + x1) / 2, (y0 + y1) / 2, 0.0)))
    return Scene(tuple(obs), planar=True, source="<seed scene>")


def mixed_scene() -> Scene:
    """Rotated boxes and disks: the general code paths."""
    def yaw(a: float) -> tuple[float, float, float, float]:
        return (0.0, 0.0, math.sin(a / 2), math.cos(a / 2))

    h = 2 * PLANAR_HALF_HEIGHT
    return Scene((
        Obstacle("a", "box", (0.6, 0.3, h), (0.0, 0.65, 0.0)),
        Obstacle("rot", "box", (0.5, 0.2, h), (0.9, -0.4, 0.0), yaw(0.7)),
        Obstacle("d", "cylinder", (0.2, h), (-0.8, -0.5, 0.0)),
        Obstacle("rot2", "box", (0.1, 0.8, h), (-0.6, 0.9, 0.0), yaw(-2.3)),
    ), planar=True, source="<mixed scene>")


def best_time(fn, repeat: int) -> float:
    """Smallest wall time [s] of ``repeat`` calls of fn()."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_case(label: str, robot_file: str, scene: Scene, sizes: list[int], n_baseline: int,
               repeat: int, seed: int) -> dict:
    robot = load_robot(ROOT / robot_file)
    be = PlanarBackend(robot, scene)
    rng = np.random.default_rng(seed)
    q_max = rng.uniform(robot.lower, robot.upper, (max(sizes), robot.n))
    be.pair_distances_batch(q_max[:1000])  # warm up (buffers)
    rows = []
    for m in sizes:
        Q = q_max[:m]
        dt = best_time(lambda Q=Q: be.pair_distances_batch(Q), repeat)
        rows.append({"m": m, "seconds": dt, "configs_per_s": m / dt})
    Qb = q_max[:n_baseline]
    dt_base = best_time(lambda: [be.pair_distances_scalar(q) for q in Qb], 1)
    base_rate = n_baseline / dt_base
    n_single = 2000
    dt_single = best_time(lambda: [be.pair_distances(q) for q in Qb[:n_single]], 1)
    # The two implementations must agree where both ran.
    n_check = min(200, len(Qb))
    ref = np.array([be.pair_distances_scalar(q) for q in Qb[:n_check]])
    err = float(np.abs(be.pair_distances_batch(Qb[:n_check]) - ref).max())
    return {
        "case": label,
        "robot": robot.name,
        "robot_hash": robot.content_hash(),
        "scene": scene.source,
        "scene_hash": scene.content_hash(),
        "pairs": len(be.pairs),
        "chunk": be.chunk,
        "batch": rows,
        "baseline": {"m": n_baseline, "seconds": dt_base, "configs_per_s": base_rate},
        "single_call_us": dt_single / min(n_single, len(Qb)) * 1e6,
        "max_abs_diff_vs_scalar": err,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000, 1_000_000],
                    help="batch sizes m (configurations)")
    ap.add_argument("--baseline", type=int, default=2000,
                    help="configurations for the per-configuration Python baseline")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per batch size (best kept)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", metavar="OUT", type=Path, help="write the numbers to this JSON file")
    args = ap.parse_args(argv)

    cases = [
        ("2R seed (2 boxes)", "configs/robots/planar_2r.yaml", seed_scene()),
        ("3R seed (2 boxes)", "configs/robots/planar_3r.yaml", seed_scene()),
        ("3R mixed (3 rotated/aligned boxes, 1 disk)", "configs/robots/planar_3r.yaml", mixed_scene()),
    ]
    results = [bench_case(label, f, sc, args.sizes, args.baseline, args.repeat, args.seed)
               for label, f, sc in cases]

    head = f"{'case':44s} {'pairs':>5s} " + " ".join(f"{'m=' + format(m, '.0e'):>12s}" for m in args.sizes)
    head += f" {'py loop':>10s} {'ratio':>8s} {'1 call':>8s}"
    print("configurations per second (pair_distances_batch; py loop = scalar reference per config)")
    print(head)
    print("-" * len(head))
    for r in results:
        rates = " ".join(f"{row['configs_per_s']:12.3e}" for row in r["batch"])
        base = r["baseline"]["configs_per_s"]
        ratio = r["batch"][-1]["configs_per_s"] / base
        print(f"{r['case']:44s} {r['pairs']:5d} {rates} {base:10.3e} {ratio:7.0f}x "
              f"{r['single_call_us']:6.1f}us")
    worst = max(r["max_abs_diff_vs_scalar"] for r in results)
    print(f"max |batch - scalar reference| over checked configurations: {worst:.2e} m")

    if args.json:
        doc = {
            "benchmark": "planar_backend",
            "python": platform.python_version(),
            "numpy": np.__version__,
            "machine": platform.machine(),
            "cpus": os.cpu_count(),
            "sizes": args.sizes,
            "repeat": args.repeat,
            "seed": args.seed,
            "results": results,
        }
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(doc, indent=2))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
