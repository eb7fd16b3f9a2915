"""Sample coverings with safety certificates: certified balls around exactly evaluated samples.

One exact distance query at a sample c gives the signed distance D_p of every pair p. Instead of
thickening free samples by an arbitrary radius (which certifies nothing), a :class:`SampleCovering`
keeps, around each sample, the region that the query *proves* free or occupied.

Metric. With the ``link`` or ``joint`` bound, pair p's displacement bound over an offset dq is
``coeff[p] @ |dq|`` (:mod:`cspace_ompl.bounds`, items 1-2). The covering uses one weighted-L1
metric for all pairs,

    dist(q', c) = sum_j w_j |dq_j| [m],  w = bound.joint_weights() = max_p coeff[p],

with |dq_j| the angular difference |wrap(q'_j - c_j)| on continuous joints (the short way round:
the bound integrates along the short segment, which is as valid as any other). With the
``global`` bound the metric is L |dq|_2 (L = |Rj|_2, Cauchy-Schwarz, bounds.py item 2).

FREE ball. Let rho_p = max_j coeff[p, j] / w_j <= 1 (over w_j > 0). Then
coeff[p] @ |dq| <= rho_p * dist(q', c), and

    r_free = min_p (D_p - tol_p) / rho_p     (pairs with rho_p = 0 only need D_p - tol_p > 0)

certifies the open ball {q' : dist(q', c) < r_free} FREE when every D_p > tol_p: for q' in it and
every pair, coeff[p] @ |dq| < rho_p r_free <= D_p - tol_p, so the true distance at q' is at least
(D_p - tol_p) - coeff[p] @ |dq| > 0 (tol_p: the pair's error bound, d_p >= D_p - tol_p for the
solids, bounds.py item 5; 1-Lipschitz argument of bounds.py item 3). rho_p makes the ball larger
than the plain r = min_p (D_p - tol) (which is the rho_p = 1 case) whenever the closest pair does
not involve the joint of largest weight; the tighter region would be the intersection over pairs of
{coeff[p] @ |dq| < D_p - tol}, a polytope: the covering keeps a ball because its membership test,
nearest-neighbour index and segment walk stay simple.
For the global bound r_free = min_p (D_p - tol) in the metric L |dq|_2.

Local FREE balls (``link`` bound, the certifier's local radii: bounds.py item 4,
:meth:`~cspace_ompl.bounds.LocalRadii.ball_radii`). A FREE ball may carry its own weights u (n,)
instead of w: the ball {q' : sum_j u_j |dq_j| < rho} is FREE when every
rho max_j coeff_l[p, j] / u_j < D_p - tol_p, with coeff_l the ``link`` rule's rows for the local
radii Rl = ball_radii(A(c), rho) and u = max_g Rl: there every
coeff_l[p] @ |dq| <= rho max_j coeff_l[p, j] / u_j < D_p - tol_p, and Rl holds on that ball (the
proof of ``ball_radii``). Near the base the local radii are much smaller than R, so the ball
reaches farther along the proximal joints. :meth:`SampleCovering._local_free` tries radii
rho = m s on a geometric grid of factors s (m = min_p (D_p - tol_p), valid for any u since every
ratio coeff_l / u is at most 1), each candidate checked by the rule above, and keeps the
largest valid one when its ball's volume (2 rho)^n / (n! prod u) beats the global ball's. Since
u <= w componentwise, the ball lies in the w-ball of radius rho max_j (w_j / u_j), which is what
the index holds for it (its *index radius*); membership is always decided in the ball's own
metric.

OCCUPIED ball. A sample in collision with a certified depth PD_p for pair p certifies
{q' : dist(q', c) < (PD_p - tol_p) / rho_p} OCCUPIED: there coeff[p] @ |dq| < PD_p - tol_p, and
bounds.py item 3 (OCCUPIED) shows every such configuration collides. PD_p is the backend's depth
-D_p where the backend's depths are trusted (closed form, ``backend.depth_exact``; tol_p = tol),
and otherwise the closed-form witness depth w at the sample (the certifier's
:class:`~cspace_ompl.distance.witness.WitnessDepth`, for pairs in collision there;
tol_p = ``certifier.witness_tol``), which satisfies the same implication, w - tol_p > B_pair =>
collision (witness module, items 2-3). The covering takes the best pair. Meshes never certify
occupancy.

Radii are capped at twice the box diameter in the metric (a ball that large already holds the
whole box), which keeps the index finite; capping only shrinks a region, so it is sound.

Index. Balls live in flat arrays (centre, radius, weights, index radius, label, margin).
Membership of q in some ball of one label is answered exactly with a cKDTree on *lifted* points:
ball i becomes the point (s * c_i, R - r_i) in n + 1 dimensions (s = w for L1, s = L for L2; R =
the largest radius), and the query point is (s * q, 0) (r_i the index radius). In L1 the lifted
distance is dist(q, c_i) + R - r_i, below R iff dist(q, c_i) < r_i, so the nearest lifted point is
the ball with the largest slack r_i - dist and a radius-R ball query returns exactly the balls that
contain q; in L2 the lifted coordinate sqrt(R^2 - r_i^2) gives the same equivalence with squares.
Continuous joints use the cKDTree's periodic box (period 2 pi w_j), which measures the angular
difference. Every candidate is then re-checked with the exact metric of its ball, so the index only
proposes. Balls added one at a time (lazy use) wait in an unindexed tail, checked by brute force,
until it exceeds max(256, 10 % of the indexed balls); then the trees are rebuilt.

Volume. The union of balls has no closed form: :meth:`SampleCovering.volume_estimate` is a Monte
Carlo estimate with its standard error, while each individual label is exact.

Cells. A covering has no cells; :meth:`SampleCovering.leaves` exports the axis-aligned box
inscribed in each ball (half-widths r / (n u_j) for L1 balls of weights u, r / (L sqrt(n)) for L2 balls,
shrunk by 1e-9 relative so the closed box is inside the open ball), clipped to the planning box
(on a continuous joint the part of a box beyond +-pi is dropped).
"""

from __future__ import annotations

import itertools
import logging
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..errors import ConfigError, MapFileError, MapMismatch
from ._geometry import CLIP_SLACK, TWO_PI, clip_to_box, segment_pieces
from .base import CertifiedMap, MapIdentity, check_identity, require
from .cells import Certifier, Label, VolumeFractions

log = logging.getLogger(__name__)

_UNKNOWN, _FREE, _OCCUPIED = int(Label.UNKNOWN), int(Label.FREE), int(Label.OCCUPIED)

SEQUENCES = ("halton", "sobol", "uniform")

#: Smallest unindexed tail that triggers an index rebuild, and the relative one.
REBUILD_MIN = 256
REBUILD_FRACTION = 0.1

#: Balls remembered as recent answers (checked before the index).
_RECENT = 2

#: Relative shrink of inscribed boxes (closed box inside the open ball).
_INSCRIBED_SHRINK = 1e-9

#: Candidate radii per pass of the local FREE balls' search (:meth:`SampleCovering._local_free`).
_LOCAL_STEPS = 12


@dataclass(frozen=True)
class CoveringVolume:
    """Monte Carlo estimate of the certified fractions of the planning box.

    Attributes:
        free: Estimated FREE fraction (probes inside some free ball / probes).
        occupied: Estimated OCCUPIED fraction.
        free_stderr: Standard error sqrt(p (1 - p) / probes) of ``free``.
        occupied_stderr: Standard error of ``occupied``.
        probes: Number of uniform probe configurations.
        queries: Distance queries spent on the covering.
    """

    free: float
    occupied: float
    free_stderr: float
    occupied_stderr: float
    probes: int
    queries: int


@dataclass(frozen=True)
class Dispersion:
    """Monte Carlo estimate of the dispersion of the samples in the planning box.

    Attributes:
        value: max over probes of the distance [m] (the covering metric) to the nearest sample;
            a lower estimate of the true dispersion (a supremum over the whole box).
        probes: Number of uniform probe configurations.
        worst: The probe (n,) that attained it.
    """

    value: float
    probes: int
    worst: np.ndarray


class _Index:
    """Lifted cKDTree over the balls of one label (see the module docstring)."""

    def __init__(self, ids: np.ndarray, X: np.ndarray, r: np.ndarray, p: int,
                 boxsize: np.ndarray | None) -> None:
        self.ids = ids
        self.R = float(r.max()) if r.size else 0.0
        lift = self.R - r if p == 1 else np.sqrt(np.maximum(self.R * self.R - r * r, 0.0))
        pts = np.hstack([X, lift[:, None]])
        if boxsize is None:  # no continuous joint: a plain tree is cheaper to query
            self.tree = cKDTree(pts) if ids.size else None
        else:
            box = np.append(boxsize, 3.0 * self.R + 1.0)
            pts = np.minimum(pts, np.nextafter(box, 0.0))
            self.tree = cKDTree(pts, boxsize=box) if ids.size else None
        # Inflated query radius so rounding in the tree never hides a ball that contains q.
        self.Rq = self.R * (1.0 + 1e-9) + 1e-12


class SampleCovering(CertifiedMap):
    """Certified balls around exactly evaluated samples.

    Build with :meth:`start` + :meth:`build_step` (resumable), or use :meth:`lazy` and
    :meth:`query_or_add`. Attributes ``robot``, ``lower``, ``upper``, ``bound_kind``,
    ``weights (n,)`` [m/rad] (the metric's w; for the global bound the metric is L |dq|_2 and
    ``weights`` is L per joint), ``metric`` (``"l1"`` or ``"l2"``), ``refining`` (bool, settable:
    True makes :meth:`labels` / :meth:`label` / segment walks add samples where nothing is
    certified), ``segment_query_limit`` (new samples one lazy segment walk may add),
    ``segment_r_min`` [m] (a lazy walk stops at a new ball smaller than this),
    ``lazy_witnesses`` (default False: samples added one at a time get OCCUPIED balls only from
    trusted depths; a single-configuration witness evaluation was measured at ~2 ms on the Panda,
    20x a distance query, while batched builds pay ~0.12 ms per colliding sample and use them).
    """

    kind = "covering"

    # ------------------------------------------------------------------ construction
    def __init__(self, certifier: Certifier, *, samples: int = 0, sequence: str = "halton",
                 seed: int = 0, skip_covered: bool = True, round_size: int = 256,
                 budget: int | None = None, lazy: bool = False) -> None:
        self._setup(certifier, sequence, int(seed), bool(skip_covered), int(round_size), budget, lazy)
        samples = int(samples)
        if samples < 0:
            raise ConfigError("<argument>", "samples", "must be >= 0")
        self._samples = self._generate(samples)
        self._next_sample = 0
        self._round_todo = np.zeros(0, dtype=np.int64)
        self._reserve(max(1024, samples))
        self._rebuild()

    @classmethod
    def start(cls, certifier: Certifier, *, samples: int = 4096, sequence: str = "halton",
              seed: int = 0, skip_covered: bool = True, round_size: int = 256,
              budget: int | None = None) -> SampleCovering:
        """A covering ready to be built with :meth:`build_step` (no query spent yet).

        Args:
            certifier: Distance + bound.
            samples: Number of candidate samples over the planning box.
            sequence: ``"halton"`` / ``"sobol"`` (scrambled with ``seed``) or ``"uniform"``.
            seed: Seed of the sampler.
            skip_covered: Skip a candidate already inside a certified ball (decided per round of
                ``round_size`` candidates against the balls certified before that round, so the
                result does not depend on how the build is cut into steps).
            round_size: Candidates per round.
            budget: Largest number of distance queries (None: one per non-skipped candidate).
        """
        return cls(certifier, samples=samples, sequence=sequence, seed=seed,
                   skip_covered=skip_covered, round_size=round_size, budget=budget, lazy=False)

    @classmethod
    def lazy(cls, certifier: Certifier, **options) -> SampleCovering:
        """An empty covering that grows by :meth:`query_or_add` (and by lookups).

        Ball radii come from the distances: options such as ``r_min`` do not apply and are
        ignored.
        """
        return cls(certifier, samples=0, lazy=True)

    @classmethod
    def build_params(cls, robot, *, resolution=None, r_min=None, samples=None, budget=None,
                     seed: int = 0) -> dict:
        """``samples``, ``sequence`` (Halton), ``seed`` and ``budget`` (None: the defaults of
        :meth:`start`)."""
        return {"samples": samples, "sequence": "halton", "seed": int(seed), "budget": budget}

    @classmethod
    def from_params(cls, certifier: Certifier, params) -> SampleCovering:
        return cls.start(certifier, **{k: v for k, v in params.items() if v is not None})

    def describe_resolution(self) -> str:
        return f"{self._N} samples"

    def _setup(self, certifier, sequence, seed, skip_covered, round_size, budget, lazy) -> None:
        robot = certifier.robot
        bound = certifier.bound
        self.certifier = certifier
        self.robot = robot
        self.n = n = robot.n
        self.lower = np.array(robot.lower, dtype=np.float64)
        self.upper = np.array(robot.upper, dtype=np.float64)
        self.bound_kind = bound.kind
        if sequence not in SEQUENCES:
            raise ConfigError("<argument>", "sequence",
                              f"unknown sequence {sequence!r}; valid: {', '.join(SEQUENCES)}")
        if budget is not None:
            budget = int(budget)
            if budget < 0:
                raise ConfigError("<argument>", "budget", "must be >= 0 queries")
        self.budget = budget
        if round_size < 1:
            raise ConfigError("<argument>", "round_size", "must be >= 1")
        self.sequence, self.seed = sequence, seed
        self.skip_covered, self.round_size = skip_covered, round_size
        self.refining = bool(lazy)
        self.segment_query_limit = 256
        self.lazy_witnesses = False
        self.segment_r_min = 1e-4
        self._recent: list[tuple[list[float], float, int, list[float]]] = []
        self._local = certifier.local if bound.kind != "global" else None
        self._wraps = np.array(robot.wraps, dtype=bool)
        self._any_wrap = bool(self._wraps.any())
        self._tol = np.asarray(certifier.pair_tol, dtype=np.float64)  # per pair (cells.Certifier)
        self._depth_exact = np.asarray(certifier.depth_exact, dtype=bool)
        self._contact_exact = np.asarray(certifier.contact_exact, dtype=bool)
        ext = np.where(self._wraps, math.pi, self.upper - self.lower)
        if bound.kind == "global":
            self.metric, self._p = "l2", 2
            self.weights = np.full(n, float(bound.L))
            self._rho = np.ones(bound.coeff.shape[0])
            self._cap = 2.0 * float(bound.L) * float(np.linalg.norm(ext)) + 1e-12
        else:
            self.metric, self._p = "l1", 1
            w = np.array(bound.joint_weights(), dtype=np.float64)
            self.weights = w
            coeff = np.asarray(bound.coeff, dtype=np.float64)
            safe = np.where(w > 0, w, 1.0)
            self._rho = (coeff / safe[None, :]).max(axis=1) if coeff.size else np.zeros(0)
            self._cap = 2.0 * float(w @ ext) + 1e-12
        self._w_l = self.weights.tolist()
        self._wrap_l = self._wraps.tolist()
        self._pos = np.flatnonzero(self._rho > 0.0)
        self._zero = np.flatnonzero(self._rho <= 0.0)
        self._inv_rho = 1.0 / self._rho[self._pos]
        self._de_idx = np.flatnonzero(self._depth_exact)
        witness = certifier.witness
        self._wit_pairs = None
        if witness is not None:
            wp = np.asarray(witness.supported, dtype=bool) & ~self._depth_exact
            wp &= np.asarray(witness.cap) > certifier.witness_tol
            if wp.any():
                self._wit_pairs = wp
        self._wit_tol = np.asarray(certifier.witness_tol, dtype=np.float64)
        s = self.weights
        self._scale = s
        span = (self.upper - self.lower) * s
        self._boxsize = np.where(self._wraps, TWO_PI * s, 3.0 * span + 3.0 * self._cap + 1.0)
        self._boxsize = np.where(self._boxsize > 0, self._boxsize, 1.0)
        self._origin = np.where(self._wraps, -math.pi, self.lower)
        self._box_volume = float(np.prod(self.upper - self.lower))

    def _generate(self, count: int) -> np.ndarray:
        n = self.n
        if count == 0:
            return np.zeros((0, n))
        if self.sequence == "uniform":
            U = np.random.default_rng(self.seed).random((count, n))
        else:
            from scipy.stats import qmc

            eng = (qmc.Halton(d=n, scramble=True, seed=self.seed) if self.sequence == "halton"
                   else qmc.Sobol(d=n, scramble=True, seed=self.seed))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # Sobol's "not a power of 2" balance warning
                U = eng.random(count)
        Q = self.lower + U * (self.upper - self.lower)
        return np.minimum(Q, self.upper)

    def _reserve(self, cap: int) -> None:
        self._capn = cap
        self._N = 0
        self._C = np.empty((cap, self.n))
        self._r = np.empty(cap)
        self._rx = np.empty(cap)  # index radius (module docstring, Local FREE balls)
        self._W = np.empty((cap, self.n))  # per-ball weights
        self._lab = np.zeros(cap, dtype=np.uint8)
        self._margin = np.empty(cap)

    def _grow(self, extra: int) -> None:
        need = self._N + extra
        if need <= self._capn:
            return
        cap = max(need, 2 * self._capn)
        for name in ("_C", "_r", "_rx", "_W", "_lab", "_margin"):
            old = getattr(self, name)
            new = np.zeros((cap,) + old.shape[1:], dtype=old.dtype)
            new[:self._N] = old[:self._N]
            setattr(self, name, new)
        self._capn = cap

    # ------------------------------------------------------------------ metric and index
    def _scaled(self, X: np.ndarray) -> np.ndarray:
        return (X - self._origin) * self._scale

    def _dist(self, C: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Exact metric distance [m] from x (n,) or (m, n) to centres C (k, n) (broadcast)."""
        dq = C - x
        if self._any_wrap:
            w = self._wraps
            dq[..., w] = (dq[..., w] + math.pi) % TWO_PI - math.pi
        dq = np.abs(dq)
        if self._p == 1:  # summed per row (a one-row BLAS product rounds otherwise)
            return (dq * self.weights).sum(axis=-1)
        return self.weights[0] * np.sqrt(np.einsum("...j,...j->...", dq, dq))

    def _dist_balls(self, ids: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Distance [m] from x (n,) or (m, n) to the balls ``ids`` in each ball's own metric
        (L1 with its weights; L2 balls have the global metric)."""
        if self._p == 2:
            return self._dist(self._C[ids], x)
        dq = self._C[ids] - x
        if self._any_wrap:
            w = self._wraps
            dq[..., w] = (dq[..., w] + math.pi) % TWO_PI - math.pi
        return np.einsum("...j,...j->...", np.abs(dq), self._W[ids])

    def _rebuild(self) -> None:
        N = self._N
        lab, r = self._lab[:N], self._rx[:N]
        ids = np.flatnonzero((lab != _UNKNOWN) & (r > 0))
        self._index = _Index(ids, self._scaled(self._C[ids]), r[ids], self._p,
                             self._boxsize if self._any_wrap else None)
        self._n_indexed = N

    def _maybe_rebuild(self) -> None:
        tail = self._N - self._n_indexed
        if tail > max(REBUILD_MIN, REBUILD_FRACTION * self._n_indexed):
            self._rebuild()

    def _lift_query(self, x: np.ndarray) -> np.ndarray:
        xs = (x - self._origin) * self._scale
        return np.concatenate([xs, np.zeros(xs.shape[:-1] + (1,))], axis=-1)

    def _containing(self, x: np.ndarray, L: int | None = None, extra: float = 0.0) -> np.ndarray:
        """Ids of the balls (of label L, or any label) whose open ball contains x (n,), exact.

        With ``extra`` > 0: the balls with dist(x, c) < r + extra (candidates near x).
        """
        out = []
        idx = self._index
        if idx.tree is not None:
            rq = idx.Rq + extra * (1.0 + 1e-9)
            cand = idx.tree.query_ball_point(self._lift_query(x), rq, p=self._p)
            if cand:
                ids = idx.ids[np.asarray(cand, dtype=np.int64)]
                if L is not None:
                    ids = ids[self._lab[ids] == L]
                d = self._dist_balls(ids, x)
                out.append(ids[d < self._r[ids] + extra])
        s = self._n_indexed
        if self._N > s:
            tail = np.arange(s, self._N)
            keep = self._lab[s:self._N] != _UNKNOWN if L is None else self._lab[s:self._N] == L
            tail = tail[keep]
            if tail.size:
                d = self._dist_balls(tail, x)
                out.append(tail[d < self._r[tail] + extra])
        if not out:
            return np.zeros(0, dtype=np.int64)
        return np.concatenate(out)

    def _find_one(self, x: np.ndarray) -> int:
        """Id of a certified ball containing x, or -1.

        Free and occupied open balls are disjoint (both are sound), so the ball of largest slack
        in the lifted index, when it holds x, decides the label alone.
        """
        idx = self._index
        if idx.tree is not None:
            dk, row = idx.tree.query(self._lift_query(x), k=1, p=self._p, distance_upper_bound=idx.Rq)
            if row < idx.ids.size:
                i = int(idx.ids[row])
                if float(self._dist_balls(np.array([i]), x)[0]) < self._r[i]:
                    return i
                hits = self._containing(x)  # rounding at a boundary: ask for all candidates
                return int(hits[0]) if hits.size else -1
        s = self._n_indexed
        if self._N > s:
            d = self._dist_balls(np.arange(s, self._N), x)
            hit = np.flatnonzero(d < self._r[s:self._N])  # UNKNOWN samples have radius 0
            if hit.size:
                return s + int(hit[0])
        return -1

    def _find_batch(self, X: np.ndarray) -> np.ndarray:
        """(m,) int64: id of a certified ball holding each row, or -1 (exact)."""
        m = X.shape[0]
        found = np.full(m, -1, dtype=np.int64)
        idx = self._index
        if idx.tree is not None and m:
            dk, rows = idx.tree.query(self._lift_query(X), k=1, p=self._p, distance_upper_bound=idx.Rq)
            near = np.flatnonzero(rows < idx.ids.size)
            if near.size:
                ids = idx.ids[rows[near]]
                d = self._dist_balls(ids, X[near])
                ok = d < self._r[ids]
                found[near[ok]] = ids[ok]
                for k in near[~ok].tolist():
                    hits = self._containing(X[k])
                    if hits.size:
                        found[k] = hits[0]
        s = self._n_indexed
        tail = np.arange(s, self._N)
        tail = tail[self._r[s:self._N] > 0] if tail.size else tail
        if tail.size:
            r = self._r[tail]
            rest = np.flatnonzero(found < 0)
            chunk = max(1, int(4_000_000 // (tail.size * self.n)))
            for a in range(0, rest.size, chunk):
                rr = rest[a:a + chunk]
                d = self._dist_balls(tail[None, :], X[rr][:, None, :])
                inside = d < r[None, :]
                hit = inside.any(axis=1)
                found[rr[hit]] = tail[np.argmax(inside[hit], axis=1)]
        return found

    # ------------------------------------------------------------------ certificates
    def _balls(self, X: np.ndarray, D: np.ndarray, witnesses: bool = True
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(radius, label, margin) of the regions certified at samples X (m, n) with pair
        distances D (m, P) (X is only read for witness depths).

        Proof: module docstring (FREE ball, OCCUPIED ball).
        """
        m, P = D.shape
        tol, cap = self._tol, self._cap
        if P == 0:
            return np.full(m, cap), np.full(m, _FREE, dtype=np.uint8), np.full(m, np.inf)
        Dm = D - tol
        margin = Dm.min(axis=1)
        free = margin > 0.0
        radius = np.zeros(m)
        label = np.zeros(m, dtype=np.uint8)
        pos, zero = self._pos, self._zero
        if free.any():
            Df = Dm[free] if m > 1 else Dm
            r_free = (Df[:, pos] * self._inv_rho).min(axis=1) if pos.size else np.full(Df.shape[0], np.inf)
            radius[free] = np.minimum(r_free, cap)
            label[free] = _FREE
        if free.all():
            return radius, label, margin
        rows = np.flatnonzero(~free)
        # Certified depth per pair (m', P), minus its tolerance: trusted depths -D - tol, and
        # witness depths w - witness_tol for pairs in collision whose depth is not trusted.
        depth = np.full((rows.size, P), -np.inf)
        if self._de_idx.size:
            depth[:, self._de_idx] = -D[rows][:, self._de_idx] - tol[self._de_idx]
        if witnesses and self._wit_pairs is not None:
            cand = self._wit_pairs[None, :] & (D[rows] <= tol)
            wrows = np.flatnonzero(cand.any(axis=1))
            witness = self.certifier.witness
            assert witness is not None  # _wit_pairs is set only with a witness
            if wrows.size:
                W = witness.depths_batch(X[rows[wrows]], cand[wrows])
                wd = np.where(cand[wrows], W - self._wit_tol, -np.inf)
                depth[wrows] = np.maximum(depth[wrows], wd)
        # Pair p certifies dist < depth_p / rho_p; a pair no joint moves (rho_p = 0) in
        # collision certifies the whole box.
        r_occ = (depth[:, pos] * self._inv_rho).max(axis=1) if pos.size else np.full(rows.size, -np.inf)
        if zero.size:
            r_occ = np.where((depth[:, zero] > 0.0).any(axis=1), np.inf, r_occ)
        occ = r_occ > 0.0
        orow = rows[occ]
        radius[orow] = np.minimum(r_occ[occ], cap)
        label[orow] = _OCCUPIED
        out_margin = margin.copy()
        out_margin[orow] = depth[occ].max(axis=1)
        return radius, label, out_margin

    def _local_free(self, X: np.ndarray, D: np.ndarray, r: np.ndarray, lab: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(radius, weights (m, n), index radius) of samples X with pair distances D, given the
        global balls (r, lab) of :meth:`_balls`: the local FREE balls of the module docstring
        where they hold more volume (one forward kinematics per FREE sample)."""
        m = X.shape[0]
        W = np.broadcast_to(self.weights, (m, self.n)).copy()
        rows = np.flatnonzero(lab == _FREE)
        if self._local is None or self._p != 1 or rows.size == 0 or D.shape[1] == 0:
            return r, W, r.copy()
        Dm = D[rows] - self._tol  # (k, P), every entry > 0
        A = self._local.axis_distances(X[rows])
        base = Dm.min(axis=1)
        best = np.zeros(rows.size)
        bestU = np.broadcast_to(self.weights, (rows.size, self.n)).copy()
        lo, hi = np.ones(rows.size), np.full(rows.size, 16.0)
        for _ in range(2):  # a geometric grid of factors, then a finer one below the first failure
            F = lo[:, None] * (hi / lo)[:, None] ** (np.arange(1, _LOCAL_STEPS + 1) / _LOCAL_STEPS)
            rho = base[:, None] * F
            ok, u = self._local.ball_free(Dm, A, rho)
            # The largest valid candidate (each one is valid on its own).
            last = np.where(ok.any(axis=1), _LOCAL_STEPS - 1 - np.argmax(ok[:, ::-1], axis=1), -1)
            got = last >= 0
            k = np.flatnonzero(got)
            better = k[rho[k, last[k]] > best[k]]
            best[better] = rho[better, last[better]]
            bestU[better] = u[better, last[better]]
            # Refine between the last valid factor and the next one.
            nxt = np.minimum(last + 1, _LOCAL_STEPS - 1)
            new_lo = np.where(got, F[np.arange(rows.size), np.maximum(last, 0)], lo)
            new_hi = np.where(got & (last < _LOCAL_STEPS - 1), F[np.arange(rows.size), nxt],
                              np.where(got, hi, F[:, 0]))
            lo, hi = new_lo, np.maximum(new_hi, new_lo * (1 + 1e-12))
        n = self.n
        with np.errstate(divide="ignore", invalid="ignore"):
            safe = np.where(bestU > 0, bestU, 1.0)
            logv_local = n * np.log(np.maximum(best, 1e-300)) - np.log(safe).sum(axis=1)
            logv_glob = n * np.log(r[rows]) - np.log(np.where(self.weights > 0, self.weights,
                                                               1.0)).sum()
        use = (best > 0) & (logv_local > logv_glob)
        sel = rows[use]
        r = r.copy()
        r[sel] = np.minimum(best[use], self._cap)
        W[sel] = bestU[use]
        return r, W, self._index_radius(r, W)

    def _add(self, X: np.ndarray, D: np.ndarray, witnesses: bool = True) -> np.ndarray:
        """Append samples X (m, n) with pair distances D; returns their ids."""
        return self._append(X, *self._certify(X, D, witnesses))

    def _certify(self, X: np.ndarray, D: np.ndarray, witnesses: bool = True
                 ) -> tuple[np.ndarray, ...]:
        """(radius, label, margin, local weights, index radius) of the balls certified at
        samples X (m, n) with pair distances D; nothing stored."""
        r, lab, margin = self._balls(X, D, witnesses)
        r, W, rx = self._local_free(X, D, r, lab)
        return r, lab, margin, W, rx

    def _append(self, X: np.ndarray, r: np.ndarray, lab: np.ndarray, margin: np.ndarray,
                W: np.ndarray, rx: np.ndarray) -> np.ndarray:
        """Append the balls certified at samples X (what :meth:`_certify` returns); returns
        their ids."""
        k = X.shape[0]
        self._grow(k)
        s = self._N
        self._C[s:s + k] = X
        self._W[s:s + k] = W
        self._rx[s:s + k] = rx
        self._r[s:s + k] = r
        self._lab[s:s + k] = lab
        self._margin[s:s + k] = margin
        self._N += k
        self._maybe_rebuild()
        return np.arange(s, s + k)

    def _point_label(self, D: np.ndarray) -> int:
        """Exact verdict at the sample itself: FREE if every pair p is beyond tol_p, OCCUPIED if
        some pair whose negative values prove a contact (``contact_exact``: not a robot mesh
        measured as its hull) is below -tol_p, else UNKNOWN."""
        if D.size == 0:
            return _FREE
        if bool(np.all(D > self._tol)):
            return _FREE
        if bool(np.any(self._contact_exact & (D < -self._tol))):
            return _OCCUPIED
        return _UNKNOWN

    # ------------------------------------------------------------------ building
    def build_step(self, max_queries: int) -> bool:
        """Evaluate at most ``max_queries`` samples; True when every candidate is done."""
        if max_queries < 1:
            raise ConfigError("<argument>", "max_queries", "must be at least 1")
        left = int(max_queries)
        while left > 0:
            todo = self.round_candidates()
            if todo.size == 0:
                break
            batch = todo[:left]
            self.add_candidates(batch, *self.evaluate(self.candidate_points(batch)))
            left -= batch.size
        if self.budget is not None and self._N >= self.budget:
            return True
        return self._next_sample >= self._samples.shape[0] and self._round_todo.size == 0

    def round_candidates(self) -> np.ndarray:
        """Ids of the candidates the current round still has to evaluate, as many as the budget
        pays for, in order. When the round is done the next one starts: its ``round_size``
        candidates less those inside a ball certified before it (``skip_covered``). Empty when
        the build is complete."""
        if self.budget is not None and self._N >= self.budget:
            return np.zeros(0, dtype=np.int64)
        total = self._samples.shape[0]
        while self._round_todo.size == 0 and self._next_sample < total:
            a = self._next_sample
            b = min(total, a + self.round_size)
            ids = np.arange(a, b)
            if self.skip_covered and self._N:
                ids = ids[self._find_batch(self._samples[a:b]) < 0]
            self._round_todo = ids
            self._next_sample = b
        if self.budget is not None:
            return self._round_todo[:self.budget - self._N].copy()
        return self._round_todo.copy()

    def candidate_points(self, ids: np.ndarray) -> np.ndarray:
        """The configurations (m, n) of candidates ``ids``."""
        return self._samples[np.asarray(ids, dtype=np.int64)]

    def last_centre(self) -> np.ndarray | None:
        """The sample evaluated last (the newest ball's centre), or None before the first."""
        return self._C[self._N - 1].copy() if self._N else None

    def evaluate(self, X: np.ndarray) -> tuple[np.ndarray, ...]:
        """(radius, label, margin, local weights, index radius) of the balls certified at
        samples X (m, n): one distance query each, nothing stored (:meth:`add_candidates` stores
        them; a parallel build's workers evaluate rounds of candidates this way)."""
        X = np.asarray(X, dtype=np.float64).reshape(-1, self.n)
        return self._certify(X, self.certifier.distance.pair_distances_batch(X))

    def add_candidates(self, ids: np.ndarray, *balls: np.ndarray) -> None:
        """Store the balls :meth:`evaluate` certified at the first ``len(ids)`` candidates of
        :meth:`round_candidates`."""
        ids = np.asarray(ids, dtype=np.int64)
        if not np.array_equal(ids, self._round_todo[:ids.size]):
            raise ValueError("candidates must be added in the order of round_candidates()")
        self._round_todo = self._round_todo[ids.size:]
        self._append(self._samples[ids], *balls)

    def build_progress(self) -> tuple[int, int]:
        """(candidates processed, candidates in total), skipped candidates counting as processed;
        with a budget: (queries spent, budget)."""
        total = int(self._samples.shape[0])
        done = self._next_sample - int(self._round_todo.size)
        if self.budget is None:
            return done, total
        if done >= total:  # candidates ran out before the budget
            return self._N, self._N
        return self._N, self.budget

    def build(self, step: int = 4096) -> SampleCovering:
        """Run :meth:`build_step` until complete (convenience); returns self."""
        while not self.build_step(step):
            pass
        return self

    # ------------------------------------------------------------------ lookup
    def _prep_point(self, q) -> np.ndarray | None:
        x = np.array(q, dtype=np.float64).reshape(-1)
        if x.shape[0] != self.n:
            raise ConfigError("<argument>", "q", f"expected {self.n} joint values, got {x.shape[0]}")
        if not self.robot.wrappable(x):
            return None  # NaN / inf, or a continuous value too large to wrap exactly: UNKNOWN
        if self._any_wrap:
            w = self._wraps
            x[w] = (x[w] + math.pi) % TWO_PI - math.pi
        if (x < self.lower).any() or (x > self.upper).any():
            return None
        return x

    def _near_recent(self, x: np.ndarray) -> int:
        """Label from one of the last balls that answered (plain Python: cheaper than the index
        for the consecutive, nearby states a planner asks about), or -1."""
        if not self._recent:
            return -1
        xl = x.tolist()
        n, wraps, l1 = self.n, self._wrap_l, self._p == 1
        for c, r, lab, w in self._recent:
            acc = 0.0
            for j in range(n):
                dj = abs(xl[j] - c[j])
                if wraps[j] and dj > math.pi:
                    dj = TWO_PI - dj
                acc += w[j] * dj if l1 else dj * dj
            if (acc if l1 else w[0] * math.sqrt(acc)) < r:
                return lab
        return -1

    def _remember(self, i: int) -> None:
        if self._r[i] <= 0.0:
            return
        entry = (self._C[i].tolist(), float(self._r[i]), int(self._lab[i]), self._W[i].tolist())
        if entry in self._recent:
            return
        self._recent.insert(0, entry)
        del self._recent[_RECENT:]

    def _lookup(self, x: np.ndarray) -> int:
        lab = self._near_recent(x)
        if lab >= 0:
            return lab
        i = self._find_one(x)
        if i < 0:
            return _UNKNOWN
        self._remember(i)
        return int(self._lab[i])

    def label(self, q: np.ndarray) -> Label:
        """Label of one configuration (adds a sample there when ``refining`` and uncovered)."""
        if self.refining:
            return self.query_or_add(q)
        x = self._prep_point(q)
        return Label.UNKNOWN if x is None else Label(self._lookup(x))

    def query_or_add(self, q: np.ndarray) -> Label:
        """Label of q; when no certified ball holds it, one exact query at q (which certifies a
        new ball around q) decides. Configurations outside the box are UNKNOWN (no query).

        Returns the certified label of q: FREE/OCCUPIED from a ball, or the exact verdict at q
        itself (FREE when every pair distance exceeds its tol_p, OCCUPIED when one that proves a
        contact is below -tol_p).
        """
        x = self._prep_point(q)
        if x is None:
            return Label.UNKNOWN
        lab = self._lookup(x)
        if lab != _UNKNOWN or not self.may_refine():
            return Label(lab)
        D = self.certifier.distance.pair_distances_batch(x[None, :])
        self._remember(int(self._add(x[None, :], D, self.lazy_witnesses)[0]))
        return Label(self._point_label(D[0]))

    def labels(self, Q: np.ndarray) -> np.ndarray:
        """Labels (m,) uint8 (vectorised lookup; with ``refining``, row by row query_or_add)."""
        Q = np.asarray(Q, dtype=np.float64).reshape(-1, self.n)
        if self.refining:
            return np.array([int(self.query_or_add(q)) for q in Q], dtype=np.uint8)
        out = np.zeros(Q.shape[0], dtype=np.uint8)
        with np.errstate(invalid="ignore"):
            X = self.robot.wrap(Q) if self._any_wrap else Q
        inside = np.flatnonzero(self.robot.wrappable(Q)
                                & np.all((X >= self.lower) & (X <= self.upper), axis=1))
        ids = self._find_batch(X[inside])
        hit = ids >= 0
        out[inside[hit]] = self._lab[ids[hit]]
        return out

    def clearances(self, Q: np.ndarray) -> np.ndarray:
        """Certified clearance [m]: max over free balls holding q of max(margin_i - dist, 0).

        margin_i = min_p (D_p - tol_p) at the centre and dist_i(q, c_i) >= coeff[p] @ |dq| for
        every pair (dist_i in the ball's own metric, whose coefficient ratios are at most 1), so
        margin_i - dist_i is a lower bound on every pair distance at q; inside the ball q
        is proven free, so 0 is one too. -inf where no free ball holds q.
        """
        Q = np.asarray(Q, dtype=np.float64).reshape(-1, self.n)
        out = np.full(Q.shape[0], -np.inf)
        for k, q in enumerate(Q):
            x = self._prep_point(q)
            if x is None:
                continue
            ids = self._containing(x, _FREE)
            if ids.size:
                d = self._dist_balls(ids, x)
                out[k] = float(np.max(np.maximum(self._margin[ids] - d, 0.0)))
        return out

    # ------------------------------------------------------------------ segments
    def _image(self, c: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The centre's copy (shifted by 2 pi on continuous joints) nearest to x."""
        if not self._any_wrap:
            return c
        c = c.copy()
        w = self._wraps
        c[w] += TWO_PI * np.round((x[w] - c[w]) / TWO_PI)
        return c

    def _f(self, e: np.ndarray, d: np.ndarray, t: np.ndarray | Sequence[float],
           w: np.ndarray | None = None
           ) -> np.ndarray:
        """Metric norm of e + t d (no wrapping) at parameters t (k,) (L1: weights w, default
        the covering's)."""
        v = np.abs(e[None, :] + np.asarray(t)[:, None] * d[None, :])
        if self._p == 1:
            return v @ (self.weights if w is None else w)
        return self.weights[0] * np.sqrt(np.sum(v * v, axis=1))

    def _exit(self, e: np.ndarray, d: np.ndarray, r: float, t: float,
              w: np.ndarray | None = None) -> float:
        """Largest t' >= t with |e + s d| < r for s in [t, t') (convex in s), assuming it holds
        at t. L1 (weights w, default the covering's): piecewise linear, walk the kinks; L2: the
        larger root of a quadratic."""
        if self._p == 2:
            L = self.weights[0]
            a = L * L * float(d @ d)
            if a == 0.0:
                return math.inf
            b = 2.0 * L * L * float(e @ d)
            c = L * L * float(e @ e) - r * r
            disc = max(b * b - 4.0 * a * c, 0.0)
            return (-b + math.sqrt(disc)) / (2.0 * a)
        w = self.weights if w is None else w
        act = (d != 0.0) & (w > 0.0)
        if not act.any():
            return math.inf
        kinks = -e[act] / d[act]
        kinks = np.sort(kinks[kinks > t])
        s = t
        fs = float(self._f(e, d, [s], w)[0])
        for bp in list(kinks.tolist()) + [math.inf]:
            mid = s + 1.0 if bp == math.inf else 0.5 * (s + bp)
            sign = np.sign(e + mid * d)
            slope = float(np.sum(w * d * sign))
            if slope > 0.0:
                root = s + (r - fs) / slope
                if root <= bp:
                    return root
            if bp == math.inf:
                return math.inf
            fs = float(self._f(e, d, [bp], w)[0])
            s = bp
        return math.inf

    def _min_on(self, e: np.ndarray, d: np.ndarray, t0: float, t1: float) -> float:
        """min over t in [t0, t1] of the metric norm of e + t d (convex: endpoints and kinks)."""
        if self._p == 2:
            dd = float(d @ d)
            ts = [t0, t1]
            if dd > 0.0:
                ts.append(min(max(-float(e @ d) / dd, t0), t1))
            return float(self._f(e, d, ts).min())
        act = d != 0.0
        kinks = -e[act] / d[act]
        kinks = kinks[(kinks > t0) & (kinks < t1)]
        return float(self._f(e, d, np.concatenate([[t0, t1], kinks])).min())

    def segment_in_inner(self, qa: Sequence[float] | np.ndarray,
                         qb: Sequence[float] | np.ndarray) -> bool:
        """True when the segment qa -> qb (short way round) lies in the union of FREE balls.

        Walk: at parameter t take every free ball holding the point, the furthest exact exit
        parameter among them (:meth:`_exit`, on the ball's copy nearest the point), and continue
        from there; the union of open balls is open, so a covered segment always has a ball
        holding the exit point. With ``refining``, an uncovered point gets an exact query (a new
        ball centred on it), at most ``segment_query_limit`` per call; the walk gives up (False)
        when such a ball is not FREE or its radius is below ``segment_r_min`` [m] (the segment
        comes that close to an obstacle: the radii would shrink without end).
        """
        added = 0
        if not (self.robot.wrappable(qa) and self.robot.wrappable(qb)):
            return False  # a non-finite or unwrappable end: nothing to vouch for
        for a, d, t0, t1 in segment_pieces(self.robot, qa, qb):
            lo_t, hi_t = clip_to_box(a, d, t0, t1, self.lower, self.upper, self._wraps)
            if lo_t > t0 + CLIP_SLACK or hi_t < t1 - CLIP_SLACK:
                return False
            t = t0
            while True:
                x = np.minimum(np.maximum(a + t * d, self.lower), self.upper)
                best = -math.inf
                for i in self._containing(x, _FREE).tolist():
                    c = self._image(self._C[i], x)
                    best = max(best, self._exit(a - c, d, float(self._r[i]), t, self._W[i]))
                    if best >= t1:
                        break
                if (best <= t and self.refining and added < self.segment_query_limit
                        and self.may_refine()):
                    # Nothing certified reaches past x (or x sits on a ball's boundary): one exact
                    # query at x certifies a ball centred on it.
                    xq = self.robot.wrap(x) if self._any_wrap else x
                    D = self.certifier.distance.pair_distances_batch(xq[None, :])
                    added += 1
                    i = int(self._add(xq[None, :], D, self.lazy_witnesses)[0])
                    if self._lab[i] != _FREE or self._r[i] < self.segment_r_min:
                        return False  # in collision, or too close to an obstacle to be worth it
                    best = self._exit(a - self._image(self._C[i], x), d, float(self._r[i]), t,
                                      self._W[i])
                if best >= t1:
                    break
                if best <= t:
                    return False
                t = best
        return True

    def segment_in_outer(self, qa: Sequence[float] | np.ndarray,
                         qb: Sequence[float] | np.ndarray) -> bool:
        """True unless the segment enters an OCCUPIED ball (exact: the minimum over the segment
        of the metric distance to each nearby ball's centre copies is a convex piecewise-linear
        (L1) or quadratic (L2) minimisation, solved at its kinks / vertex). A non-finite or
        unwrappable end: False."""
        if not (self.robot.wrappable(qa) and self.robot.wrappable(qb)):
            return False
        for a, d, t0, t1 in segment_pieces(self.robot, qa, qb):
            lo_t, hi_t = clip_to_box(a, d, t0, t1, self.lower, self.upper, self._wraps)
            if lo_t > hi_t:
                continue
            mid = a + 0.5 * (lo_t + hi_t) * d
            half = 0.5 * (hi_t - lo_t) * float(self._f(np.zeros(self.n), d, [1.0])[0])
            # A ball meeting the piece has dist(mid, c) < r + half (triangle inequality).
            ids = self._containing(mid, _OCCUPIED, extra=half * (1.0 + 1e-9) + 1e-12)
            xa, xb = a + lo_t * d, a + hi_t * d
            xlo, xhi = np.minimum(xa, xb), np.maximum(xa, xb)
            for i in ids.tolist():
                r = float(self._r[i])
                for c in self._images_near(self._C[i], r, xlo, xhi):
                    if self._min_on(a - c, d, lo_t, hi_t) < r:
                        return False
        return True

    def _images_near(self, c: np.ndarray, r: float, xlo: np.ndarray, xhi: np.ndarray):
        """Copies of centre c (shifts of 2 pi on continuous joints) that can reach the slab
        [xlo, xhi] within metric radius r (a per-joint necessary condition)."""
        if not self._any_wrap:
            yield c
            return
        opts = []
        for j in range(self.n):
            if not self._wraps[j]:
                opts.append([0.0])
                continue
            reach = r / self.weights[j] if self.weights[j] > 0 else math.inf
            ks = []
            for k in (-1.0, 0.0, 1.0):
                cj = c[j] + TWO_PI * k
                gap = max(xlo[j] - cj, cj - xhi[j], 0.0)
                if gap < reach:
                    ks.append(k)
            opts.append(ks)
        for combo in itertools.product(*opts):
            yield c + TWO_PI * np.asarray(combo) * self._wraps

    # ------------------------------------------------------------------ summaries
    @property
    def queries(self) -> int:
        """Distance queries spent (samples evaluated)."""
        return self._N

    @property
    def ball_count(self) -> int:
        return self._N

    def _index_radius(self, r: np.ndarray, W: np.ndarray) -> np.ndarray:
        """Radius (m,) in the covering's metric of the w-ball holding each ball (module
        docstring, Local FREE balls): r max_j w_j / u_j."""
        if self._p != 1:
            return r.copy()
        with np.errstate(divide="ignore", invalid="ignore"):
            spread = np.where(W > 0, self.weights / np.where(W > 0, W, 1.0), 0.0).max(axis=1)
        return r * np.where(np.isfinite(spread) & (spread > 0), spread, 1.0)

    def ball_weights(self) -> np.ndarray:
        """(N, n) [m/rad] the metric of every ball: its own weights u for a local FREE ball,
        the covering's ``weights`` otherwise (module docstring)."""
        return self._W[:self._N].copy()

    def balls(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(centres (N, n), radius (N,) [m], label (N,) uint8, margin (N,) [m])``: every sample
        evaluated (UNKNOWN samples have radius 0)."""
        N = self._N
        return (self._C[:N].copy(), self._r[:N].copy(), self._lab[:N].copy(),
                self._margin[:N].copy())

    def volume_estimate(self, probes: int = 20000, seed: int = 12345) -> CoveringVolume:
        """Monte Carlo fractions of the box inside FREE / OCCUPIED balls, with standard errors."""
        rng = np.random.default_rng(seed)
        P = self.lower + rng.random((probes, self.n)) * (self.upper - self.lower)
        saved, self.refining = self.refining, False
        try:
            lab = self.labels(P)
        finally:
            self.refining = saved
        f = float(np.mean(lab == _FREE))
        o = float(np.mean(lab == _OCCUPIED))
        return CoveringVolume(f, o, math.sqrt(f * (1 - f) / probes), math.sqrt(o * (1 - o) / probes),
                              probes, self.queries)

    def volume_fractions(self) -> VolumeFractions:
        """Monte Carlo estimate (20000 seeded probes, see :meth:`volume_estimate`)."""
        v = self.volume_estimate()
        return VolumeFractions(v.free, v.occupied, max(0.0, 1.0 - v.free - v.occupied), self.queries)

    def dispersion(self, probes: int = 20000, seed: int = 54321) -> Dispersion:
        """Monte Carlo dispersion [m]: max over probes of the metric distance to the nearest
        sample (all samples, whatever their label)."""
        rng = np.random.default_rng(seed)
        P = self.lower + rng.random((probes, self.n)) * (self.upper - self.lower)
        if self._N == 0:
            return Dispersion(math.inf, probes, P[0])
        if self._any_wrap:
            X = np.minimum(self._scaled(self._C[:self._N]), np.nextafter(self._boxsize, 0.0))
            tree = cKDTree(X, boxsize=self._boxsize)
        else:
            tree = cKDTree(self._scaled(self._C[:self._N]))
        d, _ = tree.query(self._scaled(P), k=1, p=self._p)
        k = int(np.argmax(d))
        return Dispersion(float(d[k]), probes, P[k])

    def leaves(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Axis-aligned boxes inscribed in each FREE / OCCUPIED ball (module docstring, Cells)."""
        N = self._N
        keep = np.flatnonzero((self._lab[:N] != _UNKNOWN) & (self._r[:N] > 0))
        C, r = self._C[keep], self._r[keep]
        n = self.n
        with np.errstate(divide="ignore"):
            if self._p == 1:
                h = r[:, None] / (n * self._W[keep])
            else:
                h = np.repeat((r / (self.weights[0] * math.sqrt(n)))[:, None], n, axis=1)
        h = h * (1.0 - _INSCRIBED_SHRINK)
        lo = np.maximum(C - h, self.lower)
        hi = np.minimum(C + h, self.upper)
        return lo, hi, self._lab[keep].copy()

    # ------------------------------------------------------------------ persistence
    def to_arrays(self) -> dict[str, np.ndarray]:
        """Full state (balls, pending candidates, parameters) as plain numpy arrays."""
        N = self._N
        out = {
            "kind": np.array(self.kind),
            "lower": self.lower.copy(),
            "upper": self.upper.copy(),
            "weights": self.weights.copy(),
            "metric": np.array(self.metric),
            "sequence": np.array(self.sequence),
            "seed": np.array(self.seed),
            "skip_covered": np.array(self.skip_covered),
            "round_size": np.array(self.round_size),
            "budget": np.array(-1 if self.budget is None else self.budget),
            "refining": np.array(self.refining),
            "centres": self._C[:N].copy(),
            "radius": self._r[:N].copy(),
            "ball_weights": self._W[:N].copy(),
            "label": self._lab[:N].copy(),
            "margin": self._margin[:N].copy(),
            "candidates": self._samples.copy(),
            "next_candidate": np.array(self._next_sample),
            "round_todo": self._round_todo.astype(np.int64),
        }
        out.update(self.identity().to_arrays())
        return out

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray], certifier: Certifier) -> SampleCovering:
        """Rebuild a covering (and its pending candidates) from :meth:`to_arrays` output.

        Raises:
            MapFileError: a field is missing or inconsistent.
            MapMismatch: built for another robot, scene or bound.
        """
        check_identity(MapIdentity.from_arrays(arrays), MapIdentity.of(certifier))
        self = cls.__new__(cls)
        self._setup(certifier, str(require(arrays, "sequence")), int(require(arrays, "seed")),
                    bool(require(arrays, "skip_covered")), int(require(arrays, "round_size")),
                    None if int(require(arrays, "budget")) < 0 else int(require(arrays, "budget")),
                    bool(require(arrays, "refining")))
        if not np.array_equal(np.asarray(arrays["weights"]), self.weights):
            raise MapMismatch("bound weights", repr(self.weights.tolist()),
                              repr(np.asarray(arrays["weights"]).tolist()))
        C = np.asarray(require(arrays, "centres"), dtype=np.float64).reshape(-1, self.n)
        N = C.shape[0]
        self._reserve(max(1024, 2 * N))
        self._N = N
        self._C[:N] = C
        for key, name in (("radius", "_r"), ("label", "_lab"), ("margin", "_margin")):
            v = np.asarray(require(arrays, key))
            if v.shape != (N,):
                raise MapFileError(f"{key} has shape {v.shape}, expected ({N},)")
            getattr(self, name)[:N] = v
        # Files before the local balls (0.2) have the global weights for every ball.
        W = np.asarray(arrays.get("ball_weights", np.broadcast_to(self.weights, (N, self.n))),
                       dtype=np.float64)
        if W.shape != (N, self.n):
            raise MapFileError(f"ball_weights has shape {W.shape}, expected ({N}, {self.n})")
        self._W[:N] = W
        self._rx[:N] = self._index_radius(self._r[:N], W)
        self._samples = np.asarray(require(arrays, "candidates"), dtype=np.float64).reshape(-1, self.n)
        self._next_sample = int(require(arrays, "next_candidate"))
        self._round_todo = np.asarray(require(arrays, "round_todo"), dtype=np.int64)
        self._rebuild()
        return self


__all__ = ["CoveringVolume", "Dispersion", "SEQUENCES", "SampleCovering"]
