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
import hashlib
import json
import logging
import math
import zipfile
import zlib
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
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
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
    provenance = dict(provenance, arrays_sha256=arrays_digest(out))
    out["provenance"] = np.array(json.dumps(_jsonable(provenance), sort_keys=True))
    out["format_version"] = np.array(FORMAT_VERSION, dtype=np.int64)
    _atomic_savez(Path(path), out, compress)
    return Path(path)


def arrays_digest(arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 (hex) of a map file's arrays other than ``provenance`` and ``format_version``:
    names, dtypes, shapes and bytes, in name order. :func:`save_map` records it in the
    provenance (``arrays_sha256``) and :func:`load_map` recomputes it, so a file whose arrays
    were changed after it was written (by a bug, an edit, or damage the zip's CRC-32 missed)
    is refused instead of trusted: its labels are certificates."""
    h = hashlib.sha256()
    for key in sorted(k for k in arrays if k not in ("provenance", "format_version")):
        a = np.ascontiguousarray(arrays[key])
        h.update(f"{key}:{a.dtype.str}:{a.shape}:".encode())
        h.update(a.tobytes())
    return h.hexdigest()


# ============================================================================ reading
#: Largest ratio of a member's size to its compressed size that deflate can produce (1032:1,
#: with slack): a zip directory claiming more lies, and nothing is allocated for it.
_MAX_DEFLATE_RATIO = 1100

#: Longest .npy header [bytes] read (numpy's own default limit).
_MAX_HEADER = 10000


def _member_header(zf: zipfile.ZipFile, info: zipfile.ZipInfo, path: Path, disk_size: int
                   ) -> None:
    """Check one .npz member before anything is allocated for it.

    The member's size in the zip directory must be possible for its compressed size on disk
    (deflate expands at most :data:`_MAX_DEFLATE_RATIO` times), and the array its .npy header
    announces (shape x item size) must fill exactly the member after the header. So a header
    claiming an absurd shape, or a directory claiming an absurd size, is refused having read
    only the header; reading the data later can allocate at most what the directory promises,
    which is bounded by the file's size on disk.

    Raises:
        MapFileError: naming the file and the array.
    """
    name = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
    where = f"{path}: {name}"
    if not info.filename.endswith(".npy"):
        raise MapFileError(f"{where}: not an .npy array (an .npz map file holds only arrays)")
    if info.compress_size > disk_size:
        raise MapFileError(f"{where}: the zip directory claims {info.compress_size} compressed "
                           f"bytes in a {disk_size}-byte file")
    ratio = 1 if info.compress_type == zipfile.ZIP_STORED else _MAX_DEFLATE_RATIO
    if info.file_size > ratio * info.compress_size + 1024:
        raise MapFileError(f"{where}: the zip directory claims {info.file_size} bytes from "
                           f"{info.compress_size} compressed bytes (impossible: damaged file)")
    with zf.open(info) as f:
        major, _minor = np.lib.format.read_magic(f)
        read_header = (np.lib.format.read_array_header_1_0 if major == 1
                       else np.lib.format.read_array_header_2_0)
        shape, _fortran, dtype = read_header(f, max_header_size=_MAX_HEADER)
        offset = f.tell()
    if dtype.hasobject:
        raise MapFileError(f"{where}: the file contains a pickled object array; map files hold "
                           "only numeric and unicode arrays and are never unpickled")
    count = math.prod(int(d) for d in shape)
    if count * dtype.itemsize != info.file_size - offset:
        raise MapFileError(f"{where}: the header announces shape {tuple(shape)} of {dtype} "
                           f"({count * dtype.itemsize} bytes), the file holds "
                           f"{info.file_size - offset} (damaged file)")


def read_arrays(path: str | Path) -> dict[str, np.ndarray]:
    """Every array of an .npz file, read eagerly and without pickles.

    Every member is checked before it is read (:func:`_member_header`: sizes in the zip
    directory and the .npy header against the file's size), so a damaged or hostile file never
    makes this allocate more than about :data:`_MAX_DEFLATE_RATIO` times its size on disk. Bit
    flips in the data are caught by the zip's CRC-32 check (or by the decompressor).

    Raises:
        MapFileError: missing, truncated or corrupt file, a non-npz file, an array whose header
            disagrees with its size, or an object array; the message names the file (and the
            array).
    """
    path = Path(path)
    if not path.is_file():
        what = "is a directory, not a map file" if path.is_dir() else "map file not found"
        raise MapFileError(f"{path}: {what}")
    member = ""
    try:
        disk_size = path.stat().st_size
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
            for info in infos:
                member = info.filename
                _member_header(zf, info, path, disk_size)
            out = {}
            for info in infos:
                member = info.filename
                with zf.open(info) as f:
                    out[info.filename[:-4]] = np.lib.format.read_array(
                        f, allow_pickle=False, max_header_size=_MAX_HEADER)
                    f.read()  # to the end of the member: the zip checks its CRC-32 there
            return out
    except MapFileError:
        raise
    except (zipfile.BadZipFile, ValueError, EOFError, OSError, KeyError, zlib.error,
            NotImplementedError, UnicodeDecodeError, SyntaxError, OverflowError) as exc:
        where = f"{path}: {member[:-4] if member.endswith('.npy') else member}" if member \
            else f"{path}"
        what = "damaged data" if member else "not an .npz map file, or a damaged one"
        raise MapFileError(f"{where}: {what} ({type(exc).__name__}: {exc})") from exc


def _scalar(arrays: dict[str, np.ndarray], key: str, kind: str, path: str | Path) -> Any:
    """The 0-d array ``arrays[key]`` as a Python int (``kind`` "i") or str ("U")."""
    a = arrays[key]
    if a.shape != () or (kind == "i" and a.dtype.kind not in "iu") or (
            kind == "U" and a.dtype.kind != "U"):
        want = "an integer" if kind == "i" else "a string"
        raise MapFileError(f"{path}: {key}: expected {want} (a 0-d array), got shape {a.shape} "
                           f"of {a.dtype}")
    return int(a) if kind == "i" else str(a)


def read_provenance(arrays: dict[str, np.ndarray], path: str | Path = "<map>") -> dict:
    """The provenance JSON of a map file's arrays (checks the format version and the kind).

    Raises:
        MapFileError: ``path: field: why`` for a missing, malformed or unsupported
            ``format_version``, ``kind`` or ``provenance``.
    """
    for key in _RESERVED:
        if key not in arrays:
            raise MapFileError(f"{path}: {key}: missing; not a cspace_ompl map file (it needs "
                               "format_version, provenance and kind)")
    version = _scalar(arrays, "format_version", "i", path)
    if version != FORMAT_VERSION:
        raise MapFileError(f"{path}: format_version: map format version {version}; this "
                           f"cspace_ompl reads version {FORMAT_VERSION}")
    _scalar(arrays, "kind", "U", path)
    try:
        prov = json.loads(_scalar(arrays, "provenance", "U", path))
    except json.JSONDecodeError as exc:
        raise MapFileError(f"{path}: provenance: not valid JSON ({exc})") from exc
    if not isinstance(prov, dict):
        raise MapFileError(f"{path}: provenance: not a JSON object")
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
    recorded = prov.get("arrays_sha256")
    if recorded is not None and recorded != arrays_digest(arrays):
        raise MapFileError(f"{path}: arrays_sha256: the arrays differ from those the map was "
                           "saved with (the file was changed after it was written)")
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
    try:
        certifier = make_certifier(robot, scene, bound_kind, backend)
    except ConfigError as exc:
        raise MapFileError(f"{path}: bound_kind: {exc.why}") from exc
    try:
        m = cls.from_arrays(arrays, certifier)
    except MapMismatch as exc:
        raise MapMismatch(exc.what, exc.expected, exc.found, source=str(path)) from exc
    except MapFileError as exc:
        if str(exc).startswith(f"{path}: "):
            raise
        raise MapFileError(f"{path}: {exc}") from exc
    except ConfigError as exc:
        raise MapFileError(f"{path}: {exc.field}: {exc.why}") from exc
    except (KeyError, ValueError, TypeError, IndexError) as exc:
        raise MapFileError(f"{path}: inconsistent {kind} map ({type(exc).__name__}: {exc})") from exc
    m.provenance = prov
    m.source = str(path)
    return m


def problem_provenance(problem, robot: str | None = None) -> dict:
    """The provenance keys that let a map find its problem again from any folder.

    Args:
        problem: The :class:`cspace_ompl.problem.Problem` the map was built for.
        robot: The robot given in place of the problem file's (a MotionBenchMaker request's
            ``--robot``), or None.

    Returns:
        ``problem``: the problem file's absolute path; ``problem_hash``: its content hash (robot
        and scene, so a moved or edited file is noticed); ``problem_robot``: ``robot``.
    """
    source = problem.source
    return {"problem": str(Path(source).resolve()) if source else None,
            "problem_hash": problem.content_hash(), "problem_robot": robot}


def _recorded_problem(prov: dict, path):
    """The problem named in a map's provenance (``problem``: a problem file path, absolute since
    :func:`problem_provenance`; a relative one from older files is tried from the current folder,
    then from the map's)."""
    source = prov.get("problem")
    if not source or not isinstance(source, str):
        raise MapFileError(f"{path}: problem: the map records no problem file; pass the problem "
                           "(or the robot and the scene) it was built for")
    from ..problem import load_problem

    candidates = [Path(source)]
    if not Path(source).is_absolute():
        candidates.append(Path(path).resolve().parent / source)
    found = next((c for c in candidates if c.is_file()), candidates[0])
    robot = prov.get("problem_robot")
    try:
        return load_problem(found, robot=robot if isinstance(robot, str) else None)
    except CSpaceError as exc:
        raise MapFileError(f"{path}: problem: cannot load the problem {source!r} the map was "
                           f"built for ({exc}); pass the problem explicitly") from exc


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


__all__ = ["CELLS_FORMAT", "FORMAT_VERSION", "arrays_digest", "export_cells", "library_versions",
           "load_cells", "load_map", "problem_provenance", "provenance_for", "read_arrays",
           "read_provenance", "save_map"]
