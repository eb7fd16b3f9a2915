"""Benchmarks: completeness against resolution, MotionBenchMaker problem sets, OMPL benchmark logs.

Two experiments, each a plain-Python function returning one ``dict`` per CSV row, wrapped by the
``cspace-ompl bench`` subcommands:

* :func:`completeness_sweep`: for every grid resolution, displacement bound, approximation
  (``inner``: FREE states and certified motions; ``inner_walk``: FREE states and motions inside
  FREE cells, the pure inner approximation; ``outer``; ``exact``) and planner, ``trials`` seeded planning runs on one problem. A row records the success rate, how many
  returned paths FAIL the certified verification (:func:`cspace_ompl.planning.verify`), the median
  planning time, the certified free / occupied / unknown volume fractions of the map and the
  distance queries spent (map build + planning). :func:`clearance_prediction` gives the resolution
  beyond which the problem's known clearance predicts completeness (seed lesson, Problem 2).
* :func:`mbm_sweep`: every ``requestNNNN.yaml`` of a MotionBenchMaker folder, planned in each
  requested mode plus the plain OMPL baseline (exact ``isValid``, discrete motion checks), every
  returned path verified by the certified check.

Result files record what produced them: a header of ``# key: value`` comment lines (library
versions, machine, date, the command) above an ordinary CSV header (read them with
:func:`read_results_csv`, or ``pandas.read_csv(path, comment="#")``). Results can also be written
as an OMPL benchmark log (:func:`write_ompl_log`), the text format that OMPL's
``ompl_benchmark_statistics.py`` turns into an SQLite database for Planner Arena.

Why not ``ompl.tools.Benchmark``: the 2.0.1 bindings expose it, and it writes this very format, but
it drives its own ``solve()`` loop on one ``SimpleSetup`` and records only OMPL's own per-run
properties: a property set from Python on the ``RunProperties`` of its post-run event does not reach
the log (checked on 2.0.1). Our runs include building or loading a certified map and the certified
verification of each returned path, and the quantity under test (``certified``) must be in the log.
So the log is written here in the same format, and the tests parse it with OMPL's own reader
(``ompl.tools.readBenchmarkLog``, what ``ompl_benchmark_statistics.py`` calls).
"""

from __future__ import annotations

import csv
import dataclasses
import datetime as _dt
import io
import logging
import math
import os
import platform
import shlex
import socket
import statistics
import sys
import time as _time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError

log = logging.getLogger(__name__)

__all__ = ["APPROXES", "BASELINE", "BASELINE_MOTION", "COMPLETENESS_COLUMNS", "COMPLETENESS_DOC",
           "ClearancePrediction", "LogPlanner", "MBM_COLUMNS", "MBM_DOC", "OMPL_STATUS",
           "RUN_PROPERTIES", "Run", "clearance_prediction", "completeness_sweep", "grid_connects",
           "grid_step", "library_versions", "machine_info", "markdown_table", "mbm_summary",
           "mbm_sweep", "ompl_log_text", "ompl_log_to_database", "plot_completeness", "plot_mbm",
           "provenance", "read_results_csv", "run_completeness", "run_mbm", "text_table",
           "validate_endpoints", "write_csv", "write_ompl_log"]

# ---------------------------------------------------------------------------------- columns
#: Columns of the completeness CSV, in order (units in :data:`COMPLETENESS_DOC`).
COMPLETENESS_COLUMNS: tuple[str, ...] = (
    "problem", "planner", "approx", "bound", "resolution", "step", "predicted_resolution",
    "below_predicted_step", "free_connected", "outer_connected", "trials", "seeds", "found", "success_rate", "not_certified",
    "invalid_rate", "colliding", "median_time", "median_time_found", "free_fraction",
    "occupied_fraction", "unknown_fraction", "map_queries", "map_time", "plan_queries_median",
    "plan_queries_total", "total_queries", "time_limit",
)

#: One line per completeness column: meaning and unit.
COMPLETENESS_DOC: dict[str, str] = {
    "problem": "problem name",
    "planner": "OMPL planner",
    "approx": "inner (FREE states, certified motions) | inner_walk (FREE states, motions inside "
              "FREE cells: the pure inner approximation) | outer | exact",
    "bound": "displacement bound of the map (global | joint | link); empty for exact",
    "resolution": "grid cells per joint N; empty for exact (no map)",
    "step": "largest grid step max_j (b_j - a_j) / N [rad or m]; empty for exact",
    "predicted_resolution": "N* beyond which the problem's clearance predicts completeness "
                            "(clearance_prediction); empty when the problem states no clearance",
    "below_predicted_step": "1 when N > N* (the step is below the clearance bound), else 0",
    "free_connected": "1 when face-adjacent FREE cells connect the start's and goal's cells "
                      "(grid_connects); empty for exact",
    "outer_connected": "1 when non-OCCUPIED cells (any shared boundary point) connect them; 0 "
                       "proves that no outer path exists; empty for exact",
    "trials": "planning runs",
    "seeds": "the seeds of the runs, space separated",
    "found": "runs that returned an exact solution path",
    "success_rate": "found / trials",
    "not_certified": "returned paths that FAIL the certified verification (verify())",
    "invalid_rate": "not_certified / found; empty when nothing was found",
    "colliding": "returned paths on which the verification found a configuration in collision",
    "median_time": "median planning time over all runs [s] (a failed run counts its time)",
    "median_time_found": "median planning time over the successful runs [s]",
    "free_fraction": "certified FREE fraction of the box volume",
    "occupied_fraction": "certified OCCUPIED fraction",
    "unknown_fraction": "UNKNOWN fraction",
    "map_queries": "distance queries spent building the map (once per resolution and bound)",
    "map_time": "map build time [s]",
    "plan_queries_median": "median distance queries per planning run (validity + motions)",
    "plan_queries_total": "distance queries of all planning runs",
    "total_queries": "map_queries + plan_queries_total",
    "time_limit": "planning time limit per run [s]",
}

#: Columns of the MotionBenchMaker CSV, in order.
MBM_COLUMNS: tuple[str, ...] = (
    "set", "problem", "request", "mode", "planner", "seed", "start_valid", "goal_valid", "skipped",
    "found", "time", "time_limit", "validity_checks", "motion_checks", "distance_queries",
    "certified", "colliding", "verify_reason", "verify_queries", "waypoints", "length",
    "wall_time", "note",
)

#: One line per MotionBenchMaker column: meaning and unit.
MBM_DOC: dict[str, str] = {
    "set": "problem folder name (e.g. table_pick_panda)",
    "problem": "problem number NNNN",
    "request": "request file name",
    "mode": "inner | outer | exact | baseline (OMPL RRTConnect, exact isValid, discrete motions)",
    "planner": "OMPL planner",
    "seed": "random seed of the run",
    "start_valid": "1 when the start is inside the joint limits and collision-free (exact check)",
    "goal_valid": "1 when the goal is inside the joint limits and collision-free (exact check)",
    "skipped": "1 when the problem was not planned because start or goal is invalid",
    "found": "1 when an exact solution path was returned",
    "time": "planning time [s]",
    "time_limit": "planning time limit [s]",
    "validity_checks": "state validity checks made by the planner",
    "motion_checks": "motion checks made by the planner",
    "distance_queries": "exact distance queries spent planning (excluding the verification)",
    "certified": "1 when the returned path passes the certified verification",
    "colliding": "1 when the verification found a configuration of the path in collision",
    "verify_reason": "the verification's reason (certified, collision ..., uncertifiable ...)",
    "verify_queries": "distance queries spent by the verification",
    "waypoints": "states of the returned path",
    "length": "path length: sum of the Euclidean norms of the segments' joint offsets [rad]",
    "wall_time": "wall time of the whole run: setup, planning, verification [s]",
    "note": "why a problem was skipped or no path was returned",
}


# ---------------------------------------------------------------------------------- provenance
def _own_version() -> str:
    """cspace_ompl's version (the package attribute, else the installed distribution's)."""
    try:
        from . import __version__

        return str(__version__)
    except ImportError:  # an editable install made before __init__.py existed: a namespace package
        return _version("cspace-ompl")


def _version(module: str) -> str:
    try:
        from importlib.metadata import version

        return version(module)
    except Exception:  # noqa: BLE001 - a missing distribution is reported, never fatal
        return "unknown"


def library_versions() -> dict[str, str]:
    """Versions of Python, cspace_ompl and the libraries that decide the results."""
    return {
        "python": platform.python_version(),
        "cspace_ompl": _own_version(),
        "ompl": _version("ompl"),
        "pin": _version("pin"),
        "coal": _version("coal") if _version("coal") != "unknown" else _version("coal-library"),
        "python-fcl": _version("python-fcl"),
        "numpy": _version("numpy"),
        "example-robot-data": _version("example-robot-data"),
        "matplotlib": _version("matplotlib"),
    }


def cpu_model() -> str:
    """The CPU model name from /proc/cpuinfo (or ``platform.processor()`` elsewhere)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine_info() -> dict[str, str]:
    """Host name, core count, CPU model, OS."""
    return {
        "host": socket.gethostname(),
        "nproc": str(os.cpu_count() or 0),
        "cpu": cpu_model(),
        "os": f"{platform.system()} {platform.release()}",
    }


def provenance(command: str | None = None, **extra: Any) -> dict[str, str]:
    """Everything a result file records about how it was produced.

    Args:
        command: The command line that produced the file (default: this process's argv).
        **extra: More ``key: value`` entries (problem file, content hashes, parameters).
    """
    if command is None:
        command = " ".join(shlex.quote(a) for a in [Path(sys.argv[0]).name, *sys.argv[1:]])
    out = {"date": _dt.datetime.now().astimezone().isoformat(timespec="seconds"),
           "command": command}
    out.update(machine_info())
    out.update({f"version.{k}": v for k, v in library_versions().items()})
    out.update({k: str(v) for k, v in extra.items()})
    return out


def command_line(words: Sequence[str], options: Sequence[tuple[str, Any]]) -> str:
    """A shell command from positional words and ``(--option, value)`` pairs (None values left out,
    ``True`` as a bare flag), quoted for a POSIX shell."""
    out = [shlex.quote(str(w)) for w in words]
    for opt, val in options:
        if val is None or val is False:
            continue
        out.append(opt if val is True else f"{opt} {shlex.quote(str(val))}")
    return " ".join(out)


def _bench_command(kind: str, args: Any) -> str:
    """The ``cspace-ompl bench`` command equivalent to ``args`` (every option spelled out)."""
    g = lambda name: getattr(args, name, None)  # noqa: E731
    if kind == "completeness":
        words = ["cspace-ompl", "bench", "completeness", args.problem]
        opts = [("--robot", g("robot")), ("--backend", g("backend")),
                ("--resolutions", g("resolutions")), ("--bounds", g("bounds")),
                ("--approx", g("approx")), ("--planners", g("planners")),
                ("--trials", g("trials")), ("--time", g("time")), ("--out", g("out")),
                ("--plot", g("plot")), ("--ompl-log", g("ompl_log"))]
    else:
        words = ["cspace-ompl", "bench", "mbm", args.dir]
        opts = [("--robot", g("robot")), ("--approx", g("approx")), ("--limit", g("limit")),
                ("--time", g("time")), ("--seed", g("seed")), ("--out", g("out")),
                ("--plot", g("plot")), ("--ompl-log", g("ompl_log"))]
    return command_line(words, opts)


# ---------------------------------------------------------------------------------- CSV
def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, float):
        if math.isnan(v):
            return ""
        return f"{v:.6g}"
    if isinstance(v, (np.floating,)):
        return _fmt(float(v))
    if isinstance(v, (np.integer,)):
        return str(int(v))
    return str(v)


def csv_text(rows: Sequence[dict[str, Any]], columns: Sequence[str],
             meta: dict[str, str] | None = None) -> str:
    """The CSV text: ``# key: value`` provenance lines, the header, one line per row."""
    buf = io.StringIO()
    for k, v in (meta or {}).items():
        buf.write(f"# {k}: {str(v).replace(chr(10), ' ')}\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_fmt(r.get(c)) for c in columns])
    return buf.getvalue()


def write_csv(path: str | os.PathLike, rows: Sequence[dict[str, Any]], columns: Sequence[str],
              meta: dict[str, str] | None = None) -> None:
    """Write rows atomically (see :func:`csv_text`)."""
    from .io_util import atomic_write_text

    atomic_write_text(Path(path), csv_text(rows, columns, meta))


def read_results_csv(path: str | os.PathLike) -> tuple[dict[str, str], list[dict[str, str]]]:
    """Read a result CSV: ``(provenance, rows)``, values as strings."""
    meta: dict[str, str] = {}
    body: list[str] = []
    with open(path, encoding="utf-8") as f:
        for line in f:
            if line.startswith("#"):
                k, _, v = line[1:].strip().partition(":")
                meta[k.strip()] = v.strip()
            else:
                body.append(line)
    return meta, list(csv.DictReader(body))


# ---------------------------------------------------------------------------------- prediction
#: Factor c with diam_norm(cell) <= c * max_j h_j, per clearance norm, in n dimensions.
_NORM_FACTORS = {"max": lambda n: 1.0, "linf": lambda n: 1.0, "inf": lambda n: 1.0,
                 "l2": lambda n: math.sqrt(n), "euclidean": lambda n: math.sqrt(n),
                 "l1": lambda n: float(n)}


@dataclass(frozen=True)
class ClearancePrediction:
    """Resolution at which a problem's known C-space clearance predicts a complete grid.

    Attributes:
        clearance: The known clearance delta of a solution path [rad or m], from the problem.
        norm: The norm delta is measured in (``max``, ``l2`` or ``l1``).
        step: h* = delta / c_norm: grids with every step h_j < h* are predicted complete [rad].
        resolution: N* = max_j (b_j - a_j) / h*: grids with N > N* cells per joint have h_j < h*.
    """

    clearance: float
    norm: str
    step: float
    resolution: float

    def predicts(self, resolution: int) -> bool:
        """True when N = ``resolution`` is past the predicted completeness threshold."""
        return resolution > self.resolution


def clearance_prediction(problem: Any) -> ClearancePrediction | None:
    """The seed's resolution-completeness prediction for a grid on ``problem`` (None: no clearance).

    Setting. The planning box is prod_j [a_j, b_j] (the joint limits; [-pi, pi) on continuous
    joints), a uniform grid has N cells per joint of steps h_j = (b_j - a_j) / N, and the problem
    states that a solution path gamma has C-space clearance delta > 0 in a norm |.|: every q with
    |q - gamma(t)| < delta is collision-free.

    Claim (the seed lesson's Problem 2, in n dimensions). If diam(V) < delta for every cell V,
    i.e. c_norm * max_j h_j < delta with c_norm = 1 (max norm), sqrt(n) (Euclidean), n (L1), then
    every cell meeting the path lies in C_free, and these cells form a chain from the start's cell
    to the goal's cell. Hence the threshold N* = c_norm * max_j (b_j - a_j) / delta: for N > N*
    the grid has a free channel along gamma.

    Proof. Take t in [0, 1] and a closed cell V containing gamma(t). Every q in V differs from
    gamma(t) by at most h_j in coordinate j, so |q - gamma(t)| <= c_norm max_j h_j < delta and q is
    free: V is a subset of C_free. More: with rho = (delta - c_norm max_j h_j) / 2 > 0, every cell
    meeting the ball B(gamma(t), rho) lies within rho + c_norm max_j h_j < delta of gamma(t), so
    the free cells cover a tube of radius rho around gamma; a tube is open and connected, so a
    planner moving between free cells (also through their shared faces, edges and corners) has a
    path from start to goal. In one dimension with the absolute value this is the seed's statement
    h < delta (where it snaps path samples to grid points; here cells are closed boxes, errata 3).

    What it does NOT prove, and why the plots call it a prediction. The inner approximation does
    not label a cell by what is true of it but by what it can certify: a cell with centre c is
    FREE only when every pair p passes the margin test d_p(c) - tol > B_p(h/2) (bounds.py, item 3).
    A truly free cell next to an obstacle fails it. Certification along gamma needs the WORKSPACE
    clearance of the path, d_gamma = min_t min_p d_p(gamma(t)): a cell containing gamma(t) has
    |c - gamma(t)|_j <= h_j / 2, so d_p(c) >= d_p(gamma(t)) - B_p(h/2) and the test passes when
    d_gamma - tol > 2 B_p(h/2) = sum_j coeff_pj h_j (``link`` / ``joint`` bounds, linear in h).
    That second threshold, h < (d_gamma - tol) / max_p sum_j coeff_pj, is positive for any path
    with positive workspace clearance but is not implied by delta (a C-space clearance does not
    bound the workspace distance from below), so the inner approximation may need a finer grid
    than N*. The outer approximation removes only certified OCCUPIED cells, which never meet a
    free path, so it keeps gamma's channel at every resolution; what N controls there is how many
    colliding configurations the UNKNOWN cells let through. Finally a sampling planner with a
    finite time limit finds an existing channel only with some probability.

    Args:
        problem: A :class:`cspace_ompl.problem.Problem`; reads ``clearance`` [rad or m] and, when
            present, ``clearance_norm`` (default ``max``).

    Returns:
        The :class:`ClearancePrediction`, or None when the problem states no clearance.

    Raises:
        ConfigError: For a non-positive clearance or an unknown norm.
    """
    delta = getattr(problem, "clearance", None)
    if delta is None:
        return None
    delta = float(delta)
    norm = str(getattr(problem, "clearance_norm", None) or "max").lower()
    if norm not in _NORM_FACTORS:
        raise ConfigError(str(getattr(problem, "source", "<problem>")), "clearance_norm",
                          f"unknown norm {norm!r}; valid: max, l2, l1")
    if not delta > 0:
        raise ConfigError(str(getattr(problem, "source", "<problem>")), "clearance",
                          f"must be positive, got {delta}")
    robot = problem.robot
    c = _NORM_FACTORS[norm](robot.n)
    step = delta / c
    span = float(np.max(np.asarray(robot.upper) - np.asarray(robot.lower)))
    return ClearancePrediction(delta, norm, step, span / step)


def grid_step(robot: Any, resolution: int) -> float:
    """max_j (b_j - a_j) / N [rad or m]: the largest step of an N-per-joint grid."""
    return float(np.max(np.asarray(robot.upper) - np.asarray(robot.lower))) / float(resolution)


# ---------------------------------------------------------------------------------- connectivity
def grid_connects(cmap: Any, start: np.ndarray, goal: np.ndarray, approx: str) -> bool | None:
    """Whether the grid's cells of one approximation connect the start's and the goal's cells.

    ``inner``: FREE cells, adjacent through a shared (n-1)-face. The interior of a union of
    face-adjacent closed boxes is connected, so a connected FREE component holding both cells
    means the inner approximation contains a start-goal path, open around it: a probabilistically
    complete planner restricted to FREE cells finds one given time (and with ``h < delta`` of
    :func:`clearance_prediction` an oracle labelling would always connect; the certified labels
    may need a finer grid).

    ``outer``: non-OCCUPIED cells, adjacent through any shared face, edge or corner. A planner
    state outside OCCUPIED cells lies in such a cell, and a straight motion that meets no
    OCCUPIED cell passes from cell to cell through shared boundary points, so when these cells do
    NOT connect start and goal, no outer planner can return a path at all.

    Continuous joints wrap (their first and last cells are adjacent).

    Returns:
        True / False, or None when ``cmap`` is not a complete uniform grid.
    """
    from scipy import ndimage

    labels = getattr(cmap, "labels_flat", None)
    res = getattr(cmap, "resolution", None)
    if labels is None or res is None or not getattr(cmap, "complete", True):
        return None
    shape = tuple(int(v) for v in np.atleast_1d(res))
    L = np.asarray(labels).reshape(shape)
    n = len(shape)
    if approx == "inner":
        mask = L == 1
        structure = ndimage.generate_binary_structure(n, 1)
    elif approx == "outer":
        mask = L != 2
        structure = ndimage.generate_binary_structure(n, n)
    else:
        raise ValueError(f"approx must be inner or outer, got {approx!r}")
    comp, _ = ndimage.label(mask, structure=structure)
    parent = np.arange(int(comp.max()) + 1)

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = int(parent[x])
        return x

    wraps = np.asarray(getattr(cmap, "wraps", cmap.robot.wraps), dtype=bool)
    offsets = [np.array(o) for o in np.ndindex(*([3] * n))]
    for axis in np.flatnonzero(wraps):
        first = np.take(comp, 0, axis=axis)
        last = np.take(comp, shape[axis] - 1, axis=axis)
        # Pair cell k on the first slab with the cells adjacent to it on the last slab.
        others = [d for d in range(n) if d != axis]
        for off in offsets:
            o = off - 1
            if o[axis] != 0 or (approx == "inner" and np.count_nonzero(o) > 0):
                continue
            shifted = last
            for k, d in enumerate(others):
                if o[d] == 0:
                    continue
                if wraps[d]:
                    shifted = np.roll(shifted, -int(o[d]), axis=k)
                else:
                    pad = np.zeros_like(shifted)
                    sl_src = [slice(None)] * shifted.ndim
                    sl_dst = [slice(None)] * shifted.ndim
                    if o[d] > 0:
                        sl_src[k], sl_dst[k] = slice(1, None), slice(None, -1)
                    else:
                        sl_src[k], sl_dst[k] = slice(None, -1), slice(1, None)
                    pad[tuple(sl_dst)] = shifted[tuple(sl_src)]
                    shifted = pad
            both = (first > 0) & (shifted > 0)
            for a, b in zip(first[both].ravel(), shifted[both].ravel()):
                ra, rb = find(int(a)), find(int(b))
                if ra != rb:
                    parent[ra] = rb

    def cell_of(q: np.ndarray) -> tuple[int, ...]:
        q = np.asarray(cmap.robot.wrap(np.asarray(q, dtype=np.float64)[None, :]))[0]
        k = np.floor((q - cmap.lower) / cmap.h).astype(np.int64)
        return tuple(int(v) for v in np.clip(k, 0, np.asarray(shape) - 1))

    a, b = comp[cell_of(start)], comp[cell_of(goal)]
    return bool(a > 0 and b > 0 and find(int(a)) == find(int(b)))


# ---------------------------------------------------------------------------------- OMPL log
@dataclass(frozen=True)
class LogPlanner:
    """One "planner" of an OMPL benchmark log: a planner configuration and its runs.

    Attributes:
        name: Planner name as Planner Arena shows it (no newline).
        common: Settings shared by all runs, written as ``name = value`` lines.
        properties: Per-run property names with their SQL type, e.g. ``("time", "REAL")``.
        runs: One tuple of values per run, in the order of ``properties`` (None: missing).
    """

    name: str
    common: tuple[tuple[str, Any], ...]
    properties: tuple[tuple[str, str], ...]
    runs: tuple[tuple[Any, ...], ...]


#: The status enum OMPL writes (``ompl::base::PlannerStatus``), in its integer order.
OMPL_STATUS = ("Unknown status", "Invalid start", "Invalid goal", "Unrecognized goal type",
               "Timeout", "Approximate solution", "Exact solution", "Crash",
               "Abort", "Infeasible")
STATUS_TIMEOUT, STATUS_EXACT, STATUS_INVALID_START, STATUS_INVALID_GOAL = 4, 6, 1, 2


def _log_value(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "1" if v else "0"
    if isinstance(v, (float, np.floating)):
        v = float(v)
        return "" if not math.isfinite(v) else f"{v:.9g}"
    return str(v).replace(";", ",").replace("\n", " ")


def ompl_log_text(experiment: str, planners: Sequence[LogPlanner], *, time_limit: float,
                  total_time: float, seed: int = 0, setup: str = "",
                  properties: dict[str, Any] | None = None, memory_limit: float = 0.0,
                  host: str | None = None, start: _dt.datetime | None = None) -> str:
    """An OMPL benchmark log (the format of ``ompl::tools::Benchmark::saveResultsToStream``).

    Layout, as OMPL 2.0.1 writes it and ``ompl_benchmark_statistics.py`` reads it: the library
    version line, ``Experiment <name>``, ``<k> experiment properties`` and their
    ``name TYPE = value`` lines, ``Running on <host>``, ``Starting at <date>``, the setup text and
    the CPU description as ``<<<| ... |>>>`` blocks, ``<seed> is the random seed``,
    ``<t> seconds per run``, ``<m> MB per run``, ``<r> runs per planner``,
    ``<s> seconds spent to collect the data``, the enum types, ``<p> planners``; per planner its
    name, ``<c> common properties`` (``name = value``), ``<m> properties for each run``
    (``name TYPE``), ``<r> runs`` with one ``v; v; ...; `` line each, and ``.``.

    Args:
        experiment: Experiment name.
        planners: The planner configurations with their runs.
        time_limit: Planning time limit per run [s].
        total_time: Wall time spent collecting the data [s].
        seed: The experiment's base seed.
        setup: Free text describing the problem(s) (multi-line allowed).
        properties: Experiment properties ``{name: value}``; ints are INTEGER, floats REAL, other
            values VARCHAR(512).
        memory_limit: Memory limit per run [MB] (0: none).
        host: Host name (default: this machine's).
        start: Start time (default: now).
    """
    props = properties or {}
    start = start or _dt.datetime.now()
    runs_per = max((len(p.runs) for p in planners), default=0)
    props = {"cspace_ompl_version": _own_version(), **props}
    out = [f"OMPL version {_version('ompl')}",
           f"Experiment {experiment}",
           f"{len(props)} experiment properties"]
    for k, v in props.items():
        typ = ("INTEGER" if isinstance(v, (int, np.integer)) and not isinstance(v, bool)
               else "REAL" if isinstance(v, (float, np.floating)) else "VARCHAR(512)")
        name = "_".join(str(k).split())
        out.append(f"{name} {typ} = {_log_value(v)}")
    out.append(f"Running on {host or socket.gethostname()}")
    out.append(f"Starting at {start.strftime('%Y-%m-%d %H:%M:%S')}")
    out.append("<<<|")
    out.append(setup.rstrip("\n"))
    out.append("|>>>")
    out.append("<<<|")
    mi = machine_info()
    out.append(f"{mi['cpu']} ({mi['nproc']} cores), {mi['os']}, Python {platform.python_version()}")
    out.append("|>>>")
    out.append(f"{int(seed)} is the random seed")
    out.append(f"{time_limit:.9g} seconds per run")
    out.append(f"{memory_limit:.9g} MB per run")
    out.append(f"{runs_per} runs per planner")
    out.append(f"{total_time:.9g} seconds spent to collect the data")
    out.append("1 enum type")
    out.append("status|" + "|".join(OMPL_STATUS))
    out.append(f"{len(planners)} planners")
    for p in planners:
        if "\n" in p.name:
            raise ValueError(f"planner name {p.name!r} has a newline")
        out.append(p.name)
        out.append(f"{len(p.common)} common properties")
        out.extend(f"{k} = {_log_value(v)}" for k, v in p.common)
        out.append(f"{len(p.properties)} properties for each run")
        out.extend(f"{k} {t}" for k, t in p.properties)
        out.append(f"{len(p.runs)} runs")
        for r in p.runs:
            if len(r) != len(p.properties):
                raise ValueError(f"{p.name}: a run has {len(r)} values for "
                                 f"{len(p.properties)} properties")
            out.append("".join(f"{_log_value(v)}; " for v in r))
        out.append(".")
    return "\n".join(out) + "\n"


def write_ompl_log(path: str | os.PathLike, experiment: str, planners: Sequence[LogPlanner],
                   **kwargs: Any) -> None:
    """Write :func:`ompl_log_text` atomically to ``path``."""
    from .io_util import atomic_write_text

    atomic_write_text(Path(path), ompl_log_text(experiment, planners, **kwargs))


def ompl_log_to_database(log_path: str | os.PathLike, db_path: str | os.PathLike) -> None:
    """Parse an OMPL benchmark log into an SQLite database with OMPL's own reader.

    The same as ``ompl_benchmark_statistics.py LOG -d DB`` (which also computes the views).
    """
    from ompl.tools import computeViews, readBenchmarkLog

    readBenchmarkLog(str(db_path), [str(log_path)], False)
    computeViews(str(db_path), False)


# ---------------------------------------------------------------------------------- plot
PREDICTION_LABEL = "predicted by clearance (seed Problem 2)"


def _num(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def plot_completeness(rows: Sequence[dict[str, Any]], path: str | os.PathLike, *,
                      prediction: ClearancePrediction | None = None, title: str = "") -> None:
    """Success rate and invalid-path rate against resolution (log2 axis), one line per series.

    A series is one (approx, bound, planner) combination; exact rows (no map) are drawn as
    horizontal dashed lines. The vertical line marks N* of :func:`clearance_prediction`.

    Args:
        rows: Rows of :func:`completeness_sweep` (or read back from its CSV).
        path: PNG file to write.
        prediction: The clearance prediction to draw, if any.
        title: Figure title.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series: dict[tuple[str, str, str], list[tuple[float, float, float]]] = {}
    flat: dict[tuple[str, str], tuple[float, float]] = {}
    planners = {str(r["planner"]) for r in rows}
    for r in rows:
        res = _num(r.get("resolution"))
        succ, inv = _num(r.get("success_rate")), _num(r.get("invalid_rate"))
        if math.isnan(res):
            flat[(str(r["approx"]), str(r["planner"]))] = (succ, inv)
            continue
        key = (str(r["approx"]), str(r["bound"]), str(r["planner"]))
        series.setdefault(key, []).append((res, succ, inv))
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.6), sharex=True)
    colours = {"inner": "tab:green", "inner_walk": "tab:olive", "outer": "tab:red",
               "exact": "tab:blue"}
    styles = {"link": "-", "joint": "--", "global": ":"}
    markers = ["o", "s", "^", "D", "v"]
    for i, (key, pts) in enumerate(sorted(series.items())):
        approx, bound, planner = key
        pts.sort()
        x = [p[0] for p in pts]
        label = f"{approx}, {bound}" + (f", {planner}" if len(planners) > 1 else "")
        kw = dict(color=colours.get(approx), linestyle=styles.get(bound, "-"),
                  marker=markers[i % len(markers)], label=label)
        axes[0].plot(x, [p[1] for p in pts], **kw)
        axes[1].plot(x, [p[2] for p in pts], **kw)
    for (approx, planner), (succ, inv) in sorted(flat.items()):
        label = "exact (no map)" + (f", {planner}" if len(planners) > 1 else "")
        axes[0].axhline(succ, color=colours.get(approx, "k"), linestyle="-.", label=label)
        if not math.isnan(inv):
            axes[1].axhline(inv, color=colours.get(approx, "k"), linestyle="-.", label=label)
    ticks = sorted({p[0] for pts in series.values() for p in pts})
    first_connected: dict[str, float] = {}
    for r in rows:
        if _truthy(r.get("free_connected")) and not math.isnan(_num(r.get("resolution"))):
            b = str(r.get("bound"))
            first_connected[b] = min(first_connected.get(b, math.inf), _num(r["resolution"]))
    for ax, ylab in zip(axes, ("success rate", "returned paths failing certified verification")):
        ax.set_xscale("log", base=2)
        if ticks:
            ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
            ax.minorticks_off()
        ax.set_xlabel("resolution N (cells per joint)")
        ax.set_ylabel(ylab)
        ax.set_ylim(-0.05, 1.05)
        ax.grid(True, alpha=0.3)
        if prediction is not None:
            ax.axvline(prediction.resolution, color="k", linestyle="--", alpha=0.7,
                       label=f"{PREDICTION_LABEL}: N* = {prediction.resolution:.3g}")
        for bound, n_conn in first_connected.items():
            ax.axvline(n_conn, color="tab:green", linestyle=styles.get(bound, "-"), alpha=0.3,
                       linewidth=4, zorder=0,
                       label=f"FREE cells connect start and goal ({bound} bound, measured)")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.17 + 0.02 * max(0, len(labels) // 3 - 3), 1, 1))
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_mbm(rows: Sequence[dict[str, Any]], path: str | os.PathLike, title: str = "") -> None:
    """Per mode: found / certified / colliding counts (bars) and planning times (box plot)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    modes = list(dict.fromkeys(str(r["mode"]) for r in rows))
    planned = [r for r in rows if not _truthy(r.get("skipped"))]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    width = 0.25
    for k, (what, colour) in enumerate((("found", "tab:blue"), ("certified", "tab:green"),
                                        ("colliding", "tab:red"))):
        vals = [sum(1 for r in planned if r["mode"] == m and _truthy(r.get(what))) for m in modes]
        axes[0].bar([i + (k - 1) * width for i in range(len(modes))], vals, width, label=what,
                    color=colour)
    axes[0].set_xticks(range(len(modes)), modes)
    axes[0].set_ylabel("problems")
    axes[0].legend(fontsize=8)
    times = [[_num(r["time"]) for r in planned if r["mode"] == m and _truthy(r.get("found"))]
             for m in modes]
    axes[1].boxplot([t if t else [math.nan] for t in times])
    axes[1].set_xticks(range(1, len(modes) + 1), modes)
    axes[1].set_yscale("log")
    axes[1].set_ylabel("planning time of found paths [s]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _truthy(v: Any) -> bool:
    if isinstance(v, str):
        return v.strip() in ("1", "True", "true", "yes")
    return bool(v)


# ---------------------------------------------------------------------------------- helpers
def parse_list(text: str | Sequence[Any] | None, kind: type = str, *, what: str = "list",
               valid: Sequence[str] | None = None) -> list[Any]:
    """``"8,16,32"`` -> ``[8, 16, 32]`` (a sequence is passed through, converted).

    Raises:
        ConfigError: An empty list, an entry that is not a ``kind``, or one outside ``valid``.
    """
    if text is None:
        return []
    items = [s.strip() for s in text.split(",")] if isinstance(text, str) else list(text)
    items = [s for s in items if s != ""]
    out = []
    for s in items:
        try:
            v = kind(s)
        except (TypeError, ValueError) as exc:
            raise ConfigError("<argument>", what, f"{s!r} is not a {kind.__name__}") from exc
        if valid is not None and v not in valid:
            raise ConfigError("<argument>", what, f"unknown value {v!r}; valid: {', '.join(valid)}")
        out.append(v)
    if not out:
        raise ConfigError("<argument>", what, "empty list")
    return out


def _median(xs: Iterable[float]) -> float:
    xs = [float(x) for x in xs if x is not None and not math.isnan(float(x))]
    return float(statistics.median(xs)) if xs else math.nan


def _quiet_ompl() -> None:
    """OMPL's own console messages off (``Error: RRTConnect: start tree could not be
    initialized`` for every inner run whose start is in no FREE cell, and the like): the benchmark
    records each run's outcome and message instead."""
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)


def _load(problem: Any, robot: str | None = None) -> Any:
    if isinstance(problem, (str, os.PathLike)):
        from .problem import load_problem

        return load_problem(problem, robot=robot)
    return problem


@dataclass(frozen=True)
class Run:
    """One planning run of a benchmark (a row of the OMPL log).

    Attributes:
        key: The combination it belongs to (planner name in the OMPL log).
        seed: Random seed.
        found: An exact solution path was returned.
        time: Planning time [s].
        status: OMPL status enum value (:data:`OMPL_STATUS`).
        certified: The returned path passed the certified verification.
        colliding: The verification found a configuration of the path in collision.
        validity_checks: State validity checks.
        motion_checks: Motion checks.
        distance_queries: Distance queries spent planning.
        verify_queries: Distance queries spent verifying.
        length: Path length [rad] (nan when not found).
        waypoints: Path states (0 when not found).
        reason: The verification's reason, or why there is no path.
        problem: Problem index (MotionBenchMaker NNNN; 0 otherwise).
    """

    key: str
    seed: int
    found: bool
    time: float
    status: int
    certified: bool
    colliding: bool
    validity_checks: int
    motion_checks: int
    distance_queries: int
    verify_queries: int
    length: float
    waypoints: int
    reason: str
    problem: int = 0


#: Per-run properties of the OMPL logs written here, with their SQL types.
RUN_PROPERTIES: tuple[tuple[str, str], ...] = (
    ("problem", "INTEGER"), ("seed", "INTEGER"), ("time", "REAL"), ("solved", "BOOLEAN"),
    ("status", "ENUM"), ("certified", "BOOLEAN"), ("collision witnessed", "BOOLEAN"),
    ("solution length", "REAL"), ("solution segments", "INTEGER"),
    ("validity checks", "INTEGER"), ("motion checks", "INTEGER"),
    ("distance queries", "INTEGER"), ("verification queries", "INTEGER"),
)


def _run_values(r: Run) -> tuple[Any, ...]:
    return (r.problem, r.seed, r.time, r.found, r.status, r.certified if r.found else None,
            r.colliding if r.found else None, r.length if r.found else None,
            max(0, r.waypoints - 1) if r.found else None, r.validity_checks, r.motion_checks,
            r.distance_queries, r.verify_queries)


def _run_from_plan(key: str, seed: int, res: Any, problem_index: int = 0) -> Run:
    v = res.verification
    return Run(key, int(seed), bool(res.found), float(res.planning_time),
               STATUS_EXACT if res.found else STATUS_TIMEOUT, bool(res.found and v.certified),
               bool(res.found and v.collision_at is not None), int(res.validity_checks),
               int(res.motion_checks), int(res.distance_queries), int(v.queries),
               float(res.length) if res.found else math.nan,
               int(len(res.path)) if res.found and res.path is not None else 0,
               str(v.reason if res.found else (res.message or "no path")), problem_index)


def _plan_run(problem: Any, key: str, seed: int, problem_index: int = 0, **kwargs: Any) -> Run:
    """One :func:`cspace_ompl.planning.plan` call as a :class:`Run`, never raising for its outcome.

    ``plan`` raises ``AssertionError`` when an inner / exact path with certified motions fails
    the verification (a soundness bug). A benchmark must show that, not die of it: the run is
    recorded as found and NOT certified, and the error is logged.
    """
    from .errors import PlanningError
    from .planning import plan

    t0 = _time.perf_counter()
    try:
        res = plan(problem, seed=seed, **kwargs)
    except AssertionError as exc:
        log.error("%s seed %d: %s", key, seed, exc)
        return Run(key, seed, True, _time.perf_counter() - t0, STATUS_EXACT, False, False, 0, 0,
                   0, 0, math.nan, 0, f"soundness bug: {exc}", problem_index)
    except PlanningError as exc:
        return Run(key, seed, False, 0.0, 0, False, False, 0, 0, 0, 0, math.nan, 0, str(exc),
                   problem_index)
    run = _run_from_plan(key, seed, res, problem_index)
    cmap, approx = kwargs.get("map"), kwargs.get("approx", "inner")
    if not run.found and cmap is not None and approx in ("inner", "outer"):
        # OMPL stops at once when the start or goal is invalid for the checker ("start tree could
        # not be initialized"); record that as OMPL's status does.
        inside = cmap.is_free_inner if approx == "inner" else cmap.is_free_outer
        for q, status, what in ((problem.start, STATUS_INVALID_START, "start"),
                                (problem.goal, STATUS_INVALID_GOAL, "goal")):
            if not inside(np.asarray(q, dtype=np.float64)):
                return dataclasses.replace(run, status=status,
                                           reason=f"{what} not in the {approx} approximation")
    return run


# ---------------------------------------------------------------------------------- completeness
APPROXES = ("inner", "inner_walk", "outer", "exact")

#: plan() arguments of each benchmark approximation.
_PLAN_ARGS: dict[str, dict[str, Any]] = {
    "inner": {"approx": "inner"},
    "inner_walk": {"approx": "inner", "motion": "walk"},
    "outer": {"approx": "outer"},
    "exact": {"approx": "exact"},
}


def _combo_key(planner: str, approx: str, bound: str | None, resolution: int | None) -> str:
    if approx == "exact":
        return f"{planner} exact"
    return f"{planner} {approx} {bound} N={resolution}"


def completeness_sweep(problem: Any, resolutions: Sequence[int], bounds: Sequence[str],
                       approxes: Sequence[str], planners: Sequence[str], trials: int,
                       time: float, seed0: int = 0, *, backend: str | None = None,
                       runs: list[Run] | None = None, maps: dict | None = None,
                       stream: Any = None) -> list[dict[str, Any]]:
    """Success and invalid-path rates of grid planning against resolution.

    For every bound and resolution one uniform grid is built (``build_map(method="grid")``) and
    shared by all approximations, planners and trials; trial k of every combination uses seed
    ``seed0 + k`` (common random numbers across the combinations). Every returned path is verified
    by :func:`cspace_ompl.planning.verify` (``plan`` always does it; what it verified is what is
    counted). ``exact`` needs no map: it is run once per planner (its row has no resolution).

    Args:
        problem: A :class:`cspace_ompl.problem.Problem` or a problem file.
        resolutions: Grid cells per joint N.
        bounds: Displacement bounds of the maps (``global``, ``joint``, ``link``).
        approxes: Approximations (``inner``, ``outer``, ``exact``).
        planners: OMPL planner names.
        trials: Runs per combination.
        time: Planning time limit per run [s].
        seed0: Seed of the first trial.
        backend: Distance backend (default: the problem's).
        runs: When given, every :class:`Run` is appended to it (for the OMPL log).
        maps: When given, filled with ``{(bound, N): map}``.
        stream: When given, one progress line per combination is written to it.

    Returns:
        One dict per combination with the keys of :data:`COMPLETENESS_COLUMNS`.
    """
    from .maps.build import build_map

    problem = _load(problem)
    approxes = [a for a in approxes]
    for a in approxes:
        if a not in APPROXES:
            raise ConfigError("<argument>", "approx", f"unknown approximation {a!r}; valid: "
                              f"{', '.join(APPROXES)}")
    if trials < 1:
        raise ConfigError("<argument>", "trials", f"must be at least 1, got {trials}")
    _quiet_ompl()
    backend = backend or problem.backend
    pred = clearance_prediction(problem)
    seeds = [seed0 + k for k in range(trials)]
    rows: list[dict[str, Any]] = []

    def run_combo(approx: str, planner: str, cmap: Any, bound: str | None, N: int | None,
                  map_time: float, connected: tuple[bool | None, bool | None]) -> None:
        key = _combo_key(planner, approx, bound, N)
        rs = [_plan_run(problem, key, s, map=cmap, planner=planner, time=time, backend=backend,
                        **_PLAN_ARGS[approx]) for s in seeds]
        if runs is not None:
            runs.extend(rs)
        found = [r for r in rs if r.found]
        bad = [r for r in found if not r.certified]
        vf = cmap.volume_fractions() if cmap is not None else None
        map_q = int(vf.queries) if vf is not None else 0
        plan_q = [r.distance_queries for r in rs]
        row = {
            "problem": problem.name, "planner": planner, "approx": approx,
            "bound": bound or "", "resolution": N,
            "step": grid_step(problem.robot, N) if N else None,
            "predicted_resolution": pred.resolution if pred else None,
            "below_predicted_step": (pred.predicts(N) if (pred and N) else None),
            "free_connected": connected[0], "outer_connected": connected[1],
            "trials": trials, "seeds": " ".join(str(s) for s in seeds),
            "found": len(found), "success_rate": len(found) / trials,
            "not_certified": len(bad),
            "invalid_rate": (len(bad) / len(found)) if found else None,
            "colliding": sum(1 for r in found if r.colliding),
            "median_time": _median(r.time for r in rs),
            "median_time_found": _median(r.time for r in found),
            "free_fraction": vf.free if vf else None,
            "occupied_fraction": vf.occupied if vf else None,
            "unknown_fraction": vf.unknown if vf else None,
            "map_queries": map_q, "map_time": map_time if cmap is not None else None,
            "plan_queries_median": _median(plan_q), "plan_queries_total": int(sum(plan_q)),
            "total_queries": map_q + int(sum(plan_q)), "time_limit": time,
        }
        rows.append(row)
        if stream is not None:
            inv = "-" if row["invalid_rate"] is None else f"{row['invalid_rate']:.0%}"
            print(f"  {key:<32} found {len(found):>3}/{trials}  not certified {len(bad):>3} "
                  f"({inv})  median {row['median_time']:.3f} s", file=stream, flush=True)

    for bound in bounds:
        for N in resolutions:
            t0 = _time.perf_counter()
            cmap = build_map(problem.robot, problem.scene, method="grid", resolution=int(N),
                             bound=bound, backend=backend, progress=False)
            map_time = _time.perf_counter() - t0
            if maps is not None:
                maps[(bound, int(N))] = cmap
            connected = (grid_connects(cmap, problem.start, problem.goal, "inner"),
                         grid_connects(cmap, problem.start, problem.goal, "outer"))
            for approx in approxes:
                if approx == "exact":
                    continue
                for planner in planners:
                    run_combo(approx, planner, cmap, bound, int(N), map_time, connected)
    if "exact" in approxes:
        for planner in planners:
            run_combo("exact", planner, None, None, None, 0.0, (None, None))
    return rows


def _completeness_log_planners(rows: Sequence[dict[str, Any]], runs: Sequence[Run]) -> list[LogPlanner]:
    by_key: dict[str, list[Run]] = {}
    for r in runs:
        by_key.setdefault(r.key, []).append(r)
    out = []
    for row in rows:
        key = _combo_key(row["planner"], row["approx"], row["bound"] or None, row["resolution"])
        common = tuple((k, row[k]) for k in ("approx", "bound", "resolution", "step",
                                              "free_fraction", "occupied_fraction",
                                              "unknown_fraction", "map_queries", "map_time")
                       if row.get(k) is not None and row.get(k) != "")
        out.append(LogPlanner(key.replace(" ", "_"), common, RUN_PROPERTIES,
                              tuple(_run_values(r) for r in by_key.get(key, []))))
    return out


# ---------------------------------------------------------------------------------- tables
def text_table(header: Sequence[str], body: Sequence[Sequence[Any]]) -> str:
    """A fixed-width text table (right-aligned numbers)."""
    cells = [[str(h) for h in header]] + [[_cell(v) for v in r] for r in body]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    lines = []
    for k, r in enumerate(cells):
        lines.append("  ".join(c.rjust(w) if k and _numeric(c) else c.ljust(w)
                               for c, w in zip(r, widths)).rstrip())
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def markdown_table(header: Sequence[str], body: Sequence[Sequence[Any]]) -> str:
    """A GitHub-flavoured markdown table."""
    lines = ["| " + " | ".join(str(h) for h in header) + " |",
             "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(_cell(v) for v in r) + " |" for r in body]
    return "\n".join(lines)


def _cell(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        if math.isnan(v):
            return "-"
        return f"{v:.3g}"
    return str(v)


def _numeric(s: str) -> bool:
    try:
        float(s.rstrip("%").replace(" ms", "").replace(" s", ""))
        return True
    except ValueError:
        return False


def _yn(v: Any) -> str:
    return "-" if v in (None, "") else ("yes" if _truthy(v) else "no")


def _pct(v: Any) -> str:
    x = _num(v)
    return "-" if math.isnan(x) else f"{x:.0%}"


def _secs(v: Any) -> str:
    x = _num(v)
    return "-" if math.isnan(x) else (f"{x * 1000:.0f} ms" if x < 1 else f"{x:.2f} s")


COMPLETENESS_TABLE_HEADER = ("approx", "bound", "N", "step [rad]", "N > N*", "FREE/outer connect",
                             "found",
                             "not certified", "median time", "free", "unknown", "queries")


def completeness_table_rows(rows: Sequence[dict[str, Any]]) -> list[list[Any]]:
    """The summary table body of :func:`completeness_sweep` rows (also read back from CSV)."""
    body = []
    for r in rows:
        res = r.get("resolution")
        below = r.get("below_predicted_step")
        body.append([
            r["approx"] + ("" if len({x["planner"] for x in rows}) == 1 else f" ({r['planner']})"),
            r.get("bound") or "-", res if res not in (None, "") else "-",
            _cell(_num(r.get("step"))) if r.get("step") not in (None, "") else "-",
            "-" if below in (None, "") else ("yes" if _truthy(below) else "no"),
            _yn(r.get("free_connected")) + "/" + _yn(r.get("outer_connected"))
            if r.get("free_connected") not in (None, "") else "-",
            f"{r['found']}/{r['trials']}",
            f"{r['not_certified']} ({_pct(r.get('invalid_rate'))})",
            _secs(r.get("median_time")),
            _pct(r.get("free_fraction")) if r.get("free_fraction") not in (None, "") else "-",
            _pct(r.get("unknown_fraction")) if r.get("unknown_fraction") not in (None, "") else "-",
            r.get("total_queries"),
        ])
    return body


def run_completeness(args: Any, stream: Any = None) -> list[dict[str, Any]]:
    """``cspace-ompl bench completeness``: sweep, print the table, write CSV / plot / OMPL log.

    Reads ``args.problem``, ``args.robot``, ``args.backend``, ``args.resolutions`` ("8,16,32"),
    ``args.bounds``, ``args.approx``, ``args.planners`` (comma-separated strings),
    ``args.trials``, ``args.time`` [s], ``args.seed`` (optional, default 0), ``args.out``,
    ``args.plot`` and ``args.ompl_log`` (optional paths). Prints to ``stream`` (stdout).
    """
    from .bounds import BOUND_KINDS
    from .planning import PLANNERS

    stream = stream or sys.stdout
    problem = _load(args.problem, getattr(args, "robot", None))
    resolutions = parse_list(args.resolutions, int, what="resolutions")
    if any(n < 1 for n in resolutions):
        raise ConfigError("<argument>", "resolutions", "every resolution must be positive")
    bounds = parse_list(args.bounds, str, what="bounds", valid=BOUND_KINDS)
    approxes = parse_list(args.approx, str, what="approx", valid=APPROXES)
    planners = parse_list(args.planners, str, what="planners", valid=PLANNERS)
    seed0 = int(getattr(args, "seed", 0) or 0)
    pred = clearance_prediction(problem)
    print(f"completeness sweep: {problem.name}, resolutions {resolutions}, bounds {bounds}, "
          f"{approxes}, {planners}, {args.trials} trials x {args.time:g} s", file=stream)
    if pred is not None:
        print(f"  clearance {pred.clearance:g} rad ({pred.norm} norm): completeness predicted for "
              f"step < {pred.step:.4g} rad, i.e. N > N* = {pred.resolution:.4g} "
              f"(seed Problem 2)", file=stream)
    runs: list[Run] = []
    t0 = _time.perf_counter()
    start = _dt.datetime.now()
    rows = completeness_sweep(problem, resolutions, bounds, approxes, planners, int(args.trials),
                              float(args.time), seed0, backend=getattr(args, "backend", None),
                              runs=runs, stream=stream)
    total = _time.perf_counter() - t0
    meta = provenance(_bench_command("completeness", args), problem=problem.source,
                      problem_hash=problem.content_hash(),
                      clearance="" if pred is None else f"{pred.clearance:g} rad ({pred.norm})",
                      predicted_resolution="" if pred is None else f"{pred.resolution:.6g}",
                      seed0=seed0, wall_time=f"{total:.1f} s")
    write_csv(args.out, rows, COMPLETENESS_COLUMNS, meta)
    print("", file=stream)
    print(text_table(COMPLETENESS_TABLE_HEADER, completeness_table_rows(rows)), file=stream)
    print(f"\nresults -> {args.out} ({total:.1f} s)", file=stream)
    if getattr(args, "plot", None):
        plot_completeness(rows, args.plot, prediction=pred,
                          title=f"{problem.name}: {args.trials} trials x {args.time:g} s per point")
        print(f"plot -> {args.plot}", file=stream)
    if getattr(args, "ompl_log", None):
        setup = (f"cspace_ompl completeness sweep on {problem.name} ({problem.source})\n"
                 f"robot {problem.robot.name}, {problem.robot.n} joints; start "
                 f"{np.asarray(problem.start).tolist()}, goal {np.asarray(problem.goal).tolist()}"
                 f"\ncommand: {meta['command']}")
        write_ompl_log(args.ompl_log, f"completeness_{problem.name}",
                       _completeness_log_planners(rows, runs), time_limit=float(args.time),
                       total_time=total, seed=seed0, setup=setup, start=start,
                       properties={"problem": problem.name, "trials": int(args.trials)})
        print(f"OMPL benchmark log -> {args.ompl_log}", file=stream)
    return rows


# ---------------------------------------------------------------------------------- MotionBenchMaker
#: The mode every MotionBenchMaker run adds: what an OMPL user writes without cspace_ompl.
BASELINE = "baseline"

#: Motion check of the baseline: OMPL's default discrete check, states every 1% of the space's
#: maximum extent (about 0.14 rad of joint motion on the Panda); a number means every that many rad.
BASELINE_MOTION: str | float = "discrete"


def _request_files(folder: str | os.PathLike, limit: int | None) -> list[Path]:
    d = Path(folder)
    if not d.is_dir():
        raise ConfigError(str(d), "", "not a folder of MotionBenchMaker requestNNNN.yaml files")
    files = sorted(p for p in d.iterdir()
                   if p.is_file() and p.name.startswith("request") and p.suffix in (".yaml", ".yml"))
    if not files:
        raise ConfigError(str(d), "", "no requestNNNN.yaml files in this folder")
    if limit is not None:
        if limit < 1:
            raise ConfigError("<argument>", "limit", f"must be at least 1, got {limit}")
        files = files[:limit]
    return files


def _problem_number(path: Path) -> int:
    digits = "".join(ch for ch in path.stem if ch.isdigit())
    return int(digits) if digits else 0


def validate_endpoints(problem: Any, backend: str | None = None) -> tuple[bool, bool, str]:
    """Exact re-validation of a problem's start and goal against the robot model in use.

    Valid means inside the joint limits and collision-free (signed distance > 0 for every pair,
    robot-obstacle and self pairs).

    Returns:
        ``(start_valid, goal_valid, note)``; ``note`` names the colliding pair(s).
    """
    from .distance import ExactDistance
    from .errors import ConfigurationError

    robot = problem.robot
    dist = ExactDistance(robot, problem.scene, backend or problem.backend)
    verdicts, notes = [], []
    for q, what in ((problem.start, "start"), (problem.goal, "goal")):
        try:
            q = robot.check_configuration(q, what)
        except ConfigurationError as exc:
            verdicts.append(False)
            notes.append(str(exc))
            continue
        c = dist.closest(q)
        ok = c is None or c.distance > 0.0
        verdicts.append(ok)
        if not ok:
            notes.append(f"{what} in collision: {c.link} / {c.other} ({c.distance:.4g} m)")
    return verdicts[0], verdicts[1], "; ".join(notes)


def mbm_sweep(dir: str | os.PathLike, robot: str = "panda_collision",
              approxes: Sequence[str] = ("inner", "exact"), limit: int | None = None,
              time: float = 5.0, seed: int = 0, *, planner: str = "RRTConnect",
              baseline: str | float | None = BASELINE_MOTION, backend: str | None = None,
              runs: list[Run] | None = None, stream: Any = None) -> list[dict[str, Any]]:
    """Plan every MotionBenchMaker request of a folder in each mode, verify every returned path.

    Every ``requestNNNN.yaml`` (sorted, the first ``limit``) is read with
    :func:`cspace_ompl.problem.load_mbm_problem` for ``robot``. Its start and goal are re-validated
    exactly (:func:`validate_endpoints`): the benchmark's Panda is not example-robot-data's, so some
    are in collision here. Such a problem, or one whose request cannot be read for this robot, is
    not planned but still gets one row per mode with ``skipped`` = 1 and the reason in ``note``:
    nothing is dropped silently. The others are planned in each of ``approxes`` (``inner``:
    certified map + certified motions; ``outer``; ``exact``: exact states + certified motions) and
    in the ``baseline`` mode: exact ``isValid`` with OMPL's discrete motion checks
    (``plan(approx="exact", motion=baseline)``). Every returned path is verified by the certified
    check (``plan`` always does it).

    Args:
        dir: Folder of ``requestNNNN.yaml`` / ``sceneNNNN.yaml`` pairs.
        robot: Robot name or file for the requests.
        approxes: Modes besides the baseline.
        limit: Only the first ``limit`` requests.
        time: Planning time limit per run [s].
        seed: Random seed of every run.
        planner: OMPL planner.
        baseline: Motion check of the baseline (``"discrete"``: OMPL's default 1% of the space's
            extent; a number: every that many rad); None leaves the baseline out.
        backend: Distance backend (default: the robot's).
        runs: When given, every :class:`Run` is appended to it (for the OMPL log).
        stream: When given, one progress line per problem is written to it.

    Returns:
        One dict per (problem, mode) with the keys of :data:`MBM_COLUMNS`.
    """
    from .errors import CSpaceError
    from .problem import load_mbm_problem

    for a in approxes:
        if a not in APPROXES:
            raise ConfigError("<argument>", "approx", f"unknown approximation {a!r}; valid: "
                              f"{', '.join(APPROXES)}")
    _quiet_ompl()
    files = _request_files(dir, limit)
    set_name = Path(dir).name
    modes: list[tuple[str, dict[str, Any]]] = [(a, {"approx": a}) for a in approxes]
    if baseline is not None:
        modes.append((BASELINE, {"approx": "exact", "motion": baseline}))
    rows: list[dict[str, Any]] = []
    for f in files:
        num = _problem_number(f)
        base = {"set": set_name, "problem": num, "request": f.name, "planner": planner,
                "seed": seed, "time_limit": time}
        try:
            problem = load_mbm_problem(f, robot=robot)
        except CSpaceError as exc:
            # A start or goal outside this model's joint limits (or an unreadable request): it is
            # counted as invalid for every mode, never dropped.
            field = str(getattr(exc, "field", ""))
            sv = not field.startswith("start")
            gv = not field.startswith("goal")
            if sv and gv:
                sv = gv = False
            for mode, _ in modes:
                rows.append({**base, "mode": mode, "start_valid": sv, "goal_valid": gv,
                             "skipped": True, "found": False, "note": f"not loaded: {exc}"})
                if runs is not None:
                    runs.append(Run(mode, seed, False, 0.0, STATUS_INVALID_START if not sv
                                    else STATUS_INVALID_GOAL, False, False, 0, 0, 0, 0,
                                    math.nan, 0, str(exc), num))
            if stream is not None:
                print(f"  {f.name}: skipped ({exc})", file=stream, flush=True)
            continue
        sv, gv, note = validate_endpoints(problem, backend)
        if not (sv and gv):
            for mode, _ in modes:
                rows.append({**base, "mode": mode, "start_valid": sv, "goal_valid": gv,
                             "skipped": True, "found": False, "note": note})
                if runs is not None:
                    runs.append(Run(mode, seed, False, 0.0, STATUS_INVALID_START if not sv
                                    else STATUS_INVALID_GOAL, False, False, 0, 0, 0, 0,
                                    math.nan, 0, note, num))
            if stream is not None:
                print(f"  {f.name}: skipped ({note})", file=stream, flush=True)
            continue
        summary = []
        for mode, kw in modes:
            t0 = _time.perf_counter()
            r = _plan_run(problem, mode, seed, num, planner=planner, time=time, backend=backend,
                          **kw)
            wall = _time.perf_counter() - t0
            if runs is not None:
                runs.append(r)
            rows.append({**base, "mode": mode, "start_valid": True, "goal_valid": True,
                         "skipped": False, "found": r.found, "time": r.time,
                         "wall_time": wall, "validity_checks": r.validity_checks,
                         "motion_checks": r.motion_checks, "distance_queries": r.distance_queries,
                         "certified": r.certified if r.found else None,
                         "colliding": r.colliding if r.found else None,
                         "verify_reason": r.reason if r.found else None,
                         "verify_queries": r.verify_queries,
                         "waypoints": r.waypoints if r.found else None,
                         "length": r.length if r.found else None,
                         "note": "" if r.found else r.reason})
            summary.append(f"{mode} " + ("-" if not r.found else
                                         ("ok" if r.certified else
                                          ("COLLIDES" if r.colliding else "uncertified")))
                           + f" {r.time:.2f}s")
        if stream is not None:
            print(f"  {f.name}: " + ", ".join(summary), file=stream, flush=True)
    return rows


MBM_TABLE_HEADER = ("mode", "problems", "valid start+goal", "found", "certified",
                    "collide", "uncertified", "median time", "median queries")


def mbm_summary(rows: Sequence[dict[str, Any]]) -> list[list[Any]]:
    """Per mode: problems, valid ones, found, certified, colliding (a witness found), not
    certified without a witness, median planning time and distance queries of the planned runs."""
    out = []
    for mode in dict.fromkeys(str(r["mode"]) for r in rows):
        rs = [r for r in rows if r["mode"] == mode]
        planned = [r for r in rs if not _truthy(r.get("skipped"))]
        found = [r for r in planned if _truthy(r.get("found"))]
        cert = [r for r in found if _truthy(r.get("certified"))]
        coll = [r for r in found if _truthy(r.get("colliding"))]
        out.append([mode, len(rs), len(planned), len(found), len(cert), len(coll),
                    len(found) - len(cert) - len(coll),
                    _secs(_median(_num(r.get("time")) for r in planned)),
                    _cell(_median(_num(r.get("distance_queries")) for r in planned))])
    return out


def _mbm_log_planners(runs: Sequence[Run], planner: str, approx_of: dict[str, str],
                      baseline: Any) -> list[LogPlanner]:
    out = []
    for mode in dict.fromkeys(r.key for r in runs):
        common: list[tuple[str, Any]] = [("planner", planner), ("mode", mode),
                                         ("approx", approx_of.get(mode, mode))]
        if mode == BASELINE:
            common.append(("motion", baseline))
        out.append(LogPlanner(f"{planner}_{mode}", tuple(common), RUN_PROPERTIES,
                              tuple(_run_values(r) for r in runs if r.key == mode)))
    return out


def run_mbm(args: Any, stream: Any = None) -> list[dict[str, Any]]:
    """``cspace-ompl bench mbm``: sweep a folder, print the summary, write CSV / plot / OMPL log.

    Reads ``args.dir``, ``args.robot``, ``args.approx`` ("inner,exact"), ``args.limit``,
    ``args.time`` [s], ``args.seed``, ``args.out``, ``args.plot``, ``args.ompl_log`` and, when
    present, ``args.backend``, ``args.planner`` and ``args.baseline`` ("discrete" or rad).
    """
    stream = stream or sys.stdout
    approxes = parse_list(args.approx, str, what="approx", valid=APPROXES)
    planner = getattr(args, "planner", None) or "RRTConnect"
    baseline = getattr(args, "baseline", None) or BASELINE_MOTION
    if isinstance(baseline, str) and baseline != "discrete":
        baseline = float(baseline)
    limit = getattr(args, "limit", None)
    print(f"MotionBenchMaker: {args.dir} (robot {args.robot}, first {limit or 'all'}), modes "
          f"{approxes + [BASELINE]}, {planner}, {args.time:g} s, seed {args.seed}", file=stream)
    runs: list[Run] = []
    t0 = _time.perf_counter()
    start = _dt.datetime.now()
    rows = mbm_sweep(args.dir, args.robot, approxes, limit, float(args.time), int(args.seed),
                     planner=planner, baseline=baseline, backend=getattr(args, "backend", None),
                     runs=runs, stream=stream)
    total = _time.perf_counter() - t0
    meta = provenance(_bench_command("mbm", args), dir=str(args.dir), robot=args.robot,
                      planner=planner,
                      baseline_motion=("OMPL default: 1% of the space's maximum extent"
                                       if baseline == "discrete" else f"every {baseline} rad"),
                      wall_time=f"{total:.1f} s")
    write_csv(args.out, rows, MBM_COLUMNS, meta)
    print("", file=stream)
    print(text_table(MBM_TABLE_HEADER, mbm_summary(rows)), file=stream)
    print(f"\nresults -> {args.out} ({total:.1f} s)", file=stream)
    if getattr(args, "plot", None):
        plot_mbm(rows, args.plot, title=f"{Path(args.dir).name}: {planner}, {args.time:g} s")
        print(f"plot -> {args.plot}", file=stream)
    if getattr(args, "ompl_log", None):
        setup = (f"MotionBenchMaker set {Path(args.dir).name} ({args.dir}), robot {args.robot}, "
                 f"{len({r['request'] for r in rows})} problems; one run per problem and mode\n"
                 f"command: {meta['command']}")
        approx_of = {a: a for a in approxes}
        approx_of[BASELINE] = "exact"
        invalid = len({r["request"] for r in rows if _truthy(r.get("skipped"))})
        write_ompl_log(args.ompl_log, f"mbm_{Path(args.dir).name}",
                       _mbm_log_planners(runs, planner, approx_of, baseline),
                       time_limit=float(args.time), total_time=total, seed=int(args.seed),
                       setup=setup, start=start,
                       properties={"problem_set": Path(args.dir).name, "robot": args.robot,
                                   "problems": len({r["request"] for r in rows}),
                                   "invalid_problems": invalid})
        print(f"OMPL benchmark log -> {args.ompl_log}", file=stream)
    return rows
