# A scene with no path for the planar 2R arm (configs/robots/planar_2r.yaml): the narrow_2r scene
# with its door closed. Planar scene, axis-aligned boxes [m].
#
# The posts confine link 1 to theta1 in [W1, W2] = [atan 3, pi - atan 3] = [1.2490, 1.8925] rad
# (plus a second, downward sector that cannot be reached either: the posts block theta1 in between).
# Each block holds a point the forearm reaches from every elbow position of the sector:
#   door_left's corner C = (-0.36, 1.0): |C| = 1.0628, angle 1.9163 > W2, and the elbow
#     e(theta1) = (cos theta1, sin theta1) is farthest from C at theta1 = W1, where |e - C| = 0.6781
#     <= 0.7. So for every theta1 in the sector, pointing link 2 at C (a turn of theta2 in (0, pi),
#     C lies to the left of link 1) is a collision.
#   block_right's corner P = (0.35, 1.0): |P| = 1.0595, angle 1.2341 < W1; farthest at theta1 = W2,
#     where |e - P| = 0.6676 <= 0.7: pointing link 2 at P (theta2 in (-pi, 0)) is a collision.
# These two collision curves theta2 = beta_C(theta1) in (0, pi) and theta2 = beta_P(theta1) in
# (-pi, 0) run continuously across the whole sector and cut it into two pieces: the arm with its
# forearm between them (nearly straight) can never reach the folded side. Details in
# configs/problems/enclosed_2r.yaml.
obstacles:
  - {name: post_right, type: box, min: [0.06, -0.2], max: [0.2, 0.18]}
  - {name: post_left, type: box, min: [-0.2, -0.2], max: [-0.06, 0.18]}
  - {name: door_left, type: box, min: [-0.9, 1.0], max: [-0.36, 1.3]}
  - {name: block_right, type: box, min: [0.35, 1.0], max: [0.8, 1.3]}
