"""What a certificate reads at a configuration: certified lower bounds on every pair's distance.

The certified segment check (:mod:`cspace_ompl.segment`) never needs exact distances: its rule
holds with any numbers L_p(q) <= d_p(q) (the true signed distances). A *lower-bound source*
evaluates such numbers for a batch of configurations:

* :class:`ExactLowerBounds`: an exact backend's pair distances minus their tolerances
  (``ExactDistance.pair_tolerance`` bounds the error of each pair's distance, so
  D_p - tol_p <= d_p);
* :class:`PrimitiveLowerBounds`: the closed forms of :mod:`.primitive` (already lower bounds on
  the true distances: nothing is subtracted), evaluated for the whole batch by the compiled
  kernels (or in numpy without numba), with the exact backend asked only for the configurations
  the closed forms leave undecided, and, in numpy, for small batches, where its per-call cost is
  lower (``scripts/bench_primitive.py``).

Both also report, per configuration, whether a collision was found there: proved by the closed
forms' upper bounds (two bodies share a point), or the exact backend's verdict (distance <= 0).
A collision report only ever makes a check answer "not certified": it is never a certificate.
:func:`lower_bound_source` picks the source for a robot and scene.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from . import ExactDistance
from .primitive import PrimitiveBounds, robot_bodies_bounded

#: Batches smaller than this go to the exact backend when the closed forms evaluate in numpy:
#: numpy's fixed cost per call (about a hundred small operations) exceeds coal's cost for a few
#: configurations (scripts/bench_primitive.py: 0.6x of coal at 4 configurations, 0.25x at 16,
#: 0.13x at 64-128). The compiled kernels serve every batch: 0.07-0.17x of coal at one
#: configuration, 0.03-0.05x from 16 on.
MIN_PRIMITIVE_BATCH = 6


@dataclass(frozen=True)
class Evaluation:
    """Lower bounds at a batch of configurations.

    Attributes:
        lower: (m, P) L_p(q) <= the true signed distance of pair p at q [m]; -inf where nothing
            is known.
        collides: (m,) True where a collision was found at q (proved, or the exact backend's
            distance <= 0).
    """

    lower: np.ndarray
    collides: np.ndarray


class ExactLowerBounds:
    """An exact backend's distances minus its tolerance.

    Args:
        distance: The exact distance object.
    """

    def __init__(self, distance: ExactDistance) -> None:
        self.distance = distance
        self.robot = distance.robot
        self.pairs = distance.pairs
        self.evaluated = 0

    #: Its cost per configuration does not fall with the batch.
    batches_well = False

    def evaluate(self, Q: np.ndarray, need: np.ndarray | float | None = None) -> Evaluation:
        """L = D - tol and collides = (min_p D_p <= 0) at configurations Q (m, n). ``need`` is
        ignored (the exact backend evaluates every pair anyway)."""
        Q = np.asarray(Q, dtype=np.float64).reshape(-1, self.robot.n)
        self.evaluated += Q.shape[0]
        return _exact(self.distance, Q)


def _exact(distance: ExactDistance, Q: np.ndarray) -> Evaluation:
    """L_p = D_p - tol_p (each pair's own tolerance, ``ExactDistance.pair_tolerance``), and a
    collision reported where a pair whose contacts are exact (``Pair.contact_exact``: not a
    robot mesh measured as its hull, whose overlap proves nothing) has D_p <= 0."""
    D = distance.pair_distances_batch(Q)
    if not D.shape[1]:
        return Evaluation(D, np.zeros(Q.shape[0], dtype=bool))
    contact = distance.backend.contact_exact
    collides = ((D <= 0.0) & contact[None, :]).any(axis=1)
    return Evaluation(D - distance.pair_tolerance[None, :], collides)


class PrimitiveLowerBounds:
    """Closed-form lower bounds for whole batches, the exact backend for the rest.

    For every batch (numpy: of at least :data:`MIN_PRIMITIVE_BATCH` configurations): the closed
    forms of
    :class:`~.primitive.PrimitiveBounds` (lower bounds on the true distances, refined where they
    fall below ``need``), their upper bounds' collision proofs, and for every configuration that
    neither proves free (every pair's bound > 0) nor proves in collision, the exact backend's
    D - tol, taken pair by pair where it is larger (both are valid lower bounds, so is their
    maximum) and its verdict. Smaller batches (numpy only) go to the exact backend alone.

    Args:
        distance: The exact distance object (robot, scene, pairs and fallback).
        primitive: Its closed forms (default: built for the same pairs); every pair must be
            supported (:func:`lower_bound_source` checks).
    """

    def __init__(self, distance: ExactDistance, primitive: PrimitiveBounds | None = None) -> None:
        self.distance = distance
        self.robot = distance.robot
        self.pairs = distance.pairs
        self.primitive = primitive or PrimitiveBounds(distance.robot, distance.scene,
                                                      distance.pairs)
        if not self.primitive.supported.all():
            raise ValueError("every pair must be supported by the closed forms")
        self.evaluated = 0
        self.exact_fallbacks = 0
        self._min_batch = 1 if self.primitive.compiled else MIN_PRIMITIVE_BATCH

    #: Its cost per configuration falls with the batch (certify_segments evaluates several
    #: bisection levels at once for it).
    batches_well = True

    def evaluate(self, Q: np.ndarray, need: np.ndarray | float | None = None) -> Evaluation:
        """Lower bounds and collision reports at configurations Q (m, n).

        Args:
            Q: Configurations (m, n).
            need: The value [m] above which a pair's cheap first-stage bound is good enough
                (scalar, (P,) or (m, P)); None: refine every pair.
        """
        Q = np.asarray(Q, dtype=np.float64).reshape(-1, self.robot.n)
        m = Q.shape[0]
        self.evaluated += m
        if m < self._min_batch or not len(self.pairs):
            return _exact(self.distance, Q)
        b = self.primitive.bounds(Q, refine_below=np.inf if need is None else need)
        lower = b.lower
        collides = np.asarray((b.upper < 0.0).any(axis=1), dtype=bool)
        undecided = np.flatnonzero(~collides & ~(lower > 0.0).all(axis=1))
        if undecided.size:
            self.exact_fallbacks += undecided.size
            e = _exact(self.distance, Q[undecided])
            lower[undecided] = np.maximum(lower[undecided], e.lower)
            collides[undecided] = e.collides
        return Evaluation(lower, collides)


#: Whether :func:`lower_bound_source` uses the closed forms where they support every pair.
USE_CLOSED_FORMS = True


_CLOSED_FORMS: weakref.WeakKeyDictionary[ExactDistance, PrimitiveBounds | None] = \
    weakref.WeakKeyDictionary()


def closed_forms(distance: ExactDistance) -> PrimitiveBounds | None:
    """The closed forms of ``distance``'s robot, scene and pairs when they support every pair
    (robots of spheres and capsules, or of bodies with a point set such as link hulls, which get
    lower bounds only, among boxes, cylinders, spheres and capsules) and
    :data:`USE_CLOSED_FORMS`, else None; built once per distance object (the certificate's
    source and the planning filter share them)."""
    if not USE_CLOSED_FORMS:
        return None
    if distance not in _CLOSED_FORMS:
        if not (distance.pairs and robot_bodies_bounded(distance.robot, distance.pairs)):
            _CLOSED_FORMS[distance] = None  # a robot body no closed form bounds: none is built
            return None
        primitive = PrimitiveBounds(distance.robot, distance.scene, distance.pairs)
        ok = len(distance.pairs) and primitive.supported.all()
        _CLOSED_FORMS[distance] = primitive if ok else None
    return _CLOSED_FORMS[distance]


def lower_bound_source(distance: ExactDistance) -> ExactLowerBounds | PrimitiveLowerBounds:
    """The lower-bound source for ``distance``'s robot and scene: the closed forms where
    :func:`closed_forms` gives them, else the exact backend."""
    primitive = closed_forms(distance)
    if primitive is not None:
        return PrimitiveLowerBounds(distance, primitive)
    return ExactLowerBounds(distance)


__all__ = ["Evaluation", "ExactLowerBounds", "MIN_PRIMITIVE_BATCH", "PrimitiveLowerBounds",
           "closed_forms", "lower_bound_source"]
