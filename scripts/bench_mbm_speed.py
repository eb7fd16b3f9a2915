"""Certified planning against the plain OMPL baseline on MotionBenchMaker problems (issue 9).

In one process, interleaved problem by problem and seed by seed:

* ``baseline``: what an OMPL Python user writes today without cspace_ompl: RRTConnect in a
  ``RealVectorStateSpace`` of the arm joints, a Python ``isValid`` calling Pinocchio + coal
  ``computeCollisions`` with stop-at-first (robot-obstacle pairs and the self pairs the SRDF
  leaves), OMPL's default discrete motion checking (1% of the space's extent);
* ``baseline_fine``: the same at a 10x finer motion resolution (0.1%);
* ``certified``: ``cspace_ompl.planning.plan(problem)`` in its default (certified) mode.

Timed: the total wall time of each call (setup, planning, and for ``certified`` the
verification): what a user waits for. Every returned path of every mode is checked densely
(every 1e-3 rad of max-abs joint motion) with exact collision queries; ``certified`` paths are
also checked by ``verify``. Prints per set and overall: found, median total time, paired median
ratio against each baseline, dirty paths.

    python scripts/bench_mbm_speed.py --mbm-root ../shared/mbm/panda --limit 20 --seeds 2
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from cspace_ompl.distance import ExactDistance
from cspace_ompl.planning import plan, verify
from cspace_ompl.problem import load_mbm_problem
from cspace_ompl.robot import load_robot

DENSE_STEP = 1e-3  # [rad] max-abs joint motion between densely checked states


@dataclass(frozen=True)
class Row:
    """One run: set, problem, seed, mode, found, total wall time [s], dirty (dense check)."""

    set: str
    problem: str
    seed: int
    mode: str
    found: bool
    seconds: float
    dirty: bool
    certified: bool | None
    note: str = ""


# ------------------------------------------------------------------------------ the baseline
def baseline_plan(problem, *, time_limit: float, seed: int,
                  fraction: float = 0.01) -> tuple[bool, np.ndarray | None]:
    """The plain user's RRTConnect with a collision-only Python ``isValid`` and OMPL's own
    discrete motion validator at ``fraction`` of the space's extent. The collision model (robot
    geometry, the scene's obstacles, the robot-obstacle pairs and the self pairs the SRDF
    leaves) is built inside the call, as a user's script builds it for each problem."""
    import pinocchio as pin
    from ompl import base as ob, geometric as og, util as ou

    robot = problem.robot
    backend = ExactDistance(robot, problem.scene, "coal").backend  # the model and its pairs
    model, data = robot.model, robot.model.createData()
    gm, gd = backend.geom_model, pin.GeometryData(backend.geom_model)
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
    ss.setPlanner(og.RRTConnect(si))
    ss.solve(time_limit)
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


# ------------------------------------------------------------------------------ the sweep
def valid_requests(folder: Path, robot, limit: int) -> list:
    """The first ``limit`` problems of a set whose start and goal are valid for ``robot``."""
    out = []
    for req in sorted(folder.glob("request*.yaml")):
        p = load_mbm_problem(req, robot=robot)
        exact = ExactDistance(p.robot, p.scene, "coal")
        if exact.in_collision(np.asarray(p.start)) or exact.in_collision(np.asarray(p.goal)):
            continue
        out.append(p)
        if len(out) >= limit:
            break
    return out


def run(args) -> list[Row]:
    import os

    from ompl import util as ou

    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    ou.setLogLevel(ou.LOG_NONE)
    robot = load_robot(args.robot)
    rows: list[Row] = []
    sets = sorted(d for d in Path(args.mbm_root).iterdir() if d.is_dir())
    if args.sets:
        sets = [d for d in sets if d.name in args.sets.split(",")]
    for folder in sets:
        problems = valid_requests(folder, robot, args.limit)
        for p in problems:
            exact = ExactDistance(p.robot, p.scene, "coal")
            for seed in range(args.seeds):
                for mode in args.modes.split(","):
                    rows.append(one_run(folder.name, p, exact, mode, seed, args.time))
                    r = rows[-1]
                    print(f"{r.set:24s} {r.problem:12s} seed {seed} {mode:14s} "
                          f"{'found' if r.found else 'FAIL ':5s} {1e3 * r.seconds:9.1f} ms"
                          f"{'  DIRTY' if r.dirty else ''}{'' if r.certified in (None, True) else '  NOT CERTIFIED'}"
                          f" {r.note}", file=sys.stderr, flush=True)
    return rows


def one_run(set_name: str, p, exact: ExactDistance, mode: str, seed: int, limit: float) -> Row:
    t0 = time.perf_counter()
    certified = None
    note = ""
    if mode == "baseline":
        found, path = baseline_plan(p, time_limit=limit, seed=seed)
    elif mode == "baseline_fine":
        found, path = baseline_plan(p, time_limit=limit, seed=seed, fraction=0.001)
    elif mode == "certified":
        res = plan(p, time=limit, seed=seed)
        found, path = res.found, res.path
        certified = res.verification.certified if found else None
        note = res.message
    else:
        raise SystemExit(f"unknown mode {mode!r}")
    seconds = time.perf_counter() - t0
    dirty = bool(found and dense_dirty(exact, path))
    if mode == "certified" and found:
        certified = certified and verify(p, path, distance=exact).certified
    return Row(set_name, p.name, seed, mode, bool(found), seconds, dirty, certified, note)


# ------------------------------------------------------------------------------ tables
def summary(rows: list[Row], modes: list[str]) -> list[list]:
    table = []
    for set_name in sorted({r.set for r in rows}) + ["all"]:
        sel = [r for r in rows if set_name in ("all", r.set)]
        by = {(r.set, r.problem, r.seed, r.mode): r for r in sel}
        keys = sorted({(r.set, r.problem, r.seed) for r in sel})
        line = [set_name, len(keys)]
        for mode in modes:
            runs = [by[k + (mode,)] for k in keys if k + (mode,) in by]
            line += [sum(r.found for r in runs),
                     1e3 * statistics.median([r.seconds for r in runs]) if runs else math.nan,
                     sum(r.dirty for r in runs)]
        for base in [m for m in modes if m.startswith("baseline")]:
            ratios = [by[k + ("certified",)].seconds / by[k + (base,)].seconds for k in keys
                      if k + ("certified",) in by and k + (base,) in by
                      and by[k + ("certified",)].found and by[k + (base,)].found]
            line.append(statistics.median(ratios) if ratios else math.nan)
        table.append(line)
    return table


def print_table(rows: list[Row], modes: list[str]) -> None:
    head = ["set", "problems x seeds"]
    for m in modes:
        head += [f"{m} found", f"{m} median [ms]", f"{m} dirty"]
    head += [f"paired ratio vs {m}" for m in modes if m.startswith("baseline")]
    body = summary(rows, modes)
    print("| " + " | ".join(head) + " |")
    print("|" + " --- |" * len(head))
    for line in body:
        print("| " + " | ".join(f"{v:.3g}" if isinstance(v, float) else str(v) for v in line) + " |")
    cert = [r for r in rows if r.mode == "certified" and r.found]
    print(f"\ncertified paths: {len(cert)}, verify-certified {sum(bool(r.certified) for r in cert)}, "
          f"dirty {sum(r.dirty for r in cert)}")
    meds = {m: statistics.median([r.seconds for r in rows if r.mode == m]) for m in modes}
    for m in modes:
        if m != "certified" and "certified" in meds:
            print(f"median total time certified / {m}: {meds['certified'] / meds[m]:.2f}x")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mbm-root", default=str(Path(__file__).resolve().parents[2] / "shared/mbm/panda"),
                    help="folder of MotionBenchMaker sets (default ../shared/mbm/panda)")
    ap.add_argument("--sets", default="", help="comma-separated set names (default: all)")
    ap.add_argument("--robot", default="panda_collision")
    ap.add_argument("--limit", type=int, default=20, help="problems with valid ends per set")
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--time", type=float, default=10.0, help="planning time limit [s]")
    ap.add_argument("--modes", default="baseline,baseline_fine,certified")
    ap.add_argument("--json", metavar="OUT", help="write every run as JSON")
    args = ap.parse_args(argv)
    rows = run(args)
    print_table(rows, args.modes.split(","))
    if args.json:
        Path(args.json).write_text(json.dumps([asdict(r) for r in rows], indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
