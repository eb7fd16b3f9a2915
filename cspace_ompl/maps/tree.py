"""Adaptive cell tree: certify coarse boxes, split the undecided ones.

A :class:`CellTree` starts from a coarse uniform grid of *root* boxes over the planning box
(``initial_resolution`` cells per joint) and certifies every box with one exact distance query at
its centre (:meth:`~cspace_ompl.maps.cells.Certifier.certify_boxes`: FREE when every pair has
``D - tol > B_pair(delta)``, OCCUPIED when a convex pair has ``-D - tol > B_pair(delta)``; proofs
in :mod:`cspace_ompl.bounds`). A box that stays UNKNOWN is split and its children are certified,
until each box is certified or its *weighted radius* is at most ``r_min``.

Weighted radius. For a box with half-widths delta (delta_j [rad or m]) and the bound's joint
weights w_j = max over pairs of the pair coefficients [m/rad or m/m]
(:meth:`~cspace_ompl.bounds.DisplacementBound.joint_weights`),

    rho = sum_j w_j delta_j   [m]

bounds how far any robot point can move while q ranges over the box (``global`` bound: w = Rj,
and then rho >= L |delta|_2 too). ``r_min`` is a threshold on rho in metres: an UNKNOWN box with
rho <= r_min is never split again. It is therefore the workspace resolution of the map: the
UNKNOWN boxes that remain are within roughly r_min of an obstacle boundary.

Split rule. ``split="binary"`` halves a box along the joint with the largest w_j delta_j (ties:
the lowest joint index), the joint contributing most to rho; ``split="full"`` (n <= 3 only)
halves every joint at once into 2^n children. Both split at the box centre, so every face of
every box is a root-grid edge or a centre of an ancestor.

Order of refinement (``start`` with a ``budget``). Pending UNKNOWN boxes wait in a priority queue.
``order="promise"`` (the default) splits first the boxes that promise the most certified volume
per query: a box of volume V whose certificate misses by the ratio p (``CellBatch.promise``: FREE
needs (D_p - tol) / B_p > 1 for every pair) needs its pair bounds B_p shrunk by p, i.e. about
log2(1 / p) halvings of each of its n joints, about p^-n descendants; so it is keyed by the
volume per query V p^n it promises (largest first), and boxes with no positive promise (a centre
in collision without a trusted depth) come after all others, largest first. ``order="volume"``
splits the largest box first (cspace_ompl 0.1.0's rule): in 7-D it refines every box about
equally and certifies nothing within tens of thousands of queries. Ties go to the older node.
The order only decides which boxes are split, never a label: every leaf is certified as always.

Determinism. Refinement proceeds in *rounds*: a round takes the :data:`ROUND` best pending boxes
(fewer when the budget cannot pay for them all) and splits them; their children join the queue
only when the round is over. A round is chosen from the queue alone, so ``build_step(k)`` with any
k, and any interruption/resume through :meth:`to_arrays`/:meth:`from_arrays` (which store the
queue, the round in progress and its children), yield the same tree, bit for bit; and a larger
budget splits a superset of the boxes of a smaller one (certified volume is non-decreasing in the
budget: splitting an UNKNOWN box never loses certified volume).

Point lookup. Boxes are closed. A configuration on a split plane lies in both children; the
lookup takes the *upper* child (coordinate >= split value), and the upper root at a root-grid
edge. Either choice is sound: every certified label holds on the whole closed box. Continuous
joints are wrapped into [-pi, pi) first; a configuration outside the planning box is UNKNOWN.

Lazy mode (:meth:`CellTree.lazy`). Nothing is computed up front. A lookup that ends in an
uncertified root certifies it (one query); a lookup that ends in an UNKNOWN leaf with
rho > r_min splits it and certifies its children in one batched query (m configurations), and
descends again, until its leaf is certified or small. Everything learned stays in the tree.

Scale. A box is split along a joint only when it is at least 2 * FLOOR_ULPS ulps of that
joint's coordinates wide (:meth:`CellTree._splittable`; ``split="full"``: along every joint), so
that both halves are genuine, smaller boxes: every branch ends after finitely many splits, at any
``r_min`` and any coordinates (at x ~ 2^26 m a box 1.5e-8 m wide has a midpoint equal to one of
its ends, and splitting it again would repeat the same box for ever). ``r_min`` below
sum_j w_j FLOOR_ULPS ulp_j (the weighted radius of the smallest splittable box) is refused: a
box with rho > r_min then always has a joint it can be split along, so the guard never leaves a
box wider than r_min unsplit in a binary tree.

Storage. The tree lives in flat arrays (one row per node: box, volume, label, margin, first
child, split joint, split value), so :meth:`to_arrays` is a copy and a file round trip is exact.

Floating point. Certification uses half-widths rounded *up* (``nextafter``) from the computed
centre, so the certified box [c - h, c + h] contains the stored closed box. Segment walks follow
the segment's floating-point parametrisation: its points are off the exact segment by a few ulps
(~1e-16 rad), which moves robot points by ~1e-16 m, six orders below the backend tolerance.
"""

from __future__ import annotations

import heapq
import logging
import math
from bisect import bisect_right
from collections.abc import Mapping, Sequence

import numpy as np

from ..errors import ConfigError, MapFileError, MapMismatch
from ..robot import WRAP_LIMIT
from ._geometry import CLIP_SLACK, clip_to_box, segment_pieces, wrap_angle
from .base import CertifiedMap, MapIdentity, check_identity, require
from .cells import Certifier, Label, VolumeFractions

log = logging.getLogger(__name__)

_UNKNOWN, _FREE, _OCCUPIED = int(Label.UNKNOWN), int(Label.FREE), int(Label.OCCUPIED)

#: Largest number of root boxes a tree may start from.
MAX_ROOTS = 1 << 20

#: Largest number of boxes split in one batched certification.
MAX_BATCH = 4096

#: Boxes split per refinement round of a build (module docstring, Determinism).
ROUND = 16

SPLITS = ("binary", "full")

#: Refinement orders of a budgeted build (module docstring).
ORDERS = ("promise", "volume")

#: A box is split along a joint only when at least 2 * FLOOR_ULPS ulps wide (module docstring).
FLOOR_ULPS = 1024

# ====================================================================== the tree
class CellTree(CertifiedMap):
    """An adaptive tree of certified boxes over the planning box.

    Build with :meth:`start` + :meth:`build_step` (resumable), or use :meth:`lazy` and let the
    lookups refine. Attributes ``robot``, ``lower (n,)``, ``upper (n,)`` (the planning box),
    ``bound_kind``, ``weights (n,)`` [m/rad] (the joint weights w), ``r_min`` [m], ``split``,
    ``budget`` (queries, or None) and ``refining`` (bool, settable: True makes lookups refine;
    set by :meth:`lazy`).
    """

    kind = "tree"

    # ------------------------------------------------------------------ construction
    def __init__(self, certifier: Certifier, *, r_min: float = 0.01,
                 initial_resolution: int | Sequence[int] = 2, split: str = "binary",
                 budget: int | None = None, lazy: bool = False, order: str = "promise") -> None:
        self._setup(certifier, r_min, initial_resolution, split, budget, lazy, order)
        self._reserve(max(2 * self._n_roots, 1024))
        self._create_roots()
        self._heap: list[tuple[int, float, int]] = []
        self._round: list[int] = []
        self._staged: list[int] = []
        self._next_root = 0
        self._queries = 0

    @classmethod
    def start(cls, certifier: Certifier, *, r_min: float = 0.01,
              initial_resolution: int | Sequence[int] = 2, split: str = "binary",
              budget: int | None = None, order: str = "promise") -> CellTree:
        """A tree ready to be built with :meth:`build_step` (no query spent yet).

        Args:
            certifier: Distance + bound.
            r_min: Weighted-radius threshold [m] below which UNKNOWN boxes are not split.
            initial_resolution: Root boxes per joint (int or one per joint).
            split: ``"binary"`` (largest w_j delta_j) or ``"full"`` (2^n children, n <= 3).
            budget: Total distance queries allowed (roots included), or None for no limit.
            order: Which pending box is split first: ``"promise"`` or ``"volume"`` (module
                docstring).
        """
        return cls(certifier, r_min=r_min, initial_resolution=initial_resolution, split=split,
                   budget=budget, lazy=False, order=order)

    @classmethod
    # The base takes **options; a lazy kind names its own (mypy calls that an incompatible override).
    def lazy(cls, certifier: Certifier, *, r_min: float | None = None,  # type: ignore[override]
             initial_resolution: int | Sequence[int] = 2, split: str = "binary") -> CellTree:
        """A tree that does no work up front: lookups and segment walks refine it on demand.

        ``r_min`` [m]: None keeps the default 0.01.
        """
        return cls(certifier, r_min=0.01 if r_min is None else r_min,
                   initial_resolution=initial_resolution, split=split, budget=None, lazy=True)

    @classmethod
    def build_params(cls, robot, *, resolution=None, r_min=None, samples=None, budget=None,
                     seed: int = 0) -> dict:
        """``r_min``, ``budget``, ``initial_resolution`` (None: the defaults of :meth:`start`) and
        the refinement ``order`` (``"promise"``)."""
        return {"r_min": r_min, "budget": budget, "initial_resolution": resolution,
                "order": "promise"}

    @classmethod
    def from_params(cls, certifier: Certifier, params) -> CellTree:
        return cls.start(certifier, **{k: v for k, v in params.items() if v is not None})

    def _setup(self, certifier, r_min, initial_resolution, split, budget, lazy, order) -> None:
        robot = certifier.robot
        self.certifier = certifier
        self.robot = robot
        self.n = n = robot.n
        self.lower = np.array(robot.lower, dtype=np.float64)
        self.upper = np.array(robot.upper, dtype=np.float64)
        self.bound_kind = certifier.bound.kind
        self.weights = np.array(certifier.bound.joint_weights(), dtype=np.float64)
        r_min = float(r_min)
        if not (math.isfinite(r_min) and r_min > 0.0):
            raise ConfigError("<argument>", "r_min", f"must be a positive number of metres, got {r_min!r}")
        if split not in SPLITS:
            raise ConfigError("<argument>", "split", f"unknown split {split!r}; valid: {', '.join(SPLITS)}")
        if split == "full" and n > 3:
            raise ConfigError("<argument>", "split",
                              f"'full' splits into 2^n children: only for n <= 3 (n = {n})")
        if order not in ORDERS:
            raise ConfigError("<argument>", "order", f"unknown order {order!r}; valid: {', '.join(ORDERS)}")
        self.order = order
        res = np.broadcast_to(np.asarray(initial_resolution, dtype=np.int64), (n,)).copy()
        if np.any(res < 1):
            raise ConfigError("<argument>", "initial_resolution", "must be >= 1 per joint")
        if float(np.prod(res.astype(np.float64))) > MAX_ROOTS:
            raise ConfigError("<argument>", "initial_resolution",
                              f"{int(np.prod(res))} root boxes exceed the limit {MAX_ROOTS}")
        if budget is not None:
            budget = int(budget)
            if budget < 0:
                raise ConfigError("<argument>", "budget", "must be >= 0 queries")
        # Scale (module docstring): the smallest half-width split, per joint, and the r_min it allows.
        self._floor = FLOOR_ULPS * np.spacing(np.maximum(np.abs(self.lower), np.abs(self.upper)))
        rho_floor = float(self.weights @ self._floor)
        if r_min < rho_floor:
            raise ConfigError("<argument>", "r_min",
                              f"{r_min:g} m is below what these coordinates resolve: a box "
                              f"{FLOOR_ULPS} ulps wide per joint already moves the robot by "
                              f"{rho_floor:.3g} m; use r_min >= {rho_floor:.3g} m")
        self.r_min = r_min
        self.split = split
        self.budget = budget
        self.refining = bool(lazy)
        self.initial_resolution = res
        self._m = 2 if split == "binary" else 1 << n
        self._n_roots = int(np.prod(res))
        self._edges = []
        for j in range(n):
            e = self.lower[j] + (self.upper[j] - self.lower[j]) * (np.arange(res[j] + 1) / res[j])
            e[0], e[-1] = self.lower[j], self.upper[j]
            self._edges.append(e)
        self._edges_l = [e.tolist() for e in self._edges]
        self._res_l = res.tolist()
        self._strides = [int(np.prod(res[j + 1:])) for j in range(n)]
        self._wraps = np.array(robot.wraps, dtype=bool)
        self._wrap_idx = [int(j) for j in np.flatnonzero(self._wraps)]
        self._lower_l = self.lower.tolist()
        self._upper_l = self.upper.tolist()
        self._box_volume = float(np.prod(self.upper - self.lower))
        self._bits = ((np.arange(self._m)[:, None] >> np.arange(n)[None, :]) & 1).astype(bool)
        self._pow2 = (1 << np.arange(n)).astype(np.int64)

    def _reserve(self, cap: int) -> None:
        n = self.n
        self._cap = cap
        self._count = 0
        self._lo = np.empty((cap, n))
        self._hi = np.empty((cap, n))
        self._vol = np.empty(cap)
        self._margin = np.full(cap, np.nan)
        self._promise = np.full(cap, np.nan)
        self._label = np.zeros(cap, dtype=np.uint8)
        self._cert = np.zeros(cap, dtype=bool)
        self._first = np.full(cap, -1, dtype=np.int64)
        self._dim = np.full(cap, -1, dtype=np.int16)
        self._sval = np.full(cap, np.nan)
        # Python mirrors for the single-configuration fast path.
        self._first_l: list[int] = []
        self._dim_l: list[int] = []
        self._sval_l: list[float] = []
        self._label_l: list[int] = []
        self._cert_l: list[bool] = []
        self._rho_l: list[float] = []
        self._split_ok_l: list[bool] = []
        self._mid_l: dict[int, list[float]] = {}

    def _grow(self, extra: int) -> None:
        need = self._count + extra
        if need <= self._cap:
            return
        cap = max(need, 2 * self._cap)
        for name in ("_lo", "_hi", "_vol", "_margin", "_promise", "_label", "_cert", "_first",
                     "_dim", "_sval"):
            old = getattr(self, name)
            shape = (cap,) + old.shape[1:]
            fill = {"_margin": np.nan, "_promise": np.nan, "_first": -1, "_dim": -1,
                    "_sval": np.nan}.get(name, 0)
            new = np.full(shape, fill, dtype=old.dtype)
            new[:self._count] = old[:self._count]
            setattr(self, name, new)
        self._cap = cap

    def _append(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Append uncertified leaves; returns their indices."""
        k = lo.shape[0]
        self._grow(k)
        s = self._count
        idx = np.arange(s, s + k)
        self._lo[s:s + k] = lo
        self._hi[s:s + k] = hi
        self._vol[s:s + k] = np.prod(hi - lo, axis=1)
        self._count += k
        self._first_l.extend([-1] * k)
        self._dim_l.extend([-1] * k)
        self._sval_l.extend([math.nan] * k)
        self._label_l.extend([_UNKNOWN] * k)
        self._cert_l.extend([False] * k)
        self._rho_l.extend((0.5 * (hi - lo) @ self.weights).tolist())
        self._split_ok_l.extend(self._splittable(lo, hi).any(axis=1).tolist()
                                if self.split == "binary" else
                                self._splittable(lo, hi).all(axis=1).tolist())
        return idx

    def _splittable(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """(k, n) True where a box may be split along a joint (module docstring, Scale)."""
        return 0.5 * (hi - lo) >= self._floor

    def _create_roots(self) -> None:
        res = self.initial_resolution
        ks = np.indices(tuple(res)).reshape(self.n, -1).T  # C order: last joint fastest
        lo = np.empty(ks.shape)
        hi = np.empty(ks.shape)
        for j in range(self.n):
            lo[:, j] = self._edges[j][ks[:, j]]
            hi[:, j] = self._edges[j][ks[:, j] + 1]
        self._append(lo, hi)

    # ------------------------------------------------------------------ certification
    def _certify(self, idx: np.ndarray) -> None:
        """Certify nodes idx (one batched query per node)."""
        idx = np.asarray(idx, dtype=np.int64)
        if idx.size == 0:
            return
        lo, hi = self._lo[idx], self._hi[idx]
        c = 0.5 * (lo + hi)
        h = np.nextafter(np.maximum(hi - c, c - lo), np.inf)
        batch = self.certifier.certify_boxes(c, h)
        self._queries += int(idx.size)
        lab = batch.labels.astype(np.uint8)
        self._label[idx] = lab
        self._margin[idx] = batch.margin
        self._promise[idx] = batch.promise
        self._cert[idx] = True
        label_l, cert_l = self._label_l, self._cert_l
        for i, v in zip(idx.tolist(), lab.tolist()):
            label_l[i] = v
            cert_l[i] = True

    def _needs_split(self, i: int) -> bool:
        return (self._cert_l[i] and self._label_l[i] == _UNKNOWN and self._first_l[i] < 0
                and self._rho_l[i] > self.r_min and self._split_ok_l[i])

    def _split(self, leaves: Sequence[int] | np.ndarray) -> np.ndarray:
        """Split ``leaves`` and certify all their children in one batch; returns children."""
        nodes = np.asarray(leaves, dtype=np.int64)
        m, n = self._m, self.n
        lo, hi = self._lo[nodes], self._hi[nodes]
        b = nodes.shape[0]
        if self.split == "binary":
            dims = np.argmax(np.where(self._splittable(lo, hi), self.weights[None, :] * (hi - lo),
                                      -1.0), axis=1)
            rows = np.arange(b)
            mid = 0.5 * (lo[rows, dims] + hi[rows, dims])
            c_lo = np.repeat(lo, 2, axis=0)
            c_hi = np.repeat(hi, 2, axis=0)
            c_hi[2 * rows, dims] = mid
            c_lo[2 * rows + 1, dims] = mid
        else:
            dims = np.full(b, -1)
            mids = 0.5 * (lo + hi)
            bits = self._bits[None, :, :]
            c_lo = np.where(bits, mids[:, None, :], lo[:, None, :]).reshape(-1, n)
            c_hi = np.where(bits, hi[:, None, :], mids[:, None, :]).reshape(-1, n)
        children = self._append(c_lo, c_hi)
        firsts = children[0::m]
        self._first[nodes] = firsts
        self._dim[nodes] = dims
        for k, (i, f, j) in enumerate(zip(nodes.tolist(), firsts.tolist(), dims.tolist())):
            self._first_l[i] = f
            self._dim_l[i] = j
            if j >= 0:
                s = float(mid[k])
                self._sval[i] = s
                self._sval_l[i] = s
            else:
                self._mid_l[i] = mids[k].tolist()
        self._certify(children)
        return children

    # ------------------------------------------------------------------ building
    def build_step(self, max_queries: int) -> bool:
        """Spend at most ``max_queries`` distance queries; True when the build is complete.

        Raises:
            ConfigError: ``max_queries`` is below the children per split (2, or 2^n for "full").
        """
        m = self._m
        if max_queries < m:
            raise ConfigError("<argument>", "max_queries", f"must be at least {m} (children per split)")
        left = int(max_queries)
        if self.budget is not None:
            left = min(left, self.budget - self._queries)
        R = self._n_roots
        if self._next_root < R and left > 0:
            k = min(R - self._next_root, left)
            idx = np.arange(self._next_root, self._next_root + k)
            todo = idx[~self._cert[idx]]
            self._certify(todo)
            left -= int(todo.size)
            self._next_root += k
            for i in todo.tolist():
                if self._needs_split(i):
                    heapq.heappush(self._heap, self._key(i))
        while self._next_root == R and left >= m:
            if not self._round and not self._next_round():
                break
            k = min(len(self._round), left // m)
            batch, self._round = self._round[:k], self._round[k:]
            batch = [i for i in batch if self._needs_split(i)]  # a lazy lookup may have split it
            if batch:
                children = self._split(batch)
                left -= m * len(batch)
                self._staged.extend(c for c in children.tolist() if self._needs_split(c))
        done = self._complete()
        if done:
            log.debug("tree complete: %d nodes, %d queries", self._count, self._queries)
        return done

    def _key(self, i: int) -> tuple[int, float, int]:
        """Heap key of pending box i (smallest first; module docstring, Order of refinement)."""
        vol = float(self._vol[i])
        p = float(self._promise[i])
        if self.order == "promise" and p > 0.0:  # (NaN, a box certified before 0.2: not > 0)
            return 0, -(math.log(vol) + self.n * math.log(min(p, 1.0))), i
        return 1, -vol, i

    def _next_round(self) -> bool:
        """Start a refinement round: the staged children of the last round join the queue, then
        the :data:`ROUND` best pending boxes (as many as the budget pays for) are taken. False
        when there is nothing left to split (or no budget for one split)."""
        for c in self._staged:
            heapq.heappush(self._heap, self._key(c))
        self._staged = []
        size = ROUND
        if self.budget is not None:
            size = min(size, (self.budget - self._queries) // self._m)
        heap = self._heap
        while heap and len(self._round) < size:
            i = heapq.heappop(heap)[2]
            if self._needs_split(i):
                self._round.append(i)
        return bool(self._round)

    def _pending(self) -> int:
        return len(self._heap) + len(self._round) + len(self._staged)

    def _complete(self) -> bool:
        if self._next_root < self._n_roots:
            return self.budget is not None and self._queries >= self.budget
        if not self._pending():
            return True
        return self.budget is not None and self.budget - self._queries < self._m

    def build_progress(self) -> tuple[int, int]:
        """(queries spent, total): the budget, or a lower estimate of the queries a full build
        needs (spent + uncertified roots + m per pending box)."""
        if self.budget is not None:
            return self._queries, self.budget
        rest = int((~self._cert[:self._n_roots]).sum()) + self._m * self._pending()
        return self._queries, self._queries + rest

    def build(self, step: int = 4096) -> CellTree:
        """Run :meth:`build_step` until complete (convenience); returns self."""
        step = max(step, self._m)
        while not self.build_step(step):
            pass
        return self

    # ------------------------------------------------------------------ lookup
    def _root_of(self, x: list[float], d: list[float] | None) -> int:
        r = 0
        for j in range(self.n):
            e = self._edges_l[j]
            xj = x[j]
            k = bisect_right(e, xj) - 1
            last = self._res_l[j] - 1
            if k > last:
                k = last
            elif k < 0:
                k = 0
            if d is not None and d[j] < 0.0 and k > 0 and xj == e[k]:
                k -= 1
            r += k * self._strides[j]
        return r

    def _locate(self, x: list[float], d: list[float] | None, refine: bool) -> int:
        """Leaf containing x (Python floats, inside the box). With direction d, ties on split
        planes go to the side the segment moves into (d_j >= 0: upper)."""
        node = self._root_of(x, d)
        first_l, dim_l, sval_l = self._first_l, self._dim_l, self._sval_l
        while True:
            f = first_l[node]
            if f < 0:
                if refine and self.may_refine():
                    if not self._cert_l[node]:
                        self._certify(np.array([node]))
                        continue
                    if self._needs_split(node):
                        self._split([node])
                        continue
                return node
            j = dim_l[node]
            if j >= 0:
                s = sval_l[node]
                xj = x[j]
                up = xj > s or (xj == s and (d is None or d[j] >= 0.0))
                node = f + 1 if up else f
            else:
                mids = self._mid_l[node]
                k = 0
                for jj in range(self.n):
                    xj, s = x[jj], mids[jj]
                    if xj > s or (xj == s and (d is None or d[jj] >= 0.0)):
                        k |= 1 << jj
                node = f + k

    def _prep_point(self, q) -> list[float] | None:
        x = np.asarray(q, dtype=np.float64).reshape(-1).tolist()
        if len(x) != self.n:
            raise ConfigError("<argument>", "q", f"expected {self.n} joint values, got {len(x)}")
        for j in self._wrap_idx:
            if not -WRAP_LIMIT <= x[j] <= WRAP_LIMIT:
                return None  # NaN, or too large to wrap exactly (robot.WRAP_LIMIT): UNKNOWN
            x[j] = wrap_angle(x[j])
        lo, hi = self._lower_l, self._upper_l
        for j in range(self.n):
            xj = x[j]
            if not (lo[j] <= xj <= hi[j]):
                return None
        return x

    def leaf_of(self, q: np.ndarray, refine: bool | None = None) -> int | None:
        """Index of the leaf containing q (None outside the box); refines in lazy mode."""
        x = self._prep_point(q)
        if x is None:
            return None
        return self._locate(x, None, self.refining if refine is None else refine)

    def label(self, q: np.ndarray) -> Label:
        """Label of one configuration (fast path: Python scalars, no array allocation per level).

        In lazy mode this refines the tree along q's branch (see the module docstring).
        """
        x = self._prep_point(q)
        if x is None:
            return Label.UNKNOWN
        return Label(self._label_l[self._locate(x, None, self.refining)])

    def query_or_add(self, q: np.ndarray) -> Label:
        """Label of q, refining the tree as needed (lazy lookup, whatever ``self.refining`` is)."""
        x = self._prep_point(q)
        if x is None:
            return Label.UNKNOWN
        return Label(self._label_l[self._locate(x, None, True)])

    def _prep_batch(self, Q) -> tuple[np.ndarray, np.ndarray]:
        Q = np.asarray(Q, dtype=np.float64).reshape(-1, self.n)
        usable = self.robot.wrappable(Q)  # finite, continuous joints within WRAP_LIMIT
        if self._wraps.any():
            with np.errstate(invalid="ignore"):
                Q = self.robot.wrap(Q)
        inside = usable & np.all((Q >= self.lower) & (Q <= self.upper), axis=1)
        return Q, inside

    def _locate_batch(self, X: np.ndarray) -> np.ndarray:
        """Leaves of the rows of X (all inside the box), vectorised over rows."""
        m = X.shape[0]
        idx = np.zeros(m, dtype=np.int64)
        for j in range(self.n):
            k = np.searchsorted(self._edges[j], X[:, j], side="right") - 1
            idx += np.clip(k, 0, self._res_l[j] - 1) * self._strides[j]
        first, dim, sval = self._first, self._dim, self._sval
        while True:
            f = first[idx]
            inner = np.flatnonzero(f >= 0)
            if inner.size == 0:
                return idx
            nodes = idx[inner]
            dims = dim[nodes].astype(np.int64)
            child = f[inner]
            binary = dims >= 0
            if binary.all():
                child = child + (X[inner, dims] >= sval[nodes])
            else:
                bi = np.flatnonzero(binary)
                child[bi] += X[inner[bi], dims[bi]] >= sval[nodes[bi]]
                fi = np.flatnonzero(~binary)
                fn = nodes[fi]
                mids = 0.5 * (self._lo[fn] + self._hi[fn])
                child[fi] += (X[inner[fi]] >= mids).astype(np.int64) @ self._pow2
            idx[inner] = child

    def _leaves_for(self, Q, refine: bool) -> tuple[np.ndarray, np.ndarray]:
        Q, inside = self._prep_batch(Q)
        rows = np.flatnonzero(inside)
        X = Q[rows]
        while True:
            leaves = self._locate_batch(X)
            if not (refine and self.may_refine()):
                return rows, leaves
            uniq = np.unique(leaves)
            unc = uniq[~self._cert[uniq]]
            if unc.size:
                self._certify(unc)
                continue
            todo = [i for i in uniq.tolist() if self._needs_split(i)]
            if not todo:
                return rows, leaves
            for s in range(0, len(todo), MAX_BATCH):
                self._split(todo[s:s + MAX_BATCH])

    def labels(self, Q: np.ndarray) -> np.ndarray:
        """Labels (m,) uint8; in lazy mode refines (one batched query per level for all rows)."""
        Q = np.asarray(Q, dtype=np.float64).reshape(-1, self.n)
        out = np.zeros(Q.shape[0], dtype=np.uint8)
        rows, leaves = self._leaves_for(Q, self.refining)
        out[rows] = self._label[leaves]
        return out

    def clearances(self, Q: np.ndarray) -> np.ndarray:
        """Certified workspace clearance [m]: the FREE leaf's margin, -inf elsewhere."""
        Q = np.asarray(Q, dtype=np.float64).reshape(-1, self.n)
        out = np.full(Q.shape[0], -np.inf)
        rows, leaves = self._leaves_for(Q, self.refining)
        free = self._label[leaves] == _FREE
        out[rows[free]] = self._margin[leaves[free]]
        return out

    # ------------------------------------------------------------------ segments
    def segment_in_inner(self, qa: Sequence[float] | np.ndarray,
                         qb: Sequence[float] | np.ndarray) -> bool:
        """True when the whole segment qa -> qb lies in FREE leaves (exact leaf traversal; in
        lazy mode UNKNOWN leaves met on the way are refined first)."""
        return self._walk(qa, qb, inner=True)

    def segment_in_outer(self, qa: Sequence[float] | np.ndarray,
                         qb: Sequence[float] | np.ndarray) -> bool:
        """True when no point of the segment lies in an OCCUPIED leaf (exact leaf traversal; in
        lazy mode UNKNOWN leaves met on the way are refined first)."""
        return self._walk(qa, qb, inner=False)

    def _walk(self, qa, qb, inner: bool) -> bool:
        """Leaf-by-leaf traversal.

        At parameter t the walk is at x = a + t d; it finds the leaf that contains x and the
        points just after it (direction-aware tie rule of :meth:`_locate`), computes the
        parameter where the segment leaves that closed box (the smallest face crossing), snaps
        the crossing coordinates onto the face, and continues from there. Faces shared by
        several leaves need no special case: the next lookup picks the leaf on the far side.
        """
        refine = self.refining
        skip = self._wraps
        if not (self.robot.wrappable(qa) and self.robot.wrappable(qb)):
            return False  # a non-finite or unwrappable end: nothing to vouch for
        for a, d, t0, t1 in segment_pieces(self.robot, qa, qb):
            lo_t, hi_t = clip_to_box(a, d, t0, t1, self.lower, self.upper, skip)
            if lo_t > hi_t:
                if inner:
                    return False
                continue
            if inner and (lo_t > t0 + CLIP_SLACK or hi_t < t1 - CLIP_SLACK):
                return False
            if lo_t <= t0 + CLIP_SLACK:
                lo_t = t0
            if hi_t >= t1 - CLIP_SLACK:
                hi_t = t1
            al, dl = a.tolist(), d.tolist()
            n = self.n
            t = lo_t
            x = [min(max(al[j] + t * dl[j], self._lower_l[j]), self._upper_l[j]) for j in range(n)]
            stuck = 0
            while True:
                node = self._locate(x, dl, refine)
                lab = self._label_l[node]
                if inner and lab != _FREE:
                    return False
                if not inner and lab == _OCCUPIED:
                    return False
                lo_n = self._lo[node].tolist()
                hi_n = self._hi[node].tolist()
                te = math.inf
                exits: list[int] = []
                for j in range(n):
                    dj = dl[j]
                    if dj > 0.0:
                        tj = (hi_n[j] - al[j]) / dj
                    elif dj < 0.0:
                        tj = (lo_n[j] - al[j]) / dj
                    else:
                        continue
                    if tj < te:
                        te, exits = tj, [j]
                    elif tj == te:
                        exits.append(j)
                if te >= hi_t:
                    break
                if te <= t:
                    # Rounding put x on (or a hair before) a face it is crossing: snap and retry.
                    stuck += 1
                    if stuck > 2 * n + 2:
                        log.warning("segment walk made no progress at t=%r; answering conservatively", t)
                        return not inner
                    for j in exits:
                        x[j] = hi_n[j] if dl[j] > 0.0 else lo_n[j]
                    continue
                stuck = 0
                t = te
                x = [al[j] + t * dl[j] for j in range(n)]
                for j in exits:
                    x[j] = hi_n[j] if dl[j] > 0.0 else lo_n[j]
                for j in range(n):  # keep inside the box against rounding
                    x[j] = min(max(x[j], self._lower_l[j]), self._upper_l[j])
        return True

    # ------------------------------------------------------------------ summaries
    @property
    def queries(self) -> int:
        """Distance queries (box centres) spent on this tree."""
        return self._queries

    @property
    def node_count(self) -> int:
        return self._count

    def describe_resolution(self) -> str:
        return f"r_min {self.r_min:g} m"

    def volume_fractions(self) -> VolumeFractions:
        """Exact certified fractions (sums of leaf volumes) of the planning box."""
        V = self._box_volume
        N = self._count
        leaf = self._first[:N] < 0
        lab, vol = self._label[:N], self._vol[:N]
        free = float(vol[leaf & (lab == _FREE)].sum()) / V if V > 0 else 0.0
        occ = float(vol[leaf & (lab == _OCCUPIED)].sum()) / V if V > 0 else 0.0
        return VolumeFractions(free, occ, max(0.0, 1.0 - free - occ), self._queries)

    def leaves(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All leaf boxes ``(lower (m, n), upper (m, n), label (m,) uint8)``; uncertified roots of a
        lazy tree are UNKNOWN leaves."""
        mask = self._first[:self._count] < 0
        return (self._lo[:self._count][mask].copy(), self._hi[:self._count][mask].copy(),
                self._label[:self._count][mask].copy())

    def leaf_margins(self) -> np.ndarray:
        """Certified margin [m] of every leaf, in :meth:`leaves` order (NaN: uncertified)."""
        mask = self._first[:self._count] < 0
        return self._margin[:self._count][mask].copy()

    def depth_stats(self) -> dict[str, float]:
        """Leaf count, node count, and the mean / max number of splits from a root to a leaf."""
        depth = np.zeros(self._count, dtype=np.int64)
        f = self._first[:self._count]
        for i in range(self._count):  # children always come after their parent
            if f[i] >= 0:
                depth[f[i]:f[i] + self._m] = depth[i] + 1
        leaf = f < 0
        return {"nodes": float(self._count), "leaves": float(leaf.sum()),
                "mean_depth": float(depth[leaf].mean()) if leaf.any() else 0.0,
                "max_depth": float(depth.max()) if self._count else 0.0}

    # ------------------------------------------------------------------ persistence
    def to_arrays(self) -> dict[str, np.ndarray]:
        """Full state (tree, pending queue, counters, parameters) as plain numpy arrays."""
        N = self._count
        pending = np.array(sorted(key[2] for key in self._heap), dtype=np.int64)
        out = {
            "kind": np.array(self.kind),
            "lower": self.lower.copy(),
            "upper": self.upper.copy(),
            "weights": self.weights.copy(),
            "r_min": np.array(self.r_min),
            "split": np.array(self.split),
            "initial_resolution": self.initial_resolution.copy(),
            "budget": np.array(-1 if self.budget is None else self.budget),
            "refining": np.array(self.refining),
            "node_lower": self._lo[:N].copy(),
            "node_upper": self._hi[:N].copy(),
            "node_volume": self._vol[:N].copy(),
            "node_margin": self._margin[:N].copy(),
            "node_promise": self._promise[:N].copy(),
            "node_label": self._label[:N].copy(),
            "node_certified": self._cert[:N].copy(),
            "node_first_child": self._first[:N].copy(),
            "node_split_dim": self._dim[:N].copy(),
            "node_split_value": self._sval[:N].copy(),
            "pending": pending,
            "order": np.array(self.order),
            "round": np.array(self._round, dtype=np.int64),
            "staged": np.array(self._staged, dtype=np.int64),
            "next_root": np.array(self._next_root),
            "queries": np.array(self._queries),
        }
        out.update(self.identity().to_arrays())
        return out

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray], certifier: Certifier) -> CellTree:
        """Rebuild a tree (and its pending work) from :meth:`to_arrays` output.

        Raises:
            MapFileError: a field is missing or inconsistent.
            MapMismatch: the arrays were built for another robot, scene or bound.
        """
        check_identity(MapIdentity.from_arrays(arrays), MapIdentity.of(certifier))
        self = cls.__new__(cls)
        budget = int(require(arrays, "budget"))
        self._setup(certifier, float(require(arrays, "r_min")), require(arrays, "initial_resolution"),
                    str(require(arrays, "split")), None if budget < 0 else budget,
                    bool(require(arrays, "refining")),
                    str(arrays["order"]) if "order" in arrays else "volume")  # 0.1.0: volume
        if not np.array_equal(np.asarray(arrays["weights"]), self.weights):
            raise MapMismatch("bound weights", repr(self.weights.tolist()),
                              repr(np.asarray(arrays["weights"]).tolist()))
        lo = np.asarray(require(arrays, "node_lower"), dtype=np.float64)
        N = lo.shape[0]
        if lo.ndim != 2 or lo.shape[1] != self.n or N < self._n_roots:
            raise MapFileError(f"node_lower has shape {lo.shape}, expected (>= {self._n_roots}, {self.n})")
        self._reserve(max(2 * N, 1024))
        self._count = N
        self._lo[:N] = lo
        self._hi[:N] = require(arrays, "node_upper")
        self._vol[:N] = require(arrays, "node_volume")
        self._margin[:N] = require(arrays, "node_margin")
        if "node_promise" in arrays:  # (absent in files of 0.1.0)
            self._promise[:N] = require(arrays, "node_promise")
        self._label[:N] = require(arrays, "node_label")
        self._cert[:N] = require(arrays, "node_certified")
        self._first[:N] = require(arrays, "node_first_child")
        self._dim[:N] = require(arrays, "node_split_dim")
        self._sval[:N] = require(arrays, "node_split_value")
        self._first_l = self._first[:N].tolist()
        self._dim_l = self._dim[:N].tolist()
        self._sval_l = self._sval[:N].tolist()
        self._label_l = self._label[:N].tolist()
        self._cert_l = self._cert[:N].tolist()
        self._rho_l = (0.5 * (self._hi[:N] - self._lo[:N]) @ self.weights).tolist()
        ok = self._splittable(self._lo[:N], self._hi[:N])
        self._split_ok_l = (ok.any(axis=1) if self.split == "binary" else ok.all(axis=1)).tolist()
        self._mid_l = {}
        for i in np.flatnonzero((self._first[:N] >= 0) & (self._dim[:N] < 0)).tolist():
            self._mid_l[i] = (0.5 * (self._lo[i] + self._hi[i])).tolist()
        lists = {}
        for key in ("pending", "round", "staged"):
            v = np.asarray(arrays[key] if key in arrays else np.zeros(0), dtype=np.int64).ravel()
            if v.size and (v.min() < 0 or v.max() >= N):
                raise MapFileError(f"{key} refers to nodes outside the tree")
            lists[key] = v.tolist()
        self._heap = [self._key(i) for i in lists["pending"]]
        heapq.heapify(self._heap)
        self._round, self._staged = lists["round"], lists["staged"]
        self._next_root = int(require(arrays, "next_root"))
        self._queries = int(require(arrays, "queries"))
        return self


__all__ = ["CellTree", "MAX_ROOTS", "SPLITS"]
