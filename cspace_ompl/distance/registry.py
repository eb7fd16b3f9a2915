"""Backend registry: ``make_backend("coal" | "fcl" | "planar", robot, scene)``."""

from __future__ import annotations

from ..errors import ConfigError
from ..robot import Robot
from ..scene import Scene
from .base import DistanceBackend

BACKENDS = ("coal", "fcl", "planar")


def default_backend_name(robot: Robot) -> str:
    """``planar`` for planar robots (exact and vectorised), else ``coal``."""
    return "planar" if robot.planar is not None else "coal"


def make_backend(name: str | None, robot: Robot, scene: Scene) -> DistanceBackend:
    """Build the named backend (None: :func:`default_backend_name`)."""
    name = name or default_backend_name(robot)
    if name == "coal":
        from .coal_ import CoalBackend

        return CoalBackend(robot, scene)
    if name == "fcl":
        from .fcl_ import FclBackend

        return FclBackend(robot, scene)
    if name == "planar":
        from .planar import PlanarBackend

        return PlanarBackend(robot, scene)
    raise ConfigError("<argument>", "backend", f"unknown backend {name!r}; valid: {', '.join(BACKENDS)}")
