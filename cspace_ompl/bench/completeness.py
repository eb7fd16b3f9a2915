"""Completeness against resolution: success and invalid-path rates of grid planning on one problem.

:func:`completeness_sweep` runs, for every grid resolution, displacement bound, approximation
(``inner``: FREE states and certified motions; ``inner_walk``: FREE states and motions inside FREE
cells, the pure inner approximation; ``outer``; ``exact``) and planner, ``trials`` seeded planning
runs. A row (:data:`cspace_ompl.bench.COMPLETENESS_COLUMNS`) records the success rate, how many
returned paths FAIL the certified verification (:func:`cspace_ompl.planning.verify`), the median
planning time, the certified free / occupied / unknown volume fractions of the map, whether its
cells connect start and goal (:func:`grid_connects`) and the distance queries spent (map build +
planning).
:func:`cspace_ompl.bench.clearance_prediction` gives the resolution beyond which the problem's
known clearance predicts completeness; :func:`cspace_ompl.bench.run_completeness` (``cspace-ompl
bench completeness``) prints and writes what a sweep returns.
"""

from __future__ import annotations

import time as _time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, TextIO

import numpy as np

from ..errors import ConfigError
from ..maps.build import build_map
from ..maps.connectivity import grid_connects
from ..problem import Problem
from .ompl_log import LogPlanner
from .prediction import ClearancePrediction, clearance_prediction, grid_step
from .runs import RUN_PROPERTIES, Run, as_problem, check_approxes, plan_run, quiet_ompl, run_values
from .tables import cell, finite_median, percent, seconds, to_float, truthy, yes_no

__all__ = ["COMPLETENESS_TABLE_HEADER", "completeness_log_planners", "completeness_sweep",
           "completeness_table_rows"]

# ---------------------------------------------------------------------------------- sweep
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


@dataclass(frozen=True)
class _Sweep:
    """What every combination of one sweep shares: the problem, the seeds and the time limit."""

    problem: Problem
    seeds: tuple[int, ...]
    time: float
    backend: str | None
    prediction: ClearancePrediction | None


@dataclass(frozen=True)
class _Grid:
    """One grid of the sweep (``exact`` rows have none), its build time [s] and connectivity."""

    cmap: Any
    bound: str
    resolution: int
    map_time: float
    free_connected: bool | None
    outer_connected: bool | None


def _build_grid(problem: Problem, bound: str, resolution: int, backend: str | None) -> _Grid:
    """The uniform grid of one (bound, N), timed, with :func:`grid_connects` for inner / outer."""
    t0 = _time.perf_counter()
    cmap = build_map(problem.robot, problem.scene, method="grid", resolution=resolution,
                     bound=bound, backend=backend, progress=False)
    map_time = _time.perf_counter() - t0
    return _Grid(cmap, bound, resolution, map_time,
                 grid_connects(cmap, problem.start, problem.goal, "inner"),
                 grid_connects(cmap, problem.start, problem.goal, "outer"))


def _completeness_row(sweep: _Sweep, approx: str, planner: str, grid: _Grid | None,
                      rs: Sequence[Run]) -> dict[str, Any]:
    """The CSV row (:data:`cspace_ompl.bench.COMPLETENESS_COLUMNS`) of one combination's runs."""
    found = [r for r in rs if r.found]
    bad = [r for r in found if not r.certified]
    vf = grid.cmap.volume_fractions() if grid is not None else None
    map_q = int(vf.queries) if vf is not None else 0
    plan_q = [r.distance_queries for r in rs]
    pred, n = sweep.prediction, (grid.resolution if grid is not None else None)
    return {
        "problem": sweep.problem.name, "planner": planner, "approx": approx,
        "bound": grid.bound if grid is not None else "", "resolution": n,
        "step": grid_step(sweep.problem.robot, n) if n else None,
        "predicted_resolution": pred.resolution if pred else None,
        "below_predicted_step": (pred.predicts(n) if (pred and n) else None),
        "free_connected": grid.free_connected if grid is not None else None,
        "outer_connected": grid.outer_connected if grid is not None else None,
        "trials": len(rs), "seeds": " ".join(str(s) for s in sweep.seeds),
        "found": len(found), "success_rate": len(found) / len(rs),
        "not_certified": len(bad),
        "invalid_rate": (len(bad) / len(found)) if found else None,
        "colliding": sum(1 for r in found if r.colliding),
        "median_time": finite_median(r.time for r in rs),
        "median_time_found": finite_median(r.time for r in found),
        "free_fraction": vf.free if vf else None,
        "occupied_fraction": vf.occupied if vf else None,
        "unknown_fraction": vf.unknown if vf else None,
        "map_queries": map_q, "map_time": grid.map_time if grid is not None else None,
        "plan_queries_median": finite_median(plan_q), "plan_queries_total": int(sum(plan_q)),
        "total_queries": map_q + int(sum(plan_q)), "time_limit": sweep.time,
    }


def _progress_line(key: str, row: dict[str, Any]) -> str:
    inv = "-" if row["invalid_rate"] is None else f"{row['invalid_rate']:.0%}"
    return (f"  {key:<32} found {row['found']:>3}/{row['trials']}  not certified "
            f"{row['not_certified']:>3} ({inv})  median {row['median_time']:.3f} s")


def _combination(sweep: _Sweep, key: str, approx: str, planner: str,
                 grid: _Grid | None) -> tuple[dict[str, Any], list[Run]]:
    """Every trial of one (approx, planner, map): its row and its runs."""
    cmap = grid.cmap if grid is not None else None
    rs = [plan_run(sweep.problem, key, s, map=cmap, planner=planner, time=sweep.time,
                   backend=sweep.backend, **_PLAN_ARGS[approx]) for s in sweep.seeds]
    return _completeness_row(sweep, approx, planner, grid, rs), rs


def completeness_sweep(problem: Any, resolutions: Sequence[int], bounds: Sequence[str],
                       approxes: Sequence[str], planners: Sequence[str], trials: int,
                       time: float, seed0: int = 0, *, backend: str | None = None,
                       runs: list[Run] | None = None, maps: dict | None = None,
                       stream: TextIO | None = None) -> list[dict[str, Any]]:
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
        approxes: Approximations (:data:`cspace_ompl.bench.APPROXES`).
        planners: OMPL planner names.
        trials: Runs per combination.
        time: Planning time limit per run [s].
        seed0: Seed of the first trial.
        backend: Distance backend (default: the problem's).
        runs: When given, every :class:`Run` is appended to it (for the OMPL log).
        maps: When given, filled with ``{(bound, N): map}``.
        stream: When given, one progress line per combination is written to it.

    Returns:
        One dict per combination with the keys of :data:`cspace_ompl.bench.COMPLETENESS_COLUMNS`.
    """
    problem = as_problem(problem)
    approxes = list(approxes)
    check_approxes(approxes)
    if trials < 1:
        raise ConfigError("<argument>", "trials", f"must be at least 1, got {trials}")
    quiet_ompl()
    sweep = _Sweep(problem, tuple(seed0 + k for k in range(trials)), time,
                   backend or problem.backend, clearance_prediction(problem))
    rows: list[dict[str, Any]] = []

    def record(approx: str, planner: str, grid: _Grid | None) -> None:
        key = _combo_key(planner, approx, grid.bound if grid else None,
                         grid.resolution if grid else None)
        row, rs = _combination(sweep, key, approx, planner, grid)
        rows.append(row)
        if runs is not None:
            runs.extend(rs)
        if stream is not None:
            print(_progress_line(key, row), file=stream, flush=True)

    for bound in bounds:
        for n in resolutions:
            grid = _build_grid(problem, bound, int(n), sweep.backend)
            if maps is not None:
                maps[(bound, int(n))] = grid.cmap
            for approx in approxes:
                if approx == "exact":
                    continue
                for planner in planners:
                    record(approx, planner, grid)
    if "exact" in approxes:
        for planner in planners:
            record("exact", planner, None)
    return rows


def completeness_log_planners(rows: Sequence[dict[str, Any]],
                               runs: Sequence[Run]) -> list[LogPlanner]:
    """One OMPL-log planner per row: the map's settings as common properties, its runs."""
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
                              tuple(run_values(r) for r in by_key.get(key, []))))
    return out


# ---------------------------------------------------------------------------------- table
COMPLETENESS_TABLE_HEADER = ("approx", "bound", "N", "step [rad]", "N > N*", "FREE/outer connect",
                             "found", "not certified", "median time", "free", "unknown", "queries")


def _given(v: Any) -> bool:
    return v not in (None, "")


def completeness_table_rows(rows: Sequence[dict[str, Any]]) -> list[list[Any]]:
    """The summary table body of :func:`completeness_sweep` rows (also read back from CSV)."""
    one_planner = len({x["planner"] for x in rows}) == 1
    body = []
    for r in rows:
        res, below = r.get("resolution"), r.get("below_predicted_step")
        body.append([
            r["approx"] + ("" if one_planner else f" ({r['planner']})"),
            r.get("bound") or "-", res if _given(res) else "-",
            cell(to_float(r.get("step"))) if _given(r.get("step")) else "-",
            "-" if not _given(below) else ("yes" if truthy(below) else "no"),
            yes_no(r.get("free_connected")) + "/" + yes_no(r.get("outer_connected"))
            if _given(r.get("free_connected")) else "-",
            f"{r['found']}/{r['trials']}",
            f"{r['not_certified']} ({percent(r.get('invalid_rate'))})",
            seconds(r.get("median_time")),
            percent(r.get("free_fraction")) if _given(r.get("free_fraction")) else "-",
            percent(r.get("unknown_fraction")) if _given(r.get("unknown_fraction")) else "-",
            r.get("total_queries"),
        ])
    return body
