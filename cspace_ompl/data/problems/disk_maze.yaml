# The disk robot (radius 0.2 m) through a serpentine maze, from the bottom-left to the top-right
# corner. C-space = the disk centre (x, y) [m]; its collision set is each wall grown by 0.2 m.
# Clearance: a path must pass over stub_3 (top at y = 7.2, grown: 7.4) under wall_4 (bottom at
# y = 7.9, grown: 7.7), crossing x = 7.0 at some y in (7.4, 7.7), where it is within 0.15 m of one
# of them; the path through the middle of every opening keeps 0.15 m (the other openings are as
# wide or wider). So the clearance is 0.15 m, the same in the max-norm and the Euclidean norm.
robot: ../robots/disk.yaml
scene: ../scenes/maze_disk.yaml
backend: planar
start: [1.0, 1.0]
goal: [9.0, 9.0]
clearance: 0.15
