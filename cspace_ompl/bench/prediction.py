"""Resolution-completeness prediction: from a problem's known clearance to the grid resolution N*
beyond which a grid has a free channel along a solution path."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError

__all__ = ["ClearancePrediction", "clearance_prediction", "grid_step"]

#: Factor c with diam_norm(cell) <= c * max_j h_j, per clearance norm, in n dimensions.
_NORM_FACTORS = {"max": lambda n: 1.0, "linf": lambda n: 1.0, "inf": lambda n: 1.0,
                 "l2": lambda n: math.sqrt(n), "euclidean": lambda n: math.sqrt(n),
                 "l1": lambda n: float(n)}


@dataclass(frozen=True)
class ClearancePrediction:
    """Resolution at which a problem's known C-space clearance predicts a complete grid.

    Attributes:
        clearance: The known clearance delta of a solution path [rad or m], from the problem.
        norm: The norm delta is measured in (``max``, ``l2`` or ``l1``).
        step: h* = delta / c_norm: grids with every step h_j < h* are predicted complete [rad].
        resolution: N* = max_j (b_j - a_j) / h*: grids with N > N* cells per joint have h_j < h*.
    """

    clearance: float
    norm: str
    step: float
    resolution: float

    def predicts(self, resolution: int) -> bool:
        """True when N = ``resolution`` is past the predicted completeness threshold."""
        return resolution > self.resolution


def clearance_prediction(problem: Any) -> ClearancePrediction | None:
    """The resolution-completeness prediction for a grid on ``problem`` (None: no clearance).

    Setting. The planning box is prod_j [a_j, b_j] (the joint limits; [-pi, pi) on continuous
    joints), a uniform grid has N cells per joint of steps h_j = (b_j - a_j) / N, and the problem
    states that a solution path gamma has C-space clearance delta > 0 in a norm |.|: every q with
    |q - gamma(t)| < delta is collision-free.

    Claim (n dimensions). If diam(V) < delta for every cell V,
    i.e. c_norm * max_j h_j < delta with c_norm = 1 (max norm), sqrt(n) (Euclidean), n (L1), then
    every cell meeting the path lies in C_free, and these cells form a chain from the start's cell
    to the goal's cell. Hence the threshold N* = c_norm * max_j (b_j - a_j) / delta: for N > N*
    the grid has a free channel along gamma.

    Proof. Take t in [0, 1] and a closed cell V containing gamma(t). Every q in V differs from
    gamma(t) by at most h_j in coordinate j, so |q - gamma(t)| <= c_norm max_j h_j < delta and q is
    free: V is a subset of C_free. More: with rho = (delta - c_norm max_j h_j) / 2 > 0, every cell
    meeting the ball B(gamma(t), rho) lies within rho + c_norm max_j h_j < delta of gamma(t), so
    the free cells cover a tube of radius rho around gamma; a tube is open and connected, so a
    planner moving between free cells (also through their shared faces, edges and corners) has a
    path from start to goal. In one dimension with the absolute value it reads h < delta (cells
    here are closed boxes, not points snapped to a lattice).

    What it does NOT prove, and why the plots call it a prediction. The inner approximation does
    not label a cell by what is true of it but by what it can certify: a cell with centre c is
    FREE only when every pair p passes the margin test d_p(c) - tol > B_p(h/2) (bounds.py, item 3).
    A truly free cell next to an obstacle fails it. Certification along gamma needs the WORKSPACE
    clearance of the path, d_gamma = min_t min_p d_p(gamma(t)): a cell containing gamma(t) has
    |c - gamma(t)|_j <= h_j / 2, so d_p(c) >= d_p(gamma(t)) - B_p(h/2) and the test passes when
    d_gamma - tol > 2 B_p(h/2) = sum_j coeff_pj h_j (``link`` / ``joint`` bounds, linear in h).
    That second threshold, h < (d_gamma - tol) / max_p sum_j coeff_pj, is positive for any path
    with positive workspace clearance but is not implied by delta (a C-space clearance does not
    bound the workspace distance from below), so the inner approximation may need a finer grid
    than N*. The outer approximation removes only certified OCCUPIED cells, which never meet a
    free path, so it keeps gamma's channel at every resolution; what N controls there is how many
    colliding configurations the UNKNOWN cells let through. Finally a sampling planner with a
    finite time limit finds an existing channel only with some probability.

    Args:
        problem: A :class:`cspace_ompl.problem.Problem`; reads ``clearance`` [rad or m] and, when
            present, ``clearance_norm`` (default ``max``).

    Returns:
        The :class:`ClearancePrediction`, or None when the problem states no clearance.

    Raises:
        ConfigError: For a non-positive clearance or an unknown norm.
    """
    delta = getattr(problem, "clearance", None)
    if delta is None:
        return None
    delta = float(delta)
    norm = str(getattr(problem, "clearance_norm", None) or "max").lower()
    if norm not in _NORM_FACTORS:
        raise ConfigError(str(getattr(problem, "source", "<problem>")), "clearance_norm",
                          f"unknown norm {norm!r}; valid: max, l2, l1")
    if not delta > 0:
        raise ConfigError(str(getattr(problem, "source", "<problem>")), "clearance",
                          f"must be positive, got {delta}")
    robot = problem.robot
    c = _NORM_FACTORS[norm](robot.n)
    step = delta / c
    span = float(np.max(np.asarray(robot.upper) - np.asarray(robot.lower)))
    return ClearancePrediction(delta, norm, step, span / step)


def grid_step(robot: Any, resolution: int) -> float:
    """max_j (b_j - a_j) / N [rad or m]: the largest step of an N-per-joint grid."""
    return float(np.max(np.asarray(robot.upper) - np.asarray(robot.lower))) / float(resolution)
