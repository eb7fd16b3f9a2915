"""Robots: a Pinocchio model, its collision geometry, and the joints we plan over.

Every robot, from the seed's planar 2R arm to the Panda, is a Pinocchio ``Model`` plus a collision
``GeometryModel`` (robot geometry only; obstacles live in :mod:`cspace_ompl.scene`). One code path
then serves all robots: forward kinematics, distances and the displacement bounds all read the same
Pinocchio structures.

A robot plans over a chosen subset of its one-degree-of-freedom joints (its *planning joints*); every
other coordinate is held at a fixed value. A planning configuration ``q`` is a vector of one number
per planning joint: an angle [rad] for revolute and continuous joints, a position [m] for prismatic
joints. Continuous joints (Pinocchio's revolute-unbounded joints, stored as (cos, sin)) wrap around
at +-pi.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pinocchio as pin

from .errors import ConfigError, ConfigurationError, UnknownRobot
from .fields import boolean, name_list, parser_stderr, string
from .robot_yaml import file_field, fixed_values, read_robot_yaml
from .srdf import group_joint_ids, read_srdf

REVOLUTE, CONTINUOUS, PRISMATIC = "revolute", "continuous", "prismatic"

#: Largest |value| [rad] of a continuous-joint coordinate that map lookups and walks accept
#: (:meth:`Robot.wrappable`). Floating-point wrapping reduces modulo fl(2 pi), which is
#: 2.4e-16 rad short of 2 pi, so wrapping x is off the true angle (the one forward kinematics
#: sees through cos/sin) by about |x| / (2 pi) * 2.4e-16 rad plus the rounding of x + pi:
#: below 2e-14 rad up to this limit, far inside every certificate's floating-point allowance,
#: but 0.04 rad at 1e15 rad. Larger (or non-finite) values are answered UNKNOWN.
WRAP_LIMIT = 64.0 * math.pi

_KIND_BY_SHORTNAME = {
    "JointModelRX": REVOLUTE,
    "JointModelRY": REVOLUTE,
    "JointModelRZ": REVOLUTE,
    "JointModelRevoluteUnaligned": REVOLUTE,
    "JointModelRUBX": CONTINUOUS,
    "JointModelRUBY": CONTINUOUS,
    "JointModelRUBZ": CONTINUOUS,
    "JointModelRevoluteUnboundedUnaligned": CONTINUOUS,
    "JointModelPX": PRISMATIC,
    "JointModelPY": PRISMATIC,
    "JointModelPZ": PRISMATIC,
    "JointModelPrismaticUnaligned": PRISMATIC,
}

#: Default planning joints and fixed values for example-robot-data robots whose extra joints are
#: grippers. The Panda's fingers are held open at their upper limit (0.04 m).
_ERD_DEFAULTS: dict[str, tuple[tuple[str, ...], dict[str, float]]] = {
    "panda": (
        tuple(f"panda_joint{i}" for i in range(1, 8)),
        {"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04},
    ),
}


@dataclass(frozen=True)
class PlanningJoint:
    """One planned degree of freedom.

    Attributes:
        name: Pinocchio joint name.
        joint_id: Index of the joint in ``model.joints``.
        kind: ``"revolute"``, ``"continuous"`` or ``"prismatic"``.
        lower: Lower bound [rad or m] (-pi for continuous joints).
        upper: Upper bound [rad or m] (+pi for continuous joints).
        idx_q: First index of the joint in Pinocchio's configuration vector.
        axis: Unit joint axis in the joint's own frame (rotation axis, or translation direction).
    """

    name: str
    joint_id: int
    kind: str
    lower: float
    upper: float
    idx_q: int
    axis: tuple[float, float, float]

    @property
    def wraps(self) -> bool:
        """True for continuous joints: ``lower`` and ``upper`` are the same configuration."""
        return self.kind == CONTINUOUS


@dataclass(frozen=True)
class PlanarSpec:
    """The analytic description of a planar robot, for the vectorised ``planar`` backend.

    Attributes:
        kind: ``"arm"`` (serial chain of revolute joints about z at the origin) or ``"disk"``.
        links: Link lengths [m] of an arm (empty for a disk).
        radius: Link half-thickness or disk radius [m]; 0 makes arm links plain segments.
    """

    kind: str
    links: tuple[float, ...]
    radius: float


_T = TypeVar("_T")

#: Robots :func:`per_robot` remembers per cache (the oldest is dropped first).
PER_ROBOT_CACHE_SIZE = 32


def per_robot(cache: dict[str, Any], robot: Robot, build: Callable[[Robot], _T]) -> _T:
    """``build(robot)``, remembered in ``cache`` by the robot's content hash for the last
    :data:`PER_ROBOT_CACHE_SIZE` robots: for values that depend on the robot definition only
    (loops over its chains in Python, paid once per robot rather than per plan). What ``build``
    returns is shared between callers: it must not be changed after it is built."""
    key = robot.content_hash()
    value = cache.get(key)
    if value is None:
        if len(cache) >= PER_ROBOT_CACHE_SIZE:
            cache.pop(next(iter(cache)))
        value = cache[key] = build(robot)
    return value


@dataclass
class Robot:
    """A robot ready for distance queries and bounds.

    Attributes:
        name: Human-readable name (example-robot-data name, YAML file stem, or URDF stem).
        model: The Pinocchio kinematic model.
        geom_model: Collision geometry of the robot only (obstacles are added by the backends).
        planning_joints: The joints planned over, in configuration-vector order.
        q_fixed: Full Pinocchio configuration (length ``model.nq``) holding the fixed joints'
            values; planning coordinates are overwritten by :meth:`to_pin`.
        self_pairs: Pairs of geometry indices checked for self-collision.
        planar: The analytic description for planar robots, else None.
        source_hash: Content hash of what defined the robot (file bytes, name, options; and the
            attached objects of a robot fitted to a scene).
        scene_key: Content hash of the scene whose attached objects and allowed-collision
            matrix this robot carries (:func:`cspace_ompl.attached.fit_robot`), "" for none.
        attached_ids: Per geometry, the MoveIt id of the attached object it belongs to ("" for
            the robot's own geometries); empty when nothing is attached.
        self_collision: Whether self-collision is checked (None: not recorded; then it is on
            when ``self_pairs`` is not empty).
    """

    name: str
    model: Any
    geom_model: Any
    planning_joints: tuple[PlanningJoint, ...]
    q_fixed: np.ndarray
    self_pairs: tuple[tuple[int, int], ...]
    planar: PlanarSpec | None
    source_hash: str
    _data: Any = field(default=None, repr=False)
    scene_key: str = ""
    attached_ids: tuple[str, ...] = ()
    self_collision: bool | None = None
    _solid: Any = field(default=None, repr=False, compare=False)
    _hash: Any = field(default=None, repr=False, compare=False)

    # ------------------------------------------------------------------ planning joints
    @property
    def n(self) -> int:
        """Number of planning joints."""
        return len(self.planning_joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.planning_joints)

    @property
    def lower(self) -> np.ndarray:
        """Lower bounds of the planning joints [rad or m]."""
        return np.array([j.lower for j in self.planning_joints])

    @property
    def upper(self) -> np.ndarray:
        """Upper bounds of the planning joints [rad or m]."""
        return np.array([j.upper for j in self.planning_joints])

    @property
    def wraps(self) -> np.ndarray:
        """Boolean mask of planning joints that wrap around (continuous joints)."""
        return np.array([j.wraps for j in self.planning_joints], dtype=bool)

    @property
    def geometry_names(self) -> tuple[str, ...]:
        return tuple(g.name for g in self.geom_model.geometryObjects)

    @property
    def collision_names(self) -> tuple[str, ...]:
        """Per geometry, the name an allowed-collision matrix knows it by: its link (the URDF
        link, i.e. the Pinocchio frame it hangs from), or the id of its attached object."""
        frames = self.model.frames
        out = []
        for k, g in enumerate(self.geom_model.geometryObjects):
            aid = self.attached_ids[k] if k < len(self.attached_ids) else ""
            # Geometries built in code may have no parent frame: their own name stands in.
            out.append(aid or (frames[g.parentFrame].name if g.parentFrame < len(frames)
                               else g.name))
        return tuple(out)

    def content_hash(self) -> str:
        """Hash of the robot definition and the planning-joint selection (hex, 16 chars).

        A robot with triangle-mesh geometries also hashes the fact that its certificates use
        their convex hulls (:meth:`solid_geometry`): maps certified from the mesh surfaces (before
        0.3) do not match it. Robots without meshes hash as they always did.
        """
        q_bytes = np.asarray(self.q_fixed, dtype=np.float64).tobytes()
        memo = self._hash  # (inputs, hash) of the last call: the inputs compared, not trusted
        if (memo is not None and memo[0][0] == self.source_hash and memo[0][1] is self.geom_model
                and memo[0][2] == self.planning_joints and memo[0][3] == q_bytes
                and memo[0][4] == self.self_pairs):
            return memo[1]
        h = hashlib.sha256(self.source_hash.encode())
        h.update(repr(self.joint_names).encode())
        h.update(q_bytes)
        h.update(repr(self.self_pairs).encode())
        if any(is_mesh(g.geometry) for g in self.geom_model.geometryObjects):
            h.update(SOLID_MESHES.encode())
        digest = h.hexdigest()[:16]
        self._hash = ((self.source_hash, self.geom_model, self.planning_joints, q_bytes,
                       self.self_pairs), digest)
        return digest

    def solid_geometry(self) -> Any:
        """The collision geometry the distance backends certify: ``geom_model`` with every
        triangle mesh replaced by its convex hull (:func:`mesh_hull`), other shapes shared.

        Why. A link mesh bounds a solid, but a distance computed to a mesh is a distance to its
        surface: an obstacle wholly inside the link is at a positive distance from it. The hull
        contains the solid (a bounded solid lies in the convex hull of its boundary: every line
        through one of its points leaves it on both sides, through the boundary), so the hull's
        distance to any body is at most the solid's, and a body inside the link is inside the
        hull, at a negative signed distance. On the UR5 and the Panda the hulls are 40-75x
        cheaper to query than the meshes (coal) and lose about 1 mm of distance on average.
        Cached for the current ``geom_model`` (a robot fitted to a scene has its own).
        """
        cached = self._solid
        if cached is not None and cached[0] is self.geom_model:
            return cached[1]
        gm = pin.GeometryModel(self.geom_model)
        for k, g in enumerate(self.geom_model.geometryObjects):
            if is_mesh(g.geometry):
                gm.geometryObjects[k].geometry = mesh_hull(g.geometry)
        self._solid = (self.geom_model, gm)
        return gm

    # ------------------------------------------------------------------ configurations
    def check_configuration(self, q: Any, what: str = "configuration") -> np.ndarray:
        """Validate a planning configuration: length, finite, inside the joint limits.

        Returns it as a float64 array; raises :class:`ConfigurationError` naming ``what``.
        """
        arr = np.asarray(q, dtype=np.float64).reshape(-1)
        if arr.shape[0] != self.n:
            raise ConfigurationError(
                f"{what} has {arr.shape[0]} values, the robot plans over {self.n} joints "
                f"({', '.join(self.joint_names)})"
            )
        if not np.all(np.isfinite(arr)):
            raise ConfigurationError(f"{what} contains NaN or infinite values: {arr.tolist()}")
        lo, hi = self.lower - 1e-12, self.upper + 1e-12
        bad = np.flatnonzero((arr < lo) | (arr > hi))
        if bad.size:
            j = self.planning_joints[int(bad[0])]
            raise ConfigurationError(
                f"{what}: joint {j.name} = {arr[bad[0]]:.6g} is outside its limits "
                f"[{j.lower:.6g}, {j.upper:.6g}]"
            )
        return arr

    def to_pin(self, q: np.ndarray) -> np.ndarray:
        """Planning configuration (n,) -> full Pinocchio configuration (nq,)."""
        return self.to_pin_batch(np.asarray(q, dtype=np.float64).reshape(1, -1))[0]

    def to_pin_batch(self, Q: np.ndarray) -> np.ndarray:
        """Planning configurations (m, n) -> Pinocchio configurations (m, nq)."""
        Q = np.asarray(Q, dtype=np.float64)
        out = np.repeat(self.q_fixed[None, :], Q.shape[0], axis=0)
        for col, j in enumerate(self.planning_joints):
            if j.kind == CONTINUOUS:
                out[:, j.idx_q] = np.cos(Q[:, col])
                out[:, j.idx_q + 1] = np.sin(Q[:, col])
            else:
                out[:, j.idx_q] = Q[:, col]
        return out

    def wrap(self, Q: np.ndarray) -> np.ndarray:
        """Map continuous-joint coordinates into [-pi, pi); other coordinates unchanged."""
        Q = np.array(Q, dtype=np.float64, copy=True)
        w = self.wraps
        if w.any():
            Q[..., w] = (Q[..., w] + math.pi) % (2 * math.pi) - math.pi
        return Q

    def wrappable(self, Q: np.ndarray) -> np.ndarray:
        """(m,) bool (or a bool for one configuration): every coordinate finite and every
        continuous one within +-:data:`WRAP_LIMIT`, so that wrapping it is exact enough for a map
        lookup. Anything else is not a configuration a map may call FREE."""
        Q = np.asarray(Q, dtype=np.float64)
        with np.errstate(invalid="ignore"):
            ok = np.isfinite(Q) & (~self.wraps | (np.abs(Q) <= WRAP_LIMIT))
        return np.all(ok, axis=-1)

    def difference(self, qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
        """Shortest coordinate difference qb - qa (continuous joints take the short way round).

        On a continuous joint the raw difference is kept when |qb - qa| <= pi and wrapped into
        [-pi, pi) otherwise: exactly the direction of OMPL's ``SO2StateSpace::interpolate``. In
        particular an antipodal pair (difference exactly +pi, e.g. -pi/2 -> pi/2) goes the +pi
        way, and the reversed pair the -pi way, i.e. along the same arc (a plain wrap into
        [-pi, pi) would send both the -pi way: two different arcs, one of them not OMPL's).
        """
        d = np.asarray(qb, dtype=np.float64) - np.asarray(qa, dtype=np.float64)
        w = self.wraps
        if w.any():
            dw = d[..., w]
            d[..., w] = np.where(np.abs(dw) <= math.pi, dw, (dw + math.pi) % (2 * math.pi) - math.pi)
        return d

    # ------------------------------------------------------------------ kinematics
    @property
    def data(self) -> Any:
        if self._data is None:
            self._data = self.model.createData()
        return self._data

    def geometry_placements(self, q: np.ndarray) -> list[Any]:
        """World placements (pin.SE3) of every robot geometry at planning configuration q."""
        data = self.data
        pin.forwardKinematics(self.model, data, self.to_pin(q))
        out = []
        for g in self.geom_model.geometryObjects:
            out.append(data.oMi[g.parentJoint] * g.placement)
        return out

    def planning_ancestors(self, joint_id: int) -> tuple[int, ...]:
        """Indices (into planning_joints) of the planning joints that move body ``joint_id``."""
        supports = set(self.model.supports[joint_id])
        return tuple(i for i, j in enumerate(self.planning_joints) if j.joint_id in supports)


#: What :meth:`Robot.content_hash` adds for robots with meshes (the certificate geometry).
SOLID_MESHES = "solids: meshes certified as their convex hulls"


def is_mesh(shape) -> bool:
    """True for coal triangle meshes (``BVHModel*``)."""
    return "BVH" in type(shape).__name__


def mesh_hull(shape) -> Any:
    """The convex hull of a coal triangle mesh, a coal ``Convex`` (Qhull, triangulated facets),
    or the mesh itself when it has no volume (flat or degenerate: Qhull builds no hull, and a
    flat mesh has no inside, so its surface is all there is of it).

    The hull's points are mesh vertices (its extreme points), so every bound that reads a mesh's
    vertices (bounding radii, hull points of bounds.py) holds for the hull too.
    """
    work = shape.clone()
    try:
        work.buildConvexHull(True, "Qt")
    except Exception:  # Qhull's error for flat or degenerate point sets
        return shape
    return work.convex


# ====================================================================== loading
def available_robot_names() -> list[str]:
    """Names accepted by :func:`load_robot` besides file paths (example-robot-data robots)."""
    from example_robot_data import robots_loader

    return sorted(robots_loader.ROBOTS.keys())


def load_robot(
    spec: str | Path,
    *,
    joints: list[str] | None = None,
    fixed: dict[str, float] | None = None,
    self_collision: bool | None = None,
    base_dir: str | Path | None = None,
    srdf: str | Path | None = None,
    group: str | None = None,
) -> Robot:
    """Load a robot from an example-robot-data name, a robot YAML, or a URDF path.

    Args:
        spec: ``"panda_collision"``, ``"ur5"``, ... or a path to ``*.yaml`` / ``*.urdf``.
        joints: Planning joint names (default: all one-DOF joints; the Panda's seven arm joints).
        fixed: Values of non-planning joints [rad or m] (default: neutral clipped into limits;
            the Panda's fingers at 0.04 m).
        self_collision: Check self-collision (default: on for URDF robots, off for planar ones).
        base_dir: Directory that relative paths are resolved against.
        srdf: An SRDF file for a URDF or example-robot-data robot (replacing the one shipped
            with example-robot-data): its disabled collision pairs and groups.
        group: An SRDF group whose one-DOF joints are the planning joints (instead of
            ``joints``); see :mod:`cspace_ompl.srdf`.

    Raises:
        ConfigError: A missing or malformed file or argument (naming the file and field).
        UnknownRobot: ``spec`` is neither a file nor an example-robot-data name.
    """
    text = str(spec)
    path = Path(text)
    if base_dir is not None and not path.is_absolute():
        path = Path(base_dir) / path
    if joints is not None:
        joints = list(name_list("<argument>", "joints", joints, "a list of joint names"))
    fixed = None if fixed is None else fixed_values("<argument>", "fixed", fixed)
    if self_collision is not None:
        boolean("<argument>", "self_collision", self_collision)
    if group is not None:
        string("<argument>", "group", group)
        if joints is not None:
            raise ConfigError("<argument>", "joints", "give either group or joints, not both")
    srdf_path = None if srdf is None else file_field("<argument>", "srdf", str(srdf), Path.cwd())
    if text.endswith((".yaml", ".yml")):
        if not path.exists():
            raise ConfigError(str(path), "", "robot file not found")
        return _load_robot_yaml(path, joints=joints, fixed=fixed, self_collision=self_collision,
                                srdf=srdf_path, group=group)
    if text.endswith(".urdf"):
        if not path.exists():
            raise ConfigError(str(path), "", "URDF file not found")
        return _load_urdf(path, hashlib.sha256(_read_bytes(path)).hexdigest(), joints=joints,
                          fixed=fixed, self_collision=self_collision, srdf=srdf_path, group=group)
    names = available_robot_names()
    if text not in names:
        raise UnknownRobot(text, names)
    return _load_erd(text, joints=joints, fixed=fixed, self_collision=self_collision,
                     srdf=srdf_path, group=group)


def _read_bytes(path: Path) -> bytes:
    if path.is_dir():
        raise ConfigError(str(path), "", "is a directory, expected a file")
    try:
        return path.read_bytes()
    except OSError as exc:
        raise ConfigError(str(path), "", f"cannot read file ({exc.strerror or exc})") from exc


def _build_urdf(path: Path) -> tuple[Any, Any]:
    package_dirs = [str(p) for p in path.resolve().parents]
    with parser_stderr() as said:
        try:
            model = pin.buildModelFromUrdf(str(path))
            gm = pin.buildGeomFromUrdf(model, str(path), pin.COLLISION, package_dirs=package_dirs)
            error = None
        except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with long messages
            error = exc
    if error is not None:
        detail = next((ln for ln in said if ln.lower().startswith("error")), None)
        detail = f"; {detail}" if detail else ""
        reason = f"{str(error).strip()}{detail}"
        raise ConfigError(str(path), "", f"cannot load URDF ({reason})") from error
    return model, gm


def _load_urdf(path: Path, source_hash: str, *, joints, fixed, self_collision, srdf,
               group) -> Robot:
    model, gm = _build_urdf(path)
    return _finish(path.stem, model, gm, None, source_hash, joints, fixed,
                   True if self_collision is None else self_collision,
                   None if srdf is None else str(srdf), group=group)


def _load_erd(name: str, *, joints, fixed, self_collision, srdf=None, group=None) -> Robot:
    from example_robot_data import robots_loader

    loader = robots_loader.ROBOTS[name]
    if loader.free_flyer:
        raise ConfigError(name, "robot", "floating-base robots are not supported; use a fixed-base arm")
    try:
        inst = loader()
    except Exception as exc:  # a broken example-robot-data installation
        raise ConfigError(name, "robot", f"example-robot-data cannot load it ({exc})") from exc
    model, gm = inst.robot.model, inst.robot.collision_model
    shipped = getattr(inst, "srdf_path", None)
    if not shipped and loader.srdf_filename:
        # Some loaders (PandaLoaderCollision) never set srdf_path: rebuild it from the parts.
        candidate = Path(inst.model_path) / loader.path / loader.srdf_subpath / loader.srdf_filename
        shipped = str(candidate) if candidate.is_file() else None
    h = hashlib.sha256(Path(inst.df_path).read_bytes()).hexdigest()
    key = name.split("_")[0]
    if key in _ERD_DEFAULTS:
        d_joints, d_fixed = _ERD_DEFAULTS[key]
        joints = list(d_joints) if joints is None and group is None else joints
        fixed = {**d_fixed, **(fixed or {})}
    return _finish(name, model, gm, None, h, joints, fixed,
                   True if self_collision is None else self_collision,
                   shipped if srdf is None else str(srdf), group=group)


def _load_robot_yaml(path: Path, *, joints, fixed, self_collision, srdf=None, group=None) -> Robot:
    f = read_robot_yaml(path)
    src = str(path)
    if f.kind == "urdf":
        assert f.urdf is not None  # read_robot_yaml sets it for this kind
        if srdf is None and f.srdf is not None:
            srdf = f.srdf
        if group is None and joints is None:
            group, joints = f.group, None if f.joints is None else list(f.joints)
        own = {k for k, v in (("group", f.group), ("joints", f.joints), ("fixed", f.fixed))
               if v is not None}
        fixed = {**(f.fixed or {}), **(fixed or {})} if (f.fixed or fixed) else None
        sc = f.self_collision if self_collision is None else self_collision
        try:
            return _load_urdf(f.urdf, f.source_hash, joints=joints, fixed=fixed,
                              self_collision=sc, srdf=srdf, group=group)
        except ConfigError as exc:
            # The joint selection came from this file: name it, not the robot.
            if exc.field in own and exc.path == f.urdf.stem:
                raise ConfigError(src, exc.field, exc.why) from exc
            raise
    for what, given in (("srdf", srdf), ("group", group)):
        if given is not None:
            raise ConfigError(src, what, f"a {f.kind} robot has no SRDF (srdf and group are for "
                                         "URDF robots)")
    spec = PlanarSpec("arm" if f.kind == "planar_arm" else "disk", f.links, f.radius)
    sc = bool(f.self_collision) if self_collision is None else self_collision
    return _finish(path.stem, f.model, f.geom_model, spec, f.source_hash, joints, fixed, sc, None)


def _finish(name, model, gm, planar, source_hash, joints, fixed, self_collision, srdf, *,
            group: str | None = None) -> Robot:
    """The :class:`Robot` of a built model: planning joints (``joints``, SRDF ``group`` or all
    one-DOF joints), fixed values, and self-collision pairs (minus the SRDF's disabled ones)."""
    # Planning joints ----------------------------------------------------------------
    by_name = {model.names[i]: i for i in range(1, model.njoints)}
    one_dof = [i for i in range(1, model.njoints)
               if model.joints[i].shortname() in _KIND_BY_SHORTNAME]
    parsed = read_srdf(srdf) if srdf else None  # validates the file before Pinocchio reads it
    if group is not None:
        if parsed is None:
            raise ConfigError(name, "group", f"group {group!r} needs an SRDF (srdf: ...)")
        ids = group_joint_ids(parsed, group, model, asked_in=name)
        chosen = [i for i in ids if i in one_dof]
        if not chosen:
            raise ConfigError(parsed.path, "group", f"group {group!r} has no one-DOF joints")
    elif joints is None:
        chosen = one_dof
    else:
        chosen = []
        for jn in joints:
            if jn not in by_name:
                raise ConfigError(name, "joints", f"unknown joint {jn!r}; valid: {', '.join(by_name)}")
            if by_name[jn] not in one_dof:
                raise ConfigError(name, "joints", f"joint {jn!r} is not a one-DOF joint")
            chosen.append(by_name[jn])
    if not chosen:
        raise ConfigError(name, "joints", "no planning joints")
    data = model.createData()
    q0 = pin.neutral(model)
    pin.forwardKinematics(model, data, q0)
    pjs = []
    for jid in chosen:
        kind = _KIND_BY_SHORTNAME[model.joints[jid].shortname()]
        iq = model.idx_qs[jid]
        S = np.asarray(data.joints[jid].S).reshape(6, -1)[:, 0]
        axis = S[3:] if kind != PRISMATIC else S[:3]
        axis = axis / np.linalg.norm(axis)
        if kind == CONTINUOUS:
            lo, hi = -math.pi, math.pi
        else:
            lo, hi = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                if kind == PRISMATIC:
                    raise ConfigError(name, model.names[jid], "prismatic joint without finite limits")
                lo, hi = -math.pi, math.pi
        pjs.append(PlanningJoint(model.names[jid], jid, kind, lo, hi, iq,
                                 (float(axis[0]), float(axis[1]), float(axis[2]))))
    # Fixed values ---------------------------------------------------------------------
    q_fixed = np.array(q0, dtype=np.float64)
    lo_all, hi_all = model.lowerPositionLimit, model.upperPositionLimit
    for i in range(model.nq):
        if math.isfinite(lo_all[i]) and math.isfinite(hi_all[i]) and lo_all[i] <= hi_all[i]:
            q_fixed[i] = min(max(q_fixed[i], lo_all[i]), hi_all[i])
    planning_ids = {p.joint_id for p in pjs}
    for jn, value in (fixed or {}).items():
        if jn not in by_name:
            raise ConfigError(name, "fixed", f"unknown joint {jn!r}; valid: {', '.join(by_name)}")
        jid = by_name[jn]
        if jid in planning_ids:
            continue  # a planning joint: its fixed value is irrelevant
        fixed_kind = _KIND_BY_SHORTNAME.get(model.joints[jid].shortname())
        iq = model.idx_qs[jid]
        v = float(value)
        if fixed_kind == CONTINUOUS:
            q_fixed[iq], q_fixed[iq + 1] = math.cos(v), math.sin(v)
        elif fixed_kind is not None:
            q_fixed[iq] = min(max(v, lo_all[iq]), hi_all[iq])
        else:
            raise ConfigError(name, "fixed", f"joint {jn!r} is not a one-DOF joint")
    # Self-collision pairs ------------------------------------------------------------------
    pairs: list[tuple[int, int]] = []
    if self_collision:
        pairs = _self_pairs(model, gm, pjs, srdf)
    return Robot(name, model, gm, tuple(pjs), q_fixed, tuple(pairs), planar, source_hash,
                 self_collision=bool(self_collision))


def _self_pairs(model, gm, pjs, srdf) -> list[tuple[int, int]]:
    """All geometry pairs that can move relative to each other, minus SRDF-disabled pairs.

    A pair whose relative pose depends on no planning joint is dropped (its distance is a
    constant). Geometries on adjacent bodies (one body's joint is the other's parent) are dropped
    too, SRDF or not, as MoveIt always does: some shipped SRDFs omit them although their meshes
    touch at every configuration (example-robot-data's kinova: link_1 / link_2).
    """
    work = pin.GeometryModel(gm) if hasattr(pin, "GeometryModel") else gm
    work.addAllCollisionPairs()
    if srdf:
        with parser_stderr():
            try:
                pin.removeCollisionPairs(model, work, srdf)
            except Exception as exc:  # a well-formed XML file Pinocchio still refuses
                raise ConfigError(str(srdf), "disable_collisions",
                                  f"Pinocchio cannot apply the SRDF ({exc})") from exc
    planning = {p.joint_id for p in pjs}
    out = []
    for cp in work.collisionPairs:
        a, b = int(cp.first), int(cp.second)
        ja, jb = gm.geometryObjects[a].parentJoint, gm.geometryObjects[b].parentJoint
        if ja == jb:
            continue
        sa, sb = set(model.supports[ja]), set(model.supports[jb])
        if not ((sa ^ sb) & planning):
            continue
        if model.parents[ja] == jb or model.parents[jb] == ja:
            continue
        out.append((min(a, b), max(a, b)))
    return sorted(set(out))
