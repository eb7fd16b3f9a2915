"""Uniform grids: the planning box cut into N_1 x ... x N_n equal closed cells, each certified once.

Cells. With the planning box [a, b] = prod_j [a_j, b_j] (``robot.lower``, ``robot.upper``) and
h_j = (b_j - a_j) / N_j, cell k (an integer vector, 0 <= k_j < N_j) is the closed box
``V_k = prod_j [a_j + k_j h_j, a_j + (k_j + 1) h_j]``, centre ``a + (k + 1/2) h``, half-widths h / 2.
These cells partition the box (they overlap only on shared faces); a grid of ``linspace(a, b, N)``
sample points would not (its "cells" around boundary samples reach outside the box and a centre
sample certifies nothing about a neighbourhood without a bound). Cells are stored flattened in
C order: flat index ``sum_j k_j * stride_j`` with ``stride_{n-1} = 1``.

Certification. Each cell costs one distance query at its centre: :meth:`Certifier.certify_boxes`
applies the displacement bound of :mod:`cspace_ompl.bounds` to the half-widths

    delta_j = (h_j / 2) * (1 + INFLATION),   INFLATION = 1e-6,

i.e. to a box slightly larger than V_k. The label proven for that box holds on every point of it,
hence on all of the closed cell V_k with room to spare: the inflated boxes of neighbouring cells
overlap by INFLATION * h_j / 2 beyond each shared face. That overlap (5e-7 cells) is many orders of
magnitude wider than the floating-point error (~1e-15 cells) of computing a centre
``a + (k + 1/2) h`` or an index ``floor((q - a) / h)``, so no rounding in the centre, the index
computation or the segment walk can place a configuration in a cell whose certificate does not
cover it. The cost is a relative 1e-6 increase of each cell's displacement bound: invisible in the
certified volume.

Which cell answers for q (boundary rule). A configuration on a shared face or corner lies in
several closed cells. A FREE certificate proves *every* configuration of the (inflated) closed
cell collision-free, so if ANY cell containing q is FREE, q is certified free; likewise if any
cell containing q is OCCUPIED, q is certified in collision. (A point cannot honestly be in both a
FREE and an OCCUPIED cell; if a defective map ever said so, the point is reported UNKNOWN.) The
"least favourable" rule (FREE only if all containing cells are FREE) would also be sound, but it
would throw away certificates that do apply. The lookup therefore takes the floor cell
``k = floor((q - a) / h)`` (clamped into the box) and, only when q is within ``NEAR = INFLATION / 5``
cells of a face (so certainly inside the neighbour's inflated box too), also the neighbours across
that face, and combines their labels as above. Configurations outside the box by more than NEAR
cells (on non-wrapping joints) are UNKNOWN. Continuous joints are wrapped into [-pi, pi) first;
their first and last cells are neighbours (the robot is 2 pi periodic in such a joint, so a
certificate for the box [pi - h, pi + eps] covers [-pi, -pi + eps] as well).

Segments. :meth:`UniformGrid.segment_in_inner` walks the cells the straight segment passes
through (an n-dimensional Amanatides & Woo traversal in cell units, continuous joints the short way
round on an unbounded periodic lattice, so crossing +-pi needs no special case). Between two
consecutive face crossings the segment stays in one closed cell; a crossing point lies in the cells
on both sides. When several faces are crossed at (numerically) the same parameter the segment goes
through an edge or corner; the inner test then also requires every cell touching that edge or
corner to be FREE (conservative: never returns True in doubt), while the outer test only looks at
the cells the segment certainly enters (never returns False in doubt).
"""

from __future__ import annotations

import itertools
import logging
import math
from collections.abc import Iterator, Mapping, Sequence

import numpy as np

from ..errors import ConfigError, MapFileError, MapMismatch
from ..robot import WRAP_LIMIT
from ._geometry import TWO_PI
from .base import CertifiedMap, MapIdentity, check_identity
from .cells import Certifier, Label, VolumeFractions

logger = logging.getLogger(__name__)

#: Relative inflation of the half-widths handed to the certifier (module docstring).
INFLATION = 1e-6

#: Default number of cells certified per call of ``certify_boxes``.
DEFAULT_BATCH = 4096

#: Largest grid accepted (cells); beyond this the arrays alone need gigabytes.
MAX_CELLS = 1 << 28

#: Two face crossings of a segment closer than this (in the segment parameter s in [0, 1]) are
#: treated as one crossing of an edge or corner.
TIE = 1e-10

#: Segments crossing more faces than this (sum of |dq_j| / h_j) are walked with numpy.
LONG_SEGMENT = 48

_U, _F, _O = int(Label.UNKNOWN), int(Label.FREE), int(Label.OCCUPIED)


def _combine(labels: Sequence[int]) -> int:
    """Label of a point lying in closed cells with these labels (module docstring, boundary rule)."""
    free = _F in labels
    occ = _O in labels
    if free and not occ:
        return _F
    if occ and not free:
        return _O
    return _U


class UniformGrid(CertifiedMap):
    """A uniform grid of certified closed cells over the planning box.

    Build it with :meth:`start` + :meth:`build_step` (resumable), or :meth:`build` in one go.

    Attributes:
        robot: The robot the map is for.
        lower, upper: The planning box (n,) [rad or m] (``robot.lower``, ``robot.upper``).
        resolution: Cells per joint (n,).
        h: Cell widths (n,) [rad or m].
        bound_kind: ``"global"``, ``"joint"`` or ``"link"``.
        labels_flat: (prod N,) uint8 :class:`Label` per cell, C order (UNKNOWN until certified).
        margins: (prod N,) float64 certified clearance lower bound [m] valid on the whole cell
            (-inf until certified).
    """

    kind = "grid"

    def __init__(self, certifier: Certifier | None, robot, resolution: np.ndarray,
                 lower: np.ndarray, upper: np.ndarray, bound_kind: str, labels: np.ndarray,
                 margins: np.ndarray, next_cell: int, batch: int = DEFAULT_BATCH,
                 inflation: float = INFLATION) -> None:
        self.certifier = certifier
        self.robot = robot
        self.resolution = np.asarray(resolution, dtype=np.int64)
        self.lower = np.asarray(lower, dtype=np.float64)
        self.upper = np.asarray(upper, dtype=np.float64)
        self.bound_kind = str(bound_kind)
        self.labels_flat = labels
        self.margins = margins
        self.next_cell = int(next_cell)
        self.batch = int(batch)
        self.inflation = float(inflation)
        self.near = self.inflation / 5.0
        n = self.resolution.shape[0]
        self.n = n
        self.h = (self.upper - self.lower) / self.resolution
        self.total = int(np.prod(self.resolution))
        self.shape = tuple(int(x) for x in self.resolution)
        self.strides = np.array([int(np.prod(self.resolution[j + 1:])) for j in range(n)],
                                dtype=np.int64)
        self.wraps = np.asarray(robot.wraps, dtype=bool)
        # Plain-Python copies for the scalar lookup path (no numpy per call).
        self._dims = tuple(
            (bool(self.wraps[j]), float(self.lower[j]), float(self.h[j]), int(self.resolution[j]),
             int(self.strides[j]))
            for j in range(n)
        )
        self._scalar: dict = {}  # compiled scalar lookups by item access, see point_lookup
        # Cell ranges [a, b) beyond next_cell certified out of order (parallel builds), sorted
        # and disjoint; every cell below next_cell is certified.
        self._done: list[tuple[int, int]] = []
        # The last cell this grid had the certifier evaluate (None: none yet), see certify_cells.
        self._last: int | None = None

    # ------------------------------------------------------------------ construction
    @classmethod
    def start(cls, certifier: Certifier, resolution: int | Sequence[int] | None = None,
              batch: int = DEFAULT_BATCH) -> UniformGrid:
        """An empty grid (every cell UNKNOWN) ready for :meth:`build_step`.

        Args:
            certifier: Exact distance + displacement bound of the robot and scene.
            resolution: Cells per joint: one int for all joints or one per joint (default:
                :func:`default_resolution`).
            batch: Cells per ``certify_boxes`` call (memory vs. call overhead; results do not
                depend on it).
        """
        robot = certifier.robot
        n = robot.n
        if resolution is None:
            resolution = default_resolution(n)
        res = np.atleast_1d(np.asarray(resolution))
        if res.shape == (1,) and n > 1:
            res = np.repeat(res, n)
        if res.shape != (n,) or not np.all(np.equal(np.mod(res, 1), 0)) or np.any(res < 1):
            raise ConfigError("<argument>", "resolution",
                              f"expected a positive integer or {n} positive integers "
                              f"(one per joint: {', '.join(robot.joint_names)}), got {resolution!r}")
        res = res.astype(np.int64)
        total = int(np.prod(res.astype(object)))
        if total > MAX_CELLS:
            raise ConfigError("<argument>", "resolution",
                              f"{'x'.join(map(str, res))} = {total} cells is more than the "
                              f"{MAX_CELLS} a grid may hold; use the adaptive tree for this robot")
        if batch < 1:
            raise ConfigError("<argument>", "batch", "must be a positive integer")
        # The certified overlap (INFLATION / 2 cells beyond each face) must dwarf the rounding of
        # coordinates near the box: keep it 1000 ulps wide at least.
        h = (robot.upper - robot.lower) / res
        ulp = np.spacing(np.maximum(np.abs(robot.lower), np.abs(robot.upper)))
        if np.any(INFLATION / 2 * h < 1e3 * ulp):
            raise ConfigError("<argument>", "resolution",
                              "cells this small are below the floating-point precision the grid's "
                              "soundness argument needs; use fewer cells per joint")
        labels = np.zeros(total, dtype=np.uint8)
        margins = np.full(total, -np.inf)
        return cls(certifier, robot, res, robot.lower, robot.upper, certifier.bound.kind, labels,
                   margins, 0, batch)

    @classmethod
    def certifying(cls, certifier: Certifier, resolution: Sequence[int],
                   inflation: float = INFLATION) -> UniformGrid:
        """A grid of these cells that stores none of them: it only serves :meth:`certify_cells`
        (a worker of a parallel build, which sends its blocks back to the grid being built)."""
        robot = certifier.robot
        empty = np.zeros(0, dtype=np.uint8)
        return cls(certifier, robot, np.asarray(resolution, dtype=np.int64), robot.lower,
                   robot.upper, certifier.bound.kind, empty, np.zeros(0), 0, DEFAULT_BATCH,
                   inflation)

    @classmethod
    def build_params(cls, robot, *, resolution=None, r_min=None, samples=None, budget=None,
                     seed: int = 0) -> dict:
        """``{"resolution": [N_1, ..., N_n]}`` (default :func:`default_resolution`)."""
        res = default_resolution(robot.n) if resolution is None else resolution
        if np.ndim(res) == 0:
            res = [res] * robot.n
        return {"resolution": [int(x) for x in res]}

    @classmethod
    def from_params(cls, certifier: Certifier, params) -> UniformGrid:
        return cls.start(certifier, resolution=params["resolution"])

    @classmethod
    def build(cls, certifier: Certifier, resolution: int | Sequence[int] | None = None,
              batch: int = DEFAULT_BATCH) -> UniformGrid:
        """Start and finish a grid in one call."""
        grid = cls.start(certifier, resolution, batch)
        while not grid.build_step(1 << 30):
            pass
        return grid

    def build_step(self, max_queries: int) -> bool:
        """Certify up to ``max_queries`` more cells (C order, skipping ranges certified out of
        order by :meth:`apply_cells`); True when every cell is done."""
        if self.next_cell >= self.total:
            return True
        if self.certifier is None:
            raise MapFileError("this grid was loaded without a certifier and cannot be built further")
        left = max(0, int(max_queries))
        while left > 0 and self.next_cell < self.total:
            i0 = self.next_cell
            i1 = min(self.total, i0 + left, self._done[0][0] if self._done else self.total)
            labels, margins = self.certify_cells(i0, i1)
            self.labels_flat[i0:i1] = labels
            self.margins[i0:i1] = margins
            left -= i1 - i0
            self.next_cell = i1
            self._advance()
        return self.next_cell >= self.total

    def certify_cells(self, start: int, stop: int) -> tuple[np.ndarray, np.ndarray]:
        """Labels (uint8) and margins [m] of cells ``start .. stop - 1`` (C order), certified in
        calls of at most :attr:`batch` cells; nothing is stored (:meth:`apply_cells` does).

        A cell's label and margin depend on its index alone, never on which cells are certified
        with it, so blocks certified anywhere and applied in any order give the serial grid.
        One caveat, and how it is met: coal's GJK/EPA warm-start from the previous query of each
        pair, which moves its answers by an ulp or so (:mod:`cspace_ompl.distance.coal_`). The
        serial build evaluates cell i right after cell i - 1 (cell 0 first, on a new certifier),
        so a range that does not continue this grid's last evaluation first re-evaluates cell
        ``start - 1`` (one discarded query) to put the backend in that state; a range starting
        at cell 0 needs a new certifier (the workers of a parallel build make one).
        """
        if self.certifier is None:
            raise MapFileError("this grid was loaded without a certifier and cannot be built further")
        start, stop = int(start), int(stop)
        if not 0 <= start <= stop <= self.total:
            raise ValueError(f"cell range {start}..{stop} is outside 0..{self.total}")
        labels = np.empty(stop - start, dtype=np.uint8)
        margins = np.empty(stop - start, dtype=np.float64)
        half = (self.h / 2.0) * (1.0 + self.inflation)
        if start > 0 and self._last != start - 1 and start < stop:
            self.certifier.certify_boxes(self.centres(np.array([start - 1])), half)
        self._last = stop - 1 if stop > start else self._last
        for i0 in range(start, stop, self.batch):
            i1 = min(stop, i0 + self.batch)
            res = self.certifier.certify_boxes(self.centres(np.arange(i0, i1, dtype=np.int64)), half)
            labels[i0 - start:i1 - start] = res.labels
            margins[i0 - start:i1 - start] = res.margin
        return labels, margins

    def apply_cells(self, start: int, stop: int, labels: np.ndarray, margins: np.ndarray) -> None:
        """Store the result of :meth:`certify_cells` for cells ``start .. stop - 1``, a range not
        yet certified (:meth:`pending_ranges`)."""
        start, stop = int(start), int(stop)
        if any(a < stop and start < b for a, b in self._done) or start < self.next_cell \
                or stop > self.total:
            raise ValueError(f"cell range {start}..{stop} is not pending")
        self.labels_flat[start:stop] = labels
        self.margins[start:stop] = margins
        self._done.append((start, stop))
        self._done.sort()
        self._advance()

    def _advance(self) -> None:
        """Merge the out-of-order ranges that touch the certified prefix into it."""
        done = self._done
        while done and done[0][0] <= self.next_cell:
            self.next_cell = max(self.next_cell, done.pop(0)[1])

    def pending_ranges(self) -> list[tuple[int, int]]:
        """The ranges ``[a, b)`` of cells not yet certified, in order."""
        out, at = [], self.next_cell
        for a, b in self._done + [(self.total, self.total)]:
            if a > at:
                out.append((at, a))
            at = max(at, b)
        return out

    def build_progress(self) -> tuple[int, int]:
        """(cells certified, cells in total)."""
        return self.next_cell + sum(b - a for a, b in self._done), self.total

    @property
    def complete(self) -> bool:
        return self.next_cell >= self.total

    def describe_resolution(self) -> str:
        res = self.resolution
        return str(int(res[0])) if np.all(res == res[0]) else "x".join(str(int(v)) for v in res)

    # ------------------------------------------------------------------ geometry of cells
    def cell_index(self, flat: np.ndarray) -> np.ndarray:
        """Integer cell coordinates (m, n) of flat indices (m,)."""
        return np.stack(np.unravel_index(np.asarray(flat, dtype=np.int64), self.shape), axis=-1)

    def centres(self, flat: np.ndarray) -> np.ndarray:
        """Cell centres (m, n) ``a + (k + 1/2) h`` of flat indices (m,)."""
        k = self.cell_index(flat)
        return self.lower + (k + 0.5) * self.h

    def cell_bounds(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Closed cell boxes ``(a + k h, a + (k + 1) h)``, each (m, n), of flat indices (m,)."""
        k = self.cell_index(flat)
        return self.lower + k * self.h, self.lower + (k + 1) * self.h

    def labels_array(self) -> np.ndarray:
        """Labels reshaped to the grid, shape ``resolution`` (a view)."""
        return self.labels_flat.reshape(self.shape)

    # ------------------------------------------------------------------ point lookup
    def _candidates(self, Q: np.ndarray) -> tuple[np.ndarray, dict[int, list[int]]]:
        """Cells whose certificates cover each configuration.

        Returns:
            primary: (m,) flat index of the floor cell, -1 outside the box.
            extra: row -> every covering cell (primary included) for the rare rows within NEAR of
                a face; rows not in it are covered by ``primary`` alone.
        """
        Q = np.asarray(Q, dtype=np.float64).reshape(-1, self.n)
        usable = self.robot.wrappable(Q)  # finite, continuous joints within WRAP_LIMIT
        with np.errstate(invalid="ignore"):
            Q = self.robot.wrap(Q)
        t = (Q - self.lower) / self.h
        N = self.resolution
        inside = usable & np.all((t >= -self.near) & (t <= N + self.near), axis=1)
        with np.errstate(invalid="ignore"):
            tf = np.floor(np.where(np.isfinite(t), t, 0.0))
        k = tf.astype(np.int64)
        frac = t - tf
        lo_face = frac < self.near
        hi_face = frac > 1.0 - self.near
        w = self.wraps
        k = np.where(w, np.mod(k, N), np.clip(k, 0, N - 1))
        primary = np.where(inside, k @ self.strides, -1)
        extra: dict[int, list[int]] = {}
        rows = np.flatnonzero(inside & np.any(lo_face | hi_face, axis=1))
        for r in rows:
            options = []
            for j in range(self.n):
                kj = int(k[r, j])
                opts = {kj}
                Nj = int(N[j])
                # The neighbour across a face whose inflated box provably contains q.
                for flag, nb in ((lo_face[r, j], int(tf[r, j]) - 1), (hi_face[r, j], int(tf[r, j]) + 1)):
                    if not flag:
                        continue
                    if w[j]:
                        opts.add(nb % Nj)
                    elif 0 <= nb < Nj:
                        opts.add(nb)
                options.append(sorted(opts))
            extra[int(r)] = [int(np.dot(c, self.strides)) for c in itertools.product(*options)]
        return primary, extra

    def labels(self, Q: np.ndarray) -> np.ndarray:
        """Certified labels (m,) uint8 of configurations Q (m, n) (boundary rule: module docstring)."""
        primary, extra = self._candidates(Q)
        out = np.where(primary >= 0, self.labels_flat[np.maximum(primary, 0)], _U).astype(np.uint8)
        for r, cells in extra.items():
            out[r] = _combine([int(self.labels_flat[c]) for c in cells])
        return out

    def clearances(self, Q: np.ndarray) -> np.ndarray:
        """Certified lower bound [m] on the workspace distance at each configuration, (m,).

        The margin of a FREE cell bounds the distance from below on its whole (inflated) box, so
        the largest margin among the FREE cells containing q is a valid bound; -inf elsewhere.
        """
        primary, extra = self._candidates(Q)
        p = np.maximum(primary, 0)
        ok = (primary >= 0) & (self.labels_flat[p] == _F)
        out = np.where(ok, self.margins[p], -np.inf)
        for r, cells in extra.items():
            free = [float(self.margins[c]) for c in cells if self.labels_flat[c] == _F]
            out[r] = max(free) if free and _combine([int(self.labels_flat[c]) for c in cells]) == _F \
                else -np.inf
        return out

    def label_of(self, q: Sequence[float]) -> int:
        """Label (int) of one configuration, in plain Python arithmetic (no numpy per call).

        Same answer as ``labels(q)``; this is the path for per-state validity checkers. The
        function is generated once per grid with the loop over joints unrolled and every constant
        bound as a local (about 0.3 us for two joints); it reads the live label array through a
        memoryview, so in-place label changes are seen at once.
        """
        return self.point_lookup()(q)

    def point_lookup(self, *, refine: bool = False, item: str = ""):
        """The compiled scalar lookup of :meth:`label_of` itself, ``f(q) -> int`` (a grid never
        refines: ``refine`` changes nothing). This is the one grid lookup: the validity checkers
        call it per state, ``labels`` / ``label`` give the same answers. ``item`` (``""`` or
        ``".value"``) is how coordinate j is read from q: ``q[j]`` or ``q[j].value`` (an OMPL
        state of SO2 components, read without a conversion)."""
        fn = self._scalar.get(item)
        if fn is None:
            fn = self._scalar[item] = self._compile_scalar(item)
        return fn

    def cell_of(self, q: Sequence[float] | np.ndarray) -> tuple[int, ...]:
        """Integer coordinates of the floor cell holding q (the primary cell of the lookup,
        module docstring), or ValueError when q is outside the box."""
        primary, _extra = self._candidates(np.asarray(q, dtype=np.float64).reshape(1, -1))
        if primary[0] < 0:
            raise ValueError(f"configuration {list(q)} is outside the grid's box")
        return tuple(int(k) for k in self.cell_index(primary)[0])

    def _slow_label(self, q: Sequence[float]) -> int:
        return int(self.labels(np.asarray(q, dtype=np.float64).reshape(1, -1))[0])

    def _compile_scalar(self, item: str = ""):
        """Build the unrolled scalar lookup (see :meth:`label_of`, :meth:`point_lookup`).

        Per joint: the value ``q[j]`` + ``item`` as a Python float (a numpy float32 would otherwise
        make the arithmetic float32, which misplaces q by up to ~1e-5 cells); continuous joints:
        outside +-WRAP_LIMIT (or NaN) -> UNKNOWN, then wrap; ``t = (x - a) / h``; outside
        [-NEAR, N + NEAR] (or NaN) -> UNKNOWN; ``k = floor(t)``; within NEAR of a face -> the
        general lookup with the boundary rule. Otherwise ``0 <= k < N`` holds (t in [N, N + NEAR]
        or [-NEAR, 0) is within NEAR of a face), so no clamping is needed. The source contains only
        names; every value is passed as a default argument, never formatted into the text.
        """
        env: dict[str, object] = {"_lab": memoryview(self.labels_flat), "_slow": self._slow_label,
                                  "_floor": math.floor, "_near": self.near,
                                  "_hi": 1.0 - self.near, "_PI": math.pi, "_TP": TWO_PI,
                                  "_float": float, "_WL": WRAP_LIMIT}
        if item not in ("", ".value"):
            raise ValueError(f"item access must be '' or '.value', got {item!r}")
        raw = ", ".join(f"x{j}" for j in range(self.n)) + ("," if self.n == 1 else "")
        body = [f"    x{j} = _float(q[{j}]{item})" for j in range(self.n)]
        for j, (wrap, a, h, N, stride) in enumerate(self._dims):
            env.update({f"_a{j}": a, f"_h{j}": h, f"_l{j}": -self.near, f"_u{j}": N + self.near,
                        f"_s{j}": stride})
            x = f"x{j}"
            if wrap:
                body += [f"    if not -_WL <= {x} <= _WL:",
                         "        return 0",
                         f"    w = ({x} + _PI) % _TP - _PI"]
                x = "w"
            body += [f"    t = ({x} - _a{j}) / _h{j}",
                     f"    if not (_l{j} <= t <= _u{j}):",
                     "        return 0",
                     f"    k{j} = _floor(t)",
                     f"    f = t - k{j}",
                     "    if f < _near or f > _hi:",
                     f"        return _slow(({raw}))"]
        index = " + ".join(f"k{j} * _s{j}" for j in range(self.n))
        args = ", ".join(f"{k}={k}" for k in env)
        src = f"def label_of(q, {args}):\n" + "\n".join(body) + f"\n    return _lab[{index}]\n"
        scope = dict(env)
        exec(compile(src, f"<UniformGrid.label_of n={self.n}>", "exec"), scope)
        return scope["label_of"]

    def is_free_inner(self, q) -> bool:
        return self.label_of(q) == _F

    def is_free_outer(self, q) -> bool:
        return self.label_of(q) != _O

    def label(self, q) -> Label:
        return Label(self.label_of(np.asarray(q, dtype=np.float64).reshape(-1).tolist()))

    # ------------------------------------------------------------------ volumes
    def volume_fractions(self) -> VolumeFractions:
        """Cells have equal volume, so fractions are cell counts over the total."""
        counts = np.bincount(self.labels_flat, minlength=3)
        tot = float(self.total)
        return VolumeFractions(float(counts[_F]) / tot, float(counts[_O]) / tot,
                               float(counts[_U]) / tot, self.queries)

    @property
    def queries(self) -> int:
        """Distance queries spent: one per certified cell."""
        return self.build_progress()[0]

    # ------------------------------------------------------------------ segments
    def _segment_units(self, qa, qb) -> tuple[list[float], list[float]] | None:
        """Start and displacement of the segment qa -> qb in cell units, in plain Python.

        The same formulas as ``robot.wrap`` / ``robot.difference`` (continuous joints: start
        wrapped into [-pi, pi), displacement the short way round: the raw difference when it is
        within [-pi, pi], as OMPL's SO2 interpolation, else wrapped into [-pi, pi)). None when an
        end is not finite or a continuous coordinate exceeds +-WRAP_LIMIT (its wrap would not be
        the angle forward kinematics sees): no walk can vouch for such a segment.
        """
        qa = qa.tolist() if isinstance(qa, np.ndarray) else list(qa)
        qb = qb.tolist() if isinstance(qb, np.ndarray) else list(qb)
        if len(qa) != self.n or len(qb) != self.n:
            raise ValueError(f"segment ends must have {self.n} coordinates")
        t0, dt = [], []
        pi = math.pi
        for x, y, (wrap, a, h, _N, _s) in zip(qa, qb, self._dims):
            x, y = float(x), float(y)
            if not (math.isfinite(x) and math.isfinite(y)):
                return None
            d = y - x
            if wrap:
                if not (-WRAP_LIMIT <= x <= WRAP_LIMIT and -WRAP_LIMIT <= y <= WRAP_LIMIT):
                    return None
                if not -pi <= d <= pi:
                    d = (d + pi) % TWO_PI - pi
                x = (x + pi) % TWO_PI - pi
            t0.append((x - a) / h)
            dt.append(d / h)
        return t0, dt

    def _walk(self, t0: list[float], dt: list[float]) -> Iterator[tuple[int, bool]]:
        """Flat indices of the cells met by the segment t0 + s dt, s in [0, 1] (cell units).

        Yields ``(flat, main)``: ``main`` cells contain a piece of the segment; non-main cells are
        the extra cells touching an edge or corner the segment passes through (or within TIE of).
        Non-wrapping coordinates must lie in [-NEAR, N + NEAR] at both ends (callers clip); indices
        are clamped into the box there, which is sound because the clamped part of the segment is
        within NEAR cells of the box face, inside the inflated boundary cell.
        """
        n = self.n
        dims = self._dims
        cur: list[int] = []
        step: list[int] = []
        s: list[float] = []
        for j in range(n):
            x, v = t0[j], dt[j]
            k = math.floor(x)
            if v < 0 and k == x:
                k -= 1  # on a face and moving down: the segment lives in the cell below
            cur.append(k)
            if v > 0:
                step.append(1)
                s.append((k + 1 - x) / v)
            elif v < 0:
                step.append(-1)
                s.append((k - x) / v)
            else:
                step.append(0)
                s.append(math.inf)

        def flat_of(c: Sequence[int]) -> int:
            f = 0
            for kj, (wrap, _a, _h, N, stride) in zip(c, dims):
                if wrap:
                    kj %= N
                elif kj >= N:
                    kj = N - 1
                elif kj < 0:
                    kj = 0
                f += kj * stride
            return f

        yield flat_of(cur), True
        while True:
            s_min = min(s)
            if s_min >= 1.0:
                return
            J = [j for j in range(n) if s[j] <= s_min + TIE and s[j] < 1.0]
            if len(J) > 1:
                for size in range(1, len(J)):
                    for sub in itertools.combinations(J, size):
                        c = list(cur)
                        for j in sub:
                            c[j] += step[j]
                        yield flat_of(c), False
            for j in J:
                cur[j] += step[j]
                nxt = cur[j] + 1 if step[j] > 0 else cur[j]
                s[j] = (nxt - t0[j]) / dt[j]
            yield flat_of(cur), True

    def _walk_arrays(self, t0: list[float], dt: list[float]) -> tuple[np.ndarray, np.ndarray]:
        """The cells of :meth:`_walk` at once, for long segments: ``(main, extra)`` flat indices.

        Same traversal in numpy: every face crossing ``s = (b - t0_j) / dt_j`` of every joint
        (the same expression as the scalar walk, so the same numbers), sorted; crossings within
        TIE of the first crossing of a group form one edge/corner crossing; the cell after each
        group is the start cell plus the accumulated steps. ``main`` lists the cells in order,
        ``extra`` the edge/corner cells of the groups with several crossings.
        """
        n = self.n
        k0 = np.empty(n, dtype=np.int64)
        step = np.zeros(n, dtype=np.int64)
        s_list, j_list = [], []
        for j in range(n):
            x, v = t0[j], dt[j]
            k = math.floor(x)
            if v < 0 and k == x:
                k -= 1
            k0[j] = k
            if v == 0:
                continue
            m = int(math.floor(abs(v))) + 2
            if v > 0:
                step[j] = 1
                b = k + 1 + np.arange(m, dtype=np.float64)
            else:
                step[j] = -1
                b = k - np.arange(m, dtype=np.float64)
            sj = (b - x) / v
            sj = sj[sj < 1.0]
            s_list.append(sj)
            j_list.append(np.full(sj.shape[0], j, dtype=np.int64))
        if s_list:
            s = np.concatenate(s_list)
            dims = np.concatenate(j_list)
        else:
            s = np.zeros(0)
            dims = np.zeros(0, dtype=np.int64)
        order = np.lexsort((dims, s))
        s, dims = s[order], dims[order]
        E = s.shape[0]
        # Anchored groups: an event joins the group of the first event within TIE before it.
        group_start = np.zeros(E, dtype=bool)
        extra_groups = []
        if E:
            i = 0
            starts = []
            # Groups are almost always single events; find the rare multi-event ones quickly.
            close = np.flatnonzero(np.diff(s) <= TIE) if E > 1 else np.zeros(0, dtype=np.int64)
            if close.size == 0:
                group_start[:] = True
            else:
                while i < E:
                    starts.append(i)
                    jj = i + 1
                    while jj < E and s[jj] <= s[i] + TIE:
                        jj += 1
                    if jj - i > 1:
                        extra_groups.append((i, jj))
                    i = jj
                group_start[starts] = True
        steps = np.zeros((E, n), dtype=np.int64)
        steps[np.arange(E), dims] = step[dims]
        cum = np.cumsum(steps, axis=0)
        last_of_group = np.flatnonzero(np.append(group_start[1:], True)) if E else np.zeros(0, dtype=np.int64)
        cells = np.vstack([k0[None, :], k0[None, :] + cum[last_of_group]])
        main = self._flat_of_array(cells)
        extra: list[int] = []
        for a, b in extra_groups:
            before = k0 + (cum[a - 1] if a > 0 else 0)
            J = dims[a:b].tolist()
            for size in range(1, len(J)):
                for sub in itertools.combinations(J, size):
                    c = before.copy()
                    for j in sub:
                        c[j] += step[j]
                    extra.append(int(self._flat_of_array(c[None, :])[0]))
        return main, np.array(extra, dtype=np.int64)

    def _flat_of_array(self, cells: np.ndarray) -> np.ndarray:
        """Flat indices of integer cell coordinates (m, n): wrapped or clamped as in the walk."""
        N = self.resolution
        c = np.where(self.wraps, np.mod(cells, N), np.clip(cells, 0, N - 1))
        return c @ self.strides

    def _clip(self, t0: list[float], dt: list[float]) -> tuple[float, float] | None:
        """Parameter range [s0, s1] of the segment inside the box on non-wrapping joints."""
        s0, s1 = 0.0, 1.0
        for j, (wrap, _a, _h, N, _stride) in enumerate(self._dims):
            if wrap:
                continue
            x, v = t0[j], dt[j]
            if v == 0.0:
                if not (-self.near <= x <= N + self.near):
                    return None
                continue
            ta, tb = (0.0 - x) / v, (N - x) / v
            if ta > tb:
                ta, tb = tb, ta
            s0, s1 = max(s0, ta), min(s1, tb)
            if s0 > s1:
                return None
        return s0, s1

    def _inside(self, t: Sequence[float]) -> bool:
        return all(wrap or (-self.near <= x <= N + self.near)
                   for x, (wrap, _a, _h, N, _s) in zip(t, self._dims))

    def segment_in_inner(self, qa, qb) -> bool:
        """True when every point of the closed segment qa -> qb lies in a FREE cell.

        Continuous joints go the short way round (``robot.difference``); no sampling: the walk
        visits every cell the segment passes through (module docstring for edges and corners).
        """
        units = self._segment_units(qa, qb)
        if units is None:
            return False  # a non-finite or unwrappable end: nothing is certified
        t0, dt = units
        t1 = [x + v for x, v in zip(t0, dt)]
        if not (self._inside(t0) and self._inside(t1)):
            return False  # the box is convex on non-wrapping joints: part of it is outside
        lab = self.labels_flat
        if sum(abs(v) for v in dt) > LONG_SEGMENT:
            main, extra = self._walk_arrays(t0, dt)
            return bool(np.all(lab[main] == _F) and np.all(lab[extra] == _F))
        for flat, _main in self._walk(t0, dt):
            if lab[flat] != _F:
                return False
        return True

    def segment_in_outer(self, qa, qb) -> bool:
        """True when no point of the segment qa -> qb lies in an OCCUPIED cell (outside the box
        there are no cells, hence no OCCUPIED ones). A non-finite or unwrappable end: False."""
        units = self._segment_units(qa, qb)
        if units is None:
            return False
        t0, dt = units
        rng = self._clip(t0, dt)
        if rng is None:
            return True
        s0, s1 = rng
        if s0 > 0.0 or s1 < 1.0:
            t0 = [x + s0 * v for x, v in zip(t0, dt)]
            dt = [(s1 - s0) * v for v in dt]
        lab = self.labels_flat
        if sum(abs(v) for v in dt) > LONG_SEGMENT:
            main, _extra = self._walk_arrays(t0, dt)
            return not bool(np.any(lab[main] == _O))
        for flat, main in self._walk(t0, dt):
            if main and lab[flat] == _O:
                return False
        return True

    def segment_cells(self, qa, qb, vectorised: bool | None = None) -> np.ndarray:
        """Flat indices of the cells the segment passes through, in order (main cells only).

        ``vectorised`` picks the numpy walk (True) or the scalar one (False); default: numpy for
        segments crossing more than LONG_SEGMENT faces, as the segment tests do.
        """
        units = self._segment_units(qa, qb)
        if units is None:
            raise ValueError("segment ends must be finite (continuous joints within WRAP_LIMIT)")
        t0, dt = units
        if vectorised is None:
            vectorised = sum(abs(v) for v in dt) > LONG_SEGMENT
        if vectorised:
            return self._walk_arrays(t0, dt)[0]
        return np.array([f for f, main in self._walk(t0, dt) if main], dtype=np.int64)

    # ------------------------------------------------------------------ cells and storage
    def leaves(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every cell's closed box and label: ``(lower (m, n), upper (m, n), label (m,))``."""
        flat = np.arange(self.total, dtype=np.int64)
        lo, hi = self.cell_bounds(flat)
        return lo, hi, self.labels_flat.copy()

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Full state, including the build position, as plain numeric / unicode arrays."""
        return {
            "kind": np.array(self.kind),
            "resolution": self.resolution.copy(),
            "lower": self.lower.copy(),
            "upper": self.upper.copy(),
            "bound_kind": np.array(self.bound_kind),
            "labels": self.labels_flat.copy(),
            "margins": self.margins.copy(),
            "next_cell": np.array(self.next_cell, dtype=np.int64),
            "batch": np.array(self.batch, dtype=np.int64),
            "inflation": np.array(self.inflation, dtype=np.float64),
            "joint_names": np.array(self.robot.joint_names, dtype=np.str_),
            **self.identity().to_arrays(),
            # Only a parallel build's checkpoint has cells certified out of order.
            **({"done_ranges": np.array(self._done, dtype=np.int64)} if self._done else {}),
        }

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray], certifier: Certifier | None) -> UniformGrid:
        """Rebuild a grid from :meth:`to_arrays`; ``certifier`` continues an unfinished build."""
        required = ("resolution", "lower", "upper", "bound_kind", "labels", "margins", "next_cell")
        missing = [k for k in required if k not in arrays]
        if missing:
            raise MapFileError(f"grid map is missing arrays: {', '.join(missing)}")
        if certifier is None:
            raise MapFileError("a grid needs the robot's certifier to be rebuilt")
        check_identity(MapIdentity.from_arrays(arrays), MapIdentity.of(certifier))
        robot = certifier.robot
        res = np.asarray(arrays["resolution"])
        if res.dtype.kind not in "iu" or res.shape != (robot.n,) or np.any(res < 1):
            raise MapFileError(f"grid resolution {res.tolist()} does not fit a {robot.n}-joint robot")
        total = int(np.prod(res.astype(object)))
        labels = np.asarray(arrays["labels"])
        margins = np.asarray(arrays["margins"])
        if labels.dtype != np.uint8 or labels.shape != (total,) or np.any(labels > 2):
            raise MapFileError(f"grid labels must be {total} uint8 values in 0..2")
        if margins.dtype != np.float64 or margins.shape != (total,):
            raise MapFileError(f"grid margins must be {total} float64 values")
        lower = np.asarray(arrays["lower"], dtype=np.float64)
        upper = np.asarray(arrays["upper"], dtype=np.float64)
        if lower.shape != (robot.n,) or upper.shape != (robot.n,):
            raise MapFileError("grid box has the wrong number of joints")
        if not (np.array_equal(lower, robot.lower) and np.array_equal(upper, robot.upper)):
            raise MapMismatch("planning box", f"{robot.lower.tolist()}..{robot.upper.tolist()}",
                              f"{lower.tolist()}..{upper.tolist()}")
        next_cell = int(arrays["next_cell"])
        if not 0 <= next_cell <= total:
            raise MapFileError(f"grid build position {next_cell} is outside 0..{total}")
        bound_kind = str(arrays["bound_kind"])
        batch = int(arrays["batch"]) if "batch" in arrays else DEFAULT_BATCH
        inflation = float(arrays["inflation"]) if "inflation" in arrays else INFLATION
        if not 0.0 < inflation < 1e-3:
            raise MapFileError(f"grid inflation {inflation} is outside (0, 1e-3)")
        grid = cls(certifier, robot, res.astype(np.int64), lower, upper, bound_kind,
                   labels.copy(), margins.copy(), next_cell, batch, inflation)
        done = np.asarray(arrays.get("done_ranges", np.zeros((0, 2))), dtype=np.int64)
        if done.size:
            if done.ndim != 2 or done.shape[1] != 2 or np.any(done[:, 0] >= done[:, 1]) \
                    or np.any(done[1:, 0] < done[:-1, 1]) or done[0, 0] <= next_cell \
                    or done[-1, 1] > total:
                raise MapFileError("grid done_ranges must be sorted disjoint ranges beyond "
                                   f"next_cell {next_cell} and within {total} cells")
            grid._done = [(int(a), int(b)) for a, b in done]
        return grid


def default_resolution(n: int) -> int:
    """A grid size that keeps the cell count near a few hundred thousand for n joints."""
    return {1: 1024, 2: 256, 3: 64, 4: 24, 5: 12, 6: 8}.get(n, 6)


__all__ = ["DEFAULT_BATCH", "INFLATION", "UniformGrid", "default_resolution"]
