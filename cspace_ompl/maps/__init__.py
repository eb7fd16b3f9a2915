"""Certified C-space maps: labels, grids (here), trees and coverings, map files, building.

The map classes share the query API of :class:`~cspace_ompl.maps.cells.CertifiedMap`. Trees
(:mod:`cspace_ompl.maps.tree`) and coverings (:mod:`cspace_ompl.maps.covering`) are imported on
first use by :func:`load_map` / :func:`build_map`.
"""

from __future__ import annotations

from .build import build_map, default_map_path, make_certifier
from .cells import CellBatch, Certifier, CertifiedMap, Label, VolumeFractions
from .grid import UniformGrid
from .io import export_cells, load_cells, load_map, provenance_for, save_map

__all__ = ["CellBatch", "CertifiedMap", "Certifier", "Label", "UniformGrid", "VolumeFractions",
           "build_map", "default_map_path", "export_cells", "load_cells", "load_map",
           "make_certifier", "provenance_for", "save_map"]
