"""OMPL adapters: state spaces, certified validity checkers and motion validators.

Drop-in use for an OMPL user who already has a ``SimpleSetup``: :func:`install` puts our checker
and motion validator on it (and returns them: keep both references alive while OMPL uses them,
nanobind does not). Every path the planner then returns in the inner approximation is provably
collision-free; :func:`cspace_ompl.planning.verify` re-checks it::

    from ompl import geometric as og
    from cspace_ompl import load_problem
    from cspace_ompl.ompl import install, make_space, path_to_array, set_state
    from cspace_ompl.planning import verify

    problem = load_problem("configs/problems/seed_2r.yaml")
    ss = og.SimpleSetup(make_space(problem.robot))  # or your own space of the same joints
    checker, validator = install(ss, problem, approx="inner")
    space = ss.getStateSpace()
    start, goal = space.allocState(), space.allocState()
    set_state(ss, problem.start, start)
    set_state(ss, problem.goal, goal)
    ss.setStartAndGoalStates(start, goal)
    ss.setPlanner(og.RRTConnect(ss.getSpaceInformation()))
    assert ss.solve(2.0) and ss.haveExactSolutionPath()
    path = path_to_array(ss, ss.getSolutionPath())
    assert verify(problem, path).certified

``install`` also accepts the user's own ``RealVectorStateSpace`` of the planning joints when the
robot has no continuous joint (the Panda). A robot with continuous joints needs SO2 components
(:func:`make_space`): in a RealVector space OMPL would interpolate the long way round where the
certified checks take the short way, and the certificate would be about another motion. The
checker's ``calls`` and the
validator's ``checks`` / ``queries`` count what OMPL asked (OMPL's own counters stay 0 for Python
callbacks).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .motion import CertifiedMotionValidator, DiscreteMotionValidator, MapWalkValidator
from .spaces import array_to_state, make_converters, make_space, state_to_array
from .validity import ExactChecker, InnerChecker, OuterChecker, make_checker


def _space_matches(space: Any, robot: Any) -> bool:
    """True when ``space`` has the layout of :func:`make_space` (robot)."""
    if space.getDimension() != robot.n:
        return False
    if robot.wraps.any():
        return bool(space.isCompound())
    return not space.isCompound()


def install(ss: Any, problem: Any, approx: str = "inner", *, map: Any = None,
            method: str | None = None, resolution: int | None = None,
            r_min: float | None = None, motion: str = "certified", backend: str | None = None,
            min_length: float = 1e-4, progress: bool = False) -> tuple[Any, Any]:
    """Install a certified checker and motion validator on an existing ``og.SimpleSetup``.

    Args:
        ss: The user's SimpleSetup, over the problem robot's planning joints in order (a space of
            :func:`make_space`, or a ``RealVectorStateSpace`` of the same dimension). Call before
            ``ss.setup()`` / ``ss.solve()``.
        problem: The :class:`cspace_ompl.problem.Problem` (robot + scene).
        approx: ``"inner"`` (certified-free states, certified motions), ``"outer"`` or ``"exact"``.
        map: A certified map (default: as :func:`cspace_ompl.planning.plan` chooses).
        method, resolution, r_min: Map choice when no map is given (see ``plan``).
        motion: ``"certified"`` (default; map walk in outer mode) or ``"walk"``.
        backend: Distance backend (default: the problem's).
        min_length: Shortest sub-segment the certified check still bisects [rad].
        progress: Show map-building progress.

    Returns:
        ``(checker, validator)``; keep references to both while OMPL may call them.
    """
    from ..bounds import DisplacementBound
    from ..distance import ExactDistance
    from ..errors import PlanningError
    from ..planning import check_map_matches, default_map

    robot = problem.robot
    space = ss.getStateSpace()
    if space.getDimension() != robot.n:
        raise PlanningError(f"the SimpleSetup's space has dimension {space.getDimension()}, the "
                            f"problem plans over {robot.n} joints ({', '.join(robot.joint_names)})")
    if robot.wraps.any() and not _space_matches(space, robot):
        raise PlanningError(
            f"{robot.name} has continuous joints: plan in make_space(robot) (SO2 components), "
            "not a RealVectorStateSpace, so that OMPL and the certified checks interpolate the "
            "same (short) way round")
    backend = backend or getattr(problem, "backend", None)
    distance = ExactDistance(robot, problem.scene, backend)
    bound = DisplacementBound.build(robot, distance.pairs, "link")
    cmap = map if map is not None else default_map(
        problem, approx, method=method, resolution=resolution, r_min=r_min, backend=backend,
        progress=progress, distance=distance, bound=bound)
    if cmap is not None:
        check_map_matches(cmap, robot, problem.scene)
    si = ss.getSpaceInformation()
    checker = make_checker(si, approx, distance=distance, cmap=cmap,
                           fast=_space_matches(space, robot))
    _adapt_converters(checker, robot, space)
    if approx == "outer" or motion == "walk":
        if cmap is None:
            raise PlanningError("a map walk needs a map (not available in exact mode)")
        validator: Any = MapWalkValidator(si, cmap, approx="outer" if approx == "outer" else "inner")
    elif motion == "certified":
        validator = CertifiedMotionValidator(si, distance, bound, approx=approx, cmap=cmap,
                                             min_length=min_length, state_valid=checker.valid_q)
    else:
        raise PlanningError(f"unknown motion check {motion!r}; valid: certified, walk")
    _adapt_converters(validator, robot, space)
    ss.setStateValidityChecker(checker)
    si.setMotionValidator(validator)
    return checker, validator


def _adapt_converters(obj: Any, robot: Any, space: Any) -> None:
    """Give a checker / validator the readers of the space actually used."""
    if _space_matches(space, robot):
        return
    n = robot.n
    obj._read = lambda s: s[0:n]
    obj._write = lambda q, s: s.__setitem__(slice(0, n), [float(v) for v in q])


def set_state(ss: Any, q: Sequence[float], state: Any) -> None:
    """Write configuration q [rad or m] into a state of ``ss``'s space (any layout install takes)."""
    space = ss.getStateSpace()
    n = space.getDimension()
    if space.isCompound():
        for i, v in enumerate(q):
            sub = state[i]
            if hasattr(sub, "value"):
                sub.value = float(v)
            else:
                sub[0] = float(v)
    else:
        state[0:n] = [float(v) for v in q]


def path_to_array(ss: Any, path: Any) -> np.ndarray:
    """Waypoints (k, n) [rad or m] of an ``og.PathGeometric`` over ``ss``'s space."""
    space = ss.getStateSpace()
    n = space.getDimension()
    rows = []
    for s in path.getStates():
        if space.isCompound():
            rows.append([s[i].value if hasattr(s[i], "value") else s[i][0] for i in range(n)])
        else:
            rows.append(s[0:n])
    return np.array(rows, dtype=np.float64)


__all__ = ["CertifiedMotionValidator", "DiscreteMotionValidator", "ExactChecker", "InnerChecker",
           "MapWalkValidator", "OuterChecker", "array_to_state", "install", "make_checker",
           "make_converters", "make_space", "path_to_array", "set_state", "state_to_array"]
