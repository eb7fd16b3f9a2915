# The Panda (example-robot-data panda_collision: capsule geometry, seven arm joints, fingers held
# at 0.04 m) moves its hand from the ready pose above the table into the shelf's upper compartment
# (hand at about (0.05, 0.58, 0.70) m, pointing +y). Start and goal are collision-free: 0.22 m and
# 0.10 m from the obstacles, 0.05 m and 0.037 m from self-collision (tests/test_problem.py).
robot: panda_collision
scene: ../scenes/panda_table_shelf.yaml
backend: coal
start: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
goal: [-0.165, -0.603, 1.34, -1.672, 2.053, 2.726, -1.504]
