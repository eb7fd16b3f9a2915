"""OMPL state validity checkers backed by exact distances or by a certified map.

Three approximations of the free space, one checker class each, built by :func:`make_checker`:

* :class:`ExactChecker` (``exact``): valid iff the exact backend says the state is not in
  collision (distance > 0). The plain collision check, one collision query per call.
* :class:`InnerChecker` (``inner``): valid iff the state lies in a FREE cell of a certified map
  (inside the inner approximation: provably collision-free). It asks the map through
  ``query_or_add``, so a lazy map refines where the planner asks.
* :class:`OuterChecker` (``outer``): valid iff the state is not in an OCCUPIED cell (inside the
  outer approximation: every free state is valid, some colliding states may be too).

Every checker converts the OMPL state once, counts its own calls (``calls``: OMPL's counters do
not see Python checkers) and answers ``clearance(state)`` with a certified lower bound [m] on the
workspace distance. ``valid_q(q)`` is the same test on a configuration list, for Python callers
(motion validators, verification) that skip the OMPL round trip. Map checkers read labels through
the map's own fastest lookup (:meth:`~cspace_ompl.maps.base.CertifiedMap.point_lookup`; for a
uniform grid the one compiled lookup of :meth:`~cspace_ompl.maps.grid.UniformGrid.label_of`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from ompl import base as ob

from ..distance import ExactDistance
from ..distance.filters import collision_filter
from ..errors import PlanningError
from ..maps.base import CertifiedMap
from ..maps.cells import Label
from ..robot import Robot
from .spaces import space_converters, space_layout

APPROXIMATIONS = ("inner", "outer", "exact")

_FREE, _OCCUPIED = int(Label.FREE), int(Label.OCCUPIED)

Reader = Callable[[Any], list[float]]


class _Checker(ob.StateValidityChecker):
    """Shared plumbing: state conversion and call counting."""

    mode = ""
    #: The certified map the checker reads (None for the exact checker).
    map: CertifiedMap | None = None

    def __init__(self, si: ob.SpaceInformation, robot: Robot, read: Reader | None) -> None:
        super().__init__(si)
        self.robot = robot
        self._read = read if read is not None else space_converters(si.getStateSpace())[0]
        self.calls = 0

    def valid_q(self, q: Sequence[float]) -> bool:  # pragma: no cover - overridden
        raise NotImplementedError

    def clearance_q(self, q: Sequence[float]) -> float:  # pragma: no cover - overridden
        raise NotImplementedError

    def isValid(self, state) -> bool:  # OMPL override
        self.calls += 1
        return self.valid_q(self._read(state))

    def clearance(self, state) -> float:
        """Certified lower bound [m] on the workspace distance at the state (-inf: none)."""
        return self.clearance_q(self._read(state))


class ExactChecker(_Checker):
    """Valid iff the exact backend finds no collision (one query per call; coal answers it with
    a collision-only check that stops at the first colliding pair). With ``fast`` the backend's
    planning filter answers instead (:func:`cspace_ompl.distance.filters.collision_filter`:
    cheaper, never a certificate): for planners whose paths are certified afterwards (motion
    ``"lazy"``)."""

    mode = "exact"

    def __init__(self, si: ob.SpaceInformation, distance: ExactDistance,
                 read: Reader | None = None, fast: bool = False) -> None:
        super().__init__(si, distance.robot, read)
        self.distance = distance
        self._collides = collision_filter(distance) if fast else distance.in_collision_batch
        #: The filter's one-state test where it has one (VerdictFilter.state_collides).
        self._one = getattr(self._collides, "state_collides", None)

    def valid_q(self, q: Sequence[float]) -> bool:
        if self._one is not None:
            return not self._one(q)
        return not bool(self._collides(np.asarray(q, dtype=np.float64).reshape(1, -1))[0])

    def clearance_q(self, q: Sequence[float]) -> float:
        """The smallest pair distance minus that pair's tolerance [m]: a certified lower bound
        (-inf in collision)."""
        D = self.distance.pair_distances(np.asarray(q, dtype=np.float64))
        if not D.size:
            return float("inf")
        L = float((D - self.distance.pair_tolerance).min())
        return L if L > 0.0 else float("-inf")


class _MapChecker(_Checker):
    """Map-backed checkers: labels through the map's ``point_lookup``; where the space's states
    can be read coordinate by coordinate the same way (a RealVector space: ``s[j]``, or all SO2
    components: ``s[j].value``) ``isValid`` hands the state itself to a lookup that reads it."""

    refine = False
    map: CertifiedMap

    def __init__(self, si: ob.SpaceInformation, cmap: CertifiedMap,
                 read: Reader | None = None) -> None:
        super().__init__(si, cmap.robot, read)
        self.map = cmap
        self._lookup = cmap.point_lookup(refine=self.refine)
        layout = space_layout(si.getStateSpace())
        item = "" if not layout else (".value" if all(layout) else None)
        if read is None and item is not None:
            self._state_lookup = cmap.point_lookup(refine=self.refine, item=item)
        else:
            self._state_lookup = lambda state: self._lookup(self._read(state))

    def clearance_q(self, q: Sequence[float]) -> float:
        """The map's certified clearance [m] of the cell holding q (-inf where none)."""
        return float(self.map.clearance(np.asarray(q, dtype=np.float64)))


class InnerChecker(_MapChecker):
    """Valid iff the state is certified collision-free (a FREE cell, or a covering ball); a lazy
    map refines on demand (``query_or_add``: the first query in an uncovered region spends a
    distance query and certifies a region that later queries reuse)."""

    mode = "inner"
    refine = True

    def valid_q(self, q: Sequence[float]) -> bool:
        return self._lookup(q) == _FREE

    def isValid(self, state) -> bool:
        self.calls += 1
        return self._state_lookup(state) == _FREE


class OuterChecker(_MapChecker):
    """Valid iff the state is not certified in collision (not in an OCCUPIED cell)."""

    mode = "outer"

    def valid_q(self, q: Sequence[float]) -> bool:
        return self._lookup(q) != _OCCUPIED

    def isValid(self, state) -> bool:
        self.calls += 1
        return self._state_lookup(state) != _OCCUPIED


def make_checker(si: ob.SpaceInformation, approx: str, *,
                 distance: ExactDistance | None = None, cmap: CertifiedMap | None = None,
                 read: Reader | None = None, fast: bool = False) -> _Checker:
    """The checker of one approximation (``"inner"``, ``"outer"`` or ``"exact"``).

    Args:
        si: The OMPL space information.
        approx: The approximation.
        distance: The exact distance object (``exact``).
        cmap: The certified map (``inner`` / ``outer``).
        read: State -> configuration list (default: for ``si``'s space,
            :func:`~cspace_ompl.ompl.spaces.space_converters`).
        fast: Exact mode: answer with the backend's collision filter (see :class:`ExactChecker`).
    """
    if approx == "exact":
        if distance is None:
            raise PlanningError("approx 'exact' needs an exact distance object")
        return ExactChecker(si, distance, read, fast)
    if approx not in APPROXIMATIONS:
        raise PlanningError(f"unknown approximation {approx!r}; valid: {', '.join(APPROXIMATIONS)}")
    if cmap is None:
        raise PlanningError(f"approx {approx!r} needs a certified map")
    return InnerChecker(si, cmap, read) if approx == "inner" else OuterChecker(si, cmap, read)


__all__ = ["APPROXIMATIONS", "ExactChecker", "InnerChecker", "OuterChecker", "make_checker"]
