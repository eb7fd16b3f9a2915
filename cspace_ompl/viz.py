"""Pictures of maps and plans (matplotlib, Agg canvas; nothing is ever shown on screen).

* :func:`plot_map`: a map's certified labels on a 2-D slice of C-space (other joints held at
  ``slice_at``), tree leaves outlined, and optionally the exact collision image sampled at the same
  pixels beside it. The sampled image is a picture, not a certificate.
* :func:`plot_plan`: a path in C-space (over the labels of a 2-D map), the robot along the path
  in its workspace for planar robots, and for spatial robots joint traces beside a 3-D workspace
  view (obstacles, the arm as a stick figure with its link bodies at a few poses, the
  end-effector trace).

Figures are built on :class:`matplotlib.figure.Figure` with an Agg canvas, so importing this module
changes no global matplotlib state (no pyplot).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Polygon, Rectangle
from matplotlib.ticker import MaxNLocator
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

from .distance.shapes import coal_shape, quat_to_matrix
from .errors import ConfigError
from .io_util import atomic_savefig, check_output_path
from .maps.cells import Label
from .maps.grid import UniformGrid
from .maps.tree import CellTree
from .robot import PRISMATIC

logger = logging.getLogger(__name__)

#: Colours of the labels, indexed by the stored integer (UNKNOWN, FREE, OCCUPIED).
LABEL_COLOURS = ("#f2b134", "#e8f4e2", "#3b3b48")
EXACT_COLOURS = ("#e8f4e2", "#b23a48")  # sampled free, sampled in collision
_LABEL_CMAP = ListedColormap(LABEL_COLOURS)
_EXACT_CMAP = ListedColormap(EXACT_COLOURS)

#: Tree leaves drawn at most (beyond this the outlines would be a solid smear).
MAX_OUTLINES = 20000


def joint_axis_label(robot, j: int) -> str:
    """``"<joint name> [rad]"`` (``[m]`` for prismatic joints)."""
    pj = robot.planning_joints[j]
    return f"{pj.name} [{'m' if pj.kind == PRISMATIC else 'rad'}]"


def picture_suffixes() -> tuple[str, ...]:
    """Extensions (without the dot) a picture may be written as: the Agg canvas's formats."""
    return tuple(sorted(FigureCanvasAgg.get_supported_filetypes()))


def check_picture_path(path: str | Path, field: str = "out") -> Path:
    """Refuse, before any drawing, a picture path that cannot be written
    (:func:`cspace_ompl.io_util.check_output_path` with :func:`picture_suffixes`)."""
    return check_output_path(path, field, picture_suffixes())


def _save(fig: Figure, out_path: str | Path, dpi: int = 110) -> Path:
    """Write the figure atomically (a reader never sees half a picture), in the format its
    extension names."""
    out = check_picture_path(out_path)
    FigureCanvasAgg(fig)
    return atomic_savefig(fig, out, dpi=dpi)


def _check_dims(robot, dims: Sequence[int]) -> tuple[int, int]:
    if len(dims) != 2 or len(set(dims)) != 2 or not all(0 <= d < robot.n for d in dims):
        raise ConfigError("<argument>", "dims",
                          f"expected two different joint indices in 0..{robot.n - 1}, got {list(dims)}")
    return int(dims[0]), int(dims[1])


def _slice_point(robot, lower, upper, slice_at) -> np.ndarray:
    centre = (np.asarray(lower) + np.asarray(upper)) / 2
    if slice_at is None:
        return centre
    s = np.asarray(slice_at, dtype=np.float64).reshape(-1)
    if s.shape != (robot.n,):
        raise ConfigError("<argument>", "slice_at",
                          f"expected {robot.n} values (one per joint: {', '.join(robot.joint_names)})")
    return s


def _pixel_grid(lower, upper, dims, base, res) -> tuple[np.ndarray, np.ndarray]:
    """Configurations at pixel centres (ry * rx, n) and the extent of the slice."""
    i, j = dims
    rx, ry = res
    xs = lower[i] + (np.arange(rx) + 0.5) * (upper[i] - lower[i]) / rx
    ys = lower[j] + (np.arange(ry) + 0.5) * (upper[j] - lower[j]) / ry
    X, Y = np.meshgrid(xs, ys)  # rows: y, columns: x
    Q = np.repeat(base[None, :], X.size, axis=0)
    Q[:, i] = X.ravel()
    Q[:, j] = Y.ravel()
    return Q, np.array([lower[i], upper[i], lower[j], upper[j]])


def _default_resolution(m, dims) -> tuple[int, int]:
    if isinstance(m, UniformGrid):
        res = m.resolution
        return int(min(res[dims[0]], 1024)), int(min(res[dims[1]], 1024))
    return 256, 256


def _label_legend(ax, fractions=None) -> None:
    names = {int(Label.UNKNOWN): "UNKNOWN", int(Label.FREE): "FREE (certified)",
             int(Label.OCCUPIED): "OCCUPIED (certified)"}
    handles = []
    for v in (int(Label.FREE), int(Label.OCCUPIED), int(Label.UNKNOWN)):
        text = names[v]
        if fractions is not None:
            frac = {int(Label.FREE): fractions.free, int(Label.OCCUPIED): fractions.occupied,
                    int(Label.UNKNOWN): fractions.unknown}[v]
            text += f" {100 * frac:.1f}%"
        handles.append(Patch(facecolor=LABEL_COLOURS[v], edgecolor="#777777", label=text))
    ax.legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.9)


def _draw_labels(ax, m, dims, base, res) -> np.ndarray:
    Q, extent = _pixel_grid(m.lower, m.upper, dims, base, res)
    L = np.asarray(m.labels(Q), dtype=np.uint8).reshape(res[1], res[0])
    ax.imshow(L, origin="lower", extent=extent, cmap=_LABEL_CMAP, vmin=-0.5, vmax=2.5,
              interpolation="nearest", aspect="auto")
    return extent


def _draw_leaves(ax, m, dims, base) -> None:
    lo, hi, _lab = m.leaves()
    others = [k for k in range(m.robot.n) if k not in dims]
    if others:
        sel = np.all((lo[:, others] <= base[others]) & (base[others] <= hi[:, others]), axis=1)
        lo, hi = lo[sel], hi[sel]
    if lo.shape[0] > MAX_OUTLINES:
        logger.info("%d leaves on the slice: outlines skipped (more than %d)", lo.shape[0], MAX_OUTLINES)
        return
    i, j = dims
    rects = [Rectangle((a[i], a[j]), b[i] - a[i], b[j] - a[j]) for a, b in zip(lo, hi)]
    ax.add_collection(PatchCollection(rects, facecolor="none", edgecolor="#55555566", linewidth=0.3))


def plot_map(map, out_path: str | Path, dims: Sequence[int] = (0, 1), slice_at=None, exact=None,
             resolution: int | Sequence[int] | None = None, title: str | None = None) -> Path:
    """Draw a map's labels on a 2-D slice, optionally beside the sampled exact collision image.

    Args:
        map: Any :class:`~cspace_ompl.maps.base.CertifiedMap` (grid, tree, covering).
        out_path: PNG file to write.
        dims: The two joints (indices) spanned by the picture.
        slice_at: Full configuration (n,) giving the other joints' values (default: box centre).
        exact: An :class:`~cspace_ompl.distance.ExactDistance`: adds a panel with the exact
            collision verdict at every pixel centre (a sampled picture, not a certificate).
        resolution: Pixels per axis (int or (x, y)); default: the grid's cells, else 256.
        title: Figure title (default: robot name, map kind and certified fractions).

    Returns:
        The path written.
    """
    robot = map.robot
    dims = _check_dims(robot, dims)
    base = _slice_point(robot, map.lower, map.upper, slice_at)
    if resolution is None:
        res = _default_resolution(map, dims)
    else:
        r = np.atleast_1d(np.asarray(resolution, dtype=np.int64))
        res = (int(r[0]), int(r[-1]))
    panels = 2 if exact is not None else 1
    fig = Figure(figsize=(5.2 * panels, 4.8), layout="constrained")
    axes = fig.subplots(1, panels, squeeze=False)[0]
    ax = axes[0]
    extent = _draw_labels(ax, map, dims, base, res)
    if isinstance(map, CellTree):
        _draw_leaves(ax, map, dims, base)
    vf = map.volume_fractions()
    _label_legend(ax, vf)
    ax.set_xlabel(joint_axis_label(robot, dims[0]))
    ax.set_ylabel(joint_axis_label(robot, dims[1]))
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    sub = f"certified labels ({map.kind}, {map.bound_kind} bound)"
    if robot.n > 2:
        fixed = ", ".join(f"{robot.joint_names[k]}={base[k]:.2f}" for k in range(robot.n) if k not in dims)
        sub += f"\nslice: {fixed}"
    ax.set_title(sub, fontsize=9)
    if exact is not None:
        Q, _ = _pixel_grid(map.lower, map.upper, dims, base, res)
        coll = np.asarray(exact.in_collision_batch(Q), dtype=np.uint8).reshape(res[1], res[0])
        ax2 = axes[1]
        ax2.imshow(coll, origin="lower", extent=extent, cmap=_EXACT_CMAP, vmin=-0.5, vmax=1.5,
                   interpolation="nearest", aspect="auto")
        ax2.set_title(f"exact collision (sampled, {res[0]}x{res[1]} pixel centres)", fontsize=9)
        ax2.set_xlabel(joint_axis_label(robot, dims[0]))
        ax2.set_ylabel(joint_axis_label(robot, dims[1]))
        ax2.legend(handles=[Patch(facecolor=EXACT_COLOURS[0], edgecolor="#777777",
                                  label="free at pixel centre"),
                            Patch(facecolor=EXACT_COLOURS[1], edgecolor="#777777",
                                  label="collision at pixel centre")],
                   loc="upper right", fontsize=7, framealpha=0.9)
    fig.suptitle(title or f"{robot.name}: {100 * vf.free:.1f}% free, {100 * vf.occupied:.1f}% occupied "
                          f"certified, {vf.queries} distance queries", fontsize=10)
    return _save(fig, out_path)


# ============================================================================ plans
def densify(robot, path: np.ndarray, step: float = 0.02) -> np.ndarray:
    """Points along a path every ``step`` [rad or m] at most, continuous joints the short way
    round and wrapped into [-pi, pi)."""
    P = np.asarray(path, dtype=np.float64).reshape(-1, robot.n)
    if P.shape[0] < 2:
        return robot.wrap(P)
    out = [P[:1]]
    for a, b in zip(P[:-1], P[1:]):
        d = robot.difference(a, b)
        k = max(1, int(math.ceil(float(np.max(np.abs(d))) / step)))
        t = np.linspace(0.0, 1.0, k + 1)[1:, None]
        out.append(a + t * d)
    return robot.wrap(np.concatenate(out))


def break_wraps(P: np.ndarray, wraps: np.ndarray) -> np.ndarray:
    """Insert NaN rows where a wrapped coordinate jumps by more than pi (the line crosses +-pi)."""
    if P.shape[0] < 2:
        return P
    jump = np.any(np.abs(np.diff(P[:, wraps], axis=0)) > math.pi, axis=1) if wraps.any() else \
        np.zeros(P.shape[0] - 1, dtype=bool)
    if not jump.any():
        return P
    rows = []
    for k in range(P.shape[0]):
        rows.append(P[k])
        if k < P.shape[0] - 1 and jump[k]:
            rows.append(np.full(P.shape[1], np.nan))
    return np.array(rows)


def _yaw(quat) -> float:
    x, y, z, w = quat
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _draw_obstacles(ax, scene) -> None:
    patches = []
    for o in scene.obstacles:
        if o.kind == "box":
            sx, sy = o.size[0] / 2, o.size[1] / 2
            c, s = math.cos(_yaw(o.quat)), math.sin(_yaw(o.quat))
            corners = [(o.position[0] + c * u - s * v, o.position[1] + s * u + c * v)
                       for u, v in ((-sx, -sy), (sx, -sy), (sx, sy), (-sx, sy))]
            patches.append(Polygon(corners, closed=True))
        elif o.kind in ("cylinder", "sphere"):
            patches.append(Circle((o.position[0], o.position[1]), o.size[0]))
        else:
            logger.info("obstacle %s (%s) not drawn in the planar workspace", o.name, o.kind)
    ax.add_collection(PatchCollection(patches, facecolor="#8a8fa3", edgecolor="#3b3b48", linewidth=1.0))


def _robot_segments(robot, q) -> tuple[list[np.ndarray], list[tuple[np.ndarray, float]]]:
    """Workspace drawing of a planar robot: capsule axes (2, 2) and spheres (centre, radius)."""
    segs, disks = [], []
    for g, M in zip(robot.geom_model.geometryObjects, robot.geometry_placements(q)):
        shape = g.geometry
        t = np.asarray(M.translation)
        kind = type(shape).__name__
        if kind in ("Capsule", "Cylinder"):
            axis = np.asarray(M.rotation)[:, 2] * float(shape.halfLength)
            segs.append(np.array([(t - axis)[:2], (t + axis)[:2]]))
        elif kind == "Sphere":
            disks.append((t[:2], float(shape.radius)))
    return segs, disks


def _draw_robot(ax, robot, q, colour, alpha, lw, zorder) -> None:
    segs, disks = _robot_segments(robot, q)
    if segs:
        ax.add_collection(LineCollection(segs, colors=colour, alpha=alpha, linewidths=lw,
                                         capstyle="round", zorder=zorder))
        joints = np.array([s[0] for s in segs] + [segs[-1][1]])
        ax.plot(joints[:, 0], joints[:, 1], "o", color=colour, alpha=alpha, ms=3, zorder=zorder + 0.1)
    for c, r in disks:
        ax.add_patch(Circle(tuple(c), r, facecolor=colour, alpha=alpha * 0.6, edgecolor=colour,
                            zorder=zorder))


def _workspace_panel(ax, problem, dense_path: np.ndarray, count: int = 8) -> None:
    robot = problem.robot
    _draw_obstacles(ax, problem.scene)
    k = dense_path.shape[0]
    picks = np.unique(np.linspace(0, k - 1, min(count, k)).round().astype(int))
    for rank, idx in enumerate(picks[1:-1], start=1):
        frac = rank / max(len(picks) - 1, 1)
        _draw_robot(ax, robot, dense_path[idx], "#4c6a92", 0.15 + 0.55 * frac, 2.0, 2)
    _draw_robot(ax, robot, dense_path[0], "#1f77b4", 1.0, 3.0, 3)
    _draw_robot(ax, robot, dense_path[-1], "#2ca02c", 1.0, 3.0, 3)
    # The tip trace.
    tips = []
    for q in dense_path[:: max(1, k // 200)]:
        segs, disks = _robot_segments(robot, q)
        tips.append(segs[-1][1] if segs else disks[-1][0])
    tips = np.array(tips)
    ax.plot(tips[:, 0], tips[:, 1], "-", color="#d62728", lw=0.8, alpha=0.7, label="tip trace")
    ax.plot([], [], "-", color="#1f77b4", lw=3, label="start")
    ax.plot([], [], "-", color="#2ca02c", lw=3, label="goal")
    ax.set_aspect("equal")
    ax.autoscale_view()
    if robot.planar is not None and robot.planar.kind == "arm":
        reach = sum(robot.planar.links) + robot.planar.radius
        ax.set_xlim(-1.1 * reach, 1.1 * reach)
        ax.set_ylim(-1.1 * reach, 1.1 * reach)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("workspace (start blue, goal green)", fontsize=9)
    ax.legend(loc="lower left", fontsize=7, framealpha=0.9)


def _traces_panel(ax, robot, dense_path: np.ndarray) -> None:
    w = robot.wraps
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(
        robot.difference(dense_path[:-1], dense_path[1:]), axis=1))]) if len(dense_path) > 1 else np.zeros(1)
    for j in range(robot.n):
        col = np.column_stack([s, dense_path[:, j]])
        col = break_wraps(col, np.array([False, bool(w[j])]))
        ax.plot(col[:, 0], col[:, 1], lw=1.2, label=joint_axis_label(robot, j))
    ax.set_xlabel("path length in C-space (Euclidean) [rad]")
    ax.set_ylabel("joint value")
    ax.set_title("joint traces", fontsize=9)
    ax.legend(fontsize=6, loc="best", ncol=2 if robot.n > 4 else 1)


# ============================================================================ 3-D workspace
#: Obstacle colours in the 3-D workspace: translucent faces, darker edges (RGBA).
OBSTACLE_FACE_3D = (0.54, 0.56, 0.64, 0.16)
OBSTACLE_EDGE_3D = (0.23, 0.23, 0.28, 0.55)
START_COLOUR, GOAL_COLOUR, MID_COLOUR, TRACE_COLOUR = "#1f77b4", "#2ca02c", "#4c6a92", "#d62728"
#: Width of the 3-D workspace panel [in].
WORKSPACE_3D_INCHES = 6.4


@dataclass(frozen=True)
class _LinkSegment:
    """A robot geometry drawn as a thick segment: end points in its parent joint's frame [m]."""

    joint: int
    a: np.ndarray
    b: np.ndarray
    radius: float


@dataclass(frozen=True)
class _ArmSketch:
    """What the 3-D picture draws of a spatial robot, computed once per picture.

    Attributes:
        chain: Joint ids from the universe (0) to the last planning joint: the stick figure's
            vertices are their origins.
        tip_joint: The deepest planning joint (the most ancestors).
        tip: End-effector point in ``tip_joint``'s frame [m] (the far end of the geometry carried
            by that joint and its fixed children, e.g. between the Panda's fingertips).
        segments: Capsules and cylinders (their axis), other shapes (their principal axis).
        spheres: (joint, centre in the joint frame [m], radius [m]).
    """

    chain: tuple[int, ...]
    tip_joint: int
    tip: np.ndarray
    segments: tuple[_LinkSegment, ...]
    spheres: tuple[tuple[int, np.ndarray, float], ...]


def _se3_apply(M, p: np.ndarray) -> np.ndarray:
    return np.asarray(M.rotation) @ p + np.asarray(M.translation)


def _principal_segment(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """A segment along the point cloud's principal axis, and the median distance to it [m].

    A drawing aid for mesh and box links (not a bounding volume)."""
    c = points.mean(axis=0)
    X = points - c
    _, _, vt = np.linalg.svd(X, full_matrices=False)
    u = vt[0]
    t = X @ u
    perp = np.linalg.norm(X - np.outer(t, u), axis=1)
    return c + t.min() * u, c + t.max() * u, float(np.median(perp))


def _geometry_points(shape) -> np.ndarray | None:
    kind = type(shape).__name__
    if kind == "Box":
        h = np.asarray(shape.halfSide, dtype=np.float64)
        return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    if hasattr(shape, "vertices") and getattr(shape, "num_vertices", 0) >= 2:
        return np.asarray(shape.vertices(), dtype=np.float64)
    return None


def _arm_sketch(robot) -> _ArmSketch:
    model = robot.model
    tip_joint = max((pj.joint_id for pj in robot.planning_joints),
                    key=lambda j: len(model.supports[j]))
    chain = tuple(int(j) for j in model.supports[tip_joint])
    segments, spheres = [], []
    for g in robot.geom_model.geometryObjects:
        shape, P, j = g.geometry, g.placement, int(g.parentJoint)
        kind = type(shape).__name__
        if kind in ("Capsule", "Cylinder"):
            h = float(shape.halfLength)
            segments.append(_LinkSegment(j, _se3_apply(P, np.array([0.0, 0.0, -h])),
                                         _se3_apply(P, np.array([0.0, 0.0, h])), float(shape.radius)))
        elif kind == "Sphere":
            spheres.append((j, np.asarray(P.translation, dtype=np.float64).copy(), float(shape.radius)))
        else:
            pts = _geometry_points(shape)
            if pts is None:
                continue
            a, b, r = _principal_segment(pts)
            segments.append(_LinkSegment(j, _se3_apply(P, a), _se3_apply(P, b), r))
    # The tip: the far end of what the tip joint and its fixed descendants carry, in its frame.
    data = model.createData()
    pin.forwardKinematics(model, data, robot.q_fixed)
    inv = data.oMi[tip_joint].inverse()
    carried = {j for j in range(model.njoints) if tip_joint in model.supports[j]}
    cand = [_se3_apply(inv, _se3_apply(data.oMi[s.joint], p))
            for s in segments if s.joint in carried for p in (s.a, s.b)]
    cand += [_se3_apply(inv, _se3_apply(data.oMi[j], c)) for j, c, _ in spheres if j in carried]
    if cand:
        C = np.array(cand)
        d = np.linalg.norm(C, axis=1)
        tip = C[d >= 0.9 * d.max()].mean(axis=0)
    else:
        tip = np.zeros(3)
    return _ArmSketch(chain, tip_joint, tip, tuple(segments), tuple(spheres))


@dataclass(frozen=True)
class _Pose3D:
    sticks: np.ndarray  # (k, 3): joint origins, then the tip [m]
    segments: np.ndarray  # (s, 2, 3)
    radii: np.ndarray  # (s,)
    spheres: np.ndarray  # (p, 3)
    sphere_radii: np.ndarray  # (p,)


def _pose_3d(robot, sketch: _ArmSketch, q: np.ndarray) -> _Pose3D:
    data = robot.data
    pin.forwardKinematics(robot.model, data, robot.to_pin(q))
    oMi = data.oMi
    sticks = [np.asarray(oMi[j].translation, dtype=np.float64).copy() for j in sketch.chain]
    sticks.append(_se3_apply(oMi[sketch.tip_joint], sketch.tip))
    segs = np.array([[_se3_apply(oMi[s.joint], s.a), _se3_apply(oMi[s.joint], s.b)]
                     for s in sketch.segments]).reshape(-1, 2, 3)
    sph = np.array([_se3_apply(oMi[j], c) for j, c, _ in sketch.spheres]).reshape(-1, 3)
    return _Pose3D(np.array(sticks), segs, np.array([s.radius for s in sketch.segments]),
                   sph, np.array([r for _, _, r in sketch.spheres]))


def _tip_trace(robot, sketch: _ArmSketch, Q: np.ndarray) -> np.ndarray:
    data = robot.data
    out = np.empty((Q.shape[0], 3))
    for k, q in enumerate(Q):
        pin.forwardKinematics(robot.model, data, robot.to_pin(q))
        out[k] = _se3_apply(data.oMi[sketch.tip_joint], sketch.tip)
    return out


def _unit_sphere(nu: int = 14, nv: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Longitudes (nu,) and latitudes (nv + 1,) of a coarse UV sphere [rad]."""
    return np.linspace(0, 2 * math.pi, nu + 1), np.linspace(-math.pi / 2, math.pi / 2, nv + 1)


def _grid_quads(X: np.ndarray) -> list[np.ndarray]:
    """Quads of a (rows, cols, 3) grid of points."""
    return [np.array([X[i, j], X[i, j + 1], X[i + 1, j + 1], X[i + 1, j]])
            for i in range(X.shape[0] - 1) for j in range(X.shape[1] - 1)]


def _obstacle_faces(o) -> list[np.ndarray]:
    """Polygons (each (k, 3), world frame [m]) approximating an obstacle's surface."""
    R, t = quat_to_matrix(o.quat), np.asarray(o.position, dtype=np.float64)
    faces: list[np.ndarray] = []
    if o.kind == "box":
        h = np.asarray(o.size, dtype=np.float64) / 2
        c = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
        idx = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))
        faces = [c[list(f)] for f in idx]
    elif o.kind in ("sphere", "capsule"):
        r = float(o.size[0])
        h = float(o.size[1]) / 2 if o.kind == "capsule" else 0.0
        u, v = _unit_sphere()
        # Split the latitudes at the equator and shift the halves apart for a capsule.
        v = np.concatenate([v[v <= 0], v[v >= 0]]) if h > 0 else v
        shift = np.where(np.arange(v.size) < v.size // 2, -h, h) if h > 0 else np.zeros(v.size)
        U, V = np.meshgrid(u, v, indexing="xy")
        X = np.stack([r * np.cos(V) * np.cos(U), r * np.cos(V) * np.sin(U),
                      r * np.sin(V) + shift[:, None]], axis=-1)
        faces = _grid_quads(X)
    elif o.kind == "cylinder":
        r, h = float(o.size[0]), float(o.size[1]) / 2
        u = np.linspace(0, 2 * math.pi, 17)
        ring = np.column_stack([r * np.cos(u), r * np.sin(u)])
        X = np.stack([np.column_stack([ring, np.full(u.size, z)]) for z in (-h, h)])
        faces = _grid_quads(X) + [X[0, :-1], X[1, :-1]]
    elif o.kind == "mesh":
        try:
            shape = coal_shape(o)
        except ConfigError:
            logger.info("mesh obstacle %s not readable: not drawn", o.name)
            return []
        V = np.asarray(shape.vertices(), dtype=np.float64)
        if shape.num_tris <= 4000:
            tris = []
            for k in range(shape.num_tris):
                tri = shape.tri_indices(k)
                tris.append(V[[tri[0], tri[1], tri[2]]])
            faces = tris
        else:  # too many triangles to draw: the local bounding box
            lo, hi = V.min(axis=0), V.max(axis=0)
            c = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
            idx = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))
            faces = [c[list(f)] for f in idx]
    else:
        logger.info("obstacle %s (%s) not drawn in the 3-D workspace", o.name, o.kind)
    return [f @ R.T + t for f in faces]


def _view_azimuth(scene, base: np.ndarray, points: np.ndarray) -> float:
    """Camera azimuth [deg] that shows the robot's motion broadside, from the robot's side.

    Candidates every 15 deg; a camera must look at the obstacles from at least 120 deg away from
    their direction (seen from the base), so that shelves opening towards the robot are seen from
    their open side and the arm is in front of them. Among those, the one where the robot's
    points (joint origins along the path) spread widest across the screen wins.
    """
    cands = np.arange(-180.0, 180.0, 15.0)
    rad = np.radians(cands)
    view = np.column_stack([np.cos(rad), np.sin(rad)])  # horizontal direction to the camera
    across = np.column_stack([-np.sin(rad), np.cos(rad)])  # horizontal screen axis
    ok = np.ones(cands.size, dtype=bool)
    if scene.obstacles:
        c = np.mean([o.position for o in scene.obstacles], axis=0)[:2] - base[:2]
        if np.linalg.norm(c) > 1e-6:
            ok = view @ (c / np.linalg.norm(c)) <= math.cos(math.radians(120.0))
    spread = np.var(points[:, :2] @ across.T, axis=0)
    spread = np.where(ok, spread, -np.inf)
    return float(cands[int(np.argmax(spread))]) if np.isfinite(spread).any() else -60.0


def _draw_pose_3d(ax, pose: _Pose3D, colour, alpha: float, solid: bool, pt_per_m: float) -> None:
    s = pose.sticks
    ax.plot(s[:, 0], s[:, 1], s[:, 2], "-", color=colour, alpha=alpha, lw=1.6 if solid else 1.0)
    ax.plot(s[:-1, 0], s[:-1, 1], s[:-1, 2], "o", color=colour, alpha=alpha, ms=3.0 if solid else 1.8,
            mec="none")
    if pose.segments.shape[0] and solid:
        # Link bodies: 2 r drawn at half the true scale (full width hides the poses behind).
        widths = np.clip(2 * pose.radii * pt_per_m * 0.5, 1.0, 30.0)
        ax.add_collection3d(Line3DCollection(list(pose.segments), colors=colour, linewidths=widths,
                                             alpha=alpha * 0.35, capstyle="round"))
    if pose.spheres.shape[0] and solid:
        sizes = np.clip(2 * pose.sphere_radii * pt_per_m * 0.5, 2.0, 30.0) ** 2
        ax.scatter(pose.spheres[:, 0], pose.spheres[:, 1], pose.spheres[:, 2], s=sizes, color=colour,
                   alpha=alpha * 0.35, edgecolors="none", depthshade=False)


def _workspace_3d_panel(ax, problem, dense_path: np.ndarray, count: int = 8,
                        panel_inches: float = 6.0) -> None:
    """The scene and the robot along the path, in 3-D (stick figure + link bodies).

    Everything is drawn in the order added (``computed_zorder`` off): obstacles first, the robot
    on top, so the arm is never hidden behind a translucent panel. A picture, not a certificate.
    """
    robot = problem.robot
    sketch = _arm_sketch(robot)
    k = dense_path.shape[0]
    picks = np.unique(np.linspace(0, k - 1, min(count, k)).round().astype(int))
    poses = [_pose_3d(robot, sketch, dense_path[i]) for i in picks]
    trace = _tip_trace(robot, sketch, dense_path[:: max(1, k // 300)] if k > 300 else dense_path)
    trace = np.vstack([trace, _pose_3d(robot, sketch, dense_path[-1]).sticks[-1:]])
    # The region shown: the robot along the path with a margin of its own size; obstacles are
    # clipped to it (a floor or a wall 40 m wide would otherwise shrink the arm to a dot).
    pts = [trace] + [p.sticks for p in poses] + [p.segments.reshape(-1, 3) for p in poses]
    P = np.vstack(pts)
    margin = max(float(np.max(np.ptp(P, axis=0))), 0.5)  # the robot's extent along the path [m]
    lo_r, hi_r = P.min(axis=0) - margin, P.max(axis=0) + margin
    lo, hi = P.min(axis=0), P.max(axis=0)
    faces = []
    for o in problem.scene.obstacles:
        fo = _obstacle_faces(o)
        if not fo:
            continue
        allv = np.vstack(fo)
        if np.any(allv.max(axis=0) < lo_r) or np.any(allv.min(axis=0) > hi_r):
            continue  # entirely outside the region shown
        fo = [np.clip(f, lo_r, hi_r) for f in fo]
        allv = np.clip(allv, lo_r, hi_r)
        lo, hi = np.minimum(lo, allv.min(axis=0)), np.maximum(hi, allv.max(axis=0))
        faces.extend(fo)
    if faces:
        ax.add_collection3d(Poly3DCollection(faces, facecolors=OBSTACLE_FACE_3D, shade=True,
                                             edgecolors=OBSTACLE_EDGE_3D, linewidths=0.6))
    pad = 0.04 * float(np.max(hi - lo))
    lo, hi = lo - pad, hi + pad
    span = hi - lo
    # Points per metre along the longest axis, roughly (the 3-D box fills ~70% of the panel).
    pt_per_m = 72.0 * panel_inches * 0.62 / float(np.max(span))
    for rank, pose in enumerate(poses[1:-1], start=1):
        frac = rank / max(len(poses) - 1, 1)
        _draw_pose_3d(ax, pose, MID_COLOUR, 0.2 + 0.5 * frac, False, pt_per_m)
    ax.plot(trace[:, 0], trace[:, 1], trace[:, 2], "-", color=TRACE_COLOUR, lw=1.3, alpha=0.85)
    _draw_pose_3d(ax, poses[0], START_COLOUR, 1.0, True, pt_per_m)
    _draw_pose_3d(ax, poses[-1], GOAL_COLOUR, 1.0, True, pt_per_m)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(span / np.max(span)), zoom=1.0)
    between = max(len(poses) - 2, 0)
    motion = np.vstack([trace] + [p.sticks for p in poses])
    ax.view_init(elev=24.0, azim=_view_azimuth(problem.scene, poses[0].sticks[0], motion))
    ax.set_xlabel("x [m]", fontsize=8, labelpad=-2)
    ax.set_ylabel("y [m]", fontsize=8, labelpad=-2)
    ax.set_zlabel("z [m]", fontsize=8, labelpad=-2)
    ax.tick_params(labelsize=7, pad=0)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_pane_color((0.97, 0.97, 0.97, 1.0))
        axis.set_major_locator(MaxNLocator(5))
    ax.get_figure().legend(handles=[Line2D([], [], color=START_COLOUR, lw=3, label="start"),
                       Line2D([], [], color=GOAL_COLOUR, lw=3, label="goal"),
                       Line2D([], [], color=MID_COLOUR, lw=1.5, alpha=0.5,
                              label=f"along the path ({between} poses)"),
                       Line2D([], [], color=TRACE_COLOUR, lw=1.3, label="end-effector trace"),
                       Patch(facecolor=OBSTACLE_FACE_3D, edgecolor=OBSTACLE_EDGE_3D, label="obstacles")],
              loc="outside lower right", ncol=5, fontsize=7, framealpha=0.9)
    ax.set_title(f"workspace: start blue, goal green, {between} poses between", fontsize=9)


def plot_plan(problem, map_or_none, path, out_path: str | Path, exact=None,
              title: str | None = None) -> Path:
    """Draw a plan: C-space panel, and the workspace (planar robots) or joint traces + 3-D workspace.

    Spatial robots (``robot.planar is None``) get a 3-D panel: the scene's obstacles (translucent
    boxes, coarse spheres, cylinders, capsules and meshes, clipped to the region around the robot),
    the robot as a stick figure through its joint origins (Pinocchio forward kinematics) with
    capsule links as thick segments, at ~8 poses of the densely interpolated path (faded to
    solid; start blue, goal green), and the end-effector trace.

    Args:
        problem: Has ``robot``, ``scene``, ``name`` (and ``start`` / ``goal``, unused: the path's
            ends are drawn).
        map_or_none: A map drawn under a 2-D C-space path (labels), or None.
        path: Waypoints (k, n) [rad or m]; consecutive waypoints are joined the short way round
            on continuous joints, and the line breaks where it crosses +-pi.
        out_path: PNG file to write.
        exact: For 2-D robots without a map: the sampled exact collision image as background.
        title: Figure title (default: problem name and path length).

    Returns:
        The path written.
    """
    robot = problem.robot
    P = np.asarray(path, dtype=np.float64).reshape(-1, robot.n)
    if P.shape[0] == 0:
        raise ConfigError("<argument>", "path", "empty path")
    dense = densify(robot, P)
    planar = robot.planar is not None
    panels = ["cspace"] if robot.n == 2 else ["traces"]
    if planar:
        panels.append("workspace")
    else:
        if robot.n == 2:
            panels.append("traces")
        panels.append("workspace3d")
    widths = [WORKSPACE_3D_INCHES if kind == "workspace3d" else
              (4.4 if "workspace3d" in panels else 5.0) for kind in panels]
    height = 5.6 if "workspace3d" in panels else 4.8
    fig = Figure(figsize=(sum(widths), height), layout="constrained")
    grid = fig.add_gridspec(1, len(panels), width_ratios=widths)
    axes = [fig.add_subplot(grid[0, k], projection="3d" if kind == "workspace3d" else None)
            for k, kind in enumerate(panels)]
    for ax, kind in zip(axes, panels):
        if kind == "cspace":
            lo, hi = robot.lower, robot.upper
            if map_or_none is not None:
                res = _default_resolution(map_or_none, (0, 1))
                _draw_labels(ax, map_or_none, (0, 1), (lo + hi) / 2, res)
                _label_legend(ax)
            elif exact is not None:
                Q, extent = _pixel_grid(lo, hi, (0, 1), (lo + hi) / 2, (200, 200))
                coll = np.asarray(exact.in_collision_batch(Q), dtype=np.uint8).reshape(200, 200)
                ax.imshow(coll, origin="lower", extent=extent, cmap=_EXACT_CMAP, vmin=-0.5, vmax=1.5,
                          interpolation="nearest", aspect="auto")
            line = break_wraps(dense, robot.wraps)
            ax.plot(line[:, 0], line[:, 1], "-", color="#d62728", lw=1.8, label="path")
            ax.plot(P[:, 0], P[:, 1], ".", color="#d62728", ms=4)
            ax.plot(*P[0], "o", color="#1f77b4", ms=9, mec="white", label="start")
            ax.plot(*P[-1], "*", color="#2ca02c", ms=13, mec="white", label="goal")
            ax.set_xlim(lo[0], hi[0])
            ax.set_ylim(lo[1], hi[1])
            ax.set_xlabel(joint_axis_label(robot, 0))
            ax.set_ylabel(joint_axis_label(robot, 1))
            ax.set_title("C-space" + (" (certified labels)" if map_or_none is not None else
                                      " (exact collision, sampled)" if exact is not None else ""),
                         fontsize=9)
            if map_or_none is None:
                ax.legend(loc="upper right", fontsize=7)
            else:
                handles, _ = ax.get_legend_handles_labels()
                ax.legend(handles=ax.get_legend().legend_handles + handles, loc="upper right",
                          fontsize=7, framealpha=0.9)
        elif kind == "workspace":
            _workspace_panel(ax, problem, dense)
        elif kind == "workspace3d":
            _workspace_3d_panel(ax, problem, dense, panel_inches=WORKSPACE_3D_INCHES)
        else:
            _traces_panel(ax, robot, dense)
    length = float(np.sum(np.linalg.norm(robot.difference(P[:-1], P[1:]), axis=1))) if len(P) > 1 else 0.0
    fig.suptitle(title or f"{getattr(problem, 'name', robot.name)}: {len(P)} waypoints, "
                          f"C-space length {length:.2f}", fontsize=10)
    return _save(fig, out_path)


__all__ = ["LABEL_COLOURS", "break_wraps", "check_picture_path", "densify", "joint_axis_label",
           "picture_suffixes", "plot_map", "plot_plan"]
