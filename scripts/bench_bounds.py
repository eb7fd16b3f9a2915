"""Tightness of the displacement bounds: sampled largest displacement over rho_i, per link.

For random cells (centre uniform in the joint box, half-widths uniform in [lo, hi] rad) the
largest displacement of each body's probe points found by sampling the cell is compared with the
certified bound rho_g = sum_j R[g, j] delta_j. A ratio above 1 would be a soundness bug; a ratio
near 1 means the bound is tight. The baseline in the same run is the seed's global rule
(L |delta|_2, the errata's Euclidean constant), which every body would have to use without
per-link radii.

    python scripts/bench_bounds.py [--robot panda_collision] [--cells 40] [--samples 60] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from cspace_ompl.bounds import joint_radii, sampled_max_displacement
from cspace_ompl.robot import load_robot


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="panda_collision")
    ap.add_argument("--cells", type=int, default=40)
    ap.add_argument("--samples", type=int, default=60)
    ap.add_argument("--half", default="0.02,0.2", help="range of cell half-widths [rad]")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", metavar="OUT")
    args = ap.parse_args(argv)
    lo, hi = (float(v) for v in args.half.split(","))
    robot = load_robot(args.robot)
    R = joint_radii(robot)
    Rj = R.max(axis=0)
    L = float(np.linalg.norm(Rj))
    rng = np.random.default_rng(args.seed)
    names = robot.geometry_names
    ratio_link = [[] for _ in names]
    ratio_global = [[] for _ in names]
    t0 = time.perf_counter()
    for _ in range(args.cells):
        c = rng.uniform(robot.lower, robot.upper)
        h = rng.uniform(lo, hi, robot.n)
        found = sampled_max_displacement(robot, c, h, args.samples, rng)
        rho = R @ h
        glob = L * float(np.linalg.norm(h))
        for g in range(len(names)):
            if rho[g] > 0:
                ratio_link[g].append(found[g] / rho[g])
                ratio_global[g].append(found[g] / glob)
    elapsed = time.perf_counter() - t0
    rows = []
    print(f"{robot.name}: {args.cells} cells x {args.samples} samples, half-widths in "
          f"[{lo}, {hi}] rad, {elapsed:.1f} s")
    print(f"{'body':32s} {'median':>8s} {'max':>8s} {'global median':>14s} {'link/global gain':>17s}")
    for g, name in enumerate(names):
        if not ratio_link[g]:
            continue
        med, mx = float(np.median(ratio_link[g])), float(np.max(ratio_link[g]))
        gmed = float(np.median(ratio_global[g]))
        rows.append({"body": name, "median": med, "max": mx, "global_median": gmed})
        print(f"{name:32s} {med:8.3f} {mx:8.3f} {gmed:14.3f} {med / gmed:16.1f}x")
    worst = max(r["max"] for r in rows)
    print(f"largest ratio over all bodies: {worst:.3f} (must be <= 1: the bound is sound)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"robot": robot.name, "rows": rows, "cells": args.cells,
                       "samples": args.samples}, f, indent=2)
    return 0 if worst <= 1.0 + 1e-9 else 1


if __name__ == "__main__":
    sys.exit(main())
