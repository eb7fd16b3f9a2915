# The Panda in panda_scene.yaml (meshes, a plane, an octomap, an attached tool, an ACM): from the
# ready configuration to the arm turned to the left (+y) [rad].
robot: panda_collision
scene: panda_scene.yaml
start: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
goal: [1.2, -0.5, 0.0, -2.0, 0.0, 1.571, 0.785]
