# A planar 4-link arm with 2 cm thick links (capsules of radius 0.02 m), revolute joints in
# [-pi, pi]: the 4-joint problem of the scale-out benchmark (scripts/bench_parallel.py).
type: planar_arm
links: [0.6, 0.5, 0.4, 0.3]
radius: 0.02
