#!/usr/bin/env python
"""Benchmark: certified volume per distance query, and lazy per-state cost on the Panda.

Part A (2R arm, configs/problems/seed_2r.yaml, ``link`` bound): certified FREE / OCCUPIED
fractions against the distance queries spent, for a uniform grid (``cspace_ompl.maps.grid``; the
row is skipped when the module is missing), the adaptive tree (binary and 2^n splits) and the
sample covering, at the same query budgets. Grid and tree fractions are exact sums of cell
volumes; the covering's are Monte Carlo estimates (standard error printed). The baseline in the
same run is the true free fraction (Monte Carlo with the exact backend).

Part B (panda_collision, 7 joints, ``link`` bound, coal): a lazy tree and a lazy covering answer
K states one at a time, as an OMPL state-validity checker would: ``uniform`` (independent uniform
states, what a sampler asks) and ``local`` (a random walk with 0.1 rad steps, restarted every 50
states: what extensions and motion checks ask). Per window of states: fraction answered without a
new distance query, distance queries per state, microseconds per state, and the label mix. The
baseline is one exact distance query per state (what a plain checker costs). Two scenes: a small
table with two boxes, and configs/problems/panda_table_shelf.yaml.

Ball volume (part B): the lazy covering's FREE balls are weighted-L1 balls, each of volume
(2 r)^n / (n! prod_j u_j) in its own metric u (local radii: cspace_ompl/maps/covering.py); the
rows report the mean FREE ball volume and the certified FREE volume per distance query (sum of
the balls' volumes over the queries, as fractions of the joint box; overlaps counted twice), with
the same covering without local radii as the baseline in the same run.

Part D (same Panda scenes): short straight motions (``--motion-length`` rad in the Euclidean joint
norm) from free states, proven free or not by the certified bisection check
(:func:`cspace_ompl.segment.certify_segment`, the baseline), by the lazy covering's ball walk
(adding balls where needed, reused across motions) and by the lazy tree's leaf walk.

    python scripts/bench_maps.py [--budgets 256 1024 4096 16384] [--states 1000] [--quick]
                                 [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from pathlib import Path

import numpy as np

from cspace_ompl.bounds import DisplacementBound
from cspace_ompl.distance import ExactDistance
from cspace_ompl.maps.cells import Certifier, Label
from cspace_ompl.maps.covering import SampleCovering
from cspace_ompl.maps.tree import CellTree
from cspace_ompl.problem import load_problem
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import Obstacle, Scene

ROOT = Path(__file__).resolve().parents[1]


def certifier_for(robot, scene, backend: str, bound: str = "link", local: bool = True) -> Certifier:
    dist = ExactDistance(robot, scene, backend)
    return Certifier(dist, DisplacementBound.build(robot, dist.pairs, bound), local=local)


def without_local(cert: Certifier) -> Certifier:
    """The same distance object and bound, without local radii (the baseline)."""
    return Certifier(cert.distance, cert.bound, local=False)


def free_ball_volumes(cov: SampleCovering) -> np.ndarray:
    """Volumes of the FREE balls, as fractions of the joint box (module docstring)."""
    _, R, L, _ = cov.balls()
    W = cov.ball_weights()
    free = (L == Label.FREE) & (R > 0)
    n = cov.n
    logv = (n * np.log(2 * R[free]) - math.lgamma(n + 1) - np.log(W[free]).sum(axis=1)
            - float(np.log(cov.upper - cov.lower).sum()))
    return np.exp(logv)


def problem_certifier(name: str) -> Certifier:
    prob = load_problem(ROOT / "configs" / "problems" / f"{name}.yaml")
    return certifier_for(prob.robot, prob.scene, prob.backend)


def table_certifier() -> Certifier:
    robot = load_robot("panda_collision")
    scene = Scene(obstacles=(
        Obstacle("table", "box", (0.6, 1.0, 0.04), (0.65, 0.0, 0.28)),
        Obstacle("box1", "box", (0.15, 0.15, 0.2), (0.55, 0.25, 0.4)),
        Obstacle("box2", "box", (0.1, 0.1, 0.3), (0.6, -0.3, 0.45)),
    ))
    return certifier_for(robot, scene, "coal")


# ============================================================================ part A
def volume_rows(budgets: list[int]) -> tuple[list[dict], float]:
    try:
        from cspace_ompl.maps.grid import UniformGrid
    except ImportError:
        UniformGrid = None
    rows = []
    cert0 = problem_certifier("seed_2r")
    rng = np.random.default_rng(0)
    probe = rng.uniform(cert0.robot.lower, cert0.robot.upper, size=(200_000, cert0.robot.n))
    true_free = float(np.mean(cert0.distance.distance_batch(probe) > 0.0))
    for B in budgets:
        runs = []
        if UniformGrid is not None:
            N = max(1, int(round(math.sqrt(B))))
            runs.append((f"grid {N}x{N}", lambda N=N: UniformGrid.build(problem_certifier("seed_2r"), N)))
        runs.append(("tree binary", lambda B=B: CellTree.start(problem_certifier("seed_2r"), r_min=1e-3,
                                                              budget=B).build()))
        runs.append(("tree 2^n", lambda B=B: CellTree.start(problem_certifier("seed_2r"), r_min=1e-3,
                                                           split="full", budget=B).build()))
        runs.append(("covering", lambda B=B: SampleCovering.start(problem_certifier("seed_2r"),
                                                                  samples=16 * B, budget=B).build()))
        for name, make in runs:
            t = time.perf_counter()
            m = make()
            dt = time.perf_counter() - t
            row = {"budget": B, "method": name, "queries": m.queries, "seconds": dt}
            if isinstance(m, SampleCovering):
                v = m.volume_estimate(probes=100_000)
                row.update(free=v.free, occupied=v.occupied, free_se=v.free_stderr,
                           occupied_se=v.occupied_stderr, dispersion=m.dispersion().value)
            else:
                v = m.volume_fractions()
                row.update(free=v.free, occupied=v.occupied, free_se=0.0, occupied_se=0.0)
            row["unknown"] = max(0.0, 1.0 - row["free"] - row["occupied"])
            row["free_per_kquery"] = 1000.0 * row["free"] / max(1, row["queries"])
            rows.append(row)
    return rows, true_free


def print_volume(rows: list[dict], true_free: float) -> None:
    print(f"\nA. 2R arm (seed_2r, link bound): certified volume vs distance queries "
          f"(true free fraction {true_free:.4f}, Monte Carlo 200k)")
    print(f"{'budget':>7} {'method':<14} {'queries':>8} {'free':>8} {'+-':>7} {'occupied':>9} "
          f"{'unknown':>8} {'free/true':>9} {'s':>7}")
    for r in rows:
        se = f"{r['free_se']:.4f}" if r["free_se"] else "exact"
        print(f"{r['budget']:>7} {r['method']:<14} {r['queries']:>8} {r['free']:>8.4f} {se:>7} "
              f"{r['occupied']:>9.4f} {r['unknown']:>8.4f} {r['free'] / true_free:>9.3f} "
              f"{r['seconds']:>7.2f}")


# ============================================================================ part B
def workload(robot, kind: str, K: int, rng: np.random.Generator, step: float = 0.1) -> np.ndarray:
    lo, hi = robot.lower, robot.upper
    if kind == "uniform":
        return rng.uniform(lo, hi, size=(K, robot.n))
    Q = np.empty((K, robot.n))
    q = rng.uniform(lo, hi)
    for k in range(K):
        if k % 50 == 0:
            q = rng.uniform(lo, hi)
        else:
            q = np.clip(q + rng.normal(scale=step, size=robot.n), lo, hi)
        Q[k] = q
    return Q


def run_states(structure, Q: np.ndarray, windows: list[int]) -> dict:
    """Ask for every state in turn; per window: hit rate, queries/state, us/state, label mix."""
    labels = np.empty(Q.shape[0], dtype=np.uint8)
    spent = np.empty(Q.shape[0], dtype=np.int64)
    us = np.empty(Q.shape[0])
    ask = structure.query_or_add
    for k, q in enumerate(Q):
        q0 = structure.queries
        t = time.perf_counter()
        labels[k] = int(ask(q))
        us[k] = (time.perf_counter() - t) * 1e6
        spent[k] = structure.queries - q0
    out = []
    edges = [0] + [w for w in windows if w < Q.shape[0]] + [Q.shape[0]]
    for a, b in zip(edges[:-1], edges[1:]):
        s = slice(a, b)
        hit = spent[s] == 0
        out.append({
            "states": f"{a}-{b}",
            "hit_rate": float(np.mean(hit)),
            "queries_per_state": float(np.mean(spent[s])),
            "us_per_state": float(np.mean(us[s])),
            "us_per_hit": float(np.mean(us[s][hit])) if hit.any() else math.nan,
            "queries_per_miss": float(np.mean(spent[s][~hit])) if (~hit).any() else math.nan,
            "free": float(np.mean(labels[s] == Label.FREE)),
            "occupied": float(np.mean(labels[s] == Label.OCCUPIED)),
            "unknown": float(np.mean(labels[s] == Label.UNKNOWN)),
        })
    return {"windows": out, "total_queries": int(spent.sum()), "mean_us": float(us.mean())}


def panda_rows(K: int, r_min: float) -> list[dict]:
    rows = []
    windows = [100, 300]
    for scene_name, make in (("table", table_certifier),
                             ("table_shelf", lambda: problem_certifier("panda_table_shelf"))):
        cert = make()
        robot = cert.robot
        rng = np.random.default_rng(1)
        Qb = rng.uniform(robot.lower, robot.upper, size=(300, robot.n))
        t = time.perf_counter()
        D = cert.distance.pair_distances_batch(Qb)
        base_us = (time.perf_counter() - t) / Qb.shape[0] * 1e6
        t = time.perf_counter()
        for q in Qb[:100]:
            cert.distance.distance(q)
        single_us = (time.perf_counter() - t) / 100 * 1e6
        true_free = float(np.mean(D.min(axis=1) > 0.0))
        for wl in ("uniform", "local"):
            Q = workload(robot, wl, K, np.random.default_rng(2))
            for name, structure in (("lazy tree", CellTree.lazy(make(), r_min=r_min)),
                                    ("lazy covering", SampleCovering.lazy(make())),
                                    ("covering, no local", SampleCovering.lazy(without_local(make())))):
                res = run_states(structure, Q, windows)
                extra = {}
                if isinstance(structure, CellTree):
                    st = structure.depth_stats()
                    extra = {"nodes": int(st["nodes"]), "mean_depth": st["mean_depth"],
                             "max_depth": st["max_depth"]}
                else:
                    _, R, L, _ = structure.balls()
                    fr = R[L == Label.FREE]
                    vol = free_ball_volumes(structure)
                    extra = {"balls": int(R.size),
                             "median_free_radius_m": float(np.median(fr)) if fr.size else 0.0,
                             "mean_free_ball_volume": float(vol.mean()) if vol.size else 0.0,
                             "free_volume_per_query": float(vol.sum()) / max(structure.queries, 1)}
                rows.append({"scene": scene_name, "workload": wl, "structure": name,
                             "exact_query_us": single_us, "exact_batch_us": base_us,
                             "true_free": true_free, **res, **extra})
    return rows


def print_panda(rows: list[dict], K: int) -> None:
    print(f"\nB. panda_collision, 7 joints, link bound, coal: {K} states asked one at a time "
          "(query_or_add)")
    print("   hit = answered without a new distance query; q/state = distance queries per state; "
          "q/miss = per state that needed work")
    hdr = (f"{'scene':<12} {'workload':<8} {'structure':<14} {'states':<9} {'hit':>6} "
           f"{'q/state':>8} {'q/miss':>7} {'us/state':>9} {'us/hit':>7} {'free':>6} {'occ':>5} {'unk':>5}")
    print(hdr)
    for r in rows:
        for w in r["windows"]:
            print(f"{r['scene']:<12} {r['workload']:<8} {r['structure']:<14} {w['states']:<9} "
                  f"{w['hit_rate']:>6.3f} {w['queries_per_state']:>8.2f} {w['queries_per_miss']:>7.1f} "
                  f"{w['us_per_state']:>9.0f} {w['us_per_hit']:>7.0f} {w['free']:>6.3f} "
                  f"{w['occupied']:>5.2f} {w['unknown']:>5.2f}")
    print("\n   baseline (plain checker): one exact distance query per state")
    seen = set()
    for r in rows:
        if r["scene"] in seen:
            continue
        seen.add(r["scene"])
        print(f"   {r['scene']:<12} {r['exact_query_us']:7.0f} us/state single call, "
              f"{r['exact_batch_us']:6.0f} us/state batched; true free fraction {r['true_free']:.3f}")
    print("\n   size after the run:")
    for r in rows:
        size = (f"{r['nodes']} nodes, leaf depth mean {r['mean_depth']:.1f} max {r['max_depth']:.0f}"
                if "nodes" in r else f"{r['balls']} balls, median free radius "
                f"{r['median_free_radius_m']:.4f} m, mean FREE ball volume "
                f"{r['mean_free_ball_volume']:.3g}, FREE volume/query {r['free_volume_per_query']:.3g}")
        print(f"   {r['scene']:<12} {r['workload']:<8} {r['structure']:<14} {r['total_queries']:>7} "
              f"queries, {size}")
    print("\n   local radii (lazy covering against the covering without them, same run):")
    by = {(r["scene"], r["workload"], r["structure"]): r for r in rows}
    for (scene, wl, name), r in by.items():
        base = by.get((scene, wl, "covering, no local"))
        if name != "lazy covering" or base is None or not base["mean_free_ball_volume"]:
            continue
        print(f"   {scene:<12} {wl:<8} mean FREE ball volume x"
              f"{r['mean_free_ball_volume'] / base['mean_free_ball_volume']:.2f}, FREE volume per "
              f"query x{r['free_volume_per_query'] / base['free_volume_per_query']:.2f}, queries "
              f"{r['total_queries']} vs {base['total_queries']}, us/state {r['mean_us']:.0f} vs "
              f"{base['mean_us']:.0f}")


def print_summary(rows: list[dict]) -> None:
    print("\nC. Descending a tree costs a batched query per level (2 configurations for a binary "
          "split); one query at the state")
    print("   itself certifies a whole ball around it that later states reuse. Per state that "
          "needed work (whole run):")
    for r in rows:
        miss = [w["queries_per_miss"] for w in r["windows"] if not math.isnan(w["queries_per_miss"])]
        states = sum(int(w["states"].split("-")[1]) - int(w["states"].split("-")[0]) for w in r["windows"])
        unk = sum(w["unknown"] * (int(w["states"].split("-")[1]) - int(w["states"].split("-")[0]))
                  for w in r["windows"]) / states
        print(f"   {r['scene']:<12} {r['workload']:<8} {r['structure']:<14} "
              f"{r['total_queries'] / states:6.2f} queries/state overall, "
              f"{(max(miss) if miss else 0):6.1f} queries/miss (worst window), "
              f"{r['mean_us']:8.0f} us/state, UNKNOWN answers {unk:.3f}")


def reuse_rows(K: int, steps: list[float]) -> list[dict]:
    """Lazy covering on random walks of several step sizes: how local must states be to reuse?"""
    rows = []
    for step in steps:
        cert = problem_certifier("panda_table_shelf")
        Q = workload(cert.robot, "local", K, np.random.default_rng(4), step=step)
        cov = SampleCovering.lazy(cert)
        res = run_states(cov, Q, [])
        w = res["windows"][0]
        rows.append({"step_rad": step, "states": K, "hit_rate": w["hit_rate"],
                     "us_per_state": w["us_per_state"], "us_per_hit": w["us_per_hit"],
                     "balls": cov.ball_count})
    return rows


def print_reuse(rows: list[dict]) -> None:
    print("\nB2. lazy covering, table_shelf, random walks (restart every 50): reuse against the step "
          "(per-joint standard deviation)")
    print(f"{'step rad':>9} {'states':>7} {'hit':>6} {'us/state':>9} {'us/hit':>7} {'balls':>6}")
    for r in rows:
        print(f"{r['step_rad']:>9.3f} {r['states']:>7} {r['hit_rate']:>6.3f} {r['us_per_state']:>9.0f} "
              f"{r['us_per_hit']:>7.0f} {r['balls']:>6}")


# ============================================================================ part D
def motion_rows(M: int, M_tree: int, length: float) -> list[dict]:
    """Short motions from free states: certified segment check vs lazy covering / tree walks."""
    from cspace_ompl.segment import certify_segment

    rows = []
    for scene_name, make in (("table", table_certifier),
                             ("table_shelf", lambda: problem_certifier("panda_table_shelf"))):
        cert = make()
        robot = cert.robot
        rng = np.random.default_rng(3)
        pool = rng.uniform(robot.lower, robot.upper, size=(8 * M, robot.n))
        pool = pool[cert.distance.distance_batch(pool) > 0.0][:M]
        u = rng.normal(size=pool.shape)
        u /= np.linalg.norm(u, axis=1)[:, None]
        ends = np.clip(pool + length * u, robot.lower, robot.upper)
        cov, tree = SampleCovering.lazy(make()), CellTree.lazy(make(), r_min=0.01)
        for name, k in (("certify_segment", M), ("lazy covering walk", M), ("lazy tree walk", M_tree)):
            spent, us, ok = [], [], []
            for qa, qb in zip(pool[:k], ends[:k]):
                if name == "certify_segment":
                    q0 = cert.distance.queries
                    t = time.perf_counter()
                    good = certify_segment(cert.distance, cert.bound, qa, qb).certified
                    us.append((time.perf_counter() - t) * 1e6)
                    spent.append(cert.distance.queries - q0)
                else:
                    m = cov if name.startswith("lazy covering") else tree
                    q0 = m.queries
                    t = time.perf_counter()
                    good = m.segment_in_inner(qa, qb)
                    us.append((time.perf_counter() - t) * 1e6)
                    spent.append(m.queries - q0)
                ok.append(good)
            rows.append({"scene": scene_name, "method": name, "motions": k, "length_rad": length,
                         "queries_per_motion": float(np.mean(spent)),
                         "median_queries": float(np.median(spent)),
                         "us_per_motion": float(np.mean(us)), "proven_free": float(np.mean(ok))})
    return rows


def print_motions(rows: list[dict]) -> None:
    print(f"\nD. panda_collision motions of {rows[0]['length_rad']} rad (L2) from free states: "
          "proving the whole segment free")
    print(f"{'scene':<12} {'method':<20} {'motions':>7} {'q/motion':>9} {'median q':>9} "
          f"{'ms/motion':>10} {'proven free':>12}")
    for r in rows:
        print(f"{r['scene']:<12} {r['method']:<20} {r['motions']:>7} {r['queries_per_motion']:>9.1f} "
              f"{r['median_queries']:>9.0f} {r['us_per_motion'] / 1000:>10.2f} {r['proven_free']:>12.3f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budgets", type=int, nargs="+", default=[256, 1024, 4096, 16384])
    ap.add_argument("--states", type=int, default=1000, help="Panda states per workload")
    ap.add_argument("--r-min", type=float, default=0.01, help="lazy tree r_min [m]")
    ap.add_argument("--quick", action="store_true", help="small budgets and 200 states")
    ap.add_argument("--motions", type=int, default=200, help="Panda motions (part D)")
    ap.add_argument("--motion-length", type=float, default=0.3, help="motion length [rad, L2]")
    ap.add_argument("--skip-panda", action="store_true")
    ap.add_argument("--json", type=Path, default=None, help="write every row to this JSON file")
    args = ap.parse_args(argv)
    if args.quick:
        args.budgets, args.states, args.motions = [256, 1024], 200, 40
    t0 = time.time()
    vol, true_free = volume_rows(args.budgets)
    print_volume(vol, true_free)
    panda, motions, reuse = [], [], []
    if not args.skip_panda:
        panda = panda_rows(args.states, args.r_min)
        print_panda(panda, args.states)
        print_summary(panda)
        reuse = reuse_rows(args.states, [0.001, 0.003, 0.01, 0.03, 0.1])
        print_reuse(reuse)
        motions = motion_rows(args.motions, max(5, args.motions // 8), args.motion_length)
        print_motions(motions)
    if args.json:
        import numpy
        import scipy

        doc = {"machine": platform.platform(), "python": platform.python_version(),
               "numpy": numpy.__version__, "scipy": scipy.__version__,
               "args": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
               "seconds": time.time() - t0, "true_free_2r": true_free, "volume": vol,
               "panda": panda, "reuse": reuse,
               "motions": motions}
        args.json.write_text(json.dumps(doc, indent=1))
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
