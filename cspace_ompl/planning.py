"""Planning with OMPL in the inner, outer or exact approximation, and exact path verification.

:func:`plan` wires a problem into OMPL (state space, checker, motion validator, planner), runs it,
and ALWAYS verifies the returned path with :func:`verify`, the certified continuous check of every
straight segment (:func:`cspace_ompl.segment.certify_segment`). What is returned is exactly what
was verified.

Approximations:

* ``inner`` (default): states must lie in FREE cells of a certified map and motions are certified
  segments. Every returned path is provably collision-free; if its verification ever failed, that
  would be a soundness bug and :func:`plan` raises ``AssertionError`` instead of returning it.
* ``outer``: states must not lie in OCCUPIED cells, motions must not cross OCCUPIED cells (map
  walk). Complete at the map's resolution (a path exists in the outer approximation whenever one
  exists in the free space), but a returned path may collide: its verification says so.
* ``exact``: the exact backend decides states (distance > 0) and motions are certified segments.

Maps: for a 2-D problem without a given map a uniform grid (64 cells per joint by default) is
built, or loaded from the cache at :func:`cspace_ompl.maps.build.default_map_path`. For n >= 3
joints the lazy structure refines only where the planner asks (:data:`LAZY_DEFAULT`, chosen by
measurement in scripts/bench_ompl.py).

Path files: :func:`save_path` / :func:`load_path`, format in docs/path_format.md.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .bounds import DisplacementBound
from .distance import ExactDistance
from .errors import ConfigError, CSpaceError, PlanningError
from .segment import DistanceCache, certify_segment

log = logging.getLogger(__name__)

#: Planners accepted by :func:`plan` (all bound in OMPL 2.0.1's ``ompl.geometric``).
PLANNERS = ("RRTConnect", "RRT", "PRM", "PRMstar", "RRTstar", "InformedRRTstar", "SORRTstar",
            "BITstar", "FMT", "BFMT", "AORRTC")

#: Planners refused: they call the three-argument ``checkMotion(s1, s2, lastValid)``, which the
#: 2.0.1 bindings forward to the two-argument Python method without filling ``lastValid``.
UNSAFE_PLANNERS = ("KPIECE1", "BKPIECE1", "LBKPIECE1")

#: Planners that hang in OMPL 2.0.1 on a compound space with SO2 components (measured: AORRTC
#: never returns from solve() on the 2R torus, whatever the time limit); refused for robots with
#: continuous joints.
NO_SO2_PLANNERS = ("AORRTC",)

#: Default uniform-grid resolution (cells per joint) for 2-D problems.
DEFAULT_GRID_RESOLUTION = 64

#: Default lazy structure for n >= 3 joints, chosen by measurement (scripts/bench_ompl.py, section
#: ``inner``; Panda, inner mode, certified motions, panda_table_shelf + 3 bookshelf_small problems,
#: 2 seeds each, 5 s limit): the lazy sample covering found 8/8 (median 215 ms, 724 queries), the
#: lazy cell tree 2/8 (median 1.4 s). The covering spends one query at the state itself and
#: certifies it whenever its distance exceeds the backend tolerance, with a ball that later
#: states reuse; the tree spends a query per level down a branch and leaves every state within
#: about r_min of an obstacle UNKNOWN, which here includes the goals (RRTConnect: "unable to
#: sample any valid states for goal tree").
LAZY_DEFAULT = "samples"

MOTIONS = ("certified", "walk", "discrete")


# ====================================================================== results
@dataclass(frozen=True)
class VerifyResult:
    """Outcome of the certified verification of a path.

    Attributes:
        certified: True when every segment is proven collision-free.
        first_bad_segment: Index i of the first segment (waypoint i -> i + 1) not certified, or
            None.
        collision_at: A configuration (n,) on that segment found in collision, or None (not
            certifiable without a collision found, or certified).
        queries: Distance queries spent.
        reason: ``"certified"``, or why the first bad segment failed.
    """

    certified: bool
    first_bad_segment: int | None
    collision_at: np.ndarray | None
    queries: int
    reason: str


@dataclass(frozen=True)
class PlanResult:
    """Outcome of :func:`plan`.

    Attributes:
        found: True when the planner found an exact solution.
        path: Waypoints (k, n) [rad or m] (None when not found). Straight segments between them,
            the short way round on continuous joints; exactly the path that was verified.
        length: Path length [rad or m]: sum of the Euclidean norms of the segments' joint offsets.
        planning_time: Wall time [s] of the OMPL solve (map building excluded).
        validity_checks: State validity checks made by the planner.
        motion_checks: Motion checks made by the planner (and simplifier).
        distance_queries: Exact distance queries spent while planning (checker, motion validator,
            lazy map refinement; the verification's own queries are in ``verification``).
        verification: The certified verification of ``path``.
        approx: ``"inner"``, ``"outer"`` or ``"exact"``.
        planner: OMPL planner name.
        seed: The seed given (OMPL's RNG gets ``seed + 1``: it ignores 0).
        map_hash: Content hash of the map used (None in exact mode).
        message: What happened, in a sentence (empty when nothing needs saying).
        map: The map object used (not compared, not printed).
    """

    found: bool
    path: np.ndarray | None
    length: float
    planning_time: float
    validity_checks: int
    motion_checks: int
    distance_queries: int
    verification: VerifyResult
    approx: str
    planner: str
    seed: int
    map_hash: str | None
    message: str
    map: Any = field(default=None, compare=False, repr=False)


# ====================================================================== verification
def verify(problem: Any, path: Any, *, backend: str | None = None, min_length: float = 1e-4,
           distance: ExactDistance | None = None) -> VerifyResult:
    """Certify every straight segment of a path against the problem's scene.

    Args:
        problem: A :class:`cspace_ompl.problem.Problem` (its robot and scene are used).
        path: Waypoints (k, n) [rad or m]; one waypoint is checked as a point.
        backend: Distance backend (default: the problem's, else the robot's default).
        min_length: Shortest sub-segment still bisected [rad or m, max-abs joint norm].
        distance: An existing exact distance object to reuse (its backend wins).

    Returns:
        The :class:`VerifyResult` (queries counted on this call only).
    """
    robot = problem.robot
    W = np.asarray(path, dtype=np.float64)
    if W.ndim != 2 or W.shape[0] == 0 or W.shape[1] != robot.n:
        raise PlanningError(f"a path is a (k, {robot.n}) array of waypoints, got shape {W.shape}")
    if not np.all(np.isfinite(W)):
        raise PlanningError("the path contains NaN or infinite values")
    if distance is None:
        distance = ExactDistance(robot, problem.scene, backend or getattr(problem, "backend", None))
    bound = DisplacementBound.build(robot, distance.pairs, "link")
    cache = DistanceCache(8)
    queries = 0
    if W.shape[0] == 1:
        W = np.vstack([W, W])
    for i in range(W.shape[0] - 1):
        res = certify_segment(distance, bound, W[i], W[i + 1], min_length=min_length, cache=cache)
        queries += res.queries
        if not res.certified:
            return VerifyResult(False, i, res.collision_at, queries, res.reason)
    return VerifyResult(True, None, None, queries, "certified")


# ====================================================================== maps
def _problem_hash(problem: Any) -> str:
    fn = getattr(problem, "content_hash", None)
    if callable(fn):
        return str(fn())
    h = hashlib.sha256()
    h.update(problem.robot.content_hash().encode())
    h.update(problem.scene.content_hash().encode())
    for q in (problem.start, problem.goal):
        h.update(np.asarray(q, dtype=np.float64).tobytes())
    return h.hexdigest()[:16]


def map_hash(cmap: Any) -> str | None:
    """Content hash of a map (its own ``content_hash()`` when it has one)."""
    if cmap is None:
        return None
    fn = getattr(cmap, "content_hash", None)
    if callable(fn):
        return str(fn())
    h = hashlib.sha256(type(cmap).__name__.encode())
    h.update(cmap.robot.content_hash().encode())
    labels = getattr(cmap, "labels_flat", None)
    if labels is not None:
        h.update(np.asarray(getattr(cmap, "resolution", [])).tobytes())
        h.update(np.asarray(labels).tobytes())
    else:
        h.update(repr(id(cmap)).encode())  # a lazy map changes while used: no stable content
    return h.hexdigest()[:16]


def default_map(problem: Any, approx: str, *, method: str | None = None,
                resolution: int | None = None, r_min: float | None = None,
                backend: str | None = None, progress: bool = False,
                distance: ExactDistance | None = None, bound: DisplacementBound | None = None) -> Any:
    """The map :func:`plan` uses when none is given (None in exact mode).

    2-D (or ``method="grid"``): a uniform grid of ``resolution`` cells per joint (default 64),
    loaded from the cache at :func:`cspace_ompl.maps.build.default_map_path` when it is there,
    else built and saved there. n >= 3: a lazy structure that refines only where the planner asks:
    ``method`` (``"tree"`` or ``"samples"``), default :data:`LAZY_DEFAULT` for inner and the lazy
    cell tree for outer (which needs OCCUPIED cells). ``r_min`` is the structure's own threshold
    (the tree's weighted radius [m]); None keeps the structure's default.
    """
    if approx == "exact":
        return None
    robot = problem.robot
    if method == "covering":
        method = "samples"
    if method is None:
        method = "grid" if robot.n <= 2 else (LAZY_DEFAULT if approx == "inner" else "tree")
    if method == "grid":
        return _cached_grid(problem, resolution or DEFAULT_GRID_RESOLUTION, backend, progress)
    if distance is None:
        distance = ExactDistance(robot, problem.scene, backend)
    if bound is None:
        bound = DisplacementBound.build(robot, distance.pairs, "link")
    from .maps.cells import Certifier

    certifier = Certifier(distance, bound)
    kwargs = {} if r_min is None else {"r_min": float(r_min)}
    if method == "tree":
        from .maps.tree import CellTree

        return CellTree.lazy(certifier, **kwargs)
    if method == "samples":
        if approx == "outer":
            raise PlanningError("a lazy sample covering certifies free balls only (its occupied "
                                "balls are off in lazy use); use method 'tree' for approx 'outer'")
        from .maps.covering import SampleCovering

        return SampleCovering.lazy(certifier)  # ball radii come from the distances: no r_min
    raise ConfigError("<argument>", "method", f"unknown map method {method!r}; valid: grid, tree, "
                      "samples")


def _cached_grid(problem: Any, resolution: int, backend: str | None, progress: bool) -> Any:
    from .distance import default_backend_name
    from .maps import build as mb
    from .maps.io import load_map, save_map

    robot = problem.robot
    backend = backend or default_backend_name(robot)
    params = dict(mb.method_params(robot, "grid", resolution=int(resolution)), bound="link",
                  backend=backend)
    path = Path(mb.default_map_path(problem, "grid", params))
    if path.is_file():
        try:
            return load_map(path, problem=problem, backend=backend)
        except CSpaceError as exc:
            log.warning("cached map %s unusable (%s); rebuilding", path, exc)
    cmap = mb.build_map(robot, problem.scene, method="grid", resolution=int(resolution),
                        bound="link", backend=backend, progress=progress)
    try:
        save_map(cmap, path, cmap.provenance)
    except OSError as exc:
        log.warning("could not cache the map at %s (%s)", path, exc)
    return cmap


def check_map_matches(cmap: Any, robot: Any, scene: Any) -> None:
    """Refuse a map certified for another robot, joint selection or scene.

    A map's labels are certificates about the robot and scene it was built for; used for another
    problem they certify nothing (a map of an empty scene calls everything FREE). Compared: the
    planning joints, the robot's content hash (model, joints, fixed values, self pairs) and the
    scene's content hash, read from the map's certifier (or its file provenance); a map that
    records neither robot nor scene cannot be checked and is taken as given.

    Raises:
        PlanningError: The map was built for something else.
    """
    mrobot = getattr(cmap, "robot", None)
    if mrobot is None:
        raise PlanningError("the map has no robot attribute; build it with cspace_ompl.maps")
    if tuple(mrobot.joint_names) != tuple(robot.joint_names):
        raise PlanningError("the map was built for other planning joints: "
                            f"{', '.join(mrobot.joint_names)}")
    if mrobot.content_hash() != robot.content_hash():
        raise PlanningError(f"the map was built for another robot ({mrobot.name}, "
                            f"{mrobot.content_hash()}), not {robot.name} ({robot.content_hash()})")
    mscene = getattr(getattr(getattr(cmap, "certifier", None), "distance", None), "scene", None)
    found = mscene.content_hash() if mscene is not None else \
        (getattr(cmap, "provenance", None) or {}).get("scene_hash")
    if found is not None and found != scene.content_hash():
        raise PlanningError(f"the map was built for another scene ({found}), not this problem's "
                            f"({scene.content_hash()}): its labels certify nothing here")


def _map_resolution(cmap: Any) -> str:
    res = getattr(cmap, "resolution", None)
    if res is not None:
        arr = np.atleast_1d(np.asarray(res))
        return str(int(arr[0])) if np.all(arr == arr[0]) else "x".join(str(int(v)) for v in arr)
    r_min = getattr(cmap, "r_min", None)
    return f"r_min {r_min:g} rad" if r_min is not None else type(cmap).__name__


# ====================================================================== planning
def _closest_message(distance: ExactDistance, q: np.ndarray, what: str) -> str | None:
    c = distance.closest(q)
    if c is None or c.distance > 0.0:
        return None
    kind = "self-collision" if c.self_collision else "collision"
    depth = f"penetration {-c.distance:.4g} m" if c.depth_exact else f"distance {c.distance:.4g} m"
    return f"{what} configuration is in {kind}: {c.link} / {c.other} ({depth})"


def _make_planner(name: str, si: Any) -> Any:
    from ompl import geometric as og

    if name in UNSAFE_PLANNERS:
        raise PlanningError(
            f"planner {name} calls checkMotion(s1, s2, lastValid), whose lastValid the OMPL 2.0.1 "
            f"Python bindings never fill: its paths could not be trusted. Valid planners: "
            f"{', '.join(PLANNERS)}")
    if name not in PLANNERS or not hasattr(og, name):
        raise PlanningError(f"unknown planner {name!r}; valid: {', '.join(PLANNERS)}")
    return getattr(og, name)(si)


def _path_length(robot: Any, W: np.ndarray) -> float:
    if W.shape[0] < 2:
        return 0.0
    return float(np.linalg.norm(robot.difference(W[:-1], W[1:]), axis=1).sum())


def plan(problem: Any, *, approx: str = "inner", map: Any = None, method: str | None = None,
         resolution: int | None = None, r_min: float | None = None, planner: str = "RRTConnect",
         time: float = 5.0, seed: int = 0, simplify: bool = False, motion: Any = None,
         backend: str | None = None, progress: bool = False, optimize: bool = False,
         min_length: float = 1e-4) -> PlanResult:
    """Plan from the problem's start to its goal, then certify the returned path exactly.

    Args:
        problem: A :class:`cspace_ompl.problem.Problem` (robot, scene, start, goal).
        approx: ``"inner"`` (default, provably collision-free paths), ``"outer"`` or ``"exact"``.
        map: A certified map to use (default: :func:`default_map`).
        method: Map kind when building one: ``"grid"``, ``"tree"``, ``"covering"``.
        resolution: Grid cells per joint (default 64 for 2-D problems).
        r_min: Smallest cell / ball radius of a lazy map [rad].
        planner: OMPL planner name, one of :data:`PLANNERS`.
        time: Planning time limit [s].
        seed: Random seed (OMPL's RNG is seeded with ``seed + 1`` before anything is created).
        simplify: Shortcut and smooth the path with OMPL's simplifier (through the same checker
            and validator); in inner mode a simplified path that fails verification is dropped
            for the unsimplified one.
        motion: ``"certified"`` (default for inner and exact), ``"walk"`` (default for outer: the
            map's exact cell walk), ``"discrete"`` (OMPL's baseline, 1% of the space's extent) or
            a number: discrete checks every that many rad. Discrete motions void the inner
            guarantee: a path that fails verification is then returned with ``found`` True and
            the failed verification (no AssertionError).
        backend: Distance backend (default: the problem's, else the robot's default).
        progress: Show map-building progress.
        optimize: Let optimizing planners use the whole ``time``; by default every planner stops
            at its first exact solution.
        min_length: Passed to the certified segment checks [rad].

    Raises:
        PlanningError: Start or goal in collision (naming the pair), unknown or unsafe planner.
        AssertionError: In inner mode with certified motions, a returned path failed the exact
            verification (a soundness bug: never returned silently).
    """
    from ompl import base as ob, geometric as og, util as ou

    from .ompl.motion import CertifiedMotionValidator, DiscreteMotionValidator, MapWalkValidator
    from .ompl.spaces import make_converters, make_space
    from .ompl.validity import make_checker

    if approx not in ("inner", "outer", "exact"):
        raise PlanningError(f"unknown approximation {approx!r}; valid: inner, outer, exact")
    if planner in UNSAFE_PLANNERS or planner not in PLANNERS:
        _make_planner(planner, None)  # raises the right PlanningError
    if not time > 0:
        raise PlanningError(f"planning time must be positive, got {time}")
    robot = problem.robot
    if planner in NO_SO2_PLANNERS and robot.wraps.any():
        raise PlanningError(
            f"planner {planner} hangs in OMPL 2.0.1 on state spaces with SO2 (continuous) joints "
            f"like {robot.name}'s; use another planner: "
            f"{', '.join(p for p in PLANNERS if p not in NO_SO2_PLANNERS)}")
    backend = backend or getattr(problem, "backend", None)
    start = robot.check_configuration(problem.start, "start")
    goal = robot.check_configuration(problem.goal, "goal")
    distance = ExactDistance(robot, problem.scene, backend)
    for q, what in ((start, "start"), (goal, "goal")):
        msg = _closest_message(distance, q, what)
        if msg is not None:
            raise PlanningError(msg)
    bound = DisplacementBound.build(robot, distance.pairs, "link")
    cmap = map if map is not None else default_map(
        problem, approx, method=method, resolution=resolution, r_min=r_min, backend=backend,
        progress=progress, distance=distance, bound=bound)
    if approx != "exact" and cmap is None:
        raise PlanningError(f"approx {approx!r} needs a map")
    if cmap is not None:
        check_map_matches(cmap, robot, problem.scene)
    motion = motion if motion is not None else ("walk" if approx == "outer" else "certified")

    _seed_ompl(ou, int(seed))
    space = make_space(robot)
    ss = og.SimpleSetup(space)
    si = ss.getSpaceInformation()
    checker = make_checker(si, approx, distance=distance, cmap=cmap)
    ss.setStateValidityChecker(checker)
    if motion == "certified":
        validator: Any = CertifiedMotionValidator(si, distance, bound, approx=approx, cmap=cmap,
                                                  min_length=min_length,
                                                  state_valid=checker.valid_q)
    elif motion == "walk":
        if cmap is None:
            raise PlanningError("motion 'walk' needs a map (not available in exact mode)")
        validator = MapWalkValidator(si, cmap, approx="outer" if approx == "outer" else "inner")
    elif motion == "discrete" or isinstance(motion, (int, float)):
        res = None if motion == "discrete" else float(motion)
        validator = DiscreteMotionValidator(si, robot, resolution=res,
                                            fraction=0.01 if res is None else None,
                                            state_valid=checker.valid_q)
    else:
        raise PlanningError(f"unknown motion check {motion!r}; valid: {', '.join(MOTIONS)} or a "
                            "resolution [rad]")
    si.setMotionValidator(validator)
    _read, write = make_converters(robot)
    s_start, s_goal = space.allocState(), space.allocState()
    write(start.tolist(), s_start)
    write(goal.tolist(), s_goal)
    ss.setStartAndGoalStates(s_start, s_goal)
    obj = _objective(ob, si, compound=bool(robot.wraps.any()))
    if not optimize:
        obj.setCostThreshold(ob.Cost(math.inf))  # any solution satisfies: stop at the first
    ss.setOptimizationObjective(obj)
    ompl_planner = _make_planner(planner, si)
    ss.setPlanner(ompl_planner)

    q0 = distance.queries
    m0 = _map_queries(cmap)
    t0 = _time.perf_counter()
    ss.solve(float(time))
    planning_time = _time.perf_counter() - t0
    found = bool(ss.haveExactSolutionPath())
    mhash = map_hash(cmap)
    message = ""
    path = None
    if found:
        raw = np.array([_read(s) for s in ss.getSolutionPath().getStates()], dtype=np.float64)
        path = raw
        if simplify:
            ss.simplifySolution(max(0.1, 0.2 * float(time)))
            path = np.array([_read(s) for s in ss.getSolutionPath().getStates()], dtype=np.float64)
    planning_queries = distance.queries - q0 + max(0, _map_queries(cmap) - m0)

    if not found:
        verification = VerifyResult(False, None, None, 0, "no path")
        if approx == "inner":
            message = (f"no path in the inner approximation at resolution {_map_resolution(cmap)}: "
                       "refine the map or use --approx outer")
        else:
            message = f"no path found in the {approx} approximation within {time:g} s"
        return PlanResult(False, None, math.nan, planning_time, checker.calls, validator.checks,
                          planning_queries, verification, approx, planner, int(seed), mhash,
                          message, cmap)

    verification = verify(problem, path, min_length=min_length, distance=distance)
    if simplify and not verification.certified and approx != "outer":
        log.info("simplified path not certified (%s); returning the unsimplified path",
                 verification.reason)
        message = "the simplified path was not certified; returned the unsimplified path"
        path = raw
        verification = verify(problem, path, min_length=min_length, distance=distance)
    if not verification.certified:
        if approx in ("inner", "exact") and motion == "certified":
            raise AssertionError(
                f"soundness bug: a path planned in {approx} mode with certified motions failed "
                f"exact verification at segment {verification.first_bad_segment} "
                f"({verification.reason}; collision at {verification.collision_at}); "
                f"waypoints {path[verification.first_bad_segment:verification.first_bad_segment + 2].tolist()}")
        message = (message + "; " if message else "") + (
            f"the path is NOT certified collision-free: segment {verification.first_bad_segment} "
            f"{verification.reason}")
    return PlanResult(True, path, _path_length(robot, path), planning_time, checker.calls,
                      validator.checks, planning_queries, verification, approx, planner, int(seed),
                      mhash, message, cmap)


def _seed_ompl(ou: Any, seed: int) -> None:
    """Seed OMPL's global seed generator with seed + 1 (OMPL ignores 0), quietly.

    Every RNG that OMPL creates afterwards (state samplers, planners) draws its seed from that
    generator, so a run is reproducible when the space, setup and planner are created after this
    call. OMPL logs an error when the generator already handed out seeds in this process; the
    reseeding still happens, so the message is silenced.
    """
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    try:
        ou.RNG.setSeed(seed + 1)
    finally:
        # Back to the caller's level, but no chattier than errors (OMPL's default, INFO, prints every solve).
        quiet = level not in (ou.LOG_DEBUG, ou.LOG_DEV1, ou.LOG_DEV2, ou.LOG_INFO)
        ou.setLogLevel(level if quiet else ou.LOG_ERROR)


def _objective(ob: Any, si: Any, *, compound: bool) -> Any:
    """Path length objective. On compound spaces (SO2 joints) OMPL's path-length objective
    allocates a direct informed sampler that only supports RealVector-like spaces and throws
    (BITstar, AORRTC, InformedRRTstar, SORRTstar); wrapped alone in a MultiOptimizationObjective
    the same cost falls back to OMPL's generic rejection informed sampler, which works anywhere."""
    length = ob.PathLengthOptimizationObjective(si)
    if not compound:
        return length
    multi = ob.MultiOptimizationObjective(si)
    multi.addObjective(length, 1.0)
    return multi


def _map_queries(cmap: Any) -> int:
    if cmap is None:
        return 0
    try:
        return int(cmap.queries)
    except Exception:  # a map without a query counter
        return 0


# ====================================================================== path files
PATH_FORMAT = "cspace_ompl.path"
PATH_FORMAT_VERSION = 1


def save_path(path_json: str | Path, result: PlanResult, problem: Any) -> None:
    """Write a planned path as JSON (docs/path_format.md), atomically.

    Raises:
        PlanningError: The result has no path.
    """
    from . import __version__
    from .io_util import atomic_write_text

    if not result.found or result.path is None:
        raise PlanningError("there is no path to save: the planner found none")
    robot = problem.robot
    source = getattr(problem, "source", "") or ""
    doc = {
        "format": PATH_FORMAT,
        "version": PATH_FORMAT_VERSION,
        "joint_names": list(robot.joint_names),
        "waypoints": [[float(v) for v in q] for q in np.asarray(result.path)],
        "problem": {"name": getattr(problem, "name", ""), "path": str(source),
                    "hash": _problem_hash(problem)},
        "approximation": result.approx,
        "map_hash": result.map_hash,
        "planner": result.planner,
        "seed": result.seed,
        "certified": bool(result.verification.certified),
        "length": result.length,
        "cspace_ompl_version": __version__,
    }
    atomic_write_text(Path(path_json), json.dumps(doc, indent=2) + "\n")


def load_path(file: str | Path, problem: Any = None) -> tuple[list[str], np.ndarray, dict[str, Any]]:
    """Read a path file: ``(joint_names, waypoints (k, n), meta)``.

    ``meta`` holds every other field of the file. With ``problem`` the joint names must match its
    robot's planning joints, in order.

    Raises:
        ConfigError: Unreadable JSON, missing fields, non-finite numbers, rows of the wrong
            length, or joint names that do not match the problem.
    """
    p = str(file)
    try:
        doc = json.loads(Path(file).read_text())
    except OSError as exc:
        raise ConfigError(p, "", f"cannot read path file ({exc.strerror})") from exc
    except json.JSONDecodeError as exc:
        raise ConfigError(p, f"line {exc.lineno}", "malformed JSON") from exc
    if not isinstance(doc, dict):
        raise ConfigError(p, "", "expected a JSON object")
    names = doc.get("joint_names")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise ConfigError(p, "joint_names", "expected a non-empty list of joint names")
    wps = doc.get("waypoints")
    if not isinstance(wps, list) or not wps:
        raise ConfigError(p, "waypoints", "expected a non-empty list of waypoints")
    rows = []
    for i, row in enumerate(wps):
        if not isinstance(row, list) or len(row) != len(names):
            raise ConfigError(p, f"waypoints[{i}]", f"expected {len(names)} numbers (one per joint)")
        for j, v in enumerate(row):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
                raise ConfigError(p, f"waypoints[{i}][{j}]", f"expected a finite number, got {v!r}")
        rows.append([float(v) for v in row])
    if problem is not None:
        expected = list(problem.robot.joint_names)
        if names != expected:
            raise ConfigError(p, "joint_names", f"{names} do not match the problem's planning "
                              f"joints {expected}")
    meta = {k: v for k, v in doc.items() if k not in ("joint_names", "waypoints")}
    return list(names), np.array(rows, dtype=np.float64), meta


__all__ = ["DEFAULT_GRID_RESOLUTION", "LAZY_DEFAULT", "NO_SO2_PLANNERS", "PLANNERS", "PlanResult",
           "UNSAFE_PLANNERS", "VerifyResult", "check_map_matches", "default_map", "load_path",
           "map_hash", "plan", "save_path", "verify"]
