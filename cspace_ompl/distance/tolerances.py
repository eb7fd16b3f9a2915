"""Per-pair distance tolerances that scale with the coordinates, and the scale the backends refuse.

Every certificate subtracts from a computed pair distance D_p an allowance tol_p [m] with

    |D_p - d_p| <= tol_p  on the FREE side, i.e.  d_p >= D_p - tol_p                     (T)

(d_p the true separation of the two solids). A single absolute number per backend cannot be
such an allowance at every scale: an obstacle given at x ~ 2^26 m is stored with a rounding of
7.45e-9 m (half an ulp of its centre), more than the planar backend's former 1e-9 m. The errors
are of two kinds, and so is the allowance:

* rounding: every coordinate a pair's computation reads (joint placements, geometry placements,
  obstacle positions, vertices) is at most M_p in norm, the pair's *magnitude*
  (:func:`pair_bounds`), and the computations are short sequences of sums, products and square
  roots of such numbers, each rounding by at most eps = 2^-52 of its operands: the result errs by
  a small multiple of eps M_p (the obstacle's own representation, (min + max) / 2 rounded, is one
  such rounding). :data:`ROUNDING` = 2^-40 = 4096 eps per metre of M_p allows for some hundred
  operations with a margin of ten and more;
* the backend's stopping rule: coal's GJK stops when its relative duality gap falls below
  ``GJK_TOLERANCE`` (1e-9): the distance it returns exceeds the true one by at most that fraction
  of itself, and the distance is at most the pair's *span* S_p (:func:`pair_bounds`), a bound
  on the distance of the pair's bodies over every configuration that does not grow with the
  coordinates (a scene translated far away together with its robot keeps its spans);

so ``tol_p = base + relative * S_p + ROUNDING * M_p`` with the backend's ``base`` (its error at
robot scale, measured, with a margin) and ``relative`` (its stopping rule, with a margin of ten).
``DistanceBackend.tolerance`` is the largest tol_p: a bound on the error of every pair distance
the backend returns, which consumers that subtract one number may keep using.

Scale without room. Past some magnitude the allowance stops being small against the robot: a
certificate would need clearances of the robot's own size. :func:`check_room` refuses (a
:class:`~cspace_ompl.errors.ConfigError` on the field ``scale``) a scene and robot whose largest
allowance exceeds :data:`ROOM` = 1 % of the robot's largest body radius (``robot.lower`` /
``upper`` in the message show where the magnitudes come from); at the default constants that is
reached near 1e10 m from the origin for a metre-sized robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import ConfigError
from ..robot import PRISMATIC, Robot, per_robot
from ..scene import BOX, CAPSULE, CYLINDER, HALFSPACE, OCTREE, SPHERE, Obstacle, Scene
from .base import Pair

#: Rounding allowance [m per m of magnitude]: 2^-40 = 4096 eps (module docstring).
ROUNDING = 2.0 ** -40

#: Largest allowance accepted, as a fraction of the robot's largest body radius (module docstring).
ROOM = 1e-2


@dataclass(frozen=True)
class BodyBall:
    """A ball holding one body at every configuration within the joint limits.

    Attributes:
        centre: (3,) [m], world frame.
        radius: [m].
        size: Radius [m] of the body about its own frame origin.
    """

    centre: np.ndarray
    radius: float
    size: float

    @property
    def magnitude(self) -> float:
        """Bound [m] on the norm of every world point of the body."""
        return float(np.linalg.norm(self.centre)) + self.radius


def shape_radius(shape) -> float:
    """sup |x| [m] over a coal shape in its own frame (the largest corner of its local AABB; a
    box containing the shape has its corners farthest from the origin)."""
    shape.computeLocalAABB()
    box = shape.aabb_local
    corner = np.maximum(np.abs(np.asarray(box.min_, dtype=np.float64)),
                        np.abs(np.asarray(box.max_, dtype=np.float64)))
    return float(np.linalg.norm(corner))


def _joint_hop(robot: Robot, data, jid: int, travel: dict[int, float]) -> float:
    """Bound [m] on |liMi[jid].translation| over every configuration within the limits: the
    joint's placement plus, for a prismatic joint, its travel; a joint held fixed moves nothing."""
    planning = {p.joint_id for p in robot.planning_joints}
    t = float(np.linalg.norm(robot.model.jointPlacements[jid].translation))
    if jid in planning:
        return t + travel.get(jid, 0.0)
    return float(np.linalg.norm(data.liMi[jid].translation))  # held fixed: data at q_fixed


def _travel(robot: Robot) -> dict[int, float]:
    """Largest |value| [m] of every planning prismatic joint (limits widened as in bounds.py)."""
    out = {}
    for p in robot.planning_joints:
        if p.kind == PRISMATIC:
            out[p.joint_id] = max(abs(p.lower), abs(p.upper)) + 1e-6 * (p.upper - p.lower) + 1e-12
    return out


def robot_balls(robot: Robot, shapes=None, *, solid: bool = False) -> list[BodyBall]:
    """One :class:`BodyBall` per robot geometry (``shapes``: the geometries the backend uses;
    default the robot's own, or with ``solid`` those of :meth:`~cspace_ompl.robot.Robot.
    solid_geometry`, the balls then remembered per robot: shared, not to be changed).

    Let q_mid be the middle of the joint box (continuous joints at 0). Along a geometry's chain,
    the frames before its first revolute planning joint j* only translate, along fixed directions,
    by the prismatic planning joints among them (every other joint there is held fixed), so j*'s
    origin o(q) is within sum_m (upper_m - lower_m) / 2 of o(q_mid) over those prismatic m; j*'s
    own rotation does not move its origin; every later hop has a bounded length
    (:func:`_joint_hop`); then the geometry placement and the body's radius
    (:func:`shape_radius`). Without a revolute planning joint the geometry frame itself only
    translates: centre its origin at q_mid, radius the prismatic half-ranges plus the body's
    radius. The centre does not move with the limits, so a robot translated far away together
    with its scene keeps its balls' radii (and the pairs' spans).
    """
    if shapes is None:
        return per_robot(_SOLID_BALLS if solid else _OWN_BALLS, robot,
                         lambda r: _balls(r, [g.geometry for g in (
                             r.solid_geometry() if solid else r.geom_model).geometryObjects]))
    return _balls(robot, shapes)


def _balls(robot: Robot, shapes) -> list[BodyBall]:
    out = []
    for (centre, reach), shape in zip(_ball_frames(robot), shapes):
        size = shape_radius(shape)
        out.append(BodyBall(centre.copy(), reach + size, size))
    return out


#: :func:`robot_balls` of recently used robots, of their own and of their solid geometry.
_OWN_BALLS: dict[str, list[BodyBall]] = {}
_SOLID_BALLS: dict[str, list[BodyBall]] = {}


#: :func:`_ball_frames` of recently used robots.
_FRAMES_CACHE: dict[str, list[tuple[np.ndarray, float]]] = {}


def _ball_frames(robot: Robot) -> list[tuple[np.ndarray, float]]:
    """Per robot geometry: the ball's centre (3,) [m] and its radius [m] before the body's own
    radius is added (:func:`robot_balls`; depends on the robot only, so remembered per robot:
    :func:`~cspace_ompl.robot.per_robot`)."""
    return per_robot(_FRAMES_CACHE, robot, _compute_ball_frames)


def _compute_ball_frames(robot: Robot) -> list[tuple[np.ndarray, float]]:
    model = robot.model
    data = model.createData()
    mid = np.where(robot.wraps, 0.0, 0.5 * (robot.lower + robot.upper))
    pin.forwardKinematics(model, data, robot.to_pin(mid))
    planning = {p.joint_id: p for p in robot.planning_joints}
    travel = _travel(robot)
    frames = []
    for g in robot.geom_model.geometryObjects:
        chain = list(model.supports[g.parentJoint])
        rev = next((j for j in chain if j in planning and planning[j].kind != PRISMATIC), None)
        before = chain if rev is None else chain[:chain.index(rev)]
        reach = sum(0.5 * (planning[j].upper - planning[j].lower) for j in before
                    if j in planning)
        if rev is None:
            M = data.oMi[g.parentJoint] * g.placement
            frames.append((np.asarray(M.translation, dtype=np.float64).copy(), reach))
            continue
        o = data.oMi[rev].translation
        reach += sum(_joint_hop(robot, data, j, travel) for j in chain[chain.index(rev) + 1:])
        reach += float(np.linalg.norm(g.placement.translation))
        frames.append((np.asarray(o, dtype=np.float64).copy(), reach))
    for c, _ in frames:
        c.setflags(write=False)
    return frames


def obstacle_ball(o: Obstacle, shape=None) -> tuple[np.ndarray, float]:
    """(centre (3,), radius) [m] of a ball holding the obstacle (for a half-space: the ball of
    radius |offset| about its frame origin, which reaches its plane); ``shape`` its coal shape
    for meshes (read for its vertices)."""
    c = np.asarray(o.position, dtype=np.float64)
    size = tuple(float(v) for v in o.size)
    if o.kind == BOX:
        return c, 0.5 * math.sqrt(sum(v * v for v in size))
    if o.kind == SPHERE:
        return c, size[0]
    if o.kind == CYLINDER:
        return c, math.hypot(size[0], 0.5 * size[1])
    if o.kind == CAPSULE:
        return c, size[0] + 0.5 * size[1]
    if o.kind == HALFSPACE:
        return c, abs(size[3])
    if o.kind == OCTREE:
        V = np.asarray(o.voxels, dtype=np.float64).reshape(-1, 4)
        r = float(np.max(np.linalg.norm(V[:, :3], axis=1) + V[:, 3])) if len(V) else 0.0
        return c, r
    if o.vertices is not None:
        V = np.asarray(o.vertices, dtype=np.float64).reshape(-1, 3)
        return c, float(np.max(np.linalg.norm(V, axis=1)))
    if shape is None:
        from .shapes import coal_shape

        shape = coal_shape(o)
    return c, shape_radius(shape)


@dataclass(frozen=True)
class PairBounds:
    """Per pair: magnitude M_p and span S_p [m] (module docstring), (P,) each."""

    magnitude: np.ndarray
    span: np.ndarray


def pair_bounds(robot: Robot, scene: Scene, pairs: tuple[Pair, ...], shapes=None,
                obstacle_shapes=None, meshes: bool = True, *, solid: bool = False) -> PairBounds:
    """M_p and S_p of every pair (``meshes`` False: NaN for the pairs with a mesh obstacle given
    by a file, which is then not read; ``shapes``, ``solid``: the robot's geometries, as in
    :func:`robot_balls`).

    M_p = (bound on |x| over body a) + (bound on |x| over body b). S_p bounds the distance of the
    bodies: two bodies in balls (c_a, r_a), (c_b, r_b) are at most |c_a - c_b| + r_a + r_b apart;
    a body and a half-space {n . x + d <= 0} at most |n . c_a + d| + r_a.
    """
    balls = robot_balls(robot, shapes, solid=solid)
    obs = [(np.asarray(o.position, dtype=np.float64), math.nan)
           if not meshes and o.mesh_file and o.vertices is None
           else obstacle_ball(o, None if obstacle_shapes is None else obstacle_shapes[k])
           for k, o in enumerate(scene.obstacles)]
    P = len(pairs)
    M, S = np.empty(P), np.empty(P)
    if P == 0:
        return PairBounds(M, S)
    centre = np.array([b.centre for b in balls], dtype=np.float64).reshape(-1, 3)
    radius = np.array([b.radius for b in balls], dtype=np.float64)
    mag = np.linalg.norm(centre, axis=1) + radius
    a = np.array([p.a for p in pairs], dtype=np.int64)
    b = np.array([p.b for p in pairs], dtype=np.int64)
    own = np.array([p.self_pair for p in pairs], dtype=bool)
    # Self pairs: both bodies' balls.
    sa, sb = a[own], b[own]
    M[own] = mag[sa] + mag[sb]
    S[own] = np.linalg.norm(centre[sa] - centre[sb], axis=1) + radius[sa] + radius[sb]
    # Robot-obstacle pairs: the body's ball and the obstacle's.
    world = np.flatnonzero(~own)
    if world.size:
        oc = np.array([c for c, _ in obs], dtype=np.float64).reshape(-1, 3)
        orad = np.array([r for _, r in obs], dtype=np.float64)
        wa, wb = a[world], b[world]
        M[world] = mag[wa] + np.linalg.norm(oc[wb], axis=1) + orad[wb]
        S[world] = np.linalg.norm(centre[wa] - oc[wb], axis=1) + radius[wa] + orad[wb]
        for k in world:
            o = scene.obstacles[pairs[k].b]
            if o.kind == HALFSPACE:
                n_w, d_w = _world_halfspace(o)
                ball = balls[pairs[k].a]
                S[k] = abs(float(n_w @ ball.centre) + d_w) + ball.radius
    return PairBounds(M, S)


def _world_halfspace(o: Obstacle) -> tuple[np.ndarray, float]:
    """(n, d) of a half-space obstacle {x : n . x + d <= 0} in the world frame."""
    from .shapes import quat_to_matrix

    R = quat_to_matrix(o.quat)
    n_w = R @ np.asarray(o.size[:3], dtype=np.float64)
    return n_w, float(o.size[3]) - float(n_w @ np.asarray(o.position, dtype=np.float64))


def pair_tolerances(bounds: PairBounds, base: float | np.ndarray, relative: float) -> np.ndarray:
    """tol_p = base + relative S_p + ROUNDING M_p [m], (P,) (module docstring)."""
    return np.asarray(base, dtype=np.float64) + relative * bounds.span + ROUNDING * bounds.magnitude


def check_room(robot: Robot, scene: Scene, tol: np.ndarray, shapes=None) -> None:
    """Refuse a robot and scene whose largest allowance exceeds :data:`ROOM` of the robot's
    largest body radius (module docstring).

    Raises:
        ConfigError: On the field ``scale``.
    """
    if tol.size == 0 or not np.all(np.isfinite(tol)):
        if tol.size and not np.all(np.isfinite(tol)):
            raise ConfigError(scene.source or "<scene>", "scale",
                              "coordinates too large for floating point (non-finite tolerance)")
        return
    size = max((b.size for b in robot_balls(robot, shapes)), default=0.0)
    worst = float(tol.max())
    if size > 0.0 and worst > ROOM * size:
        raise ConfigError(scene.source or "<scene>", "scale",
                          f"coordinates this far from the origin leave no room: the floating-point "
                          f"allowance of the distances reaches {worst:.3g} m, more than "
                          f"{ROOM:g} of the robot's largest body ({size:.3g} m); move the robot "
                          "and the scene closer to the origin")


__all__ = ["BodyBall", "PairBounds", "ROOM", "ROUNDING", "check_room", "obstacle_ball",
           "pair_bounds", "pair_tolerances", "robot_balls", "shape_radius"]
