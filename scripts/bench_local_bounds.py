"""Local displacement radii (cspace_ompl/bounds.py, item 4) against the global per-joint radii.

Every variant in the same run, interleaved: a ``link`` bound without local radii (the global
R[g, j]), and with them in both modes of :data:`cspace_ompl.segment.LOCAL_SEGMENT_MODE`
(``whole``: radii of the whole segment from its ends; ``piece``: radii of every piece from its
own ends).

* ``segments``: random Panda segments in panda_table_shelf (as in scripts/bench_ompl.py: both
  ends collision-free, up to 1 rad per joint): :func:`cspace_ompl.segment.certify_segment`;
  distance queries per segment, ms per segment (median of the interleaved rounds), certified /
  collision verdicts (they must agree with the global radii's: all are sound, the local ones
  just certify pieces earlier).
* ``ur5``: the same on random UR5 segments in ur5_shelf (triangle meshes: a distance query
  costs milliseconds, so the local radii's forward kinematics is cheap by comparison).
* ``mbm``: the first MotionBenchMaker table_pick problems (start and goal valid with
  panda_collision): certified planning (``plan(p, approx="inner")``) in each variant, and the
  plain baseline ``plan(p, approx="exact", motion="discrete")``; median planning
  time over problems and seeds.

    python scripts/bench_local_bounds.py [--segments 200] [--rounds 5] [--limit 10] [--seeds 3]
        [--ur5-segments 40] [--mbm-root /work/shared/mbm/panda] [--sections segments,ur5,mbm]
        [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import cspace_ompl.bounds as bounds
import cspace_ompl.segment as segment
from cspace_ompl.bench.samplers import random_free_segments
from cspace_ompl.bounds import DisplacementBound
from cspace_ompl.distance import ExactDistance
from cspace_ompl.errors import PlanningError
from cspace_ompl.planning import plan
from cspace_ompl.problem import load_mbm_problem, load_problem
from cspace_ompl.robot import load_robot
from cspace_ompl.segment import certify_segment

ROOT = Path(__file__).resolve().parents[1]


#: The library defaults, restored after each section.
DEFAULTS = (bounds.LOCAL_RADII_DEFAULT, segment.LOCAL_SEGMENT_MODE)


def table(title: str, header: list[str], rows: list[list]) -> None:
    print(f"\n## {title}\n")
    print("| " + " | ".join(header) + " |")
    print("| " + " | ".join("---" for _ in header) + " |")
    for r in rows:
        print("| " + " | ".join(f"{v:.3f}" if isinstance(v, float) else str(v) for v in r) + " |")


#: (label, local radii in the bound, segment.LOCAL_SEGMENT_MODE)
SEGMENT_MODES = (("global R", False, "off"), ("local R, whole segment", True, "whole"),
                 ("local R, per piece", True, "piece"))


def _set_mode(local: bool, mode: str) -> None:
    bounds.LOCAL_RADII_DEFAULT = local
    segment.LOCAL_SEGMENT_MODE = mode


def bench_segments(args, problem_file: str = "configs/problems/panda_table_shelf.yaml",
                   count: int | None = None) -> dict:
    problem = load_problem(ROOT / problem_file)
    robot = problem.robot
    dist = ExactDistance(robot, problem.scene, "coal")
    count = args.segments if count is None else count
    segs = random_free_segments(dist, count)
    bound_by = {label: DisplacementBound.build(robot, dist.pairs, "link", local=loc)
                for label, loc, _ in SEGMENT_MODES}
    times: dict[str, list[float]] = {label: [] for label, _, _ in SEGMENT_MODES}
    results: dict[str, list] = {}
    for _ in range(args.rounds):
        for label, loc, mode in SEGMENT_MODES:
            _set_mode(loc, mode)
            b = bound_by[label]
            t = time.perf_counter()
            results[label] = [certify_segment(dist, b, qa, qb) for qa, qb in segs]
            times[label].append((time.perf_counter() - t) / len(segs) * 1e3)
    _set_mode(DEFAULTS[0], DEFAULTS[1])
    ref = results[SEGMENT_MODES[0][0]]
    rows, out = [], {}
    for label, _, _ in SEGMENT_MODES:
        res = results[label]
        differ = sum((a.certified != b.certified) or ((a.collision_at is None) != (b.collision_at is None))
                     for a, b in zip(ref, res))
        q = statistics.mean(r.queries for r in res)
        ms = statistics.median(times[label])
        rows.append([label, q, ms, sum(r.certified for r in res),
                     sum(r.collision_at is not None for r in res), differ])
        out[label] = {"queries_mean": q, "ms_per_segment": ms, "ms_rounds": times[label],
                      "certified": rows[-1][3], "collisions_found": rows[-1][4],
                      "verdicts_differ_from_global": differ}
    table(f"certify_segment on {len(segs)} random {robot.name} segments ({problem.name}), "
          f"{args.rounds} interleaved rounds, median", ["radii", "queries / segment", "ms / segment",
                                                        "certified", "collisions found",
                                                        "verdicts differ from global R"], rows)
    return out


def bench_mbm(args) -> dict:
    robot = load_robot("panda_collision")
    folder = Path(args.mbm_root) / "table_pick_panda"
    reqs = sorted(folder.glob("request*.yaml"))[: args.limit]
    modes = [("baseline (exact, discrete)", None, None)] + [
        (f"certified inner, {label}", loc, mode) for label, loc, mode in SEGMENT_MODES]
    runs: dict[str, list[dict]] = {m[0]: [] for m in modes}
    invalid = 0
    for req in reqs:
        problem = load_mbm_problem(req, robot=robot)
        dist = ExactDistance(problem.robot, problem.scene, "coal")
        if dist.in_collision(problem.start) or dist.in_collision(problem.goal):
            invalid += 1
            continue
        for seed in range(args.seeds):
            for label, loc, mode in modes:
                if loc is None:
                    kw = dict(approx="exact", motion="discrete")
                else:
                    kw = dict(approx="inner")
                    _set_mode(loc, mode)
                try:
                    r = plan(problem, time=args.time, seed=seed, **kw)
                except PlanningError as exc:  # pragma: no cover (reported, not expected)
                    print(f"  {req.name} {label}: {exc}")
                    continue
                runs[label].append({"problem": req.name, "seed": seed, "found": r.found,
                                    "time": r.planning_time, "queries": r.distance_queries,
                                    "certified": r.verification.certified})
        medians = {m[0]: statistics.median(x["time"] for x in runs[m[0]] if x["problem"] == req.name)
                   for m in modes}
        print(f"  {req.name}: " + ", ".join(f"{name} {t * 1e3:.0f} ms" for name, t in medians.items()),
              flush=True)
    _set_mode(DEFAULTS[0], DEFAULTS[1])
    rows, out = [], {"invalid": invalid}
    for label, _, _ in modes:
        rs = runs[label]
        t = statistics.median(x["time"] for x in rs) if rs else float("nan")
        q = statistics.median(x["queries"] for x in rs) if rs else float("nan")
        rows.append([label, f"{sum(x['found'] for x in rs)}/{len(rs)}", t * 1e3, q,
                     sum(x["found"] and not x["certified"] for x in rs)])
        out[label] = {"runs": rs, "median_time_s": t, "median_queries": q}
    table(f"MotionBenchMaker table_pick, first {len(reqs)} ({invalid} with an invalid start or "
          f"goal skipped), seeds 0..{args.seeds - 1}, median over problems and seeds",
          ["mode", "found", "median planning ms", "median queries", "found, not certified"], rows)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--segments", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--limit", type=int, default=10)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--time", type=float, default=10.0)
    ap.add_argument("--mbm-root", default="/work/shared/mbm/panda")
    ap.add_argument("--ur5-segments", type=int, default=40)
    ap.add_argument("--sections", default="segments,ur5,mbm")
    ap.add_argument("--json", metavar="OUT")
    args = ap.parse_args(argv)
    out = {}
    sections = args.sections.split(",")
    if "segments" in sections:
        out["segments"] = bench_segments(args)
    if "ur5" in sections:
        out["ur5_segments"] = bench_segments(args, "configs/problems/ur5_shelf.yaml",
                                             args.ur5_segments)
    if "mbm" in sections:
        out["mbm"] = bench_mbm(args)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
