"""Certified planning against the plain OMPL baseline, as a user would time them (issue 9).

In one process, interleaved problem by problem and seed by seed:

* ``baseline``: what an OMPL Python user writes without cspace_ompl: RRTConnect in a
  ``RealVectorStateSpace`` of the arm joints, a Python ``isValid`` calling Pinocchio + coal
  ``computeCollisions`` with stop-at-first (the robot's own collision geometry, every
  robot-obstacle pair and the self pairs the SRDF leaves; the collision model built inside the
  call, as a script builds it per problem), OMPL's
  default discrete motion checking (1% of the space's extent): :func:`baseline_plan`;
* ``baseline_fine``: the same at a 10x finer motion resolution (0.1%);
* ``certified``: :func:`cspace_ompl.planning.plan` in its default (certified) mode.

Before the timed runs every mode plans the first problem once, untimed (:func:`warm_up`): a
process's first certified call compiles cspace_ompl's numba kernels or loads them from numba's
cache (tens of seconds once per install, about a second per process after), which a user pays
once, not per plan; :func:`warm_up` returns what that took so the benchmark can print it.

Timed: the total wall time of each call (setup, planning, and for ``certified`` the
certification and repairs of the path): what a user waits for. Every returned path of every mode
is checked densely (every 1e-3 rad of max-abs joint motion) with exact collision queries
(:func:`dense_dirty`), and ``certified`` paths again by :func:`cspace_ompl.planning.verify`.
:func:`speed_table` summarises per set and overall: found, median total time, dirty paths, and
the paired median ratio against each baseline.

Problem sets: the MotionBenchMaker Panda sets (:func:`mbm_problems`), or, for a robot the
benchmark has no requests for (the UR5, a mesh robot), problems made from the same scenes with
random collision-free ends (:func:`random_end_problems`).
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..distance import ExactDistance
from ..problem import Problem, load_mbm_problem

#: Max-abs joint motion [rad] between densely checked states.
DENSE_STEP = 1e-3

MODES = ("baseline", "baseline_fine", "certified")


@dataclass(frozen=True)
class SpeedRun:
    """One timed run.

    Attributes:
        set: Problem set (folder) name.
        problem: Problem name.
        seed: Random seed.
        mode: ``baseline``, ``baseline_fine`` or ``certified``.
        found: A path was returned.
        seconds: Total wall time of the call [s].
        dirty: The dense exact check found a colliding state on the path.
        certified: ``certified`` mode: the path passed ``verify`` (None for the baselines).
        repairs: ``certified`` mode: detours its path needed.
        note: The planner's message, if any.
    """

    set: str
    problem: str
    seed: int
    mode: str
    found: bool
    seconds: float
    dirty: bool
    certified: bool | None
    repairs: int = 0
    note: str = ""


def baseline_plan(problem: Problem, *, time_limit: float, seed: int,
                  fraction: float = 0.01, planner: str = "RRTConnect"
                  ) -> tuple[bool, np.ndarray | None]:
    """The plain user's ``planner`` (an OMPL geometric planner's name, RRTConnect by default)
    with a collision-only Python ``isValid`` and OMPL's own discrete motion validator at
    ``fraction`` of the space's extent (module docstring); it stops at its first exact solution,
    as :func:`cspace_ompl.planning.plan` does."""
    import pinocchio as pin
    from ompl import base as ob, geometric as og, util as ou

    from ..distance.shapes import coal_shape, obstacle_placement

    robot = problem.robot
    # The collision model as a user's script builds it: the robot's own collision geometry (its
    # meshes as loaded), the scene's obstacles on the universe joint, every robot-obstacle pair
    # and the self pairs the SRDF leaves.
    gm = pin.GeometryModel(robot.geom_model)
    gm.removeAllCollisionPairs()
    first = len(gm.geometryObjects)
    for i, o in enumerate(problem.scene.obstacles):
        gm.addGeometryObject(pin.GeometryObject(f"obstacle{i}", 0, obstacle_placement(o),
                                                coal_shape(o)))
    for g in range(first):
        for i in range(len(problem.scene.obstacles)):
            gm.addCollisionPair(pin.CollisionPair(g, first + i))
    for a, b in robot.self_pairs:
        gm.addCollisionPair(pin.CollisionPair(a, b))
    model, data = robot.model, robot.model.createData()
    gd = pin.GeometryData(gm)
    q_full = robot.q_fixed.copy()
    idx = [j.idx_q for j in robot.planning_joints]
    n = robot.n
    collide = pin.computeCollisions

    def is_valid(state) -> bool:
        for k in range(n):
            q_full[idx[k]] = state[k]
        return not collide(model, data, gm, gd, q_full, True)

    ou.RNG.setSeed(seed + 1)
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for k, j in enumerate(robot.planning_joints):
        bounds.setLow(k, float(j.lower))
        bounds.setHigh(k, float(j.upper))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(is_valid)
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(fraction)
    start, goal = space.allocState(), space.allocState()
    start[0:n] = [float(v) for v in problem.start]
    goal[0:n] = [float(v) for v in problem.goal]
    ss.setStartAndGoalStates(start, goal)
    ss.setPlanner(getattr(og, planner)(si))
    ss.setup()
    ss.solve(ob.plannerOrTerminationCondition(
        ob.timedPlannerTerminationCondition(time_limit),
        ob.exactSolnPlannerTerminationCondition(ss.getProblemDefinition())))
    if not ss.haveExactSolutionPath():
        return False, None
    return True, np.array([s[0:n] for s in ss.getSolutionPath().getStates()], dtype=np.float64)


def dense_dirty(exact: ExactDistance, path: np.ndarray, step: float = DENSE_STEP) -> bool:
    """True when some state every ``step`` rad along the path collides (exact check)."""
    robot = exact.robot
    for a, b in zip(path[:-1], path[1:]):
        d = robot.difference(a, b)
        k = max(1, int(math.ceil(float(np.abs(d).max()) / step)))
        t = np.arange(k + 1, dtype=np.float64)[:, None] / k
        if exact.in_collision_batch(a + t * d).any():
            return True
    return False


def _valid_ends(problem: Problem) -> bool:
    exact = ExactDistance(problem.robot, problem.scene, "coal")
    return not (exact.in_collision(np.asarray(problem.start))
                or exact.in_collision(np.asarray(problem.goal)))


def mbm_problems(folder: str | Path, robot: Any, limit: int) -> list[Problem]:
    """The first ``limit`` problems of a MotionBenchMaker set whose start and goal are valid for
    ``robot`` (a loaded :class:`~cspace_ompl.robot.Robot`)."""
    out = []
    for req in sorted(Path(folder).glob("request*.yaml")):
        p = load_mbm_problem(req, robot=robot)
        if _valid_ends(p):
            out.append(p)
            if len(out) >= limit:
                break
    return out


def random_end_problems(folder: str | Path, robot: Any, limit: int, seed: int = 0,
                        min_gap: float = 1.5) -> list[Problem]:
    """Problems for ``robot`` in the scenes of a MotionBenchMaker set, with random ends.

    For each scene (in file order, the first ``limit`` that yield one): uniform random
    configurations within the joint limits (seeded with ``seed`` and the scene's number) until
    two are collision-free, at least ``min_gap`` rad apart (max-abs), and the straight motion
    between them collides (exact checks every 0.02 rad), so that planning has work to do.
    """
    from ..attached import fit_robot
    from ..scene import load_scene

    out = []
    for scene_file in sorted(Path(folder).glob("scene*.yaml")):
        scene = load_scene(scene_file)
        fitted = fit_robot(robot, scene)
        exact = ExactDistance(fitted, scene, "coal")
        number = int("".join(ch for ch in scene_file.stem if ch.isdigit()) or 0)
        rng = np.random.default_rng([seed, number])
        lo, hi = fitted.lower, fitted.upper
        free = []
        for _ in range(400):
            q = lo + rng.random(fitted.n) * (hi - lo)
            if not exact.in_collision(q):
                free.append(q)
            if len(free) >= 2:
                a, b = free[0], free[-1]
                d = fitted.difference(a, b)
                k = max(2, int(math.ceil(float(np.abs(d).max()) / 0.02)))
                t = np.linspace(0.0, 1.0, k + 1)[:, None]
                if float(np.abs(d).max()) >= min_gap and exact.in_collision_batch(a + t * d).any():
                    out.append(Problem(f"{robot.name}_{scene_file.stem}", fitted, scene,
                                       a.copy(), b.copy(), str(scene_file), "coal"))
                    break
                free.pop()
        if len(out) >= limit:
            break
    return out


def warm_up(problem: Problem, modes: Sequence[str] = MODES,
            planner: str = "RRTConnect") -> dict[str, float]:
    """Plan ``problem`` once in every mode, untimed by the sweep; returns the seconds each took
    (the certified one includes compiling or loading the numba kernels)."""
    from ompl import util as ou

    from ..planning import plan

    ou.setLogLevel(ou.LOG_NONE)

    out = {}
    for mode in modes:
        t0 = time.perf_counter()
        if mode == "certified":
            plan(problem, time=1.0, seed=0, planner=planner)
        else:
            baseline_plan(problem, time_limit=1.0, seed=0,
                          fraction=0.01 if mode == "baseline" else 0.001, planner=planner)
        out[mode] = time.perf_counter() - t0
    return out


def speed_sweep(problem_sets: Iterable[tuple[str, Sequence[Problem]]], *, modes=MODES,
                seeds: int = 2, time_limit: float = 10.0, log: Any = None,
                planner: str = "RRTConnect") -> list[SpeedRun]:
    """Every problem of every set, every seed, every mode, interleaved (module docstring); every
    mode plans with ``planner``."""
    from ompl import util as ou

    from ..planning import plan, verify

    ou.setLogLevel(ou.LOG_NONE)
    rows: list[SpeedRun] = []
    for set_name, problems in problem_sets:
        for p in problems:
            exact = ExactDistance(p.robot, p.scene, "coal")
            for seed in range(seeds):
                for mode in modes:
                    t0 = time.perf_counter()
                    certified, repairs, note = None, 0, ""
                    if mode in ("baseline", "baseline_fine"):
                        found, path = baseline_plan(p, time_limit=time_limit, seed=seed,
                                                    fraction=0.01 if mode == "baseline" else 0.001,
                                                    planner=planner)
                    elif mode == "certified":
                        res = plan(p, time=time_limit, seed=seed, planner=planner)
                        found, path, repairs, note = res.found, res.path, res.repairs, res.message
                    else:
                        raise ValueError(f"unknown mode {mode!r}; valid: {', '.join(MODES)}")
                    seconds = time.perf_counter() - t0
                    dirty = bool(found and dense_dirty(exact, path))
                    if mode == "certified" and found:
                        certified = verify(p, path, distance=exact).certified
                    rows.append(SpeedRun(set_name, p.name, seed, mode, bool(found), seconds, dirty,
                                         certified, repairs, note))
                    if log is not None:
                        r = rows[-1]
                        print(f"{r.set:24s} {r.problem:14s} seed {seed} {mode:14s} "
                              f"{'found' if r.found else 'FAIL ':5s} {1e3 * r.seconds:9.1f} ms"
                              f"{'  DIRTY' if r.dirty else ''}"
                              f"{'  NOT CERTIFIED' if r.certified is False else ''}"
                              f"{f'  {r.repairs} repairs' if r.repairs else ''}", file=log,
                              flush=True)
    return rows


def speed_table(rows: Sequence[SpeedRun], modes: Sequence[str]) -> tuple[list[str], list[list]]:
    """(header, rows) per set and overall: runs, and per mode found / median time [ms] / dirty,
    then the paired median ratio certified / baseline over the runs both solved."""
    head = ["set", "runs"]
    for m in modes:
        head += [f"{m} found", f"{m} median [ms]", f"{m} dirty"]
    bases = [m for m in modes if m.startswith("baseline")]
    head += [f"certified / {b} (paired median)" for b in bases]
    body = []
    for set_name in sorted({r.set for r in rows}) + ["all"]:
        sel = [r for r in rows if set_name in ("all", r.set)]
        by = {(r.set, r.problem, r.seed, r.mode): r for r in sel}
        keys = sorted({(r.set, r.problem, r.seed) for r in sel})
        line: list = [set_name, len(keys)]
        for m in modes:
            runs = [by[k + (m,)] for k in keys if k + (m,) in by]
            line += [sum(r.found for r in runs),
                     1e3 * statistics.median([r.seconds for r in runs]) if runs else math.nan,
                     sum(r.dirty for r in runs)]
        for b in bases:
            ratios = [by[k + ("certified",)].seconds / by[k + (b,)].seconds for k in keys
                      if k + ("certified",) in by and k + (b,) in by
                      and by[k + ("certified",)].found and by[k + (b,)].found]
            line.append(statistics.median(ratios) if ratios else math.nan)
        body.append(line)
    return head, body


__all__ = ["DENSE_STEP", "MODES", "SpeedRun", "baseline_plan", "dense_dirty", "mbm_problems",
           "random_end_problems", "speed_sweep", "speed_table"]
