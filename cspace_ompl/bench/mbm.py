"""MotionBenchMaker problem sets: each request of a folder planned in each mode, each path verified.

:func:`mbm_sweep` reads every ``requestNNNN.yaml`` of a MotionBenchMaker folder, re-validates its
start and goal exactly (:func:`validate_endpoints`), and plans it in each requested mode plus the
plain OMPL baseline (:data:`BASELINE`: exact ``isValid``, discrete motion checks); every returned
path is verified by the certified check. A row (:data:`MBM_COLUMNS`) is one (problem, mode);
:func:`mbm_summary` is the table per mode. :func:`cspace_ompl.bench.run_mbm` (``cspace-ompl bench
mbm``) prints and writes what a sweep returns.
"""

from __future__ import annotations

import os
import time as _time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from ..distance import ExactDistance
from ..errors import ConfigError, ConfigurationError, CSpaceError
from ..parallel import Parallel, dask_client, run_tasks
from ..problem import Problem, load_mbm_problem
from ..problem_spec import ProblemSpec
from ..robot import Robot, load_robot
from .ompl_log import STATUS_INVALID_GOAL, STATUS_INVALID_START, LogPlanner
from .runs import RUN_PROPERTIES, Run, check_approxes, empty_run, plan_run, quiet_ompl, run_values
from .tables import cell, finite_median, seconds, to_float, truthy

__all__ = ["BASELINE", "BASELINE_MOTION", "MBM_TABLE_HEADER", "mbm_log_planners", "mbm_summary",
           "mbm_sweep", "validate_endpoints"]

#: The mode every MotionBenchMaker run adds: what an OMPL user writes without cspace_ompl.
BASELINE = "baseline"

#: Motion check of the baseline: OMPL's default discrete check, states every 1% of the space's
#: maximum extent (about 0.14 rad of joint motion on the Panda); a number means every that many rad.
BASELINE_MOTION: str | float = "discrete"


def _request_files(folder: str | os.PathLike, limit: int | None) -> list[Path]:
    d = Path(folder)
    if not d.is_dir():
        raise ConfigError(str(d), "", "not a folder of MotionBenchMaker requestNNNN.yaml files")
    files = sorted(p for p in d.iterdir() if p.is_file() and p.name.startswith("request")
                   and p.suffix in (".yaml", ".yml"))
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



# ---------------------------------------------------------------------------------- sweep
@dataclass(frozen=True)
class _Request:
    """One request file and what every mode of it shares: the first columns of its rows."""

    path: Path
    set_name: str
    planner: str
    seed: int
    time: float

    @property
    def number(self) -> int:
        return _problem_number(self.path)

    def row(self, mode: str, **columns: Any) -> dict[str, Any]:
        """A row of this request in ``mode`` (:data:`cspace_ompl.bench.MBM_COLUMNS`)."""
        return {"set": self.set_name, "problem": self.number, "request": self.path.name,
                "planner": self.planner, "seed": self.seed, "time_limit": self.time,
                "mode": mode, **columns}


@dataclass(frozen=True)
class _Skip:
    """Why a request is not planned: its valid endpoints, the rows' note, the runs' reason."""

    start_valid: bool
    goal_valid: bool
    note: str
    reason: str


#: A mode: its name and the :func:`cspace_ompl.planning.plan` arguments it adds.
_Mode = tuple[str, dict[str, Any]]

_Outcome = tuple[list[dict[str, Any]], list[Run], str]


def _modes(approxes: Sequence[str], baseline: str | float | None) -> list[_Mode]:
    modes: list[_Mode] = [(a, {"approx": a}) for a in approxes]
    if baseline is not None:
        modes.append((BASELINE, {"approx": "exact", "motion": baseline}))
    return modes


def _read_request(path: Path, robot: str | Robot, backend: str | None) -> Problem | _Skip:
    """The request's problem, or why it is not planned: it cannot be read for this robot, or its
    start or goal is invalid (:func:`validate_endpoints`)."""
    try:
        problem = load_mbm_problem(path, robot=robot)
    except CSpaceError as exc:
        # A start or goal outside this model's joint limits (or an unreadable request): it is
        # counted as invalid for every mode, never dropped.
        field = str(getattr(exc, "field", ""))
        sv = not field.startswith("start")
        gv = not field.startswith("goal")
        if sv and gv:
            sv = gv = False
        return _Skip(sv, gv, f"not loaded: {exc}", str(exc))
    sv, gv, note = validate_endpoints(problem, backend)
    return problem if sv and gv else _Skip(sv, gv, note, note)


def _skipped(request: _Request, modes: Sequence[_Mode], skip: _Skip) -> _Outcome:
    """One row and one run per mode for a request that is not planned."""
    status = STATUS_INVALID_START if not skip.start_valid else STATUS_INVALID_GOAL
    rows = [request.row(mode, start_valid=skip.start_valid, goal_valid=skip.goal_valid,
                        skipped=True, found=False, note=skip.note) for mode, _ in modes]
    runs = [empty_run(mode, request.seed, status, skip.reason, request.number)
            for mode, _ in modes]
    return rows, runs, f"skipped ({skip.reason})"


def _outcome(r: Run) -> str:
    if not r.found:
        return "-"
    return "ok" if r.certified else ("COLLIDES" if r.colliding else "uncertified")


def _planned_row(request: _Request, mode: str, r: Run, wall: float) -> dict[str, Any]:
    return request.row(mode, start_valid=True, goal_valid=True, skipped=False, found=r.found,
                       time=r.time, wall_time=wall, validity_checks=r.validity_checks,
                       motion_checks=r.motion_checks, distance_queries=r.distance_queries,
                       certified=r.certified if r.found else None,
                       colliding=r.colliding if r.found else None,
                       verify_reason=r.reason if r.found else None,
                       verify_queries=r.verify_queries,
                       waypoints=r.waypoints if r.found else None,
                       length=r.length if r.found else None,
                       note="" if r.found else r.reason)


def _plan_modes(problem: Problem, request: _Request, modes: Sequence[_Mode],
                backend: str | None) -> _Outcome:
    """Plan the request once per mode (timed: ``wall_time``); one row and one run per mode."""
    rows, runs, summary = [], [], []
    for mode, kw in modes:
        t0 = _time.perf_counter()
        r = plan_run(problem, mode, request.seed, request.number, planner=request.planner,
                     time=request.time, backend=backend, **kw)
        rows.append(_planned_row(request, mode, r, _time.perf_counter() - t0))
        runs.append(r)
        summary.append(f"{mode} {_outcome(r)} {r.time:.2f}s")
    return rows, runs, ", ".join(summary)


def mbm_sweep(dir: str | os.PathLike, robot: str = "panda_collision",
              approxes: Sequence[str] = ("inner", "exact"), limit: int | None = None,
              time: float = 5.0, seed: int = 0, *, planner: str = "RRTConnect",
              baseline: str | float | None = BASELINE_MOTION, backend: str | None = None,
              runs: list[Run] | None = None, stream: TextIO | None = None,
              parallel: Parallel | None = None) -> list[dict[str, Any]]:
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

    With ``parallel`` (:class:`cspace_ompl.parallel.Parallel`, not serial) every (problem, mode)
    is one Dask task (:func:`_mode_task`): the rows, runs and progress lines come back in the
    serial order; their times were measured while other runs shared the workers' machines.

    Args:
        dir: Folder of ``requestNNNN.yaml`` / ``sceneNNNN.yaml`` pairs.
        robot: Robot name or file for the requests (loaded once).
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
        parallel: Where the runs go (None: here, one after the other).

    Returns:
        One dict per (problem, mode) with the keys of :data:`cspace_ompl.bench.MBM_COLUMNS`.
    """
    check_approxes(approxes)
    quiet_ompl()
    files = _request_files(dir, limit)
    modes = _modes(approxes, baseline)
    requests = [_Request(path, Path(dir).name, planner, seed, time) for path in files]
    if parallel is not None and not parallel.serial:
        outcomes = _parallel_outcomes(requests, modes, robot, backend, parallel, stream)
    else:
        outcomes = _serial_outcomes(requests, modes, load_robot(robot), backend, stream)
    rows: list[dict[str, Any]] = []
    for new_rows, new_runs, _line in outcomes:
        rows.extend(new_rows)
        if runs is not None:
            runs.extend(new_runs)
    return rows


def _print_line(stream: TextIO | None, request: _Request, line: str) -> None:
    if stream is not None:
        print(f"  {request.path.name}: {line}", file=stream, flush=True)


def _serial_outcomes(requests: Sequence[_Request], modes: Sequence[_Mode], robot: Robot,
                     backend: str | None, stream: TextIO | None) -> list[_Outcome]:
    out = []
    for request in requests:
        read = _read_request(request.path, robot, backend)
        if isinstance(read, _Skip):
            outcome = _skipped(request, modes, read)
        else:
            outcome = _plan_modes(read, request, modes, backend)
        _print_line(stream, request, outcome[2])
        out.append(outcome)
    return out


#: A worker's robots by name, and its read requests by (spec digest, robot, backend).
_ROBOTS: dict[str, Robot] = {}
_READ: dict[tuple[str, str, str | None], Problem | _Skip] = {}


def _mode_task(spec: ProblemSpec, request: _Request, mode: _Mode, robot: str,
               backend: str | None) -> _Outcome:
    """A worker's task: one request in one mode (the request read once per worker)."""
    quiet_ompl()
    key = (spec.digest, robot, backend)
    if key not in _READ:
        if robot not in _ROBOTS:
            _ROBOTS[robot] = load_robot(robot)
        path = spec.materialize().joinpath(*Path(spec.entry).parts)
        _READ[key] = _read_request(path, _ROBOTS[robot], backend)
    read = _READ[key]
    if isinstance(read, _Skip):
        return _skipped(request, [mode], read)
    return _plan_modes(read, request, [mode], backend)


def _parallel_outcomes(requests: Sequence[_Request], modes: Sequence[_Mode], robot: str,
                       backend: str | None, parallel: Parallel,
                       stream: TextIO | None) -> list[_Outcome]:
    """Every (request, mode) as a task; outcomes merged per request in mode order, progress
    lines printed in request order as soon as a request and those before it are done."""
    specs = [ProblemSpec.from_file(r.path) for r in requests]
    calls = [(spec, request, mode, robot, backend)
             for spec, request in zip(specs, requests) for mode in modes]
    parts: list[_Outcome | None] = [None] * len(calls)
    merged: list[_Outcome] = []
    m = len(modes)

    def collect(i: int, outcome: _Outcome) -> None:
        parts[i] = outcome
        while len(merged) < len(requests):
            k = len(merged)
            mine = parts[k * m:(k + 1) * m]
            if any(p is None for p in mine):
                return
            merged.append(_merge(mine))
            _print_line(stream, requests[k], merged[-1][2])

    with dask_client(parallel) as client:
        run_tasks(client, _mode_task, calls, collect)
    return merged


def _merge(parts: Sequence[_Outcome]) -> _Outcome:
    """One request's outcome from its modes' outcomes (a skipped request's line once)."""
    rows = [r for p in parts for r in p[0]]
    runs = [r for p in parts for r in p[1]]
    lines = list(dict.fromkeys(p[2] for p in parts))
    skipped = all(p[2].startswith("skipped") for p in parts)
    return rows, runs, lines[0] if skipped else ", ".join(p[2] for p in parts)


# ---------------------------------------------------------------------------------- summary
MBM_TABLE_HEADER = ("mode", "problems", "valid start+goal", "found", "certified",
                    "collide", "uncertified", "median time", "median queries")


def mbm_summary(rows: Sequence[dict[str, Any]]) -> list[list[Any]]:
    """Per mode: problems, valid ones, found, certified, colliding (a witness found), not
    certified without a witness, median planning time and distance queries of the planned runs."""
    out = []
    for mode in dict.fromkeys(str(r["mode"]) for r in rows):
        rs = [r for r in rows if r["mode"] == mode]
        planned = [r for r in rs if not truthy(r.get("skipped"))]
        found = [r for r in planned if truthy(r.get("found"))]
        cert = [r for r in found if truthy(r.get("certified"))]
        coll = [r for r in found if truthy(r.get("colliding"))]
        out.append([mode, len(rs), len(planned), len(found), len(cert), len(coll),
                    len(found) - len(cert) - len(coll),
                    seconds(finite_median(to_float(r.get("time")) for r in planned)),
                    cell(finite_median(to_float(r.get("distance_queries")) for r in planned))])
    return out


def mbm_log_planners(runs: Sequence[Run], planner: str, approx_of: dict[str, str],
                     baseline: Any) -> list[LogPlanner]:
    """One OMPL-log planner per mode, in the order the runs came."""
    out = []
    for mode in dict.fromkeys(r.key for r in runs):
        common: list[tuple[str, Any]] = [("planner", planner), ("mode", mode),
                                         ("approx", approx_of.get(mode, mode))]
        if mode == BASELINE:
            common.append(("motion", baseline))
        out.append(LogPlanner(f"{planner}_{mode}", tuple(common), RUN_PROPERTIES,
                              tuple(run_values(r) for r in runs if r.key == mode)))
    return out
