# The planar 3-link arm (links 0.8, 0.6, 0.4 m, 2 cm thick, revolute joints in [-pi, pi]) swings
# from below-right to above-left past two boxes that only links 2 and 3 can reach: it must fold
# them to pass (the straight-line interpolation between start and goal hits right_block). Start and
# goal are 0.74 m and 0.20 m from the obstacles (tests/test_problem.py).
robot: ../robots/planar_3r.yaml
scene: ../scenes/three_link.yaml
backend: planar
start: [-0.6, 0.3, 0.3]
goal: [2.2, -0.4, -0.3]
