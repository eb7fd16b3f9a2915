"""One benchmark run: plan once, verify the path, record the outcome as a :class:`Run`.

Both benchmark families (completeness, MotionBenchMaker) plan through
:func:`cspace_ompl.planning.plan`, which verifies every returned path with the certified check;
:func:`plan_run` turns one call into a :class:`Run` (a row of the OMPL log, see
:data:`RUN_PROPERTIES`) and never raises for the run's outcome. The argument checks shared by the
families (:data:`APPROXES`, :func:`parse_list`) live here too.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
import time as _time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError, PlanningError
from ..planning import plan
from ..problem import Problem, load_problem
from .ompl_log import STATUS_EXACT, STATUS_INVALID_GOAL, STATUS_INVALID_START, STATUS_TIMEOUT

log = logging.getLogger(__name__)

__all__ = ["APPROXES", "RUN_PROPERTIES", "Run", "as_problem", "check_approxes", "empty_run",
           "parse_list", "plan_run", "quiet_ompl", "run_values"]

#: Benchmark approximations: ``inner`` (FREE states, certified motions), ``inner_walk`` (FREE
#: states, motions inside FREE cells), ``outer`` and ``exact`` (exact states, certified motions).
APPROXES = ("inner", "inner_walk", "outer", "exact")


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


def check_approxes(approxes: Sequence[str]) -> None:
    """Raises ConfigError unless every entry is one of :data:`APPROXES`."""
    for a in approxes:
        if a not in APPROXES:
            raise ConfigError("<argument>", "approx", f"unknown approximation {a!r}; valid: "
                              f"{', '.join(APPROXES)}")


def quiet_ompl() -> None:
    """OMPL's own console messages off (``Error: RRTConnect: start tree could not be
    initialized`` for every inner run whose start is in no FREE cell, and the like): the benchmark
    records each run's outcome and message instead."""
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)


def as_problem(problem: Problem | str | os.PathLike, robot: str | None = None) -> Problem:
    """A problem, read from its file when given a path (``robot`` for MotionBenchMaker requests)."""
    if isinstance(problem, (str, os.PathLike)):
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
        status: OMPL status enum value (:data:`cspace_ompl.bench.OMPL_STATUS`).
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


def run_values(r: Run) -> tuple[Any, ...]:
    """The values of :data:`RUN_PROPERTIES` for one run (path properties None when not found)."""
    return (r.problem, r.seed, r.time, r.found, r.status, r.certified if r.found else None,
            r.colliding if r.found else None, r.length if r.found else None,
            max(0, r.waypoints - 1) if r.found else None, r.validity_checks, r.motion_checks,
            r.distance_queries, r.verify_queries)


def empty_run(key: str, seed: int, status: int, reason: str, problem_index: int = 0,
                *, time: float = 0.0, found: bool = False) -> Run:
    """A run that recorded no checks, queries or path (not planned, or its outcome was lost)."""
    return Run(key, int(seed), found, time, status, False, False, 0, 0, 0, 0, math.nan, 0,
               reason, problem_index)


def _run_from_plan(key: str, seed: int, res: Any, problem_index: int = 0) -> Run:
    v = res.verification
    return Run(key, int(seed), bool(res.found), float(res.planning_time),
               STATUS_EXACT if res.found else STATUS_TIMEOUT, bool(res.found and v.certified),
               bool(res.found and v.collision_at is not None), int(res.validity_checks),
               int(res.motion_checks), int(res.distance_queries), int(v.queries),
               float(res.length) if res.found else math.nan,
               int(len(res.path)) if res.found and res.path is not None else 0,
               str(v.reason if res.found else (res.message or "no path")), problem_index)


def _endpoint_status(run: Run, problem: Problem, cmap: Any, approx: str) -> Run:
    """OMPL stops at once when the start or goal is invalid for the checker ("start tree could
    not be initialized"); record that as OMPL's status does."""
    inside = cmap.is_free_inner if approx == "inner" else cmap.is_free_outer
    for q, status, what in ((problem.start, STATUS_INVALID_START, "start"),
                            (problem.goal, STATUS_INVALID_GOAL, "goal")):
        if not inside(np.asarray(q, dtype=np.float64)):
            return dataclasses.replace(run, status=status,
                                       reason=f"{what} not in the {approx} approximation")
    return run


def plan_run(problem: Problem, key: str, seed: int, problem_index: int = 0, **kwargs: Any) -> Run:
    """One :func:`cspace_ompl.planning.plan` call as a :class:`Run`, never raising for its outcome.

    ``plan`` raises ``AssertionError`` when an inner / exact path with certified motions fails
    the verification (a soundness bug). A benchmark must show that, not die of it: the run is
    recorded as found and NOT certified, and the error is logged. A ``PlanningError`` (the
    planner could not be set up) is recorded as a run that found nothing, with its message.

    Args:
        problem: The problem.
        key: The combination the run belongs to.
        seed: Random seed.
        problem_index: MotionBenchMaker problem number (0 otherwise).
        **kwargs: Arguments of :func:`cspace_ompl.planning.plan` (``map``, ``approx``, ...).
    """
    t0 = _time.perf_counter()
    try:
        res = plan(problem, seed=seed, **kwargs)
    except AssertionError as exc:
        log.error("%s seed %d: %s", key, seed, exc)
        return empty_run(key, seed, STATUS_EXACT, f"soundness bug: {exc}", problem_index,
                           time=_time.perf_counter() - t0, found=True)
    except PlanningError as exc:
        return empty_run(key, seed, 0, str(exc), problem_index)
    run = _run_from_plan(key, seed, res, problem_index)
    cmap, approx = kwargs.get("map"), kwargs.get("approx", "inner")
    if not run.found and cmap is not None and approx in ("inner", "outer"):
        return _endpoint_status(run, problem, cmap, approx)
    return run
