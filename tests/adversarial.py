"""Test support: distance backends that err as badly as their declared tolerance allows, or worse.

A certificate subtracts each pair's tolerance tol_p from the distance D_p its backend reports
(``DistanceBackend.pair_tolerance``, :mod:`cspace_ompl.distance.tolerances`), because the
backend promises only d_p >= D_p - tol_p for the true distance d_p. An honest backend is far
more accurate than that promise (the planar backend to ~1e-15 m against a tolerance of ~1e-9 m),
so a certificate that forgot the subtraction would still look sound in every test. The
:class:`PerturbedBackend` closes that gap: it reports D_p + factor * tol_p, the worst answer a
backend may give when ``factor`` = 1 (every distance as far towards clearance as the promise
allows) and a broken backend when ``factor`` > 1, which a sound certificate cannot survive.
``sign`` = -1 perturbs towards penetration instead (the worst direction for OCCUPIED labels
proven from trusted depths).

:class:`SliderWall` is the geometry that makes those margins visible: a disk that translates
along x only (its y range is 1e-14 m wide) towards a wall at a chosen gap. Its displacement
bounds are exact (a move of delta along x changes the distance by exactly delta), so a cell is
certified FREE only when its centre's distance exceeds its half-width by the margin the proof
asks for, and a wall placed a fraction of a margin closer turns a missing margin into a
colliding configuration; the oracle is the closed form x_wall - radius - x, not a backend.
"""

from __future__ import annotations

import copy
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cspace_ompl.distance import DistanceBackend, ExactDistance
from cspace_ompl.robot import Robot, load_robot
from cspace_ompl.scene import Scene
from scene_helpers import planar_box


class PerturbedBackend(DistanceBackend):
    """A real backend whose every pair distance is moved by ``factor`` times its tolerance.

    Args:
        inner: The backend that computes the distances.
        factor: Multiple of each pair's tolerance added (1: the worst a backend may err; > 1:
            beyond its promise).
        sign: +1 towards clearance (FREE certificates' worst case), -1 towards penetration.
    """

    def __init__(self, inner: DistanceBackend, factor: float = 1.0, sign: int = 1) -> None:
        self.inner = inner
        self.factor = float(factor)
        self.sign = 1.0 if sign > 0 else -1.0
        self.name = inner.name
        self.base_tolerance = inner.base_tolerance
        self.trusts_depth = inner.trusts_depth
        self.robot, self.scene, self.pairs = inner.robot, inner.scene, inner.pairs
        self.queries = 0
        self.pair_tolerance = np.asarray(inner.pair_tolerance, dtype=np.float64)
        self.tolerance = inner.tolerance

    def _pair_distances(self, Q: np.ndarray) -> np.ndarray:
        shift = self.sign * self.factor * self.pair_tolerance
        return self.inner.pair_distances_batch(Q) + shift[None, :]


def perturbed(distance: ExactDistance, factor: float = 1.0, sign: int = 1) -> ExactDistance:
    """A copy of ``distance`` whose backend is ``PerturbedBackend(distance.backend, factor, sign)``
    (collision-only fast paths included: they read the perturbed distances)."""
    out = copy.copy(distance)
    out.backend = PerturbedBackend(distance.backend, factor, sign)
    return out


#: Disk radius [m] and x travel [m] of the slider.
SLIDER_RADIUS = 0.2
SLIDER_TRAVEL = 0.01
#: The y travel [m]: wide enough to be a joint, far below every margin the tests resolve.
SLIDER_Y = 1e-14


@dataclass(frozen=True)
class SliderWall:
    """A disk sliding along x in [0, 0.01] m towards a wall whose face is at ``x_wall`` [m].

    Attributes:
        robot: The disk robot (two prismatic joints, y within 1e-14 m).
        scene: The wall, the planar box [x_wall, x_wall + 1] x [-1, 1].
        x_wall: The wall's face [m].
    """

    robot: Robot
    scene: Scene
    x_wall: float

    @classmethod
    def at(cls, x_contact: float, folder: Path | None = None) -> SliderWall:
        """The slider whose disk touches the wall at x = ``x_contact`` [m]."""
        folder = Path(folder or tempfile.mkdtemp(prefix="slider_"))
        path = folder / "slider.yaml"
        path.write_text(f"type: disk\nradius: {SLIDER_RADIUS:.6e}\n"  # YAML 1.1 reads 1e-12 as text
                        f"bounds: [[0.0, {SLIDER_TRAVEL:.6e}], [0.0, {SLIDER_Y:.6e}]]\n")
        x_wall = x_contact + SLIDER_RADIUS
        scene = Scene((planar_box("wall", x_wall, x_wall + 1.0, -1.0, 1.0),), planar=True)
        return cls(load_robot(str(path)), scene, scene.obstacles[0].position[0]
                   - scene.obstacles[0].size[0] / 2)

    @property
    def contact(self) -> float:
        """The x [m] at which the disk touches the wall."""
        return self.x_wall - SLIDER_RADIUS

    def distance(self, x: np.ndarray) -> np.ndarray:
        """The oracle: the disk's exact distance [m] to the wall at x (any shape)."""
        return self.x_wall - SLIDER_RADIUS - np.asarray(x, dtype=np.float64)

    def box_collides(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """(m,) True where the box [lo, hi] (m, 2) holds a configuration touching the wall: its
        largest x reaches the contact (the distance is decreasing in x, constant in y)."""
        return self.distance(np.asarray(hi)[:, 0]) <= 0.0


def grid_contact(resolution: int, cell: int, gap: float) -> float:
    """The contact x [m] that puts the upper face of cell ``cell`` of a ``resolution``-cell slider
    grid at distance ``gap`` [m] from the wall (negative: the cell reaches into it)."""
    h = SLIDER_TRAVEL / resolution
    return (cell + 1) * h + gap


def dense_x(lo: float, hi: float, m: int = 257) -> np.ndarray:
    """``m`` x values [m] spanning [lo, hi], its ends included."""
    return np.linspace(lo, hi, m)


def face_offsets(scale: float) -> np.ndarray:
    """Offsets [m] either side of a face, in multiples of ``scale``: where the margins live."""
    k = np.array([0.0, 0.02, 0.05, 0.1, 0.15, 0.19, 0.21, 0.3, 0.45, 0.49, 0.51, 0.55, 0.7, 0.9,
                  0.99, 1.01, 1.5, 3.0])
    return np.concatenate([-k[::-1], k[1:]]) * scale


__all__ = ["SLIDER_RADIUS", "SLIDER_TRAVEL", "PerturbedBackend", "SliderWall", "dense_x", "face_offsets", "grid_contact",
           "perturbed"]
