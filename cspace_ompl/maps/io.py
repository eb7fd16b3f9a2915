"""Map files (.npz, no pickles) and the published cell format.

A *map file* holds everything :meth:`to_arrays` of a map returns (numeric and unicode arrays only,
including unfinished build work so a build can resume), plus

* ``provenance``: a 0-d unicode array holding a JSON object (:func:`provenance_for`): robot name
  and content hash, scene hash, planning joints, fixed joint values, bound, backend, method
  parameters, library versions, creation time, and ``complete`` (False for build checkpoints);
* ``format_version``: 0-d int64, currently :data:`FORMAT_VERSION`;
* ``kind``: 0-d unicode, a name of :mod:`cspace_ompl.maps.registry` (``"grid"``, ``"tree"``,
  ``"covering"``; files written by 0.1.0 call coverings ``"samples"``, still read).

Files are read with ``np.load(..., allow_pickle=False)``: loading a map never executes code, and a
file holding an object array is refused. Files are written atomically (a temporary file in the
same directory, flushed and fsynced, then ``os.replace``), so a crash mid-write never leaves a
partial map under the final name. The format is documented in ``docs/map_format.md``.

A *cell file* (:func:`export_cells`) is the published, map-kind-independent format: ``lower``
(m, n) float64, ``upper`` (m, n) float64, ``label`` (m,) uint8 (0 = UNKNOWN, 1 = FREE,
2 = OCCUPIED) and ``joint_names`` (n,) unicode.
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, CSpaceError, MapFileError, MapMismatch
from ..io_util import atomic_save_npz
from ..versions import library_versions
from .base import CertifiedMap, MapIdentity, check_identity
from .registry import map_class

logger = logging.getLogger(__name__)

#: Version of the map-file layout written by :func:`save_map`.
FORMAT_VERSION = 1

#: Version of the cell-file layout written by :func:`export_cells`.
CELLS_FORMAT = "cspace_ompl.cells/1"

_RESERVED = ("provenance", "format_version", "kind")


# ============================================================================ provenance
def _jsonable(value: Any) -> Any:
    """Plain JSON values from numpy scalars/arrays, tuples, paths (for method parameters)."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return repr(value)


def provenance_for(robot, scene, method: str, params: dict, bound: str,
                   backend: str | None) -> dict:
    """What produced a map: inputs' content hashes, parameters and library versions.

    Args:
        robot: The robot (its ``content_hash()`` covers the model, planning joints and fixed values).
        scene: The scene (``content_hash()`` of the obstacle geometry).
        method: The map kind (:mod:`cspace_ompl.maps.registry`).
        params: The method's parameters (JSON-able after numpy conversion).
        bound: Displacement bound kind.
        backend: Distance backend name (None: the robot's default backend).

    Returns:
        A JSON-able dict; :func:`load_map` checks ``robot_hash``, ``scene_hash``, ``joints`` and
        ``bound`` (:class:`~cspace_ompl.maps.base.MapIdentity`).
    """
    from ..distance import default_backend_name

    return {
        "robot": robot.name,
        "robot_hash": robot.content_hash(),
        "scene_hash": scene.content_hash(),
        "scene_source": scene.source,
        "joints": list(robot.joint_names),
        "q_fixed": [float(x) for x in np.asarray(robot.q_fixed, dtype=np.float64)],
        "bound": bound,
        "backend": backend or default_backend_name(robot),
        "method": method,
        "params": _jsonable(params),
        "versions": library_versions(),
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "complete": True,
    }


# ============================================================================ atomic writes
def _atomic_savez(path: Path, arrays: dict[str, np.ndarray], compress: bool) -> None:
    """Write ``arrays`` to ``path`` as .npz through a temporary file + ``os.replace``."""
    atomic_save_npz(Path(path), compress=compress, **arrays)


def _check_plain(name: str, arr: np.ndarray) -> np.ndarray:
    arr = np.asarray(arr)
    if arr.dtype.kind not in "biufU":
        raise MapFileError(f"map array {name!r} has dtype {arr.dtype}; only numeric and unicode "
                           "arrays may be stored")
    return arr


def save_map(map: CertifiedMap, path: str | Path, provenance: dict, *, compress: bool = True) -> Path:
    """Write a map (or a partial build) to an .npz file atomically.

    Args:
        map: Any :class:`CertifiedMap` with ``kind`` and ``to_arrays()``.
        path: Destination (written exactly as named; ``.npz`` is conventional).
        provenance: From :func:`provenance_for` (stored as JSON).
        compress: Deflate the arrays (smaller files; off for frequent build checkpoints).

    Returns:
        The path written.
    """
    arrays = dict(map.to_arrays())
    for key in ("provenance", "format_version"):
        if key in arrays:
            raise MapFileError(f"map arrays may not use the reserved name {key!r}")
    if "kind" in arrays and str(arrays["kind"]) != map.kind:
        raise MapFileError(f"map arrays say kind {str(arrays['kind'])!r}, the map is {map.kind!r}")
    out = {k: _check_plain(k, v) for k, v in arrays.items()}
    out["kind"] = np.array(map.kind)
    out["provenance"] = np.array(json.dumps(_jsonable(provenance), sort_keys=True))
    out["format_version"] = np.array(FORMAT_VERSION, dtype=np.int64)
    _atomic_savez(Path(path), out, compress)
    return Path(path)


# ============================================================================ reading
def read_arrays(path: str | Path) -> dict[str, np.ndarray]:
    """Every array of an .npz file, read eagerly and without pickles.

    Raises:
        MapFileError: missing, truncated or corrupt file, a non-npz file, or an object array.
    """
    path = Path(path)
    if not path.is_file():
        raise MapFileError(f"{path}: map file not found")
    try:
        npz = np.load(path, allow_pickle=False)
        if not isinstance(npz, np.lib.npyio.NpzFile):
            raise MapFileError(f"{path}: not an .npz map file (a single array)")
        with npz:
            return {k: npz[k] for k in npz.files}
    except MapFileError:
        raise
    except ValueError as exc:
        if "pickle" in str(exc).lower() or "object" in str(exc).lower():
            raise MapFileError(f"{path}: the file contains a pickled object array; map files hold "
                               "only numeric and unicode arrays and are never unpickled") from exc
        raise MapFileError(f"{path}: corrupt map file ({exc})") from exc
    except (zipfile.BadZipFile, EOFError, OSError, KeyError) as exc:
        raise MapFileError(f"{path}: truncated or corrupt map file ({type(exc).__name__}: {exc})") from exc


def read_provenance(arrays: dict[str, np.ndarray], path: str | Path = "<map>") -> dict:
    """The provenance JSON of a map file's arrays (checks the format version)."""
    if "format_version" not in arrays or "provenance" not in arrays or "kind" not in arrays:
        raise MapFileError(f"{path}: not a cspace_ompl map file (no format_version / provenance / kind)")
    version = int(arrays["format_version"])
    if version != FORMAT_VERSION:
        raise MapFileError(f"{path}: map format version {version}; this cspace_ompl reads version "
                           f"{FORMAT_VERSION}")
    try:
        prov = json.loads(str(arrays["provenance"]))
    except json.JSONDecodeError as exc:
        raise MapFileError(f"{path}: provenance is not valid JSON ({exc})") from exc
    if not isinstance(prov, dict):
        raise MapFileError(f"{path}: provenance is not a JSON object")
    return prov


def load_map(path: str | Path, problem=None, robot=None, scene=None,
             backend: str | None = None) -> CertifiedMap:
    """Load a map file for a robot and scene, refusing one built for anything else.

    Args:
        path: The .npz map file.
        problem: A problem (its ``robot`` and ``scene`` are used), or None.
        robot, scene: The robot and scene when no problem is given (they override the problem's).
            With neither, the problem file recorded in the provenance (key ``problem``, as the
            CLI stores it) is loaded, and the hash checks still apply.
        backend: Distance backend of the rebuilt certifier (further or lazy refinement);
            default: the one stored in the map's provenance (the one it was built with).

    Returns:
        The map; its ``provenance`` attribute holds the stored provenance dict.

    Raises:
        MapFileError: unreadable, truncated or corrupt file, pickled content, unknown kind.
        MapMismatch: the map was built for another robot, joint selection or scene.
    """
    from ..distance import BACKENDS
    from .cells import make_certifier

    if problem is not None:
        robot = robot if robot is not None else problem.robot
        scene = scene if scene is not None else problem.scene
    arrays = read_arrays(path)
    prov = read_provenance(arrays, path)
    if robot is None or scene is None:
        recorded = _recorded_problem(prov, path)
        robot = robot if robot is not None else recorded.robot
        scene = scene if scene is not None else recorded.scene
    check_identity(MapIdentity.from_provenance(prov), MapIdentity.for_problem(robot, scene),
                   str(path))
    kind = str(arrays["kind"])
    try:
        cls = map_class(kind)
    except ConfigError as exc:
        raise MapFileError(f"{path}: {exc.why}") from exc
    arrays["kind"] = np.array(cls.kind)  # a legacy kind name becomes today's
    arrays.pop("provenance")
    arrays.pop("format_version")
    bound_kind = str(arrays["bound_kind"]) if "bound_kind" in arrays else prov.get("bound", "link")
    backend = backend or prov.get("backend")
    if backend not in BACKENDS:
        logger.warning("%s: stored backend %r unknown; using the robot's default", path, backend)
        backend = None
    certifier = make_certifier(robot, scene, bound_kind, backend)
    try:
        m = cls.from_arrays(arrays, certifier)
    except MapMismatch as exc:
        raise MapMismatch(exc.what, exc.expected, exc.found, source=str(path)) from exc
    except MapFileError:
        raise
    except (KeyError, ValueError, TypeError, IndexError) as exc:
        raise MapFileError(f"{path}: inconsistent {kind} map ({type(exc).__name__}: {exc})") from exc
    m.provenance = prov
    m.source = str(path)
    return m


def _recorded_problem(prov: dict, path):
    """The problem named in a map's provenance (``problem``: a problem file path)."""
    source = prov.get("problem")
    if not source:
        raise MapFileError(f"{path}: the map records no problem file; pass the problem (or the robot "
                           "and the scene) it was built for")
    from ..problem import load_problem

    try:
        return load_problem(source)
    except CSpaceError as exc:
        raise MapFileError(f"{path}: cannot load the problem {source!r} the map was built for "
                           f"({exc}); pass the problem explicitly") from exc


# ============================================================================ cell files
def export_cells(map: CertifiedMap, path: str | Path) -> Path:
    """Write the map's cells in the published cell format (see the module docstring).

    Returns:
        The path written.
    """
    lower, upper, label = map.leaves()
    lower = np.ascontiguousarray(lower, dtype=np.float64)
    upper = np.ascontiguousarray(upper, dtype=np.float64)
    label = np.ascontiguousarray(label, dtype=np.uint8)
    if lower.ndim != 2 or upper.shape != lower.shape or label.shape != (lower.shape[0],):
        raise MapFileError(f"leaves() returned inconsistent shapes {lower.shape}, {upper.shape}, "
                           f"{label.shape}")
    arrays = {"lower": lower, "upper": upper, "label": label,
              "joint_names": np.array(map.robot.joint_names, dtype=np.str_),
              "format": np.array(CELLS_FORMAT)}
    _atomic_savez(Path(path), arrays, compress=True)
    return Path(path)


def load_cells(path: str | Path) -> dict[str, np.ndarray]:
    """Read a cell file written by :func:`export_cells` (validated; no pickles)."""
    arrays = read_arrays(path)
    for key in ("lower", "upper", "label", "joint_names"):
        if key not in arrays:
            raise MapFileError(f"{path}: not a cell file (no {key!r} array)")
    lo, hi, lab = arrays["lower"], arrays["upper"], arrays["label"]
    if (lo.dtype != np.float64 or hi.dtype != np.float64 or lab.dtype != np.uint8 or lo.ndim != 2
            or hi.shape != lo.shape or lab.shape != (lo.shape[0],)
            or arrays["joint_names"].shape != (lo.shape[1],)):
        raise MapFileError(f"{path}: cell arrays have inconsistent shapes or dtypes")
    return arrays


__all__ = ["CELLS_FORMAT", "FORMAT_VERSION", "export_cells", "library_versions", "load_cells",
           "load_map", "provenance_for", "read_arrays", "read_provenance", "save_map"]
