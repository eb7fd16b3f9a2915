"""Labels, box cells, and the certifier that turns one distance query into a cell label.

Every map kind (uniform grid, adaptive tree, sample covering) shares:

* :class:`Label` with fixed stored integers (0 = UNKNOWN, 1 = FREE, 2 = OCCUPIED; the published
  cell-file format depends on them);
* :class:`Certifier`: exact distances at cell centres + a :class:`~cspace_ompl.bounds.DisplacementBound`
  -> certified labels (proofs in :mod:`cspace_ompl.bounds`).

The map contract itself (:class:`~cspace_ompl.maps.base.CertifiedMap`) is in :mod:`.base`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from ..bounds import FREE, OCCUPIED, UNKNOWN, DisplacementBound, LocalRadii, certified_margin, classify_cells
from ..distance import ExactDistance
from ..distance.witness import WitnessDepth


class Label(enum.IntEnum):
    """Certified cell label. The integer values are part of the cell-file format: do not change."""

    UNKNOWN = UNKNOWN
    FREE = FREE
    OCCUPIED = OCCUPIED


@dataclass(frozen=True)
class VolumeFractions:
    """Fractions of the planning box's volume, and what they cost.

    Attributes:
        free: Certified FREE fraction (inner approximation volume / box volume).
        occupied: Certified OCCUPIED fraction.
        unknown: The rest.
        queries: Distance queries (configurations evaluated) spent building the map.
    """

    free: float
    occupied: float
    unknown: float
    queries: int


@dataclass(frozen=True)
class CellBatch:
    """Certified result for a batch of box cells.

    Attributes:
        labels: (m,) uint8 :class:`Label` values.
        margin: (m,) certified lower bound [m] on the workspace distance anywhere in the cell
            (negative or zero when nothing is certified free).
        centre_distance: (m,) signed distance [m] at the cell centre.
        promise: (m,) how close the cell came to a certificate, for refinement orders (not a
            certificate): the largest over the two labels of the smallest ratio a pair needs,
            FREE ``min_p (D_p - tol) / B_p`` and OCCUPIED ``max_p (-D_p - tol) / B_p`` over the
            pairs with trusted depths; a label is certified where its ratio exceeds 1, and
            halving every half-width of a cell about halves its B_p.
    """

    labels: np.ndarray
    margin: np.ndarray
    centre_distance: np.ndarray
    promise: np.ndarray | None = None


class Certifier:
    """Certified labels for box cells from exact distances at their centres.

    FREE and OCCUPIED follow :func:`~cspace_ompl.bounds.classify_cells` (OCCUPIED there only from
    trusted, closed-form penetration depths). For pairs whose depth is not trusted (coal, fcl,
    meshes) a cell that is still UNKNOWN and whose centre has the pair in collision gets a second
    chance from witness depths (:mod:`cspace_ompl.distance.witness`): OCCUPIED when some pair has
    w - tol_p > B_pair, with w the closed-form witness depth at the centre and
    tol_p = max(the pair's distance tolerance, its witness tolerance) (proof: witness module
    docstring, items 1-3; the backend distance only selects which pairs to try, so its errors
    cannot make a label wrong).

    Tolerances. Every pair p subtracts its own tol_p (``pair_tol``, the backend's
    ``pair_tolerance``, which scales with the coordinates: :mod:`cspace_ompl.distance.tolerances`);
    ``tol`` is their maximum (recorded with maps).

    Local radii (bounds.py, item 4). With a ``link`` bound, a cell that the configuration-free
    bound leaves UNKNOWN is tried again with the local bound B_p^loc = the ``link`` rule with
    Rl = LocalRadii.radii(A(c), delta) (one forward kinematics at its centre): valid on the
    cell Box(c, delta), which lies within the joint limits up to the grid's inflation (covered by
    the prismatic travel's margin, bounds.py ``_prismatic_travel``), and never above B_p (Rl <= R).
    Each bound is valid on its own, so the labels classify_cells gives with either are
    certificates; the cell keeps the tighter one's label and margin (its promise, a refinement
    order, keeps the configuration-free bound: :meth:`certify_boxes`).

    Tightness. On the 2R arm of configs/problems/seed_2r.yaml at 128 x 128 cells the local radii
    raise the certified FREE volume from 0.941 to 0.950 of the true free fraction
    (scripts/bench_grid.py). No bound can reach 0.97 there: the cells wholly inside the free
    space make up about 0.963 of it (a cell that holds one colliding configuration is never
    FREE).

    Args:
        distance: The exact distance object (robot + scene + backend).
        bound: The displacement bound (kind ``global`` / ``joint`` / ``link``).
        witnesses: Try witness depths for pairs without trusted depths (default True).
        local: Use local radii for cells and balls (``link`` bounds only; default True).

    Attributes:
        local: The :class:`~cspace_ompl.bounds.LocalRadii` (the bound's own when it carries
            them), or None.
    """

    def __init__(self, distance: ExactDistance, bound: DisplacementBound,
                 witnesses: bool = True, local: bool = True) -> None:
        self.distance = distance
        self.bound = bound
        self.robot = distance.robot
        self.depth_exact = distance.backend.depth_exact
        self.contact_exact = distance.backend.contact_exact
        self.tol = distance.tolerance
        self.pair_tol = np.asarray(distance.backend.pair_tolerance, dtype=np.float64)
        self.witness: WitnessDepth | None = None
        self._witness_pairs = np.zeros(len(distance.pairs), dtype=bool)
        if witnesses and not self.depth_exact.all():
            ev = WitnessDepth(distance.robot, distance.scene, distance.pairs)
            self._witness_pairs = ev.supported & ~self.depth_exact
            if self._witness_pairs.any():
                self.witness = ev
        wtol = self.witness.tolerance if self.witness is not None else 0.0
        self.witness_tol = np.maximum(self.pair_tol, wtol)
        self.local: LocalRadii | None = None
        if local and bound.kind == "link" and len(distance.pairs):
            self.local = bound.local or LocalRadii(self.robot, bound.R, distance.pairs)

    @property
    def queries(self) -> int:
        return self.distance.queries

    def certify_boxes(self, centres: np.ndarray, halves: np.ndarray) -> CellBatch:
        """Labels of the cells ``prod_j [c_j - h_j, c_j + h_j]``, one distance query per cell."""
        centres = np.asarray(centres, dtype=np.float64).reshape(-1, self.robot.n)
        halves = np.broadcast_to(np.asarray(halves, dtype=np.float64), centres.shape)
        D = self.distance.pair_distances_batch(centres)
        B0 = self.bound.pair_bounds(halves)
        tol = self.pair_tol
        labels = classify_cells(D, B0, tol, self.depth_exact)
        B = B0 if self.local is None else self._local_retry(centres, halves, D, B0, labels)
        if self.witness is not None:
            self._witness_occupied(centres, D, B, labels)
        margin = certified_margin(D, B, tol)
        dmin = D.min(axis=1) if D.shape[1] else np.full(D.shape[0], np.inf)
        # The promise (a refinement order, no certificate) keeps the configuration-free bound:
        # its rule "halving a box halves B_p" holds for it; the local bound shrinks faster on
        # large boxes, and ordered by it a 7-D tree spread its queries over large boxes and
        # certified nothing in 4000 queries (tests/test_tree.py).
        return CellBatch(labels, margin, dmin, self._promise(D, B0))

    def _local_retry(self, centres: np.ndarray, halves: np.ndarray, D: np.ndarray, B: np.ndarray,
                     labels: np.ndarray) -> np.ndarray:
        """The class docstring's local radii for the UNKNOWN cells: labels updated in place; the
        bounds (m, P) returned with those cells' rows replaced by their local bounds."""
        rows = np.flatnonzero(labels == UNKNOWN)
        if rows.size == 0:
            return B
        local = self.local
        assert local is not None  # called only with local radii
        A = local.axis_distances(centres[rows])
        Bl = np.minimum(local.pair_bounds(A, halves[rows]), B[rows])
        labels[rows] = classify_cells(D[rows], Bl, self.pair_tol, self.depth_exact)
        B = B.copy()
        B[rows] = Bl
        return B

    def _promise(self, D: np.ndarray, B: np.ndarray) -> np.ndarray:
        """:attr:`CellBatch.promise` (inf when no pair constrains the cell)."""
        if D.shape[1] == 0:
            return np.full(D.shape[0], np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            tol = self.pair_tol
            free = np.where(B > 0, (D - tol) / B, np.where(D > tol, np.inf, -np.inf))
            occ = np.where(self.depth_exact[None, :] & (B > 0), (-D - tol) / B, -np.inf)
        return np.maximum(free.min(axis=1), occ.max(axis=1))

    def _witness_occupied(self, centres: np.ndarray, D: np.ndarray, B: np.ndarray,
                          labels: np.ndarray) -> None:
        """Upgrade UNKNOWN cells to OCCUPIED in place where a witness depth proves it.

        Only pairs in collision at the centre (D <= tol) can have a positive witness, and only
        those with cap - tol > B can certify (witness module, item 3): the rest cost nothing.
        """
        witness = self.witness
        assert witness is not None  # called only with a witness
        tol = self.witness_tol
        cand = ((labels == UNKNOWN)[:, None] & self._witness_pairs[None, :] & (D <= self.pair_tol)
                & (witness.cap[None, :] - tol > B))
        rows = np.flatnonzero(cand.any(axis=1))
        if rows.size == 0:
            return
        W = witness.depths_batch(centres[rows], cand[rows])
        occ = np.any(cand[rows] & (W - tol[None, :] > B[rows]), axis=1)
        labels[rows[occ]] = OCCUPIED


def make_certifier(robot, scene, bound: str = "link", backend: str | None = None,
                   distance: ExactDistance | None = None, local: bool = True) -> Certifier:
    """Exact distance (``backend``, or an existing ``distance`` object for this robot and scene)
    + displacement bound of kind ``bound`` for a robot and scene; ``local``: the certifier's
    local radii for cells and covering balls (:class:`Certifier`)."""
    if distance is None:
        distance = ExactDistance(robot, scene, backend)
    return Certifier(distance, DisplacementBound.build(robot, distance.pairs, bound), local=local)
