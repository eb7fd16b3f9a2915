"""Closed-form pair bounds (cspace_ompl/distance/primitive.py) against coal, in the same run.

For the Panda (``panda_collision``) in MotionBenchMaker scenes (the first request of each set),
on random configurations within the joint limits:

* ``compile``: the compiled kernels' (cspace_ompl/distance/primitive_kernels.py) first call in a
  fresh process with an empty numba cache (compilation), then in a second fresh process with
  the cache the first one wrote (loading), and the import of numba itself.
* ``cost``: microseconds per configuration for batches of m = 1 ... 128 configurations, every
  method interleaved round by round, the minimum over rounds (the machine is shared: the
  minimum is the least disturbed round): coal ``ExactDistance.pair_distances_batch`` (all
  pairs) and ``in_collision_batch`` (collision only); :class:`PrimitiveBounds` lower bounds
  with no refinement (``first``), refining pairs whose first-stage bound is below 0.05 m
  (``near``), refining every pair (``all``), and the three-way :meth:`verdicts`, by the numba
  kernels (``k ...``) and by the numpy reference (``np ...``); ratios to coal.
* ``motions``: what a planner's collision filter pays per motion of 10, 20 or 30 configurations
  (random motions of up to 1 rad per joint, evaluated one motion per call): coal's broad phase
  ``in_collision_batch(stop_at_first=True)``, the kernels' :meth:`verdicts`, and the verdicts
  completed by coal on the configurations they leave UNKNOWN (a filter that never guesses).
* ``tightness``: exact - lower [m] over the pairs with 0 < exact < 0.1 m (exact: coal's
  distance), median, 95th percentile and maximum per mode, and the fraction of pairs at positive
  distance that each mode proves free (lower > 0); violations (lower > exact + 1e-7) must be 0,
  and the largest |kernel - numpy| difference of a bound.
* ``verdicts``: agreement of the three-way verdict with coal's collision check (both error
  columns must be 0) and its share of "ask coal".

    python scripts/bench_primitive.py [--mbm-root /work/shared/mbm/panda]
        [--sets table_pick,box,bookshelf_small] [--configs 2000] [--rounds 5] [--seed 0]
        [--no-numpy] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from cspace_ompl.bench import markdown_table, provenance
from cspace_ompl.distance import ExactDistance
from cspace_ompl.distance.primitive import PrimitiveBounds, Verdict, compiled_kernels
from cspace_ompl.problem import load_mbm_problem
from cspace_ompl.robot import load_robot

ROOT = Path(__file__).resolve().parents[1]

BATCHES = (1, 2, 4, 16, 64, 128)
#: Configurations per motion of the collision-filter rows.
MOTIONS = (10, 20, 30)
#: (label, refine_below [m]) of the lower-bound modes measured.
MODES = (("first", -np.inf), ("near", 0.05), ("all", np.inf))

#: Run in a fresh process: the kernels' import and first call, timed (seconds, JSON on stdout).
_FIRST_CALL = """
import json, sys, time
from pathlib import Path
from typing import Any
t0 = time.perf_counter()
import numba
t1 = time.perf_counter()
from cspace_ompl.distance.primitive import PrimitiveBounds
from cspace_ompl.problem import load_mbm_problem
from cspace_ompl.robot import load_robot
import numpy as np
robot = load_robot("panda_collision")
problem = load_mbm_problem(Path(sys.argv[1]), robot=robot)
pb = PrimitiveBounds(problem.robot, problem.scene, compiled=True)
Q = np.zeros((1, problem.robot.n))
t2 = time.perf_counter()
pb.bounds(Q)
t3 = time.perf_counter()
pb.verdicts(Q)
t4 = time.perf_counter()
print(json.dumps({"import numba [s]": t1 - t0, "first bounds() [s]": t3 - t2,
                  "first verdicts() [s]": t4 - t3}))
"""


def first_calls(request: Path) -> list[dict]:
    """The kernels' first call in a fresh process with an empty numba cache, then in another
    with the cache the first wrote (NUMBA_CACHE_DIR: a temporary directory)."""
    rows = []
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for label in ("compile (empty cache)", "load (cached)"):
            t = time.perf_counter()
            out = subprocess.run([sys.executable, "-c", _FIRST_CALL, str(request)], env=env,
                                 capture_output=True, text=True, check=True, cwd=ROOT)
            rec = {"process": label, **json.loads(out.stdout.strip().splitlines()[-1]),
                   "process wall [s]": time.perf_counter() - t}
            rows.append(rec)
    return rows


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


def random_motions(robot, count: int, points: int, rng: np.random.Generator) -> np.ndarray:
    """(count, points, n): straight motions from a random configuration by up to 1 rad per
    joint (clipped to the limits), ``points`` evenly spaced configurations each."""
    a = rng.uniform(robot.lower, robot.upper, size=(count, robot.n))
    b = np.clip(a + rng.uniform(-1.0, 1.0, size=a.shape), robot.lower, robot.upper)
    t = np.linspace(0.0, 1.0, points)[None, :, None]
    return a[:, None, :] + t * (b - a)[:, None, :]


def filter_cost(exact: ExactDistance, prim: PrimitiveBounds, robot, args) -> list[dict]:
    """us per motion of the collision-filter candidates (module docstring, ``motions``)."""
    rng = np.random.default_rng(args.seed + 1)
    rows = []
    for points in MOTIONS:
        motions = random_motions(robot, args.motions, points, rng)

        def coal_only(M):
            return bool(exact.in_collision_batch(M, stop_at_first=True).any())

        def kernel_then_coal(M):
            v = prim.verdicts(M)
            if (v == Verdict.COLLIDING).any():
                return True
            open_ = v == Verdict.UNKNOWN
            return bool(open_.any() and exact.in_collision_batch(M[open_], True).any())

        methods = {"coal broad phase": coal_only, "k verdicts": prim.verdicts,
                   "k verdicts + coal on UNKNOWN": kernel_then_coal}
        best = {k: np.inf for k in methods}
        for _ in range(args.rounds):
            for k, fn in methods.items():
                t = time.perf_counter()
                for M in motions:
                    fn(M)
                best[k] = min(best[k], (time.perf_counter() - t) / len(motions) * 1e6)
        agree = all(coal_only(M) == kernel_then_coal(M) for M in motions)
        V = np.array([prim.verdicts(M) for M in motions])
        decided = float(np.mean(np.any(V == Verdict.COLLIDING, axis=1)
                                | np.all(V == Verdict.FREE, axis=1)))
        colliding = float(np.mean([coal_only(M) for M in motions]))
        rows.append({"points": points, **best, "colliding motions": colliding,
                     "decided by kernels": decided, "same answer": agree})
    return rows


def run_set(name: str, args: argparse.Namespace, robot) -> dict:
    request = Path(args.mbm_root) / f"{name}_panda" / "request0001.yaml"
    problem = load_mbm_problem(request, robot=robot)
    robot = problem.robot
    exact = ExactDistance(robot, problem.scene, "coal")
    prim = PrimitiveBounds(robot, problem.scene, exact.pairs)
    ref = PrimitiveBounds(robot, problem.scene, exact.pairs, compiled=False)
    rng = np.random.default_rng(args.seed)
    Q = rng.uniform(robot.lower, robot.upper, size=(args.configs, robot.n))
    rec: dict = {"set": name, "pairs": len(exact.pairs), "supported": int(prim.supported.sum()),
                 "compiled": prim.compiled}

    methods: dict[str, Callable[[np.ndarray], object]] = {
        "coal distances": exact.pair_distances_batch,
        "coal collision": exact.in_collision_batch,
    }
    impls = [("k", prim)] + ([("np", ref)] if args.numpy else [])
    for tag, pb in impls:
        for label, rb in MODES:
            methods[f"{tag} {label}"] = (lambda pb_, rb_: lambda X: pb_.lower_bounds(X, rb_))(pb, rb)
        methods[f"{tag} verdicts"] = pb.verdicts
    rec["cost"] = [{"m": m, **cost(methods, Q, m, args.rounds, args.per_round)} for m in BATCHES]
    rec["motions"] = filter_cost(exact, prim, robot, args)

    D = exact.pair_distances_batch(Q)
    positive = D > 0.0
    near = positive & (D < 0.1)
    tight = []
    for label, rb in MODES:
        L = prim.lower_bounds(Q, rb)
        Lr = ref.lower_bounds(Q, rb)
        both = np.isfinite(L) & np.isfinite(Lr)
        gap = (D - L)[near & np.isfinite(L)]
        tight.append({"mode": label, "violations": int(np.sum(L > D + 1e-7)),
                      "|k - np| max": float(np.max(np.abs(L - Lr)[both], initial=0.0)),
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
                       "colliding but free": int(np.sum((v == Verdict.COLLIDING) & ~coll)),
                       "same as numpy": bool(np.array_equal(v, ref.verdicts(Q)))}
    return rec


def report(rec: dict) -> None:
    print(f"\n## {rec['set']}: {rec['pairs']} pairs, {rec['supported']} with closed forms "
          f"(kernels: {rec['compiled']})\n")
    keys = [k for k in rec["cost"][0] if k != "m"]
    ratios = [("k first", "coal distances"), ("k near", "coal distances"),
              ("k all", "coal distances"), ("k verdicts", "coal collision")]
    if "np near" in keys:
        ratios.append(("np near", "k near"))
    head = ["m"] + [f"{k} [us]" for k in keys] + [f"{a} / {b}" for a, b in ratios]
    body = [[r["m"]] + [round(r[k], 1) for k in keys] + [r[a] / r[b] for a, b in ratios]
            for r in rec["cost"]]
    print("Cost per configuration (min over rounds):\n")
    print(markdown_table(head, body))
    print("\nCollision filter, one motion per call [us per motion] (min over rounds):\n")
    cols = list(rec["motions"][0])
    print(markdown_table(cols, [[round(r[c], 1) if isinstance(r[c], float) and "[" not in c
                                 and c not in ("colliding motions", "decided by kernels")
                                 else r[c] for c in cols] for r in rec["motions"]]))
    print("\nTightness, pairs with 0 < exact < 0.1 m (exact - lower [m]):\n")
    cols = ["mode", "violations", "|k - np| max", "near pairs", "near proved", "median", "p95",
            "max", "free pairs"]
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
    ap.add_argument("--motions", type=int, default=200, help="random motions per size [200]")
    ap.add_argument("--rounds", type=int, default=5, help="timing rounds [5]")
    ap.add_argument("--per-round", type=int, default=256,
                    help="configurations per method and round [256]")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-numpy", dest="numpy", action="store_false",
                    help="leave out the numpy reference's cost columns")
    ap.add_argument("--json", metavar="OUT", help="write the records as JSON")
    args = ap.parse_args(argv)
    sets = [s for s in args.sets.split(",") if s]
    kernels = compiled_kernels()
    records: list[dict[str, Any]] = []
    out: dict[str, Any] = {"provenance": provenance(numba=getattr(kernels, "numba_version",
                                                                  "absent")),
                           "sets": records}
    if kernels is not None and sets:
        calls = first_calls(Path(args.mbm_root) / f"{sets[0]}_panda" / "request0001.yaml")
        out["compile"] = calls
        print("## Kernels: first call in a fresh process\n")
        cols = list(calls[0])
        print(markdown_table(cols, [[r[c] for c in cols] for r in calls]))
    robot = load_robot("panda_collision")
    for name in sets:
        rec = run_set(name, args, robot)
        report(rec)
        records.append(rec)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
