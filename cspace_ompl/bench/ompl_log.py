"""OMPL benchmark logs: the text format ``ompl_benchmark_statistics.py`` reads into Planner Arena.

Why not ``ompl.tools.Benchmark``: the 2.0.1 bindings expose it, and it writes this very format, but
it drives its own ``solve()`` loop on one ``SimpleSetup`` and records only OMPL's own per-run
properties: a property set from Python on the ``RunProperties`` of its post-run event does not reach
the log (checked on 2.0.1). Our runs include building or loading a certified map and the certified
verification of each returned path, and the quantity under test (``certified``) must be in the log.
So the log is written here in the same format, and the tests parse it with OMPL's own reader
(``ompl.tools.readBenchmarkLog``, what ``ompl_benchmark_statistics.py`` calls).
"""

from __future__ import annotations

import datetime as _dt
import math
import os
import platform
import socket
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..io_util import atomic_write_text
from ..versions import own_version, package_version
from .provenance import machine_info

__all__ = ["LogPlanner", "OMPL_STATUS", "STATUS_EXACT", "STATUS_INVALID_GOAL",
           "STATUS_INVALID_START", "STATUS_TIMEOUT", "ompl_log_text", "ompl_log_to_database",
           "write_ompl_log"]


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


def _property_type(v: Any) -> str:
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return "INTEGER"
    return "REAL" if isinstance(v, (float, np.floating)) else "VARCHAR(512)"


def _planner_lines(p: LogPlanner) -> list[str]:
    if "\n" in p.name:
        raise ValueError(f"planner name {p.name!r} has a newline")
    out = [p.name, f"{len(p.common)} common properties"]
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
    return out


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
    start = start or _dt.datetime.now()
    runs_per = max((len(p.runs) for p in planners), default=0)
    props = {"cspace_ompl_version": own_version(), **(properties or {})}
    out = [f"OMPL version {package_version('ompl') or 'unknown'}",
           f"Experiment {experiment}",
           f"{len(props)} experiment properties"]
    out.extend(f"{'_'.join(str(k).split())} {_property_type(v)} = {_log_value(v)}"
               for k, v in props.items())
    mi = machine_info()
    out += [f"Running on {host or socket.gethostname()}",
            f"Starting at {start.strftime('%Y-%m-%d %H:%M:%S')}",
            "<<<|", setup.rstrip("\n"), "|>>>",
            "<<<|",
            f"{mi['cpu']} ({mi['nproc']} cores), {mi['os']}, Python {platform.python_version()}",
            "|>>>",
            f"{int(seed)} is the random seed",
            f"{time_limit:.9g} seconds per run",
            f"{memory_limit:.9g} MB per run",
            f"{runs_per} runs per planner",
            f"{total_time:.9g} seconds spent to collect the data",
            "1 enum type",
            "status|" + "|".join(OMPL_STATUS),
            f"{len(planners)} planners"]
    for p in planners:
        out.extend(_planner_lines(p))
    return "\n".join(out) + "\n"


def write_ompl_log(path: str | os.PathLike, experiment: str, planners: Sequence[LogPlanner],
                   **kwargs: Any) -> None:
    """Write :func:`ompl_log_text` atomically to ``path``."""
    atomic_write_text(Path(path), ompl_log_text(experiment, planners, **kwargs))


def ompl_log_to_database(log_path: str | os.PathLike, db_path: str | os.PathLike) -> None:
    """Parse an OMPL benchmark log into an SQLite database with OMPL's own reader.

    The same as ``ompl_benchmark_statistics.py LOG -d DB`` (which also computes the views).
    """
    from ompl.tools import computeViews, readBenchmarkLog

    readBenchmarkLog(str(db_path), [str(log_path)], False)
    computeViews(str(db_path), False)
