"""Forward kinematics of many configurations at once, in numpy, with a stated error bound.

Pinocchio's ``forwardKinematics`` places one configuration per call (plus the Boost.Python cost
of reading the frames back); the closed-form bounds of :mod:`.primitive` want the world position
of a few points of every robot geometry for m configurations at once. This module computes them
with one batched 4x4 product per planning joint.

Model. Pinocchio numbers joints parent first, and the placement of joint i in the world is
oMi = oM_parent(i) liMi with liMi(q) = jointPlacement_i X_i(q_i) (X_i the joint's own motion).
Joints that are not planning joints hold their values from ``robot.q_fixed`` (the Panda's fingers,
or any joint type at all), so their liMi are constants. Hence, for planning joint j with *anchor*
a(j), the nearest planning joint strictly above it (or the universe, frame I),

    F_j(q) = F_a(j)(q) C_j X_j(q_j),   C_j = (prod of the constant liMi strictly between a(j)
                                                 and j) jointPlacement_j,

and a point x fixed in the frame of joint k lies at F_a(k) A_k x with A_k the constant product
from the anchor of k down to k (k itself included when k is not a planning joint). The joint
motions, for the unit axis u of :class:`~cspace_ompl.robot.PlanningJoint` (in the joint's frame)
and K = [u]_x (Rodrigues, R(th) = u u^T + cos th (I - u u^T) + sin th K):

* revolute and continuous, angle th = q_j (a continuous joint's Pinocchio (cos, sin) pair is
  exactly (cos q_j, sin q_j), see ``Robot.to_pin_batch``):
  C_j X_j = [C_R u u^T, C_t] + cos th [C_R (I - u u^T), 0] + sin th [C_R K, 0];
* prismatic, offset q_j along u: C_j X_j = C_j + q_j [0, C_R u].

Both are the same affine form P0 + cos th Pc + sin th Ps + q Pq with constant 4x4 blocks (the
unused ones zero), so all joint motions of all configurations come out of one matrix product.

Floating point (:meth:`BatchKinematics.error_bound`). Let depth be the number of joints on the
longest chain, reach >= every |world coordinate| involved (sum of all joint placement lengths,
prismatic offsets, and the largest anchor-frame point). Per joint: cos and sin (libm, within one
ulp) and the 3-term affine form give each entry of C_j X_j within 4 eps |C| of the exact motion;
one 4x4 product adds at most gamma_4 || |F| |M| ||_2 <= 4.01 eps * 3 in the rotation block
(|R|_F = sqrt 3 for a rotation) and 4.01 eps (sqrt 3 |t_C| + |t_F|) in the translation.
Rotation errors therefore stay below 30 eps per level in the spectral norm (an orthogonal factor
does not amplify them) and a translation error collects at most 30 depth eps |hop| + 12 eps reach
per level; mapping an anchor-frame point adds the same once more. Summed over the chain:
|p_computed - p_exact| <= 48 (depth + 1) eps (1 + reach). :data:`FK_ULPS` keeps a factor 2 above
that; tests/test_primitive.py compares with a long-double evaluation of the same kinematics.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..robot import PRISMATIC, Robot, per_robot

#: Error constant of :meth:`BatchKinematics.error_bound` [ulps per level of the chain, per metre]
#: (module docstring: 48 per level derived, doubled).
FK_ULPS = 96.0

_EPS = float(np.finfo(np.float64).eps)


def _affine_blocks(C: np.ndarray, axis: np.ndarray, prismatic: bool) -> np.ndarray:
    """(4, 4, 4): P0, Pc, Ps, Pq with C X(q) = P0 + cos q Pc + sin q Ps + q Pq (docstring)."""
    u = np.asarray(axis, dtype=np.float64)
    P = np.zeros((4, 4, 4))
    CR, Ct = C[:3, :3], C[:3, 3]
    if prismatic:
        P[0] = C
        P[3, :3, 3] = CR @ u
        return P
    uu = np.outer(u, u)
    K = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    P[0, :3, :3] = CR @ uu
    P[0, :3, 3] = Ct
    P[0, 3, 3] = 1.0
    P[1, :3, :3] = CR @ (np.eye(3) - uu)
    P[2, :3, :3] = CR @ K
    return P


class BatchKinematics:
    """World frames of a robot's planning joints, for many configurations at once.

    Args:
        robot: The robot (planning joints, fixed values, Pinocchio model).

    Attributes:
        n: Number of planning joints; frame slot 0 is the universe (the identity), slot s >= 1
            the frame of the s-th planning joint in Pinocchio order.
        depth: Joints on the longest kinematic chain.
        reach: Bound [m] on every world coordinate norm for configurations whose prismatic
            planning coordinates are 0, without the anchor-frame points a caller maps
            (:meth:`reach_of` adds both).
    """

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        model = robot.model
        data = model.createData()
        pin.forwardKinematics(model, data, robot.q_fixed)
        self._liMi = [np.asarray(data.liMi[j].homogeneous) for j in range(model.njoints)]
        pjs = robot.planning_joints
        self.n = len(pjs)
        col_of = {p.joint_id: c for c, p in enumerate(pjs)}
        self._planning = frozenset(col_of)
        order = sorted(col_of)  # Pinocchio order: parents before children
        self._slot = {0: 0, **{j: s + 1 for s, j in enumerate(order)}}
        self._cols = np.array([col_of[j] for j in order], dtype=np.int64)
        self._anchors = np.array([self._slot[self._anchor_joint(model.parents[j])] for j in order],
                                 dtype=np.int64)
        blocks = np.zeros((self.n, 4, 4, 4))
        for s, j in enumerate(order):
            C = self._from_anchor(model.parents[j]) @ np.asarray(model.jointPlacements[j].homogeneous)
            pj = pjs[col_of[j]]
            blocks[s] = _affine_blocks(C, np.asarray(pj.axis), pj.kind == PRISMATIC)
        self._blocks = blocks.reshape(self.n, 4, 16)
        self.depth = max((len(model.supports[j]) - 1 for j in range(model.njoints)), default=0)
        self.reach = sum(float(np.linalg.norm(model.jointPlacements[j].translation))
                         for j in range(1, model.njoints))
        self.reach += sum(abs(float(robot.q_fixed[model.idx_qs[j]]))
                          for j in range(1, model.njoints)
                          if j not in col_of and "JointModelP" in model.joints[j].shortname())
        self._prismatic = np.array([p.kind == PRISMATIC for p in pjs], dtype=bool)

    # ------------------------------------------------------------------ constants
    def _anchor_joint(self, joint_id: int) -> int:
        """The nearest planning joint at or above ``joint_id`` (0: the universe)."""
        j = joint_id
        while j != 0 and j not in self._planning:
            j = self.robot.model.parents[j]
        return j

    def _from_anchor(self, joint_id: int) -> np.ndarray:
        """Constant 4x4 placement of joint ``joint_id``'s frame in its anchor's frame: the product
        of the liMi (at q_fixed) from just below the anchor down to the joint."""
        M = np.eye(4)
        j, anchor = joint_id, self._anchor_joint(joint_id)
        while j != anchor:
            M = self._liMi[j] @ M
            j = self.robot.model.parents[j]
        return M

    def anchor_placement(self, joint_id: int) -> tuple[int, np.ndarray]:
        """(slot, A): the frame slot of joint ``joint_id``'s anchor and the constant 4x4
        placement A of the joint's frame in it (the joint's world frame is frames[slot] A)."""
        return self._slot[self._anchor_joint(joint_id)], self._from_anchor(joint_id)

    def slot(self, joint_id: int) -> int:
        """Frame slot of a planning joint (0 for the universe)."""
        return self._slot[joint_id]

    def operator(self, slots: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """(Z, Z0, norm) with world points = :meth:`apply` (frames, Z, Z0), and the largest norm
        [m] of the given points.

        Args:
            slots: (K,) frame slot of each point (0: fixed in the world).
            points: (K, 4) homogeneous points (w = 1) or directions (w = 0) in the slots' frames.

        Returns:
            Z (4 n, K): the points in block rows of their planning-joint frames (slots 1..n);
            Z0 (4, K): the world-fixed points (slot 0), zero elsewhere.
        """
        slots = np.asarray(slots, dtype=np.int64)
        points = np.asarray(points, dtype=np.float64).reshape(-1, 4)
        Z = np.zeros((4 * self.n, points.shape[0]))
        Z0 = np.zeros((4, points.shape[0]))
        for k, (s, p) in enumerate(zip(slots, points)):
            if s == 0:
                Z0[:, k] = p
            else:
                Z[4 * (s - 1):4 * s, k] = p
        biggest = float(np.max(np.linalg.norm(points[:, :3], axis=1), initial=0.0))
        return Z, Z0, biggest

    # ------------------------------------------------------------------ evaluation
    def frames(self, Q: np.ndarray) -> np.ndarray:
        """World frames (n, m, 4, 4) of the planning joints (slot s at index s - 1, Pinocchio
        order, after the joint's own motion) for configurations Q (m, n)."""
        Q = np.asarray(Q, dtype=np.float64).reshape(-1, self.n)[:, self._cols]
        m = Q.shape[0]
        coef = np.empty((self.n, m, 4))
        coef[:, :, 0] = 1.0
        with np.errstate(invalid="ignore"):  # cos(inf) = nan: such rows are refused later
            coef[:, :, 1] = np.cos(Q).T
            coef[:, :, 2] = np.sin(Q).T
        coef[:, :, 3] = Q.T
        P = np.matmul(coef, self._blocks).reshape(self.n, m, 4, 4)  # C_j X_j(q_j)
        for s in range(self.n):
            a = int(self._anchors[s])
            if a:
                np.matmul(P[a - 1], P[s], out=P[s])  # anchors come first: P[a - 1] is final
        return P

    def apply(self, H: np.ndarray, Z: np.ndarray, Z0: np.ndarray) -> np.ndarray:
        """Homogeneous world coordinates (4, m, K), coordinate first, of the points encoded in
        Z, Z0 (:meth:`operator`); row 3 is exactly the points' w (1 for points, 0 for
        directions)."""
        m = H.shape[1]
        rows = H.transpose(2, 1, 0, 3).reshape(4 * m, 4 * self.n)
        out = (rows @ Z).reshape(4, m, Z.shape[1])
        out += Z0[:, None, :]
        return out

    def reach_of(self, Q: np.ndarray, point_norm: float) -> np.ndarray:
        """(m,) bound [m] on the norm of every world coordinate involved in placing points of
        anchor-frame norm <= ``point_norm`` at configurations Q: :attr:`reach` + point_norm +
        the prismatic planning offsets |q_j|."""
        Q = np.asarray(Q, dtype=np.float64).reshape(-1, self.n)
        reach = np.full(Q.shape[0], self.reach + point_norm)
        if self._prismatic.any():
            reach += np.abs(Q[:, self._prismatic]).sum(axis=1)
        return reach

    def error_bound(self, Q: np.ndarray, point_norm: float) -> np.ndarray:
        """(m,) bound [m] on |computed - exact| of any world point of :meth:`apply` whose
        anchor-frame norm is at most ``point_norm`` (module docstring)."""
        return FK_ULPS * (self.depth + 1) * _EPS * (1.0 + self.reach_of(Q, point_norm))


#: BatchKinematics of recently used robots (immutable once built).
_KINEMATICS: dict[str, BatchKinematics] = {}


def batch_kinematics(robot: Robot) -> BatchKinematics:
    """:class:`BatchKinematics` for ``robot``, remembered per robot
    (:func:`~cspace_ompl.robot.per_robot`)."""
    return per_robot(_KINEMATICS, robot, BatchKinematics)
