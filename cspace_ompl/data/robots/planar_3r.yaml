# A planar 3-link arm with 2 cm thick links (capsules of radius 0.02 m), revolute joints in [-pi, pi].
type: planar_arm
links: [0.8, 0.6, 0.4]
radius: 0.02
