"""The contract every certified map kind fulfils, and what a map was certified for.

:class:`CertifiedMap` holds everything the rest of cspace_ompl uses of a map (queries, segment
walks, building, lazy refinement, persistence, identity), so callers never probe a map with
``getattr``. The kinds (:class:`~cspace_ompl.maps.grid.UniformGrid`,
:class:`~cspace_ompl.maps.tree.CellTree`, :class:`~cspace_ompl.maps.covering.SampleCovering`) are
listed once, in :mod:`cspace_ompl.maps.registry`.

A map's labels are certificates about one robot, one scene, one displacement bound and one backend
tolerance: :class:`MapIdentity` records them and :func:`check_identity` is the one check that a
map (in memory, in a file's provenance or in its arrays) is used for what it was built for.
"""

from __future__ import annotations

import hashlib
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..errors import MapFileError, MapMismatch
from .cells import Certifier, Label, VolumeFractions

_FREE, _OCCUPIED = int(Label.FREE), int(Label.OCCUPIED)


# ====================================================================== identity
@dataclass(frozen=True)
class MapIdentity:
    """What a map was certified for. A field is None where the source does not record it.

    Attributes:
        robot: Robot name (for messages; never compared).
        robot_hash: ``Robot.content_hash()``: model, planning joints, fixed values, self pairs.
        scene_hash: ``Scene.content_hash()`` of the obstacles.
        joints: The planning joints, in order.
        bound: Displacement bound kind (``global`` / ``joint`` / ``link``).
        backend: Distance backend name that certified the map (recorded, not compared).
        tolerance: Its tolerance [m], subtracted by the certificates (recorded, not compared).
    """

    robot: str | None = None
    robot_hash: str | None = None
    scene_hash: str | None = None
    joints: tuple[str, ...] | None = None
    bound: str | None = None
    backend: str | None = None
    tolerance: float | None = None

    @classmethod
    def of(cls, certifier: Certifier) -> MapIdentity:
        """The identity of the maps a certifier certifies."""
        robot, dist = certifier.robot, certifier.distance
        return cls(robot.name, robot.content_hash(), dist.scene.content_hash(),
                   tuple(robot.joint_names), certifier.bound.kind, dist.name, float(certifier.tol))

    @classmethod
    def for_problem(cls, robot, scene) -> MapIdentity:
        """The identity a map must have to be used for this robot and scene (any bound, any
        tolerance)."""
        return cls(robot.name, robot.content_hash(), scene.content_hash(), tuple(robot.joint_names))

    @classmethod
    def from_provenance(cls, prov: Mapping[str, Any]) -> MapIdentity:
        """The identity recorded in a map file's provenance (:func:`~.io.provenance_for`)."""
        joints = prov.get("joints")
        return cls(_str(prov.get("robot")), _str(prov.get("robot_hash")),
                   _str(prov.get("scene_hash")),
                   tuple(str(j) for j in joints) if isinstance(joints, list) else None,
                   _str(prov.get("bound")), _str(prov.get("backend")), None)

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray]) -> MapIdentity:
        """The identity stored in a map's arrays (:meth:`to_arrays`; absent fields are None)."""
        def get(key: str) -> str | None:
            return str(arrays[key]) if key in arrays else None

        tol = float(arrays["tolerance"]) if "tolerance" in arrays else None
        joints = tuple(str(j) for j in np.asarray(arrays["joint_names"]).tolist()) \
            if "joint_names" in arrays else None
        return cls(None, get("robot_hash"), get("scene_hash"), joints, get("bound_kind"),
                   get("backend"), tol)

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The fields a map stores with its arrays (hashes, bound, backend, tolerance)."""
        return {"robot_hash": np.array(self.robot_hash), "scene_hash": np.array(self.scene_hash),
                "bound_kind": np.array(self.bound), "backend": np.array(self.backend),
                "tolerance": np.array(float(self.tolerance if self.tolerance is not None else 0.0))}


def _str(v: Any) -> str | None:
    return None if v is None else str(v)


def check_identity(found: MapIdentity, expected: MapIdentity, source: str = "map") -> None:
    """Refuse a map certified for something else.

    A map's labels are certificates about the robot, scene and bound it was built for; used for
    another problem they certify nothing (a map of an empty scene calls everything FREE).
    Compared, wherever both sides record them: the planning joints, the robot's content hash,
    the scene's content hash and the bound kind. The backend and its tolerance are not compared:
    every stored label was proved by the backend that computed it, with that backend's own error
    bound subtracted, so it holds whichever backend later reads the map or refines it (new cells
    are certified with the new backend's own tolerance).

    Args:
        found: What the map records.
        expected: What it is about to be used for.
        source: The map (a file name, or "map"), named in the message.

    Raises:
        MapMismatch: The first field that differs, with both values.
    """
    def differs(name: str) -> bool:
        a, b = getattr(found, name), getattr(expected, name)
        return a is not None and b is not None and a != b

    if differs("joints"):
        raise MapMismatch("planning joints", ", ".join(expected.joints or ()),
                          ", ".join(found.joints or ()), source=source)
    if differs("robot_hash"):
        raise MapMismatch("robot", f"{expected.robot} ({expected.robot_hash})",
                          f"{found.robot or 'a robot'} ({found.robot_hash})", source=source)
    if differs("scene_hash"):
        raise MapMismatch("scene", str(expected.scene_hash), str(found.scene_hash), source=source)
    if differs("bound"):
        raise MapMismatch("bound", str(expected.bound), str(found.bound), source=source)


def require(arrays: Mapping[str, np.ndarray], key: str) -> np.ndarray:
    """``arrays[key]``, or :class:`MapFileError` naming the missing field."""
    if key not in arrays:
        raise MapFileError(f"map arrays lack the field {key!r}")
    return np.asarray(arrays[key])


# ====================================================================== the contract
class CertifiedMap(ABC):
    """The query, build and storage API shared by grids, trees and coverings.

    Configurations are planning coordinates (n,) or (m, n); continuous joints are wrapped into
    [-pi, pi) before lookup. A configuration outside the map's box is UNKNOWN.

    Attributes:
        kind: Registry name of the map kind (:mod:`cspace_ompl.maps.registry`); also the ``kind``
            stored in map files.
        robot: The robot the map is for.
        certifier: Exact distance + displacement bound that certify its cells.
        lower, upper: The planning box (n,) [rad or m].
        bound_kind: ``"global"``, ``"joint"`` or ``"link"``.
        refining: True when lookups and walks refine the map where they find nothing certified
            (lazy use); a refining map spends distance queries while it is used.
        provenance: What produced the map (:func:`~cspace_ompl.maps.io.provenance_for`), set by
            :func:`~cspace_ompl.maps.build.build_map` and :func:`~cspace_ompl.maps.io.load_map`.
        source: Where the map came from, for messages: its file (set by ``load_map``) or "map".
        deadline: ``time.monotonic()`` value after which a refining map stops refining: its
            lookups and walks then answer with what is already certified (UNKNOWN elsewhere),
            which is sound and keeps a planner's time limit (set by ``plan``); None: no limit.
    """

    kind: ClassVar[str] = ""
    robot: Any
    certifier: Certifier
    lower: np.ndarray
    upper: np.ndarray
    bound_kind: str
    refining: bool = False
    provenance: dict | None = None
    source: str = "map"
    deadline: float | None = None

    def may_refine(self) -> bool:
        """False once :attr:`deadline` has passed."""
        return self.deadline is None or time.monotonic() < self.deadline

    # ------------------------------------------------------------------ construction
    @classmethod
    @abstractmethod
    def build_params(cls, robot, *, resolution=None, r_min: float | None = None,
                     samples: int | None = None, budget: int | None = None,
                     seed: int = 0) -> dict[str, Any]:
        """The parameters that define a build of this kind, defaults filled in (stored in the
        provenance, compared when a build resumes); options that do not apply are ignored."""

    @classmethod
    @abstractmethod
    def from_params(cls, certifier: Certifier, params: Mapping[str, Any]) -> CertifiedMap:
        """An unbuilt map (no query spent) for :meth:`build_step`, from :meth:`build_params`."""

    @classmethod
    def lazy(cls, certifier: Certifier, **options: Any) -> CertifiedMap:
        """An empty map that refines where it is asked (only kinds that can)."""
        raise MapFileError(f"a {cls.kind} map cannot be built lazily")

    @abstractmethod
    def build_step(self, max_queries: int) -> bool:
        """Spend at most about ``max_queries`` distance queries; True when the build is done."""

    @abstractmethod
    def build_progress(self) -> tuple[int, int]:
        """(work done, work in total), in the map's own unit (cells, queries, candidates)."""

    @property
    def complete(self) -> bool:
        """True when :meth:`build_step` has nothing left to do."""
        done, total = self.build_progress()
        return done >= total

    # ------------------------------------------------------------------ queries
    @abstractmethod
    def labels(self, Q: np.ndarray) -> np.ndarray:
        """Labels (m,) uint8 of configurations Q (m, n) (refining when :attr:`refining`)."""

    @abstractmethod
    def clearances(self, Q: np.ndarray) -> np.ndarray:
        """Certified lower bound [m] on workspace distance at each configuration (m,); -inf where
        nothing is certified."""

    @abstractmethod
    def volume_fractions(self) -> VolumeFractions:
        """Certified free / occupied / unknown fractions of the box and the queries spent."""

    @property
    @abstractmethod
    def queries(self) -> int:
        """Distance queries spent so far."""

    def label(self, q: np.ndarray) -> Label:
        """Label of one configuration (refining when :attr:`refining`)."""
        return Label(int(self.labels(np.asarray(q, dtype=np.float64).reshape(1, -1))[0]))

    def query_or_add(self, q: np.ndarray) -> Label:
        """Label of q, refining the map where nothing certified holds q (whatever
        :attr:`refining` is; a map that cannot refine answers :meth:`label`)."""
        return self.label(q)

    def point_lookup(self, *, refine: bool, item: str = "") -> Callable[[Any], int]:
        """A label function ``f(q) -> int`` for one configuration, the fastest each kind has:
        the per-state path of validity checkers. ``refine`` selects :meth:`query_or_add` (True)
        or :meth:`label` (False); ``item`` is how coordinate j is read from q: ``q[j]`` (``""``:
        a sequence of floats) or ``q[j].value`` (``".value"``: an OMPL state of SO2 components)."""
        get = self.query_or_add if refine else self.label
        if item == ".value":
            n = len(self.lower)
            return lambda q: int(get(np.array([q[j].value for j in range(n)], dtype=np.float64)))
        return lambda q: int(get(np.asarray(q, dtype=np.float64)))

    def clearance(self, q: np.ndarray) -> float:
        return float(self.clearances(np.asarray(q, dtype=np.float64).reshape(1, -1))[0])

    def is_free_inner(self, q: np.ndarray) -> bool:
        """True when q is certified collision-free (inside the inner approximation)."""
        return self.label(q) == Label.FREE

    def is_free_outer(self, q: np.ndarray) -> bool:
        """True unless q is certified in collision (inside the outer approximation)."""
        return self.label(q) != Label.OCCUPIED

    @abstractmethod
    def segment_in_inner(self, qa: Sequence[float] | np.ndarray,
                         qb: Sequence[float] | np.ndarray) -> bool:
        """True when every point of the segment qa -> qb (the short way round on continuous
        joints) lies in FREE cells: exact traversal of the cells it passes through, no
        sampling. A refining map refines UNKNOWN cells met on the way."""

    @abstractmethod
    def segment_in_outer(self, qa: Sequence[float] | np.ndarray,
                         qb: Sequence[float] | np.ndarray) -> bool:
        """True when no point of the segment qa -> qb lies in an OCCUPIED cell (exact)."""

    @abstractmethod
    def leaves(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The map's cells as ``(lower (m, n), upper (m, n), label (m,) uint8)`` (cell export)."""

    def describe_resolution(self) -> str:
        """The map's resolution in a few words, for messages."""
        return self.kind

    # ------------------------------------------------------------------ storage and identity
    @abstractmethod
    def to_arrays(self) -> dict[str, np.ndarray]:
        """Full state (including unfinished build work) as numeric / unicode arrays."""

    @classmethod
    @abstractmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray], certifier: Certifier) -> CertifiedMap:
        """Rebuild a map from :meth:`to_arrays` output; ``certifier`` continues its build.

        Raises:
            MapFileError: a field is missing or inconsistent.
            MapMismatch: the arrays were certified for another robot, scene or bound
                (:func:`check_identity`).
        """

    def identity(self) -> MapIdentity:
        """What this map was certified for."""
        return MapIdentity.of(self.certifier)

    def content_hash(self) -> str:
        """16 hex digits of a hash of the map's kind and full content (a refining map's hash
        changes as it refines)."""
        h = hashlib.sha256(self.kind.encode())
        for key, arr in sorted(self.to_arrays().items()):
            a = np.ascontiguousarray(arr)
            h.update(f"{key}:{a.dtype.str}:{a.shape}".encode())
            h.update(a.tobytes())
        return h.hexdigest()[:16]


__all__ = ["CertifiedMap", "MapIdentity", "check_identity", "require"]
