# A shelf in front of a UR5 (base at the origin, example-robot-data ur5 / ur5_limited). 3-D,
# axis-aligned boxes [m]. The shelf opens towards the robot (-x): x in [0.5, 0.87], y in
# [-0.4, 0.4], side panels at y = +-0.38..0.4, back panel at x = 0.85..0.87, boards at z = 0.18 and
# 0.65, top at z = 0.95. The middle compartment (z 0.2..0.65, 0.45 m high) takes the wrist.
obstacles:
  - {name: shelf_side_left, type: box, min: [0.5, 0.38, -0.3], max: [0.87, 0.4, 0.97]}
  - {name: shelf_side_right, type: box, min: [0.5, -0.4, -0.3], max: [0.87, -0.38, 0.97]}
  - {name: shelf_back, type: box, min: [0.85, -0.38, -0.3], max: [0.87, 0.38, 0.95]}
  - {name: shelf_board_low, type: box, min: [0.5, -0.38, 0.18], max: [0.85, 0.38, 0.2]}
  - {name: shelf_board_mid, type: box, min: [0.5, -0.38, 0.65], max: [0.85, 0.38, 0.67]}
  - {name: shelf_top, type: box, min: [0.5, -0.4, 0.95], max: [0.87, 0.4, 0.97]}
