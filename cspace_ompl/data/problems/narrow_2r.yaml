# A narrow passage of known clearance for the planar 2R arm (links 1.0 m and 0.7 m, zero
# thickness, base at the origin, continuous joints; C-space = torus of (theta1, theta2) [rad]).
# Scene: configs/scenes/narrow_2r.yaml. The start has the arm straight up, the goal folded.
#
# Derivation. Write e(t1) = (cos t1, sin t1) for the elbow.
# (1) Every point of link 2 is at least 1 - 0.7 = 0.3 m from the base; link 1 covers the ray at
#     angle t1 out to radius 1. So the posts (all corners within 0.283 m) are hit by link 1 only,
#     exactly when t1 lies in their angular shadow: post_right blocks t1 in [-1.2793, W1] and
#     post_left t1 in [W2, 4.4209], with W1 = atan2(0.18, 0.06) = atan 3 = 1.24905 and
#     W2 = pi - W1 = 1.89255. These are full bands in theta2, so the arm stays in the sector
#     t1 in (W1, W2) (the downward sector between the posts' lower corners is a separate component).
# (2) The blocks lie outside the unit circle (y >= 1), so only link 2 can hit them. For a fixed t1,
#     link 2 sweeps the whole disk of radius 0.7 about e(t1); it can touch a block at some t2 iff
#     dist(e(t1), block) <= 0.7.
# (3) door_left, corner C = (-0.55, 1.0): |C| = 1.14127, angle psi_C = atan2(1.0, -0.55) = 2.07364.
#     For t1 <= t1_lo (below), e.x >= cos t1_lo = 0.1499 > -0.55 and e.y <= 1, so C is the point of
#     door_left nearest to e, and |e(t1) - C|^2 = 1 + |C|^2 - 2|C| cos(psi_C - t1) decreases
#     towards psi_C. It reaches 0.7^2 at
#         t1_lo = psi_C - acos((|C|^2 + 1 - 0.49) / (2 |C|)) = 2.07364 - 0.65332 = 1.42032,
#     so door_left's collision set has t1 >= t1_lo. For t1 in [t1_lo, W2] C stays in reach
#     (|e(W2) - C| = 0.2393) and to the left of link 1 (psi_C > W2): pointing link 2 at C, i.e.
#     t2 = beta_C(t1) in (0, pi), is a collision, a continuous curve from t1_lo to the band at W2.
# (4) block_right, corner P = (0.35, 1.0): |P| = 1.05948, angle 1.23412 < W1; the farthest elbow is
#     at W2, |e(W2) - P| = 0.6682 <= 0.7. So t2 = beta_P(t1) in (-pi, 0), pointing at P, is a
#     collision for every t1 in [W1, W2]: folding clockwise is impossible everywhere.
# (5) The curves beta_P (whole sector) and beta_C (from t1_lo on, continued at the constant height
#     beta_C(t1_lo) over (W1, t1_lo)) cut the sector into the start's side (between them, t2 near 0)
#     and the goal's side (t2 near pi). A path must cross the continued beta_C over the gap
#     (W1, t1_lo); a point there at t1 is t1 - W1 from the band and t1_lo - t1 from the collision
#     (t1_lo, beta_C(t1_lo)) at the same t2, so some point of every path is within
#         g / 2 = (t1_lo - W1) / 2 = (1.42032 - 1.24905) / 2 = 0.085637 rad
#     of a collision. Conversely the path through t1 = (W1 + t1_lo)/2 keeps g / 2 from the band and
#     from door_left's set, and the rest of the way has more room (the start's clearance is about
#     0.21 rad, the goal's 0.32 rad).
# Clearance = 0.085637 rad, the same in the max-norm and the Euclidean norm on the torus (the
# bottleneck is a t1-gap to a full t2 band and to a point at the same t2). tests/test_problem.py
# re-checks every number by dense sampling and checks that start and goal are connected in the free
# space shrunk by clearance - 3 h and separated when shrunk by clearance + 3 h (grid step h).
robot: ../robots/planar_2r.yaml
scene: ../scenes/narrow_2r.yaml
backend: planar
start: [1.57, 0.0]
goal: [1.57, 3.0]
clearance: 0.085637
