"""Certified lower (and upper) bounds on pair distances from closed forms, many configurations at once.

The certified segment check (:func:`cspace_ompl.segment.certify_segment`) needs, at every
evaluated configuration, a number L_p <= d_p for each pair p (robot geometry against obstacle, and
self pairs; :func:`~cspace_ompl.distance.base.build_pairs` order), not the exact distance.
:class:`PrimitiveBounds` computes such lower bounds for primitive bodies in vectorised numpy
after one batched forward kinematics (:mod:`.batch_fk`), with upper bounds that can prove a
collision, so that a caller can decide many configurations without asking coal.

Bodies. A robot sphere or capsule is a core segment S = {c + t a : t in [-1, 1]} (a = 0 for a
sphere) inflated by its radius r: A = S + B(r). Other robot bodies with a finite point set
(convex hulls of link meshes, boxes, cylinders, cones) get an *enclosing* capsule instead
(item 5): lower bounds only. Obstacles: boxes and solid cylinders (convex solids K), spheres and
capsules (a core segment S' + B(r')). Anything else (mesh or octree obstacles, robot bodies
without a point set) is not supported: its pairs get -inf (a valid lower bound that sends the
caller to the exact backend) and +inf as upper bound (:attr:`PrimitiveBounds.supported`).

1. Cores. For x in A, y in K + B(r') with core points z, z' within r and r' of them,
   |x - y| >= |z - z'| - r - r', so d(A, K + B(r')) >= dist(S, K) - r - r', and a positive right
   side proves the bodies apart (their signed distance is then their separation distance). Every
   lower bound below is a lower bound on dist(S, K) from :mod:`.segment_bounds` minus r + r'.

2. First stage. Every pair first gets the bound of a ball around the core's centre:
   dist(S, K) >= dist(c, K) - |a| (every core point is within |a| of c, and distances are
   1-Lipschitz; segment pairs: |c - c'| - |a| - |a'|). Exact for spheres, at most the
   half-lengths below the truth otherwise. Only pairs whose first-stage bound is below the
   caller's ``refine_below`` get the closed forms of :mod:`.segment_bounds` (boxes: the exact
   distance; cylinders: a cutting-plane search of :data:`SEARCH_STEPS` steps; spheres and
   capsules: closest points), and keep the larger of the two bounds.

3. Collisions. A robot core point x and a point y of the other core (y = pi_K(x) for boxes and
   cylinders, whose core is the solid itself) with |x - y| < r + r' prove the bodies intersect:
   the point z of [x, y] at distance min(r, |x - y|) from x lies in A and within r' of y, so in
   K + B(r') (the point witness of :mod:`.witness`, item 2, with no motion). The upper bound is
   |x - y| - r - r' for the best such pair found: below 0 it proves a collision; >= 0 it bounds
   the separation distance from above (the points x + r u, y - r' u, u = (y - x) / |y - x|, lie
   in the two bodies).

4. Floating point. The computed world points differ from the exact ones by at most the forward
   kinematics bound delta (:meth:`~.batch_fk.BatchKinematics.error_bound`): the core points
   c + t a by 2 delta, so (distances being 1-Lipschitz in each body's points) a bound moves by at
   most 2 delta, 4 delta for a self pair. The map into an obstacle's frame (R^T x - R^T t_o, one
   4-term dot product per coordinate, R from the obstacle's quaternion with |R^T R - I| <= omega,
   refused above 1e-12) errs by 4.01 eps (|x| + |t_o|) + 3 omega |x - t_o| per coordinate; the
   closed forms add a few eps times the magnitudes involved (:mod:`.segment_bounds`, item 5), and
   the first stage's and the radii's subtractions one eps per term. Collected, every bound is
   within EVAL_ULPS eps (1 + M) of a valid one, M the sum of the coordinate norms and lengths
   involved (robot reach and largest point, obstacle position and extent, radii);
   :data:`EVAL_ULPS` keeps a factor ~4 over the count. Lower bounds are lowered, and upper bounds
   raised, by 4 delta + EVAL_ULPS eps (1 + M) (:meth:`PrimitiveBounds._allowance`);
   tests/test_primitive.py checks them in exact rational arithmetic where the geometry is exact.
   A lower bound that is not > 0 afterwards becomes -inf (item 1 needs a positive right side: no
   closed form here is a penetration depth); configurations with a non-finite coordinate get
   -inf / +inf everywhere.

5. Enclosures. A robot body B that is not a sphere or capsule lies in conv(P) + B(e) for its
   point set P (the vertices of a convex hull, a box's corners, a cylinder's or cone's axis ends
   with e its radius) and its swept-sphere radius (:func:`_body_points`). :func:`enclosing_core`
   picks a segment [c - a, c + a] in the anchor frame and measures r_E = max_{p in P}
   dist(p, [c - a, c + a]) there, rounded up by far more than the few roundings of that
   measurement; then B is inside the capsule C = [c - a, c + a] + B(r_E + e) (the distance to a
   segment is convex, so its maximum over conv(P) is at a point of P). B inside C gives
   d(B, X) >= d(C, X) for every body X: the lower bounds of items 1-2 for C are lower bounds
   for B. Item 3 does not carry over (C meeting X says nothing about B), so every pair of an
   enclosed body gets +inf as upper bound (``cap``, added to the upper bounds: 0 for exact
   cores, +inf for enclosures) and is never proved in collision here: those configurations stay
   UNKNOWN for the exact backend.
"""

from __future__ import annotations

import functools
import logging
import types
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..robot import Robot, per_robot
from ..scene import BOX, CAPSULE, CYLINDER, SPHERE, Scene
from .base import Pair, build_pairs
from .batch_fk import FK_ULPS, batch_kinematics
from .segment_bounds import (
    SETTLE_GAP,
    box_bounds,
    box_distance,
    cylinder_bounds,
    cylinder_distance,
    dot3,
    segment_pair,
)
from .shapes import quat_to_matrix

logger = logging.getLogger(__name__)

__all__ = ["EVAL_ULPS", "PairBounds", "PrimitiveBounds", "Verdict", "compiled_kernels",
           "robot_bodies_bounded"]

_EPS = float(np.finfo(np.float64).eps)

#: Floating-point allowance of the closed forms [ulps per metre of the magnitudes involved]
#: (module docstring, item 4: about 40 counted, kept at ~4x).
EVAL_ULPS = 160.0

#: Configurations evaluated per slice of a large batch (the temporaries of a slice stay in cache;
#: scripts/bench_primitive.py shows the cost per configuration flattening out by m = 32-64).
_CHUNK = 64

#: Largest |R^T R - I| entry accepted for an obstacle rotation (R^T serves as its inverse).
_ORTHONORMAL_TOL = 1e-12
_EYE3 = np.eye(3)

#: Cutting-plane steps of :func:`~.segment_bounds.tangent_search` (capsules against cylinders)
#: after the centre and end tangents: exact - lower <= |a|^2 / (8 4^steps d) at distance d
#: (measured on boxes, where the exact reference is rational; boxes themselves use the exact
#: :func:`~.segment_bounds.box_search`). 6 steps: within 1e-4 d for the Panda's capsules.
SEARCH_STEPS = 6

#: The kernel's placeholders for the argument a call does not use (thresholds of verdicts, the
#: verdicts of bounds); never written.
_NO_THRESHOLDS = np.zeros((1, 0))
_NO_VERDICTS = np.zeros(0, dtype=np.int8)


@functools.cache
def compiled_kernels():
    """The compiled kernels module :mod:`.primitive_kernels`, or None when numba is not
    importable (the numpy evaluation then serves). Imported on first use: importing numba
    takes about a second."""
    try:
        from . import primitive_kernels
    except ImportError as exc:
        logger.info("numba not importable (%s): closed-form bounds evaluate in numpy", exc)
        return None
    return primitive_kernels


def _worth_refining(lo: np.ndarray, thr: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """Where a first-stage bound ``lo`` below the threshold ``thr`` is worth the closed forms:
    the refined bound can rise to at most ``lo + reach`` (the true distance is at most the centre
    point's bound), so refine where that reaches the threshold, or reaches above 0 (then the
    closed forms can still prove the pair apart, which a caller's verdict needs). An infinite
    threshold asks for every pair."""
    top = lo + reach
    return (lo < thr) & ((top >= thr) | np.isposinf(thr) | ((lo <= 0.0) & (top > 0.0)))


class Verdict(IntEnum):
    """Three-way collision verdict of one configuration (stored as int8, values fixed)."""

    UNKNOWN = 0  #: neither proof holds: ask the exact backend
    FREE = 1  #: every pair has a positive lower bound
    COLLIDING = 2  #: some pair's upper bound is negative: two bodies intersect


@dataclass(frozen=True)
class PairBounds:
    """Certified bounds on the signed distance [m] of every pair, (m, P) each.

    Attributes:
        lower: lower <= signed distance; either > 0 or -inf (unsupported, or not proved apart).
        upper: A value below 0 proves the pair in contact; a value >= 0 is an upper bound on the
            separation distance; +inf when nothing is known.
    """

    lower: np.ndarray
    upper: np.ndarray


def robot_bodies_bounded(robot: Robot, pairs: tuple[Pair, ...]) -> bool:
    """False when some pair involves a robot geometry other than a sphere or a capsule, the
    bodies the closed forms bound (then :class:`PrimitiveBounds` cannot support every pair);
    a cheap test before building one."""
    cores = per_robot(_CORES_CACHE, robot, _robot_cores)
    if int(cores["_gs"].size) == len(robot.geom_model.geometryObjects):
        return True
    bounded = cores["_local"]
    return all(p.a in bounded and (not p.self_pair or p.b in bounded) for p in pairs)


#: Whether this process has called every kernel once (:meth:`PrimitiveBounds._warm_kernels`).
_WARM = False

#: :func:`_robot_cores` of recently used robots.
_CORES_CACHE: dict[str, dict[str, Any]] = {}


def _body_points(shape) -> tuple[np.ndarray, float] | None:
    """(P (k, 3), e) [m] with the body inside conv(P) + B(e) in its own frame (item 5), or None
    for bodies without such a point set. e includes coal's swept-sphere radius."""
    kind = type(shape).__name__
    swept = float(shape.getSweptSphereRadius()) if hasattr(shape, "getSweptSphereRadius") else 0.0
    if kind == "Box":
        hs = np.asarray(shape.halfSide, dtype=np.float64)
        signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], dtype=float)
        return signs * hs, swept
    if kind in ("Cylinder", "Cone"):
        h = float(shape.halfLength)
        return np.array([[0.0, 0.0, -h], [0.0, 0.0, h]]), float(shape.radius) + swept
    if kind.startswith("Convex") or "BVH" in kind:
        pts = np.asarray(shape.points() if callable(shape.points) else shape.points,
                         dtype=np.float64).reshape(-1, 3) if kind.startswith("Convex") else \
            np.asarray(shape.vertices(), dtype=np.float64).reshape(-1, 3)
        if pts.shape[0] == 0 or not np.all(np.isfinite(pts)):
            return None
        return pts, swept
    return None


#: Relative and absolute round-up of a measured enclosure radius (item 5): the measurement is a
#: handful of roundings of coordinates of size |p| (~1e-15 relative), far below these.
ENCLOSURE_ROUND_UP = 1e-12


def enclosing_core(points: np.ndarray, e: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Item 5: (c, a, r) with every point within r - e of the segment [c - a, c + a], so that
    conv(points) + B(e) lies in the capsule [c - a, c + a] + B(r) (points (k, 3) in one frame).

    The axis is the points' principal direction; the segment is the shortest along it that keeps
    every point within the largest perpendicular distance rho_max (a point at offset t along the
    axis and rho across it is within rho_max of [t0, t1] when t0 - s <= t <= t1 + s,
    s = sqrt(rho_max^2 - rho^2)); degenerate to a point (a sphere) where those constraints
    allow. Whatever the construction, r is the *measured* largest distance to the final
    segment, rounded up (:data:`ENCLOSURE_ROUND_UP`), plus e: the containment does not depend
    on the construction being optimal or exact.
    """
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    mid = 0.5 * (P.min(axis=0) + P.max(axis=0))
    X = P - mid
    if P.shape[0] > 1 and np.any(X):
        _, _, vt = np.linalg.svd(X, full_matrices=False)
        u = vt[0] / np.linalg.norm(vt[0])
    else:
        u = np.array([0.0, 0.0, 1.0])
    t = X @ u
    rho = np.linalg.norm(X - t[:, None] * u[None, :], axis=1)
    slack = np.sqrt(np.maximum(rho.max() ** 2 - rho ** 2, 0.0))
    hi, lo = float(np.max(t - slack)), float(np.min(t + slack))
    t0, t1 = (lo, hi) if lo <= hi else (0.5 * (lo + hi),) * 2
    c = mid + 0.5 * (t0 + t1) * u
    a = 0.5 * (t1 - t0) * u
    r = float(np.max(_segment_distances(P, c, a)))
    size = float(np.max(np.linalg.norm(P, axis=1))) + float(np.linalg.norm(c)) + float(
        np.linalg.norm(a))
    return c, a, r * (1.0 + ENCLOSURE_ROUND_UP) + ENCLOSURE_ROUND_UP * (1.0 + size) + float(e)


def _segment_distances(P: np.ndarray, c: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Distances (k,) of points P (k, 3) to the segment [c - a, c + a]."""
    aa = float(a @ a)
    d = P - c
    s = np.clip((d @ a) / aa, -1.0, 1.0) if aa > 0.0 else np.zeros(P.shape[0])
    return np.linalg.norm(d - s[:, None] * a[None, :], axis=1)


def _robot_cores(robot: Robot) -> dict[str, Any]:
    """The attributes :meth:`PrimitiveBounds._robot_cores` sets: per robot core (in geometry
    order: spheres and capsules, and the enclosures of item 5 of other bodies of the robot's
    solid geometry) its frame slot, anchor-frame centre and half-axis, geometry index, radius and
    half-length, upper-bound cap (0, or +inf for an enclosure), and the kinematic operators that
    place them. Arrays are read-only (shared between the evaluators of one robot)."""
    fk = batch_kinematics(robot)
    gs, slots, cen, hax, rad, cap = [], [], [], [], [], []
    solids = robot.solid_geometry().geometryObjects
    for gi, (g, solid) in enumerate(zip(robot.geom_model.geometryObjects, solids)):
        shape = solid.geometry
        kind = type(shape).__name__
        slot, A = fk.anchor_placement(g.parentJoint)
        M = A @ np.asarray(g.placement.homogeneous)
        if kind in ("Sphere", "Capsule"):
            h = float(shape.halfLength) if kind == "Capsule" else 0.0
            c, a, r, k = M[:3, 3], M[:3, 2] * h, float(shape.radius), 0.0
        else:
            body = _body_points(shape)
            if body is None:
                continue
            P = body[0] @ M[:3, :3].T + M[:3, 3]  # the points in the anchor frame
            c, a, r = enclosing_core(P, body[1])
            k = np.inf
        gs.append(gi)
        slots.append(slot)
        cen.append(np.append(c, 1.0))
        hax.append(np.append(a, 0.0))
        rad.append(r)
        cap.append(k)
    out: dict[str, Any] = {
        "_slots": np.array(slots, dtype=np.int64),  # anchor frames and points: the kernels'
        "_cen": np.array(cen, dtype=np.float64).reshape(-1, 4)[:, :3],
        "_hax": np.array(hax, dtype=np.float64).reshape(-1, 4)[:, :3],
        "_gs": np.array(gs, dtype=np.int64),
        "_r": np.array(rad, dtype=np.float64),
        "_h": np.array([np.linalg.norm(v[:3]) for v in hax], dtype=np.float64),
        "_cap": np.array(cap, dtype=np.float64),
    }
    out["_long"] = out["_h"] > 0.0
    slots_a = out["_slots"]
    out["_Zc"], out["_Z0c"], norm_c = fk.operator(slots_a, np.array(cen).reshape(-1, 4))
    out["_Za"], out["_Z0a"], _ = fk.operator(slots_a, np.array(hax).reshape(-1, 4))
    out["_point_norm"] = norm_c + float(out["_h"].max(initial=0.0))
    for v in out.values():
        if isinstance(v, np.ndarray):
            v.setflags(write=False)
    out["_local"] = types.MappingProxyType({g: k for k, g in enumerate(gs)})
    return out


# ============================================================================ the evaluator
class PrimitiveBounds:
    """Certified bounds on every pair's signed distance from closed forms (module docstring).

    Args:
        robot: The robot.
        scene: The obstacles.
        pairs: The pair list whose columns the answers use (default :func:`build_pairs`; pass a
            backend's ``pairs`` to share its order).
        steps: Cutting-plane steps of the capsule-against-cylinder search (item 2).
        compiled: Evaluate with the numba kernels of :mod:`.primitive_kernels` (same bounds,
            microseconds per configuration) rather than in numpy (the reference). None
            (default): when numba is importable; True without numba raises ConfigError.

    Attributes:
        pairs: The pairs.
        supported: (P,) True where both bodies are primitives this module bounds.
        compiled: Whether the kernels evaluate.
    """

    def __init__(self, robot: Robot, scene: Scene, pairs: tuple[Pair, ...] | None = None,
                 steps: int = SEARCH_STEPS, compiled: bool | None = None) -> None:
        self.robot, self.scene = robot, scene
        self.pairs = tuple(build_pairs(robot, scene) if pairs is None else pairs)
        self.steps = int(steps)
        self.fk = batch_kinematics(robot)
        self._robot_cores()
        col = {(p.a, p.b, p.self_pair): k for k, p in enumerate(self.pairs)}
        # Each obstacle's rotation, as obstacle_placement gives it (read by the three set-ups).
        self._rot = [quat_to_matrix(o.quat) for o in scene.obstacles]
        usable = self._usable_obstacles()
        self._flat_obstacles(usable, col)
        self._segment_entries(usable, col)
        supported = np.zeros(len(self.pairs), dtype=bool)
        for cols in (self._flat_cols, self._seg_cols):
            supported[cols[cols >= 0]] = True
        self.supported = supported
        kernels = compiled_kernels() if compiled is not False else None
        if compiled and kernels is None:
            raise ConfigError("<argument>", "compiled", "numba is not importable "
                              "(pip install numba), or pass compiled=None / False")
        self.compiled = kernels is not None
        self._kernels: Any = kernels  # the module; only read when self.compiled
        self._any_supported = bool(supported.any())
        if kernels is not None:
            self._ftab, self._itab = self._pack(kernels)
            self._scalar_thresholds: dict[float, np.ndarray] = {}
        self._motion_scratch: np.ndarray | None = None
        self._one: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        if self.compiled and self._any_supported and not _WARM:
            self._warm_kernels()

    # ---------------------------------------------------------------- set-up
    def _warm_kernels(self) -> None:
        """Call every kernel once, on this evaluator's tables, the first time in a process:
        numba compiles (first use after install, ~20 s) or loads them from its cache here, at
        set-up, rather than inside a planner's time limit (a motion check's first call)."""
        global _WARM
        q = np.where(self.robot.wraps, 0.0, 0.5 * (self.robot.lower + self.robot.upper))
        Q = np.ascontiguousarray(q, dtype=np.float64).reshape(1, -1)
        self.verdicts(Q)
        self.bounds(Q)
        self.bounds(Q, refine_below=0.0)
        self.motion_verdicts(Q[0], np.zeros_like(Q[0]), Q[0].copy(), np.ones(1))
        self.linear_motion_verdicts(np.vstack([Q, Q]), 1.0)
        _WARM = True

    def _robot_cores(self) -> None:
        """Centres, half-axes (anchor frames), radii and caps of the robot's cores: spheres,
        capsules and the enclosures of item 5 (they depend on the robot only:
        :func:`_robot_cores`, computed once per robot)."""
        c = per_robot(_CORES_CACHE, self.robot, _robot_cores)
        self._slots: np.ndarray = c["_slots"]
        self._cen: np.ndarray = c["_cen"]
        self._hax: np.ndarray = c["_hax"]
        self._gs: np.ndarray = c["_gs"]
        self._r: np.ndarray = c["_r"]
        self._h: np.ndarray = c["_h"]
        self._cap: np.ndarray = c["_cap"]
        self._long: np.ndarray = c["_long"]
        self._Zc: np.ndarray = c["_Zc"]
        self._Z0c: np.ndarray = c["_Z0c"]
        self._Za: np.ndarray = c["_Za"]
        self._Z0a: np.ndarray = c["_Z0a"]
        self._point_norm: float = c["_point_norm"]
        self._local: Mapping[int, int] = c["_local"]

    def _usable_obstacles(self) -> list[bool]:
        """Primitive obstacles with an orthonormal rotation (item 4), and the magnitude term."""
        usable, mags = [], [0.0]
        for o, R in zip(self.scene.obstacles, self._rot):
            omega = float(np.abs(R.T @ R - _EYE3).max())
            primitive = o.kind in (BOX, CYLINDER, SPHERE, CAPSULE)
            ok = primitive and omega <= _ORTHONORMAL_TOL
            if primitive and not ok:
                logger.warning("obstacle %s: quaternion %s is not a unit quaternion; its pairs "
                               "get no primitive bounds", o.name, o.quat)
            usable.append(ok)
            if ok:  # |t_o| + extent, and item 4's 3 omega |x - t_o| <= 3 omega (|x| + |t_o|)
                t = float(np.linalg.norm(o.position))
                mags.append(t + float(np.sum(o.size)) + 3.0 * omega / _EPS * (10.0 + 2 * t))
        self._mag = max(mags) + float(self._r.max(initial=0.0))
        return usable

    def _flat_obstacles(self, usable: list[bool], col: dict) -> None:
        """Boxes, then cylinders: the local-frame map W and the (geometry, obstacle) columns."""
        obs = self.scene.obstacles
        idx = [i for i, o in enumerate(obs) if usable[i] and o.kind == BOX]
        self._n_box = len(idx)
        idx += [i for i, o in enumerate(obs) if usable[i] and o.kind == CYLINDER]
        par = [np.asarray(obs[i].size, dtype=np.float64) / 2.0 if obs[i].kind == BOX else
               np.array([obs[i].size[0], obs[i].size[0], obs[i].size[1] / 2.0]) for i in idx]
        self._par = np.array(par, dtype=np.float64).reshape(-1, 3).T  # (3, Of)
        # Row (k Of + o) maps a homogeneous world point to coordinate k in obstacle o's frame.
        W = np.zeros((3, len(idx), 4))
        for j, i in enumerate(idx):
            R, t = self._rot[i], np.asarray(obs[i].position, dtype=np.float64)
            W[:, j, :3] = R.T
            W[:, j, 3] = -(R.T @ t)
        self._W = W.reshape(-1, 4)
        self._W3 = np.ascontiguousarray(self._W[:, :3])
        self._par_b = self._par[:, :self._n_box, None, None]
        self._par_c = self._par[:, self._n_box:, None, None]
        self._n_flat = len(idx)
        self._flat_cap = np.repeat(self._cap, len(idx))  # (G Of,) in flat_cols' (g, o) order
        self._flat_cols = np.array([col.get((int(g), i, False), -1) for g in self._gs for i in idx],
                                   dtype=np.int64)

    def _segment_entries(self, usable: list[bool], col: dict) -> None:
        """Self pairs, then (geometry, obstacle sphere / capsule): core indices and columns."""
        obs = self.scene.obstacles
        self_pairs = [(k, self._local[p.a], self._local[p.b]) for k, p in enumerate(self.pairs)
                      if p.self_pair and p.a in self._local and p.b in self._local]
        rnd = [i for i, o in enumerate(obs) if usable[i] and o.kind in (SPHERE, CAPSULE)]
        G = len(self._gs)
        self._seg_a = np.array([a for _, a, _ in self_pairs] + [g for g in range(G) for _ in rnd],
                               dtype=np.int64)
        self._seg_b = np.array([b for _, _, b in self_pairs], dtype=np.int64)
        self._seg_cols = np.array([k for k, _, _ in self_pairs]
                                  + [col.get((int(self._gs[g]), i, False), -1)
                                     for g in range(G) for i in rnd], dtype=np.int64)
        oc = np.array([obs[i].position for i in rnd], dtype=np.float64).reshape(-1, 3)
        oa = np.array([self._rot[i][:, 2]
                       * (obs[i].size[1] / 2.0 if obs[i].kind == CAPSULE else 0.0) for i in rnd],
                      dtype=np.float64).reshape(-1, 3)
        self._obs_c = np.tile(oc, (G, 1)).T  # (3, G * Or), geometry-major like the columns
        self._obs_a = np.tile(oa, (G, 1)).T
        r_o = np.tile(np.array([obs[i].size[0] for i in rnd], dtype=np.float64), G)
        h_o = np.linalg.norm(self._obs_a, axis=0)
        a, b = self._seg_a, self._seg_b
        S = b.size
        self._seg_rr = self._r[a] + np.concatenate([self._r[b], r_o])
        self._seg_hh = self._h[a] + np.concatenate([self._h[b], h_o])
        self._seg_long = self._seg_hh > 0.0
        # Item 5: an entry with an enclosed robot body has no upper bound.
        self._seg_cap = self._cap[a] + np.concatenate([self._cap[b], np.zeros(len(rnd) * G)])
        self._n_self = S

    def _pack(self, kernels) -> tuple[np.ndarray, np.ndarray]:
        """The kernels' flat tables (:func:`.primitive_kernels.pack`): the same constants the
        numpy evaluation uses, laid out per geometry, obstacle and entry."""
        fk, G, Of = self.fk, len(self._gs), self._n_flat
        n_seg = self._seg_cols.size
        return kernels.pack(
            n=fk.n, G=G, Of=Of, n_box=self._n_box, E=n_seg, S=self._n_self, steps=self.steps,
            all_supported=bool(self.supported.all()), n_prism=int(fk._prismatic.sum()),
            reach0=fk.reach + self._point_norm, k_fk=FK_ULPS * (fk.depth + 1) * _EPS,
            k_eval=EVAL_ULPS * _EPS, mag=self._mag, settle_gap=SETTLE_GAP,
            fk_cols=fk._cols, fk_anchor=fk._anchors, prism_cols=np.flatnonzero(fk._prismatic),
            g_slot=self._slots, flat_cols=self._flat_cols, seg_a=self._seg_a, seg_b=self._seg_b,
            seg_cols=self._seg_cols, fk_blocks=fk._blocks.reshape(fk.n, 4, 4, 4)[:, :, :3],
            g_cen=self._cen, g_hax=self._hax, g_r=self._r, g_h=self._h,
            W=self._W.reshape(3, Of, 4).transpose(1, 0, 2), par=self._par.T,
            obs_c=self._obs_c.T, obs_a=self._obs_a.T, seg_rr=self._seg_rr, seg_hh=self._seg_hh,
            g_cap=self._cap, seg_cap=self._seg_cap)

    # ---------------------------------------------------------------- public
    def lower_bounds(self, Q: np.ndarray, refine_below: float | np.ndarray = np.inf) -> np.ndarray:
        """Certified lower bounds [m] (m, P) on every pair's signed distance (> 0 or -inf);
        ``refine_below`` as in :meth:`bounds`."""
        if self.compiled:
            return self._evaluate_compiled(Q, refine_below).lower
        return self._evaluate(Q, refine_below, want_upper=False).lower

    def bounds(self, Q: np.ndarray, refine_below: float | np.ndarray = np.inf) -> PairBounds:
        """Lower and upper bounds (m, P) for planning configurations Q (m, n).

        Args:
            Q: Configurations (m, n) [rad or m].
            refine_below: Pairs whose first-stage bound (item 2) is below this [m] (a number,
                or (P,) / (m, P)) get the closed forms of :mod:`.segment_bounds`; the others
                keep their first-stage bound, valid but up to the cores' half-lengths looser.
                ``np.inf`` (default): refine every pair; 0: just enough for :meth:`verdicts`.
        """
        if self.compiled:
            return self._evaluate_compiled(Q, refine_below)
        return self._evaluate(Q, refine_below, want_upper=True)

    def verdicts(self, Q: np.ndarray) -> np.ndarray:
        """(m,) int8 :class:`Verdict` per configuration: FREE when every pair's lower bound is
        positive (no pairs: FREE), COLLIDING when some pair's upper bound is negative (item 3),
        else UNKNOWN. Both can never hold at once (each is a proof). The first stage decides most
        configurations; the others get the closed forms for the pairs it left unproven."""
        if self.compiled and self._any_supported:
            Q = self._rows(Q)
            verdict = np.empty(Q.shape[0], dtype=np.int8)
            if Q.shape[0]:
                self._kernels.evaluate(Q, _NO_THRESHOLDS, self._ftab, self._itab,
                                       np.empty((2, 1, len(self.pairs))), verdict)
            return verdict
        b = self._evaluate(Q, 0.0, want_upper=True, decide=True)
        free = np.all(b.lower > 0.0, axis=1)
        hit = np.any(b.upper < 0.0, axis=1)
        out = np.full(free.shape, Verdict.UNKNOWN, dtype=np.int8)
        out[free] = Verdict.FREE
        out[hit & ~free] = Verdict.COLLIDING
        return out

    def verdict_of(self, q: Sequence[float] | np.ndarray) -> int:
        """:meth:`verdicts` of one configuration q (n,) as a plain int (a :class:`Verdict`
        value), through buffers kept between calls: a planner's state test pays one compiled
        call and no allocation."""
        if not (self.compiled and self._any_supported):
            return int(self.verdicts(np.asarray(q, dtype=np.float64).reshape(1, -1))[0])
        one = self._one
        if one is None:
            one = self._one = (np.empty((1, self.robot.n)), np.empty(1, dtype=np.int8),
                               np.empty((2, 1, len(self.pairs))))
        one[0][0] = q
        self._kernels.evaluate(one[0], _NO_THRESHOLDS, self._ftab, self._itab, one[2], one[1])
        return int(one[1][0])

    def motion_verdicts(self, qa: np.ndarray, dq: np.ndarray, qb: np.ndarray,
                        t: np.ndarray) -> tuple[np.ndarray, np.ndarray, int] | None:
        """The :meth:`verdicts` of a motion's states ``qa + t_j dq`` (the first, t = 1, is ``qb``
        as given) in the order of t, stopping at the first COLLIDING state: (Q, verdicts, c),
        the k states (k, n) and their verdicts, of which the first c were evaluated (the last
        of those is the first COLLIDING one, or c = k). Same verdicts as :meth:`verdicts` on
        those states; one compiled call instead of one per slice. None when the kernels do not
        evaluate (not compiled, no supported pair).

        Args:
            qa, qb: Start and end configurations (n,) float64 [rad or m].
            dq: Their difference (n,) (the robot's ``difference`` where joints wrap).
            t: (k,) float64 parameters in testing order.
        """
        if not (self.compiled and self._any_supported):
            return None
        k, P = t.shape[0], len(self.pairs)
        Q = np.empty((k, self.robot.n))
        verdict = np.empty(k, dtype=np.int8)
        scratch = self._motion_scratch
        if scratch is None:
            scratch = self._motion_scratch = np.empty((2, 1, P))
        c = self._kernels.motion_verdicts(qa, dq, qb, t, self._ftab, self._itab, Q, scratch,
                                          verdict)
        return Q, verdict, int(c)

    def linear_motion_verdicts(self, ends: np.ndarray, step: float
                               ) -> tuple[np.ndarray, np.ndarray, int, int] | None:
        """The lazy filter's states of the straight motion ends[0] -> ends[1] (a robot without
        continuous joints), generated and tested in one compiled call: k = max(1, ceil(|dq|_2 /
        step - 1e-12)) intervals, tested at t = 1 (ends[1] as given) and then j / k in
        ``bisection_order``, stopping at the first COLLIDING verdict. (Q, verdicts, c, unknown):
        the k states, their verdicts, how many were evaluated and how many of those are
        UNKNOWN. The states and verdicts are those of :meth:`motion_verdicts` with the same
        parameters. None when the kernels do not evaluate.

        Args:
            ends: (2, n) float64 start and end [rad or m], C order.
            step: Spacing of the states [rad or m, Euclidean].
        """
        if not (self.compiled and self._any_supported):
            return None
        scratch = self._motion_scratch
        if scratch is None:
            scratch = self._motion_scratch = np.empty((2, 1, len(self.pairs)))
        Q, verdict, c, unknown = self._kernels.linear_motion_verdicts(
            ends, step, self._ftab, self._itab, scratch)
        return Q, verdict, int(c), int(unknown)

    # ---------------------------------------------------------------- internals
    def _rows(self, Q: np.ndarray) -> np.ndarray:
        """Q as the kernel's (m, n) float64 C-ordered writable array (one compiled signature;
        most callers' arrays already are, and pass through without a copy)."""
        if (type(Q) is np.ndarray and Q.dtype == np.float64 and Q.ndim == 2
                and Q.shape[1] == self.robot.n and Q.flags.c_contiguous and Q.flags.writeable):
            return Q
        return np.require(np.asarray(Q, dtype=np.float64).reshape(-1, self.robot.n),
                          requirements=["C", "W"])

    def _thresholds(self, refine_below, m: int) -> np.ndarray:
        """refine_below as the kernel's (1, P) table (every configuration alike) or (m, P); the
        tables of a few scalars are kept (the kernel only reads them)."""
        P = len(self.pairs)
        if isinstance(refine_below, (float, int)):
            table = self._scalar_thresholds.get(refine_below)
            if table is None:
                table = np.full((1, P), float(refine_below))
                if len(self._scalar_thresholds) < 8:
                    self._scalar_thresholds[refine_below] = table
            return table
        rb = np.asarray(refine_below, dtype=np.float64)
        rows = m if rb.ndim == 2 and rb.shape[0] > 1 else 1  # one row serves every configuration
        table = np.empty((rows, P))
        table[...] = rb if rb.ndim < 2 else np.broadcast_to(rb, (m, P))[:rows]
        return table

    def _evaluate_compiled(self, Q: np.ndarray, refine_below) -> PairBounds:
        """:meth:`_evaluate` (want_upper, no decide) by the kernel
        :func:`.primitive_kernels.evaluate`."""
        Q = self._rows(Q)
        m, P = Q.shape[0], len(self.pairs)
        out = np.empty((2, m, P))
        if m == 0 or not self._any_supported:
            out[0], out[1] = -np.inf, np.inf
        else:
            self._kernels.evaluate(Q, self._thresholds(refine_below, m), self._ftab, self._itab,
                                   out, _NO_VERDICTS)
        return PairBounds(out[0], out[1])

    def _evaluate(self, Q: np.ndarray, refine_below, want_upper: bool,
                  decide: bool = False) -> PairBounds:
        """Bounds (m, P); ``decide``: refine only the configurations that the first stage leaves
        neither FREE nor COLLIDING (what :meth:`verdicts` needs)."""
        Q = np.asarray(Q, dtype=np.float64).reshape(-1, self.robot.n)
        m, P = Q.shape[0], len(self.pairs)
        if m > _CHUNK:  # keep the temporaries in cache: large batches run in slices
            rb = np.asarray(refine_below, dtype=np.float64)
            rb = np.broadcast_to(rb, (m, P)) if rb.ndim else rb
            parts = [self._evaluate(Q[k:k + _CHUNK], rb[k:k + _CHUNK] if rb.ndim else rb,
                                    want_upper, decide) for k in range(0, m, _CHUNK)]
            return PairBounds(np.concatenate([b.lower for b in parts]),
                              np.concatenate([b.upper for b in parts]))
        lower = np.full((m, P), -np.inf)
        upper = np.full((m, P), np.inf) if want_upper else None
        if m == 0 or not self.supported.any():
            return PairBounds(lower, np.full((m, P), np.inf) if upper is None else upper)
        rb = np.asarray(refine_below, dtype=np.float64)
        if rb.ndim:
            rb = np.broadcast_to(rb, (m, P))
        allow = self._allowance(Q)
        H = self.fk.frames(Q)
        Xc = self.fk.apply(H, self._Zc, self._Z0c)  # (4, m, G) core centres
        Xa = self.fk.apply(H, self._Za, self._Z0a)  # (4, m, G) core half-axes (w = 0)
        refiners = []
        if self._n_flat:
            refiners.append(self._flat_pairs(Xc, Xa, allow, lower, upper))
        if self._seg_cols.size:
            refiners.append(self._segment_pairs(Xc, Xa, allow, lower, upper))
        if decide and upper is not None:
            undecided = ~np.all(lower > 0.0, axis=1) & ~np.any(upper < 0.0, axis=1)
            rb = np.broadcast_to(np.where(undecided, rb, -np.inf)[:, None], (m, P))
            if not undecided.any():
                refiners = []
        for refine in refiners:
            refine(rb)
        bad = ~np.all(np.isfinite(Q), axis=1)
        lower[bad] = -np.inf
        lower[~(lower > 0.0)] = -np.inf  # NaN and non-positive
        if upper is None:
            return PairBounds(lower, np.full((m, P), np.inf))
        upper[bad] = np.inf
        upper[np.isnan(upper)] = np.inf
        return PairBounds(lower, upper)

    def _allowance(self, Q: np.ndarray) -> np.ndarray:
        """(m,) item 4's allowance [m]: 4 delta (a self pair moves both bodies) + EVAL_ULPS eps
        (1 + M), M = the robot reach (prismatic offsets included) + the largest obstacle
        magnitude and radius."""
        reach = self.fk.reach_of(Q, self._point_norm)
        return 4.0 * self.fk.error_bound(Q, self._point_norm) + EVAL_ULPS * _EPS * (
            1.0 + reach + self._mag)

    @staticmethod
    def _store(out: np.ndarray, cols: np.ndarray, vals: np.ndarray) -> None:
        """out[:, cols] = vals (m, len(cols)) for the columns that are pairs (cols >= 0)."""
        keep = cols >= 0
        if keep.all():
            out[:, cols] = vals
        else:
            out[:, cols[keep]] = vals[:, keep]

    @staticmethod
    def _merge(lo: np.ndarray, up: np.ndarray | None, todo: np.ndarray, lo_core: np.ndarray,
               up_core: np.ndarray, shift: np.ndarray, allow: np.ndarray) -> None:
        """Fold refined core bounds into the first-stage pair bounds at the flat entries
        ``todo``: pair = core - shift (radii + allowance; + 2 allowance for the upper bound),
        keeping the better of the two valid bounds."""
        lo_f = lo.reshape(-1)  # views: lo and up are contiguous
        lo_f[todo] = np.maximum(lo_f[todo], lo_core - shift)
        if up is not None:
            up_f = up.reshape(-1)
            up_f[todo] = np.minimum(up_f[todo], up_core - shift + 2.0 * allow)

    def _flat_pairs(self, Xc: np.ndarray, Xa: np.ndarray, allow: np.ndarray, lower: np.ndarray,
                    upper: np.ndarray | None):
        """Robot cores against boxes and cylinders (items 1-3), in the obstacles' frames: stores
        the first stage and returns the refinement, a function of refine_below."""
        _, m, G = Xc.shape
        Of, nb, mG = self._n_flat, self._n_box, m * Xc.shape[2]
        C = (self._W @ Xc.reshape(4, mG)).reshape(3, Of, m, G)  # coordinate, obstacle, m, g
        f = np.empty((Of, m, G))
        if nb:
            f[:nb] = box_distance(C[:, :nb], self._par_b)
        if nb < Of:
            f[nb:] = cylinder_distance(C[:, nb:], self._par_c)
        shift = self._r + allow[:, None]  # (m, G): radius + allowance
        lo = f - (shift + self._h)  # item 2
        up = None if upper is None else f - (shift - 2.0 * allow[:, None])  # item 3

        def store() -> None:
            self._store(lower, self._flat_cols, lo.transpose(1, 2, 0).reshape(m, G * Of))
            if upper is not None and up is not None:  # up exists exactly when upper does
                self._store(upper, self._flat_cols,
                            up.transpose(1, 2, 0).reshape(m, G * Of) + self._flat_cap)

        def refine(rb) -> None:
            if np.ndim(rb) == 0:
                thr = np.where(self._long, float(rb), -np.inf)
            else:
                thr = rb[:, np.maximum(self._flat_cols, 0)].reshape(m, G, Of).transpose(2, 0, 1)
                thr = np.where(self._long, thr, -np.inf)
            # A refined bound is at most the true distance, itself at most the centre's bound
            # f - r, i.e. lo + h (+ the allowance): where even that stays below the threshold,
            # refining cannot reach it and is skipped (unless it can still prove the pair apart).
            todo = np.flatnonzero(_worth_refining(lo, thr, self._h + 2.0 * allow[:, None]))
            if not todo.size:
                return
            o = todo // mG
            rest = todo - o * mG  # i G + g
            A = (self._W3 @ Xa[:3].reshape(3, mG)).reshape(3, -1)
            c, a, par = (np.take(C.reshape(3, -1), todo, axis=1), np.take(A, todo, axis=1),
                         np.take(self._par, o, axis=1))
            lo_n, up_n = np.empty(todo.size), np.empty(todo.size)
            box = o < nb
            if box.all():
                lo_n, up_n = box_bounds(c, a, par)
            else:
                cyl = ~box
                lo_n[box], up_n[box] = box_bounds(c[:, box], a[:, box], par[:, box])
                lo_n[cyl], up_n[cyl] = cylinder_bounds(c[:, cyl], a[:, cyl], par[:, cyl],
                                                       self.steps)
            self._merge(lo, up, todo, lo_n, up_n, np.take(shift, rest), np.take(allow, rest // G))
            store()

        store()
        return refine

    def _segment_pairs(self, Xc: np.ndarray, Xa: np.ndarray, allow: np.ndarray,
                       lower: np.ndarray, upper: np.ndarray | None):
        """Self pairs and robot cores against obstacle spheres and capsules (items 1-3): stores
        the first stage and returns the refinement, a function of refine_below."""
        E = self._seg_cols.size
        ca, cb = self._partner_arrays(Xc, self._obs_c)  # (3, m, E) each
        d = ca - cb
        dist = np.sqrt(dot3(d, d))  # (m, E)
        shift = self._seg_rr + allow[:, None]  # radii + allowance
        lo = dist - (shift + self._seg_hh)  # item 2
        up = None if upper is None else dist - (shift - 2.0 * allow[:, None])

        def store() -> None:
            self._store(lower, self._seg_cols, lo)
            if upper is not None and up is not None:  # up exists exactly when upper does
                self._store(upper, self._seg_cols, up + self._seg_cap)

        def refine(rb) -> None:
            thr = (np.where(self._seg_long, float(rb), -np.inf) if np.ndim(rb) == 0 else
                   np.where(self._seg_long, rb[:, np.maximum(self._seg_cols, 0)], -np.inf))
            # As for flat pairs: the exact distance is at most the centres' bound dist - radii.
            todo = np.flatnonzero(_worth_refining(lo, thr, self._seg_hh + 2.0 * allow[:, None]))
            if not todo.size:
                return
            aa, ab = self._partner_arrays(Xa, self._obs_a)

            def pick(X: np.ndarray) -> np.ndarray:
                return np.take(X.reshape(3, -1), todo, axis=1)

            lo_n, up_n = segment_pair(pick(ca), pick(aa), pick(cb), pick(ab))
            self._merge(lo, up, todo, lo_n, up_n, np.take(shift, todo), np.take(allow, todo // E))
            store()

        store()
        return refine

    def _partner_arrays(self, X: np.ndarray, obstacle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(first, second) body's vectors (3, m, E) of every segment entry: robot geometry a;
        robot geometry b (self pairs) or the obstacle's (``obstacle`` (3, E - S), constant)."""
        S = self._n_self
        first = np.take(X[:3], self._seg_a, axis=2)
        second = np.empty_like(first)
        second[:, :, :S] = np.take(X[:3], self._seg_b, axis=2)
        second[:, :, S:] = obstacle[:, None, :]
        return first, second
