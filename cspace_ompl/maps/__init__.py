"""Certified C-space maps: the map contract, its kinds, map files, building and selection.

* :mod:`.cells`: labels and the certifier (one distance query -> a certified box label);
* :mod:`.base`: :class:`CertifiedMap`, the contract every kind fulfils, and map identity;
* :mod:`.grid`, :mod:`.tree`, :mod:`.covering`: the kinds, listed once in :mod:`.registry`;
* :mod:`.io`: map files and the published cell format; :mod:`.build`: resumable builds;
* :mod:`.selection`: the default map of a problem, the map cache, the fit check.
"""

from __future__ import annotations

from .base import CertifiedMap, MapIdentity, check_identity
from .build import build_map
from .cells import CellBatch, Certifier, Label, VolumeFractions, make_certifier
from .covering import SampleCovering
from .grid import UniformGrid
from .io import export_cells, load_cells, load_map, provenance_for, save_map
from .registry import MAP_KINDS, map_class, map_kinds
from .selection import MapOptions, cache_dir, cached_map_path, check_map_matches, select_map
from .tree import CellTree

__all__ = ["CellBatch", "CellTree", "CertifiedMap", "Certifier", "Label", "MAP_KINDS",
           "MapIdentity", "MapOptions", "SampleCovering", "UniformGrid", "VolumeFractions",
           "build_map", "cache_dir", "cached_map_path", "check_identity", "check_map_matches",
           "export_cells", "load_cells", "load_map", "make_certifier", "map_class", "map_kinds",
           "provenance_for", "save_map", "select_map"]
