"""cspace_ompl: certified configuration-space approximations as drop-in OMPL validity layers.

The pipeline, one module per step::

    robot (robot.py) + scene (scene.py)  ->  exact distance (distance/)
      ->  displacement bounds (bounds.py)  ->  certified cells (maps/)
      ->  OMPL adapters (ompl/)  ->  planning and verification (planning.py), CLI (cli.py)
"""

from __future__ import annotations

__version__ = "0.1.0"

from .errors import (
    ConfigError,
    ConfigurationError,
    CSpaceError,
    MapFileError,
    MapMismatch,
    PlanningError,
    UnknownRobot,
)
from .robot import Robot, load_robot
from .scene import Obstacle, Scene

__all__ = ["CSpaceError", "ConfigError", "ConfigurationError", "MapFileError", "MapMismatch",
           "Obstacle", "PlanningError", "Robot", "Scene", "UnknownRobot", "__version__",
           "load_problem", "load_robot", "load_scene"]


def __getattr__(name: str):
    # Lazy re-exports: these modules are written by separate steps of the pipeline.
    if name == "load_scene":
        from .scene import load_scene

        return load_scene
    if name in ("load_problem", "load_mbm_problem", "Problem"):
        from . import problem

        return getattr(problem, name)
    raise AttributeError(name)
