# The planar 4-link arm (links 0.6, 0.5, 0.4, 0.3 m) among the two boxes of three_link.yaml: a
# 4-joint grid at 64 cells per joint is 16.7M cells (the memory case of scripts/bench_parallel.py).
robot: ../robots/planar_4r.yaml
scene: ../scenes/three_link.yaml
backend: planar
start: [-0.6, 0.3, 0.3, 0.0]
goal: [2.2, -0.4, -0.3, 0.0]
