"""Connectivity of a uniform grid's cells: can a planner restricted to them join start and goal?

Used by the completeness benchmark (:mod:`cspace_ompl.bench.completeness`) to tell a resolution
at which the inner approximation holds a path from one at which a planner merely failed to find
it, and to prove that no outer path exists. The cells of start and goal are the grid's own
(:meth:`~cspace_ompl.maps.grid.UniformGrid.cell_of`).
"""

from __future__ import annotations

import numpy as np

from .grid import UniformGrid


def grid_connects(cmap: UniformGrid, start: np.ndarray, goal: np.ndarray, approx: str) -> bool | None:
    """Whether the grid's cells of one approximation connect the start's and the goal's cells.

    ``inner``: FREE cells, adjacent through a shared (n-1)-face. The interior of a union of
    face-adjacent closed boxes is connected, so a connected FREE component holding both cells
    means the inner approximation contains a start-goal path, open around it: a probabilistically
    complete planner restricted to FREE cells finds one given time (and with ``h < delta`` of
    :func:`clearance_prediction` an oracle labelling would always connect; the certified labels
    may need a finer grid).

    ``outer``: non-OCCUPIED cells, adjacent through any shared face, edge or corner. A planner
    state outside OCCUPIED cells lies in such a cell, and a straight motion that meets no
    OCCUPIED cell passes from cell to cell through shared boundary points, so when these cells do
    NOT connect start and goal, no outer planner can return a path at all.

    Continuous joints wrap (their first and last cells are adjacent).

    Returns:
        True / False, or None when ``cmap`` is not a complete uniform grid.
    """
    from scipy import ndimage

    if not isinstance(cmap, UniformGrid) or not cmap.complete:
        return None
    shape = cmap.shape
    L = cmap.labels_array()
    n = len(shape)
    if approx == "inner":
        mask = L == 1
        structure = ndimage.generate_binary_structure(n, 1)
    elif approx == "outer":
        mask = L != 2
        structure = ndimage.generate_binary_structure(n, n)
    else:
        raise ValueError(f"approx must be inner or outer, got {approx!r}")
    comp, _ = ndimage.label(mask, structure=structure)
    parent = np.arange(int(comp.max()) + 1)

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = int(parent[x])
        return x

    wraps = cmap.wraps
    offsets = [np.array(o) for o in np.ndindex(*([3] * n))]
    for axis in np.flatnonzero(wraps):
        first = np.take(comp, 0, axis=axis)
        last = np.take(comp, shape[axis] - 1, axis=axis)
        # Pair cell k on the first slab with the cells adjacent to it on the last slab.
        others = [d for d in range(n) if d != axis]
        for off in offsets:
            o = off - 1
            if o[axis] != 0 or (approx == "inner" and np.count_nonzero(o) > 0):
                continue
            shifted = last
            for k, d in enumerate(others):
                if o[d] == 0:
                    continue
                if wraps[d]:
                    shifted = np.roll(shifted, -int(o[d]), axis=k)
                else:
                    pad = np.zeros_like(shifted)
                    sl_src = [slice(None)] * shifted.ndim
                    sl_dst = [slice(None)] * shifted.ndim
                    if o[d] > 0:
                        sl_src[k], sl_dst[k] = slice(1, None), slice(None, -1)
                    else:
                        sl_src[k], sl_dst[k] = slice(None, -1), slice(1, None)
                    pad[tuple(sl_dst)] = shifted[tuple(sl_src)]
                    shifted = pad
            both = (first > 0) & (shifted > 0)
            for a, b in zip(first[both].ravel(), shifted[both].ravel()):
                ra, rb = find(int(a)), find(int(b))
                if ra != rb:
                    parent[ra] = rb

    a, b = comp[cmap.cell_of(start)], comp[cmap.cell_of(goal)]
    return bool(a > 0 and b > 0 and find(int(a)) == find(int(b)))


__all__ = ["grid_connects"]
