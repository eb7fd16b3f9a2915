"""A spatial arm with continuous joints (example-robot-data's kinova) plans across +-pi."""

from __future__ import annotations

import numpy as np

from cspace_ompl.planning import plan
from cspace_ompl.problem import Problem
from cspace_ompl.robot import load_robot
from cspace_ompl.scene import Obstacle, Scene


def test_kinova_continuous_joints_cross_pi():
    robot = load_robot("kinova")
    assert robot.wraps.sum() == 3
    scene = Scene((Obstacle("table", "box", (2.0, 2.0, 0.01), (0.0, 0.0, -0.055)),))
    start = np.array([3.0, 2.9, 1.0, 3.0, 2.0, 3.0])
    goal = np.array([-3.0, 2.9, 1.0, -3.0, 2.0, -3.0])
    problem = Problem("kinova_wrap", robot, scene, start, goal, "", None, None)
    r = plan(problem, approx="inner", time=5.0, seed=1)
    assert r.found and r.verification.certified
    # The short way round: the continuous joints move about 0.28 rad in all, not 2 pi - 0.28.
    steps = np.array([robot.difference(a, b) for a, b in zip(r.path[:-1], r.path[1:])])
    assert np.all(np.abs(steps[:, robot.wraps]) < np.pi)
    total = np.abs(steps[:, robot.wraps]).sum(axis=0)
    assert np.all(total < 2 * np.pi - 0.28)
