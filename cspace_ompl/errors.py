"""One exception hierarchy for cspace_ompl.

Every failure a user can cause (bad file, bad field, bad configuration, a map built for something
else) raises a :class:`CSpaceError` subclass. The CLI prints ``error: <message>`` and exits 2.
"""

from __future__ import annotations

from collections.abc import Iterable


class CSpaceError(Exception):
    """Base class of every error cspace_ompl raises on purpose."""


class ConfigError(CSpaceError):
    """A configuration file or value is wrong.

    Args:
        path: The file (or "<argument>") the bad value came from.
        field: The field inside the file, dotted (``obstacles[2].size``), or "" for the whole file.
        why: What is wrong, in a few words.
    """

    def __init__(self, path: str, field: str, why: str) -> None:
        self.path, self.field, self.why = str(path), field, why
        where = f"{self.path}: {field}" if field else self.path
        super().__init__(f"{where}: {why}")


class UnknownRobot(CSpaceError):
    """A robot name that is neither an example-robot-data robot nor a file."""

    def __init__(self, name: str, available: Iterable[str]) -> None:
        self.name, self.available = name, sorted(available)
        super().__init__(
            f"unknown robot {name!r}; valid names: {', '.join(self.available)} "
            "(or a path to a robot YAML or URDF file)"
        )


class ConfigurationError(CSpaceError):
    """A joint configuration has the wrong length, a NaN, or lies outside the joint limits."""


class MapMismatch(CSpaceError):
    """A map was built for another robot, scene, joint selection, bound or tolerance.

    Args:
        what: The field that differs (``scene``, ``planning joints``, ...).
        expected: Its value for the use at hand.
        found: Its value in the map.
        source: The map file (or "map" for one in memory), named first in the message.
    """

    def __init__(self, what: str, expected: str, found: str, source: str = "map") -> None:
        self.what, self.expected, self.found, self.source = what, expected, found, str(source)
        super().__init__(f"{self.source}: built for another {what}: expected {expected}, "
                         f"the map has {found}")


class MapFileError(CSpaceError):
    """A map or cell file is unreadable, truncated, or not in the expected format."""


class PlanningError(CSpaceError):
    """A planning request cannot be served (start or goal in collision, unknown planner, ...)."""
