"""Test support: robots whose bodies are cylinders, cones and ellipsoids, and closed forms for them.

URDF has no cone or ellipsoid element (Pinocchio's parser reads box, cylinder, sphere, capsule
and mesh), so :func:`cone_arm` is built through Pinocchio's API, as a user with such bodies
would build it; ``tests/data/urdf/cylinder_arm.urdf`` goes through :func:`load_robot` (the URDF
path, cylinders and spheres).

The oracles here never read cspace_ompl's geometry code: :func:`surface_samples` draws points of
a coal shape from its parameters, :func:`floor_distance` is the signed distance of a placed
shape to the half-space z <= 0 from the shape's support function,
min_{x in body} x_z = t_z - h_body(R^T e_z) with h(u) = max_{x in shape} u . x (negative:
minus the penetration depth, exact for a half-space).
"""

from __future__ import annotations

import math
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from cspace_ompl.robot import Robot, _finish, load_robot
from cspace_ompl.scene import Obstacle, Scene

DATA = Path(__file__).resolve().parent / "data" / "urdf"


def cone_arm() -> Robot:
    """Three revolute joints (yaw, shoulder, elbow) 0.5 m above the floor: a cylinder upper arm,
    a cone forearm (its apex towards the hand) and an ellipsoid hand."""
    model, gm = pin.Model(), pin.GeometryModel()
    yaw = model.addJoint(0, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.5])), "yaw")
    sh = model.addJoint(yaw, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.05])), "shoulder")
    el = model.addJoint(sh, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0.4, 0.0, 0.0])), "elbow")
    for jid, (lo, hi) in ((yaw, (-3.0, 3.0)), (sh, (-1.2, 1.6)), (el, (-2.4, 2.4))):
        model.appendBodyToJoint(jid, pin.Inertia.Random(), pin.SE3.Identity())
        model.lowerPositionLimit[model.idx_qs[jid]] = lo
        model.upperPositionLimit[model.idx_qs[jid]] = hi
    along_x = pin.utils.rotate("y", math.pi / 2)  # the shapes' z axis along the link's x
    gm.addGeometryObject(pin.GeometryObject("upper", sh, pin.SE3(along_x, np.array([0.2, 0, 0])),
                                            coal.Cylinder(0.05, 0.4)))
    gm.addGeometryObject(pin.GeometryObject("fore", el, pin.SE3(along_x, np.array([0.18, 0, 0])),
                                            coal.Cone(0.06, 0.36)))
    tilt = pin.utils.rotate("z", 0.4) @ pin.utils.rotate("x", 0.3)
    gm.addGeometryObject(pin.GeometryObject("hand", el, pin.SE3(tilt, np.array([0.42, 0, 0.02])),
                                            coal.Ellipsoid(0.08, 0.04, 0.03)))
    return _finish("cone_arm", model, gm, None, "cone_arm", None, None, False, None)


def cylinder_arm() -> Robot:
    """tests/data/urdf/cylinder_arm.urdf through the loader: cylinders and a sphere."""
    return load_robot(str(DATA / "cylinder_arm.urdf"), self_collision=False)


def floor_scene() -> Scene:
    """The floor: the half-space z <= 0."""
    return Scene((Obstacle("floor", "halfspace", (0.0, 0.0, 1.0, 0.0), (0.0, 0.0, 0.0)),))


def support(shape, u: np.ndarray) -> np.ndarray:
    """h(u) = max_{x in shape} u . x [m] for directions u (m, 3) in the shape's frame."""
    u = np.atleast_2d(u)
    kind = type(shape).__name__
    axial = np.abs(u[:, 2])
    radial = np.hypot(u[:, 0], u[:, 1])
    if kind == "Sphere":
        return shape.radius * np.linalg.norm(u, axis=1)
    if kind == "Box":
        return np.abs(u) @ np.asarray(shape.halfSide)
    if kind == "Capsule":
        return shape.halfLength * axial + shape.radius * np.linalg.norm(u, axis=1)
    if kind == "Cylinder":
        return shape.halfLength * axial + shape.radius * radial
    if kind == "Cone":  # apex at +h on the axis, base disc of radius r at -h
        h = shape.halfLength
        return np.maximum(h * u[:, 2], -h * u[:, 2] + shape.radius * radial)
    if kind == "Ellipsoid":
        return np.linalg.norm(u * np.asarray(shape.radii), axis=1)
    raise ValueError(kind)


def surface_samples(shape, m: int, rng: np.random.Generator) -> np.ndarray:
    """m points (m, 3) [m] of the shape's boundary in its own frame, its extreme points included
    (rims, apex, axis ends), from the shape's parameters."""
    kind = type(shape).__name__
    a = rng.uniform(0.0, 2 * math.pi, m)
    s = rng.uniform(-1.0, 1.0, m)
    ring = np.stack([np.cos(a), np.sin(a), np.zeros(m)], axis=1)
    if kind in ("Sphere", "Ellipsoid"):
        v = rng.normal(size=(m, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        v[:6] = np.vstack([np.eye(3), -np.eye(3)])
        radii = np.full(3, shape.radius) if kind == "Sphere" else np.asarray(shape.radii)
        return v * radii
    if kind == "Box":
        hs = np.asarray(shape.halfSide)
        P = rng.uniform(-1.0, 1.0, (m, 3))
        face = rng.integers(0, 3, m)
        P[np.arange(m), face] = np.sign(P[np.arange(m), face])
        P[:8] = [[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
        return P * hs
    h, r = shape.halfLength, shape.radius
    if kind == "Cylinder":
        P = ring * r + np.stack([np.zeros(m), np.zeros(m), s * h], axis=1)
        P[: m // 4, 2] = np.sign(s[: m // 4]) * h  # rims
        return P
    if kind == "Cone":
        frac = rng.uniform(0.0, 1.0, m)  # 0: base rim, 1: apex
        frac[: m // 8] = 0.0
        frac[m // 8: m // 8 + 1] = 1.0
        P = ring * (r * (1 - frac))[:, None]
        P[:, 2] = -h + 2 * h * frac
        return P
    if kind == "Capsule":
        v = rng.normal(size=(m, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        v[:2] = [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]  # the poles
        return v * r + np.stack([np.zeros(m), np.zeros(m), np.sign(v[:, 2]) * h], axis=1)
    raise ValueError(kind)


def floor_distance(robot: Robot, Q: np.ndarray) -> np.ndarray:
    """Signed distance [m] of the robot to the floor z <= 0 at configurations Q (m, n): the
    smallest over its bodies of min_{x in body} x_z."""
    Q = np.atleast_2d(np.asarray(Q, dtype=np.float64))
    shapes = [g.geometry for g in robot.geom_model.geometryObjects]
    out = np.full(Q.shape[0], np.inf)
    ez = np.array([0.0, 0.0, 1.0])
    for i, q in enumerate(Q):
        for M, shape in zip(robot.geometry_placements(q), shapes):
            R, t = np.asarray(M.rotation), np.asarray(M.translation)
            low = t[2] - float(support(shape, -(R.T @ ez))[0])
            out[i] = min(out[i], low)
    return out


def world_samples(robot: Robot, q: np.ndarray, local: list[np.ndarray]) -> list[np.ndarray]:
    """The body samples ``local`` (one (k, 3) array per geometry) placed at configuration q."""
    return [P @ np.asarray(M.rotation).T + np.asarray(M.translation)
            for M, P in zip(robot.geometry_placements(q), local)]
