"""Cell-tree refinement orders (issue 9): certified volume per query against the uniform grid.

A. The 3-joint planar arm (configs/problems/three_link.yaml, planar backend, link bound): the
   certified FREE fraction of uniform grids of N^3 cells (N^3 queries), and the queries a
   budgeted tree needs to reach the same FREE fraction, for the ``promise`` order and the
   ``volume`` order (largest box first, the order of cspace_ompl 0.1.0): the ratio grid queries /
   tree queries (target >= 3 for ``promise``).
B. panda_collision in a MotionBenchMaker scene (coal, link bound): a tree of 20000 queries in
   each order; FREE leaves, their volume fraction, and an audit of every FREE leaf against
   exact collision queries at its centre, corners and random interior points (target: >= 200
   FREE leaves, no colliding probe).

    python scripts/bench_tree.py [--grids 12 16 24 32] [--budget 20000] [--audit 24]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from cspace_ompl.distance import ExactDistance
from cspace_ompl.maps.cells import Label, make_certifier
from cspace_ompl.maps.grid import UniformGrid
from cspace_ompl.maps.tree import CellTree
from cspace_ompl.problem import load_mbm_problem, load_problem

ROOT = Path(__file__).resolve().parents[1]
FREE = int(Label.FREE)


def table(title: str, head: list[str], rows: list[list]) -> None:
    print(f"\n## {title}\n")
    print("| " + " | ".join(head) + " |")
    print("|" + " --- |" * len(head))
    for r in rows:
        print("| " + " | ".join(f"{v:.4g}" if isinstance(v, float) else str(v) for v in r) + " |")


def queries_to_reach(cert, order: str, target: float, cap: int, step: int = 256) -> tuple[int, float]:
    """Queries a tree (r_min 1e-3 m) spends until its FREE fraction reaches ``target`` (or cap)."""
    tree = CellTree.start(cert, r_min=1e-3, budget=cap, order=order)
    while True:
        done = tree.build_step(step)
        free = tree.volume_fractions().free
        if free >= target or done:
            return tree.queries, free


def part_a(grids: list[int]) -> list[list]:
    p = load_problem(ROOT / "configs/problems/three_link.yaml")
    rows = []
    for N in grids:
        cert = make_certifier(p.robot, p.scene, "link", "planar")
        t = time.perf_counter()
        grid = UniformGrid.build(cert, N)
        grid_s = time.perf_counter() - t
        target = grid.volume_fractions().free
        row = [N, N ** 3, target, grid_s]
        for order in ("promise", "volume"):
            cert = make_certifier(p.robot, p.scene, "link", "planar")
            t = time.perf_counter()
            q, free = queries_to_reach(cert, order, target, cap=4 * N ** 3, step=max(16, N ** 3 // 256))
            row += [q, free, N ** 3 / q, time.perf_counter() - t]
        rows.append(row)
    table("A. three_link: queries to reach a uniform grid's certified FREE fraction",
          ["N", "grid queries", "grid FREE", "grid s",
           "promise queries", "promise FREE", "grid/promise", "promise s",
           "volume queries", "volume FREE", "grid/volume", "volume s"], rows)
    return rows


def audit(tree: CellTree, exact: ExactDistance, per_leaf: int, rng) -> tuple[int, int, int]:
    """(FREE leaves, probes, colliding probes): centre, 2^n corners (random 16 of them) and
    ``per_leaf`` random interior points of every FREE leaf."""
    lo, hi, lab = tree.leaves()
    sel = np.flatnonzero(lab == FREE)
    probes, bad = 0, 0
    for k in sel.tolist():
        a, b = lo[k], hi[k]
        corners = a + (b - a) * rng.integers(0, 2, (16, a.shape[0]))
        inner = a + (b - a) * rng.random((per_leaf, a.shape[0]))
        P = np.vstack([0.5 * (a + b), corners, inner])
        probes += P.shape[0]
        bad += int(exact.in_collision_batch(P).sum())
    return sel.size, probes, bad


def part_b(budget: int, per_leaf: int) -> list[list]:
    req = Path(ROOT).parent / "shared/mbm/panda/table_pick_panda/request0001.yaml"
    if not req.is_file():
        print(f"\n(B skipped: {req} not found)")
        return []
    p = load_mbm_problem(req)
    rows = []
    for order in ("promise", "volume"):
        cert = make_certifier(p.robot, p.scene, "link", "coal")
        t = time.perf_counter()
        tree = CellTree.start(cert, r_min=1e-3, budget=budget, order=order)
        while not tree.build_step(1024):
            pass
        secs = time.perf_counter() - t
        exact = ExactDistance(p.robot, p.scene, "coal")
        n_free, probes, bad = audit(tree, exact, per_leaf, np.random.default_rng(0))
        vf = tree.volume_fractions()
        rows.append([order, tree.queries, n_free, vf.free, vf.occupied, secs, probes, bad])
    table(f"B. panda_collision, {req.parent.name}/{req.name}: trees of {budget} queries",
          ["order", "queries", "FREE leaves", "FREE fraction", "OCCUPIED fraction", "build s",
           "audit probes", "colliding probes"], rows)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--grids", type=int, nargs="+", default=[12, 16, 24, 32])
    ap.add_argument("--budget", type=int, default=20000)
    ap.add_argument("--audit", type=int, default=24, help="random interior probes per FREE leaf")
    ap.add_argument("--parts", default="a,b")
    ap.add_argument("--json", metavar="OUT")
    args = ap.parse_args(argv)
    out = {}
    if "a" in args.parts:
        out["three_link"] = part_a(args.grids)
    if "b" in args.parts:
        out["panda"] = part_b(args.budget, args.audit)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
