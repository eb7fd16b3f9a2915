"""OMPL state validity checkers backed by exact distances or by a certified map.

Three approximations of the free space, one checker class each:

* :class:`ExactChecker` (``exact``): valid iff the exact backend says the state is not in
  collision (distance > 0). The plain collision check, one distance query per call.
* :class:`InnerChecker` (``inner``): valid iff the state lies in a FREE cell of a certified map
  (inside the inner approximation: provably collision-free). With a lazy map (a sample covering's
  ``query_or_add`` or a lazy cell tree) the map refines where the planner asks.
* :class:`OuterChecker` (``outer``): valid iff the state is not in an OCCUPIED cell (inside the
  outer approximation: every free state is valid, some colliding states may be too).

Every checker converts the OMPL state once, counts its own calls (``calls``: OMPL's counters do
not see Python checkers) and answers ``clearance(state)`` with a certified lower bound [m] on the
workspace distance. ``valid_q(q)`` is the same test on a configuration list, for Python callers
(motion validators, verification) that skip the OMPL round trip.

The hot path of a precomputed uniform grid (the 2-D default) is pure Python arithmetic on a flat
label list: see :func:`grid_lookup`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from ompl import base as ob

from ..distance import ExactDistance
from ..errors import PlanningError
from ..robot import WRAP_LIMIT, Robot
from .spaces import make_converters

APPROXIMATIONS = ("inner", "outer", "exact")

_FREE, _OCCUPIED = 1, 2


def grid_lookup(grid: Any) -> Callable[[Sequence[float]], int] | None:
    """A pure-Python label lookup ``f(q) -> int`` for a complete uniform grid, or None.

    Works on :class:`cspace_ompl.maps.grid.UniformGrid` (``kind == "grid"``): its ``lower``,
    ``upper``, ``shape`` (cells per joint) and ``labels_flat`` (C order). The answer is the label
    of the floor cell k_j = floor((q_j - lower_j) / h_j) (the top face of the box belongs to the
    last cell), continuous joints wrapped into [lower_j, lower_j + 2 pi) first, and UNKNOWN (0)
    outside the box. Sound: the floor cell is a closed cell containing q, and the grid certifies
    every cell on a box inflated by a relative 1e-6 (grid.py), far more than the ~1e-15 cells by
    which rounding in this index computation can err. Near a face the grid's own ``label_of``
    may also consult the neighbour (more FREE answers, never a wrong one); this lookup does not,
    which only costs completeness on a measure-zero set.
    Coordinates are read as Python floats (float32 arithmetic would misplace q by up to ~1e-5
    cells); NaN, infinities and continuous values beyond +-WRAP_LIMIT (robot.py) are UNKNOWN.
    Incomplete grids (still UNKNOWN cells to build) get no fast path.
    """
    if getattr(grid, "kind", None) != "grid" or not getattr(grid, "complete", False):
        return None
    try:
        lower = [float(v) for v in np.asarray(grid.lower)]
        upper = [float(v) for v in np.asarray(grid.upper)]
        shape = [int(v) for v in grid.shape]
        cells = np.asarray(grid.labels_flat, dtype=np.uint8)
    except AttributeError:
        return None
    robot = grid.robot
    wraps = [bool(w) for w in robot.wraps]
    n = len(lower)
    if cells.shape != (int(np.prod(shape)),) or n != robot.n:
        return None
    flat = cells.tobytes()  # indexing bytes gives a Python int: the fastest scalar lookup
    inv_h = [shape[j] / (upper[j] - lower[j]) for j in range(n)]
    strides = [int(np.prod(shape[j + 1:])) for j in range(n)]
    two_pi = 2 * math.pi
    wl = WRAP_LIMIT
    if n == 2:
        lo0, lo1 = lower
        hi0, hi1 = upper
        ih0, ih1 = inv_h
        n0, n1 = shape
        w0, w1 = wraps
        s0 = strides[0]

        def lookup2(q: Sequence[float]) -> int:
            x, y = float(q[0]), float(q[1])
            if w0:
                if not -wl <= x <= wl:  # also NaN
                    return 0
                x = (x - lo0) % two_pi + lo0
            elif not lo0 <= x <= hi0:
                return 0
            if w1:
                if not -wl <= y <= wl:
                    return 0
                y = (y - lo1) % two_pi + lo1
            elif not lo1 <= y <= hi1:
                return 0
            i = int((x - lo0) * ih0)
            k = int((y - lo1) * ih1)
            if i >= n0:
                i = n0 - 1
            if k >= n1:
                k = n1 - 1
            return flat[i * s0 + k]

        return lookup2

    def lookup(q: Sequence[float]) -> int:
        idx = 0
        for j in range(n):
            x = float(q[j])
            if wraps[j]:
                if not -wl <= x <= wl:  # also NaN
                    return 0
                x = (x - lower[j]) % two_pi + lower[j]
            if not lower[j] <= x <= upper[j]:
                return 0
            i = int((x - lower[j]) * inv_h[j])
            if i >= shape[j]:
                i = shape[j] - 1
            idx += i * strides[j]
        return flat[idx]

    return lookup


class _Checker(ob.StateValidityChecker):
    """Shared plumbing: state conversion, call counting, a Python reference to the map."""

    mode = ""

    def __init__(self, si: "ob.SpaceInformation", robot: Robot) -> None:
        super().__init__(si)
        self.robot = robot
        self._read, self._write = make_converters(robot)
        self.calls = 0

    def valid_q(self, q: Sequence[float]) -> bool:  # pragma: no cover - overridden
        raise NotImplementedError

    def clearance_q(self, q: Sequence[float]) -> float:  # pragma: no cover - overridden
        raise NotImplementedError

    def isValid(self, state) -> bool:  # noqa: N802 (OMPL override)
        self.calls += 1
        return self.valid_q(self._read(state))

    def clearance(self, state) -> float:
        """Certified lower bound [m] on the workspace distance at the state (-inf: none)."""
        return self.clearance_q(self._read(state))


class ExactChecker(_Checker):
    """Valid iff the exact backend finds no collision (one query per call; coal answers it with
    a collision-only check that stops at the first colliding pair).

    Args:
        si: The OMPL space information (of :func:`cspace_ompl.ompl.spaces.make_space`).
        distance: The exact distance object.
    """

    mode = "exact"

    def __init__(self, si: "ob.SpaceInformation", distance: ExactDistance) -> None:
        super().__init__(si, distance.robot)
        self.distance = distance
        self._collides = distance.in_collision_batch

    def valid_q(self, q: Sequence[float]) -> bool:
        return not bool(self._collides(np.asarray(q, dtype=np.float64).reshape(1, -1))[0])

    def isValid(self, state) -> bool:  # noqa: N802
        self.calls += 1
        return not bool(self._collides(np.asarray(self._read(state), dtype=np.float64).reshape(1, -1))[0])

    def clearance_q(self, q: Sequence[float]) -> float:
        """Exact distance minus the backend tolerance [m]: a certified lower bound."""
        return self.distance.distance(np.asarray(q, dtype=np.float64)) - self.distance.tolerance


class _MapChecker(_Checker):
    """Map-backed checkers: precomputed grids get a pure-Python lookup; others use ``labels``."""

    def __init__(self, si: "ob.SpaceInformation", cmap: Any) -> None:
        robot = getattr(cmap, "robot", None)
        if robot is None:
            raise PlanningError("the map has no robot attribute; build it with cspace_ompl.maps")
        super().__init__(si, robot)
        self.map = cmap
        self._lookup = grid_lookup(cmap)

    def label_q(self, q: Sequence[float]) -> int:
        if self._lookup is not None:
            return self._lookup(q)
        return int(self.map.label(np.asarray(q, dtype=np.float64)))

    def clearance_q(self, q: Sequence[float]) -> float:
        """The map's certified clearance [m] of the cell holding q (-inf where none)."""
        return float(self.map.clearance(np.asarray(q, dtype=np.float64)))


class InnerChecker(_MapChecker):
    """Valid iff the state is certified collision-free (a FREE cell, or a covering ball).

    Lazy maps refine on demand: a map with ``query_or_add(q)`` (sample covering) is asked through
    it, so the first query in an uncovered region spends one distance query and certifies a ball
    that later queries reuse; a lazy cell tree refines inside its ``label``.

    Args:
        si: The OMPL space information.
        cmap: A :class:`cspace_ompl.maps.cells.CertifiedMap`.
    """

    mode = "inner"

    def __init__(self, si: "ob.SpaceInformation", cmap: Any) -> None:
        super().__init__(si, cmap)
        self._query = getattr(cmap, "query_or_add", None)

    def valid_q(self, q: Sequence[float]) -> bool:
        if self._lookup is not None:
            return self._lookup(q) == _FREE
        if self._query is not None:
            return _is_free(self._query(np.asarray(q, dtype=np.float64)))
        return bool(self.map.is_free_inner(np.asarray(q, dtype=np.float64)))

    def isValid(self, state) -> bool:  # noqa: N802
        self.calls += 1
        lookup = self._lookup
        if lookup is not None:
            return lookup(self._read(state)) == 1
        return self.valid_q(self._read(state))


class OuterChecker(_MapChecker):
    """Valid iff the state is not certified in collision (not in an OCCUPIED cell).

    Args:
        si: The OMPL space information.
        cmap: A :class:`cspace_ompl.maps.cells.CertifiedMap`.
    """

    mode = "outer"

    def valid_q(self, q: Sequence[float]) -> bool:
        if self._lookup is not None:
            return self._lookup(q) != _OCCUPIED
        return bool(self.map.is_free_outer(np.asarray(q, dtype=np.float64)))

    def isValid(self, state) -> bool:  # noqa: N802
        self.calls += 1
        lookup = self._lookup
        if lookup is not None:
            return lookup(self._read(state)) != 2
        return self.valid_q(self._read(state))


def _is_free(answer: Any) -> bool:
    """Interpret a lazy map's answer: a bool, a Label / int (1 = FREE), or an object with
    ``.free`` / ``.label``."""
    if isinstance(answer, (bool, np.bool_)):
        return bool(answer)
    if isinstance(answer, (int, np.integer)):
        return int(answer) == _FREE
    for attr in ("free", "is_free"):
        if hasattr(answer, attr):
            return bool(getattr(answer, attr))
    if hasattr(answer, "label"):
        return int(answer.label) == _FREE
    raise TypeError(f"cannot read a FREE/not-free answer from {answer!r}")


def _grid2_checker(si: "ob.SpaceInformation", grid: Any, approx: str) -> _Checker | None:
    """A checker for a complete 2-D uniform grid whose ``isValid`` is one inlined closure.

    Same answers as :func:`grid_lookup` (and the same soundness argument); everything the hot
    path touches is a closure variable, the state is read once, no function call is made. This
    is what keeps a map check within 1.5x of a trivial Python checker (scripts/bench_ompl.py).
    """
    robot = grid.robot
    if robot.n != 2 or grid_lookup(grid) is None:
        return None
    so2 = bool(robot.wraps.any())
    if so2 and not robot.wraps.all():
        return None  # mixed layouts take the generic path
    lo0, lo1 = (float(v) for v in grid.lower)
    hi0, hi1 = (float(v) for v in grid.upper)
    n0, n1 = (int(v) for v in grid.shape)
    ih0, ih1 = n0 / (hi0 - lo0), n1 / (hi1 - lo1)
    flat = np.asarray(grid.labels_flat, dtype=np.uint8).tobytes()
    two_pi = 2 * math.pi
    want_free = approx == "inner"
    counter = [0]

    wl = WRAP_LIMIT
    if so2:
        def is_valid(self, state) -> bool:
            counter[0] += 1
            x, y = state[0].value, state[1].value
            if not (-wl <= x <= wl and -wl <= y <= wl):  # NaN or unwrappable: UNKNOWN
                return not want_free
            x = (x - lo0) % two_pi
            y = (y - lo1) % two_pi
            i = int(x * ih0)
            k = int(y * ih1)
            if i >= n0:
                i = n0 - 1
            if k >= n1:
                k = n1 - 1
            lab = flat[i * n1 + k]
            return lab == 1 if want_free else lab != 2
    else:
        def is_valid(self, state) -> bool:
            counter[0] += 1
            x = state[0] - lo0
            y = state[1] - lo1
            if not (0.0 <= x <= hi0 - lo0 and 0.0 <= y <= hi1 - lo1):
                return not want_free  # outside the box (or NaN): UNKNOWN
            i = int(x * ih0)
            k = int(y * ih1)
            if i >= n0:
                i = n0 - 1
            if k >= n1:
                k = n1 - 1
            lab = flat[i * n1 + k]
            return lab == 1 if want_free else lab != 2

    base = InnerChecker if want_free else OuterChecker
    cls = type(f"Grid2{base.__name__}", (base,), {
        "isValid": is_valid,
        "calls": property(lambda self: counter[0], _set_counter(counter)),
    })
    return cls(si, grid)


def _set_counter(counter: list[int]) -> Callable[[Any, int], None]:
    def setter(self, value: int) -> None:
        counter[0] = int(value)

    return setter


def make_checker(si: "ob.SpaceInformation", approx: str, *, distance: ExactDistance | None = None,
                 cmap: Any = None, fast: bool = True) -> _Checker:
    """The checker for one approximation (``"inner"``, ``"outer"`` or ``"exact"``).

    A complete 2-D uniform grid gets the inlined fast path (:func:`_grid2_checker`) unless
    ``fast`` is False (needed when the OMPL space is not laid out as :func:`make_space` does).
    """
    if approx == "exact":
        if distance is None:
            raise PlanningError("approx 'exact' needs an exact distance object")
        return ExactChecker(si, distance)
    if approx not in ("inner", "outer"):
        raise PlanningError(f"unknown approximation {approx!r}; valid: {', '.join(APPROXIMATIONS)}")
    if cmap is None:
        raise PlanningError(f"approx {approx!r} needs a certified map")
    quick = _grid2_checker(si, cmap, approx) if fast else None
    if quick is not None:
        return quick
    return InnerChecker(si, cmap) if approx == "inner" else OuterChecker(si, cmap)


__all__ = ["APPROXIMATIONS", "ExactChecker", "InnerChecker", "OuterChecker", "grid_lookup",
           "make_checker"]
