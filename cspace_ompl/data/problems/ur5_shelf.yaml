# The UR5 reaches from straight up into the middle compartment of a shelf in front of it (tool at
# about (0.62, 0.0, 0.42) m, pointing +x). ur5_limited: every joint in [-pi, pi] (example-robot-data's
# ur5 allows +-2 pi on five joints, which doubles the C-space for nothing). Start and goal are 0.44 m
# and 0.078 m from the obstacles and free of self-collision (tests/test_problem.py).
robot: ur5_limited
scene: ../scenes/ur5_shelf.yaml
backend: coal
start: [0.0, -1.57, 0.0, -1.57, 0.0, 0.0]
goal: [-0.204, -1.248, 1.19, 0.057, 1.366, -1.434]
