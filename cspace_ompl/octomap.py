"""OctoMap occupancy octrees (``octomap_msgs/Octomap`` data): decoding and encoding, in Python.

An OctoMap tree of resolution ``res`` [m] has depth :data:`TREE_DEPTH` (16): its root is the cube
[-2^15 res, 2^15 res]^3, and child i of a node (i = 0..7) takes the upper half of the node along x
when bit 0 of i is set, along y for bit 1, along z for bit 2. A leaf at depth d is a cube of edge
``res * 2^(16 - d)``; occupied leaves are the obstacles (free and unknown space is not).

Two serialisations exist (both the ``data`` of an ``octomap_msgs/Octomap`` message, without the
file header of ``.bt`` / ``.ot`` files):

* binary (``binary: true``), written by ``OcTree::writeBinaryData``: depth first from the root,
  each inner node is two bytes holding 2 bits per child, least significant bits first for
  children 0..3 then 4..7: ``00`` no child (unknown), ``01`` (low bit set) free leaf, ``10``
  occupied leaf, ``11`` inner node, whose own two bytes follow after its parent's, in child order.
* full (``binary: false``), written by ``writeData``: depth first from the root, each node is its
  value (float32 log-odds, little-endian; ``ColorOcTree`` nodes add 3 colour bytes) followed by
  one byte whose bit i says that child i exists. A leaf is occupied when its log-odds is >= 0
  (probability 0.5, OctoMap's default occupancy threshold).

Decoding never recurses in Python (an explicit stack), checks every byte count and refuses
trailing bytes, so damaged data is a :class:`~cspace_ompl.errors.ConfigError`, never an exception
from deep inside.
"""

from __future__ import annotations

import struct

import numpy as np

from .errors import ConfigError

#: Depth of every OctoMap tree (keys are 16-bit).
TREE_DEPTH = 16
#: ``id`` s whose full (non-binary) node layout is known: bytes per node value.
_FULL_VALUE_BYTES = {"OcTree": 4, "ColorOcTree": 7}
#: ``id`` s accepted with binary data (the binary stream has no per-node payload).
BINARY_IDS = ("OcTree", "ColorOcTree")

_FREE, _OCCUPIED, _INNER = 1, 2, 3


def decode(src: str, field: str, data: bytes, resolution: float, *, binary: bool,
           tree_id: str = "OcTree") -> np.ndarray:
    """Occupied leaves of serialised OctoMap data, (k, 4): centre (x, y, z) [m] and edge [m].

    Args:
        src, field: Where the data came from, for error messages.
        data: The message's ``data`` bytes.
        resolution: Leaf size at the deepest level [m].
        binary: The message's ``binary`` flag (module docstring).
        tree_id: The message's ``id`` (``OcTree``, ``ColorOcTree``).
    """
    if binary:
        if tree_id not in BINARY_IDS:
            raise ConfigError(src, field, f"octomap id {tree_id!r} is not supported; valid: "
                                          f"{', '.join(BINARY_IDS)}")
        keys = _decode_binary(src, field, data)
    else:
        if tree_id not in _FULL_VALUE_BYTES:
            valid = ", ".join(_FULL_VALUE_BYTES)
            raise ConfigError(src, field, f"octomap id {tree_id!r} is not supported for full "
                                          f"(non-binary) data; valid: {valid}")
        keys = _decode_full(src, field, data, _FULL_VALUE_BYTES[tree_id])
    return leaves_to_voxels(keys, resolution)


def _decode_binary(src: str, field: str, data: bytes) -> list[tuple[int, int, int, int]]:
    """Occupied leaves as (kx, ky, kz, depth): lower key corner and depth."""
    out: list[tuple[int, int, int, int]] = []
    pos = 0
    stack = [(0, 0, 0, 0)]  # inner nodes still to read: lower key corner, depth
    while stack:
        kx, ky, kz, depth = stack.pop()
        if depth >= TREE_DEPTH:
            raise ConfigError(src, field, f"octomap data describes a tree deeper than "
                                          f"{TREE_DEPTH} levels (damaged data)")
        if pos + 2 > len(data):
            raise ConfigError(src, field, f"octomap data ends early (byte {pos} of {len(data)})")
        bits = data[pos] | (data[pos + 1] << 8)
        pos += 2
        half = 1 << (TREE_DEPTH - depth - 1)
        inner = []
        for i in range(8):
            code = (bits >> (2 * i)) & 3
            if code == 0 or code == _FREE:
                continue
            child = (kx + half * (i & 1), ky + half * ((i >> 1) & 1), kz + half * ((i >> 2) & 1),
                     depth + 1)
            if code == _OCCUPIED:
                out.append(child)
            else:
                inner.append(child)
        stack.extend(reversed(inner))  # children are read in order 0..7
    if pos != len(data):
        raise ConfigError(src, field, f"{len(data) - pos} bytes after the end of the octomap "
                                      "data (damaged data, or binary: false data read as binary)")
    return out


def _decode_full(src: str, field: str, data: bytes, value_bytes: int
                 ) -> list[tuple[int, int, int, int]]:
    out: list[tuple[int, int, int, int]] = []
    pos = 0
    stack = [(0, 0, 0, 0)]
    step = value_bytes + 1
    while stack:
        kx, ky, kz, depth = stack.pop()
        if depth > TREE_DEPTH:
            raise ConfigError(src, field, f"octomap data describes a tree deeper than "
                                          f"{TREE_DEPTH} levels (damaged data)")
        if pos + step > len(data):
            raise ConfigError(src, field, f"octomap data ends early (byte {pos} of {len(data)})")
        (logodds,) = struct.unpack_from("<f", data, pos)
        children = data[pos + value_bytes]
        pos += step
        if not children:
            if logodds >= 0.0 and depth > 0:  # NaN is not >= 0: not occupied
                out.append((kx, ky, kz, depth))
            continue
        if depth == TREE_DEPTH:
            raise ConfigError(src, field, f"octomap data describes a tree deeper than "
                                          f"{TREE_DEPTH} levels (damaged data)")
        half = 1 << (TREE_DEPTH - depth - 1)
        kids = [(kx + half * (i & 1), ky + half * ((i >> 1) & 1), kz + half * ((i >> 2) & 1),
                 depth + 1) for i in range(8) if children >> i & 1]
        stack.extend(reversed(kids))
    if pos != len(data):
        raise ConfigError(src, field, f"{len(data) - pos} bytes after the end of the octomap "
                                      "data (damaged data, or binary data read as full)")
    return out


def leaves_to_voxels(leaves: list[tuple[int, int, int, int]], resolution: float) -> np.ndarray:
    """(kx, ky, kz, depth) leaves -> (k, 4) centres and edges [m] (module docstring's geometry)."""
    if not leaves:
        return np.zeros((0, 4))
    L = np.array(leaves, dtype=np.int64)
    cells = np.left_shift(1, TREE_DEPTH - L[:, 3])  # edge in leaf cells
    out = np.empty((len(L), 4))
    with np.errstate(all="ignore"):  # an absurd resolution overflows: the caller checks
        out[:, :3] = (L[:, :3] - (1 << (TREE_DEPTH - 1)) + cells[:, None] / 2.0) * resolution
        out[:, 3] = cells * resolution
    return out


def voxels_to_leaves(voxels: np.ndarray, resolution: float) -> list[tuple[int, int, int, int]]:
    """Inverse of :func:`leaves_to_voxels` (centres on the tree's grid)."""
    out = []
    for cx, cy, cz, edge in np.asarray(voxels, dtype=np.float64):
        cells = int(round(edge / resolution))
        depth = TREE_DEPTH - (cells.bit_length() - 1)
        lower = [int(round(c / resolution - cells / 2.0)) + (1 << (TREE_DEPTH - 1))
                 for c in (cx, cy, cz)]
        out.append((lower[0], lower[1], lower[2], depth))
    return out


def encode_binary(leaves: list[tuple[int, int, int, int]]) -> bytes:
    """Binary OctoMap data (module docstring) of occupied leaves (kx, ky, kz, depth).

    Leaves must not overlap. Used to hand octrees to python-fcl and to write test scenes.
    """
    root: dict = {}
    for kx, ky, kz, depth in leaves:
        if not 1 <= depth <= TREE_DEPTH:
            raise ValueError(f"leaf depth {depth} outside 1..{TREE_DEPTH}")
        node = root
        for d in range(depth):
            shift = TREE_DEPTH - d - 1
            i = ((kx >> shift) & 1) | (((ky >> shift) & 1) << 1) | (((kz >> shift) & 1) << 2)
            if d == depth - 1:
                node[i] = True
            else:
                node = node.setdefault(i, {})
                if node is True:
                    raise ValueError("overlapping octree leaves")
    out = bytearray()
    stack = [root]
    while stack:
        node = stack.pop()
        bits = 0
        for i in range(8):
            child = node.get(i)
            if child is True:
                bits |= _OCCUPIED << (2 * i)
            elif child:
                bits |= _INNER << (2 * i)
        out += bytes((bits & 0xFF, bits >> 8))
        stack.extend(node[i] for i in reversed(range(8)) if isinstance(node.get(i), dict)
                     and node[i])
    return bytes(out)


def encode_full(leaves: list[tuple[int, int, int, int]], occupied_logodds: float = 2.0) -> bytes:
    """Full (``binary: false``, id ``OcTree``) OctoMap data of occupied leaves; for tests."""
    root: dict = {}
    for kx, ky, kz, depth in leaves:
        node = root
        for d in range(depth):
            shift = TREE_DEPTH - d - 1
            i = ((kx >> shift) & 1) | (((ky >> shift) & 1) << 1) | (((kz >> shift) & 1) << 2)
            node = node.setdefault(i, {})
    out = bytearray()
    stack = [root]
    while stack:
        node = stack.pop()
        out += struct.pack("<f", occupied_logodds)
        out.append(sum(1 << i for i in node))
        stack.extend(node[i] for i in sorted(node, reverse=True))
    return bytes(out)
