"""Makes the generated test data of this folder: writes box.stl (a binary STL of a closed
0.15 m box) and prints the ``data`` of the octomap in panda_scene.yaml (binary) and
octomap_full.yaml (full). Run from the repository root:

    python tests/data/moveit/generate.py

The outputs are committed; this script documents how they were made.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
from cspace_ompl.octomap import TREE_DEPTH, encode_binary, encode_full

HERE = Path(__file__).parent

#: A unit cube's corners and its 12 outward-facing (counter-clockwise) triangles.
CUBE_V = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
CUBE_F = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                   [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])


def write_stl(path: Path, V: np.ndarray, F: np.ndarray) -> None:
    """Binary STL: 80-byte header, triangle count, then normal + 3 vertices + attribute each."""
    out = bytearray(b"cspace_ompl test box".ljust(80, b" "))
    out += struct.pack("<I", len(F))
    for tri in F:
        a, b, c = V[tri]
        n = np.cross(b - a, c - a)
        n = n / np.linalg.norm(n)
        out += struct.pack("<12fH", *n, *a, *b, *c, 0)
    path.write_bytes(bytes(out))


def octomap_leaves() -> list[tuple[int, int, int, int]]:
    """A 0.2 m block at resolution 0.05 m (local frame [0, 0.2]^3): the lower half as pruned
    0.1 m leaves (depth 15), the upper half as 0.05 m leaves (depth 16)."""
    mid = 1 << (TREE_DEPTH - 1)
    leaves = []
    for i in range(2):
        for j in range(2):
            leaves.append((mid + 2 * i, mid + 2 * j, mid, TREE_DEPTH - 1))
    for i in range(4):
        for j in range(4):
            for k in (2, 3):
                leaves.append((mid + i, mid + j, mid + k, TREE_DEPTH))
    return leaves


def main() -> None:
    write_stl(HERE / "box.stl", CUBE_V * 0.15, CUBE_F)
    leaves = octomap_leaves()
    for what, data in (("binary", encode_binary(leaves)), ("full", encode_full(leaves))):
        print(f"{what}: {[b - 256 if b > 127 else b for b in data]}")  # int8, as ROS writes them


if __name__ == "__main__":
    main()
