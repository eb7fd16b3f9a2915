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

import contextlib
import time as _time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, TextIO

from ..errors import ConfigError
from ..maps.build import build_map
from ..maps.cells import VolumeFractions, make_certifier
from ..maps.connectivity import grid_connects
from ..maps.grid import UniformGrid
from ..parallel import Parallel, completed, dask_client, submit
from ..problem import Problem
from ..problem_spec import ProblemSpec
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
    """One grid of the sweep (``exact`` rows have none), its build time [s], certified volume
    and connectivity."""

    cmap: Any
    bound: str
    resolution: int
    map_time: float
    free_connected: bool | None
    outer_connected: bool | None
    fractions: VolumeFractions


def _build_grid(problem: Problem, bound: str, resolution: int, backend: str | None) -> _Grid:
    """The uniform grid of one (bound, N), timed, with :func:`grid_connects` for inner / outer."""
    t0 = _time.perf_counter()
    cmap = build_map(problem.robot, problem.scene, method="grid", resolution=resolution,
                     bound=bound, backend=backend, progress=False)
    map_time = _time.perf_counter() - t0
    return _Grid(cmap, bound, resolution, map_time,
                 grid_connects(cmap, problem.start, problem.goal, "inner"),
                 grid_connects(cmap, problem.start, problem.goal, "outer"),
                 cmap.volume_fractions())


def _completeness_row(sweep: _Sweep, approx: str, planner: str, grid: _Grid | None,
                      rs: Sequence[Run]) -> dict[str, Any]:
    """The CSV row (:data:`cspace_ompl.bench.COMPLETENESS_COLUMNS`) of one combination's runs."""
    found = [r for r in rs if r.found]
    bad = [r for r in found if not r.certified]
    vf = grid.fractions if grid is not None else None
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


def _trials(sweep: _Sweep, key: str, approx: str, planner: str, cmap: Any) -> list[Run]:
    """Every trial of one (approx, planner, map)."""
    return [_trial(sweep.problem, cmap, key, approx, planner, s, sweep.time, sweep.backend)
            for s in sweep.seeds]


def _trial(problem: Problem, cmap: Any, key: str, approx: str, planner: str, seed: int,
           time: float, backend: str | None) -> Run:
    return plan_run(problem, key, seed, map=cmap, planner=planner, time=time, backend=backend,
                    **_PLAN_ARGS[approx])


#: One combination of a sweep: (approx, planner, (bound, N) of its grid, or None for exact).
_Combo = tuple[str, str, "tuple[str, int] | None"]


def _combinations(bounds: Sequence[str], resolutions: Sequence[int], approxes: Sequence[str],
                  planners: Sequence[str]) -> list[_Combo]:
    """The combinations in row order: per bound and N its map's approximations and planners,
    then ``exact`` per planner."""
    out: list[_Combo] = [(a, p, (b, int(n))) for b in bounds for n in resolutions
                         for a in approxes if a != "exact" for p in planners]
    if "exact" in approxes:
        out += [("exact", p, None) for p in planners]
    return out


def _key(combo: _Combo) -> str:
    approx, planner, g = combo
    return _combo_key(planner, approx, g[0] if g else None, g[1] if g else None)


def completeness_sweep(problem: Any, resolutions: Sequence[int], bounds: Sequence[str],
                       approxes: Sequence[str], planners: Sequence[str], trials: int,
                       time: float, seed0: int = 0, *, backend: str | None = None,
                       runs: list[Run] | None = None, maps: dict | None = None,
                       stream: TextIO | None = None, parallel: Parallel | None = None,
                       spec: ProblemSpec | None = None) -> list[dict[str, Any]]:
    """Success and invalid-path rates of grid planning against resolution.

    For every bound and resolution one uniform grid is built (``build_map(method="grid")``) and
    shared by all approximations, planners and trials; trial k of every combination uses seed
    ``seed0 + k`` (common random numbers across the combinations). Every returned path is verified
    by :func:`cspace_ompl.planning.verify` (``plan`` always does it; what it verified is what is
    counted). ``exact`` needs no map: it is run once per planner (its row has no resolution).

    With ``parallel`` (not serial) each grid is one Dask task and each (resolution, bound,
    approximation, planner, trial) another that depends on its grid (Dask reruns a grid lost with
    a worker); rows, runs and progress lines come back in the serial order, and their times were
    measured while other runs shared the workers' machines.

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
        parallel: Where the trials run (None: here, one after the other).
        spec: The problem's definition for the workers (default: read from ``problem``'s file).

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
    combos = _combinations(bounds, resolutions, approxes, planners)
    rows: list[dict[str, Any]] = []

    def record(combo: _Combo, grid: _Grid | None, rs: list[Run]) -> None:
        row = _completeness_row(sweep, combo[0], combo[1], grid, rs)
        rows.append(row)
        if runs is not None:
            runs.extend(rs)
        if stream is not None:
            print(_progress_line(_key(combo), row), file=stream, flush=True)

    if parallel is not None and not parallel.serial:
        grids = _parallel_sweep(sweep, spec or ProblemSpec.from_problem(problem), combos,
                                parallel, record)
    else:
        grids = {}
        for combo in combos:
            g = combo[2]
            if g is not None and g not in grids:
                grids[g] = _build_grid(problem, g[0], g[1], sweep.backend)
            grid = grids.get(g) if g is not None else None
            record(combo, grid, _trials(sweep, _key(combo), combo[0], combo[1],
                                        grid.cmap if grid else None))
    if maps is not None:
        maps.update({g: grid.cmap for g, grid in grids.items()})
    return rows


# ---------------------------------------------------------------------------------- on Dask
#: A worker's grids of a sweep by (spec digest, bound, N, backend).
_WORKER_GRIDS: dict[tuple[str, str, int, str], Any] = {}


def _grid_task(spec: ProblemSpec, hashes: tuple[str, str], bound: str, n: int,
               backend: str | None) -> dict[str, Any]:
    """A worker's task: one grid of the sweep, as arrays (:meth:`UniformGrid.to_arrays`) with
    its build time and connectivity."""
    problem = spec.load(*hashes)
    g = _build_grid(problem, bound, n, backend)
    return {"arrays": g.cmap.to_arrays(), "bound": bound, "resolution": n,
            "map_time": g.map_time, "free_connected": g.free_connected,
            "outer_connected": g.outer_connected, "fractions": g.fractions}


def _grid_from(result: dict[str, Any], problem: Problem, backend: str | None) -> Any:
    """A grid from a :func:`_grid_task` result, certified for the problem's robot and scene."""
    from ..distance import default_backend_name

    cert = make_certifier(problem.robot, problem.scene, result["bound"],
                          backend or default_backend_name(problem.robot))
    return UniformGrid.from_arrays(result["arrays"], cert)


def _trial_task(spec: ProblemSpec, hashes: tuple[str, str], grid: dict[str, Any] | None,
                key: str, approx: str, planner: str, seed: int, time: float,
                backend: str | None) -> Run:
    """A worker's task: one trial (its grid rebuilt from the arrays once per worker)."""
    quiet_ompl()
    problem = spec.load(*hashes)
    cmap = None
    if grid is not None:
        gkey = (spec.digest, grid["bound"], grid["resolution"], str(backend))
        if gkey not in _WORKER_GRIDS:
            _WORKER_GRIDS[gkey] = _grid_from(grid, problem, backend)
        cmap = _WORKER_GRIDS[gkey]
    return _trial(problem, cmap, key, approx, planner, seed, time, backend)


def _parallel_sweep(sweep: _Sweep, spec: ProblemSpec, combos: Sequence[_Combo],
                    parallel: Parallel, record) -> dict[tuple[str, int], _Grid]:
    """Grids and trials as Dask tasks; ``record`` is called per combination in order."""
    seeds = sweep.seeds
    hashes = (sweep.problem.robot.content_hash(), sweep.problem.scene.content_hash())
    with dask_client(parallel) as client:
        grid_futures = {g: submit(client, _grid_task, spec, hashes, g[0], g[1], sweep.backend)
                        for g in dict.fromkeys(c[2] for c in combos if c[2] is not None)}
        trials = [submit(client, _trial_task, spec, hashes, grid_futures.get(c[2]), _key(c), c[0],
                         c[1], s, sweep.time, sweep.backend)
                  for c in combos for s in seeds]
        futures = list(grid_futures.values()) + trials
        n_grids = len(grid_futures)
        results: list[Any] = [None] * len(futures)
        grids: dict[tuple[str, int], _Grid] = {}
        emitted = 0
        with contextlib.closing(completed(client, futures)) as finished:
            for i, result in finished:
                results[i] = result
                while emitted < len(combos):
                    c = combos[emitted]
                    mine = results[n_grids + emitted * len(seeds):
                                   n_grids + (emitted + 1) * len(seeds)]
                    gi = list(grid_futures).index(c[2]) if c[2] is not None else None
                    if any(r is None for r in mine) or (gi is not None and results[gi] is None):
                        break
                    if c[2] is not None and c[2] not in grids:
                        r = results[gi]
                        grids[c[2]] = _Grid(_grid_from(r, sweep.problem, sweep.backend), r["bound"],
                                            r["resolution"], r["map_time"], r["free_connected"],
                                            r["outer_connected"], r["fractions"])
                    record(c, grids.get(c[2]) if c[2] is not None else None, list(mine))
                    emitted += 1
    return grids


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
