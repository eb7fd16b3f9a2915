"""Benchmarks of the OMPL layer: checker cost, certified vs discrete segments, certified planning
on MotionBenchMaker Panda problems against the plain baseline, and the n >= 3 inner structure.

Usage::

    python scripts/bench_ompl.py [--limit N] [--json OUT] [--sections isvalid,segments,mbm,inner]
        [--mbm-root /work/shared/mbm/panda] [--sets table_pick_panda,...] [--time 5] [--segments 60]

Sections (each prints a table; ``--json`` writes every number):

* ``isvalid``: cost per ``isValid`` through ``si.isValid`` of the 2-D grid checker (seed_2r,
  64 x 64, precomputed) against a trivial Python checker (reads the state, compares a number),
  measured in the same run, 40 interleaved rounds of 2000 states, best round each; the ratio is
  the figure of merit (target <= 1.5).
* ``segments``: random Panda segments in panda_table_shelf: the certified segment check against
  discrete checks every 0.01 rad and at OMPL's default (1 % of the space's extent): queries per
  segment, wall time, and how many segments with a *certified* collision (a configuration found
  in collision) the discrete check accepted.
* ``mbm``: MotionBenchMaker problems: certified planning (inner, certified motions) against the
  plain baseline an OMPL user writes (RRTConnect, a Python ``isValid`` calling Pinocchio + coal
  ``computeCollisions``, OMPL's own C++ discrete motion checks at 0.01 rad and at the default
  1 % of the extent); success, median planning time, and baseline paths that fail the certified
  verification.
* ``inner``: for n >= 3 the lazy inner structure: a lazy cell tree (one query per certified box,
  refined down a branch) against a lazy sample covering (one query at the state itself certifies
  a ball later states reuse), planning the same problems with the same seeds.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
from ompl import base as ob, geometric as og, util as ou

from cspace_ompl.bench.samplers import random_free_segments
from cspace_ompl.bounds import DisplacementBound
from cspace_ompl.distance import ExactDistance
from cspace_ompl.maps.selection import MapOptions
from cspace_ompl.ompl.spaces import make_converters, make_space
from cspace_ompl.planning import plan, verify
from cspace_ompl.problem import load_mbm_problem, load_problem
from cspace_ompl.segment import SegmentReason, certify_segment, discrete_segment_check

ROOT = Path(__file__).resolve().parents[1]


def table(title: str, header: list[str], rows: list[list]) -> None:
    print(f"\n## {title}\n")
    print("| " + " | ".join(header) + " |")
    print("| " + " | ".join("---" for _ in header) + " |")
    for r in rows:
        print("| " + " | ".join(_fmt(v) for v in r) + " |")


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 1e4 else f"{v:.0f}"
    return str(v)


# ================================================================================ isValid
def bench_isvalid(args) -> dict:
    from cspace_ompl.bounds import DisplacementBound
    from cspace_ompl.maps.cells import Certifier
    from cspace_ompl.maps.grid import UniformGrid
    from cspace_ompl.ompl.validity import make_checker

    problem = load_problem(ROOT / "configs/problems/seed_2r.yaml")
    robot = problem.robot
    dist = ExactDistance(robot, problem.scene, "planar")
    grid = UniformGrid.build(Certifier(dist, DisplacementBound.build(robot, dist.pairs, "link")), 64)
    space = make_space(robot)
    ss = og.SimpleSetup(space)
    si = ss.getSpaceInformation()
    read, write = make_converters(robot)

    class Trivial(ob.StateValidityChecker):
        def __init__(self, si_):
            super().__init__(si_)
            self.calls = 0

        def isValid(self, state):
            self.calls += 1
            q = read(state)
            return q[0] > -10.0

    trivial = Trivial(si)
    inner = make_checker(si, "inner", cmap=grid)
    outer = make_checker(si, "outer", cmap=grid)
    rng = np.random.default_rng(0)
    states = []
    for q in rng.uniform(-math.pi, math.pi, (2000, 2)):
        s = space.allocState()
        write(q.tolist(), s)
        states.append(s)
    res = {"trivial": [], "inner": [], "outer": []}
    for _ in range(40):  # short interleaved rounds; the minimum is the least disturbed by load
        for name, c in (("trivial", trivial), ("inner", inner), ("outer", outer)):
            ss.setStateValidityChecker(c)
            si_valid = ss.getSpaceInformation().isValid
            t = time.perf_counter()
            for s in states:
                si_valid(s)
            res[name].append((time.perf_counter() - t) / len(states) * 1e6)
    med = {k: min(v) for k, v in res.items()}
    rows = [[k, med[k], med[k] / med["trivial"]] for k in ("trivial", "inner", "outer")]
    table("isValid cost, seed_2r grid 64x64 (si.isValid round trip)",
          ["checker", "us per call", "ratio to trivial"], rows)
    return {"us_per_call": med, "ratio_inner": med["inner"] / med["trivial"],
            "ratio_outer": med["outer"] / med["trivial"]}


# ================================================================================ segments
def bench_segments(args) -> dict:
    problem = load_problem(ROOT / "configs/problems/panda_table_shelf.yaml")
    robot = problem.robot
    dist = ExactDistance(robot, problem.scene, "coal")
    bound = DisplacementBound.build(robot, dist.pairs, "link")
    segs = random_free_segments(dist, args.segments)
    out = {}
    cert_results = []
    t = time.perf_counter()
    for qa, qb in segs:
        cert_results.append(certify_segment(dist, bound, qa, qb))
    t_cert = time.perf_counter() - t
    collides = [r.collision_at is not None for r in cert_results]
    rows = [["certified", statistics.mean(r.queries for r in cert_results),
             t_cert / len(segs) * 1e3, sum(r.certified for r in cert_results), sum(collides),
             sum(r.reason == SegmentReason.MIN_LENGTH for r in cert_results), "-"]]
    out["certified"] = {"queries_mean": rows[0][1], "ms_per_segment": rows[0][2],
                        "certified": rows[0][3], "collisions_found": rows[0][4],
                        "uncertifiable": rows[0][5]}
    for label, kw in (("discrete 0.01 rad", {"resolution": 0.01}),
                      ("discrete 1% extent (OMPL default)", {"resolution": None, "fraction": 0.01})):
        t = time.perf_counter()
        dres = [discrete_segment_check(dist, qa, qb, include_start=False, **kw) for qa, qb in segs]
        dt = time.perf_counter() - t
        missed = sum(1 for d, c in zip(dres, collides) if d.valid and c)
        rows.append([label, statistics.mean(d.queries for d in dres), dt / len(segs) * 1e3,
                     sum(d.valid for d in dres), sum(not d.valid for d in dres), "-", missed])
        out[label] = {"queries_mean": rows[-1][1], "ms_per_segment": rows[-1][2],
                      "accepted": rows[-1][3], "collisions_found": rows[-1][4], "missed": missed,
                      "step_rad": dres[0].step}
    table(f"Panda segments (panda_table_shelf, {len(segs)} random segments, up to 1 rad per joint)",
          ["check", "queries / segment", "ms / segment", "accepted (certified)",
           "collisions found", "uncertifiable", "accepted but collide (missed)"], rows)
    return out


# ================================================================================ MBM
class CoalCollision:
    """The user's baseline checker: Pinocchio + coal ``computeCollisions`` (stop at first)."""

    def __init__(self, problem):
        self.robot = problem.robot
        backend = ExactDistance(problem.robot, problem.scene, "coal").backend
        self.model = problem.robot.model
        self.data = self.model.createData()
        self.gm = backend.geom_model
        self.gd = pin.GeometryData(self.gm)
        self.q = np.array(problem.robot.q_fixed, dtype=np.float64)
        self.idx = [j.idx_q for j in problem.robot.planning_joints]

    def free(self, q) -> bool:
        qq = self.q
        for i, v in zip(self.idx, q):
            qq[i] = v
        return not pin.computeCollisions(self.model, self.data, self.gm, self.gd, qq, True)


def baseline_plan(problem, *, time_limit: float, seed: int, resolution_rad: float | None):
    """RRTConnect with a Python coal collision checker and OMPL's C++ discrete motion checks."""
    robot = problem.robot
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(seed + 1)
    ou.setLogLevel(ou.LOG_ERROR)
    space = make_space(robot)
    if resolution_rad is not None:
        space.setLongestValidSegmentFraction(resolution_rad / space.getMaximumExtent())
    ss = og.SimpleSetup(space)
    coll = CoalCollision(problem)
    n = robot.n
    calls = [0]

    def is_valid(state) -> bool:
        calls[0] += 1
        return coll.free(state[0:n])

    checker = is_valid
    ss.setStateValidityChecker(checker)
    start, goal = space.allocState(), space.allocState()
    start[0:n] = problem.start.tolist()
    goal[0:n] = problem.goal.tolist()
    ss.setStartAndGoalStates(start, goal)
    ss.setPlanner(og.RRTConnect(ss.getSpaceInformation()))
    t = time.perf_counter()
    ss.solve(time_limit)
    dt = time.perf_counter() - t
    if not ss.haveExactSolutionPath():
        return False, dt, None, calls[0]
    path = np.array([s[0:n] for s in ss.getSolutionPath().getStates()])
    return True, dt, path, calls[0]


def bench_mbm(args) -> dict:
    from cspace_ompl.robot import load_robot

    robot = load_robot("panda_collision")
    out = {}
    rows = []
    for set_name in args.sets.split(","):
        folder = Path(args.mbm_root) / set_name
        reqs = sorted(folder.glob("request*.yaml"))[: args.limit]
        stats = {"problems": len(reqs), "invalid": 0, "cert": [], "base": [], "base_fine": []}
        for req in reqs:
            problem = load_mbm_problem(req, robot=robot)
            dist = ExactDistance(problem.robot, problem.scene, "coal")
            if dist.in_collision(problem.start) or dist.in_collision(problem.goal):
                stats["invalid"] += 1
                continue
            r = plan(problem, approx="inner", time=args.time, seed=0, backend="coal")
            stats["cert"].append({"found": r.found, "time": r.planning_time,
                                  "certified": r.verification.certified,
                                  "queries": r.distance_queries})
            for key, res in (("base", None), ("base_fine", 0.01)):
                ok, dt, path, calls = baseline_plan(problem, time_limit=args.time, seed=0,
                                                    resolution_rad=res)
                bad = None
                if ok:
                    v = verify(problem, path, distance=dist)
                    bad = not v.certified
                stats[key].append({"found": ok, "time": dt, "not_certified": bad, "calls": calls})
            print(f"  {set_name}/{req.name}: certified {r.found} {r.planning_time * 1e3:.0f} ms, "
                  f"baseline {stats['base'][-1]['found']} {stats['base'][-1]['time'] * 1e3:.0f} ms "
                  f"(path not certified: {stats['base'][-1]['not_certified']})", flush=True)
        out[set_name] = stats
        valid = len(reqs) - stats["invalid"]
        for key, label in (("cert", "certified (inner, certified motions)"),
                           ("base", "baseline, OMPL default motions (1% extent)"),
                           ("base_fine", "baseline, motions every 0.01 rad")):
            runs = stats[key]
            found = [x for x in runs if x["found"]]
            med = statistics.median(x["time"] for x in found) * 1e3 if found else math.nan
            if key == "cert":
                bad = sum(1 for x in found if not x["certified"])
            else:
                bad = sum(1 for x in found if x["not_certified"])
            rows.append([set_name, label, valid, f"{len(found)}/{valid}", med, bad])
    table("MotionBenchMaker Panda problems", ["set", "planner", "valid problems", "found",
                                              "median planning time [ms]",
                                              "paths failing certified verification"], rows)
    return out


# ================================================================================ inner structure
def bench_inner(args) -> dict:
    from cspace_ompl.robot import load_robot

    problems = [("panda_table_shelf", load_problem(ROOT / "configs/problems/panda_table_shelf.yaml"))]
    robot = load_robot("panda_collision")
    folder = Path(args.mbm_root) / "bookshelf_small_panda"
    for req in sorted(folder.glob("request*.yaml"))[: max(1, args.limit // 2)]:
        p = load_mbm_problem(req, robot=robot)
        d = ExactDistance(p.robot, p.scene, "coal")
        if not (d.in_collision(p.start) or d.in_collision(p.goal)):
            problems.append((f"bookshelf_small/{req.stem}", p))
    out = {}
    rows = []
    for method in ("covering", "tree"):
        res = []
        for name, p in problems:
            for seed in range(args.seeds):
                t = time.perf_counter()
                r = plan(p, approx="inner", map_options=MapOptions(method=method), time=args.time,
                         seed=seed)
                res.append({"problem": name, "seed": seed, "found": r.found,
                            "time": r.planning_time, "total": time.perf_counter() - t,
                            "queries": r.distance_queries, "checks": r.validity_checks,
                            "certified": r.verification.certified if r.found else None})
        found = [x for x in res if x["found"]]
        rows.append([{"covering": "lazy sample covering", "tree": "lazy cell tree"}[method],
                     f"{len(found)}/{len(res)}",
                     statistics.median(x["time"] for x in found) * 1e3 if found else math.nan,
                     statistics.median(x["queries"] for x in res),
                     statistics.median(x["queries"] / max(1, x["checks"]) for x in res)])
        out[method] = res
    table("n >= 3 inner structure (Panda, inner mode, certified motions)",
          ["structure", "found", "median planning time [ms]", "median distance queries",
           "queries per validity check"], rows)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sections", default="isvalid,segments,mbm,inner")
    ap.add_argument("--limit", type=int, default=10, help="MBM problems per set")
    ap.add_argument("--sets", default="table_pick_panda,bookshelf_small_panda,box_panda")
    ap.add_argument("--mbm-root", default="/work/shared/mbm/panda")
    ap.add_argument("--time", type=float, default=5.0, help="planning time limit [s]")
    ap.add_argument("--segments", type=int, default=200)
    ap.add_argument("--seeds", type=int, default=2, help="seeds per problem (inner section)")
    ap.add_argument("--json", metavar="OUT")
    args = ap.parse_args(argv)
    results = {}
    fns = {"isvalid": bench_isvalid, "segments": bench_segments, "mbm": bench_mbm,
           "inner": bench_inner}
    for sec in args.sections.split(","):
        results[sec] = fns[sec](args)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2, default=float) + "\n")
        print(f"\nresults -> {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
