"""Regression: a problem with no solution (configs/problems/enclosed_2r.yaml).

The problem file proves that no collision-free start-goal path exists. Then:

* inner (both motion checks) and exact must return no path at any resolution: a path they return
  is certified collision-free, which would contradict the proof;
* outer may return a path where UNKNOWN cells bridge the two sides (it is complete, not sound),
  but every such path must FAIL the certified verification, and once the certified OCCUPIED cells
  separate start from goal (``outer_connected`` false) outer returns nothing at all.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from cspace_ompl.bench import completeness_sweep
from cspace_ompl.problem import load_problem

PROBLEM = Path(__file__).resolve().parents[2] / "configs" / "problems" / "enclosed_2r.yaml"

#: A coarse grid, and one fine enough that OCCUPIED cells wall the start in (link 2 reaches only
#: 0.022 m into door_left's corner region, so the certified wall needs small cells).
RESOLUTIONS = (64, 1024)
TRIALS = 2
TIME = 1.0  # [s]


@pytest.fixture(scope="module")
def sweep():
    problem = load_problem(PROBLEM)
    assert problem.clearance is None  # the file states no solution clearance: there is none
    runs: list = []
    rows = completeness_sweep(problem, RESOLUTIONS, ["link"], ["inner", "inner_walk", "outer", "exact"],
                              ["RRTConnect"], TRIALS, TIME, seed0=7, runs=runs)
    return rows, runs


def test_no_certified_path_in_any_mode(sweep):
    rows, runs = sweep
    assert len(runs) == TRIALS * (3 * len(RESOLUTIONS) + 1)
    assert not any(r.found and r.certified for r in runs), [r for r in runs if r.certified]


@pytest.mark.parametrize("approx", ["inner", "inner_walk", "exact"])
def test_sound_modes_return_no_path(sweep, approx):
    rows, _ = sweep
    mine = [r for r in rows if r["approx"] == approx]
    assert mine
    for r in mine:
        assert r["found"] == 0, r
        if approx != "exact":
            assert not r["free_connected"], r  # FREE cells are free: they cannot connect


def test_outer_returns_no_path_once_occupied_cells_separate(sweep):
    rows, _ = sweep
    outer = sorted((r for r in rows if r["approx"] == "outer"), key=lambda r: r["resolution"])
    assert not outer[-1]["outer_connected"], "the finest grid should wall the start in"
    for r in outer:
        if not r["outer_connected"]:
            assert r["found"] == 0, r
        # Whatever outer returns here is not a solution (none exists).
        assert r["not_certified"] == r["found"], r
