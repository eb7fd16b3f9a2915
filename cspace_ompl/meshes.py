"""Triangle meshes of obstacles: reading mesh files, checking inline ones, telling closed from open.

A mesh is *closed* (watertight) when, after merging vertices at equal coordinates, every edge is
shared by exactly two triangles that run along it in opposite directions (a consistently oriented
2-manifold surface without boundary): it bounds a solid. An *open* mesh is a thin shell: it has
no inside, so a body that lies wholly within it (or passes through one of its holes) touches
nothing. The scene loaders record the flag (``Obstacle.closed``) and warn about open meshes; how
distances and certificates treat meshes does not depend on it.
"""

from __future__ import annotations

from pathlib import Path

import coal
import numpy as np

from .errors import ConfigError
from .fields import parser_stderr


def load_mesh_file(src: str, field: str, path: Path, scale: tuple[float, float, float]
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (v, 3) [m, scaled] and triangles (t, 3) of a mesh file read by coal (assimp).

    Raises:
        ConfigError: The file cannot be read or holds no triangles; the loader's message is
            folded into the one line.
    """
    with parser_stderr() as said:
        try:
            bvh = coal.MeshLoader().load(str(path), np.asarray(scale, dtype=np.float64))
            error = None
        except Exception as exc:  # coal raises a bare RuntimeError / ValueError from assimp
            error = exc
    if error is not None:
        raise ConfigError(src, field, f"cannot read mesh file {path} "
                                      f"({_loader_reason(str(error), said)})") from error
    V = np.array(bvh.vertices(), dtype=np.float64).reshape(-1, 3)
    F = np.empty((bvh.num_tris, 3), dtype=np.int64)
    for i in range(bvh.num_tris):
        t = bvh.tri_indices(i)
        F[i] = (t[0], t[1], t[2])
    if not len(F):
        raise ConfigError(src, field, f"mesh file {path} holds no triangles")
    return V, F


def _loader_reason(text: str, said: list[str]) -> str:
    """The loader's own reason: coal's report is "From file ... message: Could not load resource
    X / <assimp's reason> / Hint: ..."; keep assimp's reason."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    if any(ln.startswith("message:") for ln in lines):
        k = next(i for i, ln in enumerate(lines) if ln.startswith("message:"))
        rest = [ln for ln in lines[k + 1:] if not ln.startswith("Hint:")]
        if rest:
            return " ".join(rest)
        return lines[k][len("message:"):].strip()
    return " ".join(lines) or (said[0] if said else "unknown error")


def check_mesh(src: str, field: str, V: np.ndarray, F: np.ndarray) -> None:
    """Refuse an inline mesh without triangles, with non-finite vertices or bad indices."""
    if not len(F):
        raise ConfigError(src, f"{field}.triangles", "a mesh needs at least one triangle")
    if not np.all(np.isfinite(V)):
        raise ConfigError(src, f"{field}.vertices", "vertex coordinates must be finite")
    bad = np.flatnonzero((F < 0).any(axis=1) | (F >= len(V)).any(axis=1))
    if bad.size:
        k = int(bad[0])
        raise ConfigError(src, f"{field}.triangles[{k}]", f"vertex index out of range "
                                                          f"{F[k].tolist()} ({len(V)} vertices)")


def is_closed(V: np.ndarray, F: np.ndarray) -> bool:
    """True when the mesh is closed and consistently oriented (module docstring)."""
    V = np.asarray(V, dtype=np.float64).reshape(-1, 3)
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    if not len(F):
        return False
    _, weld = np.unique(V, axis=0, return_inverse=True)
    T = weld.reshape(-1)[F]
    if np.any((T[:, 0] == T[:, 1]) | (T[:, 1] == T[:, 2]) | (T[:, 0] == T[:, 2])):
        return False  # a degenerate triangle: no consistent surface
    directed = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
    n = int(directed.max()) + 1
    code = directed[:, 0] * n + directed[:, 1]
    if np.unique(code).size != code.size:
        return False  # an edge run twice in the same direction: folded or non-manifold
    reverse = directed[:, 1] * n + directed[:, 0]
    return bool(np.isin(reverse, code).all())
