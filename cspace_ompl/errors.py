"""One exception hierarchy for cspace_ompl.

Every failure a user can cause (bad file, bad field, bad configuration, a map built for something
else) raises a :class:`CSpaceError` subclass. The CLI prints ``error: <message>`` and exits 2.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class CSpaceError(Exception):
    """Base class of every error cspace_ompl raises on purpose."""


#: Longest ``why`` [characters] a :class:`ConfigError` keeps; longer texts (a 2 MB value echoed
#: back, a parser's report) are cut with an ellipsis. Long enough for a list of valid names
#: (example-robot-data's 72 robots take some 840 characters).
MAX_WHY = 1000
#: Longest ``path`` and ``field`` [characters] a :class:`ConfigError` keeps.
MAX_WHERE = 200


def one_line(text: object, limit: int) -> str:
    """``text`` as one line (every run of whitespace, newlines included, becomes one space), cut
    to at most ``limit`` characters with a trailing ellipsis."""
    s = " ".join(str(text).split())
    return s if len(s) <= limit else s[:limit - 1] + "\u2026"


class ConfigError(CSpaceError):
    """A configuration file or value is wrong.

    The message is ``<path>: <field>: <why>`` on one line, each part bounded in length (see
    :func:`one_line`), so the CLI's ``error:`` line stays one readable line whatever was read.

    Args:
        path: The file (or "<argument>") the bad value came from.
        field: The field inside the file, dotted (``obstacles[2].size``), or "" for the whole file.
        why: What is wrong, in a few words.
    """

    def __init__(self, path: str, field: str, why: str) -> None:
        self.path = one_line(path, MAX_WHERE)
        self.field = one_line(field, MAX_WHERE)
        self.why = one_line(why, MAX_WHY)
        where = f"{self.path}: {self.field}" if self.field else self.path
        super().__init__(f"{where}: {self.why}")


class UnknownRobot(CSpaceError):
    """A robot name that is neither an example-robot-data robot nor a file."""

    def __init__(self, name: str, available: Iterable[str]) -> None:
        self.name, self.available = name, sorted(available)
        close = difflib.get_close_matches(one_line(name, 100), self.available, n=3)
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        super().__init__(
            f"unknown robot {one_line(repr(name), MAX_WHERE)}{hint}; valid names: "
            f"{', '.join(self.available)} (or a path to a robot YAML or URDF file)"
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


class ClusterError(CSpaceError):
    """A Dask cluster cannot serve a parallel build or sweep (no scheduler at the address, a
    worker that cannot rebuild the problem, a worker with another cspace_ompl).

    Args:
        where: What failed: ``Dask scheduler tcp://host:8786``, ``local Dask cluster``, ``Dask
            worker``.
        why: What went wrong, in a few words.
    """

    def __init__(self, where: str, why: str) -> None:
        self.where, self.why = one_line(where, MAX_WHERE), one_line(why, MAX_WHY)
        super().__init__(f"{self.where}: {self.why}")

    def __reduce__(self):
        # Raised on a worker, it is pickled back to the client: rebuild from both fields.
        return type(self), (self.where, self.why)


class SchedulerUnreachable(ClusterError):
    """No Dask scheduler answers at the address given (``--scheduler``)."""


class OpenMeshWarning(UserWarning):
    """A mesh obstacle is open (not watertight): a thin shell with no inside."""
