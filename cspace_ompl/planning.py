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

Maps: without a given map, :func:`cspace_ompl.maps.selection.select_map` chooses one (a cached
uniform grid for 2-D problems, a lazy structure that refines only where the planner asks for
n >= 3 joints), steered by :class:`~cspace_ompl.maps.selection.MapOptions`.

Path files: :func:`save_path` / :func:`load_path`, format in docs/path_format.md.
"""

from __future__ import annotations

import json
import logging
import math
import time as _time
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .bounds import DisplacementBound
from .distance import ExactDistance
from .distance.lower import lower_bound_source
from .errors import ConfigError, ConfigurationError, PlanningError
from .maps.selection import MapOptions
from .segment import (
    MIN_LENGTH_FLOOR,
    DistanceCache,
    SegmentReason,
    SegmentResult,
    certify_segments,
    check_min_length,
)

log = logging.getLogger(__name__)

#: Planners accepted by :func:`plan` (all bound in OMPL 2.0.1's ``ompl.geometric``).
PLANNERS = ("RRTConnect", "RRT", "PRM", "PRMstar", "RRTstar", "InformedRRTstar", "SORRTstar",
            "BITstar", "FMT", "BFMT", "AORRTC")

#: Planners of :data:`PLANNERS` that improve their solution while they have time
#: (``plan(optimize=True)`` lets them use the whole limit).
OPTIMIZING_PLANNERS = ("RRTstar", "InformedRRTstar", "SORRTstar", "BITstar", "PRMstar", "AORRTC")

#: Planners refused: they call the three-argument ``checkMotion(s1, s2, lastValid)``, which the
#: 2.0.1 bindings forward to the two-argument Python method without filling ``lastValid``.
UNSAFE_PLANNERS = ("KPIECE1", "BKPIECE1", "LBKPIECE1")

#: Planners that hang in OMPL 2.0.1 on a compound space with SO2 components (measured: AORRTC
#: never returns from solve() on the 2R torus, whatever the time limit); refused for robots with
#: continuous joints.
NO_SO2_PLANNERS = ("AORRTC",)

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
        reason: :class:`~cspace_ompl.segment.SegmentReason` of the first bad segment
            (``CERTIFIED`` when every segment is), or ``"no path"`` in the verification that
            :func:`plan` reports when it found nothing.
    """

    certified: bool
    first_bad_segment: int | None
    collision_at: np.ndarray | None
    queries: int
    reason: SegmentReason | str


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
        map: The map object used (not compared, not printed; None when the planner checked
            states for collision: see motion ``"lazy"``).
        repairs: Detours planned because a segment of the planner's path failed certification
            (motion ``"lazy"``).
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
    repairs: int = 0


# ====================================================================== verification
def _checked_waypoints(robot: Any, path: Any) -> np.ndarray:
    """The path as a (k, n) float64 array of finite numbers.

    Waypoints outside the joint limits are not refused here: the segment check answers them
    (not certified, :attr:`SegmentReason.LIMITS`), as it must for any caller.

    Raises:
        ConfigurationError: Not a non-empty (k, n) array of finite numbers (naming the first
            waypoint that is not finite).
    """
    try:
        W = np.asarray(path, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"a path is a (k, {robot.n}) array of numbers ({exc})") from exc
    if W.ndim != 2 or W.shape[0] == 0 or W.shape[1] != robot.n:
        raise ConfigurationError(f"a path is a (k, {robot.n}) array of waypoints, got shape "
                                 f"{W.shape}")
    bad = np.flatnonzero(~np.isfinite(W).all(axis=1))
    if bad.size:
        raise ConfigurationError(f"waypoint {int(bad[0])} contains NaN or infinite values: "
                                 f"{W[bad[0]].tolist()}")
    return W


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

    Raises:
        ConfigurationError: Not a non-empty (k, n) array of finite numbers (a waypoint outside
            the joint limits is answered, not refused: not certified, reason ``LIMITS``).
        ConfigError: ``min_length`` outside its valid range (:func:`check_min_length`).
    """
    robot = problem.robot
    W = _checked_waypoints(robot, path)
    check_min_length(min_length)
    if distance is None:
        distance = ExactDistance(robot, problem.scene, backend or problem.backend)
    if W.shape[0] == 1:
        W = np.vstack([W, W])
    tools = certification_tools(distance)
    results = certify_segments(tools.source, tools.bound, W[:-1], W[1:], min_length=min_length,
                               cache=DistanceCache(2 * W.shape[0]))
    return verification_of(results)


def verification_of(results: list[SegmentResult]) -> VerifyResult:
    """The :class:`VerifyResult` of a path from the results of its segments, in order."""
    queries = sum(r.queries for r in results)
    for i, res in enumerate(results):
        if not res.certified:
            return VerifyResult(False, i, res.collision_at, queries, res.reason)
    return VerifyResult(True, None, None, queries, SegmentReason.CERTIFIED)


@dataclass(frozen=True)
class CertificationTools:
    """What certified segment checks on one robot and scene use, built once per exact distance
    object (building them costs milliseconds: the joint radii, the closed forms' tables).

    Attributes:
        bound: The ``link`` displacement bound of the distance object's pairs.
        source: The lower-bound source (:func:`cspace_ompl.distance.lower.lower_bound_source`).
    """

    bound: DisplacementBound
    source: Any


_TOOLS: weakref.WeakKeyDictionary[ExactDistance, CertificationTools] = weakref.WeakKeyDictionary()


def certification_tools(distance: ExactDistance) -> CertificationTools:
    """The :class:`CertificationTools` of ``distance`` (built on first use, then kept with it)."""
    tools = _TOOLS.get(distance)
    if tools is None:
        from .ompl import link_bound

        tools = CertificationTools(link_bound(distance), lower_bound_source(distance))
        _TOOLS[distance] = tools
    return tools


# ====================================================================== planning
def _closest_message(distance: ExactDistance, q: np.ndarray, what: str) -> str | None:
    c = distance.closest(q)
    if c is None or c.distance > 0.0:
        return None
    kind = "self-collision" if c.self_collision else "collision"
    depth = f"penetration {-c.distance:.4g} m" if c.depth_exact else f"distance {c.distance:.4g} m"
    return f"{what} configuration is in {kind}: {c.link} / {c.other} ({depth})"


def _proved_free(distance: ExactDistance, Q: np.ndarray) -> np.ndarray:
    """(m,) True where the closed forms prove configuration Q[i] free (their FREE verdict is a
    proof: every pair's certified lower bound is positive); False where they cannot say, or
    where the robot and scene have no closed forms (the caller then asks the exact backend)."""
    from .distance.lower import closed_forms
    from .distance.primitive import Verdict

    primitive = closed_forms(distance)
    if primitive is None:
        return np.zeros(Q.shape[0], dtype=bool)
    return np.asarray(primitive.verdicts(Q)) == int(Verdict.FREE)


def _make_planner(name: str, si: Any) -> Any:
    from ompl import geometric as og

    return getattr(og, name)(si)


def _path_length(robot: Any, W: np.ndarray) -> float:
    if W.shape[0] < 2:
        return 0.0
    return float(np.linalg.norm(robot.difference(W[:-1], W[1:]), axis=1).sum())


@dataclass(frozen=True)
class _Request:
    """A validated planning request: its ends and the exact distance object."""

    start: np.ndarray
    goal: np.ndarray
    distance: ExactDistance


def _validate(problem: Any, approx: str, planner: str, time: float,
              backend: str | None, min_length: float = 1e-4) -> _Request:
    """Refuse what cannot be planned: unknown approximation or planner, a planner that cannot be
    trusted or hangs on this space, a non-positive time, ends outside the limits or in collision.
    """
    from ompl import geometric as og

    if approx not in ("inner", "outer", "exact"):
        raise PlanningError(f"unknown approximation {approx!r}; valid: inner, outer, exact")
    if planner in UNSAFE_PLANNERS:
        raise PlanningError(
            f"planner {planner} calls checkMotion(s1, s2, lastValid), whose lastValid the OMPL 2.0.1 "
            f"Python bindings never fill: its paths could not be trusted. Valid planners: "
            f"{', '.join(PLANNERS)}")
    if planner not in PLANNERS or not hasattr(og, planner):
        raise PlanningError(f"unknown planner {planner!r}; valid: {', '.join(PLANNERS)}")
    if not time > 0:
        raise PlanningError(f"planning time must be positive, got {time}")
    check_min_length(min_length)
    robot = problem.robot
    if planner in NO_SO2_PLANNERS and robot.wraps.any():
        raise PlanningError(
            f"planner {planner} hangs in OMPL 2.0.1 on state spaces with SO2 (continuous) joints "
            f"like {robot.name}'s; use another planner: "
            f"{', '.join(p for p in PLANNERS if p not in NO_SO2_PLANNERS)}")
    start = robot.check_configuration(problem.start, "start")
    goal = robot.check_configuration(problem.goal, "goal")
    distance = ExactDistance(robot, problem.scene, backend or problem.backend)
    proved = _proved_free(distance, np.vstack([start, goal]))
    for q, what, free in ((start, "start", proved[0]), (goal, "goal", proved[1])):
        msg = None if free else _closest_message(distance, q, what)
        if msg is not None:
            raise PlanningError(msg)
    return _Request(start, goal, distance)


def plan(problem: Any, *, approx: str = "inner", map: Any = None,
         map_options: MapOptions = MapOptions(), planner: str = "RRTConnect", time: float = 5.0,
         seed: int = 0, simplify: bool = False, optimize: bool = False, motion: Any = "auto",
         backend: str | None = None, min_length: float = 1e-4) -> PlanResult:
    """Plan from the problem's start to its goal, then certify the returned path exactly.

    ``validate -> install -> solve -> verify``: the request is checked, the checker and motion
    validator are put on a fresh ``og.SimpleSetup`` by :func:`cspace_ompl.ompl.install` (what a
    drop-in user calls), OMPL solves, and the returned path is verified by :func:`verify`.

    Args:
        problem: A :class:`cspace_ompl.problem.Problem` (robot, scene, start, goal).
        approx: ``"inner"`` (default, provably collision-free paths), ``"outer"`` or ``"exact"``.
        map: A certified map to use (default: chosen by ``map_options``).
        map_options: How the map is chosen when none is given
            (:class:`~cspace_ompl.maps.selection.MapOptions`: method, resolution, r_min, progress).
        planner: OMPL planner name, one of :data:`PLANNERS`.
        time: Planning time limit [s].
        seed: Random seed (OMPL's RNG is seeded with ``seed + 1`` before anything is created).
        simplify: Shortcut and smooth the path with OMPL's simplifier (through the same checker
            and validator); in inner mode a simplified path that fails verification is dropped
            for the unsimplified one.
        optimize: Let optimizing planners use the whole ``time``; by default every planner stops
            at its first exact solution.
        motion: ``"auto"`` (default: see :func:`cspace_ompl.ompl.motion.resolve_motion`),
            ``"certified"`` (every motion certified while planning; in outer mode the map's
            exact cell walk), ``"lazy"`` (a cheap collision filter while planning, then every
            segment of the returned path certified and failing ones repaired: the same
            guarantee, work only for the motions kept), ``"walk"`` (the map walk),
            ``"discrete"`` (OMPL's baseline, 1% of the space's extent) or a number: discrete
            checks every that many rad. Discrete motions void the inner guarantee: a path that
            fails verification is then returned with ``found`` True and the failed verification
            (no AssertionError).
        backend: Distance backend (default: the problem's, else the robot's default).
        min_length: Passed to the certified segment checks [rad].

    Raises:
        PlanningError: Start or goal in collision (naming the pair), unknown or unsafe planner.
        MapMismatch: The given map was certified for another robot or scene.
        AssertionError: In inner or exact mode with certified motions, a returned path failed the
            exact verification (a soundness bug: never returned silently).
    """
    from ompl import geometric as og, util as ou

    from .ompl import install
    from .ompl.motion import LazyMotionValidator
    from .ompl.spaces import make_converters, make_space

    request = _validate(problem, approx, planner, time, backend, min_length)
    robot = problem.robot
    _seed_ompl(ou, int(seed))
    ss = og.SimpleSetup(make_space(robot))
    checker, validator = install(ss, problem, approx, map=map, map_options=map_options,
                                 motion=motion, backend=backend, min_length=min_length,
                                 distance=request.distance)
    cmap = checker.map
    si = ss.getSpaceInformation()
    read, write = make_converters(robot)
    s_start, s_goal = si.allocState(), si.allocState()
    write(request.start.tolist(), s_start)
    write(request.goal.tolist(), s_goal)
    ss.setStartAndGoalStates(s_start, s_goal)
    ss.setOptimizationObjective(_objective(si, compound=bool(robot.wraps.any()), optimize=optimize))
    ss.setPlanner(_make_planner(planner, si))

    q0, m0 = request.distance.queries, _map_queries(cmap)
    found, raw, path, planning_time = _solve(ss, read, float(time), simplify, validator, cmap,
                                             optimize)
    planning_queries = request.distance.queries - q0 + max(0, _map_queries(cmap) - m0)
    mhash = cmap.content_hash() if cmap is not None else None
    if not found:
        if approx == "inner" and cmap is not None:
            message = (f"no path in the inner approximation at resolution "
                       f"{cmap.describe_resolution()}: refine the map or use --approx outer")
        else:
            message = f"no path found in the {approx} approximation within {time:g} s"
        return PlanResult(False, None, math.nan, planning_time, checker.calls, validator.checks,
                          planning_queries, VerifyResult(False, None, None, 0, "no path"), approx,
                          planner, int(seed), mhash, message, cmap)

    assert raw is not None and path is not None  # found: _solve returned both
    if isinstance(validator, LazyMotionValidator):
        outcome = _certify_lazy_path(problem, request, raw, path, min_length,
                                     _time.monotonic() + max(0.0, time - planning_time), seed)
    else:
        outcome = _verify_path(problem, request, raw, path, simplify, min_length)
    path, verification, repairs, message = outcome
    if path is None:
        return PlanResult(False, None, math.nan, planning_time, checker.calls, validator.checks,
                          planning_queries, verification, approx, planner, int(seed), mhash,
                          message, cmap, repairs)
    if not verification.certified:
        if approx in ("inner", "exact") and motion in ("certified", "auto"):
            bad = verification.first_bad_segment
            assert bad is not None  # a path that fails verification names its segment
            raise AssertionError(
                f"soundness bug: a path planned in {approx} mode with certified motions failed "
                f"exact verification at segment {bad} ({verification.reason}; collision at "
                f"{verification.collision_at}); waypoints {path[bad:bad + 2].tolist()}")
        message = (message + "; " if message else "") + (
            f"the path is NOT certified collision-free: segment {verification.first_bad_segment} "
            f"{verification.reason}")
    return PlanResult(True, path, _path_length(robot, path), planning_time, checker.calls,
                      validator.checks, planning_queries, verification, approx, planner, int(seed),
                      mhash, message, cmap, repairs)


_Outcome = tuple["np.ndarray | None", VerifyResult, int, str]


def _verify_path(problem: Any, request: _Request, raw: np.ndarray, path: np.ndarray,
                 simplify: bool, min_length: float) -> _Outcome:
    """The verification of a path whose motions were checked while planning; a simplified path
    that fails it is replaced by the raw one."""
    message = ""
    verification = verify(problem, path, min_length=min_length, distance=request.distance)
    if simplify and not verification.certified:
        log.info("simplified path not certified (%s); returning the unsimplified path",
                 verification.reason)
        message = "the simplified path was not certified; returned the unsimplified path"
        path = raw
        verification = verify(problem, path, min_length=min_length, distance=request.distance)
    return path, verification, 0, message


def _certify_lazy_path(problem: Any, request: _Request, raw: np.ndarray, path: np.ndarray,
                       min_length: float, deadline: float, seed: int) -> _Outcome:
    """Certify the path a planner found with the lazy (collision-only) filter, and repair it.

    Every segment of the returned path (the simplified one first, when there is one) is
    certified in one batched check (:func:`cspace_ompl.segment.certify_segments`); a segment
    that fails is replaced by a detour planned with certified motions between the nearest
    waypoints around it (:func:`_detour`), within what is left of the time limit, and the
    detour's segments are certified like the others. What is returned is exactly what was
    certified: either every segment of the returned path passed the check, or no path (never an
    uncertified one).
    """
    tools = certification_tools(request.distance)
    cache = DistanceCache(4096)

    def certify(W: np.ndarray) -> list[SegmentResult]:
        if W.shape[0] == 1:
            W = np.vstack([W, W])
        return certify_segments(tools.source, tools.bound, W[:-1], W[1:], min_length=min_length,
                                cache=cache)

    results = certify(path)
    message = ""
    if path is not raw and not all(r.certified for r in results):
        message = "the simplified path was not certified; repaired the unsimplified path"
        path, results = raw, certify(raw)
    repairs = 0
    # A segment of a detour planned with the fine filter that still fails gets a detour with
    # certified motions (slower, never fails certification): levels[i] counts per segment.
    levels = [0] * len(results)
    def clearance(q: np.ndarray) -> float:
        entry = cache.get(q)
        if entry is None:
            ev = tools.source.evaluate(q[None])
            entry = (ev.lower[0], bool(ev.collides[0]))
        row, collides = entry
        return -math.inf if collides else float(row.min()) if row.size else math.inf

    while not all(r.certified for r in results):
        i = next(k for k, r in enumerate(results) if not r.certified)
        # The detour's ends: the failing segment's, moved outwards past waypoints too close to
        # an obstacle to anchor a certified motion (the start and the goal stay).
        lo, hi = i, i + 1
        while lo > 0 and clearance(path[lo]) < ANCHOR_CLEARANCE:
            lo -= 1
        while hi < path.shape[0] - 1 and clearance(path[hi]) < ANCHOR_CLEARANCE:
            hi += 1
        if _time.monotonic() >= deadline:
            return None, verification_of(results), repairs, (
                f"no certified path within the time limit ({repairs} repairs; segment {i}: "
                f"{results[i].reason})")
        level = max(levels[lo:hi]) + 1
        detour = _detour(problem, request, path[lo], path[hi], deadline, seed + 1 + repairs,
                         certified=level > 1)
        repairs += 1
        if detour is None:
            return None, verification_of(results), repairs, (
                f"no certified path: the planner's path fails certification at segment {i} "
                f"({results[i].reason}) and no certified detour was found in time")
        sub = certify(detour)
        path = np.vstack([path[:lo], detour, path[hi + 1:]])
        results = results[:lo] + sub + results[hi:]
        levels = levels[:lo] + [level] * len(sub) + levels[hi:]
    return path, verification_of(results), repairs, message


#: Smallest certified clearance [m] of a waypoint that anchors a detour: a certified motion
#: leaving a point this close to an obstacle needs pieces far shorter than useful ones.
ANCHOR_CLEARANCE = 1e-3

#: Spacing of the lazy filter's states in a detour, a fraction of the space's extent: 10x finer
#: than OMPL's default, at which paths were found clean in practice (the detour is short).
DETOUR_FRACTION = 0.001


def _detour(problem: Any, request: _Request, qa: np.ndarray, qb: np.ndarray, deadline: float,
            seed: int, certified: bool = False) -> np.ndarray | None:
    """Waypoints from qa to qb (RRTConnect, states checked for collision), planned with the
    lazy filter at :data:`DETOUR_FRACTION` or, with ``certified``, with certified motions; None
    when none is found before ``deadline``. The caller certifies the detour's segments."""
    from ompl import geometric as og, util as ou

    from .ompl import install
    from .ompl.spaces import make_converters, make_space

    left = deadline - _time.monotonic()
    if left <= 0.0:
        return None
    _seed_ompl(ou, seed)
    robot = problem.robot
    ss = og.SimpleSetup(make_space(robot))
    checker, validator = install(ss, problem, "exact",
                                 motion="certified" if certified else "lazy",
                                 distance=request.distance)
    if not certified:
        validator.fraction = DETOUR_FRACTION
    si = ss.getSpaceInformation()
    read, write = make_converters(robot)
    a, b = si.allocState(), si.allocState()
    write(np.asarray(qa).tolist(), a)
    write(np.asarray(qb).tolist(), b)
    ss.setStartAndGoalStates(a, b)
    ss.setPlanner(og.RRTConnect(si))
    found, _raw, path, _t = _solve(ss, read, left, False, validator, None)
    return path if found else None


def _solve(ss: Any, read: Any, time: float, simplify: bool, validator: Any, cmap: Any,
           optimize: bool = False) -> tuple[bool, np.ndarray | None, np.ndarray | None, float]:
    """Run the planner: ``(found, raw path, returned path, planning time [s])``; with
    ``simplify`` the returned path is the simplified one (the simplifier gets a fifth of
    ``time`` more, at least 0.1 s). Without ``optimize`` the planner stops at its first exact
    solution (anytime planners such as AORRTC would otherwise use the whole limit and leave
    none for the certification of a lazy path).

    The time limit binds the callbacks too: past it the motion validator answers every motion
    invalid and a lazy map stops refining (both sound), so that OMPL, which only checks its
    limit between iterations, returns on time.
    """
    t0 = _time.perf_counter()
    deadline = _time.monotonic() + time
    validator.deadline = deadline
    if cmap is not None:
        cmap.deadline = deadline
    try:
        if optimize:
            ss.solve(time)
        else:
            from ompl import base as ob

            ss.setup()
            ss.solve(ob.plannerOrTerminationCondition(
                ob.timedPlannerTerminationCondition(time),
                ob.exactSolnPlannerTerminationCondition(ss.getProblemDefinition())))
        found = bool(ss.haveExactSolutionPath())
        raw = path = None
        if found:
            raw = path = np.array([read(s) for s in ss.getSolutionPath().getStates()],
                                  dtype=np.float64)
            if simplify:
                extra = max(0.1, 0.2 * time)
                validator.deadline = _time.monotonic() + extra
                if cmap is not None:
                    cmap.deadline = validator.deadline
                ss.simplifySolution(extra)
                path = np.array([read(s) for s in ss.getSolutionPath().getStates()],
                                dtype=np.float64)
    finally:
        validator.deadline = None
        if cmap is not None:
            cmap.deadline = None
    return found, raw, path, _time.perf_counter() - t0


def _seed_ompl(ou: Any, seed: int) -> None:
    """Seed OMPL's global seed generator with seed + 1 (OMPL ignores 0), quietly.

    Every RNG that OMPL creates afterwards (state samplers, planners) draws its seed from that
    generator, so a run is reproducible when the space, setup and planner are created after this
    call. OMPL logs an error when the generator already handed out seeds in this process; the
    reseeding still happens, so the message is silenced for this one call, and OMPL's log level
    is then exactly the caller's again (the library never changes it; the CLI sets its own).
    """
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    try:
        ou.RNG.setSeed(seed + 1)
    finally:
        ou.setLogLevel(level)


def _objective(si: Any, *, compound: bool, optimize: bool) -> Any:
    """Path length objective; without ``optimize`` any solution satisfies it (planners stop at
    their first). On compound spaces (SO2 joints) OMPL's path-length objective allocates a
    direct informed sampler that only supports RealVector-like spaces and throws (BITstar,
    AORRTC, InformedRRTstar, SORRTstar); wrapped alone in a MultiOptimizationObjective the same
    cost falls back to OMPL's generic rejection informed sampler, which works anywhere."""
    from ompl import base as ob

    obj = ob.PathLengthOptimizationObjective(si)
    if compound:
        multi = ob.MultiOptimizationObjective(si)
        multi.addObjective(obj, 1.0)
        obj = multi
    if not optimize:
        obj.setCostThreshold(ob.Cost(math.inf))
    return obj


def _map_queries(cmap: Any) -> int:
    return 0 if cmap is None else int(cmap.queries)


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
    source = problem.source or ""
    doc = {
        "format": PATH_FORMAT,
        "version": PATH_FORMAT_VERSION,
        "joint_names": list(robot.joint_names),
        "waypoints": [[float(v) for v in q] for q in np.asarray(result.path)],
        "problem": {"name": problem.name, "path": str(source),
                    "hash": problem.content_hash()},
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
    from .fields import number, read_text

    p = str(file)
    try:
        doc = json.loads(read_text(file))
    except json.JSONDecodeError as exc:
        raise ConfigError(p, f"line {exc.lineno}", "malformed JSON") from exc
    except (ValueError, RecursionError) as exc:  # an integer of 5000 digits, nesting too deep
        raise ConfigError(p, "", f"malformed JSON ({type(exc).__name__}: {exc})") from exc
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
        rows.append([number(p, f"waypoints[{i}][{j}]", v) for j, v in enumerate(row)])
    if problem is not None:
        expected = list(problem.robot.joint_names)
        if names != expected:
            raise ConfigError(p, "joint_names", f"{names} do not match the problem's planning "
                              f"joints {expected}")
    meta = {k: v for k, v in doc.items() if k not in ("joint_names", "waypoints")}
    return list(names), np.array(rows, dtype=np.float64), meta


__all__ = ["MIN_LENGTH_FLOOR", "NO_SO2_PLANNERS", "OPTIMIZING_PLANNERS", "PLANNERS", "PlanResult",
           "UNSAFE_PLANNERS", "VerifyResult", "check_min_length", "load_path", "plan", "save_path", "verify"]
