"""The ``cspace-ompl bench`` commands as library calls: run a sweep, print its table, write files.

:func:`run_completeness` (``cspace-ompl bench completeness``) and :func:`run_mbm`
(``cspace-ompl bench mbm``) take the sweep's parameters as a frozen options object
(:class:`CompletenessOptions`, :class:`MbmOptions`) and the files to write as :class:`Outputs`:
always the result CSV, whose ``# key: value`` header records the equivalent command line, the
machine and the library versions (:func:`cspace_ompl.bench.provenance`); optionally a plot and an
OMPL benchmark log of every run.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
import sys
import time as _time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from ..bounds import BOUND_KINDS
from ..errors import ConfigError
from ..parallel import SERIAL, Parallel
from ..planning import PLANNERS
from ..problem import Problem
from ..problem_spec import ProblemSpec
from .columns import COMPLETENESS_COLUMNS, MBM_COLUMNS
from .completeness import (
    COMPLETENESS_TABLE_HEADER,
    completeness_log_planners,
    completeness_sweep,
    completeness_table_rows,
)
from .mbm import BASELINE, BASELINE_MOTION, MBM_TABLE_HEADER, mbm_log_planners, mbm_summary, mbm_sweep
from .ompl_log import write_ompl_log
from .plots import plot_completeness, plot_mbm
from .prediction import ClearancePrediction, clearance_prediction
from .provenance import command_line, provenance
from .runs import APPROXES, Run, as_problem, parse_list
from .tables import text_table, truthy, write_csv

__all__ = ["CompletenessOptions", "MbmOptions", "Outputs", "completeness_command", "mbm_command",
           "run_completeness", "run_mbm"]


@dataclass(frozen=True)
class Outputs:
    """The files of one benchmark command.

    Attributes:
        csv: The result CSV (always written).
        plot: A PNG of the results, or None.
        ompl_log: An OMPL benchmark log of every run, or None.
    """

    csv: str | os.PathLike
    plot: str | os.PathLike | None = None
    ompl_log: str | os.PathLike | None = None


def _write_results(outputs: Outputs, rows: Sequence[dict[str, Any]], columns: Sequence[str],
                   meta: dict[str, str], table: str, total: float, stream: TextIO) -> None:
    """Write the CSV (with its provenance ``meta``), print the summary ``table`` and where the
    results went after ``total`` seconds."""
    write_csv(outputs.csv, rows, columns, meta)
    print("", file=stream)
    print(table, file=stream)
    print(f"\nresults -> {outputs.csv} ({total:.1f} s)", file=stream)


def _join(items: Sequence[Any]) -> str:
    return ",".join(str(v) for v in items)


# ---------------------------------------------------------------------------------- completeness
@dataclass(frozen=True)
class CompletenessOptions:
    """The parameters of a completeness sweep (the options of ``cspace-ompl bench completeness``).

    Lists may be given as any sequence or as comma-separated text (``"8,16,32"``, as on the command
    line); they are checked and stored as tuples.

    Attributes:
        resolutions: Grid cells per joint N (each at least 1).
        bounds: Displacement bounds (:data:`cspace_ompl.bounds.BOUND_KINDS`).
        approxes: Approximations (:data:`cspace_ompl.bench.APPROXES`).
        planners: OMPL planners (:data:`cspace_ompl.planning.PLANNERS`).
        trials: Seeded runs per combination.
        time: Planning time limit per run [s].
        seed: Seed of the first trial (trial k: ``seed + k``).
        backend: Distance backend (None: the problem's).

    Raises:
        ConfigError: An empty list, an unknown entry or a resolution below 1.
    """

    resolutions: tuple[int, ...] = (8, 16, 32, 64, 128)
    bounds: tuple[str, ...] = ("link",)
    approxes: tuple[str, ...] = ("inner", "outer")
    planners: tuple[str, ...] = ("RRTConnect",)
    trials: int = 10
    time: float = 2.0
    seed: int = 0
    backend: str | None = None

    def __post_init__(self) -> None:
        resolutions = parse_list(self.resolutions, int, what="resolutions")
        if any(n < 1 for n in resolutions):
            raise ConfigError("<argument>", "resolutions", "every resolution must be positive")
        checked = {"resolutions": tuple(resolutions),
                   "bounds": tuple(parse_list(self.bounds, str, what="bounds", valid=BOUND_KINDS)),
                   "approxes": tuple(parse_list(self.approxes, str, what="approx",
                                                valid=APPROXES)),
                   "planners": tuple(parse_list(self.planners, str, what="planners",
                                                valid=PLANNERS)),
                   "trials": int(self.trials), "time": float(self.time),
                   "seed": int(self.seed)}
        _check_counts(checked["trials"], checked["time"], checked["seed"])
        for name, value in checked.items():
            object.__setattr__(self, name, value)


def _check_counts(trials: int | None, time: float, seed: int, limit: int | None = None) -> None:
    """Refuse, naming the option and its valid range, a trial count or request limit below 1,
    a time limit that is not a positive number of seconds, or a negative seed."""
    if trials is not None and trials < 1:
        raise ConfigError("<argument>", "trials", f"expected a whole number >= 1, got {trials}")
    if limit is not None and limit < 1:
        raise ConfigError("<argument>", "limit", f"expected a whole number >= 1, got {limit}")
    if not (math.isfinite(time) and time > 0):
        raise ConfigError("<argument>", "time", f"expected a number > 0 [s], got {time}")
    if seed < 0:
        raise ConfigError("<argument>", "seed", f"expected a whole number >= 0, got {seed}")


def completeness_command(problem: str | os.PathLike, options: CompletenessOptions,
                         outputs: Outputs, robot: str | None = None) -> str:
    """The ``cspace-ompl bench completeness`` command line of a run (recorded in its CSV)."""
    return command_line(
        ["cspace-ompl", "bench", "completeness", problem],
        [("--robot", robot), ("--backend", options.backend),
         ("--resolutions", _join(options.resolutions)), ("--bounds", _join(options.bounds)),
         ("--approx", _join(options.approxes)), ("--planners", _join(options.planners)),
         ("--trials", options.trials), ("--time", options.time), ("--seed", options.seed),
         ("--out", outputs.csv),
         ("--plot", outputs.plot), ("--ompl-log", outputs.ompl_log)])


def _completeness_announce(problem: Problem, options: CompletenessOptions,
                           pred: ClearancePrediction | None) -> str:
    text = (f"completeness sweep: {problem.name}, resolutions {list(options.resolutions)}, "
            f"bounds {list(options.bounds)}, {list(options.approxes)}, {list(options.planners)}, "
            f"{options.trials} trials x {options.time:g} s")
    if pred is not None:
        text += (f"\n  clearance {pred.clearance:g} rad ({pred.norm} norm): completeness predicted "
                 f"for step < {pred.step:.4g} rad, i.e. N > N* = {pred.resolution:.4g} "
                 f"(cells smaller than the clearance)")
    return text


def _write_completeness_log(path: str | os.PathLike, problem: Problem,
                            options: CompletenessOptions, rows: Sequence[dict[str, Any]],
                            runs: Sequence[Run], command: str, total: float,
                            start: _dt.datetime) -> None:
    """The OMPL benchmark log of a completeness sweep: one planner per combination."""
    setup = (f"cspace_ompl completeness sweep on {problem.name} ({problem.source})\n"
             f"robot {problem.robot.name}, {problem.robot.n} joints; start "
             f"{np.asarray(problem.start).tolist()}, goal {np.asarray(problem.goal).tolist()}"
             f"\ncommand: {command}")
    write_ompl_log(path, f"completeness_{problem.name}", completeness_log_planners(rows, runs),
                   time_limit=options.time, total_time=total, seed=options.seed, setup=setup,
                   start=start, properties={"problem": problem.name, "trials": options.trials})


def _timing_meta(parallel: Parallel | None) -> dict[str, str]:
    """CSV header entries saying where the runs ran and what that means for their times."""
    parallel = parallel or SERIAL
    if parallel.serial:
        return {"parallel": "serial", "timing": "one run at a time on this machine"}
    return {"parallel": parallel.describe(),
            "timing": "runs ran concurrently and shared their machines' cores: times include "
                      "that contention (compare times within one file, not across files)"}


def run_completeness(problem: Problem | str | os.PathLike, outputs: Outputs,
                     options: CompletenessOptions = CompletenessOptions(), *,
                     robot: str | None = None, stream: TextIO | None = None,
                     parallel: Parallel | None = None) -> list[dict[str, Any]]:
    """``cspace-ompl bench completeness``: sweep, print the table, write CSV / plot / OMPL log.

    Args:
        problem: A problem file (or a loaded :class:`cspace_ompl.problem.Problem`).
        outputs: The CSV to write, and optionally a plot and an OMPL benchmark log.
        options: The sweep's parameters.
        robot: Robot for a MotionBenchMaker request file (None: the default).
        stream: Where the progress and the table are printed (default stdout).
        parallel: Where the runs go (:class:`cspace_ompl.parallel.Parallel`; None: serially).

    Returns:
        The rows of :func:`cspace_ompl.bench.completeness_sweep`.
    """
    stream = stream or sys.stdout
    source = str(problem) if isinstance(problem, (str, os.PathLike)) else problem.source
    problem = as_problem(problem, robot)
    pred = clearance_prediction(problem)
    print(_completeness_announce(problem, options, pred), file=stream)
    runs: list[Run] = []
    t0, start = _time.perf_counter(), _dt.datetime.now()
    spec = None
    if parallel is not None and not parallel.serial:
        spec = ProblemSpec.from_file(source, robot=robot)
    rows = completeness_sweep(problem, options.resolutions, options.bounds, options.approxes,
                              options.planners, options.trials, options.time, options.seed,
                              backend=options.backend, runs=runs, stream=stream,
                              parallel=parallel, spec=spec)
    total = _time.perf_counter() - t0
    meta = provenance(completeness_command(source, options, outputs, robot),
                      problem=problem.source, problem_hash=problem.content_hash(),
                      clearance="" if pred is None else f"{pred.clearance:g} rad ({pred.norm})",
                      predicted_resolution="" if pred is None else f"{pred.resolution:.6g}",
                      seed0=options.seed, wall_time=f"{total:.1f} s", **_timing_meta(parallel))
    _write_results(outputs, rows, COMPLETENESS_COLUMNS, meta,
                   text_table(COMPLETENESS_TABLE_HEADER, completeness_table_rows(rows)), total,
                   stream)
    if outputs.plot:
        plot_completeness(rows, outputs.plot, prediction=pred,
                          title=f"{problem.name}: {options.trials} trials x {options.time:g} s "
                                "per point")
        print(f"plot -> {outputs.plot}", file=stream)
    if outputs.ompl_log:
        _write_completeness_log(outputs.ompl_log, problem, options, rows, runs, meta["command"],
                                total, start)
        print(f"OMPL benchmark log -> {outputs.ompl_log}", file=stream)
    return rows


# ------------------------------------------------------------------------------ MotionBenchMaker
def _baseline_motion(value: str | float | None) -> str | float:
    """``"discrete"`` (also for None or empty text) or a step [rad] (a number, or its text)."""
    if value is None or value == "" or value == "discrete":
        return BASELINE_MOTION
    try:
        step = float(value)
    except (TypeError, ValueError) as exc:
        raise ConfigError("<argument>", "baseline",
                          f"{value!r} is neither 'discrete' nor a step in rad") from exc
    if not (math.isfinite(step) and step > 0):
        raise ConfigError("<argument>", "baseline",
                          f"expected 'discrete' or a step > 0 [rad], got {value!r}")
    return step


@dataclass(frozen=True)
class MbmOptions:
    """The parameters of a MotionBenchMaker sweep (the options of ``cspace-ompl bench mbm``).

    Attributes:
        robot: Robot name or file for the requests.
        approxes: Modes besides the baseline (:data:`cspace_ompl.bench.APPROXES`); any sequence
            or comma-separated text, stored as a tuple.
        limit: Only the first ``limit`` requests (None: all).
        time: Planning time limit per run [s].
        seed: Random seed of every run.
        planner: OMPL planner of every mode.
        baseline: Motion check of the baseline: ``"discrete"`` (OMPL's default, 1% of the space's
            maximum extent) or a step [rad] (a number or its text).
        backend: Distance backend (None: the robot's).

    Raises:
        ConfigError: An empty or unknown approximation, or a baseline that is not a step.
    """

    robot: str = "panda_collision"
    approxes: tuple[str, ...] = ("inner", "exact")
    limit: int | None = None
    time: float = 5.0
    seed: int = 0
    planner: str = "RRTConnect"
    baseline: str | float = BASELINE_MOTION
    backend: str | None = None

    def __post_init__(self) -> None:
        checked = {"approxes": tuple(parse_list(self.approxes, str, what="approx",
                                                valid=APPROXES)),
                   "time": float(self.time), "seed": int(self.seed),
                   "planner": self.planner or "RRTConnect",
                   "baseline": _baseline_motion(self.baseline)}
        _check_counts(None, checked["time"], checked["seed"],
                      None if self.limit is None else int(self.limit))
        for name, value in checked.items():
            object.__setattr__(self, name, value)


def mbm_command(dir: str | os.PathLike, options: MbmOptions, outputs: Outputs) -> str:
    """The ``cspace-ompl bench mbm`` command line of a run (recorded in its CSV)."""
    return command_line(
        ["cspace-ompl", "bench", "mbm", dir],
        [("--robot", options.robot), ("--approx", _join(options.approxes)),
         ("--limit", options.limit), ("--time", options.time), ("--seed", options.seed),
         ("--planner", options.planner), ("--baseline", options.baseline),
         ("--out", outputs.csv), ("--plot", outputs.plot), ("--ompl-log", outputs.ompl_log)])


def _write_mbm_log(path: str | os.PathLike, dir: str | os.PathLike, options: MbmOptions,
                   rows: Sequence[dict[str, Any]], runs: Sequence[Run], command: str,
                   total: float, start: _dt.datetime) -> None:
    """The OMPL benchmark log of a MotionBenchMaker sweep: one planner per mode."""
    problems = len({r["request"] for r in rows})
    setup = (f"MotionBenchMaker set {Path(dir).name} ({dir}), robot {options.robot}, "
             f"{problems} problems; one run per problem and mode\ncommand: {command}")
    approx_of = {a: a for a in options.approxes}
    approx_of[BASELINE] = "exact"
    invalid = len({r["request"] for r in rows if truthy(r.get("skipped"))})
    write_ompl_log(path, f"mbm_{Path(dir).name}",
                   mbm_log_planners(runs, options.planner, approx_of, options.baseline),
                   time_limit=options.time, total_time=total, seed=options.seed, setup=setup,
                   start=start, properties={"problem_set": Path(dir).name, "robot": options.robot,
                                            "problems": problems, "invalid_problems": invalid})


def run_mbm(dir: str | os.PathLike, outputs: Outputs, options: MbmOptions = MbmOptions(), *,
            stream: TextIO | None = None,
            parallel: Parallel | None = None) -> list[dict[str, Any]]:
    """``cspace-ompl bench mbm``: sweep a folder, print the summary, write CSV / plot / OMPL log.

    Args:
        dir: Folder of MotionBenchMaker ``requestNNNN.yaml`` / ``sceneNNNN.yaml`` pairs.
        outputs: The CSV to write, and optionally a plot and an OMPL benchmark log.
        options: The sweep's parameters.
        stream: Where the progress and the table are printed (default stdout).
        parallel: Where the runs go (:class:`cspace_ompl.parallel.Parallel`; None: serially).

    Returns:
        The rows of :func:`cspace_ompl.bench.mbm_sweep`.
    """
    stream = stream or sys.stdout
    print(f"MotionBenchMaker: {dir} (robot {options.robot}, first {options.limit or 'all'}), "
          f"modes {[*options.approxes, BASELINE]}, {options.planner}, {options.time:g} s, "
          f"seed {options.seed}", file=stream)
    runs: list[Run] = []
    t0, start = _time.perf_counter(), _dt.datetime.now()
    rows = mbm_sweep(dir, options.robot, options.approxes, options.limit, options.time,
                     options.seed, planner=options.planner, baseline=options.baseline,
                     backend=options.backend, runs=runs, stream=stream, parallel=parallel)
    total = _time.perf_counter() - t0
    meta = provenance(mbm_command(dir, options, outputs), dir=str(dir), robot=options.robot,
                      planner=options.planner,
                      baseline_motion=("OMPL default: 1% of the space's maximum extent"
                                       if options.baseline == "discrete"
                                       else f"every {options.baseline} rad"),
                      wall_time=f"{total:.1f} s", **_timing_meta(parallel))
    _write_results(outputs, rows, MBM_COLUMNS, meta,
                   text_table(MBM_TABLE_HEADER, mbm_summary(rows)), total, stream)
    if outputs.plot:
        plot_mbm(rows, outputs.plot,
                 title=f"{Path(dir).name}: {options.planner}, {options.time:g} s")
        print(f"plot -> {outputs.plot}", file=stream)
    if outputs.ompl_log:
        _write_mbm_log(outputs.ompl_log, dir, options, rows, runs, meta["command"], total, start)
        print(f"OMPL benchmark log -> {outputs.ompl_log}", file=stream)
    return rows
