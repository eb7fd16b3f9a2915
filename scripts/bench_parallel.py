#!/usr/bin/env python
"""Benchmark: map builds and benchmark sweeps on 1 and on N Dask workers, and what a cluster buys.

Every ratio is measured in this run against the serial path of the same run (``workers=1``: no
Dask at all):

* Dask's per-task overhead: trivial tasks through ``client.submit`` + ``as_completed`` (what a
  block must outweigh), and the start of a local cluster (workers importing cspace_ompl);
* a planar arm's grid (``configs/problems/three_link.yaml``, ``--resolution`` 48: 110,592 cells,
  and a bigger one, ``--big`` 160: 4.1M cells) and the Panda's (``panda_table_shelf``, N = 4,
  and a covering of 1024 samples): serial, on a running cluster (``warm``) and, for the first,
  as the CLI does it (``cold``: the cluster started for the build); every parallel map is
  checked bit-identical;
* ``bench mbm`` on one MotionBenchMaker Panda set (``--mbm-set``, first ``--mbm-limit`` requests),
  serially and on the running cluster, both warmed by one request first (the Panda loaded, the
  compiled kernels read from their cache, on every worker);
* on paper, from the measured overhead and per-cell cost: the block size and the speedup of a
  64-worker cluster on a 16.7M-cell grid (``configs/problems/four_link.yaml`` at 64 per joint).

    python scripts/bench_parallel.py [--workers 2] [--resolution 48] [--big 160] [--no-panda]
                                     [--mbm-set DIR] [--mbm-limit 12] [--json OUT]

The machine is shared: other people's jobs change the absolute times from run to run; the ratios
of one run are what this reports.
"""

from __future__ import annotations

import argparse
import io
import json
import logging
import math
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
THREE = ROOT / "configs" / "problems" / "three_link.yaml"
PANDA = ROOT / "configs" / "problems" / "panda_table_shelf.yaml"
MBM = Path("/work/shared/mbm/panda/box_panda")


def _same(a, b) -> bool:
    x, y = a.to_arrays(), b.to_arrays()
    return sorted(x) == sorted(y) and all(np.asarray(x[k]).tobytes() == np.asarray(y[k]).tobytes()
                                          for k in x)


def _timed(fn):
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def _overhead(client, n: int = 400) -> float:
    """Seconds per trivial task (submit + as_completed), the best of three rounds."""
    from cspace_ompl.parallel import run_tasks

    best = math.inf
    for _ in range(3):
        t = time.perf_counter()
        run_tasks(client, abs, [(i,) for i in range(n)], lambda i, r: None)
        best = min(best, (time.perf_counter() - t) / n)
    return best


def _burn(seconds: float) -> float:
    """Pure-Python work for about ``seconds`` on an idle core; returns its wall time."""
    t = time.perf_counter()
    x = 0
    for i in range(int(seconds * 2e7)):
        x += i
    return time.perf_counter() - t


def _ceiling(client, workers: int, fn, *args) -> float:
    """How many cores the workers get right now for ``fn(*args)``: the task run alone, then on
    every worker at once (1 task's wall time x workers / the batch's wall time)."""
    client.gather([client.submit(fn, *args, pure=False) for _ in range(workers)])  # warm up
    t1, _ = _timed(lambda: client.submit(fn, *args, pure=False).result())
    tn, _ = _timed(lambda: client.gather([client.submit(fn, *args, pure=False)
                                          for _ in range(workers)]))
    return workers * t1 / tn


def _preload(spec, robot_hash: str, scene_hash: str, backend: str) -> None:
    """On a worker: the problem and its certifier loaded (and cached) before timing."""
    from cspace_ompl.maps.parallel_build import worker_certifier

    worker_certifier(spec, robot_hash, scene_hash, "link", backend)


def _build_rows(client, path: Path, method: str, workers: int, cold: bool,
                **params) -> list[dict]:
    """One map built serially, on the running cluster (``warm``: its workers have the problem
    loaded), and (``cold``) as the CLI builds it with ``--workers``: the cluster started for
    the build."""
    from cspace_ompl.distance import default_backend_name
    from cspace_ompl.maps.build import build_map
    from cspace_ompl.parallel import Parallel
    from cspace_ompl.problem import load_problem
    from cspace_ompl.problem_spec import ProblemSpec

    problem, spec = load_problem(path), ProblemSpec.from_file(path)
    address = client.scheduler.address
    client.run(_preload, spec, problem.robot.content_hash(), problem.scene.content_hash(),
               problem.backend or default_backend_name(problem.robot))

    def build(parallel=None):
        return build_map(problem.robot, problem.scene, method=method, backend=problem.backend,
                         progress=False, parallel=parallel, spec=spec, **params)

    t1, serial = _timed(build)
    what = ", ".join(f"{k}={v}" for k, v in params.items())
    case = f"{method} {problem.name} {what} ({serial.queries} queries)"
    runs = [("warm cluster", Parallel(scheduler=address))]
    if cold:
        runs.append(("cold (cluster started)", Parallel(workers=workers)))
    rows = []
    for how, parallel in runs:
        tw, par = _timed(lambda parallel=parallel: build(parallel))
        rows.append({"case": case, "how": how, "serial_s": t1, "parallel_s": tw,
                     "speedup": t1 / tw, "identical": _same(serial, par)})
    return rows


def _mbm_rows(address: str, folder: Path, limit: int) -> list[dict]:
    from cspace_ompl.bench import mbm_sweep
    from cspace_ompl.parallel import Parallel

    kw = dict(approxes=("inner", "exact"), limit=limit, time=2.0)
    # Warm both sides first (one request): the robot loaded, the compiled kernels read from
    # numba's cache, OMPL's first planner set up, here and on every worker.
    warm = dict(kw, limit=1)
    mbm_sweep(folder, stream=io.StringIO(), **warm)
    for _ in range(2):  # the tasks of one request may all land on one worker: twice
        mbm_sweep(folder, stream=io.StringIO(), parallel=Parallel(scheduler=address), **warm)
    t1, serial = _timed(lambda: mbm_sweep(folder, stream=io.StringIO(), **kw))
    tw, par = _timed(lambda: mbm_sweep(folder, stream=io.StringIO(),
                                       parallel=Parallel(scheduler=address), **kw))
    order = [(r["request"], r["mode"]) for r in serial] == [(r["request"], r["mode"]) for r in par]
    return [{"case": f"bench mbm {folder.name}, {limit} problems x 3 modes", "serial_s": t1,
             "parallel_s": tw, "speedup": t1 / tw, "how": "warm cluster",
             "identical": order}]


def _planar_block(spec, task) -> None:
    from cspace_ompl.maps.parallel_build import certify_block

    certify_block(spec, task, 1000, 1000 + 65536)


def _per_cell(client, spec, problem, resolution: int) -> tuple[float, float]:
    """Seconds per grid cell on a worker (one block of 32768 cells), and the cores the workers
    get for such blocks (:func:`_ceiling`)."""
    from cspace_ompl.maps.cells import make_certifier
    from cspace_ompl.maps.grid import UniformGrid
    from cspace_ompl.maps.parallel_build import CellTask, certify_block

    grid = UniformGrid.certifying(make_certifier(problem.robot, problem.scene, "link",
                                                 problem.backend), (resolution,) * problem.robot.n)
    task = CellTask.of(grid)

    def run():
        t = time.perf_counter()
        certify_block(spec, task, 1000, 1000 + 32768)
        return time.perf_counter() - t

    client.submit(run, pure=False).result()  # the worker loads the problem first
    cost = min(client.submit(run, pure=False).result() for _ in range(3)) / 32768
    return cost, _ceiling(client, len(client.scheduler_info()["workers"]), _planar_block, spec,
                          task)


def _projection(overhead: float, per_cell: float, workers: int = 64,
                cells: int = 64 ** 4) -> dict:
    """Block size and speedup of a cluster, on paper.

    A block of B cells costs B c on a worker plus the overhead o; the scheduler and the client
    handle blocks one at a time, o each. Blocks of B >= o / (0.02 c) keep the overhead below
    2 %; W workers then finish in T_W = (G / W) c (1 + o / (B c)) + B c (the last block's tail),
    as long as the client keeps up: it handles G / B blocks at o each, which must stay below T_W.
    """
    b = max(1024, int(math.ceil(overhead / (0.02 * per_cell))))
    t1 = cells * per_cell
    blocks = max(1, cells // b)
    tw = (cells / workers) * per_cell * (1 + overhead / (b * per_cell)) + b * per_cell
    tw = max(tw, blocks * overhead)
    return {"workers": workers, "cells": cells, "block": b, "blocks": blocks,
            "serial_s": t1, "cluster_s": tw, "speedup": t1 / tw}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--resolution", type=int, default=48)
    ap.add_argument("--big", type=int, default=160, help="a bigger grid (0: skip)")
    ap.add_argument("--no-panda", dest="panda", action="store_false",
                    help="skip the Panda grid (N=4) and covering (1024 samples)")
    ap.add_argument("--mbm-set", type=Path, default=MBM)
    ap.add_argument("--mbm-limit", type=int, default=12)
    ap.add_argument("--json", type=Path, help="write the results as JSON")
    args = ap.parse_args(argv)

    from cspace_ompl.parallel import Parallel, dask_client
    from cspace_ompl.problem import load_problem
    from cspace_ompl.problem_spec import ProblemSpec
    from cspace_ompl.versions import library_versions

    logging.basicConfig(level=logging.WARNING)
    problem = load_problem(THREE)
    spec = ProblemSpec.from_file(THREE)
    t = time.perf_counter()
    with dask_client(Parallel(workers=args.workers)) as client:
        client.run(lambda: __import__("cspace_ompl.maps.parallel_build"))
        start = time.perf_counter() - t
        address = client.scheduler.address
        overhead = _overhead(client)
        ceiling = _ceiling(client, args.workers, _burn, 0.3)
        per_cell, grid_ceiling = _per_cell(client, spec, problem, args.resolution)
        rows = _build_rows(client, THREE, "grid", args.workers, True, resolution=args.resolution)
        if args.big:
            rows += _build_rows(client, THREE, "grid", args.workers, False, resolution=args.big)
        if args.panda:
            rows += _build_rows(client, PANDA, "grid", args.workers, False, resolution=4)
            rows += _build_rows(client, PANDA, "covering", args.workers, False, samples=1024)
        if args.mbm_set.is_dir() and args.mbm_limit > 0:
            rows += _mbm_rows(address, args.mbm_set, args.mbm_limit)
    proj = _projection(overhead, per_cell)

    print(f"{args.workers} local workers; cluster start (workers importing cspace_ompl): "
          f"{start:.2f} s; Dask overhead per task: {overhead * 1e3:.2f} ms; grid cell on a "
          f"worker ({problem.name}): {per_cell * 1e6:.2f} us")
    print(f"cores the {args.workers} workers got (the same task alone, then on every worker at "
          f"once): {ceiling:.2f} of {args.workers} for pure Python, {grid_ceiling:.2f} for blocks "
          f"of {problem.name} cells (numpy): the ceilings of the speedups below\n")
    head = f"{'case':<58} {'how':<24} {'1 worker':>9} {args.workers:>2} workers {'speedup':>8}  same"
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['case']:<58} {r['how']:<24} {r['serial_s']:>8.2f}s {r['parallel_s']:>9.2f}s "
              f"{r['speedup']:>7.2f}x  {'yes' if r['identical'] else 'NO'}")
    print(f"\nOn paper, {proj['workers']} workers, {proj['cells']:,} cells at "
          f"{per_cell * 1e6:.2f} us and {overhead * 1e3:.2f} ms per task: blocks of "
          f"{proj['block']:,} cells ({proj['blocks']:,} blocks) keep the overhead below 2 %; "
          f"{proj['serial_s']:.0f} s serial -> {proj['cluster_s']:.1f} s, "
          f"{proj['speedup']:.0f}x.")
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "start_s": start, "ceiling": ceiling,
                                         "grid_ceiling": grid_ceiling,
                                         "overhead_s": overhead, "per_cell_s": per_cell,
                                         "projection": proj, "versions": library_versions()},
                                        indent=2) + "\n")
    return 0 if all(r["identical"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
