"""Exact, vectorised signed distances for planar robots (the ``planar`` backend).

A planar robot (``robot.planar`` is not None) moves in the z = 0 plane:

* ``arm``: a chain of revolute-z joints at the origin. Link k is the segment [p_k, p_{k+1}] with
  p_0 = 0 and p_{k+1} = p_k + l_k (cos phi_k, sin phi_k), phi_k = q_0 + ... + q_k (absolute link
  angle [rad]), inflated by the link radius r (a capsule; r = 0 gives a plain segment).
* ``disk``: the point (x, y) inflated by its radius r.

Obstacles must be representable in 2-D: boxes rotated about z only, cylinders along z (disks) and
spheres centred on z = 0 -- what a 2-D scene produces once lifted to 3-D
(:data:`cspace_ompl.scene.PLANAR_HALF_HEIGHT`). Every distance here is the *3-D* signed distance of
those solids (what coal computes for the lifted scene) and is exact up to floating-point rounding.

Derivation (all bodies convex; ``sd`` = separation distance if disjoint, minus the translational
penetration depth PD otherwise):

1. Inflation. For convex K, sd(K (+) B_r, X) = sd(K, X) - r, both outside and inside, because
   A (+) B_r minus X (Minkowski difference) is (A - X) (+) B_r and the signed distance of the
   origin to a convex set grows by exactly r when the set is inflated by r. So a capsule is its
   segment minus r, a disk robot its centre minus r, a disk obstacle its centre minus R.

2. Segment S = [a, b] vs box B (centre 0, half extents (hx, hy), in the box frame). The Minkowski
   difference P = B - S is a convex hexagon whose edge normals are +-e1, +-e2 and +-n (n the unit
   normal of S); S meets B iff 0 is in P, and sd(S, B) = sd(0, P). Let
   G = max over those six u of [min_B u.y - max_S u.x] = max(gx, gy, gn) with
       gx = (|a_x + b_x| - |b_x - a_x|) / 2 - hx      (interval [a_x, b_x] vs [-hx, hx])
       gy = (|a_y + b_y| - |b_y - a_y|) / 2 - hy
       gn = |n.a| - (|n_x| hx + |n_y| hy)             (the line of S vs the box's support).
   If G <= 0 the origin is inside P (SAT with the complete set of edge normals) and, for a point
   inside a convex polygon, the distance to the boundary is the smallest support value over the
   edge normals: PD = min_u h_P(u) = -G, so sd = G exactly.
   If G > 0 they are disjoint and sd = |S - B| (Euclidean). A closest pair either has a segment
   endpoint (distance = point-box distance of a or b) or an interior point s of S with the box
   point c: then c - s is normal to S, so c is a support point of B in the direction from S to B,
   i.e. the box corner c* = sigma (sign n_x hx, sign n_y hy), sigma = sign(n.a), at distance gn from
   the line (any point of that edge when an edge is parallel to S: sliding along it keeps the
   distance). Hence sd = gn if gn > 0 and the foot of c* on the line lies within S, else
   min(|a - B|, |b - B|). Each candidate is the length of an actual segment-box vector, so none is
   below the true distance, and the true minimiser is among them.
   For a degenerate segment (a point) the n axis is absent: sd = max(gx, gy) inside, |a - B|
   outside.

3. Segment S vs disk (centre c, radius R): sd = |S - c| - R, by 1 (a disk is its centre (+) B_R,
   the segment has no interior so sd(S, c) = dist(S, c) >= 0).

4. Segment vs segment (self-collision pairs): the difference is a parallelogram with edge normals
   n_1, n_2; SAT over {n_1, n_2, d_1, d_2} (the directions d_i make the test complete for parallel
   segments; extra axes never change max_u -h_P(u) = -PD) gives sd = G inside, and the minimum
   of the four endpoint-to-segment distances outside.

5. 3-D lift. A box or cylinder occupying z in [z_lo, z_hi] (z_lo <= 0 <= z_hi) is its cross-section
   Q times that interval. For a body in the z = 0 plane inflated by r, the difference set is
   (Q - S) x [z_lo, z_hi] (+) B_r, and the depth of the origin in a product is the smaller of
   the depths in the factors, so the 3-D distance is max(sd_2D, z_lo, -z_hi) - r: the z faces
   only matter when they are closer than the planar escape (never with PLANAR_HALF_HEIGHT).
   Spheres centred on z = 0 are exactly disks for bodies in that plane (3 holds in 3-D).

All obstacle data is precomputed in :class:`PlanarBackend`'s constructor; the batch kernel works on
(links, obstacles, configurations) arrays with the configurations innermost, in chunks that stay
in cache, with preallocated buffers (no Python loop over configurations).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ConfigError
from ..robot import Robot
from ..scene import BOX, CYLINDER, SPHERE, Obstacle, Scene
from .base import DistanceBackend
from .tolerances import pair_bounds, pair_tolerances

__all__ = [
    "PlanarBackend",
    "PlanarObstacle",
    "capsule_box_signed_distance",
    "capsule_capsule_signed_distance",
    "capsule_disk_signed_distance",
    "planar_model_error",
    "planar_obstacle",
    "scalar_segment_box_sd",
]

#: Largest |quat x|, |quat y| accepted for a 2-D obstacle (rotation about z only).
QUAT_TOLERANCE = 1e-9
#: Slack [m] on "the obstacle's z extent contains the plane z = 0" and "the sphere is centred on it".
Z_TOLERANCE = 1e-9
#: Target number of (link, obstacle, configuration) elements per chunk of the batch kernel.
CHUNK_ELEMENTS = 1 << 15

#: What the private kernels take: float64 arrays that broadcast together, or plain floats (the
#: scalar reference passes floats).
_Floats = NDArray[np.float64] | float


# ====================================================================== pure functions
def _point_box_sq(x: _Floats, y: _Floats, hx: _Floats, hy: _Floats) -> np.ndarray:
    """Squared Euclidean distance [m^2] of points (x, y) to the box [-hx, hx] x [-hy, hy]."""
    qx = np.maximum(np.abs(x) - hx, 0.0)
    qy = np.maximum(np.abs(y) - hy, 0.0)
    return qx * qx + qy * qy


def _segment_box_frame(ax: _Floats, ay: _Floats, bx: _Floats, by: _Floats,
                       hx: _Floats, hy: _Floats) -> np.ndarray:
    """Signed distance [m] of the segment [a, b] to the box [-hx, hx] x [-hy, hy] (box frame).

    Implements item 2 of the module docstring; broadcasts over all arguments.
    """
    dx, dy = bx - ax, by - ay
    adx, ady = np.abs(dx), np.abs(dy)
    length = np.hypot(dx, dy)
    nondeg = length > 0.0
    gx = 0.5 * (np.abs(ax + bx) - adx) - hx
    gy = 0.5 * (np.abs(ay + by) - ady) - hy
    cross = ax * dy - ay * dx  # = -|d| (n . a) with n = (-dy, dx) / |d|
    with np.errstate(divide="ignore", invalid="ignore"):
        gn = np.where(nondeg, (np.abs(cross) - (ady * hx + adx * hy)) / np.where(nondeg, length, 1.0),
                      -np.inf)
    g = np.maximum(np.maximum(gx, gy), gn)
    # Support corner c* = sigma (sign(-dy) hx, sign(dx) hy), sigma = sign(n . a) = -sign(cross);
    # its foot on the line of S is at parameter tt / |d|^2.
    cx = np.copysign(hx, cross * dy)
    cy = -np.copysign(hy, cross * dx)
    tt = (cx - ax) * dx + (cy - ay) * dy
    corner = nondeg & (gn > 0.0) & (tt >= 0.0) & (tt <= length * length)
    ends = np.sqrt(np.minimum(_point_box_sq(ax, ay, hx, hy), _point_box_sq(bx, by, hx, hy)))
    return np.where(g > 0.0, np.where(corner, gn, ends), g)


def capsule_box_signed_distance(
    p0: ArrayLike,
    p1: ArrayLike,
    radius: ArrayLike,
    box_center: ArrayLike,
    box_half: ArrayLike,
    box_yaw: ArrayLike,
) -> np.ndarray:
    """Exact signed distance [m] between a 2-D capsule and a rotated box (rectangle).

    The capsule is the segment [p0, p1] inflated by ``radius`` (p0 == p1 gives a disk); the box is
    centred at ``box_center``, has half extents ``box_half`` along its own axes, and is rotated by
    ``box_yaw`` about z. The result is sd(segment, box) - radius (inflation, item 1 of the module
    docstring), with sd(segment, box) from item 2: the SAT gap G = max(gx, gy, gn) over the
    hexagon's edge normals is minus the penetration depth when G <= 0; when G > 0 the distance is
    gn if the box corner nearest the segment's line projects into the segment, else the nearer
    endpoint-to-box distance. Touching gives exactly 0 (up to rounding).

    Args:
        p0: Segment start (..., 2) [m].
        p1: Segment end (..., 2) [m].
        radius: Capsule radius (...) [m], >= 0.
        box_center: Box centre (..., 2) [m].
        box_half: Box half extents (..., 2) [m] along the box axes, >= 0.
        box_yaw: Box rotation about z (...) [rad].

    Returns:
        Signed distance (...) [m], broadcast over the leading dimensions: positive = separation,
        negative = minus the penetration depth.
    """
    p0 = np.asarray(p0, dtype=np.float64)
    p1 = np.asarray(p1, dtype=np.float64)
    center = np.asarray(box_center, dtype=np.float64)
    half = np.asarray(box_half, dtype=np.float64)
    yaw = np.asarray(box_yaw, dtype=np.float64)
    c, s = np.cos(yaw), np.sin(yaw)
    r0, r1 = p0 - center, p1 - center
    ax = c * r0[..., 0] + s * r0[..., 1]
    ay = c * r0[..., 1] - s * r0[..., 0]
    bx = c * r1[..., 0] + s * r1[..., 1]
    by = c * r1[..., 1] - s * r1[..., 0]
    return _segment_box_frame(ax, ay, bx, by, half[..., 0], half[..., 1]) - np.asarray(radius)


def _point_segment_distance(px: _Floats, py: _Floats, ax: _Floats, ay: _Floats,
                            bx: _Floats, by: _Floats) -> np.ndarray:
    """Euclidean distance [m] from points (px, py) to segments [a, b]; broadcasts."""
    dx, dy = bx - ax, by - ay
    vx, vy = px - ax, py - ay
    dd = dx * dx + dy * dy
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(dd > 0.0, (vx * dx + vy * dy) / np.where(dd > 0.0, dd, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.hypot(vx - t * dx, vy - t * dy)


def capsule_disk_signed_distance(
    p0: ArrayLike,
    p1: ArrayLike,
    radius: ArrayLike,
    center: ArrayLike,
    disk_radius: ArrayLike,
) -> np.ndarray:
    """Exact signed distance [m] between a 2-D capsule and a disk: |[p0, p1] - c| - R - r.

    Exact on both sides of zero: the Minkowski difference of the two is the segment (shifted by
    the centre) inflated by R + r (item 3 of the module docstring).

    Args:
        p0: Segment start (..., 2) [m].
        p1: Segment end (..., 2) [m].
        radius: Capsule radius (...) [m].
        center: Disk centre (..., 2) [m].
        disk_radius: Disk radius (...) [m].

    Returns:
        Signed distance (...) [m].
    """
    p0 = np.asarray(p0, dtype=np.float64)
    p1 = np.asarray(p1, dtype=np.float64)
    c = np.asarray(center, dtype=np.float64)
    d = _point_segment_distance(c[..., 0], c[..., 1], p0[..., 0], p0[..., 1], p1[..., 0], p1[..., 1])
    return d - np.asarray(disk_radius) - np.asarray(radius)


def _interval_gap(lo1: _Floats, hi1: _Floats, lo2: _Floats, hi2: _Floats) -> np.ndarray:
    """Signed gap [m] between intervals [lo1, hi1] and [lo2, hi2] (negative: overlap depth)."""
    return np.maximum(lo2 - hi1, lo1 - hi2)


def _segment_segment_sd(ax: _Floats, ay: _Floats, bx: _Floats, by: _Floats,
                        cx: _Floats, cy: _Floats, ex: _Floats, ey: _Floats) -> np.ndarray:
    """Signed distance [m] of segments [a, b] and [c, e] (item 4 of the module docstring)."""
    dist = np.minimum(
        np.minimum(_point_segment_distance(ax, ay, cx, cy, ex, ey),
                   _point_segment_distance(bx, by, cx, cy, ex, ey)),
        np.minimum(_point_segment_distance(cx, cy, ax, ay, bx, by),
                   _point_segment_distance(ex, ey, ax, ay, bx, by)))
    g = np.full(np.broadcast(ax, ay, bx, by, cx, cy, ex, ey).shape, -np.inf)
    for ux, uy in ((bx - ax, by - ay), (ex - cx, ey - cy)):
        length = np.hypot(ux, uy)
        ok = length > 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            ux = np.where(ok, ux / np.where(ok, length, 1.0), 0.0)
            uy = np.where(ok, uy / np.where(ok, length, 1.0), 0.0)
        for vx, vy in ((ux, uy), (-uy, ux)):  # the direction and the normal
            pa, pb = vx * ax + vy * ay, vx * bx + vy * by
            pc, pe = vx * cx + vy * cy, vx * ex + vy * ey
            gap = _interval_gap(np.minimum(pa, pb), np.maximum(pa, pb),
                                np.minimum(pc, pe), np.maximum(pc, pe))
            g = np.maximum(g, np.where(ok, gap, -np.inf))
    # g = -inf only when both segments are points: their distance is all there is.
    return np.where((g > 0.0) | np.isneginf(g), dist, g)


def capsule_capsule_signed_distance(
    p0: ArrayLike,
    p1: ArrayLike,
    q0: ArrayLike,
    q1: ArrayLike,
    radius_a: ArrayLike,
    radius_b: ArrayLike,
) -> np.ndarray:
    """Exact signed distance [m] between two 2-D capsules [p0, p1] (+) B_ra and [q0, q1] (+) B_rb.

    sd(segments) - ra - rb, with the segments' signed distance from SAT over both normals and both
    directions (minus the penetration depth of the parallelogram difference) when they meet, and
    the smallest endpoint-to-segment distance otherwise (item 4 of the module docstring).

    Args:
        p0, p1: First segment (..., 2) [m].
        q0, q1: Second segment (..., 2) [m].
        radius_a, radius_b: Capsule radii (...) [m].

    Returns:
        Signed distance (...) [m].
    """
    p0, p1, q0, q1 = (np.asarray(v, dtype=np.float64) for v in (p0, p1, q0, q1))
    sd = _segment_segment_sd(p0[..., 0], p0[..., 1], p1[..., 0], p1[..., 1],
                             q0[..., 0], q0[..., 1], q1[..., 0], q1[..., 1])
    return sd - np.asarray(radius_a) - np.asarray(radius_b)


# ====================================================================== obstacles in 2-D
@dataclass(frozen=True)
class PlanarObstacle:
    """An obstacle as the planar backend sees it.

    Attributes:
        kind: ``"box"`` or ``"disk"``.
        center: Centre (x, y) [m].
        half: Box half extents (hx, hy) [m] along the box axes; (R, R) for a disk.
        yaw: Box rotation about z [rad] (0 for a disk).
        z_clamp: max(z_lo, -z_hi) <= 0 [m]: the 3-D signed distance of a body in the z = 0 plane is
            max(sd_2D, z_clamp) - r (item 5 of the module docstring); -inf for spheres.
    """

    kind: str
    center: tuple[float, float]
    half: tuple[float, float]
    yaw: float
    z_clamp: float


def planar_obstacle(o: Obstacle, source: str = "<scene>") -> PlanarObstacle:
    """The 2-D description of a 3-D obstacle, or :class:`ConfigError` if it has none.

    Accepted: boxes rotated about z only (|quat x|, |quat y| <= 1e-9), cylinders along z, both
    with a z extent containing the plane z = 0, and spheres centred on z = 0.
    """
    def bad(why: str) -> ConfigError:
        return ConfigError(source, "backend", f"the planar backend cannot represent obstacle "
                                              f"{o.name!r} in 2-D: {why}")

    x, y, z = (float(v) for v in o.position)
    if o.kind == SPHERE:
        if abs(z) > Z_TOLERANCE:
            raise bad(f"sphere centred at z = {z:g} m, not on the plane z = 0")
        r = float(o.size[0])
        return PlanarObstacle("disk", (x, y), (r, r), 0.0, -math.inf)
    if o.kind not in (BOX, CYLINDER):
        raise bad(f"type {o.kind!r}; valid: box and cylinder rotated about z, sphere at z = 0")
    qx, qy, qz, qw = (float(v) for v in o.quat)
    if abs(qx) > QUAT_TOLERANCE or abs(qy) > QUAT_TOLERANCE:
        raise bad(f"rotated out of the plane (quat x = {qx:g}, y = {qy:g}; only yaw is allowed)")
    if qz == 0.0 and qw == 0.0:
        raise bad("zero quaternion")
    yaw = 2.0 * math.atan2(qz, qw)
    if o.kind == BOX:
        hx, hy, hz = (0.5 * float(v) for v in o.size)
        half = (hx, hy)
        kind = "box"
    else:
        r, length = float(o.size[0]), float(o.size[1])
        hz = 0.5 * length
        half = (r, r)
        kind, yaw = "disk", 0.0
    z_lo, z_hi = z - hz, z + hz
    if z_lo > Z_TOLERANCE or z_hi < -Z_TOLERANCE:
        raise bad(f"its z extent [{z_lo:g}, {z_hi:g}] m does not contain the plane z = 0")
    return PlanarObstacle(kind, (x, y), half, yaw, min(max(z_lo, -z_hi), 0.0))


def planar_model_error(o: Obstacle) -> float:
    """Bound [m] on the error of the planar model of an accepted obstacle (0 for a flat one).

    :func:`planar_obstacle` accepts small out-of-plane tilts and z offsets and ignores them. The
    obstacle is O = c + R(K) (K its solid in the local frame), the model O' = c + R'(K) with R'
    the rotation by the yaw 2 atan2(qz, qw) alone. R'^-1 R is a rotation by an angle phi with
    cos(phi / 2) = |(qz, qw)| (the 4-D dot product of the two unit quaternions), i.e.
    sin(phi / 2) = s = |(qx, qy)|, and |R p - R' p| = |(R'^-1 R - I) p| <= 2 s |p|: every point of
    O is within 2 s |p|max of a point of O' and conversely, which changes separation distances by
    at most that and penetration depths too (the support-function argument of bounds.py, item 3).
    |p|max is the half-diagonal of a box, sqrt(r^2 + h^2) for a cylinder. A z extent that misses
    the plane by up to ``Z_TOLERANCE`` (z_lo > 0 or z_hi < 0) is modelled as touching it (error
    max(z_lo, -z_hi, 0)); a sphere off the plane by |z| as a disk (error <= |z|). At the tolerances
    accepted the bound reaches 2e-8 m (a 20 m tall box tilted by quat x = 1e-9 with its centre
    10 m off the plane), 20x the backend's rounding allowance, so it is added to the tolerance.
    """
    x, y, z = (float(v) for v in o.position)
    if o.kind == SPHERE:
        return abs(z)
    s = math.hypot(float(o.quat[0]), float(o.quat[1]))
    if o.kind == BOX:
        hz = 0.5 * float(o.size[2])
        reach = 0.5 * math.sqrt(sum(float(v) * float(v) for v in o.size))
    else:
        hz = 0.5 * float(o.size[1])
        reach = math.hypot(float(o.size[0]), hz)
    return 2.0 * s * reach + max(z - hz, -(z + hz), 0.0)


# ====================================================================== scalar reference
def _scalar_point_box(px: float, py: float, hx: float, hy: float) -> float:
    qx, qy = abs(px) - hx, abs(py) - hy
    return math.hypot(max(qx, 0.0), max(qy, 0.0)) + min(max(qx, qy), 0.0)


def _scalar_box_frame(o: PlanarObstacle, x: float, y: float) -> tuple[float, float]:
    """The point (x, y) [m] in the frame of the box obstacle ``o`` (centre, then yaw)."""
    c, s = math.cos(o.yaw), math.sin(o.yaw)
    ox, oy = o.center
    return c * (x - ox) + s * (y - oy), c * (y - oy) - s * (x - ox)


def _scalar_point_segment(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    dx, dy = bx - ax, by - ay
    dd = dx * dx + dy * dy
    t = 0.0 if dd == 0.0 else min(max(((px - ax) * dx + (py - ay) * dy) / dd, 0.0), 1.0)
    return math.hypot(px - ax - t * dx, py - ay - t * dy)


def scalar_segment_box_sd(ax: float, ay: float, bx: float, by: float, hx: float, hy: float) -> float:
    """Plain-Python signed distance [m] of segment [a, b] and box [-hx, hx] x [-hy, hy].

    The textbook form, independent of the vectorised kernel: SAT on {e1, e2, n} decides
    intersection; disjoint: min over the two endpoint-to-box and four corner-to-segment distances;
    intersecting: minus PD = min over u in {+-e1, +-e2, +-n} of h_S(u) + h_B(-u).
    """
    dx, dy = bx - ax, by - ay
    length = math.hypot(dx, dy)
    if length == 0.0:
        return _scalar_point_box(ax, ay, hx, hy)
    axes = [(1.0, 0.0), (0.0, 1.0), (-dy / length, dx / length)]
    pd = math.inf
    for ux, uy in axes:
        for sgn in (1.0, -1.0):
            vx, vy = sgn * ux, sgn * uy
            h_s = max(vx * ax + vy * ay, vx * bx + vy * by)
            h_b = abs(vx) * hx + abs(vy) * hy  # support of the centred box, h_B(-v) = h_B(v)
            pd = min(pd, h_s + h_b)
    # pd < 0 cannot happen; pd > 0 for every axis pair means every slab overlaps -> intersecting
    separated = False
    for ux, uy in axes:
        pa, pb = ux * ax + uy * ay, ux * bx + uy * by
        hb = abs(ux) * hx + abs(uy) * hy
        if min(pa, pb) > hb or max(pa, pb) < -hb:
            separated = True
    if not separated:
        return -pd
    best = min(_scalar_point_box(ax, ay, hx, hy), _scalar_point_box(bx, by, hx, hy))
    for cx in (-hx, hx):
        for cy in (-hy, hy):
            best = min(best, _scalar_point_segment(cx, cy, ax, ay, bx, by))
    return best


# ====================================================================== the backend
class PlanarBackend(DistanceBackend):
    """Exact signed distances for planar arms and disks against 2-D obstacles, vectorised.

    Pairs follow :func:`cspace_ompl.distance.base.build_pairs`: link-major robot-obstacle pairs,
    then self-collision pairs (capsule-capsule). ``pair_tolerance`` per pair:
    tol_p = 1e-9 + 2^-40 M_p + planar_model_error(o) (:mod:`.tolerances`). The formulas above are
    closed forms of a few dozen sums, products, square roots and trigonometric functions of
    coordinates of norm at most M_p (link positions, obstacle centres and half extents, and the
    obstacle's own stored centre, (min + max) / 2 rounded by up to half an ulp of it), so their
    rounding is a small multiple of eps M_p, far below 2^-40 M_p; the 1e-9 m is the former
    absolute allowance (about 1e-15 m of rounding at robot scale, a margin kept for scenes near
    the origin), and :func:`planar_model_error` the model error of an obstacle accepted slightly
    out of the plane (a tilted obstacle off the plane exceeds 1e-9 m 20-fold). An absolute 1e-9 m
    alone was not enough: at x ~ 2^26 m a penetration of 6e-9 m came out as +1.5e-9 m.
    Safe to call from several threads at once (scratch buffers are per thread).

    Raises:
        ConfigError: The robot is not planar, or an obstacle is not representable in 2-D.
    """

    name = "planar"
    base_tolerance = 1e-9
    trusts_depth = True  # closed-form penetration depths (module docstring)

    def __init__(self, robot: Robot, scene: Scene) -> None:
        super().__init__(robot, scene)
        source = scene.source or "<scene>"
        spec = robot.planar
        if spec is None:
            raise ConfigError(source, "backend", f"robot {robot.name!r} is not planar; "
                                                 "use the coal or fcl backend")
        self.kind = spec.kind
        self.radius = float(spec.radius)
        self.obstacles = tuple(planar_obstacle(o, source) for o in scene.obstacles)
        model_error = [planar_model_error(o) for o in scene.obstacles]
        base = np.array([0.0 if p.self_pair else model_error[p.b] for p in self.pairs])
        self.set_tolerances(pair_tolerances(pair_bounds(robot, scene, self.pairs),
                                            self.base_tolerance + base, 0.0))
        model = robot.model
        geoms = robot.geom_model.geometryObjects
        if spec.kind == "arm":
            n_links = len(spec.links)
            if model.njoints != n_links + 1 or len(geoms) != n_links or any(
                    int(g.parentJoint) != k + 1 for k, g in enumerate(geoms)):
                raise ConfigError(source, "backend", f"robot {robot.name!r}: the planar arm's model "
                                                     "does not match its description")
            self.lengths = np.asarray(spec.links, dtype=np.float64)
            # Angles of the joints not planned over, from q_fixed (continuous: (cos, sin)).
            base = np.zeros(n_links)
            for k in range(n_links):
                iq = int(model.idx_qs[k + 1])
                if int(model.nqs[k + 1]) == 2:
                    base[k] = math.atan2(robot.q_fixed[iq + 1], robot.q_fixed[iq])
                else:
                    base[k] = robot.q_fixed[iq]
            self._angle_base = base
            self._angle_of_col = np.array([j.joint_id - 1 for j in robot.planning_joints], dtype=np.intp)
            self._all_planned = bool(np.array_equal(self._angle_of_col, np.arange(n_links)))
        elif spec.kind == "disk":
            if len(geoms) != 1 or model.njoints != 3:
                raise ConfigError(source, "backend", f"robot {robot.name!r}: the planar disk's model "
                                                     "does not match its description")
            n_links = 1
            self.lengths = np.zeros(0)
            # Planning joint -> coordinate (the x joint is the first joint of the model).
            self._pos_base = np.array([robot.q_fixed[int(model.idx_qs[1])],
                                       robot.q_fixed[int(model.idx_qs[2])]])
            self._pos_of_col = np.array([j.joint_id - 1 for j in robot.planning_joints], dtype=np.intp)
        else:
            raise ConfigError(source, "backend", f"unknown planar robot kind {spec.kind!r}")
        self.n_links = n_links
        n_obs = len(self.obstacles)
        # Column of pair (link k, obstacle j) in the output, per obstacle group.
        boxes = [j for j, o in enumerate(self.obstacles) if o.kind == "box"]
        disks = [j for j, o in enumerate(self.obstacles) if o.kind == "disk"]
        self._box_idx = np.array(boxes, dtype=np.intp)
        self._disk_idx = np.array(disks, dtype=np.intp)
        self._box_cols = (np.arange(n_links)[:, None] * n_obs + self._box_idx[None, :]).reshape(-1)
        self._disk_cols = (np.arange(n_links)[:, None] * n_obs + self._disk_idx[None, :]).reshape(-1)
        self.self_pairs = tuple((p.a, p.b) for p in self.pairs if p.self_pair)
        self._self_col0 = n_links * n_obs
        if self.self_pairs and spec.kind != "arm":
            raise ConfigError(source, "backend", "self-collision pairs need an arm")

        def col(vals: list[float], idx: list[int]) -> np.ndarray:  # (J, 1) per-obstacle constants
            return np.asarray([vals[j] for j in idx], dtype=np.float64).reshape(-1, 1)

        obs = self.obstacles
        self._bcx = col([o.center[0] for o in obs], boxes)
        self._bcy = col([o.center[1] for o in obs], boxes)
        self._bhx = col([o.half[0] for o in obs], boxes)
        self._bhy = col([o.half[1] for o in obs], boxes)
        self._bcos = col([math.cos(o.yaw) for o in obs], boxes)
        self._bsin = col([math.sin(o.yaw) for o in obs], boxes)
        # Box-frame offset of the world origin: X = cos*x + sin*y - X0, Y = cos*y - sin*x - Y0.
        self._bX0 = self._bcos * self._bcx + self._bsin * self._bcy
        self._bY0 = self._bcos * self._bcy - self._bsin * self._bcx
        self._bP0 = _point_box_sq(-self._bX0, -self._bY0, self._bhx, self._bhy)
        self._bzc = col([o.z_clamp for o in obs], boxes)
        self._b2hx = 2.0 * self._bhx
        self._b2hy = 2.0 * self._bhy
        self._baligned = bool(np.all(self._bsin == 0.0) and np.all(self._bcos == 1.0))
        self._dcx = col([o.center[0] for o in obs], disks)
        self._dcy = col([o.center[1] for o in obs], disks)
        self._dR = col([o.half[0] for o in obs], disks)
        self._dzc = col([o.z_clamp for o in obs], disks)
        # (L, 1, 1) per-link constants: 2 / l and l^2.
        if spec.kind == "arm":
            self._two_over_len = (2.0 / self.lengths).reshape(-1, 1, 1)
            self._len_sq = (self.lengths ** 2).reshape(-1, 1, 1)
        lj = n_links * max(len(boxes), len(disks), 1)
        self.chunk = max(256, CHUNK_ELEMENTS // lj)
        # Scratch buffers per (thread, chunk length): concurrent calls from threads stay separate.
        self._ws: dict[tuple[int, int], dict[str, np.ndarray]] = {}

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_ws"] = {}
        return state

    # ------------------------------------------------------------------ batch kernel
    def _pair_distances(self, Q: np.ndarray) -> np.ndarray:
        m = Q.shape[0]
        out = np.empty((m, len(self.pairs)), dtype=np.float64)
        step = self.chunk
        for c0 in range(0, m, step):  # chunks of configurations, not single ones
            c1 = min(c0 + step, m)
            if self.kind == "arm":
                self._arm_chunk(Q[c0:c1], out[c0:c1])
            else:
                self._disk_chunk(Q[c0:c1], out[c0:c1])
        return out

    def _buffers(self, M: int) -> dict[str, np.ndarray]:
        key = (threading.get_ident(), M)
        ws = self._ws.get(key)
        if ws is None:
            L, Jb = self.n_links, len(self._box_idx)
            ws = {"ang": np.empty((L, M)), "c": np.empty((L, M)), "s": np.empty((L, M)),
                  "px": np.zeros((L + 1, M)), "py": np.zeros((L + 1, M))}
            if Jb:
                pts = (L + 1, Jb, M)
                for k in ("X", "Y", "PB"):
                    ws[k] = np.empty(pts)
                lnk = (L, Jb, M)
                for k in ("dx", "dy", "adx", "ady", "g", "t1", "t2", "t3", "t4"):
                    ws[k] = np.empty(lnk)
                for k in ("b1", "b2"):
                    ws[k] = np.empty(lnk, dtype=bool)
                ws["adx1"] = np.empty((L, 1, M))
                ws["ady1"] = np.empty((L, 1, M))
            if len(self._ws) > 8:
                self._ws.clear()
            self._ws[key] = ws
        return ws

    def _arm_points(self, Q: np.ndarray, ws: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """World joint positions px, py (L + 1, M) [m] of the arm; also ws["c"], ws["s"] = link vectors."""
        ang, c, s, px, py = ws["ang"], ws["c"], ws["s"], ws["px"], ws["py"]
        if self._all_planned:
            np.cumsum(Q.T, axis=0, out=ang)
        else:
            ang[:] = self._angle_base[:, None]
            ang[self._angle_of_col] = Q.T
            np.cumsum(ang, axis=0, out=ang)
        np.cos(ang, out=c)
        np.sin(ang, out=s)
        lengths = self.lengths[:, None]
        c *= lengths
        s *= lengths
        np.cumsum(c, axis=0, out=px[1:])
        np.cumsum(s, axis=0, out=py[1:])
        return px, py

    def _arm_chunk(self, Q: np.ndarray, out: np.ndarray) -> None:
        M = Q.shape[0]
        ws = self._buffers(M)
        px, py = self._arm_points(Q, ws)
        r = self.radius
        if len(self._box_idx):
            res = self._arm_boxes(px, py, ws)
            out[:, self._box_cols] = res.reshape(-1, M).T
        if len(self._disk_idx):
            # |segment - c| - R, then the z clamp, then the link radius (items 3 and 5).
            ax, ay = px[:-1, None, :], py[:-1, None, :]
            dx, dy = ws["c"][:, None, :], ws["s"][:, None, :]
            vx = self._dcx - ax
            vy = self._dcy - ay
            t = vx * dx
            t += vy * dy
            t /= self._len_sq
            np.clip(t, 0.0, 1.0, out=t)
            vx -= t * dx
            vy -= t * dy
            np.hypot(vx, vy, out=vx)
            vx -= self._dR
            np.maximum(vx, self._dzc, out=vx)
            vx -= r
            out[:, self._disk_cols] = vx.reshape(-1, M).T
        for k, (a, b) in enumerate(self.self_pairs):
            sd = _segment_segment_sd(px[a], py[a], px[a + 1], py[a + 1],
                                     px[b], py[b], px[b + 1], py[b + 1])
            out[:, self._self_col0 + k] = sd - 2.0 * r

    def _arm_boxes(self, px: np.ndarray, py: np.ndarray, ws: dict[str, np.ndarray]) -> np.ndarray:
        """Signed distances (L, Jb, M) [m] of every link to every box (item 2, then 5 and 1)."""
        X, Y, PB = ws["X"], ws["Y"], ws["PB"]
        dx, dy, adx, ady = ws["dx"], ws["dy"], ws["adx"], ws["ady"]
        g, t1, t2, t3, t4, b1, b2 = (ws[k] for k in ("g", "t1", "t2", "t3", "t4", "b1", "b2"))
        hx, hy = self._bhx, self._bhy
        # Joint positions in every box frame; the base p_0 = 0 is a constant.
        X[0] = -self._bX0
        Y[0] = -self._bY0
        Xp, Yp = X[1:], Y[1:]
        wx, wy = px[1:, None, :], py[1:, None, :]
        if self._baligned:
            np.subtract(wx, self._bcx, out=Xp)
            np.subtract(wy, self._bcy, out=Yp)
        else:
            T = PB[1:]  # scratch
            np.multiply(wx, self._bcos, out=Xp)
            np.multiply(wy, self._bsin, out=T)
            Xp += T
            Xp -= self._bX0
            np.multiply(wy, self._bcos, out=Yp)
            np.multiply(wx, self._bsin, out=T)
            Yp -= T
            Yp -= self._bY0
        # Squared point-box distances of every joint position.
        PB[0] = self._bP0
        for k in range(1, self.n_links + 1):  # small loop over joints; each op spans (Jb, M)
            Pk, Tk = PB[k], t1[k - 1]
            np.abs(X[k], out=Pk)
            Pk -= hx
            np.maximum(Pk, 0.0, out=Pk)
            Pk *= Pk
            np.abs(Y[k], out=Tk)
            Tk -= hy
            np.maximum(Tk, 0.0, out=Tk)
            Tk *= Tk
            Pk += Tk
        Ax, Ay, Bx, By = X[:-1], Y[:-1], X[1:], Y[1:]
        # Link vectors d = b - a in the box frames, rotated from the world link vectors rather than
        # subtracted, so that |d| = l to rounding even for a short link far from the box.
        cw, sw = ws["c"][:, None, :], ws["s"][:, None, :]
        if self._baligned:  # (L, 1, M): shared by all boxes
            dx, dy = cw, sw
            adx, ady = ws["adx1"], ws["ady1"]
        else:
            np.multiply(cw, self._bcos, out=dx)
            np.multiply(sw, self._bsin, out=t1)
            dx += t1
            np.multiply(sw, self._bcos, out=dy)
            np.multiply(cw, self._bsin, out=t1)
            dy -= t1
        np.abs(dx, out=adx)
        np.abs(dy, out=ady)
        # g = 2 max(gx, gy)
        np.add(Ax, Bx, out=g)
        np.abs(g, out=g)
        g -= adx
        g -= self._b2hx
        np.add(Ay, By, out=t1)
        np.abs(t1, out=t1)
        t1 -= ady
        t1 -= self._b2hy
        np.maximum(g, t1, out=g)
        # t1 = cross = a_x d_y - a_y d_x ; t2 = 2 gn = 2 (|cross| - (|dy| hx + |dx| hy)) / l
        np.multiply(Ax, dy, out=t1)
        np.multiply(Ay, dx, out=t2)
        t1 -= t2
        np.abs(t1, out=t2)
        np.multiply(ady, hx, out=t3)
        t2 -= t3
        np.multiply(adx, hy, out=t3)
        t2 -= t3
        t2 *= self._two_over_len
        np.maximum(g, t2, out=g)  # g = 2 G
        # Support corner c* = (copysign(hx, cross dy), -copysign(hy, cross dx)); tt = (c* - a).d
        np.multiply(t1, dy, out=t3)
        np.copysign(hx, t3, out=t3)
        t3 -= Ax
        t3 *= dx
        np.multiply(t1, dx, out=t4)
        np.copysign(hy, t4, out=t4)
        t4 += Ay
        t4 *= dy
        t3 -= t4  # tt
        np.greater_equal(t3, 0.0, out=b1)
        np.less_equal(t3, self._len_sq, out=b2)
        b1 &= b2
        np.greater(t2, 0.0, out=b2)
        b1 &= b2  # the corner candidate is the distance
        # Endpoint candidate, doubled: 2 sqrt(min(PB_a, PB_b)).
        np.minimum(PB[:-1], PB[1:], out=t4)
        np.sqrt(t4, out=t4)
        t4 *= 2.0
        np.copyto(t4, t2, where=b1)
        np.less_equal(g, 0.0, out=b2)
        np.copyto(t4, g, where=b2)  # t4 = 2 sd(segment, box)
        t4 *= 0.5
        np.maximum(t4, self._bzc, out=t4)
        if self.radius:
            t4 -= self.radius
        return t4

    def _disk_chunk(self, Q: np.ndarray, out: np.ndarray) -> None:
        M = Q.shape[0]
        pos = np.empty((2, M))
        pos[:] = self._pos_base[:, None]
        pos[self._pos_of_col] = Q.T
        x, y = pos[0][None, :], pos[1][None, :]
        r = self.radius
        if len(self._box_idx):
            if self._baligned:
                X = x - self._bcx
                Y = y - self._bcy
            else:
                X = x * self._bcos + y * self._bsin - self._bX0
                Y = y * self._bcos - x * self._bsin - self._bY0
            np.abs(X, out=X)
            X -= self._bhx
            np.abs(Y, out=Y)
            Y -= self._bhy
            inside = np.minimum(np.maximum(X, Y), 0.0)
            np.maximum(X, 0.0, out=X)
            np.maximum(Y, 0.0, out=Y)
            sd = np.hypot(X, Y)
            sd += inside
            np.maximum(sd, self._bzc, out=sd)
            sd -= r
            out[:, self._box_cols] = sd.T
        if len(self._disk_idx):
            sd = np.hypot(x - self._dcx, y - self._dcy)
            sd -= self._dR
            np.maximum(sd, self._dzc, out=sd)
            sd -= r
            out[:, self._disk_cols] = sd.T

    # ------------------------------------------------------------------ scalar reference
    def pair_distances_scalar(self, q: np.ndarray) -> np.ndarray:
        """Signed distance [m] of every pair at one configuration, in plain Python (slow).

        An independent reference for the vectorised kernel (the textbook formulas of
        :func:`scalar_segment_box_sd`) and the baseline of ``scripts/bench_planar.py``.
        """
        qf = [float(v) for v in np.asarray(q, dtype=np.float64).reshape(-1)]
        if self.kind == "arm":
            ang = [float(v) for v in self._angle_base]
            for col, k in enumerate(self._angle_of_col):
                ang[int(k)] = qf[col]
            pts = [(0.0, 0.0)]
            phi = 0.0
            for k, length in enumerate(self.lengths):
                phi += ang[k]
                x, y = pts[-1]
                pts.append((x + float(length) * math.cos(phi), y + float(length) * math.sin(phi)))
            segs = [(pts[k], pts[k + 1]) for k in range(self.n_links)]
        else:
            pos = [float(v) for v in self._pos_base]
            for col, k in enumerate(self._pos_of_col):
                pos[int(k)] = qf[col]
            segs = [((pos[0], pos[1]), (pos[0], pos[1]))]
        out = []
        for (ax, ay), (bx, by) in segs:
            for o in self.obstacles:
                if o.kind == "box":
                    fa, fb = _scalar_box_frame(o, ax, ay), _scalar_box_frame(o, bx, by)
                    sd = scalar_segment_box_sd(fa[0], fa[1], fb[0], fb[1], o.half[0], o.half[1])
                else:
                    sd = _scalar_point_segment(o.center[0], o.center[1], ax, ay, bx, by) - o.half[0]
                out.append(max(sd, o.z_clamp) - self.radius)
        for a, b in self.self_pairs:
            (ax, ay), (bx, by) = segs[a]
            (cx, cy), (ex, ey) = segs[b]
            out.append(float(_segment_segment_sd(ax, ay, bx, by, cx, cy, ex, ey)) - 2.0 * self.radius)
        return np.array(out)
