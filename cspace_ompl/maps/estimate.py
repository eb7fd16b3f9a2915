"""What a map build will cost, before it starts: distance queries, seconds, and a better choice.

A uniform grid's cost is exponential in the number of joints (N^n cells, one distance query
each): 64 cells per joint is 4096 cells for the 2R arm and 4.4e12 for the Panda. The cell tree
and the sample covering spend queries where the free space's boundary is, under a budget the
caller sets. :func:`estimate_build` measures the certifier's cost per cell on a few random cells
of the robot's box and multiplies by the predicted count, so a caller (the CLI's ``build``) can
refuse a build that would run for hours or never fit in memory, and say what to run instead.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .registry import map_class

__all__ = ["BuildEstimate", "MAX_BUILD_SECONDS", "MAX_GRID_JOINTS", "estimate_build"]

#: Predicted build time [s] above which a build is called too costly.
MAX_BUILD_SECONDS = 180.0

#: Joints above which a uniform grid is called too costly whatever its resolution (5 joints at 8
#: cells each is already 32768 cells of 1/8 of each joint range: too coarse to certify anything
#: in a cluttered scene, and 16 cells each is a million).
MAX_GRID_JOINTS = 4

#: Time [s] spent measuring the cost per cell.
_MEASURE_SECONDS = 0.1


@dataclass(frozen=True)
class BuildEstimate:
    """The predicted cost of a build.

    Attributes:
        method: The map kind.
        joints: Planning joints n.
        queries: Predicted distance queries (cells of a grid; the budget or sample count of a
            tree or covering), or None when nothing bounds them (a tree without a budget).
        seconds_per_query: Measured cost of certifying one cell [s].
        seconds: ``queries * seconds_per_query`` [s], or None with ``queries``.
        too_costly: Why the build should not start without being forced, or "" when it may.
        advice: What to run instead ("" when the build may start).
    """

    method: str
    joints: int
    queries: int | None
    seconds_per_query: float
    seconds: float | None
    too_costly: str
    advice: str


def _queries(method: str, params: dict[str, Any]) -> int | None:
    """Distance queries a build with these :meth:`build_params` makes (None: unbounded)."""
    if method == "grid":
        return int(math.prod(int(r) for r in params["resolution"]))
    if params.get("budget") is not None:
        return int(params["budget"])
    if method == "covering":
        return int(params["samples"]) if params.get("samples") is not None else 4096
    return None


def _seconds_per_query(certifier: Any, robot: Any, halves: np.ndarray, seed: int = 0) -> float:
    """Mean wall time [s] of ``certify_boxes`` per cell on random cells of the robot's box,
    batches of growing size until :data:`_MEASURE_SECONDS` have passed (at least one batch)."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(robot.lower, dtype=np.float64), np.asarray(robot.upper, dtype=np.float64)
    certifier.certify_boxes(rng.uniform(lo, hi, size=(1, robot.n)), halves)  # warm-up
    cells, spent, batch = 0, 0.0, 4
    while spent < _MEASURE_SECONDS and cells < 1 << 16:
        centres = rng.uniform(lo, hi, size=(batch, robot.n))
        t0 = time.perf_counter()
        certifier.certify_boxes(centres, halves)
        spent += time.perf_counter() - t0
        cells += batch
        batch *= 2
    return spent / cells


def _fmt_duration(seconds: float) -> str:
    for unit, size in (("years", 365.25 * 86400), ("days", 86400), ("hours", 3600),
                       ("minutes", 60)):
        if seconds >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.3g} s"


def estimate_build(robot: Any, scene: Any, method: str, params: dict[str, Any], *,
                   bound: str = "link", backend: str | None = None,
                   max_seconds: float = MAX_BUILD_SECONDS) -> BuildEstimate:
    """Predict a build's distance queries and time, and whether it is worth starting.

    Too costly: a uniform grid over more than :data:`MAX_GRID_JOINTS` joints, a tree without a
    query budget over more than :data:`MAX_GRID_JOINTS` joints, or any build predicted to take
    longer than ``max_seconds``.

    Args:
        robot, scene: What the map is for.
        method: The map kind (:mod:`cspace_ompl.maps.registry`).
        params: The kind's ``build_params`` (a grid's ``resolution`` list, a tree's ``budget``, a
            covering's ``samples`` / ``budget``).
        bound: Displacement bound kind.
        backend: Distance backend (None: the robot's default).
        max_seconds: Longest acceptable predicted build [s].

    Returns:
        The :class:`BuildEstimate`. The measurement certifies a few hundred random cells
        (about 0.1 s).
    """
    from .cells import make_certifier

    map_class(method)  # refuses an unknown kind
    n = robot.n
    queries = _queries(method, params)
    widths = np.asarray(robot.upper, dtype=np.float64) - np.asarray(robot.lower, dtype=np.float64)
    if method == "grid":
        halves = widths / (2.0 * np.asarray(params["resolution"], dtype=np.float64))
    else:
        halves = widths / 128.0
    certifier = make_certifier(robot, scene, bound, backend)
    per_query = _seconds_per_query(certifier, robot, halves)
    seconds = None if queries is None else queries * per_query
    alternative = ("--method tree --budget Q (refines only near obstacles) or --method covering "
                   "--samples S (certified balls around samples)")
    why = ""
    if method == "grid" and n > MAX_GRID_JOINTS:
        why = (f"a uniform grid over {n} joints: {queries:.3g} cells, about "
               f"{_fmt_duration(seconds or 0.0)} at {per_query * 1e3:.3g} ms per cell")
    elif queries is None and n > MAX_GRID_JOINTS:
        why = f"a cell tree over {n} joints without a query budget may never finish"
        alternative = "--budget Q (the tree stops refining after Q distance queries)"
    elif seconds is not None and seconds > max_seconds:
        why = (f"{queries:.3g} distance queries, about {_fmt_duration(seconds)} at "
               f"{per_query * 1e3:.3g} ms per query")
        if method != "grid":
            alternative = "a smaller --budget / --samples"
    return BuildEstimate(method, n, queries, per_query, seconds, why,
                         alternative if why else "")
