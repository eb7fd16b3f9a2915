"""Closed-form pair bounds (cspace_ompl/distance/primitive.py) against coal, in the same run.

For the Panda (``panda_collision``) in MotionBenchMaker scenes (the first request of each set),
on random configurations within the joint limits:

* ``cost``: microseconds per configuration for batches of m = 1 ... 128 configurations, every
  method interleaved round by round, the minimum over rounds (the machine is shared: the
  minimum is the least disturbed round): coal ``ExactDistance.pair_distances_batch`` (all
  pairs) and ``in_collision_batch`` (collision only), and :class:`PrimitiveBounds` lower bounds
  with no refinement (``first``), refining pairs whose first-stage bound is below 0.05 m
  (``near``), refining every pair (``all``), and the three-way :meth:`verdicts`; ratios to coal.
* ``tightness``: exact - lower [m] over the pairs with 0 < exact < 0.1 m (exact: coal's
  distance), median, 95th percentile and maximum per mode, and the fraction of pairs at positive
  distance that each mode proves free (lower > 0); violations (lower > exact + 1e-7) must be 0.
* ``verdicts``: agreement of the three-way verdict with coal's collision check (both error
  columns must be 0) and its share of "ask coal".

    python scripts/bench_primitive.py [--mbm-root /work/shared/mbm/panda]
        [--sets table_pick,box,bookshelf_small] [--configs 2000] [--rounds 5] [--seed 0]
        [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from cspace_ompl.bench import markdown_table, provenance
from cspace_ompl.distance import ExactDistance
from cspace_ompl.distance.primitive import PrimitiveBounds, Verdict
from cspace_ompl.problem import load_mbm_problem
from cspace_ompl.robot import load_robot

BATCHES = (1, 2, 4, 8, 16, 32, 64, 128)
#: (label, refine_below [m]) of the lower-bound modes measured.
MODES = (("first", -np.inf), ("near", 0.05), ("all", np.inf))


def cost(methods: dict[str, Callable[[np.ndarray], object]], Q: np.ndarray, m: int,
         rounds: int, per_round: int) -> dict[str, float]:
    """us per configuration of each method on batches of m rows of Q, interleaved, min over
    rounds (each round evaluates about ``per_round`` configurations per method)."""
    calls = max(1, per_round // m)
    best = {k: np.inf for k in methods}
    for r in range(rounds):
        for k, fn in methods.items():
            t = time.perf_counter()
            for c in range(calls):
                lo = ((r * calls + c) * m) % (Q.shape[0] - m + 1)
                fn(Q[lo:lo + m])
            best[k] = min(best[k], (time.perf_counter() - t) / (calls * m) * 1e6)
    return best


def run_set(name: str, args: argparse.Namespace, robot) -> dict:
    request = Path(args.mbm_root) / f"{name}_panda" / "request0001.yaml"
    problem = load_mbm_problem(request, robot=robot)
    exact = ExactDistance(robot, problem.scene, "coal")
    prim = PrimitiveBounds(robot, problem.scene, exact.pairs)
    rng = np.random.default_rng(args.seed)
    Q = rng.uniform(robot.lower, robot.upper, size=(args.configs, robot.n))
    rec: dict = {"set": name, "pairs": len(exact.pairs), "supported": int(prim.supported.sum())}

    methods: dict[str, Callable[[np.ndarray], object]] = {
        "coal distances": exact.pair_distances_batch,
        "coal collision": exact.in_collision_batch,
    }
    for label, rb in MODES:
        methods[f"lower {label}"] = (lambda rb_: lambda X: prim.lower_bounds(X, rb_))(rb)
    methods["verdicts"] = prim.verdicts
    rows = []
    for m in BATCHES:
        c = cost(methods, Q, m, args.rounds, args.per_round)
        rows.append({"m": m, **c})
    rec["cost"] = rows

    D = exact.pair_distances_batch(Q)
    positive = D > 0.0
    near = positive & (D < 0.1)
    tight = []
    for label, rb in MODES:
        L = prim.lower_bounds(Q, rb)
        gap = (D - L)[near & np.isfinite(L)]
        tight.append({"mode": label, "violations": int(np.sum(L > D + 1e-7)),
                      "near pairs": int(near.sum()), "near proved": float(np.isfinite(L[near]).mean()),
                      "median": float(np.median(gap)) if gap.size else np.nan,
                      "p95": float(np.percentile(gap, 95)) if gap.size else np.nan,
                      "max": float(gap.max()) if gap.size else np.nan,
                      "free pairs": float((L[positive] > 0.0).mean())})
    rec["tightness"] = tight

    v = prim.verdicts(Q)
    coll = exact.in_collision_batch(Q)
    rec["verdicts"] = {"configs": int(Q.shape[0]), "coal colliding": int(coll.sum()),
                       "free": int(np.sum(v == Verdict.FREE)),
                       "colliding": int(np.sum(v == Verdict.COLLIDING)),
                       "ask coal": int(np.sum(v == Verdict.UNKNOWN)),
                       "free but colliding": int(np.sum((v == Verdict.FREE) & coll)),
                       "colliding but free": int(np.sum((v == Verdict.COLLIDING) & ~coll))}
    return rec


def report(rec: dict) -> None:
    print(f"\n## {rec['set']}: {rec['pairs']} pairs, {rec['supported']} with closed forms\n")
    keys = [k for k in rec["cost"][0] if k != "m"]
    head = ["m"] + [f"{k} [us]" for k in keys] + ["first / dist", "near / dist", "all / dist",
                                                   "verdicts / collision"]
    body = []
    for r in rec["cost"]:
        d, c = r["coal distances"], r["coal collision"]
        body.append([r["m"]] + [round(r[k], 1) for k in keys]
                    + [r["lower first"] / d, r["lower near"] / d, r["lower all"] / d,
                       r["verdicts"] / c])
    print("Cost per configuration (min over rounds):\n")
    print(markdown_table(head, body))
    print("\nTightness, pairs with 0 < exact < 0.1 m (exact - lower [m]):\n")
    cols = ["mode", "violations", "near pairs", "near proved", "median", "p95", "max", "free pairs"]
    print(markdown_table(cols, [[t[c] for c in cols] for t in rec["tightness"]]))
    v = rec["verdicts"]
    print("\nThree-way verdict against coal's collision check:\n")
    print(markdown_table(list(v), [list(v.values())]))
    print(f"\nask coal: {v['ask coal'] / v['configs']:.2%} of configurations")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mbm-root", default="/work/shared/mbm/panda")
    ap.add_argument("--sets", default="table_pick,box,bookshelf_small")
    ap.add_argument("--configs", type=int, default=2000, help="random configurations [2000]")
    ap.add_argument("--rounds", type=int, default=5, help="timing rounds [5]")
    ap.add_argument("--per-round", type=int, default=256,
                    help="configurations per method and round [256]")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", metavar="OUT", help="write the records as JSON")
    args = ap.parse_args(argv)
    robot = load_robot("panda_collision")
    out: dict[str, Any] = {"provenance": provenance(), "sets": []}
    for name in [s for s in args.sets.split(",") if s]:
        rec = run_set(name, args, robot)
        report(rec)
        out["sets"].append(rec)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
