"""The map kinds, listed once: map files, builds, planning and the CLI's choices read this table.

Each kind is a :class:`~cspace_ompl.maps.base.CertifiedMap` subclass whose class attribute
``kind`` is its one name (in files, provenance, the CLI's ``--method`` and ``plan(method=...)``).
"""

from __future__ import annotations

from ..errors import ConfigError
from .base import CertifiedMap
from .covering import SampleCovering
from .grid import UniformGrid
from .tree import CellTree

#: Every map kind by name, in the order the CLI lists them.
MAP_KINDS: dict[str, type[CertifiedMap]] = {cls.kind: cls for cls in (UniformGrid, CellTree,
                                                                       SampleCovering)}

#: Kind names that files written by cspace_ompl 0.1.0 (map format 1) used, and their kind now.
LEGACY_KINDS = {"samples": SampleCovering.kind}


def map_kinds() -> tuple[str, ...]:
    """The names of every map kind."""
    return tuple(MAP_KINDS)


def map_class(kind: str) -> type[CertifiedMap]:
    """The class of map kind ``kind`` (a legacy name from an old file is accepted).

    Raises:
        ConfigError: Unknown kind (field ``method``).
    """
    cls = MAP_KINDS.get(LEGACY_KINDS.get(kind, kind))
    if cls is None:
        raise ConfigError("<argument>", "method",
                          f"unknown map kind {kind!r}; valid: {', '.join(MAP_KINDS)}")
    return cls


__all__ = ["LEGACY_KINDS", "MAP_KINDS", "map_class", "map_kinds"]
