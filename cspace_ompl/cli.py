"""``cspace-ompl``: the command-line shell over the library.

Each subcommand parses its arguments, checks its output paths, calls library functions a Python
user could call directly, prints, and exits (docs/cli.md):

* 0: success; ``check``: every configuration is free; ``verify``: the path is certified;
* 1: the answer is "no": a configuration in collision, no path found, a path not certified;
* 2: bad input: one line ``error: FILE: FIELD: what is wrong`` on stderr, no traceback;
* 130 / 143: interrupted by SIGINT / SIGTERM (``build`` saves its checkpoint first: run the same
  command with ``--resume``).

``--json`` prints one JSON object on stdout instead of the text (:mod:`cspace_ompl.reports`).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import signal
import sys
import threading
import warnings
from collections.abc import Iterator, Sequence
from typing import Any

from . import __version__
from .cli_args import SEED, Formatter, Number, OneLineParser, UsageError, discrete_or_step, joint_pair
from .cli_commands import (
    EXIT_BAD_INPUT,
    EXIT_NO,
    EXIT_OK,
    EXIT_SIGINT,
    EXIT_SIGTERM,
    OPTIMIZING_PLANNERS,
    Terminated,
    cmd_bench_completeness,
    cmd_bench_mbm,
    cmd_build,
    cmd_cells,
    cmd_check,
    cmd_plan,
    cmd_problems,
    cmd_show,
    cmd_verify,
    interrupt_code,
    signal_name,
)
from .errors import CSpaceError
from .examples import DEFAULT_PROBLEM

__all__ = ["EXIT_BAD_INPUT", "EXIT_NO", "EXIT_OK", "EXIT_SIGINT", "EXIT_SIGTERM",
           "OPTIMIZING_PLANNERS", "build_parser", "main"]


# ---------------------------------------------------------------------------------- parser
_EPILOG = """\
exit codes:
  0    success (check: every configuration free; plan: a path found;
       verify: certified)
  1    a negative answer (check: a configuration in collision; plan: no
       path found; verify: the path is not certified)
  2    bad input: one line 'error: FILE: FIELD: what is wrong' on stderr
  130  interrupted (Ctrl-C); 143: terminated (SIGTERM). An interrupted
       build saves its checkpoint: run the same command with --resume.

Maps that 'plan' builds are cached in $CSPACE_OMPL_CACHE (default ~/.cache/cspace_ompl).
PROBLEM is a problem YAML file, a MotionBenchMaker requestNNNN.yaml, or the name of a bundled
problem ('cspace-ompl problems' lists them; default seed_2r). --json prints one JSON object on
stdout (schema: docs/cli.md). Run 'cspace-ompl COMMAND --help' for each command."""


def _global_flags(parser: argparse.ArgumentParser, suppress: bool) -> None:
    """``-v`` / ``-q``, accepted before or after the subcommand (in a subcommand's parser the
    defaults are suppressed, so they never overwrite what was given before it)."""
    parser.add_argument("-v", "--verbose", action="count",
                        default=argparse.SUPPRESS if suppress else 0,
                        help="log diagnostics to stderr (-vv: debugging detail, OMPL's too)")
    parser.add_argument("-q", "--quiet", action="store_true",
                        default=argparse.SUPPRESS if suppress else False,
                        help="no progress bars and no diagnostics, errors only")


def build_parser() -> argparse.ArgumentParser:
    from .versions import library_versions

    versions = library_versions()
    p = OneLineParser(
        prog="cspace-ompl", formatter_class=Formatter,
        description="Certified configuration-space maps for OMPL: exact distance checks, "
                    "certified grids / cell trees / sample coverings, planning in the inner "
                    "(safe), outer (complete) or exact approximation, and certified path "
                    "verification.",
        epilog=_EPILOG)
    p.add_argument("--version", action="version",
                   version=f"cspace-ompl {__version__} (ompl {versions['ompl']}, pinocchio "
                           f"{versions['pinocchio']}, coal {versions['coal']}, python-fcl "
                           f"{versions['fcl']}; Python {versions['python']})")
    _global_flags(p, suppress=False)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    common = OneLineParser(add_help=False)
    _global_flags(common, suppress=True)

    def add(name: str, **kwargs: Any) -> argparse.ArgumentParser:
        return sub.add_parser(name, parents=[common], formatter_class=Formatter, **kwargs)

    def problem_arg(sp):
        sp.add_argument("problem", nargs="?", default=DEFAULT_PROBLEM, metavar="PROBLEM",
                        help="problem YAML, MotionBenchMaker requestNNNN.yaml, or a bundled "
                             "problem's name ('cspace-ompl problems')")
        sp.add_argument("--robot", help="robot for a MotionBenchMaker request (default: "
                                        "panda_collision)")

    def backend_arg(sp):
        sp.add_argument("--backend", choices=("coal", "fcl", "planar"),
                        help="exact distance backend (default: the problem's, else planar for "
                             "planar robots and coal otherwise)")

    def json_arg(sp):
        sp.add_argument("--json", action="store_true",
                        help="print one JSON object on stdout instead of text (docs/cli.md)")

    sp = add("check", help="collision, signed distance and closest pair at configurations",
             description="Exact collision check at --q (or every row of --q-file, or the "
                         "problem's start and goal when neither is given). Exit 0 when every "
                         "configuration is free, 1 when one is in collision (distance <= 0), 2 "
                         "on bad input.")
    problem_arg(sp)
    backend_arg(sp)
    g = sp.add_mutually_exclusive_group()
    g.add_argument("--q", nargs="+", type=float, metavar="V",
                   help="a planning configuration, one value per planning joint [rad or m] "
                        "(default: the problem's start and goal)")
    g.add_argument("--q-file", metavar="Q.npy",
                   help="(m, n) array of configurations, saved with numpy.save (default: none)")
    json_arg(sp)
    sp.add_argument("--out", metavar="R.npz",
                    help="with --q-file: write arrays distance (m,) and in_collision (m,) "
                         "(default: none)")
    sp.set_defaults(func=cmd_check)

    def parallel_args(sp, what):
        sp.add_argument("--workers", type=Number(int, 1), metavar="N",
                        help=f"local Dask worker processes for {what} (default: one per core; "
                             "1: serial, no Dask)")
        sp.add_argument("--scheduler", metavar="ADDRESS",
                        help="an existing Dask scheduler (tcp://host:8786) to run on instead of "
                             "local workers (README: Running on a cluster; default: none)")

    def sweep_parallel_args(sp, task):
        sp.add_argument("--workers", type=Number(int, 1), metavar="N",
                        help=f"run each {task} as a task on N local Dask worker processes "
                             "(default 1: one run at a time, no Dask)")
        sp.add_argument("--scheduler", metavar="ADDRESS",
                        help="an existing Dask scheduler (tcp://host:8786) to run the tasks on "
                             "(default: none)")

    def map_params(sp, default_method):
        from .maps.registry import map_kinds

        sp.add_argument("--method", choices=map_kinds(), default=default_method,
                        help="map structure: uniform grid, adaptive cell tree, or sample covering"
                             + ("" if default_method else " (default: grid for 2 joints, else a "
                                "lazy covering (inner) or tree (outer))"))
        sp.add_argument("--resolution", type=Number(int, 1), help="grid cells per joint "
                        "(default: 64 in plan, build: a few hundred thousand cells in all)")
        sp.add_argument("--r-min", type=Number(float, 0, low_open=True, unit="[m]"),
                        help="tree: smallest cell radius to split (default 0.01; "
                             "docs/bounds.md)")
        sp.add_argument("--samples", type=Number(int, 1),
                        help="covering: number of samples (default 4096)")
        sp.add_argument("--budget", type=Number(int, 1),
                        help="cap on distance queries (default: none; a tree stops refining)")

    sp = add("build", help="build a certified C-space map",
             description="Build a certified map (FREE / OCCUPIED / UNKNOWN cells) and write it "
                         "atomically; an interrupted build (Ctrl-C, SIGTERM) saves MAP.npz.partial"
                         " and resumes with --resume. A build predicted to take more than a few "
                         "minutes, or a uniform grid over 5 or more joints, is refused without "
                         "--force (the message gives the predicted cells and time, and what to "
                         "run instead).")
    problem_arg(sp)
    backend_arg(sp)
    map_params(sp, "grid")
    sp.add_argument("--bound", choices=("global", "joint", "link"), default="link",
                    help="displacement bound (link: the tightest)")
    sp.add_argument("--seed", type=SEED, default=0, help="seed for sample coverings")
    sp.add_argument("--out", required=True, metavar="MAP.npz", help="map file to write")
    sp.add_argument("--resume", action="store_true", help="continue from MAP.npz.partial")
    sp.add_argument("--force", action="store_true",
                    help="build even when predicted to be too costly")
    json_arg(sp)
    parallel_args(sp, "a grid's blocks or a covering's rounds (trees build serially; by "
                      "default a build goes parallel when it would take more than a few seconds)")
    sp.add_argument("--block", type=Number(int, 1), metavar="CELLS",
                    help="grid cells per Dask task (default: sized from the first cells' cost)")
    sp.set_defaults(func=cmd_build)

    sp = add("cells", help="export a map's cells in the published cell format",
             description="Write lower (m, n) float64, upper (m, n) float64, label (m,) uint8 "
                         "(0 UNKNOWN, 1 FREE, 2 OCCUPIED) and joint_names (n,).")
    sp.add_argument("map", help="map file (.npz) from 'build'")
    sp.add_argument("--out", required=True, metavar="CELLS.npz", help="cell file to write")
    json_arg(sp)
    sp.set_defaults(func=cmd_cells)

    sp = add("show", help="draw a map's labels (a 2-D slice for higher dimensions)")
    sp.add_argument("map", help="map file (.npz) from 'build'")
    sp.add_argument("--problem", help="problem (file or bundled name): also draw the exact "
                                      "collision image (default: the map's recorded problem, "
                                      "no exact image)")
    sp.add_argument("--robot", help=argparse.SUPPRESS)
    backend_arg(sp)
    sp.add_argument("--dims", type=joint_pair, default=(0, 1), metavar="I,J",
                    help="the two joints drawn (indices)")
    sp.add_argument("--slice", nargs="+", type=Number(float), metavar="V",
                    help="values of all joints for the slice (default: the box centre)")
    sp.add_argument("--no-exact", action="store_true", help="skip the exact collision image")
    sp.add_argument("--out", required=True, metavar="MAP.png",
                    help="picture (.png, .pdf, .svg, ...)")
    sp.set_defaults(func=cmd_show)

    sp = add("plan", help="plan with OMPL in the inner, outer or exact approximation",
             description="Plan, then certify the returned path exactly. Says which map it used "
                         "(loaded from the cache, built fresh and cached, given, or lazy) and "
                         "writes a picture (default PROBLEM_plan.png in the current folder). "
                         "Exit 1 when no path is found. Maps are cached in $CSPACE_OMPL_CACHE "
                         "(default ~/.cache/cspace_ompl).")
    problem_arg(sp)
    backend_arg(sp)
    sp.add_argument("--approx", choices=("inner", "outer", "exact"), default="inner",
                    help="inner: every path provably collision-free; outer: complete at the "
                         "map's resolution; exact: the distance backend decides")
    sp.add_argument("--map", metavar="MAP.npz",
                    help="use this map (default: build or load a cached one)")
    map_params(sp, None)
    sp.add_argument("--planner", default="RRTConnect",
                    help="RRTConnect, RRT, PRM, PRMstar, RRTstar, InformedRRTstar, SORRTstar, "
                         "BITstar, FMT, BFMT, AORRTC")
    sp.add_argument("--time", type=Number(float, 0, low_open=True, unit="[s]"), default=5.0,
                    help="planning time limit [s]")
    sp.add_argument("--seed", type=SEED, default=0, help="random seed")
    sp.add_argument("--optimize", action="store_true",
                    help="optimizing planners (RRTstar, BITstar, ...) use the whole --time and "
                         "keep the shortest path (default: stop at the first path)")
    sp.add_argument("--simplify", action="store_true", help="simplify the path (then re-verified)")
    sp.add_argument("--force", action="store_true",
                    help="build a grid even when predicted to be too costly")
    sp.add_argument("--out", metavar="PATH.json",
                    help="write the path (docs/path_format.md; default: not written)")
    sp.add_argument("--plot", metavar="PLAN.png",
                    help="picture of the plan (default: PROBLEM_plan.png in the current folder)")
    sp.add_argument("--no-plot", action="store_true", help="no picture")
    json_arg(sp)
    sp.set_defaults(func=cmd_plan)

    from .planning import MIN_LENGTH_FLOOR

    sp = add("verify", help="certify every segment of a path file",
             description="Certified continuous check of each straight segment; exit 0 when all "
                         "are certified free, 1 otherwise, 2 when a waypoint is out of the joint "
                         "limits or the file is malformed.")
    problem_arg(sp)
    backend_arg(sp)
    sp.add_argument("--path", required=True, metavar="PATH.json",
                    help="path file (docs/path_format.md)")
    sp.add_argument("--min-length", type=Number(float, MIN_LENGTH_FLOOR, unit="[rad]"),
                    default=1e-4, help="shortest sub-segment bisected before giving up [rad]")
    json_arg(sp)
    sp.set_defaults(func=cmd_verify)

    sp = add("problems", help="list the bundled example problems")
    json_arg(sp)
    sp.set_defaults(func=cmd_problems)

    sp = add("bench", help="benchmarks: completeness vs resolution, MotionBenchMaker")
    bsub = sp.add_subparsers(dest="bench_command", required=True, metavar="BENCH")

    def add_bench(name: str, **kwargs: Any) -> argparse.ArgumentParser:
        return bsub.add_parser(name, parents=[common], formatter_class=Formatter, **kwargs)

    positive_time = Number(float, 0, low_open=True, unit="[s]")
    bp = add_bench("completeness", help="success / invalid-path rate against resolution")
    problem_arg(bp)
    backend_arg(bp)
    bp.add_argument("--resolutions", default="8,16,32,64,128", help="grid cells per joint")
    bp.add_argument("--bounds", default="link", help="displacement bounds: global, joint, link")
    bp.add_argument("--approx", default="inner,outer",
                    help="approximations: inner, inner_walk, outer, exact")
    bp.add_argument("--planners", default="RRTConnect", help="OMPL planners")
    bp.add_argument("--trials", type=Number(int, 1), default=10,
                    help="seeded runs per combination")
    bp.add_argument("--time", type=positive_time, default=2.0, help="planning time per trial [s]")
    bp.add_argument("--seed", type=SEED, default=0,
                    help="seed of the first trial (trial k: seed + k)")
    bp.add_argument("--out", required=True, metavar="RESULTS.csv", help="result CSV to write")
    bp.add_argument("--plot", metavar="RESULTS.png", help="picture of the rates (default: none)")
    bp.add_argument("--ompl-log", metavar="RESULTS.log",
                    help="also write an OMPL benchmark log (default: none)")
    json_arg(bp)
    sweep_parallel_args(bp, "(resolution, bound, approximation, trial)")
    bp.set_defaults(func=cmd_bench_completeness)
    bp = add_bench("mbm", help="run a MotionBenchMaker problem folder")
    bp.add_argument("dir", help="folder of requestNNNN.yaml / sceneNNNN.yaml pairs")
    bp.add_argument("--robot", default="panda_collision", help="robot of the requests")
    bp.add_argument("--approx", default="inner,exact",
                    help="modes besides the baseline: inner, inner_walk, outer, exact")
    bp.add_argument("--limit", type=Number(int, 1), default=None,
                    help="only the first LIMIT requests (default: all)")
    bp.add_argument("--time", type=positive_time, default=5.0, help="planning time per run [s]")
    bp.add_argument("--seed", type=SEED, default=0, help="random seed of every run")
    bp.add_argument("--planner", default="RRTConnect", help="OMPL planner for every mode")
    bp.add_argument("--baseline", type=discrete_or_step, default="discrete",
                    help="baseline motion check: 'discrete' (OMPL's default resolution) or a "
                         "step > 0 [rad]")
    bp.add_argument("--out", required=True, metavar="RESULTS.csv", help="result CSV to write")
    bp.add_argument("--plot", metavar="RESULTS.png", help="picture of the results (default: none)")
    bp.add_argument("--ompl-log", metavar="RESULTS.log",
                    help="also write an OMPL benchmark log (default: none)")
    json_arg(bp)
    sweep_parallel_args(bp, "(problem, mode)")
    bp.set_defaults(func=cmd_bench_mbm)
    return p


# ---------------------------------------------------------------------------------- main
def _on_sigterm(signum: int, frame: Any) -> None:
    raise Terminated()


@contextlib.contextmanager
def _process_setup(args: argparse.Namespace) -> Iterator[None]:
    """For the duration of one command: SIGTERM unwinds like Ctrl-C; warnings print as one line
    ``warning: ...``; OMPL logs at the level -v / -q ask for (warnings by default). Everything is
    restored afterwards (``main`` may be called from Python, by tests)."""
    verbose, quiet = getattr(args, "verbose", 0) or 0, bool(getattr(args, "quiet", False))
    level = logging.ERROR if quiet else (logging.DEBUG if verbose >= 2 else
                                         logging.INFO if verbose else logging.WARNING)
    logging.basicConfig(format="%(levelname)s %(name)s: %(message)s")
    root = logging.getLogger()
    old_level, old_show = root.level, warnings.showwarning
    root.setLevel(level)
    ompl_before = None
    if args.command in ("plan", "bench"):
        from ompl import util as ou

        ompl_before = ou.getLogLevel()
        ou.setLogLevel(ou.LOG_NONE if quiet else ou.LOG_DEBUG if verbose >= 2 else
                       ou.LOG_INFO if verbose else ou.LOG_WARN)

    def show(message, category, filename, lineno, file=None, line=None) -> None:
        print(f"warning: {message}", file=sys.stderr)

    warnings.showwarning = show
    in_main = threading.current_thread() is threading.main_thread()
    old_term = signal.signal(signal.SIGTERM, _on_sigterm) if in_main else None
    try:
        yield
    finally:
        if in_main:
            signal.signal(signal.SIGTERM, old_term)
        warnings.showwarning = old_show
        root.setLevel(old_level)
        if ompl_before is not None:
            from ompl import util as ou

            ou.setLogLevel(ompl_before)


def _fail(command: str | None, exc: BaseException, code: int, as_json: bool) -> int:
    """One line ``error: ...`` on stderr (and the error report on stdout with ``--json``)."""
    from .errors import one_line

    print(f"error: {one_line(exc, 2000)}", file=sys.stderr)
    if as_json:
        from .reports import error_report, to_json

        print(to_json(error_report(command, exc, code)))
    return code


def main(argv: Sequence[str] | None = None) -> int:
    argv = [str(a) for a in (sys.argv[1:] if argv is None else argv)]
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except UsageError as exc:
        command = next((a for a in argv if not a.startswith("-")), None)
        return _fail(command, exc, EXIT_BAD_INPUT, "--json" in argv)
    as_json = bool(getattr(args, "json", False))
    with _process_setup(args):
        try:
            return int(args.func(args))
        except CSpaceError as exc:
            return _fail(args.command, exc, EXIT_BAD_INPUT, as_json)
        except MemoryError:
            return _fail(args.command, MemoryError("out of memory: ask for a smaller map "
                                                   "(--resolution, --budget, --samples)"),
                         EXIT_BAD_INPUT, as_json)
        except KeyboardInterrupt as exc:
            return _fail(args.command, KeyboardInterrupt(signal_name(exc)),
                         interrupt_code(exc), as_json)
        except BrokenPipeError:
            # The reader of stdout went away (``| head``): nothing more can be said there.
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            return EXIT_NO
        except OSError as exc:  # the disk filled up, a folder vanished: not a bug, one line
            where = exc.filename if exc.filename is not None else "<file>"
            return _fail(args.command, OSError(f"{where}: {exc.strerror or exc}"),
                         EXIT_BAD_INPUT, as_json)


if __name__ == "__main__":
    sys.exit(main())
