# A narrow passage for the planar 2R arm (configs/robots/planar_2r.yaml: links 1.0 m and 0.7 m,
# zero thickness, base at the origin, continuous joints). Planar scene, axis-aligned boxes [m].
#
# Two posts at the base (inside radius 0.3, which link 2 never reaches) confine link 1 to the
# upper sector theta1 in (atan 3, pi - atan 3) = (1.2490, 1.8925) rad. Above the sector, outside the
# unit circle (which link 1 never leaves), two blocks limit how the forearm can fold:
#   block_right stops it folding clockwise for every theta1 in the sector;
#   door_left stops it folding counter-clockwise unless link 1 leans right, theta1 < 1.4203 rad.
# Folding the arm is therefore only possible through the gap theta1 in (1.2490, 1.4203).
# The derivation of the clearance is in configs/problems/narrow_2r.yaml.
obstacles:
  - {name: post_right, type: box, min: [0.06, -0.2], max: [0.2, 0.18]}
  - {name: post_left, type: box, min: [-0.2, -0.2], max: [-0.06, 0.18]}
  - {name: door_left, type: box, min: [-0.9, 1.0], max: [-0.55, 1.3]}
  - {name: block_right, type: box, min: [0.35, 1.0], max: [0.8, 1.3]}
