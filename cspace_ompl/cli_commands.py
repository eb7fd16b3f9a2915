"""The ``cspace-ompl`` subcommands: one function per command, ``cmd_<name>(args) -> exit code``.

Each checks its output paths first (nothing long runs before a path that cannot be written is
refused), loads its inputs, calls the library, prints text or, with ``--json``, one report
(:mod:`cspace_ompl.reports`), and returns the exit code of :mod:`cspace_ompl.cli`. Bad input is
a :class:`~cspace_ompl.errors.CSpaceError`, which :func:`cspace_ompl.cli.main` prints as one line.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError, MapMismatch
from .examples import DEFAULT_PROBLEM

#: Planners that improve their path until the time limit with ``--optimize`` (the others stop
#: at their first solution either way).
from .planning import OPTIMIZING_PLANNERS

EXIT_OK, EXIT_NO, EXIT_BAD_INPUT = 0, 1, 2
EXIT_SIGINT, EXIT_SIGTERM = 130, 143


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is, so that it unwinds like Ctrl-C: a build saves its
    checkpoint, atomic writes remove their temporary files."""


# ---------------------------------------------------------------------------------- helpers
def _load_problem(args: argparse.Namespace):
    from .examples import resolve_problem
    from .problem import load_problem

    return load_problem(resolve_problem(args.problem), robot=getattr(args, "robot", None))


def _backend(args: argparse.Namespace, problem) -> str | None:
    return getattr(args, "backend", None) or problem.backend


def _fmt_q(q: Sequence[float]) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in q) + "]"


def _say(args: argparse.Namespace, text: str = "") -> None:
    """Print a line of the human-readable output (nothing with ``--json``)."""
    if not getattr(args, "json", False):
        print(text)


def _report(args: argparse.Namespace, code: int, **fields: Any) -> int:
    """Print the command's JSON report (with ``--json``) and return its exit code."""
    if getattr(args, "json", False):
        from .reports import envelope, to_json

        print(to_json(envelope(args.command, code, **fields)))
    return code


def _absolute(path: str | Path | None) -> str | None:
    """A path as reports give it: absolute (None stays None)."""
    return None if path is None else str(Path(path).resolve())


def _out_path(args: argparse.Namespace, dest: str, picture: bool = False) -> Path | None:
    """The output path of option ``--<dest>``, checked before any work (None: not given)."""
    value = getattr(args, dest.replace("-", "_"), None)
    if value is None:
        return None
    if picture:
        from .viz import check_picture_path

        return check_picture_path(value, f"--{dest}")
    from .io_util import check_output_path

    return check_output_path(value, f"--{dest}")


# ---------------------------------------------------------------------------------- check
def cmd_check(args: argparse.Namespace) -> int:
    from .distance import ExactDistance
    from .reports import finite, problem_summary

    out = _out_path(args, "out")
    if out is not None and not args.q_file:
        raise ConfigError("<argument>", "--out", "only with --q-file (arrays of the results)")
    problem = _load_problem(args)
    robot = problem.robot
    exact = ExactDistance(robot, problem.scene, _backend(args, problem))
    common = {"problem": problem_summary(problem), "backend": exact.name,
              "q_file": _absolute(args.q_file), "out": _absolute(out)}
    if args.q_file:
        Q = _load_q_file(args.q_file, robot)
        d = exact.distance_batch(Q)
        coll = d <= 0.0
        if out is not None:
            from .io_util import atomic_save_npz

            atomic_save_npz(out, distance=d, in_collision=coll)
        dmin = float(d.min()) if len(d) else math.inf
        _say(args, f"{len(d)} configurations, {int(coll.sum())} in collision, minimum distance "
                   f"{dmin:.6g} m" if len(d) else "0 configurations")
        if out is not None:
            _say(args, f"results -> {out}")
        code = EXIT_NO if coll.any() else EXIT_OK
        return _report(args, code, in_collision=bool(coll.any()), count=int(len(d)),
                       collision_count=int(coll.sum()), min_distance=finite(dmin),
                       configurations=[], **common)
    if args.q is not None:
        queries = [("q", robot.check_configuration(args.q, what="--q"))]
    else:
        queries = [(name, q) for name, q in (("start", problem.start), ("goal", problem.goal))
                   if q is not None]
        if not queries:
            raise ConfigError(problem.source, "start", "no --q given and the problem has no "
                              "start or goal")
    rows = [_check_row(exact, name, q) for name, q in queries]
    _say(args, f"problem {problem.name}: robot {robot.name} ({robot.n} joints), "
               f"{len(problem.scene.obstacles)} obstacles, backend {exact.name}")
    for r in rows:
        cl = r["closest"]
        what = "" if cl is None else f"; closest: {cl['link']} / {cl['other']}"
        note = ""
        if r["in_collision"] and cl is not None and not cl["penetration_depth_exact"]:
            note = " (mesh contact: not a penetration depth)"
        dist = math.inf if r["distance"] is None else r["distance"]
        _say(args, f"  {r['name']} {_fmt_q(r['q'])}: {'COLLISION' if r['in_collision'] else 'free'}"
                   f", signed distance {dist:.6g} m{note}{what}")
    collide = any(r["in_collision"] for r in rows)
    nearest = min(rows, key=lambda r: math.inf if r["distance"] is None else r["distance"])
    return _report(args, EXIT_NO if collide else EXIT_OK, in_collision=collide,
                   count=len(rows), collision_count=sum(r["in_collision"] for r in rows),
                   min_distance=nearest["distance"], configurations=rows, **common)


def _check_row(exact, name: str, q: np.ndarray) -> dict[str, Any]:
    from .reports import finite

    c = exact.closest(q)
    d = c.distance if c is not None else math.inf
    return {"name": name, "q": [float(v) for v in q], "in_collision": bool(d <= 0.0),
            "distance": finite(d),
            "closest": None if c is None else {
                "link": c.link, "other": c.other, "self_collision": bool(c.self_collision),
                "penetration_depth_exact": bool(c.depth_exact)}}


def _load_q_file(path: str, robot) -> np.ndarray:
    """An (m, n) array of configurations from an .npy file, each row checked.

    Read memory-mapped, so a header announcing more data than the file holds is refused before
    anything is allocated; only numeric dtypes are accepted (no strings, no objects, no .npz).
    """
    n = robot.n
    p = Path(path)
    if p.is_dir():
        raise ConfigError(path, "", "is a directory, not an .npy file")
    try:
        Q = np.load(p, mmap_mode="r", allow_pickle=False)
    except FileNotFoundError as exc:
        raise ConfigError(path, "", "file not found") from exc
    except (ValueError, OSError, EOFError) as exc:
        raise ConfigError(path, "", f"not a readable .npy array ({exc})") from exc
    if isinstance(Q, np.lib.npyio.NpzFile):
        names = ", ".join(Q.files[:5])
        Q.close()
        raise ConfigError(path, "", f"an .npz archive (arrays: {names or 'none'}); --q-file takes "
                          f"one (m, {n}) array saved with numpy.save (.npy)")
    if Q.dtype.kind not in "biuf":
        raise ConfigError(path, "dtype", f"expected numbers, got an array of {Q.dtype}")
    Q = np.array(Q, dtype=np.float64)
    if Q.ndim == 1 and n == Q.shape[0]:
        Q = Q[None, :]
    if Q.ndim != 2 or Q.shape[1] != n:
        raise ConfigError(path, "shape", f"expected an (m, {n}) array, got shape {Q.shape}")
    bad = ~np.isfinite(Q).all(axis=1) | ((Q < robot.lower - 1e-12) | (Q > robot.upper + 1e-12)).any(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        robot.check_configuration(Q[i], what=f"{path}: row {i}")
    return Q


# ---------------------------------------------------------------------------------- maps
def _method_params(args: argparse.Namespace) -> dict[str, Any]:
    return {"resolution": args.resolution, "r_min": args.r_min, "samples": args.samples,
            "budget": args.budget}


def _refuse_costly(estimate, force: bool) -> None:
    """A build predicted too costly needs ``--force`` (the message says what to run instead)."""
    if estimate.too_costly and not force:
        raise ConfigError("<argument>", "--method", f"{estimate.too_costly}; use "
                          f"{estimate.advice}, or add --force to build it anyway")


def _parallel(args: argparse.Namespace):
    """Where a build runs: --workers / --scheduler / --block."""
    from .parallel import Parallel

    return Parallel(workers=args.workers, scheduler=args.scheduler, block=args.block)


def _sweep_parallel(args: argparse.Namespace):
    """A sweep runs serially unless --workers or --scheduler says otherwise (its times are
    then measured while runs share the machine)."""
    from .parallel import Parallel

    return Parallel(workers=args.workers or 1, scheduler=args.scheduler)


def cmd_build(args: argparse.Namespace) -> int:
    from .maps.build import build_map
    from .maps.estimate import estimate_build
    from .maps.io import problem_provenance
    from .maps.registry import map_class
    from .problem_spec import ProblemSpec
    from .reports import map_summary, problem_summary

    out = _out_path(args, "out")
    partial = Path(str(out) + ".partial")
    from .io_util import check_output_path

    check_output_path(partial, "--out")
    problem = _load_problem(args)
    params = _method_params(args)
    backend = _backend(args, problem)
    estimate = None
    if not (args.resume and partial.is_file()):
        build_params = map_class(args.method).build_params(problem.robot, seed=args.seed, **params)
        estimate = estimate_build(problem.robot, problem.scene, args.method, build_params,
                                  bound=args.bound, backend=backend)
        _refuse_costly(estimate, args.force)
        if estimate.seconds is not None and estimate.seconds > 10:
            _say(args, f"predicted: {estimate.queries} distance queries, about "
                       f"{estimate.seconds:.0f} s")
    parallel = _parallel(args)
    spec = None if parallel.serial else ProblemSpec.from_file(problem.source, robot=args.robot)
    t0 = time.perf_counter()
    try:
        m = build_map(problem.robot, problem.scene, method=args.method, bound=args.bound,
                      backend=backend, seed=args.seed, progress=not args.quiet,
                      checkpoint=partial, resume=args.resume, parallel=parallel, spec=spec,
                      provenance=problem_provenance(problem, args.robot), **params)
    except MapMismatch as exc:
        raise MapMismatch(exc.what, exc.expected, exc.found,
                          source=str(partial) if exc.source == "map" else exc.source) from exc
    except KeyboardInterrupt as exc:
        saved = f"partial map saved to {partial}; " if partial.is_file() else ""
        print(f"error: {signal_name(exc)}: {saved}run the same command with --resume to "
              "continue", file=sys.stderr)
        return interrupt_code(exc)
    seconds = time.perf_counter() - t0
    # The completed checkpoint is the map file (compressed, provenance complete): move it.
    os.replace(partial, out)
    summary = map_summary(m, out)
    _say(args, f"{m.kind} map -> {out}: free {summary['free']:.1%}, occupied "
               f"{summary['occupied']:.1%}, unknown {summary['unknown']:.1%} of the box; "
               f"{summary['queries']} distance queries, {seconds:.1f} s")
    return _report(args, EXIT_OK, problem=problem_summary(problem), map=summary,
                   seconds=seconds, forced=bool(args.force and estimate is not None
                                                and estimate.too_costly),
                   estimate=None if estimate is None else {
                       "queries": estimate.queries, "seconds": estimate.seconds,
                       "seconds_per_query": estimate.seconds_per_query})


def cmd_cells(args: argparse.Namespace) -> int:
    from .maps.io import export_cells, load_map

    out = _out_path(args, "out")
    m = load_map(args.map)
    export_cells(m, out)
    lower, _, label = m.leaves()
    counts = {"free": int((label == 1).sum()), "occupied": int((label == 2).sum()),
              "unknown": int((label == 0).sum())}
    _say(args, f"{len(label)} cells ({lower.shape[1]} joints) -> {out}: {counts['free']} FREE, "
               f"{counts['occupied']} OCCUPIED, {counts['unknown']} UNKNOWN")
    return _report(args, EXIT_OK, map=_absolute(args.map), out=_absolute(out),
                   cells=int(len(label)), joints=list(m.robot.joint_names), **counts)


def cmd_show(args: argparse.Namespace) -> int:
    from .maps.io import load_map
    from .viz import plot_map

    out = _out_path(args, "out", picture=True)
    problem = _load_problem(args) if args.problem else None
    m = load_map(args.map, problem=problem)
    exact = None
    if problem is not None and not args.no_exact:
        from .distance import ExactDistance

        exact = ExactDistance(problem.robot, problem.scene, _backend(args, problem))
    plot_map(m, out, dims=args.dims, slice_at=args.slice, exact=exact)
    print(f"picture -> {out}")
    return EXIT_OK


# ---------------------------------------------------------------------------------- planning
def _map_plan(args: argparse.Namespace, problem, options) -> tuple[Any, dict[str, Any]]:
    """The map ``plan`` uses, or None for the default choice, and what to say about it:
    ``{origin, path}`` with origin ``file`` (``--map``), ``none`` (exact), ``cache`` / ``built``
    (the cached grid, decided after planning), or ``lazy`` (refined while planning)."""
    from .distance import default_backend_name
    from .maps.selection import DEFAULT_GRID_RESOLUTION, grid_cache_path

    if args.map:
        from .maps.io import load_map

        return load_map(args.map, problem=problem), {"origin": "file",
                                                     "path": _absolute(args.map)}
    if args.approx == "exact":
        return None, {"origin": "none", "path": None}
    robot = problem.robot
    if options.method_for(robot.n, args.approx) != "grid":
        return None, {"origin": "lazy", "path": None}
    backend = _backend(args, problem) or default_backend_name(robot)
    resolution = options.resolution or DEFAULT_GRID_RESOLUTION
    path = grid_cache_path(problem, resolution, backend)
    if not path.is_file():
        from .maps.estimate import estimate_build

        _refuse_costly(estimate_build(robot, problem.scene, "grid",
                                      {"resolution": [resolution] * robot.n}, backend=backend),
                       args.force)
    return None, {"origin": "grid", "path": str(path)}


def cmd_plan(args: argparse.Namespace) -> int:
    from .maps.selection import CACHE_ENV, MapOptions
    from .planning import plan, save_path
    from .reports import finite, map_summary, problem_summary, verification_summary

    out = _out_path(args, "out")
    problem = _load_problem(args)
    picture = None
    if not args.no_plot:
        from .viz import check_picture_path

        picture = check_picture_path(args.plot or f"{problem.name}_plan.png", "--plot")
    if args.optimize and args.planner not in OPTIMIZING_PLANNERS:
        print(f"note: {args.planner} does not optimize: it stops at its first path "
              f"(optimizing planners: {', '.join(OPTIMIZING_PLANNERS)})", file=sys.stderr)
    options = MapOptions(method=args.method, resolution=args.resolution, r_min=args.r_min,
                         progress=not args.quiet)
    map_obj, where = _map_plan(args, problem, options)
    result = plan(problem, approx=args.approx, map=map_obj, map_options=options,
                  planner=args.planner, time=args.time, seed=args.seed, simplify=args.simplify,
                  optimize=args.optimize, backend=_backend(args, problem))
    if where["origin"] == "grid":
        where["origin"] = "cache" if result.map.source == where["path"] else "built"
    _print_plan(args, result, where, CACHE_ENV)
    if result.found:
        if out is not None:
            save_path(out, result, problem)
            _say(args, f"path -> {out.resolve()}")
        if picture is not None:
            from .viz import plot_plan

            plot_plan(problem, result.map, result.path, picture)
            _say(args, f"picture -> {picture.resolve()}")
    else:
        picture = None
    m = result.map
    map_doc = {"origin": where["origin"], "path": where["path"],
               "kind": None if m is None else m.kind, "hash": result.map_hash}
    if m is not None and where["origin"] != "lazy":
        map_doc["summary"] = map_summary(m, where["path"])
    code = EXIT_OK if result.found else EXIT_NO
    return _report(
        args, code, problem=problem_summary(problem), found=bool(result.found),
        approx=result.approx, planner=result.planner, seed=result.seed,
        optimize=bool(args.optimize), simplify=bool(args.simplify), time_limit=args.time,
        planning_time=result.planning_time,
        path=None if result.path is None else np.asarray(result.path).tolist(),
        length=finite(result.length), validity_checks=int(result.validity_checks),
        motion_checks=int(result.motion_checks), distance_queries=int(result.distance_queries),
        verification=verification_summary(result.verification,
                                          0 if result.path is None else len(result.path)),
        map=map_doc, out=_absolute(out) if result.found else None, picture=_absolute(picture),
        message=result.message)


def _print_plan(args: argparse.Namespace, r, where: dict[str, Any], cache_env: str) -> None:
    origin, path = where["origin"], where["path"]
    line = {"file": f"map: {path} (given)",
            "none": "map: none (exact approximation: the distance backend decides)",
            "lazy": "map: lazy, refined while planning (not cached)",
            "cache": f"map: loaded from the cache: {path}",
            "built": f"map: built fresh and saved in the cache: {path} (folder: ${cache_env})",
            }[origin]
    if r.map is not None and origin != "none":
        res = r.map.describe_resolution()
        line += f"; {r.map.kind}, " + (f"{res} cells per joint" if r.map.kind == "grid" else res)
    _say(args, line)
    if not r.found:
        _say(args, r.message)
        return
    v = r.verification
    _say(args, f"found a path: {len(r.path)} waypoints, length {r.length:.4g}, "
               f"planning time {r.planning_time:.3f} s ({r.planner}, {r.approx}, seed {r.seed})")
    _say(args, f"  validity checks {r.validity_checks}, motion checks {r.motion_checks}, "
               f"distance queries {r.distance_queries}")
    status = "CERTIFIED collision-free" if v.certified else f"NOT certified: {v.reason}"
    _say(args, f"  exact verification: {status} ({v.queries} distance queries)")
    if r.message:
        _say(args, f"  {r.message}")


def cmd_verify(args: argparse.Namespace) -> int:
    from .planning import load_path, verify
    from .reports import problem_summary, verification_summary

    problem = _load_problem(args)
    _names, waypoints, _meta = load_path(args.path, problem=problem)
    for i, q in enumerate(waypoints):
        problem.robot.check_configuration(q, what=f"{args.path}: waypoints[{i}]")
    v = verify(problem, waypoints, backend=_backend(args, problem), min_length=args.min_length)
    k = len(waypoints)
    if v.certified:
        _say(args, f"certified: all {k - 1} segments are collision-free ({v.queries} distance "
                   "queries)" if k > 1 else
                   f"certified: the single waypoint is collision-free ({v.queries} distance "
                   "queries)")
    else:
        seg = v.first_bad_segment
        where = (f"segment {seg} ({_fmt_q(waypoints[seg])} -> {_fmt_q(waypoints[seg + 1])})"
                 if k > 1 else f"the single waypoint {_fmt_q(waypoints[0])}")
        _say(args, f"NOT certified: {where}: {v.reason}")
        if v.collision_at is not None:
            _say(args, f"  configuration in collision: {_fmt_q(v.collision_at)}")
    return _report(args, EXIT_OK if v.certified else EXIT_NO, problem=problem_summary(problem),
                   path_file=_absolute(args.path), min_length=args.min_length,
                   **verification_summary(v, k))


# ---------------------------------------------------------------------------------- bench
def _bench_outputs(args: argparse.Namespace):
    from .bench import Outputs

    return Outputs(_out_path(args, "out"), _out_path(args, "plot", picture=True),
                   _out_path(args, "ompl-log"))


def _bench_report(args: argparse.Namespace, outputs, rows, columns) -> int:
    from .reports import rows_for_json

    return _report(args, EXIT_OK, benchmark=args.bench_command, out=_absolute(outputs.csv),
                   plot=_absolute(outputs.plot), ompl_log=_absolute(outputs.ompl_log),
                   columns=list(columns), rows=rows_for_json(rows))


def cmd_bench_completeness(args: argparse.Namespace) -> int:
    from .bench import COMPLETENESS_COLUMNS, CompletenessOptions, run_completeness
    from .examples import resolve_problem

    outputs = _bench_outputs(args)
    options = CompletenessOptions(resolutions=args.resolutions, bounds=args.bounds,
                                  approxes=args.approx, planners=args.planners,
                                  trials=args.trials, time=args.time, seed=args.seed,
                                  backend=args.backend)
    rows = run_completeness(resolve_problem(args.problem), outputs, options, robot=args.robot,
                            stream=sys.stderr if args.json else None,
                            parallel=_sweep_parallel(args))
    return _bench_report(args, outputs, rows, COMPLETENESS_COLUMNS)


def cmd_bench_mbm(args: argparse.Namespace) -> int:
    from .bench import MBM_COLUMNS, MbmOptions, run_mbm

    outputs = _bench_outputs(args)
    if not Path(args.dir).is_dir():
        raise ConfigError(args.dir, "", "not a folder of MotionBenchMaker requestNNNN.yaml files")
    options = MbmOptions(robot=args.robot, approxes=args.approx, limit=args.limit,
                         time=args.time, seed=args.seed, planner=args.planner,
                         baseline=args.baseline)
    rows = run_mbm(args.dir, outputs, options, stream=sys.stderr if args.json else None,
                   parallel=_sweep_parallel(args))
    return _bench_report(args, outputs, rows, MBM_COLUMNS)


# ---------------------------------------------------------------------------------- problems
def cmd_problems(args: argparse.Namespace) -> int:
    from .examples import examples

    found = examples()
    width = max(len(e.name) for e in found)
    for e in found:
        _say(args, f"{e.name:<{width}}  {e.summary}")
    _say(args, f"\n(files in {found[0].path.parent}; the default problem is {DEFAULT_PROBLEM})")
    return _report(args, EXIT_OK, default=DEFAULT_PROBLEM,
                   problems=[{"name": e.name, "path": str(e.path), "summary": e.summary}
                             for e in found])


# ---------------------------------------------------------------------------------- signals
def signal_name(exc: BaseException) -> str:
    return "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"


def interrupt_code(exc: BaseException) -> int:
    return EXIT_SIGTERM if isinstance(exc, Terminated) else EXIT_SIGINT
