# The seed lesson's problem, the default embedded problem: the planar 2R arm among two boxes.
# Both boxes are within link 1's reach, so each blocks a full band of theta1 (about [-0.33, 0.17]
# and [1.0, 2.1] rad). The start (link 1 up-left) and the goal (link 1 down-right) are in the large
# free region; the short way between them (the straight segment on the torus, theta1 decreasing
# by 3.1 rad through pi/2 and 0) crosses both bands, so a solution swings link 1 the long way
# round, through theta1 = pi.
# Start and goal are collision-free with a C-space clearance of about 0.29 and 0.39 rad
# (max-norm, checked in tests/test_problem.py).
robot: ../robots/planar_2r.yaml
scene: ../scenes/seed_2r.yaml
backend: planar
start: [2.4, 0.3]
goal: [-0.7, -0.5]
