"""Which map a planner uses: the default choice, the map cache, and the check that a map fits.

:func:`select_map` is what :func:`cspace_ompl.ompl.install` and :func:`cspace_ompl.planning.plan`
use when the caller gives no map: for 2-D problems (or ``method="grid"``) a uniform grid, loaded
from the cache (:func:`cache_dir`) when it is there and built and saved there otherwise; for
n >= 3 joints a lazy structure that refines only where the planner asks. :func:`check_map_matches`
refuses a map certified for another robot or scene before anything plans with it.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ConfigError, CSpaceError, PlanningError
from .base import CertifiedMap, MapIdentity, check_identity
from .registry import map_class, map_kinds

log = logging.getLogger(__name__)

#: Default uniform-grid resolution (cells per joint) of :func:`select_map`.
DEFAULT_GRID_RESOLUTION = 64

#: Default lazy structure for n >= 3 joints in inner mode, chosen by measurement
#: (scripts/bench_ompl.py, section ``inner``; Panda, inner mode, certified motions,
#: panda_table_shelf + 3 bookshelf_small problems, 2 seeds each, 5 s limit): the lazy sample
#: covering found 8/8 (median 215 ms, 724 queries), the lazy cell tree 2/8 (median 1.4 s). The
#: covering spends one query at the state itself and certifies it whenever its distance exceeds
#: the backend tolerance, with a ball that later states reuse; the tree spends a query per level
#: down a branch and leaves every state within about r_min of an obstacle UNKNOWN, which here
#: includes the goals. Outer mode needs OCCUPIED cells, which lazy coverings do not certify: it
#: takes the lazy cell tree.
LAZY_DEFAULT = "covering"

#: Environment variable naming the map cache folder (default ``~/.cache/cspace_ompl``).
CACHE_ENV = "CSPACE_OMPL_CACHE"


@dataclass(frozen=True)
class MapOptions:
    """How :func:`select_map` chooses a map when none is given.

    Attributes:
        method: Map kind (:func:`cspace_ompl.maps.registry.map_kinds`), or None: a grid for
            n <= 2 joints, else :data:`LAZY_DEFAULT` (inner) or the lazy tree (outer).
        resolution: Grid cells per joint (None: :data:`DEFAULT_GRID_RESOLUTION`).
        r_min: A lazy tree's smallest weighted cell radius [m] (None: the tree's default).
        progress: Show a progress bar while a grid is built.
    """

    method: str | None = None
    resolution: int | None = None
    r_min: float | None = None
    progress: bool = False

    def __post_init__(self) -> None:
        if self.method is not None and self.method not in map_kinds():
            raise ConfigError("<argument>", "method", f"unknown map method {self.method!r}; "
                              f"valid: {', '.join(map_kinds())}")
        if self.resolution is not None and (isinstance(self.resolution, bool)
                                            or int(self.resolution) != self.resolution
                                            or self.resolution < 1):
            raise ConfigError("<argument>", "resolution",
                              f"expected a positive whole number of cells, got {self.resolution!r}")
        if self.r_min is not None and not (math.isfinite(self.r_min) and self.r_min > 0):
            raise ConfigError("<argument>", "r_min",
                              f"expected a positive number of metres, got {self.r_min!r}")

    def method_for(self, n: int, approx: str) -> str:
        """The map kind used for an n-joint problem in approximation ``approx``."""
        if self.method is not None:
            return self.method
        if n <= 2:
            return "grid"
        return LAZY_DEFAULT if approx == "inner" else "tree"


def select_map(problem: Any, approx: str, options: MapOptions = MapOptions(), *,
               backend: str | None = None, distance: Any = None) -> CertifiedMap | None:
    """The map to plan with when none is given (None in exact mode).

    Args:
        problem: A :class:`cspace_ompl.problem.Problem` (robot and scene).
        approx: ``"inner"``, ``"outer"`` or ``"exact"``.
        options: The choice (:class:`MapOptions`).
        backend: Distance backend (None: the robot's default).
        distance: An existing exact distance object to certify lazy maps with (its backend wins).

    Raises:
        PlanningError: A lazy covering asked for outer mode (it certifies no OCCUPIED balls).
    """
    if approx == "exact":
        return None
    from .cells import make_certifier

    method = options.method_for(problem.robot.n, approx)
    if method == "grid":
        return cached_grid(problem, options.resolution or DEFAULT_GRID_RESOLUTION, backend,
                           options.progress)
    if method == "covering" and approx == "outer":
        raise PlanningError("a lazy sample covering certifies free balls only (its occupied "
                            "balls are off in lazy use); use method 'tree' for approx 'outer'")
    certifier = make_certifier(problem.robot, problem.scene, "link", backend, distance=distance)
    return map_class(method).lazy(certifier, r_min=options.r_min)


def check_map_matches(cmap: CertifiedMap, robot: Any, scene: Any) -> None:
    """Refuse a map certified for another robot, joint selection or scene.

    Raises:
        MapMismatch: Naming the map (its file when it was loaded from one) and the field.
    """
    check_identity(cmap.identity(), MapIdentity.for_problem(robot, scene), cmap.source)


# ====================================================================== the cache
def cache_dir() -> Path:
    """``$CSPACE_OMPL_CACHE``, else ``~/.cache/cspace_ompl``."""
    env = os.environ.get(CACHE_ENV)
    return Path(env).expanduser() if env else Path.home() / ".cache" / "cspace_ompl"


def cached_map_path(problem: Any, method: str, params: dict[str, Any]) -> Path:
    """Cache path of the map of ``problem`` built by ``method`` with ``params``.

    The name holds the problem name (for people) and a hash of what determines the map: the
    robot's and scene's content hashes, the planning joints, the method and every parameter
    (pass bound and backend in ``params`` too, they change the map).
    """
    from .io import _jsonable

    robot, scene = problem.robot, problem.scene
    key = json.dumps({"robot": robot.content_hash(), "scene": scene.content_hash(),
                      "joints": list(robot.joint_names), "method": method,
                      "params": _jsonable(params)}, sort_keys=True)
    digest = hashlib.sha256(key.encode()).hexdigest()[:16]
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", str(problem.name or robot.name))
    return cache_dir() / f"{name}-{method}-{digest}.npz"


def grid_cache_path(problem: Any, resolution: int, backend: str | None = None) -> Path:
    """Where :func:`cached_grid` keeps the grid of ``problem`` at ``resolution`` cells per joint
    certified with ``backend`` (None: the robot's default), whether or not it is there yet."""
    from ..distance import default_backend_name
    from .grid import UniformGrid

    robot = problem.robot
    backend = backend or default_backend_name(robot)
    params = dict(UniformGrid.build_params(robot, resolution=int(resolution)), bound="link",
                  backend=backend)
    return cached_map_path(problem, "grid", params)


def cached_grid(problem: Any, resolution: int, backend: str | None = None,
                progress: bool = False) -> CertifiedMap:
    """The ``link``-bound uniform grid of ``problem`` at ``resolution`` cells per joint, from the
    cache (:func:`grid_cache_path`) when it is there (an unusable cached file is rebuilt with a
    warning), else built and saved there (a cache that cannot be written is only a warning)."""
    from ..distance import default_backend_name
    from .build import build_map
    from .io import load_map, problem_provenance, save_map

    robot = problem.robot
    backend = backend or default_backend_name(robot)
    path = grid_cache_path(problem, resolution, backend)
    if path.is_file():
        try:
            return load_map(path, problem=problem, backend=backend)
        except CSpaceError as exc:
            log.warning("cached map %s unusable (%s); rebuilding", path, exc)
    cmap = build_map(robot, problem.scene, method="grid", resolution=int(resolution),
                     bound="link", backend=backend, progress=progress)
    try:
        save_map(cmap, path, dict(cmap.provenance or {}, **problem_provenance(problem)))
    except OSError as exc:
        log.warning("could not cache the map at %s (%s)", path, exc)
    return cmap


__all__ = ["CACHE_ENV", "DEFAULT_GRID_RESOLUTION", "LAZY_DEFAULT", "MapOptions", "cache_dir",
           "cached_grid", "cached_map_path", "check_map_matches", "grid_cache_path", "select_map"]
