"""``cspace-ompl``: the command-line shell over the library.

Each subcommand parses its arguments, calls library functions a Python user could call directly,
prints, and exits: 0 on success, 1 when the answer is "no" (no path found, a path not certified),
2 on bad input (one line ``error: ...``, no traceback).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .errors import ConfigError, CSpaceError

EXIT_OK, EXIT_NO, EXIT_BAD_INPUT = 0, 1, 2


# ---------------------------------------------------------------------------------- helpers
def _load_problem(args: argparse.Namespace):
    from .problem import load_problem

    return load_problem(args.problem, robot=getattr(args, "robot", None))


def _backend(args: argparse.Namespace, problem) -> str | None:
    return getattr(args, "backend", None) or problem.backend


def _fmt_q(q: Sequence[float]) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in q) + "]"


def _write_json(path: str, obj: Any) -> None:
    from .io_util import atomic_write_text

    atomic_write_text(Path(path), json.dumps(obj, indent=2) + "\n")


# ---------------------------------------------------------------------------------- check
def cmd_check(args: argparse.Namespace) -> int:
    from .distance import ExactDistance

    problem = _load_problem(args)
    robot = problem.robot
    exact = ExactDistance(robot, problem.scene, _backend(args, problem))
    if args.q_file:
        Q = _load_q_file(args.q_file, robot.n)
        for i, q in enumerate(Q):
            robot.check_configuration(q, what=f"{args.q_file}: row {i}")
        d = exact.distance_batch(Q)
        coll = d <= 0.0
        if args.out:
            from .io_util import atomic_save_npz

            atomic_save_npz(Path(args.out), distance=d, in_collision=coll)
        if args.json:
            print(json.dumps({"count": int(len(d)), "in_collision": int(coll.sum()),
                              "min_distance": float(d.min()) if len(d) else None}))
        else:
            print(f"{len(d)} configurations, {int(coll.sum())} in collision, "
                  f"minimum distance {d.min():.6g} m" if len(d) else "0 configurations")
        return EXIT_OK
    if args.q is not None:
        queries = [("q", robot.check_configuration(args.q, what="--q"))]
    else:
        queries = [(name, q) for name, q in (("start", problem.start), ("goal", problem.goal))
                   if q is not None]
        if not queries:
            raise ConfigError(problem.source, "start", "no --q given and the problem has no start or goal")
    reports = []
    for name, q in queries:
        c = exact.closest(q)
        d = c.distance if c is not None else math.inf
        reports.append({
            "name": name, "q": [float(v) for v in q], "in_collision": bool(d <= 0.0),
            "distance": float(d),
            "closest": None if c is None else {
                "link": c.link, "other": c.other, "self_collision": c.self_collision,
                "penetration_depth_exact": c.depth_exact},
        })
    if args.json:
        out = reports[0] if len(reports) == 1 else reports
        if len(reports) == 1:
            out = {k: v for k, v in out.items() if k in ("in_collision", "distance", "closest", "q")}
        print(json.dumps(out))
    else:
        print(f"problem {problem.name}: robot {robot.name} ({robot.n} joints), "
              f"{len(problem.scene.obstacles)} obstacles, backend {exact.name}")
        for r in reports:
            cl = r["closest"]
            what = "" if cl is None else f"; closest: {cl['link']} / {cl['other']}"
            state = "COLLISION" if r["in_collision"] else "free"
            dist = r["distance"]
            note = ""
            if r["in_collision"] and cl is not None and not cl["penetration_depth_exact"]:
                note = " (mesh contact: not a penetration depth)"
            print(f"  {r['name']} {_fmt_q(r['q'])}: {state}, signed distance {dist:.6g} m{note}{what}")
    return EXIT_OK


def _load_q_file(path: str, n: int) -> np.ndarray:
    try:
        Q = np.load(path, allow_pickle=False)
    except FileNotFoundError as exc:
        raise ConfigError(path, "", "file not found") from exc
    except (ValueError, OSError) as exc:
        raise ConfigError(path, "", f"not a readable .npy array ({exc})") from exc
    Q = np.asarray(Q, dtype=np.float64)
    if Q.ndim == 1 and n == Q.shape[0]:
        Q = Q[None, :]
    if Q.ndim != 2 or Q.shape[1] != n:
        raise ConfigError(path, "", f"expected an (m, {n}) array, got shape {Q.shape}")
    return Q


# ---------------------------------------------------------------------------------- maps
def _method_params(args: argparse.Namespace) -> dict[str, Any]:
    return {"resolution": args.resolution, "r_min": args.r_min, "samples": args.samples,
            "budget": args.budget}


def _parallel(args: argparse.Namespace):
    from .parallel import Parallel

    return Parallel(workers=args.workers, scheduler=args.scheduler,
                    block=getattr(args, "block", None))


def cmd_build(args: argparse.Namespace) -> int:
    from .maps.build import build_map
    from .problem_spec import ProblemSpec

    problem = _load_problem(args)
    params = _method_params(args)
    backend = _backend(args, problem)
    parallel = _parallel(args)
    spec = None if parallel.serial else ProblemSpec.from_file(args.problem, robot=args.robot)
    partial = Path(args.out + ".partial")
    m = build_map(problem.robot, problem.scene, method=args.method, bound=args.bound,
                  backend=backend, seed=args.seed, progress=not args.quiet,
                  checkpoint=partial, resume=args.resume, parallel=parallel, spec=spec,
                  provenance={"problem": str(problem.source)}, **params)
    # The completed checkpoint is the map file (compressed, complete): move it into place.
    os.replace(partial, args.out)
    _print_map_summary(m, args.out)
    return EXIT_OK


def _print_map_summary(m, path: str) -> None:
    v = m.volume_fractions()
    print(f"{m.kind} map -> {path}: free {v.free:.1%}, occupied {v.occupied:.1%}, "
          f"unknown {v.unknown:.1%} of the box; {v.queries} distance queries")


def cmd_cells(args: argparse.Namespace) -> int:
    from .maps.io import export_cells, load_map

    m = load_map(args.map)
    export_cells(m, args.out)
    lower, _, label = m.leaves()
    print(f"{len(label)} cells ({lower.shape[1]} joints) -> {args.out}: "
          f"{int((label == 1).sum())} FREE, {int((label == 2).sum())} OCCUPIED, "
          f"{int((label == 0).sum())} UNKNOWN")
    return EXIT_OK


def cmd_show(args: argparse.Namespace) -> int:
    from .maps.io import load_map
    from .viz import plot_map

    problem = _load_problem(args) if args.problem else None
    m = load_map(args.map, problem=problem)
    exact = None
    if problem is not None and not args.no_exact:
        from .distance import ExactDistance

        exact = ExactDistance(problem.robot, problem.scene, _backend(args, problem))
    dims = tuple(int(d) for d in args.dims.split(","))
    slice_at = None if args.slice is None else [float(v) for v in args.slice]
    plot_map(m, args.out, dims=dims, slice_at=slice_at, exact=exact)
    print(f"picture -> {args.out}")
    return EXIT_OK


# ---------------------------------------------------------------------------------- planning
def cmd_plan(args: argparse.Namespace) -> int:
    from .maps.selection import MapOptions
    from .planning import plan, save_path

    problem = _load_problem(args)
    map_obj = None
    if args.map:
        from .maps.io import load_map

        map_obj = load_map(args.map, problem=problem)
    options = MapOptions(method=args.method, resolution=args.resolution, r_min=args.r_min,
                         progress=not args.quiet)
    result = plan(problem, approx=args.approx, map=map_obj, map_options=options,
                  planner=args.planner, time=args.time, seed=args.seed, simplify=args.simplify,
                  backend=_backend(args, problem))
    _print_plan(result)
    if result.found:
        if args.out:
            save_path(args.out, result, problem)
            print(f"path -> {args.out}")
        plot = args.plot if args.plot is not None else (
            None if args.no_plot else f"{problem.name}_plan.png")
        if plot:
            from .viz import plot_plan

            plot_plan(problem, result.map, result.path, plot)
            print(f"picture -> {plot}")
    return EXIT_OK if result.found else EXIT_NO


def _print_plan(r) -> None:
    if not r.found:
        print(r.message)
        return
    v = r.verification
    print(f"found a path: {len(r.path)} waypoints, length {r.length:.4g}, "
          f"planning time {r.planning_time:.3f} s ({r.planner}, {r.approx}, seed {r.seed})")
    print(f"  validity checks {r.validity_checks}, motion checks {r.motion_checks}, "
          f"distance queries {r.distance_queries}")
    status = "CERTIFIED collision-free" if v.certified else f"NOT certified: {v.reason}"
    print(f"  exact verification: {status} ({v.queries} distance queries)")
    if r.message:
        print(f"  {r.message}")


def cmd_verify(args: argparse.Namespace) -> int:
    from .planning import load_path, verify

    problem = _load_problem(args)
    names, waypoints, _meta = load_path(args.path, problem=problem)
    v = verify(problem, waypoints, backend=_backend(args, problem), min_length=args.min_length)
    if v.certified:
        print(f"certified: all {len(waypoints) - 1} segments are collision-free "
              f"({v.queries} distance queries)")
        return EXIT_OK
    seg = v.first_bad_segment
    print(f"NOT certified: segment {seg} ({_fmt_q(waypoints[seg])} -> {_fmt_q(waypoints[seg + 1])}): "
          f"{v.reason}")
    if v.collision_at is not None:
        print(f"  configuration in collision: {_fmt_q(v.collision_at)}")
    return EXIT_NO


# ---------------------------------------------------------------------------------- bench
def _sweep_parallel(args: argparse.Namespace):
    """A sweep runs serially unless --workers or --scheduler says otherwise (its times are
    then measured while runs share the machine)."""
    from .parallel import Parallel

    return Parallel(workers=args.workers or 1, scheduler=args.scheduler)


def cmd_bench_completeness(args: argparse.Namespace) -> int:
    from .bench import CompletenessOptions, Outputs, run_completeness

    options = CompletenessOptions(resolutions=args.resolutions, bounds=args.bounds,
                                  approxes=args.approx, planners=args.planners,
                                  trials=args.trials, time=args.time, seed=args.seed,
                                  backend=args.backend)
    run_completeness(args.problem, Outputs(args.out, args.plot, args.ompl_log), options,
                     robot=args.robot, parallel=_sweep_parallel(args))
    return EXIT_OK


def cmd_bench_mbm(args: argparse.Namespace) -> int:
    from .bench import MbmOptions, Outputs, run_mbm

    options = MbmOptions(robot=args.robot, approxes=args.approx, limit=args.limit,
                         time=args.time, seed=args.seed, planner=args.planner,
                         baseline=args.baseline)
    run_mbm(args.dir, Outputs(args.out, args.plot, args.ompl_log), options,
            parallel=_sweep_parallel(args))
    return EXIT_OK


# ---------------------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="cspace-ompl",
        description="Certified configuration-space maps for OMPL: exact distance checks, "
                    "certified grids / cell trees / sample coverings, planning in the inner "
                    "(safe), outer (complete) or exact approximation, and certified path "
                    "verification.",
        epilog="Exit codes: 0 success, 1 a negative answer (no path, path not certified), "
               "2 bad input. Run 'cspace-ompl COMMAND --help' for each command.")
    p.add_argument("-v", "--verbose", action="store_true", help="log diagnostics to stderr")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def problem_arg(sp):
        sp.add_argument("problem", help="problem YAML (configs/problems/*.yaml) or a "
                                        "MotionBenchMaker requestNNNN.yaml")
        sp.add_argument("--robot", help="robot for a MotionBenchMaker request (default panda_collision)")

    def backend_arg(sp):
        sp.add_argument("--backend", choices=("coal", "fcl", "planar"),
                        help="exact distance backend (default: the problem's, else planar for "
                             "planar robots and coal otherwise)")

    sp = sub.add_parser("check", help="collision, signed distance and closest pair at configurations",
                        description="Exact collision check at --q (or every row of --q-file, or the "
                                    "problem's start and goal when neither is given).")
    problem_arg(sp)
    backend_arg(sp)
    g = sp.add_mutually_exclusive_group()
    g.add_argument("--q", nargs="+", type=float, metavar="V",
                   help="a planning configuration, one value per planning joint [rad or m]")
    g.add_argument("--q-file", metavar="Q.npy", help="(m, n) array of configurations")
    sp.add_argument("--json", action="store_true",
                    help="print one JSON object (keys in_collision, distance, closest)")
    sp.add_argument("--out", metavar="R.npz",
                    help="with --q-file: write arrays distance (m,) and in_collision (m,)")
    sp.set_defaults(func=cmd_check)

    def parallel_args(sp, what):
        sp.add_argument("--workers", type=int, metavar="N",
                        help=f"local Dask worker processes for {what} (default: one per core; "
                             "1: serial, no Dask)")
        sp.add_argument("--scheduler", metavar="ADDRESS",
                        help="an existing Dask scheduler (tcp://host:8786) to run on instead of "
                             "local workers (README: Running on a cluster)")

    def sweep_parallel_args(sp, task):
        sp.add_argument("--workers", type=int, metavar="N",
                        help=f"run each {task} as a task on N local Dask worker processes "
                             "(default 1: one run at a time, no Dask)")
        sp.add_argument("--scheduler", metavar="ADDRESS",
                        help="an existing Dask scheduler (tcp://host:8786) to run the tasks on")

    def map_params(sp, default_method):
        from .maps.registry import map_kinds

        sp.add_argument("--method", choices=map_kinds(), default=default_method,
                        help="map structure: uniform grid, adaptive cell tree, or sample covering "
                             f"(default: {default_method or 'grid for 2 joints, else a lazy covering (inner) or tree (outer)'})")
        sp.add_argument("--resolution", type=int, help="grid cells per joint")
        sp.add_argument("--r-min", type=float, help="tree: smallest cell to split (see docs/bounds.md)")
        sp.add_argument("--samples", type=int, help="covering: number of samples")
        sp.add_argument("--budget", type=int, help="cap on distance queries (a tree stops refining)")

    sp = sub.add_parser("build", help="build a certified C-space map",
                        description="Build a certified map (FREE / OCCUPIED / UNKNOWN cells) and "
                                    "write it atomically; an interrupted build resumes with --resume.")
    problem_arg(sp)
    backend_arg(sp)
    map_params(sp, "grid")
    sp.add_argument("--bound", choices=("global", "joint", "link"), default="link",
                    help="displacement bound (default link: the tightest)")
    sp.add_argument("--seed", type=int, default=0, help="seed for sample coverings")
    sp.add_argument("--out", required=True, metavar="MAP.npz", help="map file to write")
    sp.add_argument("--resume", action="store_true", help="continue from MAP.npz.partial")
    sp.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    parallel_args(sp, "a grid's blocks or a covering's rounds (trees build serially; by "
                      "default a build goes parallel when it would take more than a few seconds)")
    sp.add_argument("--block", type=int, metavar="CELLS",
                    help="grid cells per Dask task (default: about 8 blocks per worker)")
    sp.set_defaults(func=cmd_build)

    sp = sub.add_parser("cells", help="export a map's cells in the published cell format",
                        description="Write lower (m, n) float64, upper (m, n) float64, label (m,) "
                                    "uint8 (0 UNKNOWN, 1 FREE, 2 OCCUPIED) and joint_names (n,).")
    sp.add_argument("map", help="map file (.npz) from 'build'")
    sp.add_argument("--out", required=True, metavar="CELLS.npz")
    sp.set_defaults(func=cmd_cells)

    sp = sub.add_parser("show", help="draw a map's labels (a 2-D slice for higher dimensions)")
    sp.add_argument("map", help="map file (.npz) from 'build'")
    sp.add_argument("--problem", help="problem YAML: also draw the exact collision image")
    sp.add_argument("--robot", help=argparse.SUPPRESS)
    backend_arg(sp)
    sp.add_argument("--dims", default="0,1", help="the two joints drawn (indices, default 0,1)")
    sp.add_argument("--slice", nargs="+", type=float, metavar="V",
                    help="values of all joints for the slice (default: the box centre)")
    sp.add_argument("--no-exact", action="store_true", help="skip the exact collision image")
    sp.add_argument("--out", required=True, metavar="MAP.png")
    sp.set_defaults(func=cmd_show)

    sp = sub.add_parser("plan", help="plan with OMPL in the inner, outer or exact approximation",
                        description="Plan, then certify the returned path exactly. Exit 1 when no "
                                    "path is found.")
    problem_arg(sp)
    backend_arg(sp)
    sp.add_argument("--approx", choices=("inner", "outer", "exact"), default="inner",
                    help="inner: every path provably collision-free (default); outer: complete at "
                         "the map's resolution; exact: the distance backend decides")
    sp.add_argument("--map", metavar="MAP.npz", help="use this map (default: build or load a cached one)")
    map_params(sp, None)
    sp.add_argument("--planner", default="RRTConnect",
                    help="RRTConnect (default), RRT, PRM, RRTstar, BITstar, ...")
    sp.add_argument("--time", type=float, default=5.0, help="planning time limit [s]")
    sp.add_argument("--seed", type=int, default=0, help="random seed")
    sp.add_argument("--simplify", action="store_true", help="simplify the path (then re-verified)")
    sp.add_argument("--out", metavar="PATH.json", help="write the path (docs/path_format.md)")
    sp.add_argument("--plot", metavar="PLAN.png", help="picture of the plan (default <problem>_plan.png)")
    sp.add_argument("--no-plot", action="store_true", help="no picture")
    sp.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    sp.set_defaults(func=cmd_plan)

    sp = sub.add_parser("verify", help="certify every segment of a path file",
                        description="Certified continuous check of each straight segment; exit 0 "
                                    "when all are certified free, 1 otherwise.")
    problem_arg(sp)
    backend_arg(sp)
    sp.add_argument("--path", required=True, metavar="PATH.json")
    sp.add_argument("--min-length", type=float, default=1e-4,
                    help="shortest sub-segment bisected before giving up [rad]")
    sp.set_defaults(func=cmd_verify)

    sp = sub.add_parser("bench", help="benchmarks: completeness vs resolution, MotionBenchMaker")
    bsub = sp.add_subparsers(dest="bench_command", required=True, metavar="BENCH")
    bp = bsub.add_parser("completeness", help="success / invalid-path rate against resolution")
    problem_arg(bp)
    backend_arg(bp)
    bp.add_argument("--resolutions", default="8,16,32,64,128")
    bp.add_argument("--bounds", default="link")
    bp.add_argument("--approx", default="inner,outer")
    bp.add_argument("--planners", default="RRTConnect")
    bp.add_argument("--trials", type=int, default=10)
    bp.add_argument("--time", type=float, default=2.0, help="planning time per trial [s]")
    bp.add_argument("--seed", type=int, default=0, help="seed of the first trial (trial k: seed + k)")
    bp.add_argument("--out", required=True, metavar="RESULTS.csv")
    bp.add_argument("--plot", metavar="RESULTS.png")
    bp.add_argument("--ompl-log", metavar="RESULTS.log", help="also write an OMPL benchmark log")
    sweep_parallel_args(bp, "(resolution, bound, approximation, trial)")
    bp.set_defaults(func=cmd_bench_completeness)
    bp = bsub.add_parser("mbm", help="run a MotionBenchMaker problem folder")
    bp.add_argument("dir", help="folder of requestNNNN.yaml / sceneNNNN.yaml pairs")
    bp.add_argument("--robot", default="panda_collision")
    bp.add_argument("--approx", default="inner,exact")
    bp.add_argument("--limit", type=int, default=None)
    bp.add_argument("--time", type=float, default=5.0)
    bp.add_argument("--seed", type=int, default=0)
    bp.add_argument("--planner", default="RRTConnect", help="OMPL planner for every mode")
    bp.add_argument("--baseline", default="discrete",
                    help="baseline motion check: 'discrete' (OMPL's default resolution) or a step [rad]")
    bp.add_argument("--out", required=True, metavar="RESULTS.csv")
    bp.add_argument("--plot", metavar="RESULTS.png")
    bp.add_argument("--ompl-log", metavar="RESULTS.log", help="also write an OMPL benchmark log")
    sweep_parallel_args(bp, "(problem, mode)")
    bp.set_defaults(func=cmd_bench_mbm)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args))
    except CSpaceError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
