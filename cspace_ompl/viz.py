"""Pictures of maps and plans (matplotlib, Agg canvas; nothing is ever shown on screen).

* :func:`plot_map`: a map's certified labels on a 2-D slice of C-space (other joints held at
  ``slice_at``), tree leaves outlined, and optionally the exact collision image sampled at the same
  pixels beside it. The sampled image is a picture, not a certificate.
* :func:`plot_plan`: a path in C-space (over the labels of a 2-D map), the robot along the path
  in its workspace for planar robots, and joint traces for the others.

Figures are built on :class:`matplotlib.figure.Figure` with an Agg canvas, so importing this module
changes no global matplotlib state (no pyplot).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Patch, Polygon, Rectangle

from .errors import ConfigError
from .maps.cells import Label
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


def _save(fig: Figure, out_path: str | Path, dpi: int = 110) -> Path:
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(out, dpi=dpi)
    return out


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
    res = getattr(m, "resolution", None)
    if res is not None and np.ndim(res) == 1:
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
        map: Any :class:`~cspace_ompl.maps.cells.CertifiedMap` (grid, tree, covering).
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
    if getattr(map, "kind", "") == "tree":
        _draw_leaves(ax, map, dims, base)
    vf = map.volume_fractions()
    _label_legend(ax, vf)
    ax.set_xlabel(joint_axis_label(robot, dims[0]))
    ax.set_ylabel(joint_axis_label(robot, dims[1]))
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    sub = f"certified labels ({map.kind}, {getattr(map, 'bound_kind', '?')} bound)"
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
        ax2.legend(handles=[Patch(facecolor=EXACT_COLOURS[0], edgecolor="#777777", label="free at pixel centre"),
                            Patch(facecolor=EXACT_COLOURS[1], edgecolor="#777777", label="collision at pixel centre")],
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


def plot_plan(problem, map_or_none, path, out_path: str | Path, exact=None,
              title: str | None = None) -> Path:
    """Draw a plan: C-space panel, and the workspace (planar robots) or joint traces.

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
    elif robot.n == 2:
        panels.append("traces")
    fig = Figure(figsize=(5.0 * len(panels), 4.8), layout="constrained")
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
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
        else:
            _traces_panel(ax, robot, dense)
    length = float(np.sum(np.linalg.norm(robot.difference(P[:-1], P[1:]), axis=1))) if len(P) > 1 else 0.0
    fig.suptitle(title or f"{getattr(problem, 'name', robot.name)}: {len(P)} waypoints, "
                          f"C-space length {length:.2f}", fontsize=10)
    return _save(fig, out_path)


__all__ = ["LABEL_COLOURS", "break_wraps", "densify", "joint_axis_label", "plot_map", "plot_plan"]
