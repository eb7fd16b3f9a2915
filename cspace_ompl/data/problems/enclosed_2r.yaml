# A problem with no solution: the planar 2R arm with its forearm trapped. Scene:
# configs/scenes/enclosed_2r.yaml (narrow_2r's scene with door_left moved 0.19 m to the right).
#
# Why no path exists. The posts at the base are hit by link 1 only (link 2 stays >= 0.3 m from the
# base) and confine link 1 to the sector t1 in (W1, W2) = (atan 3, pi - atan 3) =
# (1.24905, 1.89255) rad. door_left's corner C = (-0.36, 1.0) (|C| = 1.06283, angle 1.91635 > W2)
# is within 0.7 m of every elbow position e(t1) of the sector (farthest at W1: |e(W1) - C| =
# 0.6782), and block_right's corner P = (0.35, 1.0) (|P| = 1.05948, angle 1.23412 < W1) too
# (farthest at W2: 0.6682). So for every t1 of the sector, pointing link 2 at C (t2 in (0, pi)) and
# pointing it at P (t2 in (-pi, 0)) are both collisions; the two continuous curves of collisions
# cross the whole sector and separate the forearm's near-straight configurations (the start,
# t2 = 0) from the folded ones (the goal, t2 = 3.0). No clearance: there is no solution path.
robot: ../robots/planar_2r.yaml
scene: ../scenes/enclosed_2r.yaml
backend: planar
start: [1.57, 0.0]
goal: [1.57, 3.0]
