# A table in front of a Panda (base at the origin, example-robot-data panda_collision) and a shelf
# to its left. 3-D, axis-aligned boxes [m]; the floor is at z = -0.4 (the robot stands on a
# pedestal). The table top is x in [0.35, 0.95], y in [-0.5, 0.5], its surface at z = 0.25. The
# shelf opens towards the robot (-y): side panels at x = -0.27 and x = 0.35, back panel at
# y = 0.8..0.82, boards at z = 0.1 and 0.42 and a top at z = 1.0, so its upper compartment
# (z 0.44..1.0) is in reach of the hand. At the ready configuration
# q = [0, -0.785, 0, -2.356, 0, 1.571, 0.785] the arm is 0.22 m from every obstacle.
obstacles:
  - {name: table_top, type: box, min: [0.35, -0.5, 0.21], max: [0.95, 0.5, 0.25]}
  - {name: table_leg_1, type: box, min: [0.37, -0.48, -0.4], max: [0.42, -0.43, 0.21]}
  - {name: table_leg_2, type: box, min: [0.37, 0.43, -0.4], max: [0.42, 0.48, 0.21]}
  - {name: table_leg_3, type: box, min: [0.88, -0.48, -0.4], max: [0.93, -0.43, 0.21]}
  - {name: table_leg_4, type: box, min: [0.88, 0.43, -0.4], max: [0.93, 0.48, 0.21]}
  - {name: shelf_side_left, type: box, min: [-0.27, 0.45, -0.4], max: [-0.25, 0.8, 1.0]}
  - {name: shelf_side_right, type: box, min: [0.35, 0.45, -0.4], max: [0.37, 0.8, 1.0]}
  - {name: shelf_back, type: box, min: [-0.27, 0.8, -0.4], max: [0.37, 0.82, 1.0]}
  - {name: shelf_board_low, type: box, min: [-0.25, 0.45, 0.1], max: [0.35, 0.8, 0.12]}
  - {name: shelf_board_mid, type: box, min: [-0.25, 0.45, 0.42], max: [0.35, 0.8, 0.44]}
  - {name: shelf_top, type: box, min: [-0.27, 0.45, 1.0], max: [0.37, 0.82, 1.02]}
