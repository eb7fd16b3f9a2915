"""Maps written by release 0.1.0 (map format_version 1) keep loading, with the same labels.

The files in tests/data/legacy_maps were written by cspace_ompl 0.1.0 before the map family was
reorganised; ``probe_labels.npz`` holds the labels each map gave at 400 fixed configurations then.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cspace_ompl.maps.io import load_map
from cspace_ompl.problem import load_problem

DATA = Path(__file__).parent / "data" / "legacy_maps"
PROBLEM = Path(__file__).parent.parent / "configs" / "problems" / "seed_2r.yaml"


@pytest.fixture(scope="module")
def problem():
    return load_problem(PROBLEM)


@pytest.mark.parametrize("kind, now", [("grid", "grid"), ("tree", "tree"), ("samples", "covering")])
def test_legacy_map_loads_with_the_same_labels(problem, kind, now):
    """0.1.0 called coverings "samples"; they load as today's kind."""
    probes = np.load(DATA / "probe_labels.npz", allow_pickle=False)
    m = load_map(DATA / f"seed_2r_{kind}_v1.npz", problem=problem)
    assert m.kind == now
    assert np.array_equal(m.labels(probes["Q"]), probes[kind])
    assert m.volume_fractions().free > 0.0
