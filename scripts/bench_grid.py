#!/usr/bin/env python
"""Benchmark: uniform-grid certification of the seed's 2R arm, for each displacement bound.

For a 512 x 512 grid (``--resolution``) it reports, per bound (global, joint, link without and
with the local radii of cells that the configuration-free bound leaves UNKNOWN): build time,
cells per second, certified FREE / OCCUPIED / UNKNOWN fractions, and the FREE fraction against the
true free fraction (Monte Carlo, ``--samples`` uniform configurations checked with the exact
backend). The baseline in the same run is the raw exact-distance throughput of the backend over the
same number of configurations (the grid's cell centres): ``overhead`` = build time / raw time is
what certification costs on top of the distance queries.

    python scripts/bench_grid.py [--resolution 512] [--samples 200000] [--backend planar]
                                 [--json OUT] [--repeat 1]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from pathlib import Path

import numpy as np

from cspace_ompl.distance import ExactDistance
from cspace_ompl.maps.cells import Certifier, make_certifier
from cspace_ompl.maps.grid import UniformGrid
from cspace_ompl.versions import library_versions

ROOT = Path(__file__).resolve().parents[1]


def seed_problem():
    """The seed lesson's 2R arm and its two boxes (configs/problems/seed_2r.yaml)."""
    from cspace_ompl.problem import load_problem

    return load_problem(ROOT / "configs" / "problems" / "seed_2r.yaml")


def pick_backend(robot, scene, wanted: str | None) -> str:
    if wanted:
        return wanted
    try:
        ExactDistance(robot, scene, "planar")
        return "planar"
    except Exception:  # the planar backend is missing or cannot handle the scene
        return "coal"


def best_time(fn, repeat: int) -> tuple[float, object]:
    best, out = math.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--resolution", type=int, default=512, help="cells per joint (default 512)")
    ap.add_argument("--samples", type=int, default=200_000, help="Monte Carlo samples (default 200k)")
    ap.add_argument("--backend", default=None, help="planar (default when available) or coal")
    ap.add_argument("--bounds", default="global,joint,link-nolocal,link",
                    help="comma-separated bound kinds (link-nolocal: link without local radii)")
    ap.add_argument("--repeat", type=int, default=1, help="timing repetitions (best is kept)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", dest="json_out", default=None, help="write the results as JSON here")
    args = ap.parse_args(argv)

    problem = seed_problem()
    robot, scene = problem.robot, problem.scene
    backend = pick_backend(robot, scene, args.backend)
    N = args.resolution
    cells = N ** robot.n

    # Baseline: raw exact distances at the same configurations (the cell centres), same batching.
    exact = ExactDistance(robot, scene, backend)
    probe = UniformGrid.start(make_certifier(robot, scene, "link", backend), N)
    centres = probe.centres(np.arange(cells, dtype=np.int64))

    def raw():
        for i in range(0, cells, probe.batch):
            exact.pair_distances_batch(centres[i:i + probe.batch])

    t_raw, _ = best_time(raw, args.repeat)

    # Ground truth: Monte Carlo free fraction with the exact backend.
    rng = np.random.default_rng(args.seed)
    Q = rng.uniform(robot.lower, robot.upper, size=(args.samples, robot.n))
    t = time.perf_counter()
    free_mc = float(np.mean(~exact.in_collision_batch(Q)))
    t_mc = time.perf_counter() - t
    se = math.sqrt(free_mc * (1 - free_mc) / args.samples)

    rows = []
    for kind in args.bounds.split(","):
        cert = make_certifier(robot, scene, kind.split("-")[0], backend)
        if kind.endswith("-nolocal"):  # the link bound without local radii: the baseline
            cert = Certifier(cert.distance, cert.bound, local=False)
        t_build, grid = best_time(lambda cert=cert: UniformGrid.build(cert, N), args.repeat)
        vf = grid.volume_fractions()
        # The certified free set is inside the true free set, so this ratio is at most 1
        # (up to Monte Carlo error).
        rows.append({
            "bound": kind, "cells": cells, "build_s": t_build, "cells_per_s": cells / t_build,
            "raw_s": t_raw, "raw_per_s": cells / t_raw, "overhead": t_build / t_raw,
            "free": vf.free, "occupied": vf.occupied, "unknown": vf.unknown,
            "true_free": free_mc, "free_ratio": vf.free / free_mc if free_mc else float("nan"),
            "occupied_ratio": vf.occupied / (1 - free_mc) if free_mc < 1 else float("nan"),
        })

    print(f"2R seed arm, {N}x{N} grid ({cells} cells), backend {backend}; "
          f"true free fraction {free_mc:.4f} +- {se:.4f} ({args.samples} samples, {t_mc:.2f} s)")
    print(f"baseline: raw exact distance {cells / t_raw:,.0f} configurations/s ({t_raw:.2f} s)")
    head = ("bound", "build [s]", "cells/s", "overhead", "FREE", "OCC", "UNKNOWN", "FREE/true", "OCC/true")
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join("---" for _ in head) + "|")
    for r in rows:
        print(f"| {r['bound']} | {r['build_s']:.2f} | {r['cells_per_s']:,.0f} | {r['overhead']:.2f}x | "
              f"{r['free']:.4f} | {r['occupied']:.4f} | {r['unknown']:.4f} | {r['free_ratio']:.4f} | "
              f"{r['occupied_ratio']:.4f} |")
    if args.json_out:
        out = {"problem": "seed_2r", "resolution": N, "backend": backend, "samples": args.samples,
               "true_free": free_mc, "true_free_stderr": se, "rows": rows,
               "versions": library_versions(), "machine": platform.platform()}
        Path(args.json_out).write_text(json.dumps(out, indent=2))
        print(f"wrote {args.json_out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
