"""Small scenes built in code, shared by the test files (pytest puts tests/ on sys.path)."""

from __future__ import annotations

from cspace_ompl.scene import PLANAR_HALF_HEIGHT, Obstacle, Scene


def planar_box(name: str, x0: float, x1: float, y0: float, y1: float) -> Obstacle:
    """The 2-D box [x0, x1] x [y0, y1] [m], lifted as a 2-D scene file would lift it."""
    return Obstacle(name, "box", (x1 - x0, y1 - y0, 2 * PLANAR_HALF_HEIGHT),
                    ((x0 + x1) / 2, (y0 + y1) / 2, 0.0))


def seed_scene() -> Scene:
    """The seed lesson's two boxes."""
    return Scene((planar_box("upper", -0.3, 0.3, 0.5, 0.8), planar_box("right", 0.6, 1.0, -0.2, 0.1)),
                 planar=True)
