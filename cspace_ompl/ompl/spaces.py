"""OMPL state spaces for a robot's planning joints, and fast state <-> array conversion.

* No continuous joint (the Panda, UR5 with limits, bounded planar arms): one
  ``RealVectorStateSpace(n)`` with the joint limits, which is what an OMPL user writes.
* At least one continuous joint (the planar 2R arm's torus, Kinova Gen3): a ``CompoundStateSpace`` with
  one subspace per planning joint, in joint order, all of weight 1: ``SO2StateSpace`` for a
  continuous joint (OMPL interpolates the short way round and paths may cross +-pi) and a
  one-dimensional ``RealVectorStateSpace`` for a bounded one. Its metric is the sum of the per-joint
  distances, its maximum extent the sum of pi per SO2 joint and (upper - lower) per bounded joint
  (:func:`cspace_ompl.segment.ompl_metric` and :func:`~cspace_ompl.segment.ompl_max_extent` mirror
  both).

Measured here (OMPL 2.0.1 nanobind bindings, Python 3.11): reading a RealVector state with ``s[i]``
costs about 0.06 us per coordinate and ``s[0:n]`` about 0.5 us; reading a compound SO2 state with
``s[i].value`` about 0.13 us per joint. Both are small against the ~0.3 us Python <-> C++ round
trip of every callback, so the compound space costs little and is used only where it is needed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from ompl import base as ob

from ..robot import Robot


def make_space(robot: Robot) -> ob.StateSpace:
    """The OMPL state space of the robot's planning joints (bounds = joint limits).

    Returns:
        A ``RealVectorStateSpace`` (no continuous joint) or a ``CompoundStateSpace`` of
        ``SO2StateSpace`` / 1-D ``RealVectorStateSpace`` subspaces, one per joint.
    """
    n = robot.n
    if not robot.wraps.any():
        space = ob.RealVectorStateSpace(n)
        b = ob.RealVectorBounds(n)
        for i, j in enumerate(robot.planning_joints):
            b.setLow(i, float(j.lower))
            b.setHigh(i, float(j.upper))
        space.setBounds(b)
        space.setup()
        return space
    space = ob.CompoundStateSpace()
    for j in robot.planning_joints:
        if j.wraps:
            sub = ob.SO2StateSpace()
        else:
            sub = ob.RealVectorStateSpace(1)
            b = ob.RealVectorBounds(1)
            b.setLow(0, float(j.lower))
            b.setHigh(0, float(j.upper))
            sub.setBounds(b)
        space.addSubspace(sub, 1.0)
    space.setup()  # the compound holds its subspaces through shared pointers
    return space


def state_layout(robot: Robot) -> tuple[bool, ...]:
    """Per planning joint: True when it is an SO2 component of a compound state of
    :func:`make_space` (robot); ``()`` when the space is one ``RealVectorStateSpace``."""
    if not robot.wraps.any():
        return ()
    return tuple(bool(w) for w in robot.wraps)


def space_layout(space: ob.StateSpace) -> tuple[bool, ...]:
    """The layout of any OMPL space of the kinds :func:`make_space` builds, read off the space:
    ``()`` for a ``RealVectorStateSpace``, else per component True for SO2 (its state has a
    ``value``), False for a one-dimensional real vector."""
    if not space.isCompound():
        return ()
    state = space.allocState()  # owned by its Python object: never passed to freeState
    return tuple(hasattr(state[i], "value") for i in range(space.getSubspaceCount()))


Reader = Callable[[object], list[float]]
Writer = Callable[[Sequence[float], object], None]


def make_converters(robot: Robot) -> tuple[Reader, Writer]:
    """Fast ``(state_to_list, list_to_state)`` for states of :func:`make_space` (robot)."""
    return layout_converters(state_layout(robot), robot.n)


def space_converters(space: ob.StateSpace) -> tuple[Reader, Writer]:
    """Fast ``(state_to_list, list_to_state)`` for states of ``space`` (a user's own space of the
    layouts :func:`make_space` builds)."""
    return layout_converters(space_layout(space), space.getDimension())


def layout_converters(layout: tuple[bool, ...], n: int) -> tuple[Reader, Writer]:
    """``(state_to_list, list_to_state)`` for states of the given layout (:func:`space_layout`).

    ``state_to_list(state)`` returns the configuration as a Python list of floats [rad or m];
    ``list_to_state(q, state)`` writes q into the state (continuous joints are not wrapped:
    OMPL's SO2 ``enforceBounds`` does it on demand). The functions are specialised per layout
    so that the hot path is a single expression.
    """
    if not layout:
        if n == 2:
            return (lambda s: [s[0], s[1]]), _write_rv
        if n == 3:
            return (lambda s: [s[0], s[1], s[2]]), _write_rv
        return (lambda s: s[0:n]), _write_rv
    if all(layout):
        if n == 2:
            return (lambda s: [s[0].value, s[1].value]), _write_so2_all
        return (lambda s: [s[i].value for i in range(n)]), _write_so2_all
    wraps = layout

    def to_list(s) -> list[float]:
        return [s[i].value if w else s[i][0] for i, w in enumerate(wraps)]

    def write(q: Sequence[float], s) -> None:
        for i, w in enumerate(wraps):
            if w:
                s[i].value = float(q[i])
            else:
                s[i][0] = float(q[i])

    return to_list, write


def _write_rv(q: Sequence[float], s) -> None:
    s[0:len(q)] = [float(v) for v in q]


def _write_so2_all(q: Sequence[float], s) -> None:
    for i, v in enumerate(q):
        s[i].value = float(v)


__all__ = ["layout_converters", "make_converters", "make_space", "space_converters",
           "space_layout", "state_layout"]
