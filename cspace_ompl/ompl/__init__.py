"""OMPL adapters: state spaces, certified validity checkers and motion validators.

Drop-in use for an OMPL user who already has a ``SimpleSetup``: :func:`install` puts our checker
and motion validator on it (and returns them: keep both references alive while OMPL uses them,
nanobind does not). Every path the planner then returns in the inner approximation is provably
collision-free; :func:`cspace_ompl.planning.verify` re-checks it. :func:`cspace_ompl.planning.plan`
calls the same :func:`install`. The README's "Drop-in use" section shows the whole wiring.

``install`` also accepts the user's own ``RealVectorStateSpace`` of the planning joints when the
robot has no continuous joint (the Panda). A robot with continuous joints needs SO2 components
(:func:`make_space`): in a RealVector space OMPL would interpolate the long way round where the
certified checks take the short way, and the certificate would be about another motion. The
checker's ``calls`` and the validator's ``checks`` / ``queries`` count what OMPL asked (OMPL's own
counters stay 0 for Python callbacks).
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..bounds import DisplacementBound
from ..distance import ExactDistance
from ..errors import PlanningError
from ..maps.base import CertifiedMap
from ..maps.selection import MapOptions, check_map_matches, select_map
from .motion import (
    MOTIONS,
    CertifiedMotionValidator,
    DiscreteMotionValidator,
    LazyMotionValidator,
    MapWalkValidator,
    make_validator,
    resolve_motion,
)
from .spaces import make_converters, make_space, space_converters, space_layout
from .validity import APPROXIMATIONS, ExactChecker, InnerChecker, OuterChecker, make_checker


def install(ss: Any, problem: Any, approx: str = "inner", *, map: CertifiedMap | None = None,
            map_options: MapOptions = MapOptions(), motion: str | float = "certified",
            backend: str | None = None, min_length: float = 1e-4,
            distance: ExactDistance | None = None) -> tuple[Any, Any]:
    """Install a certified checker and motion validator on an existing ``og.SimpleSetup``.

    Args:
        ss: The user's SimpleSetup, over the problem robot's planning joints in order (a space of
            :func:`make_space`, or a ``RealVectorStateSpace`` of the same dimension for a robot
            without continuous joints). Call before ``ss.setup()`` / ``ss.solve()``.
        problem: The :class:`cspace_ompl.problem.Problem` (robot + scene).
        approx: ``"inner"`` (certified-free states, certified motions), ``"outer"`` or ``"exact"``.
        map: A certified map (default: :func:`cspace_ompl.maps.selection.select_map` with
            ``map_options``); it must have been built for this robot and scene.
        map_options: How the default map is chosen (:class:`~cspace_ompl.maps.selection.MapOptions`).
        motion: ``"certified"`` (default; the map walk in outer mode), ``"walk"``, ``"discrete"``
            or a discrete resolution [rad] (:func:`~cspace_ompl.ompl.motion.make_validator`);
            ``"lazy"`` and ``"auto"`` are for :func:`cspace_ompl.planning.plan`, which certifies
            and repairs the path a lazy filter lets through (a planner run through this
            SimpleSetup alone would not). In inner mode on n >= 3 joints, ``"lazy"`` / ``"auto"``
            without a map or a map method plan without a map: states are checked for collision
            and the returned path is certified, so every point of it lies in the inner
            approximation.
        backend: Distance backend (default: the problem's).
        min_length: Shortest sub-segment the certified check still bisects [rad].
        distance: An existing exact distance object for this robot and scene (its backend wins).

    Returns:
        ``(checker, validator)``; keep references to both while OMPL may call them. The checker's
        ``map`` is the map in use (None in exact mode), the validator's ``distance`` (certified
        motions) the exact distance object.

    Raises:
        PlanningError: The space does not fit the robot, unknown approximation or motion check.
        MapMismatch: The map was certified for another robot or scene.
    """
    if approx not in APPROXIMATIONS:
        raise PlanningError(f"unknown approximation {approx!r}; valid: {', '.join(APPROXIMATIONS)}")
    robot = problem.robot
    space = ss.getStateSpace()
    _check_space(space, robot)
    if distance is None:
        distance = ExactDistance(robot, problem.scene, backend or problem.backend)
    bound = link_bound(distance)
    mapless = (approx == "inner" and motion in ("auto", "lazy") and map is None
               and map_options.method is None and robot.n >= 3)
    cmap = map
    if cmap is None and not mapless:
        cmap = select_map(problem, approx, map_options, backend=distance.name, distance=distance)
    if cmap is not None:
        check_map_matches(cmap, robot, problem.scene)
    elif approx != "exact" and not mapless:
        raise PlanningError(f"approx {approx!r} needs a map")
    si = ss.getSpaceInformation()
    read, write = space_converters(space)
    motion = resolve_motion(motion, approx, cmap)
    checker = make_checker(si, approx if cmap is not None else "exact", distance=distance,
                           cmap=cmap, read=read, fast=motion == "lazy")
    validator = make_validator(si, approx, motion, read, write, distance=distance, bound=bound,
                               cmap=cmap, state_valid=checker.valid_q, min_length=min_length)
    ss.setStateValidityChecker(checker)
    si.setMotionValidator(validator)
    return checker, validator


_LINK_BOUNDS: weakref.WeakKeyDictionary[ExactDistance, DisplacementBound] = \
    weakref.WeakKeyDictionary()


def link_bound(distance: ExactDistance) -> DisplacementBound:
    """The ``link`` displacement bound of ``distance``'s robot and pairs, built once per
    distance object (the motion validators and the certification of a returned path share it;
    a bound is an immutable value)."""
    bound = _LINK_BOUNDS.get(distance)
    if bound is None:
        bound = _LINK_BOUNDS[distance] = DisplacementBound.build(distance.robot, distance.pairs,
                                                                 "link")
    return bound


def _check_space(space: Any, robot: Any) -> None:
    """Refuse a space that is not over the robot's planning joints as :func:`make_space` lays
    them out (a RealVector space for a robot with continuous joints interpolates the long way
    round where the certified checks take the short way)."""
    if space.getDimension() != robot.n:
        raise PlanningError(f"the SimpleSetup's space has dimension {space.getDimension()}, the "
                            f"problem plans over {robot.n} joints ({', '.join(robot.joint_names)})")
    layout = space_layout(space)
    wraps = tuple(bool(w) for w in robot.wraps)
    if any(wraps) and layout != wraps:
        raise PlanningError(
            f"{robot.name} has continuous joints: plan in make_space(robot) (SO2 components), "
            "not a RealVectorStateSpace, so that OMPL and the certified checks interpolate the "
            "same (short) way round")


def set_state(ss: Any, q: Sequence[float], state: Any) -> None:
    """Write configuration q [rad or m] into a state of ``ss``'s space (any layout install takes)."""
    space_converters(ss.getStateSpace())[1](q, state)


def path_to_array(ss: Any, path: Any) -> np.ndarray:
    """Waypoints (k, n) [rad or m] of an ``og.PathGeometric`` over ``ss``'s space."""
    read = space_converters(ss.getStateSpace())[0]
    return np.array([read(s) for s in path.getStates()], dtype=np.float64)


__all__ = ["APPROXIMATIONS", "CertifiedMotionValidator", "DiscreteMotionValidator", "ExactChecker",
           "InnerChecker", "LazyMotionValidator", "MOTIONS", "MapWalkValidator", "OuterChecker", "install",
           "link_bound",
           "make_checker", "make_converters", "make_space", "make_validator", "path_to_array",
           "set_state", "space_converters"]
